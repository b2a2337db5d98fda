"""Target-zone schedules: which zone a team's leader shows before each step of an episode.

A schedule answers :meth:`ZoneSchedule.zone_at` ``(frame)``: the zone to set *before* step ``frame``
(0-based) is taken; ``zone_at(0)`` is the zone set right after reset. :attr:`ZoneSchedule.length` is the
episode length the schedule implies, or ``None`` when it implies none.

Kinds:

* :class:`NoZone` — no target zone (the baseline).
* :class:`StaticZone` — one fixed zone (the paper's static follower training: s1, s2, s3).
* :class:`WaypointTrajectory` — a sequence of zones with dwell times, switched by the paper's rule.
* :class:`SegmentSchedule` — a list of segments (:class:`Segment`: where the zone is, how long it holds, whom it
  waits for), the schedule a leader plays (:class:`SegmentScheduleConfig`, resolved on a map by
  :func:`resolve_segments`, played in E envs by :class:`SegmentPlayer`). A timed one (every segment held a
  number of steps) is open loop like the kinds above; one that waits for followers reads each step's events.

The paper's rule (docs/crossing.md, "The paper's zones and trajectories"): at the start of frame f, before
actions are chosen, if (f + 1) is a multiple of the *current* waypoint's duration, the next waypoint (if any)
becomes current. With 100-step
durations waypoint 0 is active for frames 0..98, every middle waypoint for exactly 100 frames and the last
from frame 100 (n - 1) - 1 to the end. ``rule="exact"`` is a clean alternative: waypoint i is active for
exactly ``durations[i]`` frames (the last to the end of the episode).

The 8 trajectories of the paper are :data:`PAPER_TRAJECTORIES`; :func:`paper_trajectory` gives them with
the evaluation durations (100 per waypoint, 400 for the last: 900 / 700 / 600 steps) or the training ones
(100 each; the paper trained T7 for 600 steps and T8 for 500).
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, StrictModel, coerce
from ctma.sims.protocol import Zone, check_zone, row_of_zone

ZONE_SIZE = (5, 5)
"""The size (w, h) of every zone in the paper."""


def check_zone_size(size: tuple[int, int]) -> tuple[int, int]:
    """``size`` (w, h) if both are >= 1 (a field validator for every config with a zone size).

    Raises:
        ValueError: Naming the size given.
    """
    if size[0] < 1 or size[1] < 1:
        raise ValueError(f"size must be >= 1 in both dimensions, got {size}")
    return size


PAPER_TRAJECTORIES: dict[str, tuple[tuple[int, int], ...]] = {
    "T1": ((10, 3), (20, 5), (30, 5), (40, 5), (50, 5), (55, 5)),
    "T2": ((10, 0), (20, 0), (30, 0), (40, 3), (50, 5), (55, 5)),
    "T3": ((10, 0), (20, 1), (30, 2), (40, 3), (50, 5), (55, 5)),
    "T4": ((10, 5), (20, 10), (30, 2), (40, 10), (50, 2), (55, 5)),
    "T5": ((15, 3), (30, 5), (45, 5), (55, 5)),
    "T6": ((15, 0), (30, 0), (45, 5), (55, 5)),
    "T7": ((15, 0), (30, 2), (45, 5), (55, 5)),
    "T8": ((15, 0), (35, 2), (55, 5)),
}
"""The paper's trajectories: north-west corners of 5x5 zones in map coordinates.

See docs/crossing.md, "The paper's zones and trajectories".
"""

PAPER_TRAJECTORY_NAMES: tuple[str, ...] = tuple(PAPER_TRAJECTORIES)

TRAJECTORY_DESCRIPTIONS: dict[str, str] = {
    "T1": "south-east",
    "T2": "east-south",
    "T3": "slanted",
    "T4": "zig-zag",
    "T5": "short south-east",
    "T6": "short east-south",
    "T7": "short slanted",
    "T8": "super-short",
}

STATIC_ZONES: dict[str, Zone] = {
    "s1": ((20, 0), ZONE_SIZE),
    "s2": ((20, 1), ZONE_SIZE),
    "s3": ((20, 2), ZONE_SIZE),
}
"""The paper's static training zones (docs/crossing.md, "The paper's zones and trajectories")."""

PACE = 100
"""Steps per waypoint in the paper (training and evaluation), except the last in evaluation."""
LAST_EVAL_DURATION = 400
"""Duration of the last waypoint in the paper's evaluation."""
PAPER_TRAIN_LENGTHS: dict[str, int] = {"T7": 600, "T8": 500}
"""Episode lengths of the paper's trajectory training runs."""

ScheduleMode = Literal["eval", "train"]
SwitchRule = Literal["paper", "exact"]


class ZoneSchedule(ABC):
    """A target-zone schedule over the frames of one episode.

    Attributes:
        name: A label for reports.
        length: The episode length this schedule implies, or ``None``.
    """

    name: str = "schedule"
    length: int | None = None

    @abstractmethod
    def zone_at(self, frame: int) -> Zone | None:
        """The zone to set before step ``frame`` (0-based) is taken; ``None`` means no zone."""

    def zones(self, num_frames: int | None = None) -> list[Zone | None]:
        """The zone of every frame 0..num_frames-1 (default: :attr:`length`)."""
        n = self._frames(num_frames)
        return [self.zone_at(f) for f in range(n)]

    def validate(self, width: int, height: int) -> None:  # noqa: B027 (no zones: nothing to check)
        """Raise :class:`ConfigError` unless every zone of the schedule lies inside a width x height map."""

    def _frames(self, num_frames: int | None) -> int:
        n = self.length if num_frames is None else num_frames
        if n is None:
            raise ValueError(f"schedule {self.name!r} has no length; pass num_frames")
        return n

    @staticmethod
    def _check_frame(frame: int) -> int:
        if frame < 0:
            raise ValueError(f"frame must be >= 0, got {frame}")
        return int(frame)


class NoZone(ZoneSchedule):
    """No target zone at any frame (the baseline)."""

    def __init__(self, name: str = "none", length: int | None = None) -> None:
        self.name = name
        self.length = _check_length(length)

    def zone_at(self, frame: int) -> Zone | None:
        self._check_frame(frame)
        return None

    def __repr__(self) -> str:
        return f"NoZone(name={self.name!r}, length={self.length})"


class StaticZone(ZoneSchedule):
    """The same zone at every frame."""

    def __init__(self, zone: Zone, name: str = "static", length: int | None = None) -> None:
        self.zone = _as_zone(zone)
        self.name = name
        self.length = _check_length(length)

    def zone_at(self, frame: int) -> Zone | None:
        self._check_frame(frame)
        return self.zone

    def validate(self, width: int, height: int) -> None:
        _validate_zone(self.zone, width, height, f"static zone of schedule {self.name!r}")

    def __repr__(self) -> str:
        return f"StaticZone({self.zone!r}, name={self.name!r}, length={self.length})"


class WaypointTrajectory(ZoneSchedule):
    """A zone of fixed size moving through waypoints, each held for a duration.

    Args:
        waypoints: North-west corners (x, y) of the zones, in order.
        durations: Dwell time of each waypoint in steps (one per waypoint, each >= 1).
        size: Zone size (w, h).
        name: A label for reports.
        length: Episode length; default the sum of the durations.
        rule: ``"paper"`` — the original's switching rule (see the module docstring); ``"exact"`` — waypoint i
            is active for exactly ``durations[i]`` frames, the last to the end.

    Raises:
        ConfigError: If there are no waypoints, the counts differ, or a duration or size is not positive.
    """

    def __init__(
        self,
        waypoints: Sequence[tuple[int, int]],
        durations: Sequence[int],
        size: tuple[int, int] = ZONE_SIZE,
        name: str = "trajectory",
        length: int | None = None,
        rule: SwitchRule = "paper",
    ) -> None:
        if len(waypoints) == 0:
            raise ConfigError(f"trajectory {name!r} needs at least one waypoint")
        if len(durations) != len(waypoints):
            raise ConfigError(
                f"trajectory {name!r} has {len(waypoints)} waypoints but {len(durations)} durations (need one each)"
            )
        bad = [d for d in durations if isinstance(d, bool) or int(d) != d or d < 1]
        if bad:
            raise ConfigError(f"trajectory {name!r}: durations must be positive integers, got {list(durations)}")
        w, h = (int(v) for v in size)
        if w < 1 or h < 1:
            raise ConfigError(f"trajectory {name!r}: zone size must be >= 1 in both dimensions, got {size!r}")
        if rule not in ("paper", "exact"):
            raise ConfigError(f"trajectory {name!r}: unknown switching rule {rule!r}; allowed: 'paper', 'exact'")
        self.waypoints: tuple[tuple[int, int], ...] = tuple((int(x), int(y)) for x, y in waypoints)
        self.durations: tuple[int, ...] = tuple(int(d) for d in durations)
        self.size = (w, h)
        self.name = name
        self.rule: SwitchRule = rule
        self.length = _check_length(length) if length is not None else sum(self.durations)
        self.starts: tuple[int, ...] = _switch_frames(self.durations, rule)
        """Frame at which each waypoint becomes current (``starts[0] == 0``), precomputed once."""

    @property
    def zones_list(self) -> list[Zone]:
        """The zone of each waypoint."""
        return [(wp, self.size) for wp in self.waypoints]

    def index_at(self, frame: int) -> int:
        """Index of the waypoint current at ``frame``."""
        return bisect.bisect_right(self.starts, self._check_frame(frame)) - 1

    def zone_at(self, frame: int) -> Zone | None:
        return (self.waypoints[self.index_at(frame)], self.size)

    def segments(self, num_frames: int | None = None) -> list[tuple[int, int, Zone]]:
        """(first frame, last frame inclusive, zone) of every waypoint reached within the episode."""
        n = self._frames(num_frames)
        out = []
        for i, start in enumerate(self.starts):
            if start >= n:
                break
            end = self.starts[i + 1] - 1 if i + 1 < len(self.starts) else n - 1
            out.append((start, min(end, n - 1), (self.waypoints[i], self.size)))
        return out

    def validate(self, width: int, height: int) -> None:
        for i, wp in enumerate(self.waypoints):
            try:
                check_zone((wp, self.size), width, height, what=f"waypoint {i} of trajectory {self.name!r}")
            except ValueError as error:
                raise ConfigError(f"{error}; {self._what_fits(width, height)}") from None

    def _what_fits(self, width: int, height: int) -> str:
        """Half a line on the zone's ``size`` and what fits a ``width`` x ``height`` map: a zone off the map
        is often a paper-sized (5x5) zone on a smaller map, not a bad waypoint."""
        w, h = self.size
        if self.name in PAPER_TRAJECTORIES and self.waypoints == PAPER_TRAJECTORIES[self.name]:
            return (
                f"{self.name} is the paper's trajectory on its 60x20 map, of {w}x{h} zones: give this map's "
                "own `waypoints` (and `size`) instead"
            )
        if w > width or h > height:
            return (
                f"its `size` ({w}, {h}) is larger than the map: set `size` to at most ({width}, {height}) "
                f"(default {ZONE_SIZE}, the paper's zones)"
            )
        return (
            f"with `size` ({w}, {h}) (default {ZONE_SIZE}, the paper's zones) a waypoint (x, y) must have "
            f"x in 0..{width - w} and y in 0..{height - h}"
        )

    def __repr__(self) -> str:
        return (
            f"WaypointTrajectory(name={self.name!r}, waypoints={list(self.waypoints)}, "
            f"durations={list(self.durations)}, size={self.size}, length={self.length}, rule={self.rule!r})"
        )


def _switch_frames(durations: Sequence[int], rule: SwitchRule) -> tuple[int, ...]:
    """The frame at which each waypoint becomes current.

    Paper rule: one check per frame, so after waypoint i becomes current at frame s (that frame's check is
    spent, unless i = 0, which is current before frame 0), the next switch is the first later frame f with
    (f + 1) % durations[i] == 0.
    """
    starts = [0]
    for i, duration in enumerate(durations[:-1]):
        if rule == "exact":
            starts.append(starts[-1] + duration)
            continue
        first = 0 if i == 0 else starts[-1] + 1  # earliest frame whose check can advance from waypoint i
        starts.append(math.ceil((first + 1) / duration) * duration - 1)
    return tuple(starts)


def _check_length(length: int | None) -> int | None:
    if length is None:
        return None
    if isinstance(length, bool) or int(length) != length or length < 1:
        raise ConfigError(f"episode length must be a positive integer, got {length!r}")
    return int(length)


def _as_zone(zone: Any) -> Zone:
    try:
        (x, y), (w, h) = zone
        return ((int(x), int(y)), (int(w), int(h)))
    except (TypeError, ValueError):
        raise ConfigError(f"a zone must be ((x, y), (w, h)), got {zone!r}") from None


def _validate_zone(zone: Zone, width: int, height: int, what: str) -> None:
    try:
        check_zone(zone, width, height, what=what)
    except ValueError as error:
        raise ConfigError(str(error)) from None


def eval_durations(num_waypoints: int) -> list[int]:
    """The paper's evaluation durations: 100 per waypoint, 400 for the last."""
    return [PACE] * (num_waypoints - 1) + [LAST_EVAL_DURATION]


def train_durations(num_waypoints: int) -> list[int]:
    """The paper's training durations: 100 per waypoint, the last included."""
    return [PACE] * num_waypoints


def _trajectory_name(name_or_index: str | int) -> str:
    if isinstance(name_or_index, bool):
        raise ConfigError(f"unknown trajectory {name_or_index!r}")
    if isinstance(name_or_index, int):
        if not 0 <= name_or_index < len(PAPER_TRAJECTORY_NAMES):
            raise ConfigError(
                f"trajectory index {name_or_index} out of range 0..{len(PAPER_TRAJECTORY_NAMES) - 1} (0 is T1)"
            )
        return PAPER_TRAJECTORY_NAMES[name_or_index]
    key = str(name_or_index).strip().upper()
    if key not in PAPER_TRAJECTORIES:
        raise ConfigError(f"unknown trajectory {name_or_index!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}")
    return key


def paper_trajectory(
    name_or_index: str | int,
    mode: ScheduleMode = "eval",
    length: int | None = None,
    rule: SwitchRule = "paper",
) -> WaypointTrajectory:
    """One of the paper's 8 trajectories.

    Args:
        name_or_index: ``"T1"`` .. ``"T8"`` (case-insensitive) or a 0-based index (0 is T1).
        mode: ``"eval"`` — 100 steps per waypoint and 400 for the last (length 900 for T1-T4, 700 for T5-T7,
            600 for T8); ``"train"`` — 100 steps each.
        length: Episode length override. Default in ``"train"`` mode: the paper's training length (T7 600,
            T8 500), else 100 per waypoint.
        rule: The switching rule (``"paper"`` by default).

    Raises:
        ConfigError: For an unknown name or mode.
    """
    name = _trajectory_name(name_or_index)
    waypoints = PAPER_TRAJECTORIES[name]
    if mode == "eval":
        durations = eval_durations(len(waypoints))
    elif mode == "train":
        durations = train_durations(len(waypoints))
        if length is None:
            length = PAPER_TRAIN_LENGTHS.get(name, sum(durations))
    else:
        raise ConfigError(f"unknown trajectory mode {mode!r}; allowed: 'eval', 'train'")
    return WaypointTrajectory(waypoints, durations, size=ZONE_SIZE, name=name, length=length, rule=rule)


def static_zone(name: str, length: int | None = None) -> StaticZone:
    """One of the paper's static zones ``"s1"`` (20,0), ``"s2"`` (20,1), ``"s3"`` (20,2), all 5x5."""
    key = name.strip().lower()
    if key not in STATIC_ZONES:
        raise ConfigError(f"unknown static zone {name!r}; allowed: {', '.join(STATIC_ZONES)}")
    return StaticZone(STATIC_ZONES[key], name=key, length=length)


class ZoneScheduleConfig(StrictModel):
    """A target-zone schedule in config form.

    Examples (YAML)::

        {kind: none}
        {kind: static, name: s2}                       # a paper preset
        {kind: static, zone: [[20, 1], [5, 5]]}
        {kind: trajectory, name: T8, mode: eval}       # a paper trajectory
        {kind: trajectory, waypoints: [[15, 0], [55, 5]], durations: [100, 400]}
    """

    kind: Literal["none", "static", "trajectory"] = Field("none", description="none, static or trajectory")
    name: str | None = Field(
        None,
        description="a preset: s1/s2/s3 for static, T1..T8 for trajectory (or a label for explicit ones)",
    )
    zone: Zone | None = Field(None, description="static: the zone ((x, y), (w, h))")
    waypoints: list[tuple[int, int]] | None = Field(None, description="trajectory: zone corners (x, y) in order")
    durations: list[int] | None = Field(
        None, description="trajectory: steps per waypoint; default the paper's durations for `mode`"
    )
    size: tuple[int, int] = Field(
        ZONE_SIZE,
        description="trajectory: zone size (w, h); default (5, 5), the paper's zones, whatever the map: set it for "
        "a map of another scale (a zone off the map names it)",
    )
    mode: ScheduleMode = Field("eval", description="paper durations: eval (last waypoint 400) or train (all 100)")
    length: int | None = Field(None, ge=1, description="episode length override")
    rule: SwitchRule = Field("paper", description="switching rule: paper (the original's) or exact")

    @field_validator("durations")
    @classmethod
    def _positive_durations(cls, durations: list[int] | None) -> list[int] | None:
        if durations is not None and any(d < 1 for d in durations):
            raise ValueError(f"durations must be >= 1, got {durations}")
        return durations

    _positive_size = field_validator("size")(check_zone_size)

    @model_validator(mode="after")
    def _consistent(self) -> ZoneScheduleConfig:
        if self.kind == "none":
            if self.zone is not None or self.waypoints is not None or self.durations is not None:
                raise ValueError("kind 'none' takes no zone, waypoints or durations")
        elif self.kind == "static":
            if self.waypoints is not None or self.durations is not None:
                raise ValueError("kind 'static' takes a zone or a preset name, not waypoints/durations")
            is_preset = self.name is not None and self.name.strip().lower() in STATIC_ZONES
            if self.zone is None and not is_preset:
                raise ValueError(
                    f"kind 'static' needs `zone` or a preset `name` (one of {', '.join(STATIC_ZONES)}), "
                    f"got name={self.name!r}"
                )
            if self.zone is not None and is_preset:
                raise ValueError("kind 'static': give either `zone` or a preset `name`, not both")
        else:
            if self.zone is not None:
                raise ValueError("kind 'trajectory' takes waypoints or a preset name, not `zone`")
            if self.waypoints is None:
                if self.name is None or self.name.strip().upper() not in PAPER_TRAJECTORIES:
                    raise ValueError(
                        f"kind 'trajectory' needs `waypoints` or a preset `name` (one of "
                        f"{', '.join(PAPER_TRAJECTORY_NAMES)}), got name={self.name!r}"
                    )
                if self.durations is not None:
                    raise ValueError("a preset trajectory takes its durations from `mode`; give waypoints too")
            else:
                if len(self.waypoints) == 0:
                    raise ValueError("waypoints must not be empty")
                if self.durations is not None and len(self.durations) != len(self.waypoints):
                    raise ValueError(
                        f"{len(self.waypoints)} waypoints but {len(self.durations)} durations (need one each)"
                    )
        return self


def make_schedule(
    config: ZoneScheduleConfig | dict[str, Any] | str | None,
    map_size: tuple[int, int] | None = None,
) -> ZoneSchedule:
    """Build a schedule from its config.

    Args:
        config: A :class:`ZoneScheduleConfig`, a mapping with its fields, or a shorthand string: ``"none"``,
            a static preset (``"s1"``..``"s3"``) or a paper trajectory (``"T1"``..``"T8"``, eval durations).
            ``None`` means no zone.
        map_size: (width, height) of the map; when given, every zone must lie inside it.

    Raises:
        ConfigError: For an invalid config, an unknown name (listing the allowed ones) or a zone off the map.
    """
    if isinstance(config, str):
        config = _from_shorthand(config)
    else:
        config = coerce(ZoneScheduleConfig, config, what="a zone schedule config", also=("a shorthand string",))

    schedule: ZoneSchedule
    if config.kind == "none":
        schedule = NoZone(length=config.length)
    elif config.kind == "static":
        if config.zone is not None:
            schedule = StaticZone(config.zone, name=config.name or "static", length=config.length)
        else:
            schedule = static_zone(config.name or "", length=config.length)
    elif config.waypoints is None:
        schedule = paper_trajectory(config.name or "", mode=config.mode, length=config.length, rule=config.rule)
    else:
        durations = config.durations
        if durations is None:
            n = len(config.waypoints)
            durations = eval_durations(n) if config.mode == "eval" else train_durations(n)
        schedule = WaypointTrajectory(
            config.waypoints,
            durations,
            size=config.size,
            name=config.name or "trajectory",
            length=config.length,
            rule=config.rule,
        )
    if map_size is not None:
        schedule.validate(*map_size)
    return schedule


def _from_shorthand(text: str) -> ZoneScheduleConfig:
    key = text.strip()
    if key.lower() == "none":
        return ZoneScheduleConfig(kind="none")
    if key.lower() in STATIC_ZONES:
        return ZoneScheduleConfig(kind="static", name=key.lower())
    if key.upper() in PAPER_TRAJECTORIES:
        return ZoneScheduleConfig(kind="trajectory", name=key.upper())
    allowed = ["none", *STATIC_ZONES, *PAPER_TRAJECTORY_NAMES]
    raise ConfigError(f"unknown zone schedule {text!r}; allowed: {', '.join(allowed)}")


# ---------------------------------------------------------------------- segment schedules

NO_ZONE = "none"
"""The target name of a segment that shows no zone (``at: none``)."""

Where = tuple[int, int] | str
"""Where a segment's zone is: a north-west corner ``(x, y)``, or a target's name the leader resolves (``"goal"``,
``"spawn"``, one of its own named targets), or :data:`NO_ZONE`."""

WaitEvent = Literal["inside", "ate"]


class WaitFor(StrictModel):
    """Whom a segment waits for: it ends once enough of the team's followers are with its zone.

    ``event: inside`` counts the followers in (or within ``near`` cells of) the zone at one step; ``event: ate``
    counts the followers that have eaten there since the segment began. Give ``count`` or ``fraction`` (of the
    agents counted). The condition is read from the previous step's events, so a zone is held at least
    ``min_steps`` steps before it can be met.
    """

    event: WaitEvent = Field(
        "inside", description="inside: followers in the zone at once; ate: followers that ate in it"
    )
    count: int | None = Field(None, ge=1, description="how many followers")
    fraction: float | None = Field(None, gt=0.0, le=1.0, description="or which fraction of the agents counted")
    agents: list[int] | None = Field(None, description="the agent indices counted (default: every agent)")
    near: int = Field(0, ge=0, le=64, description="cells (Chebyshev) around the zone that still count as in it")
    min_steps: int = Field(1, ge=1, description="steps the zone is held before the condition is read")

    @model_validator(mode="after")
    def _one_amount(self) -> WaitFor:
        if (self.count is None) == (self.fraction is None):
            raise ValueError("wait needs exactly one of `count` (followers) or `fraction` (of the agents counted)")
        if self.agents is not None:
            if not self.agents or min(self.agents) < 0 or len(set(self.agents)) != len(self.agents):
                raise ValueError(f"wait.agents must be distinct agent indices >= 0, got {self.agents}")
            if self.count is not None and self.count > len(self.agents):
                raise ValueError(f"wait.count {self.count} is more than the {len(self.agents)} agents counted")
        return self


class RouteSpec(StrictModel):
    """A path for the zone, resolved by the leader on its map: a waypoint every ``step_cells`` cells (and at
    every bend) from ``start`` to ``to``, around walls."""

    to: Where = Field("goal", description="where the route ends: a corner or a target name")
    start: Where = Field("spawn", description="where it starts (not itself a waypoint): a corner or a target name")
    step_cells: int = Field(10, ge=1, description="cells between waypoints")
    shape: str = Field("straight", description="straight, east_then_south or south_then_east")
    via: list[tuple[int, int]] = Field(
        default_factory=list, description="corners to bend through (default: the shape's)"
    )
    include_end: bool = Field(
        True, description="the route's end is its last waypoint; false: hand over before it (to a next segment there)"
    )
    blocked: Literal["refuse", "straight"] = Field(
        "refuse",
        description="when walls cut `to` off from `start`: refuse (a one-line error) or fly straight over them",
    )


class Segment(StrictModel):
    """One segment of a zone schedule: where the zone is, how long it holds, whom it waits for.

    Where: ``at`` (a corner, a target name, or ``none``) or ``route`` (each of its waypoints is held as the
    segment says). How long: ``steps`` (counted by the schedule's switching rule), ``until`` (a step of the
    episode) and/or ``wait`` (a :class:`WaitFor`); with ``wait`` and a time, whichever comes first ends it.
    The last segment of a schedule holds to the end of the episode.
    """

    at: Where | None = Field(None, description="the zone's corner (x, y), a target name, or none")
    route: RouteSpec | None = Field(None, description="a path of waypoints, each held as this segment says")
    size: tuple[int, int] | None = Field(None, description="zone size (w, h) (default: the schedule's)")
    steps: int | None = Field(None, ge=1, description="steps it holds (per waypoint of a route)")
    until: int | None = Field(None, ge=1, description="the step of the episode at which the next segment begins")
    wait: WaitFor | None = Field(None, description="ends once these followers are with the zone")

    @field_validator("size")
    @classmethod
    def _positive_size(cls, size: tuple[int, int] | None) -> tuple[int, int] | None:
        return None if size is None else check_zone_size(size)

    @model_validator(mode="after")
    def _where_and_end(self) -> Segment:
        if (self.at is None) == (self.route is None):
            raise ValueError("a segment needs exactly one of `at` (a corner, a target name or none) or `route`")
        if self.steps is None and self.until is None and self.wait is None:
            raise ValueError("a segment needs an end: `steps`, `until` or `wait` (the last one holds to the end)")
        if self.steps is not None and self.until is not None:
            raise ValueError("give a segment `steps` or `until`, not both")
        if self.route is not None and self.until is not None:
            raise ValueError("a route's waypoints are held by `steps` or `wait`, not `until`")
        if isinstance(self.at, str) and not self.at.strip():
            raise ValueError("`at` must name a target, e.g. goal, spawn or none")
        return self


class SegmentScheduleConfig(StrictModel):
    """A zone schedule as a list of segments (:class:`Segment`) — data a person writes or a policy emits.

    Example (YAML): wait on the goal until step 150, lead along the route, 40 steps per waypoint, then hold the
    goal until 6 followers have eaten there or step 400, whichever is first, then no zone::

        segments:
          - {at: goal, steps: 150}
          - {route: {to: goal, step_cells: 20, include_end: false}, steps: 40}
          - {at: goal, until: 400, wait: {event: ate, count: 6}}
          - {at: none, steps: 1}
        rule: exact
    """

    segments: list[Segment] = Field(..., min_length=1, description="the segments, in order")
    size: tuple[int, int] = Field(ZONE_SIZE, description="zone size (w, h) of segments that set none")
    rule: SwitchRule = Field("paper", description="how `steps` count: paper (the original's rule) or exact")
    length: int | None = Field(None, ge=1, description="episode length (default: the segments' steps, if timed)")
    name: str = Field("segments", description="a label for reports")

    _positive_size = field_validator("size")(check_zone_size)

    @property
    def closed_loop(self) -> bool:
        """Whether a segment waits for followers (the schedule then reacts to what happens)."""
        return any(segment.wait is not None for segment in self.segments)


class TargetResolver(Protocol):
    """What resolves a schedule's named targets and routes on a map (a leader implements it).

    Attributes:
        width: Map columns.
        height: Map rows.
    """

    width: int
    height: int

    def target(self, name: str, size: tuple[int, int]) -> tuple[int, int]:
        """The corner of a zone of ``size`` on the target ``name``; raises :class:`ConfigError` naming the known
        targets for an unknown one."""
        ...

    def fit(self, corner: tuple[int, int], size: tuple[int, int]) -> tuple[int, int]:
        """``corner`` moved the least so that a zone of ``size`` lies on the map."""
        ...

    def route(
        self, start: tuple[int, int], end: tuple[int, int], size: tuple[int, int], spec: RouteSpec
    ) -> list[tuple[int, int]]:
        """The waypoints of a route from corner ``start`` to ``end`` (``start`` excluded, ``end`` last); raises
        :class:`ConfigError` when walls cut ``end`` off and ``spec.blocked`` is ``"refuse"``."""
        ...


@dataclass(frozen=True)
class ResolvedSegment:
    """A segment with its zone known: one zone (``None``: none) and how long it holds.

    Attributes:
        zone: The zone, or ``None`` for no zone.
        steps: Steps it holds (by the schedule's rule), or ``None``.
        until: The episode step at which it ends, or ``None``.
        wait: Whom it waits for, or ``None``.
        source: Index of the configured segment it comes from (a route gives several).
    """

    zone: Zone | None
    steps: int | None
    until: int | None
    wait: WaitFor | None
    source: int


class SegmentSchedule(ZoneSchedule):
    """A schedule of resolved segments (:func:`resolve_segments`).

    A *timed* schedule (every segment held a number of steps) is open loop: :meth:`zone_at` gives any frame's
    zone, the same in every env. Any schedule is played in E envs by :meth:`player`, one frame after another
    (a segment that waits for followers ends in each env at its own step).

    Attributes:
        segments: The resolved segments.
        rule: How ``steps`` count (see the module docstring).
        timed: Whether every segment holds a number of steps.
        starts: Frame at which each segment becomes current (timed schedules only; else empty).
    """

    def __init__(
        self,
        segments: Sequence[ResolvedSegment],
        name: str = "segments",
        length: int | None = None,
        rule: SwitchRule = "paper",
    ) -> None:
        if not segments:
            raise ConfigError(f"schedule {name!r} needs at least one segment")
        if rule not in ("paper", "exact"):
            raise ConfigError(f"schedule {name!r}: unknown switching rule {rule!r}; allowed: 'paper', 'exact'")
        self.segments: tuple[ResolvedSegment, ...] = tuple(segments)
        self.name = name
        self.rule: SwitchRule = rule
        self.timed = all(s.steps is not None and s.until is None and s.wait is None for s in self.segments[:-1])
        nominal = [s.steps or 1 for s in self.segments]
        default_length = sum(nominal) if self.timed and self.segments[-1].steps is not None else None
        self.length = _check_length(length) if length is not None else default_length
        self.starts: tuple[int, ...] = _switch_frames(nominal, rule) if self.timed else ()

    @property
    def zones_list(self) -> list[Zone | None]:
        """The zone of each segment."""
        return [s.zone for s in self.segments]

    def index_at(self, frame: int) -> int:
        """Index of the segment current at ``frame`` (timed schedules).

        Raises:
            ValueError: For a schedule that waits for followers (play it with :meth:`player`).
        """
        if not self.timed:
            raise ValueError(
                f"schedule {self.name!r} waits for followers: its zones depend on the episode; play it with "
                ".player(num_envs)"
            )
        return bisect.bisect_right(self.starts, self._check_frame(frame)) - 1

    def zone_at(self, frame: int) -> Zone | None:
        return self.segments[self.index_at(frame)].zone

    def validate(self, width: int, height: int) -> None:
        for segment in self.segments:
            if segment.zone is not None:
                what = f"the zone of segment {segment.source} of schedule {self.name!r}"
                try:
                    check_zone(segment.zone, width, height, what=what)
                except ValueError as error:
                    w, h = segment.zone[1]
                    raise ConfigError(
                        f"{error}; with size ({w}, {h}) a corner (x, y) must have x in 0..{width - w} and y in "
                        f"0..{height - h}"
                    ) from None

    def player(self, num_envs: int, agents: Sequence[int] | None = None) -> SegmentPlayer:
        """A zone source that plays this schedule in ``num_envs`` envs (see :class:`SegmentPlayer`)."""
        return SegmentPlayer(self, num_envs, agents)

    def __repr__(self) -> str:
        return (
            f"SegmentSchedule(name={self.name!r}, segments={len(self.segments)}, length={self.length}, "
            f"rule={self.rule!r}, timed={self.timed})"
        )


def _where(where: Where, size: tuple[int, int], resolver: TargetResolver | None, what: str) -> tuple[int, int] | None:
    """The corner of ``where`` (``None`` for no zone); an explicit corner is kept as given (checked later)."""
    if isinstance(where, str):
        name = where.strip()
        if name.lower() == NO_ZONE:
            return None
        if resolver is None:
            raise ConfigError(
                f"{what} names the target {name!r}, which only a leader on a map resolves; give a corner [x, y]"
            )
        return resolver.target(name, size)
    return (int(where[0]), int(where[1]))


def resolve_segments(
    config: SegmentScheduleConfig | Mapping[str, Any],
    resolver: TargetResolver | None = None,
    *,
    num_agents: int | None = None,
    check_map: bool = True,
) -> SegmentSchedule:
    """The :class:`SegmentSchedule` of a config: named targets and routes resolved, every zone checked.

    An ``until`` that follows only timed segments becomes a step count (``until`` minus the steps before it),
    so that it counts by the schedule's rule as a step count does; after a segment that waits it ends at that
    step of the episode.

    Args:
        config: The schedule (:class:`SegmentScheduleConfig` or its mapping).
        resolver: What resolves target names and routes (a leader); ``None``: only corners are allowed.
        num_agents: Agents per env, when known: a wait for more followers than that is refused.
        check_map: Check every zone against the resolver's map (else the caller does).

    Raises:
        ConfigError: In one line: an invalid config, an unknown target, a route without a path, a zone off the
            map (with a resolver), an ``until`` at or before the steps already taken, a wait for more followers
            than the game has.
    """
    config = coerce(SegmentScheduleConfig, config, what="a segment schedule")
    resolved: list[ResolvedSegment] = []
    clock: int | None = 0  # the steps before the next segment while every one so far is timed
    for index, segment in enumerate(config.segments):
        what = f"segment {index} of schedule {config.name!r}"
        size = tuple(segment.size or config.size)
        if segment.wait is not None and num_agents is not None:
            _check_wait(segment.wait, num_agents, what)
        if segment.route is not None:
            corners = _route_corners(segment.route, size, resolver, what)  # type: ignore[arg-type]
            zones: list[Zone | None] = [(corner, size) for corner in corners]  # type: ignore[misc]
        else:
            corner = _where(segment.at, size, resolver, what)  # type: ignore[arg-type]
            zones = [None if corner is None else (corner, size)]  # type: ignore[list-item]
        steps, until = segment.steps, segment.until
        if until is not None and clock is not None and segment.wait is None:
            if until <= clock:
                raise ConfigError(
                    f"{what} holds until step {until} but begins at step {clock} (the steps of the segments "
                    f"before it); allowed: until > {clock}"
                )
            steps, until = until - clock, None
        for zone in zones:
            resolved.append(ResolvedSegment(zone, steps, until, segment.wait, index))
        if clock is not None:
            clock = clock + steps * len(zones) if steps is not None and segment.wait is None else None
    schedule = SegmentSchedule(resolved, name=config.name, length=config.length, rule=config.rule)
    if resolver is not None and check_map:
        schedule.validate(resolver.width, resolver.height)
    return schedule


def _route_corners(
    route: RouteSpec, size: tuple[int, int], resolver: TargetResolver | None, what: str
) -> list[tuple[int, int]]:
    if resolver is None:
        raise ConfigError(f"{what} is a route, which only a leader on a map resolves; give corners with `at`")
    start = _where(route.start, size, resolver, f"{what}'s route start")
    end = _where(route.to, size, resolver, f"{what}'s route end")
    if start is None or end is None:
        raise ConfigError(f"{what}: a route runs between zones; `start` and `to` cannot be {NO_ZONE!r}")
    points = resolver.route(resolver.fit(start, size), resolver.fit(end, size), size, route)
    return points if route.include_end else points[:-1]


def _check_wait(wait: WaitFor, num_agents: int, what: str) -> None:
    counted = wait.agents if wait.agents is not None else list(range(num_agents))
    if max(counted) >= num_agents:
        raise ConfigError(
            f"{what} waits for agent {max(counted)}, but the game has {num_agents} agents (0..{num_agents - 1})"
        )
    if wait.count is not None and wait.count > len(counted):
        raise ConfigError(f"{what} waits for {wait.count} followers, but only {len(counted)} are counted")


class SegmentPlayer:
    """Plays a :class:`SegmentSchedule` in ``num_envs`` envs, one frame after another: a zone source
    (``player(frame, events) -> int (E, 4)`` rows, :data:`ctma.eval.episodes.ZoneSource`).

    Each env keeps its own current segment: a timed one ends by the schedule's rule, a waiting one when its
    followers are with it (read from ``events``: the previous step's ``position`` (E, N, 2) and ``ate`` (E, N),
    or an (E, N, 2) array of positions). At most one segment ends per frame, as in the paper's rule. Frame 0
    starts the episodes again.

    Args:
        schedule: The schedule.
        num_envs: Envs played side by side.
        agents: The agents a wait counts by default (default: every agent of the events).

    Raises:
        RuntimeError: For a frame out of order (0, 1, 2, ...).
        ValueError: For events of another shape than (E, N, ...).
    """

    def __init__(self, schedule: SegmentSchedule, num_envs: int, agents: Sequence[int] | None = None) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.schedule = schedule
        self.num_envs = int(num_envs)
        self.agents = None if agents is None else [int(a) for a in agents]
        segments = schedule.segments
        self._rows = np.array([row_of_zone(s.zone) for s in segments], dtype=np.int64)
        self._steps = np.array([s.steps if s.steps is not None else -1 for s in segments], dtype=np.int64)
        self._until = np.array([s.until if s.until is not None else -1 for s in segments], dtype=np.int64)
        self._last = len(segments) - 1
        self.index = np.zeros(self.num_envs, dtype=np.int64)
        """Int (E,): the current segment of each env."""
        self.began = np.zeros(self.num_envs, dtype=np.int64)
        """Int (E,): the frame each env's current segment became current."""
        self._end = np.zeros(self.num_envs, dtype=np.int64)
        self._ate: np.ndarray | None = None
        self._next = 0

    def __call__(self, frame: int, events: Any = None) -> np.ndarray:
        if frame == 0:
            self._start()
        elif frame != self._next:
            raise RuntimeError(
                f"a segment schedule is played frame by frame from 0: expected frame {self._next}, got {frame}"
            )
        else:
            met = self._waits_met(frame, events)
            timed_out = (self._end <= frame) | ((self._until[self.index] >= 0) & (self._until[self.index] <= frame))
            self._advance((met | timed_out) & (self.index < self._last), frame)
        self._next = frame + 1
        return self._rows[self.index].copy()

    def _start(self) -> None:
        self.index[:] = 0
        self.began[:] = 0
        self._end[:] = self._time_end(np.zeros(self.num_envs, dtype=np.int64), first=True)
        self._ate = None
        # the paper's rule may end segment 0 at frame 0 (a one-step first waypoint): its check is frame 0's
        self._advance((self._end <= 0) & (self.index < self._last), 0)

    def _time_end(self, began: np.ndarray, first: bool = False) -> np.ndarray:
        """The frame at which each env's current segment ends by its steps (a large number without)."""
        steps = self._steps[self.index]
        if self.schedule.rule == "exact":
            end = began + steps
        else:  # the first frame >= the next check whose (frame + 1) is a multiple of the steps
            check = began if first else began + 1
            safe = np.maximum(steps, 1)
            end = -(-(check + 1) // safe) * safe - 1
        return np.where(steps >= 1, end, np.iinfo(np.int64).max)

    def _advance(self, mask: np.ndarray, frame: int) -> None:
        if not mask.any():
            return
        self.index[mask] += 1
        self.began[mask] = frame
        self._end[mask] = self._time_end(np.full(self.num_envs, frame, dtype=np.int64))[mask]
        if self._ate is not None:
            self._ate[mask] = False

    def _waits_met(self, frame: int, events: Any) -> np.ndarray:
        met = np.zeros(self.num_envs, dtype=bool)
        waits = [self.schedule.segments[i].wait for i in range(len(self.schedule.segments))]
        if events is None or not any(w is not None for w in waits):
            return met
        positions = np.asarray(getattr(events, "position", events))
        if positions.ndim != 3 or positions.shape[0] != self.num_envs or positions.shape[-1] != 2:
            raise ValueError(f"expected follower positions (E={self.num_envs}, N, 2), got shape {positions.shape}")
        num_agents = positions.shape[1]
        inside_any = _near_rows(self._rows[self.index], positions, np.zeros(self.num_envs, dtype=np.int64))
        ate = getattr(events, "ate", None)
        if self._ate is None:
            self._ate = np.zeros((self.num_envs, num_agents), dtype=bool)
        for i, wait in enumerate(waits):
            envs = self.index == i
            if wait is None or not envs.any():
                continue
            inside = (
                inside_any
                if wait.near == 0
                else _near_rows(self._rows[self.index], positions, np.full(self.num_envs, wait.near))
            )
            counted = np.zeros(num_agents, dtype=bool)
            counted[wait.agents if wait.agents is not None else (self.agents or slice(None))] = True
            if wait.event == "ate":
                if ate is None:
                    raise ValueError(
                        f"segment {self.schedule.segments[i].source} waits for followers that ate, "
                        "but the events have no `ate`"
                    )
                self._ate[envs] |= (np.asarray(ate, dtype=bool) & inside & counted)[envs]
                have = self._ate.sum(axis=1)
            else:
                have = (inside & counted).sum(axis=1)
            need = wait.count if wait.count is not None else math.ceil(wait.fraction * counted.sum() - 1e-9)
            met |= envs & (have >= need) & (frame - self.began >= wait.min_steps)
        return met


def _near_rows(rows: np.ndarray, positions: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Bool (E, N): each agent in or within ``near`` cells (Chebyshev) of its env's zone row (never for no zone
    or an agent out of play)."""
    x, y = positions[..., 0], positions[..., 1]
    x0, y0, w, h = (rows[:, k, None] for k in range(4))
    dx = np.maximum(np.maximum(x0 - x, x - (x0 + w - 1)), 0)
    dy = np.maximum(np.maximum(y0 - y, y - (y0 + h - 1)), 0)
    return (x >= 0) & (y >= 0) & (w > 0) & (np.maximum(dx, dy) <= near[:, None])


def segment_schedule(
    config: SegmentScheduleConfig | Mapping[str, Any], map_size: tuple[int, int] | None = None
) -> SegmentSchedule:
    """A schedule of corners only (no target names, no routes), checked against ``map_size`` when given.

    Raises:
        ConfigError: As :func:`resolve_segments`, or for a zone off the map.
    """
    schedule = resolve_segments(config)
    if map_size is not None:
        schedule.validate(*map_size)
    return schedule
