"""Target-zone schedules: which zone a team's leader shows before each step of an episode.

A schedule answers :meth:`ZoneSchedule.zone_at` ``(frame)``: the zone to set *before* step ``frame``
(0-based) is taken; ``zone_at(0)`` is the zone set right after reset. :attr:`ZoneSchedule.length` is the
episode length the schedule implies, or ``None`` when it implies none.

Kinds:

* :class:`NoZone` — no target zone (the baseline).
* :class:`StaticZone` — one fixed zone (the paper's static follower training: s1, s2, s3).
* :class:`WaypointTrajectory` — a sequence of zones with dwell times, switched by the paper's rule.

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
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, StrictModel, coerce
from ctma.sims.protocol import Zone, check_zone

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
                f"trajectory {name!r} has {len(waypoints)} waypoints but {len(durations)} durations "
                "(need one each)"
            )
        bad = [d for d in durations if isinstance(d, bool) or int(d) != d or d < 1]
        if bad:
            raise ConfigError(
                f"trajectory {name!r}: durations must be positive integers, got {list(durations)}"
            )
        w, h = (int(v) for v in size)
        if w < 1 or h < 1:
            raise ConfigError(f"trajectory {name!r}: zone size must be >= 1 in both dimensions, got {size!r}")
        if rule not in ("paper", "exact"):
            raise ConfigError(
                f"trajectory {name!r}: unknown switching rule {rule!r}; allowed: 'paper', 'exact'"
            )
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
            return (f"{self.name} is the paper's trajectory on its 60x20 map, of {w}x{h} zones: give this map's "
                    "own `waypoints` (and `size`) instead")
        if w > width or h > height:
            return (f"its `size` ({w}, {h}) is larger than the map: set `size` to at most ({width}, {height}) "
                    f"(default {ZONE_SIZE}, the paper's zones)")
        return (f"with `size` ({w}, {h}) (default {ZONE_SIZE}, the paper's zones) a waypoint (x, y) must have "
                f"x in 0..{width - w} and y in 0..{height - h}")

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
                f"trajectory index {name_or_index} out of range 0..{len(PAPER_TRAJECTORY_NAMES) - 1} "
                f"(0 is T1)"
            )
        return PAPER_TRAJECTORY_NAMES[name_or_index]
    key = str(name_or_index).strip().upper()
    if key not in PAPER_TRAJECTORIES:
        raise ConfigError(
            f"unknown trajectory {name_or_index!r}; allowed: {', '.join(PAPER_TRAJECTORY_NAMES)}"
        )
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
    waypoints: list[tuple[int, int]] | None = Field(
        None, description="trajectory: zone corners (x, y) in order"
    )
    durations: list[int] | None = Field(
        None, description="trajectory: steps per waypoint; default the paper's durations for `mode`"
    )
    size: tuple[int, int] = Field(
        ZONE_SIZE,
        description="trajectory: zone size (w, h); default (5, 5), the paper's zones, whatever the map: set it for "
        "a map of another scale (a zone off the map names it)",
    )
    mode: ScheduleMode = Field(
        "eval", description="paper durations: eval (last waypoint 400) or train (all 100)"
    )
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
                    raise ValueError(
                        "a preset trajectory takes its durations from `mode`; give waypoints too"
                    )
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
        schedule = paper_trajectory(
            config.name or "", mode=config.mode, length=config.length, rule=config.rule
        )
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
