"""The device option: resolving names, training and evaluating on a device, checkpoints across devices.

The GPU tests run whenever torch sees a CUDA device and are skipped (with the reason) otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from ctma.cli import main
from ctma.config import ConfigError, build
from ctma.io.runs import RunDir
from ctma.learn.trainer import MultiRunTrainer
from ctma.training.config import TrainConfig
from ctma.training.run import evaluate_checkpoint, load_trainer, resolve_device, train

HAS_CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not HAS_CUDA, reason="no CUDA GPU visible to torch")
no_cuda = pytest.mark.skipif(HAS_CUDA, reason="checks the error for a missing GPU")

SMALL = {"num_agents": 4}
TINY = {
    "name": "tiny",
    "seed": 3,
    "episodes": 4,
    "steps": 30,
    "checkpoint_every": 2,
    "culture": {"id": "pacifist_follower"},
    "learn": {"t0": 2.0},
    "evaluation": {"episodes": 2},
}


def test_resolve_device_names() -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device(" CPU ") == torch.device("cpu")
    assert resolve_device(torch.device("cpu")) == torch.device("cpu")
    assert resolve_device("auto") == torch.device("cuda" if HAS_CUDA else "cpu")
    assert resolve_device(None) == resolve_device("auto")
    with pytest.raises(ConfigError, match=r"device must be one of auto, cpu, cuda .*got 'tpu'"):
        resolve_device("tpu")
    with pytest.raises(ConfigError, match="CUDA index must be a number"):
        resolve_device("cuda:first")


def test_auto_is_the_cpu_without_a_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    with pytest.raises(ConfigError) as info:
        resolve_device("cuda")
    message = str(info.value)
    assert "\n" not in message and "no CUDA GPU" in message and "--device cpu" in message


@no_cuda
def test_cli_refuses_cuda_without_a_gpu_before_writing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code = main(["train", "preset:baseline_t1.0_300", "--out", str(out), "--device", "cuda", "--no-progress"])
    assert code != 0 and not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("ctma train: error: device 'cuda'") and "no CUDA GPU" in err[-1]


def test_device_is_a_runtime_option_not_part_of_the_config(tmp_path: Path) -> None:
    """Training on an explicit device gives the run of the default, and evaluation takes a device too."""
    config = build(TrainConfig, TINY)
    a = train(config, tmp_path / "a", progress=False)
    b = train(config, tmp_path / "b", progress=False, device="auto" if not HAS_CUDA else "cpu")
    assert a.info["fingerprint"] == b.info["fingerprint"]
    assert [r["crossed_ema"] for r in a.read_metrics()] == [r["crossed_ema"] for r in b.read_metrics()]
    report = evaluate_checkpoint(a, device="cpu", write=False)[0]
    assert report.label.endswith("@4")
    _, trainer, _ = load_trainer(RunDir.open(tmp_path / "a"), device="cpu")
    assert trainer.device == torch.device("cpu") and trainer.policy.device == torch.device("cpu")


def test_trainer_state_is_on_the_cpu() -> None:
    trainer = MultiRunTrainer([1], {"t0": 2.0}, env=SMALL, steps=20, device="cpu")
    trainer.train_episode()
    assert all(t.device.type == "cpu" for t in trainer.state_dict()["tensors"].values())


@needs_cuda
def test_cuda_training_matches_cpu_training_to_rounding() -> None:
    """Same seeds on the GPU and the CPU: the first episode is the same game and the same update."""
    cpu = MultiRunTrainer([4, 5], {"t0": 2.0}, env=SMALL, steps=25, envs_per_run=2, culture="pacifist")
    gpu = MultiRunTrainer(
        [4, 5], {"t0": 2.0}, env=SMALL, steps=25, envs_per_run=2, culture="pacifist", device="cuda"
    )
    assert gpu.policy.device.type == "cuda"
    mine, ref = gpu.train_episode(), cpu.train_episode()
    for a, b in zip(mine, ref, strict=True):
        assert a["env_reward"] == b["env_reward"]
        np.testing.assert_allclose(a["grad_norm"], b["grad_norm"], rtol=1e-3)
    for (_, p), (_, q) in zip(gpu.policy.stacked_parameters(), cpu.policy.stacked_parameters(), strict=True):
        torch.testing.assert_close(p.detach().cpu(), q.detach(), atol=1e-4, rtol=1e-4)


@needs_cuda
def test_checkpoints_move_between_gpu_and_cpu(tmp_path: Path) -> None:
    config = build(TrainConfig, TINY)
    run = train(config, tmp_path / "run", progress=False, stop_after=2, device="cuda")
    # Resume the GPU run on the CPU, then evaluate its last checkpoint on the GPU again.
    train(None, tmp_path / "run", resume=True, progress=False, device="cpu")
    assert sorted(run.checkpoints()) == [2, 4]
    _, on_cpu, _ = load_trainer(run, device="cpu")
    _, on_gpu, _ = load_trainer(run, device="cuda")
    for (_, p), (_, q) in zip(
        on_cpu.policy.stacked_parameters(), on_gpu.policy.stacked_parameters(), strict=True
    ):
        assert torch.equal(p.detach(), q.detach().cpu())
    report = evaluate_checkpoint(run, device="cuda", write=False)[0]
    assert report.label.endswith("@4")
