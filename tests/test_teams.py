"""Teams through ``ctma evaluate TEAM`` as users call it: the shipped ``pretrained:baseline``, an exported team
directory, a ``ctma train`` run directory and a pipeline run directory; ``scripts/export_team.py``."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
import yaml
from test_pipeline import TINY  # the tiny-budget overrides of the demo config

from ctma import registry
from ctma.cli import main
from ctma.commands.demo import demo_config_path
from ctma.config import load_config
from ctma.pipeline import Pipeline, PipelineConfig

ROOT = Path(__file__).resolve().parents[1]
EXPORT = ROOT / "scripts" / "export_team.py"
KEYS = {"crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "team", "seed", "episodes",
        "protocol"}

GRID_RUN = {
    "name": "tinygrid",
    "seed": 5,
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "runs": [{"label": "a", "seed": 5}, {"label": "b", "seed": 9}],
    "evaluation": {"kind": "baseline", "steps": 40},
}
"""A two-run baseline grid at a tiny budget (its evaluation: 40-step episodes)."""


def evaluate_json(tmp_path: Path, team: str, *options: str, name: str = "eval.json") -> dict:
    out = tmp_path / name
    assert main(["evaluate", team, "--json", str(out), "--no-progress", *options]) == 0
    return json.loads(out.read_text())


def one_error_line(capsys: pytest.CaptureFixture) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ctma evaluate: error: ") and "Traceback" not in err, err
    return lines[0]


def export(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(EXPORT), *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("teams")
    config = path / "grid.yaml"
    config.write_text(yaml.safe_dump(GRID_RUN, sort_keys=False))
    assert main(["train", str(config), "--out", str(path / "run"), "--no-progress"]) == 0
    return path / "run"


# ------------------------------------------------------------------------------------------ the shipped team


def test_the_shipped_baseline_at_a_small_budget_writes_the_numbers_and_their_intervals(tmp_path: Path) -> None:
    result = evaluate_json(tmp_path, "pretrained:baseline", "--episodes", "3")
    assert KEYS <= set(result)
    assert result["team"] == "pretrained:baseline" and result["episodes"] == 3 and result["steps"] == 500
    assert result["seed"] == 0  # the grid's evaluation seed: the run's training seed
    assert "food_d37" in result["protocol"]["description"] and "no zone" in result["protocol"]["description"]
    assert result["protocol"]["game"]["rules"] == "paper"
    case = result["cases"][0]
    assert len(case["crossed"]) == 3 and result["crossed_mean"] == pytest.approx(sum(case["crossed"]) / 3)
    assert result["apples_per_agent_ci"] is not None and result["apples_per_agent_mean"] > 20  # a trained team
    again = evaluate_json(tmp_path, "pretrained:baseline", "--episodes", "3", name="again.json")
    assert again == result  # same seed, same numbers
    other = evaluate_json(tmp_path, "pretrained:baseline", "--episodes", "3", "--seed", "1", name="other.json")
    assert other["seed"] == 1 and other["cases"][0]["apples_per_agent"] != case["apples_per_agent"]


@pytest.mark.slow  # 30 x 500 steps of ten CNNs: about 90 s on one core
def test_the_shipped_baseline_reproduces_the_committed_grid_row(tmp_path: Path) -> None:
    committed = json.loads((ROOT / "docs" / "results" / "reproduce.json").read_text())
    row = next(
        r for r in committed["runs"] if (r["preset"], r["seed"], r["checkpoint"]) == ("baseline_t1.0_300", 0, 3000)
    )
    result = evaluate_json(tmp_path, "pretrained:baseline")
    assert result["episodes"] == 30
    assert result["crossed_mean"] == row["crossed_mean"]
    assert result["apples_per_agent_mean"] == row["apples_per_agent_mean"]
    assert result["crossed_ci"] == row["cases"]["baseline"]["crossed_ci"]


@pytest.mark.parametrize("name", ["baseline", "moonshot"])
def test_docs_teams_table_names_each_shipped_tensor_files_digest(name: str) -> None:
    """docs/teams.md's table of shipped teams states the SHA-256 of every tensor file the team's team.json records
    (and the files have those digests)."""
    folder = resources.files("ctma.games.crossing") / "pretrained" / name
    spec = json.loads((folder / "team.json").read_text())
    handoff = spec.get("handoff") or {}
    networks = [spec["networks"]] + [handoff[key] for key in ("networks", "after_networks") if handoff.get(key)]
    row = next(line for line in (ROOT / "docs" / "teams.md").read_text().splitlines()
               if line.startswith(f"| `pretrained:{name}` |"))
    for entry in networks:
        assert hashlib.sha256((folder / entry["file"]).read_bytes()).hexdigest() == entry["sha256"]
        assert f"`{entry['sha256']}`" in row


def test_the_shipped_team_is_package_data_with_its_provenance() -> None:
    folder = resources.files("ctma.games.crossing") / "pretrained" / "baseline"
    spec = json.loads((folder / "team.json").read_text())
    tensors = (folder / spec["networks"]["file"]).read_bytes()
    assert hashlib.sha256(tensors).hexdigest() == spec["networks"]["sha256"]
    assert len(tensors) < 600_000 and spec["networks"]["num_networks"] == 10
    provenance = spec["provenance"]
    source = (provenance["preset"], provenance["seed"], provenance["checkpoint_episode"])
    assert source == ("baseline_t1.0_300", 0, 3000)
    assert provenance["budget"] == {"episodes": 3000, "steps": 300}
    assert spec["leader"] is None and spec["temperature"] == 1.0
    assert spec["evaluation"]["seed_rule"] == "train-checkpoint" and spec["evaluation"]["checkpoint"] == 3000
    package_data = (ROOT / "pyproject.toml").read_text().split("[tool.setuptools.package-data]")[1].split("\n[")[0]
    assert any(line.startswith('"ctma.games.crossing" = [') and '"pretrained/**/*"' in line
               for line in package_data.splitlines())


def test_a_changed_tensor_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    shipped = Path(str(resources.files("ctma.games.crossing") / "pretrained" / "baseline"))
    copy = tmp_path / "root" / "baseline"
    shutil.copytree(shipped, copy)
    data = bytearray((copy / "networks.safetensors").read_bytes())
    data[-5] ^= 0x01  # one bit of one weight
    (copy / "networks.safetensors").write_bytes(bytes(data))
    out = tmp_path / "never.json"
    assert main(["evaluate", str(copy), "--json", str(out), "--no-progress"]) == 2
    line = one_error_line(capsys)
    assert "networks.safetensors does not match the SHA-256 in team.json" in line
    # pretrained:baseline registered as the changed copy (for this test only: the registry is restored after).
    assert "baseline" in registry.ids(registry.TEAM)  # the built-ins load before the copy replaces one
    monkeypatch.setattr(registry, "_REGISTRY", {**registry._REGISTRY, registry.TEAM: {**registry._REGISTRY["team"]}})
    registry.register_team("baseline", lambda: copy, override=True)
    assert main(["evaluate", "pretrained:baseline", "--json", str(out), "--no-progress"]) == 2
    assert one_error_line(capsys).startswith("ctma evaluate: error: team pretrained:baseline: networks.safetensors")
    assert not out.exists()


def test_an_unknown_shipped_name_lists_the_shipped_teams(capsys: pytest.CaptureFixture) -> None:
    assert main(["evaluate", "pretrained:moonshot-typo", "--no-progress"]) == 2
    assert one_error_line(capsys) == (
        "ctma evaluate: error: no shipped team pretrained:moonshot-typo; shipped teams: pretrained:baseline, "
        "pretrained:moonshot"
    )


def test_the_shipped_moonshot_team_at_a_small_budget_is_led_by_its_own_leader(tmp_path: Path) -> None:
    result = evaluate_json(tmp_path, "pretrained:moonshot", "--episodes", "3")
    assert KEYS <= set(result) and result["kind"] == "pretrained" and result["episodes"] == 3
    assert "the team's leader" in result["protocol"]["description"] and result["protocol"]["game"]["map"] == "food_d37"
    assert result["crossed_ci"] is not None and result["crossed_mean"] > 5  # a trained, led team crosses
    assert evaluate_json(tmp_path, "pretrained:moonshot", "--episodes", "3", name="again.json") == result
    spec = json.loads((resources.files("ctma.games.crossing") / "pretrained" / "moonshot" / "team.json").read_text())
    assert spec["provenance"]["source"] == "pipeline"
    # A keepers' late call: every agent eats with the eaters' network until step 150, then those not yet in the
    # zone and not keeping the home pile follow it as the best harvester member's clones until they eat in it, the
    # keepers from step 400 on; once in the zone they eat as the best eater member's clones (after.safetensors);
    # each team within the paper's follower budget.
    assert spec["culture"]["id"] == "harvest_follower" and spec["handoff"]["culture"]["id"] == "pacifist"
    assert spec["parts"] == [] and not spec["handoff"]["then_sees_zone"]
    assert spec["handoff"]["follow_from"] == 150 == spec["leader"]["params"]["hold_goal_until"]
    assert spec["handoff"]["keepers_until"] == 400 == spec["leader"]["params"]["recall_at"]
    assert spec["handoff"]["after_networks"]["file"] == "after.safetensors"
    assert "every agent follows as member" in spec["description"]
    for provenance in (spec["provenance"], spec["handoff"]["provenance"]):
        budget = provenance["budget"]
        assert budget["episodes"] <= 3000 and budget["steps"] <= 600  # at most the paper's follower budget
    assert spec["evaluation"] == {**spec["evaluation"], "kind": "leader", "seed_rule": "pipeline"}
    assert spec["leader"]["name"] == "goal_keepers400"
    # One short line: the trained teams by name in the order they act, and the leader (issue: readable label).
    assert result["label"] == ("late call: followers/run0@3000 (pacifist) → followers/run0@1000 (harvest_follower) "
                               "→ after.safetensors led by goal_keepers400")
    assert len(result["label"]) < 140 and "\n" not in result["label"]


def test_the_shipped_moonshot_team_reproduces_its_committed_row(tmp_path: Path) -> None:
    """pretrained:moonshot is seed 0's pipeline team: its evaluation equals that row of docs/results/moonshot.json."""
    committed = json.loads((ROOT / "docs" / "results" / "moonshot.json").read_text())
    row = next(r for r in committed["teams"]["moonshot"]["runs"] if r["seed"] == 0)
    result = evaluate_json(tmp_path, "pretrained:moonshot")
    assert result["episodes"] == row["episodes"] == 30
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci"):
        assert result[key] == row[key]


# ------------------------------------------------------------------------------------------ run directories


def test_a_training_run_evaluates_as_a_team_as_its_own_evaluation_does(
    grid_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["evaluate", str(grid_run), "--json", str(tmp_path / "x.json"), "--no-progress"]) == 2
    assert "holds 2 runs (a, b); choose one with --run K" in one_error_line(capsys)
    team = evaluate_json(tmp_path, str(grid_run), "--run", "1", "--checkpoint", "1", "--episodes", "2")
    assert team["label"] == "tinygrid/b@1" and team["seed"] == 9 and team["steps"] == 40
    # The plain form still writes the run's own reports into RUN_DIR/eval, with the same numbers.
    assert main(["evaluate", str(grid_run), "--run", "1", "--checkpoint", "1", "--episodes", "2", "--no-progress"]) == 0
    report = json.loads((grid_run / "eval" / "ep000001_b.json").read_text())
    assert report["cases"][0]["crossed"] == team["cases"][0]["crossed"]
    assert report["cases"][0]["apples_per_agent"] == team["cases"][0]["apples_per_agent"]
    assert report["cases"][0]["apples_per_agent_mean"] == team["apples_per_agent_mean"]


def test_an_exported_team_is_byte_identical_each_time_and_evaluates_as_its_run(grid_run: Path, tmp_path: Path) -> None:
    before = sorted(p.name for p in grid_run.rglob("*"))
    for out in ("one", "two"):
        done = export(str(grid_run), "--run", "0", "--checkpoint", "2", "--name", "tiny", "--out", str(tmp_path / out))
        assert done.returncode == 0, done.stderr
    one, two = tmp_path / "one" / "tiny", tmp_path / "two" / "tiny"
    assert sorted(p.name for p in one.iterdir()) == ["networks.safetensors", "team.json"]
    assert all((one / n).read_bytes() == (two / n).read_bytes() for n in ("networks.safetensors", "team.json"))
    assert sorted(p.name for p in grid_run.rglob("*")) == before  # the run directory is only read
    again = export(str(grid_run), "--run", "0", "--name", "tiny", "--out", str(tmp_path / "one"))  # replaces it
    assert again.returncode == 0 and sorted(p.name for p in (tmp_path / "one").iterdir()) == ["tiny"]
    exported = evaluate_json(tmp_path, str(one), "--episodes", "2", name="exported.json")
    from_run = evaluate_json(tmp_path, str(grid_run), "--run", "0", "--episodes", "2", name="run.json")
    assert exported["kind"] == "directory" and from_run["kind"] == "train"
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "cases", "label"):
        assert exported[key] == from_run[key]


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--name", "Bad Name"], "team name 'Bad Name' is not allowed"),
     (["--name", "ok", "--run", "2"], "run 2 does not exist"),
     (["--name", "ok", "--run", "0", "--checkpoint", "7"], "has no checkpoint 7; it has [1, 2]")],
)
def test_export_refuses_bad_input_in_one_line_and_writes_nothing(
    grid_run: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    done = export(str(grid_run), *args, "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_pipeline_run_evaluates_its_strategists_team_as_its_evaluate_step_did(tmp_path: Path) -> None:
    pairs = "strategist.train.pairs=[[straight, zone_follower], [T8, zone_follower]]"  # trained followers only
    config = load_config(PipelineConfig, demo_config_path(), [*TINY, pairs, "evaluation.gif=false"])
    path = tmp_path / "pipeline"
    results = Pipeline(config, path).run()
    team = evaluate_json(tmp_path, str(path))
    assert team["kind"] == "pipeline" and team["seed"] == config.seed and team["episodes"] == 2
    assert team["label"].startswith(results["evaluate"].team)
    row = json.loads((path / "steps" / "5_evaluate" / "eval.json").read_text())[results["evaluate"].team]
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps"):
        assert team[key] == row[key]
    assert "the team's leader" in team["protocol"]["description"]
    # Exported (its trained followers' networks and its leader), the team evaluates to the same numbers.
    done = export(str(path), "--name", "tiny-ctma", "--out", str(tmp_path / "teams"))
    assert done.returncode == 0, done.stderr
    spec = json.loads((tmp_path / "teams" / "tiny-ctma" / "team.json").read_text())
    assert spec["leader"]["name"] == results["strategist"].choice.leader and spec["provenance"]["source"] == "pipeline"
    exported = evaluate_json(tmp_path, str(tmp_path / "teams" / "tiny-ctma"), name="exported.json")
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps", "seed"):
        assert exported[key] == team[key]


def test_trained_networks_led_by_a_leader_evaluate_as_the_leader_evaluation_does(tmp_path: Path) -> None:
    """lead_team: trained networks (the shipped baseline's) with the paper's T8 leader moving their zone; the
    numbers are evaluate_leader's with the pipeline seed rule, and survive writing the team out and back."""
    from ctma.config import ConfigError
    from ctma.eval.leader import evaluate_leader
    from ctma.roles import make_role
    from ctma.seeding import derive_seed
    from ctma.teams import lead_team, load_team, write_team_dir

    networks = load_team("pretrained:baseline")
    led = lead_team(networks, {"id": "paper-T8", "name": "T8"}, episodes=3, steps=120, seed=4)
    assert led.spec.leader.label == "T8" and led.spec.evaluation.kind == "leader" and led.label.endswith("led by T8")
    result = led.evaluate()
    game = networks.spec.game.model_copy(update={"episode_length": 120})
    direct = evaluate_leader(
        make_role("leader", "paper-T8"), lambda num_envs, actor_seed: networks.actor(actor_seed), game, 3, 120,
        led.spec.evaluation.protocol.crossed_region, derive_seed(4, "evaluate"),
    )
    assert result.episodes == 3 and result.steps == 120 and direct["apples_per_agent_mean"] > 0
    assert result.cases[0].crossed_mean == direct["crossed_mean"]
    assert result.cases[0].apples_per_agent_mean == direct["apples_per_agent_mean"]
    written = write_team_dir(led, tmp_path / "teams")
    again = evaluate_json(tmp_path, str(written))
    assert again["apples_per_agent_mean"] == result.cases[0].apples_per_agent_mean and again["seed"] == 4
    with pytest.raises(ConfigError, match="paper-T9"):
        lead_team(networks, {"id": "paper-T9"})


def test_one_episode_of_the_shipped_team_draws_as_a_gif(tmp_path: Path) -> None:
    from PIL import Image

    from ctma.report import team_gif
    from ctma.teams import load_team

    leader, actor, game = load_team("pretrained:baseline").one_episode()
    assert game.episode_length == 500 and game.map == "food_d37"
    gif = team_gif(leader, actor, game.model_copy(update={"episode_length": 30}), tmp_path / "team.gif", every=10)
    with Image.open(gif) as image:
        assert image.n_frames == 3


@pytest.mark.parametrize(("name", "follower"), [("baseline", "reinforce"), ("moonshot", "handoff")])
def test_a_shipped_team_json_reads_back_to_its_own_bytes_and_names_its_follower_by_its_layout(
    name: str, follower: str
) -> None:
    """The shipped ctma-team-v2 files have no ``follower`` record: their layout names the built-in that restores
    them (through Follower.restore_team_part), and writing their spec again gives their bytes exactly."""
    from ctma.teams import load_team
    from ctma.teams.spec import follower_record, team_json_text

    text = (resources.files("ctma.games.crossing") / "pretrained" / name / "team.json").read_text()
    team = load_team(f"pretrained:{name}")
    assert "follower" not in json.loads(text) and team.spec.follower is None
    assert follower_record(team.spec).id == follower
    assert team_json_text(team.spec) == text
