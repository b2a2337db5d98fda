"""Open-loop and waiting leaders: :class:`TrajectoryLeader` plays a segment zone schedule.

A leader's schedule is a list of segments (:class:`~ctma.sims.zones.Segment`): where the zone is (a corner, a
named target the leader resolves — ``goal``, ``spawn`` or one of its ``targets`` —, or a route it plans on its
map), how long it holds (``steps``, ``until``) and whom it waits for (``wait``). A schedule is data, so a person
writes it in YAML and a learned leader may emit it::

    {id: trajectory, name: call, params: {rule: exact, segments: [
        {at: goal, steps: 150},                                              # wait on the goal
        {route: {to: goal, step_cells: 20, include_end: false}, steps: 40},  # lead from the spawn
        {at: goal, steps: 420}]}}                                            # park on the goal

Registered as ``"trajectory"``, the paper's trajectories as ``"paper-T1"`` .. ``"paper-T8"`` (their segments)
and the goal-directed shapes as ``"goal-straight"``, ``"goal-east-then-south"`` and ``"goal-south-then-east"``.

The fields of the older modes — a paper ``preset``, explicit ``waypoints`` with ``durations``, a goal-directed
route (``shape``, ``via``, ``start``, ``step_cells``, ``dwell``, ``final_dwell``) and the late calls
(``hold_goal_until``, ``recall_at``, ``recall_dwell``) — are deprecated: they keep working, each building the
same segments (:func:`legacy_segments`), zone for zone.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel, coerce
from ctma.roles.base import register_role
from ctma.roles.capabilities import PAPER_TRAJECTORIES
from ctma.roles.leaders.base import LeaderBase, LeaderConfig
from ctma.roles.world import Problem
from ctma.sims.paths import PATH_SHAPES, PathShape, plan_route, reachable, shape_via, waypoints_every
from ctma.sims.zones import (
    PAPER_TRAIN_LENGTHS,
    PAPER_TRAJECTORY_NAMES,
    RouteSpec,
    Segment,
    SegmentPlayer,
    SegmentSchedule,
    SegmentScheduleConfig,
    SwitchRule,
    WaypointTrajectory,
    eval_durations,
    resolve_segments,
    train_durations,
)
from ctma.sims.zones import PAPER_TRAJECTORIES as PAPER_CORNERS

LEGACY_FIELDS: tuple[str, ...] = (
    "preset",
    "mode",
    "waypoints",
    "durations",
    "shape",
    "via",
    "start",
    "step_cells",
    "dwell",
    "final_dwell",
    "hold_goal_until",
    "recall_at",
    "recall_dwell",
)
"""The deprecated fields of the older exclusive modes (each config of them builds segments)."""
LATE_CALL_FIELDS: tuple[str, ...] = ("hold_goal_until", "recall_at", "recall_dwell")
"""The deprecated late-call fields (one experiment's knobs); using them warns."""
BUILTIN_TARGETS: tuple[str, ...] = ("goal", "spawn")
"""The targets every grid leader resolves: the problem's goal and the team's spawn."""


class TrajectoryLeaderConfig(LeaderConfig):
    """A segment schedule (``segments``), or — deprecated — one of the older modes that build one.

    ``segments``, ``rule``, ``length``, ``name``, ``size`` (each segment's default), ``goal`` and ``targets``
    (named corners beside ``goal`` and ``spawn``) say everything. The older modes are exclusive: a paper
    ``preset`` (``"T1"`` .. ``"T8"``, ``mode`` eval or train), explicit ``waypoints`` with ``durations``, or
    neither — a goal-directed route: a waypoint every ``step_cells`` cells along a ``shape`` path (bending
    through ``via``) from ``start`` to the goal, each held ``dwell`` steps, the goal ``final_dwell``; with
    ``hold_goal_until`` the zone first waits on the goal until that step, and with ``recall_at`` it leads along
    the route once more from that step, ``recall_dwell`` steps per waypoint. :func:`legacy_segments` gives
    their segments.
    """

    segments: list[Segment] | None = Field(
        None, description="the zone schedule: where, how long, whom it waits for (ctma.sims.zones.Segment)"
    )
    targets: dict[str, tuple[int, int]] = Field(
        default_factory=dict, description="named corners a segment may name beside goal and spawn"
    )
    preset: str | None = Field(None, description="deprecated (use segments): a paper trajectory, T1..T8")
    mode: Literal["eval", "train"] = Field(
        "eval", description="deprecated: preset durations: eval (100, last 400) or train"
    )
    waypoints: list[tuple[int, int]] | None = Field(None, description="deprecated: explicit zone corners")
    durations: list[int] | None = Field(None, description="deprecated: explicit steps per waypoint")
    shape: PathShape = Field("straight", description="deprecated: goal-directed path shape")
    via: list[tuple[int, int]] = Field(
        default_factory=list, description="deprecated: goal-directed: corners to pass through"
    )
    start: tuple[int, int] | None = Field(
        None, description="deprecated: goal-directed: first corner (default: the spawn's)"
    )
    step_cells: int = Field(10, ge=1, description="deprecated: goal-directed: cells between waypoints")
    dwell: int = Field(100, ge=1, description="deprecated: goal-directed: steps at each waypoint but the last")
    final_dwell: int = Field(400, ge=1, description="deprecated: goal-directed: steps at the goal")
    hold_goal_until: int | None = Field(
        None,
        ge=1,
        description="deprecated (a first segment {at: goal, steps: N}): goal-directed: park the zone on the goal "
        "until this step, then lead from the start along the route (a late call to cross)",
    )
    recall_at: int | None = Field(
        None,
        ge=1,
        description="deprecated (a segment {at: goal, until: N} and the route again): goal-directed, with "
        "hold_goal_until: back on the goal after the first lead, lead along the route again from this step",
    )
    recall_dwell: int | None = Field(
        None, ge=1, description="deprecated: steps at each waypoint of the second lead (default: dwell)"
    )
    rule: SwitchRule = Field("paper", description="how `steps` count: paper (the original's rule) or exact")
    length: int | None = Field(None, ge=1, description="episode length override")
    name: str | None = Field(None, description="a label for reports")

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, preset: str | None) -> str | None:
        if preset is None:
            return None
        key = preset.strip().upper()
        if key not in PAPER_TRAJECTORY_NAMES:
            raise ValueError(f"unknown trajectory preset {preset!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}")
        return key

    @field_validator("targets")
    @classmethod
    def _own_names(cls, targets: dict[str, tuple[int, int]]) -> dict[str, tuple[int, int]]:
        clash = sorted(set(targets) & {*BUILTIN_TARGETS, "none"})
        if clash:
            raise ValueError(f"targets must not redefine {clash}: goal, spawn and none are built in")
        return targets

    @model_validator(mode="after")
    def _one_source(self) -> TrajectoryLeaderConfig:
        legacy = sorted(set(LEGACY_FIELDS) & self.model_fields_set)
        if self.segments is not None:
            if legacy:
                raise ValueError(f"give `segments` or the deprecated fields {legacy}, not both")
            if not self.segments:
                raise ValueError("segments must not be empty")
            bad = [s.route.shape for s in self.segments if s.route is not None and s.route.shape not in PATH_SHAPES]
            if bad:
                raise ValueError(f"unknown route shape {bad[0]!r}; allowed: {', '.join(PATH_SHAPES)}")
            return self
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
            raise ValueError(
                f"recall_at ({self.recall_at}) must not come before hold_goal_until ({self.hold_goal_until})"
            )
        late = sorted(set(LATE_CALL_FIELDS) & self.model_fields_set)
        if late:
            warnings.warn(
                f"the trajectory leader's {late} are deprecated: write the calls as `segments` "
                "(ctma.roles.leaders.trajectory.legacy_segments gives them)",
                DeprecationWarning,
                stacklevel=2,
            )
        return self

    def schedule(self) -> SegmentScheduleConfig:
        """The segment schedule this config plays (the deprecated modes' through :func:`legacy_segments`)."""
        if self.segments is None:
            return legacy_segments(self)
        return SegmentScheduleConfig(
            segments=self.segments,
            size=self.size,
            rule=self.rule,
            length=self.length,
            name=self.name or "segments",
        )


def legacy_segments(config: TrajectoryLeaderConfig | Mapping[str, Any]) -> SegmentScheduleConfig:
    """The segments of a config in one of the deprecated modes (the same zones at every step).

    * a preset: one segment per waypoint of the paper's trajectory, held its ``mode``'s durations;
    * explicit waypoints: one segment each, held its duration;
    * goal-directed: the route (``include_end: false``) held ``dwell`` per waypoint, then the goal
      ``final_dwell``; ``hold_goal_until`` first holds the goal that long; ``recall_at`` holds the goal after
      the first lead until that step and leads along the route again, ``recall_dwell`` per waypoint.

    Args:
        config: A :class:`TrajectoryLeaderConfig` (or its fields) without ``segments``.

    Raises:
        ConfigError: If the config already has segments.
    """
    cfg = coerce(TrajectoryLeaderConfig, config, what="a trajectory leader config")
    if cfg.segments is not None:
        raise ConfigError("this config already has segments; legacy_segments converts the deprecated modes")
    common: dict[str, Any] = {"size": cfg.size, "rule": cfg.rule, "length": cfg.length}
    if cfg.preset is not None:
        corners = PAPER_CORNERS[cfg.preset]
        if cfg.mode == "eval":
            durations = eval_durations(len(corners))
            length = cfg.length
        else:
            durations = train_durations(len(corners))
            length = cfg.length if cfg.length is not None else PAPER_TRAIN_LENGTHS.get(cfg.preset, sum(durations))
        segments = [Segment(at=c, steps=d) for c, d in zip(corners, durations, strict=True)]
        return SegmentScheduleConfig(segments=segments, name=cfg.preset, **{**common, "length": length})
    if cfg.waypoints is not None:
        assert cfg.durations is not None  # checked by the config
        segments = [Segment(at=c, steps=d) for c, d in zip(cfg.waypoints, cfg.durations, strict=True)]
        return SegmentScheduleConfig(segments=segments, name=cfg.name or "trajectory", **common)
    route = RouteSpec(
        to="goal",
        start=cfg.start if cfg.start is not None else "spawn",
        step_cells=cfg.step_cells,
        shape=cfg.shape,
        via=list(cfg.via),
        include_end=False,
        blocked="straight",
    )
    segments = []
    if cfg.hold_goal_until is not None:
        segments.append(Segment(at="goal", steps=cfg.hold_goal_until))
    segments.append(Segment(route=route, steps=cfg.dwell))
    if cfg.recall_at is not None and cfg.recall_at != cfg.hold_goal_until:  # a recall at the call is one call
        segments.append(Segment(at="goal", until=cfg.recall_at))
        segments.append(Segment(route=route, steps=cfg.recall_dwell or cfg.dwell))
    segments.append(Segment(at="goal", steps=cfg.final_dwell))
    return SegmentScheduleConfig(segments=segments, name=cfg.name or f"goal-{cfg.shape}", **common)


def segment_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """A trajectory leader's params with the deprecated fields replaced by their segments (JSON-ready): how
    a config of the older modes is rewritten."""
    cfg = coerce(TrajectoryLeaderConfig, dict(params), what="a trajectory leader config")
    schedule = cfg.schedule()
    kept = {k: v for k, v in dict(params).items() if k not in LEGACY_FIELDS}
    dumped = schedule.model_dump(mode="json", exclude_defaults=True)
    kept["segments"] = [
        Segment.model_validate(s).model_dump(mode="json", exclude_defaults=True) for s in dumped["segments"]
    ]
    if "length" in dumped:
        kept["length"] = dumped["length"]
    if "name" not in kept:  # the label the deprecated mode gave its schedule (a preset's name, goal-<shape>...)
        kept["name"] = schedule.name
    return kept


def paper_segments(name: str) -> list[dict[str, Any]]:
    """The segments of the paper's trajectory ``name`` with the evaluation durations (100 steps per waypoint,
    400 for the last), JSON-ready."""
    return [
        s.model_dump(mode="json", exclude_defaults=True)
        for s in legacy_segments(TrajectoryLeaderConfig(preset=name)).segments
    ]


@register_role("leader", "trajectory", description="a segment schedule: where, how long, whom it waits for")
class TrajectoryLeader(LeaderBase):
    """A leader playing a segment zone schedule (:class:`~ctma.sims.zones.SegmentSchedule`) in every env.

    A schedule whose segments all hold a number of steps is open loop: every env shows the same zone at a frame
    and :attr:`trajectory` is its :class:`~ctma.sims.zones.WaypointTrajectory` (when every segment has a zone of
    one size). A schedule that waits for followers is closed loop: each env moves on when its own followers
    are with the zone, so call :meth:`zone_array` once per frame, in order.

    Named targets resolve on the leader's map: ``goal`` (the problem's goal, or ``config.goal``), ``spawn`` (the
    team's spawn) and ``config.targets``; a subclass adds its own by overriding :meth:`target_corners`.

    Examples:
        >>> leader = TrajectoryLeader(segments=[{"at": [15, 0], "steps": 100}, {"at": "goal", "steps": 400}])
        >>> leader.reset(Problem(goal=(54, 4)), env_config=CrossingConfig()); leader.zones(150)  # doctest: +SKIP
        [((54, 4), (5, 5))]
    """

    Config = TrajectoryLeaderConfig
    config: TrajectoryLeaderConfig

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.schedule_config: SegmentScheduleConfig = self.config.schedule()
        self.closed_loop = self.schedule_config.closed_loop  # type: ignore[misc]  # this config's, not the class's
        self.schedule: SegmentSchedule | None = None
        self.trajectory: WaypointTrajectory | None = None
        self._player: SegmentPlayer | None = None
        self._num_agents: int | None = None
        self._team: list[int] | None = None
        if not _needs_map(self.schedule_config):  # corners only: known before any map
            self._set_schedule(resolve_segments(self.schedule_config))

    def requirements(self) -> dict[str, str]:
        """The map; the paper's trajectory also needs the paper's trajectories to lie on it."""
        needs = super().requirements()
        name = paper_trajectory_of(self.schedule_config)
        if name is not None:
            needs[PAPER_TRAJECTORIES] = f"its preset {name}"
        return needs

    def check_game(self, game: Any) -> None:
        """Refuse a schedule the game's map cannot hold, before anything is played (the pipeline calls this before
        step 1, with the actual game): a zone off the map, an unknown target, a route that walls cut off, a wait
        for more followers than the game has.

        The goal is the strategist's (known at :meth:`reset`); without ``config.goal`` the segments that name it
        are checked then, and an ``until`` after them too.

        Raises:
            ConfigError: In one line, naming the segment.
        """
        if getattr(game, "grid", None) is None:  # a game without a grid map is its own to check
            return
        fields = self.config.model_dump(exclude_unset=True)  # a subclass's own fields are its own to check
        probe = TrajectoryLeader({k: v for k, v in fields.items() if k in TrajectoryLeaderConfig.model_fields})
        probe.prepare(None, game)
        schedule = self.schedule_config
        if probe.goal is None and _names_goal(schedule):
            kept, after_route = [], False
            for segment in schedule.segments:  # a route to the goal holds for steps only the goal says
                kept.append(_goal_free(segment, keep_until=not after_route))
                after_route |= segment.route is not None and _names_goal(
                    schedule.model_copy(update={"segments": [segment]})
                )
            schedule = schedule.model_copy(update={"segments": kept})
        resolve_segments(schedule, probe, num_agents=probe._num_agents)

    # ------------------------------------------------------------------ the resolver of targets and routes

    @property
    def width(self) -> int:
        """The map's width (a :class:`~ctma.sims.zones.TargetResolver`)."""
        assert self.leader_map is not None
        return self.leader_map.width

    @property
    def height(self) -> int:
        """The map's height."""
        assert self.leader_map is not None
        return self.leader_map.height

    def target_corners(self, size: tuple[int, int]) -> dict[str, Any]:
        """The named targets for zones of ``size``: each a corner, or a callable giving it (resolved only when
        a segment names it, so that e.g. a schedule without ``goal`` needs no goal)."""
        assert self.leader_map is not None
        leader_map = self.leader_map
        named: dict[str, Any] = {
            "goal": lambda: (
                leader_map.fit_corner(self.goal_corner(), size) if size != self.zone_size else self.goal_corner()
            ),
            "spawn": leader_map.spawn_corner(size),
        }
        named.update({name: leader_map.fit_corner(corner, size) for name, corner in self.config.targets.items()})
        return named

    def target(self, name: str, size: tuple[int, int]) -> tuple[int, int]:
        """The corner of the target ``name`` for a zone of ``size``.

        Raises:
            ConfigError: For an unknown name (listing the known ones), or ``goal`` without a goal.
        """
        named = self.target_corners(size)
        if name not in named:
            raise ConfigError(f"unknown zone target {name!r}; known: {', '.join(named)}, none, or a corner [x, y]")
        corner = named[name]
        return tuple(corner() if callable(corner) else corner)  # type: ignore[return-value]

    def fit(self, corner: tuple[int, int], size: tuple[int, int]) -> tuple[int, int]:
        """``corner`` moved the least so that a zone of ``size`` lies on the map."""
        assert self.leader_map is not None
        return self.leader_map.fit_corner(corner, size)

    def route(
        self, start: tuple[int, int], end: tuple[int, int], size: tuple[int, int], spec: RouteSpec
    ) -> list[tuple[int, int]]:
        """The route's waypoints on the leader's map: every ``spec.step_cells`` cells and every bend, around walls.

        Raises:
            ConfigError: When walls cut the zone's centre at ``end`` off from its centre at ``start`` and
                ``spec.blocked`` is ``"refuse"``.
        """
        assert self.leader_map is not None
        if spec.blocked == "refuse":
            self._check_reachable(start, end, size)
        via = list(spec.via) or shape_via(start, end, spec.shape)  # type: ignore[arg-type]
        route = plan_route(start, end, self.leader_map, size, via=via)
        return waypoints_every(route.path, spec.step_cells, route.bends)

    def _check_reachable(self, start: tuple[int, int], end: tuple[int, int], size: tuple[int, int]) -> None:
        assert self.leader_map is not None
        half = (size[0] // 2, size[1] // 2)
        a = (start[0] + half[0], start[1] + half[1])
        b = (end[0] + half[0], end[1] + half[1])
        if not reachable(self.leader_map.walls, a)[b]:
            raise ConfigError(
                f"no path for the zone from {start} to {end} on the {self.width}x{self.height} map: walls cut it "
                "off; give a target the team can reach, or route `blocked: straight` to fly over the walls"
            )

    # ------------------------------------------------------------------ episodes

    def prepare(self, problem: Problem | None, env_config: Any) -> None:
        """The map and the goal (:meth:`LeaderBase.prepare`), and the team's agents a wait counts."""
        super().prepare(problem, env_config)
        if env_config is not None:
            self._num_agents = int(getattr(env_config, "num_agents", 0)) or None
            team_of = getattr(env_config, "team_of", None)
            self._team = None if team_of is None else [i for i, t in enumerate(team_of) if t == 0]

    def begin_episodes(self) -> None:
        """Resolve the schedule on the map (targets, routes), check it and start every env's first segment."""
        assert self.leader_map is not None
        schedule = resolve_segments(self.schedule_config, self, num_agents=self._num_agents, check_map=False)
        self._set_schedule(schedule)
        if self.trajectory is not None:  # the trajectory's own message names its waypoint and size
            self.trajectory.validate(self.width, self.height)
        schedule.validate(self.width, self.height)
        self._player = schedule.player(self.num_envs, self._team) if self.closed_loop else None

    def _set_schedule(self, schedule: SegmentSchedule) -> None:
        self.schedule = schedule
        self.trajectory = _as_trajectory(schedule)

    @property
    def length(self) -> int | None:
        """The episode length the schedule implies (known after :meth:`reset` for one with named targets)."""
        source = self.trajectory if self.trajectory is not None else self.schedule
        return None if source is None else source.length

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """The schedule's zone rows at ``frame``: the same in every env when it is timed, else each env's."""
        if self._player is not None:
            return self._player(frame, events)
        # a timed schedule's trajectory gives its zones; a subclass may also have planned one of its own
        source = self.trajectory if self.trajectory is not None else self.schedule
        assert source is not None
        zone = source.zone_at(frame)
        row = [0, 0, 0, 0] if zone is None else [*zone[0], *zone[1]]
        return np.tile(np.array(row, dtype=np.int64), (self.num_envs, 1))


def _needs_map(schedule: SegmentScheduleConfig) -> bool:
    """Whether a segment names a target or a route (resolved on a map) rather than a corner or no zone."""
    return any(
        s.route is not None or (isinstance(s.at, str) and s.at.strip().lower() != "none") for s in schedule.segments
    )


def _is_goal(where: Any) -> bool:
    return isinstance(where, str) and where.strip() == "goal"


def _names_goal(schedule: SegmentScheduleConfig) -> bool:
    """Whether a segment of the schedule is at the goal or routes from or to it."""
    return any(
        _is_goal(s.at) or (s.route is not None and (_is_goal(s.route.to) or _is_goal(s.route.start)))
        for s in schedule.segments
    )


def _goal_free(segment: Segment, keep_until: bool) -> Segment:
    """``segment`` as far as it can be checked without the goal: no zone where it needs the goal, and held by
    steps instead of ``until`` unless ``keep_until`` (after a route to the goal the steps before it are unknown)."""
    hold: dict[str, Any] = (
        {"until": segment.until, "steps": segment.steps}
        if keep_until
        else {"until": None, "steps": segment.steps or (None if segment.wait else 1)}
    )
    route = segment.route
    if _is_goal(segment.at) or (route is not None and (_is_goal(route.to) or _is_goal(route.start))):
        return Segment(at="none", size=segment.size, wait=segment.wait, **hold)
    return segment.model_copy(update=hold)


def _as_trajectory(schedule: SegmentSchedule) -> WaypointTrajectory | None:
    """The :class:`WaypointTrajectory` of a timed schedule with one zone size and a zone in every segment."""
    zones = schedule.zones_list
    if not schedule.timed or any(z is None for z in zones) or schedule.segments[-1].steps is None:
        return None
    sizes = {z[1] for z in zones if z is not None}
    if len(sizes) != 1:
        return None
    return WaypointTrajectory(
        [z[0] for z in zones if z is not None],
        [int(s.steps) for s in schedule.segments],  # type: ignore[arg-type]
        size=sizes.pop(),
        name=schedule.name,
        length=schedule.length,
        rule=schedule.rule,
    )


def paper_trajectory_of(schedule: SegmentScheduleConfig) -> str | None:
    """The paper trajectory (``"T1"`` .. ``"T8"``) whose corners a schedule's segments are, in order, else
    ``None``."""
    corners = [s.at for s in schedule.segments]
    if any(not isinstance(c, tuple) for c in corners):
        return None
    for name, paper in PAPER_CORNERS.items():
        if tuple(corners) == paper:
            return name
    return None


for _name in PAPER_TRAJECTORY_NAMES:
    registry.register(
        "leader",
        f"paper-{_name}",
        TrajectoryLeader,
        description=f"the paper's trajectory {_name}",
        segments=paper_segments(_name),
        name=_name,
    )
for _shape in PATH_SHAPES:
    registry.register(
        "leader",
        f"goal-{_shape.replace('_', '-')}",
        TrajectoryLeader,
        description=f"waypoints every 10 cells along a {_shape.replace('_', ' ')} path to the goal",
        shape=_shape,
    )

__all__ = [
    "BUILTIN_TARGETS",
    "LATE_CALL_FIELDS",
    "LEGACY_FIELDS",
    "TrajectoryLeader",
    "TrajectoryLeaderConfig",
    "legacy_segments",
    "paper_segments",
    "paper_trajectory_of",
    "segment_params",
]
