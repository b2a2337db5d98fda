"""From a world model to sims: :func:`build_sim_specs` turns what the scouts saw into follower and leader
sims (:class:`~ctma.roles.world.SimSpec`), configured by :class:`SimBuildConfig`.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from ctma.config import StrictModel, build
from ctma.games.crossing.config import CrossingConfig, check_config_fields
from ctma.roles.world import (
    DEFAULT_WINDOW,
    Problem,
    SimKind,
    SimSpec,
    WorldModel,
    define_problem,
    goal_zone,
    open_field,
    perceived_map,
)
from ctma.sims.zones import ZoneScheduleConfig


class SimBuildConfig(StrictModel):
    """How a scout turns a world model into sims (defaults: the paper's zones and durations).

    Zone positions are offsets from the north-west corner of the team's spawn area, which is map (0, 0) in the
    paper, so the defaults give the paper's static zones (20, 0), (20, 1), (20, 2) and trajectories starting
    at (15, 0), like T5-T8.
    """

    zone_size: tuple[int, int] = Field(DEFAULT_WINDOW, description="(w, h) of every zone")
    static_zones: list[tuple[int, int]] = Field(
        [(20, 0), (20, 1), (20, 2)],
        description="static zone corners, offsets from the spawn area's NW corner",
    )
    static_length: int = Field(300, ge=1, description="episode length of the static follower sims")
    trajectory_start: tuple[int, int] = Field(
        (15, 0), description="first waypoint, offset from the spawn NW corner"
    )
    trajectory_waypoints: list[int] = Field(
        [3, 4], description="waypoint counts of the trajectories to the goal (3 like T8, 4 like T7)"
    )
    waypoint_duration: int = Field(100, ge=1, description="steps per waypoint (the paper's pace)")
    last_stop: int = Field(
        300, ge=1, description="steps from the last switch to the end (paper training: ~300)"
    )
    follower_food: Literal["none", "seen"] = Field(
        "none", description="apples in follower sims: none or those seen"
    )
    harvest_waypoints: list[int] = Field(
        [], description="waypoint counts of the harvest sims (perceived map, zone parked on the goal); none: []"
    )
    harvest_pace: int = Field(40, ge=1, description="harvest sims: steps per waypoint before the goal")
    harvest_length: int = Field(500, ge=1, description="episode length of the harvest sims")
    leader_length: int = Field(500, ge=1, description="episode length of the leader sim")
    game: dict[str, Any] = Field(
        default_factory=dict, description="other CrossingConfig fields for every sim (e.g. rules, view sizes)"
    )

    @field_validator("trajectory_waypoints", "harvest_waypoints")
    @classmethod
    def _positive_counts(cls, counts: list[int]) -> list[int]:
        if any(n < 1 for n in counts):
            raise ValueError(f"waypoint counts must be >= 1, got {counts}")
        return counts

    @model_validator(mode="after")
    def _harvest_parks(self) -> SimBuildConfig:
        for count in self.harvest_waypoints:
            if self.harvest_pace * (count - 1) >= self.harvest_length:
                raise ValueError(
                    f"a harvest sim of {count} waypoints at {self.harvest_pace} steps each reaches the goal "
                    f"after harvest_length {self.harvest_length}: give fewer waypoints or a shorter pace"
                )
        return self

    @field_validator("game")
    @classmethod
    def _no_owned_fields(cls, game: dict[str, Any]) -> dict[str, Any]:
        owned = sorted({"map", "num_agents", "spawn_points", "episode_length", "target_zones"} & set(game))
        if owned:
            raise ValueError(f"game may not set {owned}: the sim builder sets them from the world model")
        return check_config_fields(game)


def build_sim_specs(
    world_model: WorldModel, problem: Problem | None = None, config: SimBuildConfig | None = None
) -> list[SimSpec]:
    """Sims built only from what a world model holds.

    * ``follower_static`` — an open field of the discovered size (:meth:`WorldModel.extent`) with one static
      zone per :attr:`SimBuildConfig.static_zones`.
    * ``follower_trajectory`` — the same field with a zone moving in a straight line of waypoints from
      :attr:`SimBuildConfig.trajectory_start` to the goal zone, one sim per waypoint count (none without a
      goal).
    * ``follower_harvest`` — the perceived map with a zone moving straight from
      :attr:`SimBuildConfig.trajectory_start` to the goal zone, :attr:`SimBuildConfig.harvest_pace` steps per
      waypoint, then parked on the goal until the episode ends (one sim per :attr:`SimBuildConfig.harvest_waypoints`
      count; none by default): followers learn to cross the real obstacles and to harvest where the zone parks.
    * ``leader`` — the perceived map (walls and apples where seen, unknown cells as floor), no zone schedule
      and the problem's goal.

    Every sim spawns the world model's spawn area (one agent per cell, in order).

    Args:
        world_model: What a scout perceived.
        problem: The problem to configure the sims for (default :func:`define_problem` of ``world_model``).
        config: How to build them (default :class:`SimBuildConfig`).

    Returns:
        The sim specs, static ones first, then trajectories, then the leader sim.

    Raises:
        ConfigError: If ``config.game`` holds an invalid CrossingConfig field.
    """
    config = config or SimBuildConfig()
    problem = problem or define_problem(world_model)
    extent = world_model.extent()
    spawn = list(world_model.spawn)
    corner = (min(x for x, _ in spawn), min(y for _, y in spawn))
    field_apples = world_model.apples() if config.follower_food == "seen" else []
    field_map = open_field(
        *extent, apples=[(x, y) for x, y in field_apples if x < extent[0] and y < extent[1]]
    )

    def game(map_text: str, length: int) -> CrossingConfig:
        fields = {
            **config.game,
            "map": map_text,
            "num_agents": len(spawn),
            "spawn_points": spawn,
            "episode_length": length,
        }
        return build(CrossingConfig, fields)

    def zone_at(offset: tuple[int, int]) -> tuple[int, int]:
        return goal_zone((corner[0] + offset[0], corner[1] + offset[1]), extent, config.zone_size)[0]

    def sim(kind: SimKind, name: str, map_text: str, zones: ZoneScheduleConfig, description: str) -> SimSpec:
        """A sim of the problem: its game on ``map_text``, as long as its zone schedule."""
        length = zones.length
        assert length is not None  # every schedule built here sets its length
        return SimSpec(
            kind=kind, name=name, config=game(map_text, length), zones=zones, episode_length=length,
            goal=problem.goal, goal_zone=problem.goal_zone, description=description,
        )

    seen_map = perceived_map(world_model, *extent)
    specs: list[SimSpec] = []
    zone_size = goal_zone((0, 0), extent, config.zone_size)[1]  # shrunk on a field smaller than a zone
    static_seen: list[tuple[int, int]] = []
    for offset in config.static_zones:
        where = zone_at(offset)
        if where in static_seen:
            continue  # two offsets clamped onto the same zone on a small field
        static_seen.append(where)
        label = f"static_{len(static_seen)}"  # not "s1": that names the paper's preset zone
        zones = ZoneScheduleConfig(kind="static", name=label, zone=(where, zone_size), length=config.static_length)
        specs.append(sim("follower_static", f"follower_{label}", field_map, zones,
                         f"open {extent[0]}x{extent[1]} field, static zone at {where}"))

    if problem.goal_zone is not None:
        start = zone_at(config.trajectory_start)
        end = goal_zone(problem.goal_zone[0], extent, config.zone_size)[0]
        for count in config.trajectory_waypoints:
            zones = ZoneScheduleConfig(
                kind="trajectory",
                name=f"to_goal_{count}",
                waypoints=_straight_waypoints(start, end, count),
                durations=[config.waypoint_duration] * count,
                size=zone_size,
                mode="train",
                length=config.waypoint_duration * (count - 1) + config.last_stop,
            )
            specs.append(sim("follower_trajectory", f"follower_trajectory_{count}", field_map, zones,
                             f"open field, {count} waypoints from {start} to the goal zone at {end}"))
        for count in config.harvest_waypoints:
            parked = config.harvest_length - config.harvest_pace * (count - 1)
            zones = ZoneScheduleConfig(
                kind="trajectory",
                name=f"harvest_{count}",
                waypoints=_straight_waypoints(start, end, count),
                durations=[config.harvest_pace] * (count - 1) + [parked],
                size=zone_size,
                rule="exact",
                length=config.harvest_length,
            )
            specs.append(sim("follower_harvest", f"follower_harvest_{count}", seen_map, zones,
                             f"perceived map, {count} waypoints from {start} to the goal zone at {end} "
                             f"({config.harvest_pace} steps each), parked there"))

    zones = ZoneScheduleConfig(kind="none", length=config.leader_length)
    specs.append(sim("leader", "leader", seen_map, zones,
                     f"perceived {extent[0]}x{extent[1]} map: {len(world_model.apples())} apples seen, "
                     "unknown cells as floor"))
    return specs


def _straight_waypoints(start: tuple[int, int], end: tuple[int, int], count: int) -> list[tuple[int, int]]:
    """``count`` waypoints evenly spaced from ``start`` to ``end`` (just ``end`` when count is 1)."""
    if count == 1:
        return [end]
    return [
        (
            round(start[0] + (end[0] - start[0]) * k / (count - 1)),
            round(start[1] + (end[1] - start[1]) * k / (count - 1)),
        )
        for k in range(count)
    ]
