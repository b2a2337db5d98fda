"""Configuration of the Crossing game: the map, agents, sizes, timings and the rule set.

Two rule sets exist (see ``docs/crossing.md``):

* ``paper`` — every quirk of the original implementation that produced the paper's numbers.
* ``clean`` — the same game with the quirks fixed.

Each difference is one named flag of :class:`RulesConfig`, so a user can also mix them.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Final, Literal

from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator

from ctma.config import StrictModel, config_dir
from ctma.sims.grid import GridMap, MapError, load_map, shipped_maps
from ctma.sims.protocol import SuccessMetric, Zone, ate_inside, check_zone

if TYPE_CHECKING:
    from ctma.roles.world import CellBits

# Zone and check_zone are the generic geometry of ctma.sims.protocol; re-exported here, where they used to live.

PAPER_CROSSED_REGION: Zone = ((31, 0), (29, 20))
"""The paper's crossed region: map x >= 31 on the 60x20 food_d37 map (the original's "padded x > 50")."""
CROSSED = "crossed"
"""The key of the Crossing's success metric (:meth:`CrossingConfig.success_metric`)."""
CROSSED_LABEL = "agents crossed"
"""How reports print it."""

UP: Final = 0
RIGHT: Final = 1
DOWN: Final = 2
LEFT: Final = 3
ORIENTATION_NAMES = ("UP", "RIGHT", "DOWN", "LEFT")
ACTION_NAMES = ("FORWARD", "RIGHT", "BACKWARD", "LEFT", "ROTATE_RIGHT", "ROTATE_LEFT", "LASER", "NOOP")
FORWARD, STEP_RIGHT, BACKWARD, STEP_LEFT, ROTATE_RIGHT, ROTATE_LEFT, LASER, NOOP = range(8)
NUM_ACTIONS = 8
LAYER_NAMES = ("food", "us", "them", "walls", "rivers", "banned_zone", "target_zone")
NUM_LAYERS = 7


class RulesConfig(StrictModel):
    """The rule-set flags: each is one difference between the ``paper`` and ``clean`` rule sets."""

    empty_beam_at_edge: bool = Field(
        True,
        description="paper quirk: a laser fired facing UP from map row 0, or facing LEFT from map column 0, "
        "has an empty beam (tags nobody, still counts as fired). clean: the beam is clipped to the map.",
    )
    tag_out_off_by_one: bool = Field(
        True,
        description="paper quirk: a tagged agent is out for tag_out_steps - 1 forced-NOOP steps (24 of 25). "
        "clean: it is out for exactly tag_out_steps steps.",
    )
    stale_observations: bool = Field(
        True,
        description="paper quirk: the observation returned by a step is taken after moves and rotations but "
        "before regrowth, eating and tagging. clean: it is taken after the whole step.",
    )

    @classmethod
    def preset(cls, name: str) -> RulesConfig:
        """The flags of a named rule set, ``"paper"`` or ``"clean"``."""
        if name == "paper":
            return cls()
        if name == "clean":
            return cls(empty_beam_at_edge=False, tag_out_off_by_one=False, stale_observations=False)
        raise ValueError(f"unknown rule set {name!r}; allowed: 'paper', 'clean'")


class CrossingConfig(StrictModel):
    """Everything that defines one Crossing game.

    The defaults are the paper's game: food_d37, 10 agents of one team spawning at map (i, 0) facing UP, a 10x20
    view, a 5x20 beam, 25-step tag-out, 15-step regrowth, the ``paper`` rules and no target zone.
    """

    vec_sim_id: ClassVar[str] = "crossing-vec-v0"
    """The registry id of the batched engine (:func:`ctma.sims.protocol.make_vec_sim` builds it)."""
    observation_layers: ClassVar[int] = NUM_LAYERS
    """The Crossing's 7 observation layers (:data:`LAYER_NAMES`), packed as bits of a uint8 per cell."""
    num_actions: ClassVar[int] = NUM_ACTIONS
    """The Crossing's 8 actions (:data:`ACTION_NAMES`). With ``view_width`` x ``view_depth`` these are the shapes
    the learners read (:func:`ctma.sims.protocol.game_shapes`)."""
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {"crossing-observations", "crossing-variants", "paper-trajectories"}
    )
    """What the Crossing offers roles beyond the sim protocol (:mod:`ctma.roles.capabilities`)."""

    map: str = Field("food_d37", description="a shipped map name, a path to an ASCII map file, or the map text")
    num_agents: int = Field(10, ge=1, le=64)
    teams: list[int] | None = Field(None, description="team index per agent (0-based); default: all in team 0")
    spawn_points: list[tuple[int, int]] | None = Field(
        None, description="spawn cell (x, y) per agent in map coordinates; default: agent i at (i, 0)"
    )
    spawn_orientation: Literal[0, 1, 2, 3] = Field(UP, description="orientation at spawn and respawn (0 = UP)")
    view_width: int = Field(10, ge=1, le=63, description="lateral cells seen (width // 2 to the left)")
    view_depth: int = Field(20, ge=1, le=63, description="cells seen ahead, the agent's own row included")
    beam_width: int = Field(5, ge=1, le=63, description="laser beam width (odd widths are centred)")
    beam_depth: int = Field(20, ge=1, le=63, description="laser beam length, starting one cell ahead")
    tag_out_steps: int = Field(25, ge=1, le=10_000, description="tag-out counter (paper: 25, i.e. 24 steps out)")
    apple_regrowth_steps: int = Field(15, ge=0, le=10_000, description="steps an eaten apple stays unavailable")
    river_penalty: float = Field(-1.0, description="env reward per step spent on a river cell")
    episode_length: int = Field(500, ge=1, le=1_000_000, description="steps per episode (the env then truncates)")
    rules: Literal["paper", "clean"] | RulesConfig = Field("paper", description="rule set name or explicit flags")
    target_zones: list[Zone | None] | None = Field(
        None, description="initial target zone per team, ((x, y), (w, h)); default: none"
    )

    @field_validator("map", mode="before")
    @classmethod
    def _map_file_beside_config(cls, value: Any, info: ValidationInfo) -> Any:
        # In a config file, a map path is relative to the file (else to the working directory, as a --set value
        # is), and the map's text is kept: the config (and a run directory's config.yaml) then holds the whole
        # game wherever it is read, and an edit of the map file is a changed config.
        folder = config_dir(info)
        if folder is None or not isinstance(value, str) or "\n" in value or value in shipped_maps():
            return value
        path = next((p for p in (folder / value, Path(value)) if p.is_file()), None)
        return path.read_text(encoding="utf-8") if path is not None else value

    @field_validator("teams")
    @classmethod
    def _teams_are_dense(cls, teams: list[int] | None) -> list[int] | None:
        if teams is None:
            return teams
        if any(t < 0 for t in teams):
            raise ValueError("team indices must be >= 0")
        used = sorted(set(teams))
        if used != list(range(len(used))):
            raise ValueError(f"team indices must be 0..K-1 with none skipped, got {used}")
        return teams

    @model_validator(mode="after")
    def _check_against_map(self) -> CrossingConfig:
        try:
            grid = _cached_map(self.map)
        except MapError as error:
            raise ValueError(str(error)) from None
        if self.teams is not None and len(self.teams) != self.num_agents:
            raise ValueError(f"teams has {len(self.teams)} entries, num_agents is {self.num_agents}")
        spawns = self.spawn_points if self.spawn_points is not None else [(i, 0) for i in range(self.num_agents)]
        if len(spawns) != self.num_agents:
            raise ValueError(f"spawn_points has {len(spawns)} entries, num_agents is {self.num_agents}")
        for i, (x, y) in enumerate(spawns):
            if not grid.inside(x, y):
                raise ValueError(
                    f"spawn point {i} ({x}, {y}) is off the map (x 0..{grid.width - 1}, y 0..{grid.height - 1})"
                )
            if grid.walls[x, y]:
                raise ValueError(f"spawn point {i} ({x}, {y}) is on a wall")
        if len(set(map(tuple, spawns))) != len(spawns):
            raise ValueError("spawn points must be distinct cells")
        if self.target_zones is not None:
            if len(self.target_zones) != self.num_teams:
                raise ValueError(f"target_zones has {len(self.target_zones)} entries, there are {self.num_teams} teams")
            for team, zone in enumerate(self.target_zones):
                if zone is not None:
                    check_zone(zone, grid.width, grid.height, what=f"target zone of team {team}")
        return self

    @property
    def num_teams(self) -> int:
        """Number of teams (1 + the largest team index)."""
        return 1 if self.teams is None else max(self.teams) + 1

    @property
    def team_of(self) -> list[int]:
        """Team index of each agent."""
        return list(self.teams) if self.teams is not None else [0] * self.num_agents

    @property
    def spawns(self) -> list[tuple[int, int]]:
        """Spawn cell of each agent, map coordinates."""
        if self.spawn_points is not None:
            return [tuple(p) for p in self.spawn_points]  # type: ignore[misc]
        return [(i, 0) for i in range(self.num_agents)]

    @property
    def rule_flags(self) -> RulesConfig:
        """The rule set as explicit flags."""
        return RulesConfig.preset(self.rules) if isinstance(self.rules, str) else self.rules

    @property
    def grid(self) -> GridMap:
        """The parsed map (cached per map source, outside the model so that configs still compare by value)."""
        return _cached_map(self.map)

    def cell_bits(self) -> CellBits:
        """Which bits of an observed cell a scout's world model reads as food, wall and river: the layers
        ``food``, ``walls`` and ``rivers`` (:data:`LAYER_NAMES`; the engine's ``FOOD``, ``WALL``, ``RIVER``)."""
        from ctma.roles.world import CellBits

        food, wall, river = (1 << LAYER_NAMES.index(name) for name in ("food", "walls", "rivers"))
        return CellBits(food=food, wall=wall, river=river)

    def success_metric(self, region: Zone | None = None) -> SuccessMetric:
        """The Crossing's success metric, the paper's *agents crossed*: latched, an agent counts once it ate an
        apple inside the crossed region (about eating, not position: reaching the far pile without eating
        does not count).

        Args:
            region: The crossed region the run names (an evaluation protocol's, a training or a pipeline
                config's ``crossed_region``); default :data:`PAPER_CROSSED_REGION`, map x >= 31 of food_d37.
        """
        return ate_inside(PAPER_CROSSED_REGION if region is None else region, CROSSED, CROSSED_LABEL)


@lru_cache(maxsize=64)
def _cached_map(source: str) -> GridMap:
    return load_map(source)


def check_config_fields(fields: dict[str, Any]) -> dict[str, Any]:
    """Check fields a config section passes on to :class:`CrossingConfig` (e.g. ``rules``, view sizes).

    Each key must be a CrossingConfig field and each value valid for it; checks that need the whole game (the
    map against the spawn points) are left to the config built from them.

    Raises:
        ValueError: Naming the first bad key and what is allowed.
    """
    unknown = sorted(set(fields) - set(CrossingConfig.model_fields))
    if unknown:
        allowed = ", ".join(sorted(CrossingConfig.model_fields))
        raise ValueError(f"{unknown[0]}: unknown field; allowed fields: {allowed}")
    try:
        CrossingConfig.model_validate(fields)
    except ValidationError as error:
        for item in error.errors():
            if item["loc"] and item["loc"][0] in fields:
                # A union's member names (``literal['paper','clean']``) are left out of the place named.
                where = ".".join(str(p) for p in item["loc"] if isinstance(p, int) or str(p).isidentifier())
                raise ValueError(f"{where}: {item['msg'].removeprefix('Value error, ')}") from None
    return fields
