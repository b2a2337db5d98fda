"""Open-loop leaders: :class:`TrajectoryLeader` moves the zone along waypoints with dwell times.

Registered as ``"trajectory"``, the paper's presets as ``"paper-T1"`` .. ``"paper-T8"`` and the goal-directed
shapes as ``"goal-straight"``, ``"goal-east-then-south"`` and ``"goal-south-then-east"``. Goal-directed
trajectories put a waypoint every ``step_cells`` cells along a route from the spawn to the goal
(:func:`~ctma.sims.paths.plan_route`) and end on the goal.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles.base import register_role
from ctma.roles.capabilities import PAPER_TRAJECTORIES
from ctma.roles.leaders.base import LeaderBase, LeaderConfig
from ctma.sims.paths import PATH_SHAPES, PathShape, plan_route, shape_via, waypoints_every
from ctma.sims.zones import PAPER_TRAJECTORY_NAMES, SwitchRule, WaypointTrajectory, paper_trajectory


class TrajectoryLeaderConfig(LeaderConfig):
    """A waypoint trajectory: a paper preset, explicit waypoints, or a path toward the goal.

    Exactly one source: ``preset`` (``"T1"`` .. ``"T8"``), ``waypoints`` (with ``durations``), or neither —
    then the trajectory is goal-directed: a waypoint every ``step_cells`` cells along a ``shape`` path
    (bending through ``via``) from ``start`` to the goal, each held ``dwell`` steps, the goal ``final_dwell``;
    with ``hold_goal_until`` the zone first waits on the goal until that step, and with ``recall_at`` it leads
    along the route once more from that step (a second call, for the agents a handoff team kept at home),
    ``recall_dwell`` steps per waypoint.
    """

    preset: str | None = Field(None, description="a paper trajectory, T1..T8")
    mode: Literal["eval", "train"] = Field(
        "eval", description="preset durations: eval (100, last 400) or train"
    )
    waypoints: list[tuple[int, int]] | None = Field(None, description="explicit zone corners")
    durations: list[int] | None = Field(None, description="explicit steps per waypoint")
    shape: PathShape = Field("straight", description="goal-directed path shape")
    via: list[tuple[int, int]] = Field(
        default_factory=list, description="goal-directed: corners to pass through"
    )
    start: tuple[int, int] | None = Field(
        None, description="goal-directed: first corner (default: the spawn's)"
    )
    step_cells: int = Field(10, ge=1, description="goal-directed: cells between waypoints")
    dwell: int = Field(100, ge=1, description="goal-directed: steps at each waypoint but the last")
    final_dwell: int = Field(400, ge=1, description="goal-directed: steps at the goal")
    hold_goal_until: int | None = Field(
        None,
        ge=1,
        description="goal-directed: park the zone on the goal from the start until this step, then lead from "
        "the start along the route (a late call to cross)",
    )
    recall_at: int | None = Field(
        None,
        ge=1,
        description="goal-directed, with hold_goal_until: back on the goal after the first lead, the zone leads "
        "from the start along the route again from this step (a second call)",
    )
    recall_dwell: int | None = Field(
        None, ge=1, description="goal-directed: steps at each waypoint of the second lead (default: dwell)"
    )
    rule: SwitchRule = Field("paper", description="waypoint switching rule (see ctma.sims.zones)")
    length: int | None = Field(None, ge=1, description="episode length override")
    name: str | None = Field(None, description="a label for reports")

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, preset: str | None) -> str | None:
        if preset is None:
            return None
        key = preset.strip().upper()
        if key not in PAPER_TRAJECTORY_NAMES:
            raise ValueError(
                f"unknown trajectory preset {preset!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}"
            )
        return key

    @model_validator(mode="after")
    def _one_source(self) -> TrajectoryLeaderConfig:
        if self.preset is not None and self.waypoints is not None:
            raise ValueError("give either a preset or waypoints, not both")
        if self.waypoints is not None:
            if not self.waypoints:
                raise ValueError("waypoints must not be empty")
            if self.durations is None or len(self.durations) != len(self.waypoints):
                raise ValueError("explicit waypoints need one duration each")
        elif self.durations is not None:
            raise ValueError("durations go with explicit waypoints")
        if self.hold_goal_until is not None and (self.preset is not None or self.waypoints is not None):
            raise ValueError("hold_goal_until goes with a goal-directed trajectory (no preset, no waypoints)")
        if self.recall_at is not None and self.hold_goal_until is None:
            raise ValueError("recall_at goes with hold_goal_until (a second call after the first)")
        if self.recall_at is not None and self.hold_goal_until is not None and self.recall_at < self.hold_goal_until:
            raise ValueError(f"recall_at ({self.recall_at}) must not come before hold_goal_until "
                             f"({self.hold_goal_until})")
        return self


@register_role(
    "leader", "trajectory", description="waypoints and dwell times (paper presets or toward the goal)"
)
class TrajectoryLeader(LeaderBase):
    """An open-loop leader: the zone follows a :class:`~ctma.sims.zones.WaypointTrajectory` in every env.

    Examples:
        >>> leader = TrajectoryLeader(preset="T8")
        >>> leader.reset(num_envs=2, env_config=CrossingConfig()); leader.zones(199)   # doctest: +SKIP
        [((55, 5), (5, 5)), ((55, 5), (5, 5))]
        >>> leader = TrajectoryLeader(shape="east_then_south", goal=(54, 4))
        >>> leader.reset(env_config=CrossingConfig()); leader.trajectory.waypoints[-1]  # doctest: +SKIP
        (54, 4)
    """

    Config = TrajectoryLeaderConfig

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.trajectory: WaypointTrajectory | None = None
        if self.config.preset is not None or self.config.waypoints is not None:
            self.trajectory = self._fixed_trajectory()

    def requirements(self) -> dict[str, str]:
        """The map; a paper preset also needs the paper's trajectories to lie on it."""
        needs = super().requirements()
        if self.config.preset is not None:
            needs[PAPER_TRAJECTORIES] = f"its preset {self.config.preset}"
        return needs

    def _fixed_trajectory(self) -> WaypointTrajectory:
        cfg = self.config
        if cfg.preset is not None:
            return paper_trajectory(cfg.preset, mode=cfg.mode, length=cfg.length, rule=cfg.rule)
        return WaypointTrajectory(
            cfg.waypoints,
            cfg.durations,
            size=cfg.size,
            name=cfg.name or "trajectory",
            length=cfg.length,
            rule=cfg.rule,
        )

    def begin_episodes(self) -> None:
        """Build the trajectory: the fixed one (checked against the map), or a route to the goal."""
        assert self.leader_map is not None
        cfg = self.config
        if cfg.preset is not None or cfg.waypoints is not None:
            self.trajectory = self._fixed_trajectory()
            self.trajectory.validate(self.leader_map.width, self.leader_map.height)
            return
        goal = self.goal_corner()
        start = (
            self.leader_map.fit_corner(cfg.start, cfg.size)
            if cfg.start
            else self.leader_map.spawn_corner(cfg.size)
        )
        via = list(cfg.via) or shape_via(start, goal, cfg.shape)
        route = plan_route(start, goal, self.leader_map, cfg.size, via=via)
        points = waypoints_every(route.path, cfg.step_cells, route.bends)
        durations = [cfg.dwell] * (len(points) - 1) + [cfg.final_dwell]
        if cfg.recall_at is not None and cfg.recall_at != cfg.hold_goal_until:
            points, durations = self._with_recall(points, durations)
        if cfg.hold_goal_until is not None:
            points, durations = [goal, *points], [cfg.hold_goal_until, *durations]
        self.trajectory = WaypointTrajectory(
            points,
            durations,
            size=cfg.size,
            name=cfg.name or f"goal-{cfg.shape}",
            length=cfg.length,
            rule=cfg.rule,
        )

    def _with_recall(
        self, points: list[tuple[int, int]], durations: list[int]
    ) -> tuple[list[tuple[int, int]], list[int]]:
        """The route led twice: the first lead, the goal held until ``recall_at``, the route again at
        ``recall_dwell`` per waypoint, the goal for ``final_dwell``. A recall at the first call is one call."""
        cfg = self.config
        assert cfg.recall_at is not None and cfg.hold_goal_until is not None  # checked by the config
        first_lead = sum(durations[:-1])
        wait = cfg.recall_at - cfg.hold_goal_until - first_lead
        if wait < 1:
            raise ConfigError(
                f"leader {cfg.name or 'trajectory'}: recall_at {cfg.recall_at} comes before the first lead reaches "
                f"the goal (step {cfg.hold_goal_until + first_lead}); allowed: recall_at == hold_goal_until (one "
                f"call) or > {cfg.hold_goal_until + first_lead}"
            )
        again = [cfg.recall_dwell or cfg.dwell] * (len(points) - 1)
        return [*points, *points], [*durations[:-1], wait, *again, cfg.final_dwell]

    @property
    def length(self) -> int | None:
        """The episode length the trajectory implies (known after :meth:`reset` for goal-directed ones)."""
        return None if self.trajectory is None else self.trajectory.length

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """The trajectory's zone at ``frame``, the same in every env."""
        assert self.trajectory is not None
        (x, y), (w, h) = self.trajectory.zone_at(frame)  # type: ignore[misc]
        return np.tile(np.array([x, y, w, h], dtype=np.int64), (self.num_envs, 1))


for _name in PAPER_TRAJECTORY_NAMES:
    registry.register(
        "leader",
        f"paper-{_name}",
        TrajectoryLeader,
        description=f"the paper's trajectory {_name}",
        preset=_name,
    )
for _shape in PATH_SHAPES:
    registry.register(
        "leader",
        f"goal-{_shape.replace('_', '-')}",
        TrajectoryLeader,
        description=f"waypoints every 10 cells along a {_shape.replace('_', ' ')} path to the goal",
        shape=_shape,
    )
