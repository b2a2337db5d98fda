"""The paper's training configurations as named presets (paper Tables 3-5).

The original's training is described in docs/crossing.md, "How the original trained".

* ``baseline_t{T0}_{steps}`` — pacifist culture, no zone, T0 in {1.0, 1.25, 1.5, 2.0, 4.0, 8.0} x the steps of
  Table 3 (300, 600 and, from T0 = 1.5, 1200).
* ``static_{s1|s2|s3}_t{T0}`` — pacifist_follower, a static 5x5 zone at (20, 0) / (20, 1) / (20, 2), 300 steps,
  T0 in {1.5, 2.0} (Table 4).
* ``traj_{T7|T8}_t{T0}`` — pacifist_follower along trajectory T7 (600 steps) or T8 (500 steps) with the training
  durations (100 per waypoint), T0 in {1.5, 2.0} (Table 5).

Every preset trains 3000 episodes with the paper's REINFORCE (Adam lr 1e-3, gamma 0.99, z-scored returns, summed
loss, clip 8000, BatchNorm-as-InstanceNorm with U(0, 1) scale), checkpoints every 500 episodes and is evaluated
with the paper's protocol at the checkpoint's training temperature.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ctma.config import ConfigError, build

if TYPE_CHECKING:
    from ctma.training.config import TrainConfig

BASELINE_GRID: dict[float, tuple[int, ...]] = {
    1.0: (300, 600),
    1.25: (300, 600),
    1.5: (300, 600, 1200),
    2.0: (300, 600, 1200),
    4.0: (300, 600, 1200),
    8.0: (300, 600, 1200),
}
FOLLOWER_T0 = (1.5, 2.0)
STATIC_ZONES = ("s1", "s2", "s3")
TRAJECTORY_STEPS = {"T7": 600, "T8": 500}
EXPERIMENTS = ("baseline", "static", "trajectory")
"""The paper's experiments (Tables 3, 4 and 5), each a set of presets (``ctma reproduce --experiments``)."""

_COMMON: dict[str, Any] = {
    "episodes": 3000,
    "checkpoint_every": 500,
    "learn": {"lr": 1e-3, "gamma": 0.99, "max_grad_norm": 8000.0, "norm": "instance"},
    "env": {"rules": "paper"},
    "eval_temperature": "checkpoint",
}


def _t0_name(t0: float) -> str:
    return f"{t0:g}" if t0 != int(t0) else f"{t0:.1f}"


def _preset_dicts() -> dict[str, dict[str, Any]]:
    presets: dict[str, dict[str, Any]] = {}
    for t0, steps_list in BASELINE_GRID.items():
        for steps in steps_list:
            name = f"baseline_t{_t0_name(t0)}_{steps}"
            presets[name] = {
                **_COMMON, "name": name, "steps": steps,
                "learn": {**_COMMON["learn"], "t0": t0},
                "culture": {"id": "pacifist", "params": {"laser_penalty": -1.0}},
                "zones": {"kind": "none"},
                "evaluation": {"kind": "baseline"},
            }
    follower_culture = {"id": "pacifist_follower", "params": {"laser_penalty": -1.0, "target_reward": 5.0}}
    for zone in STATIC_ZONES:
        for t0 in FOLLOWER_T0:
            name = f"static_{zone}_t{_t0_name(t0)}"
            presets[name] = {
                **_COMMON, "name": name, "steps": 300,
                "learn": {**_COMMON["learn"], "t0": t0},
                "culture": follower_culture,
                "zones": {"kind": "static", "name": zone},
                "evaluation": {"kind": "followers"},
            }
    for trajectory, steps in TRAJECTORY_STEPS.items():
        for t0 in FOLLOWER_T0:
            name = f"traj_{trajectory}_t{_t0_name(t0)}"
            presets[name] = {
                **_COMMON, "name": name, "steps": steps,
                "learn": {**_COMMON["learn"], "t0": t0},
                "culture": follower_culture,
                "zones": {"kind": "trajectory", "name": trajectory, "mode": "train"},
                "evaluation": {"kind": "followers"},
            }
    return presets


PRESETS: dict[str, dict[str, Any]] = _preset_dicts()


def preset_names() -> list[str]:
    """All preset names, in the paper's order."""
    return list(PRESETS)


def preset(name: str, **overrides: Any) -> TrainConfig:
    """The :class:`TrainConfig` of a named preset, with top-level field overrides.

    Raises:
        ConfigError: For an unknown name (the message lists the presets).
    """
    from ctma.training.config import TrainConfig  # imported on use: the plugin registers the presets lightly

    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    return build(TrainConfig, PRESETS[name], **overrides)


def describe(name: str) -> str:
    """The line ``ctma presets`` prints after a preset's name: its steps, culture and zones."""
    data = PRESETS[name]
    return f"{data['steps']} steps, culture {data['culture']['id']}, zones {data['zones']}"


def preset_dict(name: str) -> dict[str, Any]:
    """The raw mapping of a preset (what its YAML file holds)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    return PRESETS[name]
