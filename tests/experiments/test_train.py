"""Training runs end to end: run directories, checkpoints, exact resume, evaluation, bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ctma.cli import main
from ctma.config import ConfigError, build
from ctma.games.crossing.paper.presets import preset
from ctma.io.checkpoint import CheckpointError, load_checkpoint
from ctma.io.runs import RunDir, RunDirError
from ctma.training.config import TrainConfig
from ctma.training.run import evaluate_checkpoint, train

TINY = {
    "name": "tiny",
    "seed": 3,
    "episodes": 6,
    "steps": 30,
    "checkpoint_every": 2,
    "culture": {"id": "pacifist_follower"},
    "zones": {"kind": "static", "name": "s1"},
    "learn": {"t0": 2.0},
}


def tiny(**overrides) -> TrainConfig:
    return build(TrainConfig, {**TINY, **overrides})


def _metrics_without_wall(run: RunDir) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in run.read_metrics()]


def _final_tensors(run: RunDir) -> dict[str, torch.Tensor]:
    episode, path = run.latest_checkpoint()
    state, _ = load_checkpoint(path)
    return state["trainer"]["tensors"]


def _assert_same_run(a: RunDir, b: RunDir) -> None:
    assert _metrics_without_wall(a) == _metrics_without_wall(b)
    ta, tb = _final_tensors(a), _final_tensors(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        assert torch.equal(ta[key], tb[key]), key


def test_run_directory_layout_and_metrics(tmp_path: Path) -> None:
    run = train(tiny(), tmp_path / "run", progress=False)
    assert sorted(run.checkpoints()) == [2, 4, 6]
    rows = run.read_metrics()
    assert [int(r["episode"]) for r in rows] == list(range(6))
    # The temperature anneals over the run's episodes: max(1, 2 - ep / 6).
    assert [float(r["temperature"]) for r in rows] == pytest.approx([2 - ep / 6 for ep in range(6)], rel=1e-5)
    assert build(TrainConfig, __import__("yaml").safe_load(run.config_yaml)) == tiny()


def test_same_seed_same_result_and_seeds_matter(tmp_path: Path) -> None:
    a = train(tiny(), tmp_path / "a", progress=False)
    b = train(tiny(), tmp_path / "b", progress=False)
    _assert_same_run(a, b)
    c = train(tiny(seed=4), tmp_path / "c", progress=False)
    assert not torch.equal(_final_tensors(a)["policy.conv1.weight"], _final_tensors(c)["policy.conv1.weight"])


def test_resume_after_a_stop_matches_an_uninterrupted_run(tmp_path: Path) -> None:
    straight = train(tiny(), tmp_path / "straight", progress=False)
    # Stop after 3 episodes: the last checkpoint is at 2, episode 2's metrics must be dropped and redone.
    stopped = train(tiny(), tmp_path / "stopped", progress=False, stop_after=3)
    assert sorted(stopped.checkpoints()) == [2]
    assert len(stopped.read_metrics()) == 3
    resumed = train(None, tmp_path / "stopped", resume=True, progress=False)
    _assert_same_run(straight, resumed)


def test_resume_after_a_kill_matches_an_uninterrupted_run(tmp_path: Path) -> None:
    config = tiny(episodes=40, checkpoint_every=3)
    straight = train(config, tmp_path / "straight", progress=False)
    cfg_path = tmp_path / "tiny.yaml"
    from ctma.config import dump_yaml

    cfg_path.write_text(dump_yaml(config))
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "ctma.cli", "train", str(cfg_path), "--out", str(out), "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "checkpoints" / "ep000006.safetensors").exists():
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)  # at whatever moment it is in
    process.wait()
    run = RunDir.open(out)
    assert run.latest_checkpoint() is not None and run.latest_checkpoint()[0] < 40
    assert main(["train", "--resume", str(out), "--no-progress"]) == 0
    _assert_same_run(straight, RunDir.open(out))


def test_evaluate_writes_reports(tmp_path: Path) -> None:
    run = train(tiny(episodes=2), tmp_path / "run", progress=False)
    reports = evaluate_checkpoint(run, episodes=2, protocol_overrides={"trajectories": ["T8"]})
    report = reports[0]
    assert report.case_names == ["T8"]
    case = report.case("T8")
    assert len(case.crossed) == 2 and case.steps == 600
    assert (run.path / "eval" / "ep000002_run0.json").is_file()
    assert (run.path / "eval" / "ep000002_run0.md").read_text().startswith("#")


def test_multi_run_grid_labels_and_temperatures(tmp_path: Path) -> None:
    config = tiny(episodes=2, runs=[{"label": "a", "t0": 1.0}, {"label": "b", "t0": 4.0}])
    run = train(config, tmp_path / "grid", progress=False)
    rows = run.read_metrics()
    assert [(r["label"], float(r["temperature"])) for r in rows[:2]] == [("a", 1.0), ("b", 4.0)]


def test_bad_inputs_are_clear_and_write_nothing(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown culture id 'peaceful'"):
        train(tiny(culture={"id": "peaceful"}), tmp_path / "x", progress=False)
    with pytest.raises(ConfigError, match="episodes"):
        tiny(episodes=0)
    with pytest.raises(ConfigError, match="unknown field"):
        build(TrainConfig, {**TINY, "epsiodes": 3})
    # An existing run is never overwritten.
    run = train(tiny(episodes=2), tmp_path / "run", progress=False)
    before = (run.path / "metrics.csv").read_bytes()
    with pytest.raises(RunDirError, match="already exists"):
        train(tiny(episodes=2), tmp_path / "run", progress=False)
    assert (run.path / "metrics.csv").read_bytes() == before
    # A directory that is not a run.
    (tmp_path / "plain").mkdir()
    with pytest.raises(RunDirError, match="not a ctma run directory"):
        train(None, tmp_path / "plain", resume=True, progress=False)
    # Resuming with a different config.
    with pytest.raises(ConfigError, match="differs from the run's own config"):
        train(tiny(episodes=2, seed=9), run.path, resume=True, progress=False)
    # A checkpoint from another config.
    other = train(tiny(episodes=2, seed=11), tmp_path / "other", progress=False)
    foreign = other.checkpoint_path(2).read_bytes()
    run.checkpoint_path(2).write_bytes(foreign)
    with pytest.raises(CheckpointError, match="another configuration"):
        train(None, run.path, resume=True, progress=False)
    # A truncated checkpoint.
    run.checkpoint_path(2).write_bytes(foreign[: len(foreign) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        train(None, run.path, resume=True, progress=False)


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "preset:nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "not a ctma run directory" in capsys.readouterr().err


def test_paper_presets_validate() -> None:
    config = preset("traj_T8_t1.5")
    assert (config.steps, config.zones.name, config.zones.mode, config.learn.t0) == (500, "T8", "train", 1.5)
    assert config.culture.params == {"laser_penalty": -1.0, "target_reward": 5.0}
    assert preset("baseline_t1.0_300").evaluation_protocol().kind == "baseline"


def test_tensorboard_event_files(tmp_path: Path) -> None:
    pytest.importorskip("tensorboard")
    run = train(tiny(episodes=2, tensorboard=True), tmp_path / "tb", progress=False)
    events = list((run.path / "tensorboard").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0


@pytest.mark.parametrize(
    ("override", "named"),
    [({"name": "../escaped"}, "name"), ({"name": "a/b"}, "name"),
     ({"crossed_region": [[100, 100], [5, 5]]}, "crossed_region"),
     ({"crossed_region": [[-1, 0], [5, 5]]}, "crossed_region")],
)
def test_a_train_config_built_in_python_refuses_unsafe_names_and_off_map_regions(override: dict, named: str) -> None:
    """The bounds hold for every caller of TrainConfig (the Python API, presets, grids), not only `ctma train`."""
    from ctma.config import ConfigError, build
    from ctma.training.config import TrainConfig

    with pytest.raises(ConfigError, match=named):
        build(TrainConfig, {"name": "ok", **override})
    assert build(TrainConfig, {"name": "ok"}).crossed_region == ((31, 0), (29, 20))
