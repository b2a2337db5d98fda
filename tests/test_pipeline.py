"""The CTMA pipeline end to end at a tiny budget: artifacts, resume, bad configs and ``ctma run``.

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

TINY: list[str] = [
    "followers.0.params.episodes=2",
    "followers.0.params.steps=20",
    "followers.0.params.checkpoint_every=1",
    "scout.params.sims.leader_length=100",
    "leaders.3.train={generations: 1, population: 2, episodes_per_candidate: 1, final_episodes: 1,"
    " steps: 50}",
    "leader_eval_episodes=1",
    "strategist.train.variants=[south_east]",
    "strategist.train.held_out=[food_d37]",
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

    def on_step_end(self, name: str, result: dict[str, Any]) -> None:
        assert "seconds" in result
        self.ended.append(name)

    def on_message(self, text: str) -> None:
        self.messages.append(text)


class EndsOnly:
    """A callback with one of the optional methods only."""

    def __init__(self) -> None:
        self.ended: list[str] = []

    def on_step_end(self, name: str, result: dict[str, Any]) -> None:
        self.ended.append(name)


def tree(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` and its bytes (to show that nothing changed)."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def normalised(value: Any, run_dir: Path) -> Any:
    """A result without its timings, with the run directory written as ``<RUN>``."""
    if isinstance(value, dict):
        return {k: normalised(v, run_dir) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [normalised(v, run_dir) for v in value]
    if isinstance(value, str):
        return value.replace(str(run_dir), "<RUN>")
    return value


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
    assert scout["goal"] == [54, 4] and scout["food_in_goal"] == 13
    assert json.loads((pipeline.step_dir("scout") / "problem.json").read_text())["goal"] == [54, 4]
    sims = json.loads((pipeline.step_dir("scout") / "sims.json").read_text())
    assert [s["name"] for s in sims] == [s["name"] for s in scout["sims"]] and sims[-1]["kind"] == "leader"

    # Step 2: a training run directory per follower candidate, at the configured budget.
    follower = results["followers"]["followers"]["zone_follower"]
    assert follower["episodes"] == 2
    assert Path(follower["run_dir"]) == pipeline.step_dir("followers") / "zone_follower"
    assert (Path(follower["run_dir"]) / "run.json").is_file()

    # Step 3: every leader candidate is scored; the learned one stores its CEM-learned parameters.
    leaders = json.loads((pipeline.step_dir("leaders") / "leaders.json").read_text())
    assert [c["name"] for c in leaders] == [s.label for s in tiny_config().leaders]
    assert set(results["leaders"]["leaders"]) == {c["name"] for c in leaders}
    assert results["leaders"]["leaders"]["learned"]["training"]["generations"] == 1
    assert "advance_fraction" in leaders[-1]["params"]

    # Step 4: the strategist's choice is one of its candidate pairs, and it is the team evaluated in step 5.
    choice = results["strategist"]["choice"]
    assert results["evaluate"]["team"] == f"CTMA team ({choice['leader']}+{choice['follower']})"
    assert (pipeline.step_dir("strategist") / "strategist.md").is_file()

    # Step 5: the evaluation rows, the report and its pictures.
    out = pipeline.step_dir("evaluate")
    rows = json.loads((out / "eval.json").read_text())
    team = results["evaluate"]["team"]
    assert "temperature baseline" in rows and team in rows
    for row in rows.values():
        assert 0.0 <= row["crossed_mean"] <= 10.0 and row["apples_per_agent_mean"] >= 0.0
        assert (row["episodes"], row["steps"]) == (2, 100)
    assert results["evaluate"]["team_crossed"] == rows[team]["crossed_mean"]
    assert results["evaluate"]["baseline_crossed"] == rows["temperature baseline"]["crossed_mean"]
    assert Path(results["evaluate"]["report"]) == out / "report.md"

    report = (out / "report.md").read_text()
    assert "| temperature baseline |" in report and f"| **{team}** |" in report
    assert "](curves.png)" in report and "](team.gif)" in report
    with Image.open(out / "curves.png") as png:
        assert png.format == "PNG" and png.size[0] > 100
    with Image.open(out / "team.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 2  # 100 steps, every 50th rendered


# ------------------------------------------------------------------------------------------ resume


def test_a_stopped_run_resumes_to_the_same_results(
    straight_run: tuple[Path, dict, Recorder, EndsOnly], tmp_path: Path
) -> None:
    straight, _, _, _ = straight_run
    path = tmp_path / "resumed"
    first = Pipeline(tiny_config(), path).run(stop_after="followers")
    assert list(first) == ["scout", "followers"]
    assert not (path / "steps" / "3_leaders").exists()

    recorder = Recorder()
    Pipeline(tiny_config(), path, callbacks=[recorder]).run()
    assert recorder.started == ["leaders", "strategist", "evaluate"]  # finished steps are not run again

    for name in STEP_ORDER:
        step = f"{STEP_ORDER.index(name) + 1}_{name}"
        ours = json.loads((path / "steps" / step / "result.json").read_text())
        theirs = json.loads((straight / "steps" / step / "result.json").read_text())
        assert normalised(ours, path) == normalised(theirs, straight), name
    for artifact in ("3_leaders/leaders.json", "4_strategist/strategist.json", "5_evaluate/eval.json"):
        ours = json.loads((path / "steps" / artifact).read_text())
        theirs = json.loads((straight / "steps" / artifact).read_text())
        assert normalised(ours, path) == normalised(theirs, straight), artifact
    report = "5_evaluate/report.md"
    assert (path / "steps" / report).read_text() == (straight / "steps" / report).read_text()

    again = Recorder()
    Pipeline(tiny_config(), path, callbacks=[again]).run()
    assert again.started == []  # a finished run has nothing left to do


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
    assert stored.followers[0].params["episodes"] == 2 and stored.leaders[3].train["generations"] == 1
    pipeline = Pipeline(stored, out)
    assert pipeline.is_finished("followers") and not pipeline.is_finished("leaders")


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
