"""Proof that learning works: trajectory followers cross clearly more than a baseline of the same budget."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma.config import build
from ctma.experiments.config import TrainConfig
from ctma.experiments.train import evaluate_checkpoint, train

EPISODES = 200
COMMON = {"episodes": EPISODES, "checkpoint_every": EPISODES, "seed": 1, "learn": {"lr": 0.003}}


@pytest.mark.slow
def test_trajectory_followers_cross_more_than_a_baseline_of_the_same_budget(tmp_path: Path) -> None:
    followers = build(TrainConfig, {
        **COMMON, "name": "followers", "steps": 500, "learn": {**COMMON["learn"], "t0": 1.5},
        "culture": {"id": "pacifist_follower"}, "zones": {"kind": "trajectory", "name": "T8", "mode": "train"},
    })
    # Same agent-steps for the baseline: 200 episodes of 500 steps, no zone, the pacifist culture.
    baseline = build(TrainConfig, {
        **COMMON, "name": "baseline", "steps": 500, "learn": {**COMMON["learn"], "t0": 1.0},
        "culture": {"id": "pacifist"}, "zones": {"kind": "none"},
    })
    evaluation = {"kind": "followers", "trajectories": ["T8"]}  # the same episodes for both teams
    crossed = {}
    for config in (followers, baseline):
        run = train(config, tmp_path / config.name, progress=False)
        report = evaluate_checkpoint(run, episodes=10, protocol_overrides=evaluation)[0]
        crossed[config.name] = report.case("T8").crossed_mean
    assert crossed["followers"] >= crossed["baseline"] + 1.5, crossed
