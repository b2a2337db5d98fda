"""Extending a training run to a larger budget equals a fresh run of that budget, or is refused up front."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from ctma.cli import main
from ctma.config import ConfigError, build
from ctma.io.checkpoint import load_checkpoint
from ctma.io.runs import RunDir
from ctma.training import extend as extend_module
from ctma.training.config import TrainConfig
from ctma.training.extend import extended_config, extension_blocker
from ctma.training.run import can_continue, load_run_config, load_trainer, train

# The temperature baseline's shape (t0 = 1, no zone): its first episodes do not depend on the budget.
FLAT = {
    "name": "flat",
    "seed": 5,
    "episodes": 4,
    "steps": 30,
    "checkpoint_every": 2,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "learn": {"t0": 1.0},
}


def flat(**overrides) -> TrainConfig:
    return build(TrainConfig, {**FLAT, **overrides})


def _rows(run: RunDir) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in run.read_metrics()]


def _assert_same_run(a: RunDir, b: RunDir) -> None:
    assert _rows(a) == _rows(b)
    ta = load_checkpoint(a.latest_checkpoint()[1])[0]["trainer"]
    tb = load_checkpoint(b.latest_checkpoint()[1])[0]["trainer"]
    assert a.latest_checkpoint()[0] == b.latest_checkpoint()[0]
    assert ta["tensors"].keys() == tb["tensors"].keys()
    for key in ta["tensors"]:
        assert torch.equal(ta["tensors"][key], tb["tensors"][key]), key
    assert ta["meta"] == tb["meta"]  # episode, seeds, configs, sampling streams


def _snapshot(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_an_extended_run_is_bit_identical_to_a_fresh_run_of_the_larger_budget(tmp_path: Path) -> None:
    fresh = train(flat(episodes=8), tmp_path / "fresh", progress=False)
    short = train(flat(), tmp_path / "short", progress=False)
    assert short.latest_checkpoint()[0] == 4
    assert can_continue(flat(episodes=8), short.path)
    extended = train(flat(episodes=8), short.path, resume=True, progress=False)
    _assert_same_run(fresh, extended)
    assert load_run_config(extended) == flat(episodes=8)
    info = extended.info
    assert info["fingerprint"] == fresh.info["fingerprint"]
    assert info["extended_from"] == [{"fingerprint": short.info["extended_from"][0]["fingerprint"],
                                      "episodes": 4, "extended_to": 8}]
    # The checkpoints saved before the extension still load, and equal the fresh run's.
    _, before, _ = load_trainer(extended, 4)
    _, fresh_before, _ = load_trainer(fresh, 4)
    tensors, fresh_tensors = before.state_dict()["tensors"], fresh_before.state_dict()["tensors"]
    for key in fresh_tensors:
        assert torch.equal(tensors[key], fresh_tensors[key]), key
    # Resuming the extended run again has nothing to train and changes nothing.
    snapshot = _snapshot(extended.path)
    train(None, extended.path, resume=True, progress=False)
    assert _snapshot(extended.path) == snapshot


def test_the_cli_extends_with_episodes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fresh = train(flat(episodes=6), tmp_path / "fresh", progress=False)
    short = train(flat(), tmp_path / "short", progress=False)
    assert main(["train", "--resume", str(short.path), "--episodes", "6", "--no-progress"]) == 0
    _assert_same_run(fresh, RunDir.open(short.path))
    capsys.readouterr()
    assert main(["train", "--resume", str(short.path), "--episodes", "3", "--no-progress"]) == 2
    assert "--episodes 3 must be at least the run's 6 episodes" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "new"), "--episodes", "3", "flat.yaml"]) == 2
    assert "--set episodes=N" in capsys.readouterr().err


def test_an_annealed_run_or_another_change_is_refused_and_nothing_is_written(tmp_path: Path) -> None:
    annealed = train(flat(learn={"t0": 1.5}), tmp_path / "annealed", progress=False)
    snapshot = _snapshot(annealed.path)
    assert not can_continue(flat(episodes=8, learn={"t0": 1.5}), annealed.path)
    with pytest.raises(ConfigError, match=r"anneals its temperature over the budget \(t0 = 1.5\)"):
        train(flat(episodes=8, learn={"t0": 1.5}), annealed.path, resume=True, progress=False)
    assert _snapshot(annealed.path) == snapshot
    run = train(flat(), tmp_path / "run", progress=False)
    snapshot = _snapshot(run.path)
    with pytest.raises(ConfigError, match="differ in more than `episodes`"):
        train(flat(episodes=8, learn={"t0": 1.0, "lr": 0.01}), run.path, resume=True, progress=False)
    with pytest.raises(ConfigError, match="differ in more than `episodes`"):
        train(flat(episodes=8, seed=6), run.path, resume=True, progress=False)
    assert _snapshot(run.path) == snapshot
    assert extension_blocker(flat(), flat(episodes=3), 4) is not None  # not larger
    assert not can_continue(flat(episodes=8), tmp_path / "missing")


def test_an_explicit_schedule_length_stays_and_a_mixed_grid_extends_only_at_t0_1(tmp_path: Path) -> None:
    # learn.episodes set on its own: the schedule does not follow the budget, so annealing runs extend too.
    pinned = flat(learn={"t0": 1.5, "episodes": 10})
    assert extended_config(pinned, 8).learn.episodes == 10
    assert extension_blocker(pinned, flat(episodes=8, learn={"t0": 1.5, "episodes": 10}), 4) is None
    grid = flat(runs=[{"label": "flat", "t0": 1.0}, {"label": "warm", "t0": 2.0}])
    why = extension_blocker(grid, extended_config(grid, 8), 4)
    assert why is not None and "run 'warm'" in why


def test_a_kill_between_the_marker_and_the_config_is_completed_on_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fresh = train(flat(episodes=6), tmp_path / "fresh", progress=False)
    short = train(flat(), tmp_path / "short", progress=False)
    real_write = extend_module.atomic_write_text

    def die_on_config(path: Path, text: str) -> None:
        if Path(path).name == "config.yaml":
            raise KeyboardInterrupt  # killed after the marker was written
        real_write(path, text)

    monkeypatch.setattr(extend_module, "atomic_write_text", die_on_config)
    with pytest.raises(KeyboardInterrupt):
        train(flat(episodes=6), short.path, resume=True, progress=False)
    monkeypatch.setattr(extend_module, "atomic_write_text", real_write)
    assert json.loads((short.path / "run.json").read_text())["fingerprint"] == fresh.info["fingerprint"]
    assert load_run_config(short).episodes == 4  # the old config is still there
    train(None, short.path, resume=True, progress=False)
    _assert_same_run(fresh, RunDir.open(short.path))


def test_a_run_recorded_by_an_older_version_extends(tmp_path: Path) -> None:
    # Its marker and checkpoints carry the fingerprint computed when they were written, which a later ctma
    # (new config fields with defaults) computes differently: the extension must not depend on them agreeing.
    import yaml

    from ctma.io.checkpoint import config_fingerprint, save_checkpoint

    fresh = train(flat(episodes=6), tmp_path / "fresh", progress=False)
    short = train(flat(), tmp_path / "short", progress=False)
    # As an older ctma wrote it: its config.yaml without a field added since (with its default), and the
    # fingerprint of that config in the marker and the checkpoints.
    stored = yaml.safe_load((short.path / "config.yaml").read_text())
    stored.pop("tensorboard")
    (short.path / "config.yaml").write_text(yaml.safe_dump(stored, sort_keys=False))
    older = config_fingerprint(stored)
    info = short.info
    info["fingerprint"] = older
    (short.path / "run.json").write_text(json.dumps(info))
    for path in short.checkpoints().values():
        state, header = load_checkpoint(path)
        save_checkpoint(path, state, kind=header["kind"], fingerprint=older)
    extended = train(flat(episodes=6), short.path, resume=True, progress=False)
    _assert_same_run(fresh, extended)
    assert extended.info["extended_from"][0]["fingerprint"] == older
