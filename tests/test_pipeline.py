"""The CTMA pipeline end to end at a tiny budget: artifacts, resume, moving run directories, bad configs,
user-defined trainable roles and ``ctma run``.

Every run here is the shipped demo config with :data:`TINY` overrides, so a full pipeline takes seconds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from PIL import Image

from ctma import registry
from ctma.cli import main
from ctma.commands.demo import demo_config_path
from ctma.config import ConfigError, build, load_config
from ctma.io.runs import RunDirError
from ctma.pipeline import STEP_ORDER, Pipeline, PipelineConfig
from ctma.pipeline.results import StepResult

TINY: list[str] = [
    "followers.0.params.episodes=2",
    "followers.0.params.steps=20",
    "followers.0.params.checkpoint_every=1",
    "scout.params.sims.leader_length=100",
    "leaders.3.train={episodes: 3, population: 2, episodes_per_candidate: 1, final_episodes: 1, steps: 50}",
    "leader_eval_episodes=1",
    "strategist.train.variants=[south_east]",
    "strategist.train.held_out=[north_east]",
    "strategist.train.evaluation={episodes: 1, steps: 50}",
    "strategist.train.policy={iterations: 50}",
    "baseline={episodes: 2, steps: 20, t0: 1.0}",
    "evaluation={episodes: 2, steps: 100, gif: true, gif_every: 50}",
]
"""Overrides of the demo config (``ctma run --set`` syntax) that make every step tiny."""


def tiny_config(*extra: str) -> PipelineConfig:
    """The demo config at the tiny budget, with more ``key=value`` overrides."""
    return load_config(PipelineConfig, demo_config_path(), [*TINY, *extra])


class Recorder:
    """A callback that records what the pipeline reports."""

    def __init__(self) -> None:
        self.started: list[str] = []
        self.ended: list[str] = []
        self.messages: list[str] = []

    def on_step_start(self, name: str) -> None:
        self.started.append(name)

    def on_step_end(self, name: str, result: StepResult) -> None:
        assert isinstance(result, StepResult) and result.seconds >= 0
        self.ended.append(name)

    def on_message(self, text: str) -> None:
        self.messages.append(text)


class EndsOnly:
    """A callback with one of the optional methods only."""

    def __init__(self) -> None:
        self.ended: list[str] = []

    def on_step_end(self, name: str, result: StepResult) -> None:
        self.ended.append(name)


def tree(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` and its bytes (to show that nothing changed)."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def untimed(path: Path) -> dict[str, Any]:
    """A stored step result without its timing and its artifacts' digests (the training runs' metrics.csv
    holds wall-clock seconds, and an extended run's earlier checkpoints their earlier fingerprint)."""
    result = json.loads(path.read_text())
    result.pop("seconds")
    assert result.pop("artifacts")  # every step names the files it wrote
    return result


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any], Recorder, EndsOnly]:
    """One pipeline run straight through, shared by the tests that read its artifacts."""
    path = tmp_path_factory.mktemp("pipeline") / "straight"
    recorder, ends = Recorder(), EndsOnly()
    results = Pipeline(tiny_config(), path, callbacks=[recorder, ends]).run()
    return path, results, recorder, ends


# ------------------------------------------------------------------------------------------ end to end


def test_a_tiny_run_writes_consistent_artifacts(straight_run: tuple[Path, dict, Recorder, EndsOnly]) -> None:
    path, results, recorder, ends = straight_run
    pipeline = Pipeline(tiny_config(), path)
    assert list(results) == list(STEP_ORDER)
    assert recorder.started == recorder.ended == ends.ended == list(STEP_ORDER)
    assert any("exploring" in m for m in recorder.messages)
    for name in STEP_ORDER:
        assert pipeline.is_finished(name)
        assert pipeline.result(name) == results[name]
    assert build(PipelineConfig, yaml.safe_load((path / "config.yaml").read_text())) == tiny_config()

    # Step 1: the drone sees the whole of food_d37 and the strategist's goal is the rich pile's (54, 4).
    scout = results["scout"]
    assert scout.goal == (54, 4) and scout.food_in_goal == 13
    assert json.loads((pipeline.step_dir("scout") / "problem.json").read_text())["goal"] == [54, 4]
    sims = json.loads((pipeline.step_dir("scout") / "sims.json").read_text())
    assert [s["name"] for s in sims] == [s.name for s in scout.sims] and sims[-1]["kind"] == "leader"

    # Step 2: a training run directory per follower candidate, at the configured budget; the stored result
    # names it relative to the run directory.
    follower = results["followers"].followers["zone_follower"]
    assert follower["episodes"] == 2
    assert Path(follower["run_dir"]) == pipeline.step_dir("followers") / "zone_follower"
    assert (Path(follower["run_dir"]) / "run.json").is_file()
    stored = json.loads((pipeline.step_dir("followers") / "result.json").read_text())
    assert stored["followers"]["zone_follower"]["run_dir"] == "steps/2_followers/zone_follower"

    # Step 3: every leader candidate is scored; the learned one stores its registry id and learned parameters.
    leaders = json.loads((pipeline.step_dir("leaders") / "leaders.json").read_text())
    assert [c["name"] for c in leaders] == [s.label for s in tiny_config().leaders]
    assert [c["id"] for c in leaders] == [s.id for s in tiny_config().leaders]
    assert set(results["leaders"].leaders) == {c["name"] for c in leaders}
    training = results["leaders"].leaders["learned"].training
    assert training is not None and training.generations == 1 and training.method.startswith("CEM")
    assert all(results["leaders"].leaders[c["name"]].training is None for c in leaders[:-1])
    assert "policy" in leaders[-1]["params"]

    # Step 4: the strategist's choice is one of its candidate pairs, and it is the team evaluated in step 5;
    # its artifact names the followers' run directories relative to the run directory.
    choice = results["strategist"].choice
    assert results["strategist"].trained
    assert results["evaluate"].team == f"CTMA team ({choice.leader}+{choice.follower})"
    assert (pipeline.step_dir("strategist") / "strategist.md").is_file()
    strategist = json.loads((pipeline.step_dir("strategist") / "strategist.json").read_text())
    assert strategist["id"] == "rehearsal"
    trained = [f for f in strategist["config"]["candidates"]["followers"] if f["id"] == "reinforce"]
    assert [f["params"]["run_dir"] for f in trained] == ["steps/2_followers/zone_follower"]
    assert str(path) not in "".join(p.read_text() for p in path.rglob("*.json"))

    # Step 5: the evaluation rows, the report and its pictures.
    out = pipeline.step_dir("evaluate")
    rows = json.loads((out / "eval.json").read_text())
    team = results["evaluate"].team
    assert "temperature baseline" in rows and team in rows
    for row in rows.values():
        assert 0.0 <= row["crossed_mean"] <= 10.0 and row["apples_per_agent_mean"] >= 0.0
        assert (row["episodes"], row["steps"]) == (2, 100)
    assert results["evaluate"].team_crossed == rows[team]["crossed_mean"]
    assert results["evaluate"].baseline_crossed == rows["temperature baseline"]["crossed_mean"]
    assert Path(results["evaluate"].report) == out / "report.md"

    report = (out / "report.md").read_text()
    assert "| temperature baseline |" in report and f"| **{team}** |" in report
    assert "](curves.png)" in report and "](team.gif)" in report
    with Image.open(out / "curves.png") as png:
        assert png.format == "PNG" and png.size[0] > 100
    with Image.open(out / "team.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 2  # 100 steps, every 50th rendered


# ------------------------------------------------------------------------------------------ resume


def test_a_stopped_and_moved_run_resumes_to_the_same_results_and_evaluates_after_another_move(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    import shutil

    straight, _, _, _ = straight_run
    first = Pipeline(tiny_config(), tmp_path / "first").run(stop_after="followers")
    assert list(first) == ["scout", "followers"]
    assert not (tmp_path / "first" / "steps" / "3_leaders").exists()

    # Moved after step 2: steps 3 to 5 use the followers trained in the old place, found in the new one.
    path = Path(shutil.move(tmp_path / "first", tmp_path / "moved"))
    recorder = Recorder()
    Pipeline(tiny_config(), path, callbacks=[recorder]).run()
    assert recorder.started == ["leaders", "strategist", "evaluate"]  # finished steps are not run again

    for name in STEP_ORDER:
        step = f"{STEP_ORDER.index(name) + 1}_{name}"
        assert untimed(path / "steps" / step / "result.json") == untimed(straight / "steps" / step / "result.json")
    for artifact in ("3_leaders/leaders.json", "4_strategist/strategist.json", "5_evaluate/eval.json",
                     "5_evaluate/report.md"):
        assert (path / "steps" / artifact).read_bytes() == (straight / "steps" / artifact).read_bytes(), artifact

    again = Recorder()
    Pipeline(tiny_config(), path, callbacks=[again]).run()
    assert again.started == []  # a finished run has nothing left to do

    # Moved again, a changed evaluation reruns step 5 there: the stored strategist plays its trained followers.
    path = Path(shutil.move(path, tmp_path / "moved_again"))
    recorder = Recorder()
    results = Pipeline(tiny_config("evaluation.gif_every=25"), path, callbacks=[recorder]).run()
    assert recorder.started == ["evaluate"]
    assert (path / "steps/5_evaluate/eval.json").read_bytes() == (straight / "steps/5_evaluate/eval.json").read_bytes()
    assert Path(results["evaluate"].report) == path / "steps" / "5_evaluate" / "report.md"


# ------------------------------------------------------------------------------------------ bad configs


@pytest.mark.parametrize(
    ("kind", "field"),
    [("scout", "scout.id"), ("follower", "followers.0.id"), ("leader", "leaders.1.id"),
     ("strategist", "strategist.id")],
)
def test_unknown_role_ids_name_the_kind_and_the_registered_ids(kind: str, field: str, tmp_path: Path) -> None:
    config = tiny_config(f"{field}=no-such-role")
    with pytest.raises(ConfigError) as error:
        Pipeline(config, tmp_path / "run")
    message = str(error.value)
    assert f"unknown {kind} id 'no-such-role'" in message
    assert all(known in message for known in registry.ids(kind))
    assert not (tmp_path / "run").exists()


def test_invalid_role_params_fail_before_any_step(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"follower 'zone_follower'.*\n.*episods: unknown field; allowed"):
        Pipeline(tiny_config("followers.0.params.episods=2"), tmp_path / "run")
    with pytest.raises(ConfigError, match=r"leader 'straight'.*\n.*step_cell"):
        Pipeline(tiny_config("leaders.1.params.step_cell=3"), tmp_path / "run")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("steps", "message"),
    [("[leaders, scout]", "in the pipeline's order"), ("[scout, scout]", "without repeats"),
     ("[]", "at least one step"), ("[scouting]", "'scout'")],
)
def test_bad_step_lists_are_rejected(steps: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        tiny_config(f"steps={steps}")


def test_a_step_without_the_artifacts_it_needs_names_the_missing_steps(tmp_path: Path) -> None:
    path = tmp_path / "run"
    with pytest.raises(ConfigError, match=r"step 'leaders' needs .*\['scout', 'followers'\]"):
        Pipeline(tiny_config("steps=[leaders]"), path).run()
    assert not path.exists()
    path.mkdir()
    with pytest.raises(ConfigError, match=r"\['scout', 'followers'\]"):
        Pipeline(tiny_config("steps=[leaders, strategist]"), path).run()
    assert list(path.iterdir()) == []

    Pipeline(tiny_config("steps=[scout]"), path).run()
    before = tree(path)
    with pytest.raises(ConfigError, match=r"step 'leaders' needs .*\['followers'\]"):
        Pipeline(tiny_config("steps=[leaders]"), path).run()
    with pytest.raises(ConfigError, match="stop_after='evaluate' is not one of the configured steps"):
        Pipeline(tiny_config("steps=[followers]"), path).run(stop_after="evaluate")
    assert tree(path) == before


def test_a_directory_of_another_config_or_of_something_else_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "run"
    Pipeline(tiny_config("steps=[scout]"), path).run()
    before = tree(path)
    with pytest.raises(RunDirError, match="holds a pipeline run of another config"):
        Pipeline(tiny_config("steps=[scout]", "seed=1"), path).run()
    assert tree(path) == before

    other = tmp_path / "notes"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(RunDirError, match="exists and is not a pipeline run directory"):
        Pipeline(tiny_config("steps=[scout]"), other).run()
    assert tree(other) == {"notes.txt": b"mine"}


@pytest.mark.parametrize(
    ("override", "where", "allowed"),
    [("seeed=1", "seeed", "seed"), ("evaluation.gifs=true", "evaluation.gifs", "gif_every"),
     ("followers.0.nme=x", "followers.0.nme", "params"), ("game.mapp=x", "game.mapp", "map"),
     ("baseline.t_0=2", "baseline.t_0", "t0")],
)
def test_unknown_config_keys_name_the_key_and_the_allowed_ones(
    override: str, where: str, allowed: str
) -> None:
    with pytest.raises(ConfigError) as error:
        tiny_config(override)
    line = next(line for line in str(error.value).splitlines() if where in line)
    assert f"{where}: unknown field; allowed fields:" in line
    assert allowed in line.split("allowed fields:")[1].split(", ")


# ------------------------------------------------------------------------------------------ the CLI


def test_ctma_run_applies_overrides_and_stops_after_a_step(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "cli"
    overrides = [arg for item in TINY for arg in ("--set", item)]
    code = main(["run", str(demo_config_path()), "--out", str(out), *overrides, "--set", "seed=3",
                 "--stop-after", "followers"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "step followers: finished" in printed and "step leaders" not in printed
    stored = load_config(PipelineConfig, out / "config.yaml")
    assert stored == tiny_config("seed=3")
    assert stored.followers[0].params["episodes"] == 2 and stored.leaders[3].train["episodes"] == 3
    pipeline = Pipeline(stored, out)
    assert pipeline.is_finished("followers") and not pipeline.is_finished("leaders")


def test_ctma_run_stores_the_maps_text_so_an_edited_map_is_a_changed_config(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from ctma.sims.grid import load_map

    game_map = tmp_path / "my_map.txt"
    game_map.write_text(load_map("food_d37").to_text())
    config = yaml.safe_load(demo_config_path().read_text())
    config["game"]["map"] = "my_map.txt"  # beside the YAML file
    (tmp_path / "pipeline.yaml").write_text(yaml.safe_dump(config))
    out = tmp_path / "run"
    args = ["run", str(tmp_path / "pipeline.yaml"), "--out", str(out), "--no-progress", "--stop-after", "scout",
            *[arg for item in TINY for arg in ("--set", item)]]
    assert main(args) == 0
    stored = (out / "config.yaml").read_text()
    assert yaml.safe_load(stored)["game"]["map"] == game_map.read_text() and str(tmp_path) not in stored

    # The same map text from a path of another name is the same config; an edited map is another game.
    moved = tmp_path / "elsewhere.txt"
    moved.write_text(game_map.read_text())
    assert main([*args, "--set", f"game.map={moved}"]) == 0
    assert "step scout: already finished" in capsys.readouterr().out
    game_map.write_text(game_map.read_text().replace("O", ".", 1))
    assert main(args) == 2
    assert "holds a pipeline run of another config" in capsys.readouterr().err


def test_ctma_evaluate_on_a_pipeline_run_names_its_training_runs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "run"
    Pipeline(tiny_config("steps=[scout, followers]"), path).run()
    assert main(["evaluate", str(path), "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"ctma evaluate: error: {str(path)!r} is a pipeline run directory; evaluate one of ")
    assert error.strip().endswith(f"its training runs: {path / 'steps' / '2_followers' / 'zone_follower'}")


@pytest.mark.parametrize(
    ("override", "message", "one_line"),
    [("scout.id=submarine", "unknown scout id 'submarine'; registered scouts: crawler, drone", True),
     ("followers.7.params.episodes=2", "'7' is not an index of a list of 1 items", True),
     ("seeed=1", "seeed: unknown field", False)],
)
def test_ctma_run_reports_a_bad_config_in_one_line(
    override: str, message: str, one_line: bool, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "cli"
    assert main(["run", str(demo_config_path()), "--out", str(out), "--set", override]) == 2
    error = capsys.readouterr().err
    assert error.startswith("ctma run: error: ") and message in error and "Traceback" not in error
    if one_line:
        assert len(error.strip().splitlines()) == 1
    assert not out.exists()


# ------------------------------------------------------------------------------------------ fail safe


BAD_TRAINING: list[tuple[str, str]] = [
    ("strategist.train.held_ot=[food_d37]", "strategist.train.held_ot: unknown field; allowed fields: "
     "clone_followers, evaluation, handoff_followers, held_out, pairs, policy, rehearsal, scripted_followers, "
     "seed, split_followers, variant_seed, variants"),
    ("strategist.train.held_out=[food_d37, nope]",
     "strategist.train.held_out: unknown variant 'nope'; named variants:"),
    ("strategist.train.variants=[south_east, eats]", "strategist.train.variants: unknown variant 'eats'"),
    ("strategist.train.scripted_followers=[walker]",
     "strategist.train.scripted_followers: unknown scripted followers ['walker']; known: food-seeking, zone-seeking"),
    ("strategist.train.pairs=[[nobody, zone_follower]]",
     "strategist.train: pair (nobody, zone_follower): unknown leader 'nobody'"),
    ("strategist.train.evaluation={episods: 1}", "strategist.train.evaluation.episods: unknown field; allowed fields:"),
    ("strategist.train.evaluation.game={rulez: clean}",
     "strategist.train.evaluation.game: rulez: unknown field; allowed"),
    ("strategist.train.evaluation.game={view_width: 0}",
     "strategist.train.evaluation.game: view_width: Input should be"),
    ("leaders.3.train.generatons=2", "leaders.3.train.generatons: unknown field; allowed fields: elite_fraction, "),
    ("leaders.3.train.population=1", "leaders.3.train.population: Input should be greater than or equal to 2"),
    ("leaders.3.train.follower=ghost", "leaders.3.train.follower: 'ghost' is not a follower candidate; candidates: "
     "zone_follower"),
    ("leaders.1.train={}", "leaders.1.train: leader 'straight' ('goal-straight') does not learn; trainable leaders: "
     "drone, feedback"),
    ("strategist.id=fixed", "strategist.train.variants: unknown field; allowed fields: pairs, scripted_followers"),
    ("leaders.3.train.team={policies: {h: {candidate: ghost}}, table: [{agents: all, use: h}]}",
     "leaders.3.train.team: 'ghost' is not a follower candidate; candidates: zone_follower"),
]
"""Bad ``train`` sections (``ctma run --set`` syntax) and the one line that names each."""


@pytest.mark.parametrize(("override", "message"), BAD_TRAINING)
def test_bad_training_settings_fail_before_step_1(
    override: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "cli"
    overrides = [arg for item in [*TINY, override] for arg in ("--set", item)]
    assert main(["run", str(demo_config_path()), "--out", str(out), *overrides, "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("ctma run: error: ") and message in captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert "Traceback" not in captured.err and "step scout" not in captured.out
    assert not out.exists()


@pytest.mark.parametrize(("override", "message"), BAD_TRAINING[:2] + BAD_TRAINING[8:9])
def test_bad_training_settings_fail_when_the_pipeline_is_built(override: str, message: str, tmp_path: Path) -> None:
    config = tiny_config(override)  # the config itself is fine: the train sections belong to the roles
    with pytest.raises(ConfigError) as error:
        Pipeline(config, tmp_path / "run")
    assert message in str(error.value) and "\n" not in str(error.value)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("override", "message"),
    [("baseline.t0=0.5", r"baseline.t0: t0 must be in \[1, 1000\], got 0.5"),
     ("baseline.episodes=20000000", r"baseline.episodes: Input should be less than or equal to 10000000"),
     ("followers.0.params.lr=2", r"follower 'zone_follower'.*\n.*lr: lr must be in \(0, 1\], got 2"),
     ("followers.0.params.steps=2000000", r"follower 'zone_follower'.*\n.*steps: Input should be less than or equal")],
)
def test_training_fields_are_checked_by_the_training_configs_rules(override: str, message: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=message):
        Pipeline(tiny_config(override), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_scouts_sim_game_typo_fails_before_step_1(tmp_path: Path) -> None:
    message = r"scout 'drone'.*\n.*sims.game: rulez: unknown field; allowed fields: .*rules"
    with pytest.raises(ConfigError, match=message):
        Pipeline(tiny_config("scout.params.sims.game={rulez: clean}"), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_an_unknown_role_id_hints_at_plugins(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown leader id 'walled-leader'.*ctma --plugin MODULE_OR_FILE run"):
        Pipeline(tiny_config("leaders.1.id=walled-leader"), tmp_path / "run")


def _copy(source: Path, target: Path) -> Path:
    import shutil

    shutil.copytree(source, target)
    return target


@pytest.mark.parametrize(
    ("override", "rerun"),
    [("strategist.train.policy={iterations: 60}", ["strategist", "evaluate"]),
     ("evaluation.gif_every=25", ["evaluate"]),
     ("leader_eval_episodes=2", ["leaders", "strategist", "evaluate"]),
     # Another strategist that perceives alike: the scouts' sims, followers and leaders are kept.
     ("strategist.id=master-policy", ["strategist", "evaluate"])],
)
def test_a_changed_step_config_reruns_that_step_and_later_ones_only(
    override: str, rerun: list[str], straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    straight, _, _, _ = straight_run
    path = _copy(straight, tmp_path / "run")
    kept = [name for name in STEP_ORDER if name not in rerun]
    before = {name: tree(Pipeline(tiny_config(), path).step_dir(name)) for name in kept}
    recorder = Recorder()
    Pipeline(tiny_config(override), path, callbacks=[recorder]).run()
    assert recorder.started == rerun
    assert any(f"step(s) {', '.join(rerun)} changed since they ran" in m for m in recorder.messages)
    for name in kept:
        assert tree(Pipeline(tiny_config(), path).step_dir(name)) == before[name], name
    assert load_config(PipelineConfig, path / "config.yaml") == tiny_config(override)
    # Run again with the changed config: everything is finished now, and says so.
    again = Recorder()
    Pipeline(tiny_config(override), path, callbacks=[again]).run()
    assert again.started == []
    assert sum("already finished" in m for m in again.messages) == len(STEP_ORDER)


def test_a_strategist_that_perceives_otherwise_makes_another_run(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    straight, _, _, _ = straight_run
    path = _copy(straight, tmp_path / "run")
    before = tree(path)
    with pytest.raises(RunDirError, match="holds a pipeline run of another config"):
        Pipeline(tiny_config("strategist.params={near_spawn: 5}"), path).run()
    assert tree(path) == before


def test_a_run_fingerprinted_by_the_strategist_s_config_goes_on_and_is_refingerprinted(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    # Run directories made before Strategist.perception recorded the scout step's strategist as id and params.
    straight, _, _, _ = straight_run
    path = _copy(straight, tmp_path / "run")
    pipeline = Pipeline(tiny_config(), path)
    legacy, current = pipeline.step_fingerprints(legacy=True), pipeline.step_fingerprints()
    assert all(legacy[name] != current[name] for name in STEP_ORDER)
    for name in STEP_ORDER:
        pipeline.layout.write_step_fingerprint(name, legacy[name])
    recorder = Recorder()
    Pipeline(tiny_config(), path, callbacks=[recorder]).run()
    assert recorder.started == []
    assert {name: pipeline.layout.step_fingerprint(name) for name in STEP_ORDER} == current
    # Once rewritten, a strategist that perceives alike keeps steps 1-3 as in a run made today.
    swapped = Recorder()
    Pipeline(tiny_config("strategist.id=master-policy"), path, callbacks=[swapped]).run()
    assert swapped.started == ["strategist", "evaluate"]


def test_a_fixed_typo_in_step_4_keeps_steps_1_to_3(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # The case: a config whose strategist section is wrong is refused before step 1, and once the
    # user fixes it, a run stopped after step 3 with the first config goes on at step 4.
    out = tmp_path / "cli"
    args = ["run", str(demo_config_path()), "--out", str(out), "--no-progress",
            *[arg for item in TINY for arg in ("--set", item)]]
    assert main([*args, "--stop-after", "leaders"]) == 0
    before = tree(out / "steps")
    assert main([*args, "--set", "strategist.train.held_out=[food_d73]"]) == 2
    assert "unknown variant 'food_d73'" in capsys.readouterr().err
    assert tree(out / "steps") == before
    assert main([*args, "--set", "strategist.train.policy={iterations: 60}"]) == 0
    printed = capsys.readouterr().out
    assert "step scout: already finished" in printed and "step strategist: started" in printed
    assert "step followers: started" not in printed


def test_the_pipeline_reports_progress_through_its_callbacks(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    class Progress:
        def __init__(self) -> None:
            self.calls: list[tuple[str, int, int, str]] = []

        def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None:
            self.calls.append((task, done, total, unit))

    straight, _, _, _ = straight_run
    path = _copy(straight, tmp_path / "run")
    # Follower training and the learned leader's search: run them again by changing the followers; the
    # temperature baseline, kept while its own config is unchanged, by changing its t0.
    progress = Progress()
    changed = tiny_config("followers.0.params.episodes=3", "baseline={episodes: 2, steps: 20, t0: 2.0}")
    Pipeline(changed, path, callbacks=[progress]).run()
    tasks = {task: (done, total, unit) for task, done, total, unit in progress.calls}
    assert tasks["follower zone_follower"] == (3, 3, "episodes")
    assert tasks["leader learned"] == (1, 1, "generations")
    assert tasks["temperature baseline"] == (2, 2, "episodes")
    assert tasks["evaluate"] == (6, 6, "teams")  # the baseline and the 5 pairs
    done, total, unit = tasks["strategist"]
    assert (done, unit) == (total, "variant x pair games") and total == 2 * 5  # 2 variants x 5 pairs
    follower = [done for task, done, _, _ in progress.calls if task == "follower zone_follower"]
    assert follower == [1, 2, 3]


def test_ctma_run_shows_plain_progress_lines_in_a_log(tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "cli"
    overrides = [arg for item in TINY for arg in ("--set", item)]
    command = [sys.executable, "-m", "ctma.cli", "run", str(demo_config_path()), "--out", str(out), *overrides,
               "--stop-after", "followers"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "follower zone_follower: 0/2 episodes, started" in done.stderr.splitlines()
    assert any(line.startswith("follower zone_follower: 2/2 episodes in ") for line in done.stderr.splitlines())
    assert "\x1b[" not in done.stderr
    assert "step followers: started (2/5 to run)" in done.stdout
    quiet = subprocess.run([*command[:6], str(tmp_path / "quiet"), *command[7:], "--no-progress"],
                           capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_ctrl_c_in_ctma_run_says_which_steps_finished_and_how_to_resume(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "cli"
    overrides = [arg for item in TINY if not item.startswith("followers.0.params.episodes")
                 for arg in ("--set", item)]
    command = [sys.executable, "-m", "ctma.cli", "run", str(demo_config_path()), "--out", str(out), *overrides,
               "--set", "followers.0.params.episodes=5000", "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    checkpoint = out / "steps" / "2_followers" / "zone_follower" / "checkpoints" / "ep000002.safetensors"
    deadline = time.time() + 300
    while time.time() < deadline and not checkpoint.exists():
        time.sleep(0.05)
    # While the pipeline trains its followers, `ctma train --resume` on their run directory is refused.
    second = subprocess.run([sys.executable, "-m", "ctma.cli", "train", "--resume", str(checkpoint.parent.parent),
                             "--no-progress"], capture_output=True, text=True, timeout=300)
    assert second.returncode == 2 and "is in use by another ctma process" in second.stderr
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-2] == f"ctma run: interrupted: steps finished in {str(out)!r}: scout (stopped in: followers)"
    assert lines[-1].startswith("  resume with: ctma run ") and "--set followers.0.params.episodes=5000" in lines[-1]
    assert Pipeline(tiny_config("followers.0.params.episodes=5000"), out).is_finished("scout")


def test_a_second_pipeline_on_one_directory_is_refused(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    import signal
    import subprocess
    import sys

    straight, _, _, _ = straight_run
    path = _copy(straight, tmp_path / "run")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom ctma.io.locks import lock_run_dir\n"
         "with lock_run_dir(sys.argv[1]):\n    print('locked', flush=True)\n    time.sleep(600)\n", str(path)],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        before = tree(path)
        overrides = [arg for item in TINY for arg in ("--set", item)]
        assert main(["run", str(demo_config_path()), "--out", str(path), *overrides, "--no-progress"]) == 2
        error = capsys.readouterr().err
        assert f"{str(path)!r} is in use by another ctma process" in error and len(error.strip().splitlines()) == 1
        assert tree(path) == before
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()


# ------------------------------------------------------------------------------------------ roles of one's own


@pytest.fixture
def own_roles(monkeypatch: pytest.MonkeyPatch) -> None:
    """A trainable leader and a trainable strategist of a user's own, registered like any plugin (into copies
    of the registry's tables, so that they vanish after the test)."""
    from pydantic import Field

    from ctma.config import StrictModel
    from ctma.eval.leader import evaluate_leader
    from ctma.roles import register_role
    from ctma.roles.leaders import TrajectoryLeader
    from ctma.roles.strategist import CandidateSetConfig, FixedStrategist
    from ctma.roles.trainable import (
        LeaderLesson,
        LeaderTrainConfig,
        LeaderTraining,
        LearnedLeader,
        LearnedStrategist,
        StrategistLesson,
        StrategistSummary,
    )

    registry.namespaces()
    for namespace in ("leader", "strategist"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY[namespace]))

    class DwellSearch(LeaderTrainConfig):
        dwells: list[int] = Field([20, 80], min_length=1, description="the dwell times to try")

    @register_role("leader", "dwell-search")
    class DwellSearchLeader(TrajectoryLeader):
        """A goal-straight trajectory whose dwell time is chosen by trying each in the leader sim."""

        TrainConfig = DwellSearch

        def learn(self, lesson: LeaderLesson, settings: DwellSearch) -> LearnedLeader:
            scores = []
            for done, dwell in enumerate(settings.dwells, start=1):
                leader = DwellSearchLeader(self.config, dwell=dwell)
                result = evaluate_leader(leader, lesson.followers, lesson.sim.config, 1, 50, lesson.sim.goal_zone,
                                         lesson.seed, problem=lesson.problem)
                scores.append(result["score_mean"])
                if lesson.progress is not None:
                    lesson.progress(done, len(settings.dwells), "dwells", f"dwell {dwell}")
            best = max(range(len(scores)), key=scores.__getitem__)
            params = {**self.config.model_dump(mode="json", exclude={"goal"}), "dwell": settings.dwells[best]}
            return LearnedLeader(params=params, training=LeaderTraining(
                method="grid search", initial_score=scores[0], final_score=scores[best], generations=len(scores),
                history=[{"dwell": d, "score": s} for d, s in zip(settings.dwells, scores, strict=True)],
            ))

    class Prefer(StrictModel):
        leader: str = Field(..., description="the leader candidate to pick")

    @register_role("strategist", "prefer")
    class PreferStrategist(FixedStrategist):
        """Learns nothing but whom to prefer: always the named leader with the first follower candidate."""

        TrainConfig = Prefer

        def learn(self, lesson: StrategistLesson, settings: Prefer) -> LearnedStrategist:
            candidates = CandidateSetConfig(leaders=list(lesson.leaders), followers=list(lesson.followers))
            chosen = PreferStrategist(candidates=candidates, fixed_pair=(settings.leader, lesson.followers[0].name))
            return LearnedStrategist(strategist=chosen, summary=StrategistSummary(),
                                     report_json="{}", report_markdown=f"prefers {settings.leader}")


def test_a_users_trainable_leader_and_strategist_are_trained_and_restored_like_built_ins(
    own_roles: None, tmp_path: Path
) -> None:
    config = tiny_config(
        "leaders=[{id: none}, {id: dwell-search, name: searched, params: {step_cells: 10, final_dwell: 400},"
        " train: {dwells: [20, 80]}}]",
        "strategist={id: prefer, train: {leader: searched}}",
    )
    with pytest.raises(ConfigError, match=r"^leaders.1.train.dwell: unknown field; allowed fields: dwells, follower$"):
        Pipeline(tiny_config(*config_overrides("dwell")), tmp_path / "bad")

    path = tmp_path / "run"
    progress: list[tuple[str, int, int, str]] = []

    class Progress:
        def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None:
            progress.append((task, done, total, unit))

    results = Pipeline(config, path, callbacks=[Progress()]).run()
    # Step 3 trained it through its own learn(): its result and artifact hold what it learned.
    searched = results["leaders"].leaders["searched"]
    assert searched.training is not None and searched.training.method == "grid search"
    assert [h["dwell"] for h in searched.training.history] == [20, 80]
    assert ("leader searched", 2, 2, "dwells") in progress
    stored = json.loads((path / "steps" / "3_leaders" / "leaders.json").read_text())
    learned = next(c for c in stored if c["name"] == "searched")
    best = max(searched.training.history, key=lambda h: h["score"])["dwell"]
    assert learned["id"] == "dwell-search" and learned["params"]["dwell"] == best
    # Step 4 trained the configured strategist (not a master policy) and stored it by its registry id ...
    strategist = json.loads((path / "steps" / "4_strategist" / "strategist.json").read_text())
    assert strategist["id"] == "prefer"
    assert results["strategist"].trained and results["strategist"].choice.leader == "searched"
    assert (path / "steps" / "4_strategist" / "strategist.md").read_text() == "prefers searched\n"
    # ... and step 5 restored both through the registry: the team played is the learned leader's.
    candidate = next(c for c in strategist["config"]["candidates"]["leaders"] if c["name"] == "searched")
    assert candidate == learned
    rows = json.loads((path / "steps" / "5_evaluate" / "eval.json").read_text())
    assert results["evaluate"].team == "CTMA team (searched+zone_follower)" and results["evaluate"].team in rows


def test_a_drone_leader_with_a_train_section_learns_in_step_3_and_is_restored_through_the_registry(
    tmp_path: Path,
) -> None:
    import numpy as np
    import torch

    from ctma.games.crossing import CrossingEvents
    from ctma.roles import make_role
    from ctma.roles.leaders import DroneLeader, DroneNet, LeaderBase
    from ctma.roles.world import Problem

    config = tiny_config(
        "leaders.3={id: drone, name: flown, params: {hidden: 8, near_radius: 2},"
        " train: {iterations: 2, num_envs: 2, steps: 30, final_episodes: 1}}",
        "strategist.train.pairs=[[none, zone_follower], [flown, zone_follower]]",
    )
    path = tmp_path / "run"
    progress: list[tuple[str, int, int, str]] = []

    class Progress:
        def on_progress(self, task: str, done: int, total: int, unit: str, status: str) -> None:
            progress.append((task, done, total, unit))

    results = Pipeline(config, path, callbacks=[Progress()]).run(stop_after="leaders")
    flown = results["leaders"].leaders["flown"]
    assert flown.training is not None and flown.training.method == "REINFORCE"
    assert [h["iteration"] for h in flown.training.history] == [0, 1] and flown.training.generations == 2
    assert ("leader flown", 2, 2, "iterations") in progress
    stored = next(c for c in json.loads((path / "steps" / "3_leaders" / "leaders.json").read_text())
                  if c["name"] == "flown")
    params = stored["params"]
    # It trained the configured network (its other fields kept) away from the weights it started from.
    assert stored["id"] == "drone" and params["hidden"] == 8 and params["near_radius"] == 2
    assert not params["greedy"] and "goal" not in params
    untrained = DroneNet(8, params["init_seed"]).state_dict()
    assert len(params["weights"]["body.0.weight"]) == 8
    assert any(not torch.equal(torch.tensor(params["weights"][k]), v) for k, v in untrained.items())
    # Restored through the registry (as step 5 does), and again from its state: the same zones, frame by frame.
    leader = make_role("leader", "drone", params)
    clone = LeaderBase.from_state_dict(json.loads(json.dumps(leader.state_dict())))
    assert isinstance(leader, DroneLeader) and isinstance(clone, DroneLeader)
    game = config.game
    rng = np.random.default_rng(0)
    for played in (leader, clone):
        played.reset(Problem(goal=(54, 4)), num_envs=3, env_config=game, seed=4)
    assert leader.leader_map is not None
    size = [leader.leader_map.width, leader.leader_map.height]
    for frame in range(40):  # followers strewn at random: the drone sees some of them with its zone
        positions = rng.integers(0, size, size=(3, game.num_agents, 2))
        false, zeros = np.zeros((3, game.num_agents), bool), np.zeros((3, game.num_agents), np.int64)
        events = None if frame == 0 else CrossingEvents(false, false, false, false, false, zeros, zeros,
                                                         positions, zeros)
        np.testing.assert_array_equal(leader.zone_array(frame, events), clone.zone_array(frame, events))


def config_overrides(typo: str) -> list[str]:
    """The own-roles config with a typo in the leader's train section."""
    return [
        "leaders=[{id: none}, {id: dwell-search, name: searched, train: {" + typo + ": [20]}}]",
        "strategist={id: prefer, train: {leader: searched}}",
    ]


# ------------------------------------------------------------------------------------------ changed followers

TWO_FOLLOWERS = (
    "followers=[{id: reinforce, name: zone_follower, params: {episodes: 2, steps: 20, t0: 1.5, lr: 0.003,"
    " sim_kinds: [follower_trajectory], checkpoint_every: 1}},"
    " {id: reinforce, name: eater, params: {episodes: EATER, steps: 20, t0: 1.0, sim_kinds: [leader],"
    " culture: {id: pacifist}, checkpoint_every: 1}}]"
)


def two_followers(eater_episodes: int, *extra: str) -> PipelineConfig:
    """The tiny demo config with a second follower team that samples at t0 = 1 (extendable)."""
    return tiny_config(TWO_FOLLOWERS.replace("EATER", str(eater_episodes)), *extra)


def _followers_summary(path: Path) -> dict[str, Any]:
    summary = untimed(path / "steps" / "2_followers" / "result.json")
    for follower in summary["followers"].values():
        follower.pop("run_dir")
    return summary


def test_a_grown_budget_extends_that_follower_and_keeps_the_others(tmp_path: Path) -> None:
    from ctma.io.runs import RunDir
    from tests.experiments.test_extend import _assert_same_run

    first = tmp_path / "first"
    Pipeline(two_followers(2), first).run(stop_after="followers")
    zone_before = tree(first / "steps" / "2_followers" / "zone_follower")
    recorder = Recorder()
    Pipeline(two_followers(4), first, callbacks=[recorder]).run(stop_after="followers")
    assert recorder.started == ["followers"]
    assert any("zone_follower continues" in m for m in recorder.messages)
    assert any("eater continues" in m for m in recorder.messages)
    assert tree(first / "steps" / "2_followers" / "zone_follower") == zone_before  # untouched
    # The extended eaters are the eaters a fresh pipeline of the larger budget trains.
    fresh = tmp_path / "fresh"
    Pipeline(two_followers(4), fresh).run(stop_after="followers")
    _assert_same_run(RunDir.open(fresh / "steps/2_followers/eater"), RunDir.open(first / "steps/2_followers/eater"))
    assert _followers_summary(first) == _followers_summary(fresh)
    # Another change (the zone followers' learning rate) trains that team again and keeps the eaters.
    eater_before = tree(first / "steps" / "2_followers" / "eater")
    changed = "followers.0.params.lr=0.001"
    again = Recorder()
    Pipeline(two_followers(4, changed), first, callbacks=[again]).run(stop_after="followers")
    assert not any("zone_follower continues" in m for m in again.messages)
    assert tree(first / "steps" / "2_followers" / "eater") == eater_before
    retrained = tmp_path / "retrained"
    Pipeline(two_followers(4, changed), retrained).run(stop_after="followers")
    zone = "steps/2_followers/zone_follower"
    _assert_same_run(RunDir.open(retrained / zone), RunDir.open(first / zone))


def test_a_followers_training_progress_needs_no_episodes_field() -> None:
    # A user's follower whose config has no `episodes` trains without a progress bar instead of failing.
    from types import SimpleNamespace

    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.steps import _follower_progress

    seen: list[tuple] = []
    context = SimpleNamespace(
        messages=SimpleNamespace(progress=lambda *args: seen.append(args)), config=PipelineConfig()
    )
    counted = _follower_progress(context, "eater", SimpleNamespace(config=SimpleNamespace(episodes=5)))
    assert _follower_progress(context, "own", SimpleNamespace(config=SimpleNamespace())) == []
    counted[0]([{"episode": 1, "crossed_ema": 0.5}])
    assert seen == [("follower eater", 2, 5, "episodes", "crossed EMA 0.50")]


def test_building_a_pipeline_builds_no_networks_and_still_refuses_a_bad_baseline(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Validating a config costs nothing: no policy network, optimiser or sim is built before step 1, and what
    building them would refuse (here the baseline's culture) is refused all the same."""
    from ctma.learn import networks, trainer

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a network or trainer was built while validating the config")

    monkeypatch.setattr(networks.BatchedTeamPolicy, "__init__", refuse)
    monkeypatch.setattr(trainer.MultiRunTrainer, "__init__", refuse)
    Pipeline(tiny_config(), tmp_path / "run")
    assert not (tmp_path / "run").exists()
    with pytest.raises(ConfigError, match="culture"):
        Pipeline(tiny_config("baseline.culture.id=no_such_culture"), tmp_path / "other")
    assert not (tmp_path / "other").exists()
