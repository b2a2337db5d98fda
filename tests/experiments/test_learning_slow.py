"""Proof that learning works: trajectory followers cross clearly more than a baseline of the same budget,
over three training seeds (paired by seed), with a 95 % confidence interval on the difference."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ctma.config import build
from ctma.eval.metrics import mean_ci
from ctma.training.config import TrainConfig
from ctma.training.run import evaluate_checkpoint, train

EPISODES = 300
SEEDS = (1, 2, 3)
EVAL_EPISODES = 10


def _team(name: str, t0: float, culture: str, zones: dict[str, Any]) -> TrainConfig:
    """Three seeds of one team in one process; 500-step episodes for both teams (the same agent-steps)."""
    return build(TrainConfig, {
        "name": name, "episodes": EPISODES, "checkpoint_every": EPISODES, "steps": 500,
        "learn": {"lr": 0.003, "t0": t0}, "culture": {"id": culture}, "zones": zones,
        "runs": [{"label": f"{name}_s{seed}", "seed": seed} for seed in SEEDS],
    })


@pytest.mark.slow
def test_trajectory_followers_cross_more_than_a_baseline_of_the_same_budget(tmp_path: Path) -> None:
    followers = _team("followers", 1.5, "pacifist_follower", {"kind": "trajectory", "name": "T8", "mode": "train"})
    baseline = _team("baseline", 1.0, "pacifist", {"kind": "none"})
    evaluation = {"kind": "followers", "trajectories": ["T8"]}  # the same episodes and zone for both teams
    crossed: dict[str, list[float]] = {}
    for config in (followers, baseline):
        run = train(config, tmp_path / config.name, progress=False)
        reports = evaluate_checkpoint(run, episodes=EVAL_EPISODES, protocol_overrides=evaluation)
        crossed[config.name] = [reports[i].case("T8").crossed_mean for i in range(len(SEEDS))]
    gains = [f - b for f, b in zip(crossed["followers"], crossed["baseline"], strict=True)]
    mean, half = mean_ci(gains)
    # Every seed's followers cross more, and the 95 % CI of the paired gain lies above one agent.
    assert min(gains) > 0 and mean - half >= 1.0, (crossed, mean, half)
