"""Proof that learning works: trajectory followers cross more than a baseline of the same budget, over three
training seeds paired by seed, by a one-sided paired t-test at the 5 % level."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ctma.config import build
from ctma.eval.metrics import t_quantile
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
    gains = np.array(crossed["followers"]) - np.array(crossed["baseline"])
    # Every seed's followers cross more, and the one-sided 95 % lower confidence bound of the mean paired gain
    # is above zero (with three seeds the two-sided interval needs a gain of ~2.5 standard deviations).
    lower = gains.mean() - t_quantile(0.95, len(gains) - 1) * gains.std(ddof=1) / np.sqrt(len(gains))
    assert gains.min() > 0 and lower > 0, (crossed, lower)
