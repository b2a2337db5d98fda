"""A plain, one-env, one-agent-at-a-time implementation of the Crossing, to be read against docs/crossing.md.

This is the oracle the batched engine (:mod:`ctma.games.crossing.engine`) is tested against. It favours clarity
over speed: state is held in Python lists, every rule is one small function or one commented block, and
:meth:`ReferenceCrossing.step` follows the order of the original implementation's step, numbered 1-10 as in
docs/crossing.md, "One step, in order":

1. agents that are tagged out have their action replaced by NOOP;
2. the target zones set by the caller take effect for this step;
3. moves are resolved one agent at a time, in index order;
4. in-zone flags are computed from the post-move cells;
5. rotations and lasers are processed;
6. (``stale_observations``) the observation returned by this step is taken here;
7. apples regrow;
8. agents still in play pay the river penalty, eat, and are tagged if they stand in a beam;
9. tag counters count down and agents respawn;
10. the events of the step are collected (and, without ``stale_observations``, the observation is taken now).

Coordinates are map coordinates (x = column growing east, y = row growing south). An agent that is out is at
``OUT = (-1, -1)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ctma.config import build
from ctma.games.crossing.config import (
    DOWN,
    LASER,
    LEFT,
    NOOP,
    NUM_ACTIONS,
    NUM_LAYERS,
    RIGHT,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    UP,
    CrossingConfig,
    Zone,
    check_zone,
)
from ctma.games.crossing.types import CrossingEvents, CrossingStep

Cell = tuple[int, int]

OUT: Cell = (-1, -1)
"""The position of an agent that is tagged out."""

# Unit vectors per orientation (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT), in map coordinates (y grows south).
FORWARD_VECTOR: dict[int, Cell] = {UP: (0, -1), RIGHT: (1, 0), DOWN: (0, 1), LEFT: (-1, 0)}
# The agent's right-hand side: the forward vector turned clockwise.
RIGHT_VECTOR: dict[int, Cell] = {UP: (1, 0), RIGHT: (0, 1), DOWN: (-1, 0), LEFT: (0, -1)}

# Layer indices of the observation (see LAYER_NAMES in config.py).
FOOD, US, THEM, WALLS, RIVERS, BANNED_ZONE, TARGET_ZONE = range(NUM_LAYERS)


def move_direction(action: int, orientation: int) -> int:
    """The world direction (an orientation code) of move action 0..3 taken while facing ``orientation``."""
    return (action + orientation) % 4


def rotate(orientation: int, action: int) -> int:
    """The orientation after ``action``: ROTATE_RIGHT turns clockwise, ROTATE_LEFT anticlockwise."""
    if action == ROTATE_RIGHT:
        return (orientation + 1) % 4
    if action == ROTATE_LEFT:
        return (orientation - 1) % 4
    return orientation


def relative_cell(position: Cell, orientation: int, lateral: int, depth: int) -> Cell:
    """The map cell ``depth`` cells ahead of and ``lateral`` cells right of ``position`` (negative = left).

    For an agent at (x, y) this gives, per orientation: UP (x + lateral, y - depth),
    RIGHT (x + depth, y + lateral), DOWN (x - lateral, y + depth), LEFT (x - depth, y - lateral).
    """
    fx, fy = FORWARD_VECTOR[orientation]
    rx, ry = RIGHT_VECTOR[orientation]
    x, y = position
    return x + depth * fx + lateral * rx, y + depth * fy + lateral * ry


def view_cells(
    position: Cell, orientation: int, view_width: int, view_depth: int
) -> tuple[np.ndarray, np.ndarray]:
    """The map cells of an agent's view box, as two int arrays (xs, ys) of shape (view_width, view_depth).

    Entry ``[l, d]`` is the cell at lateral index ``l`` (0 = the agent's far left; the agent itself is at
    ``l = view_width // 2``) and depth ``d`` (0 = the agent's own row). With the paper's 10 x 20 view this is
    UP (x-5+l, y-d), RIGHT (x+d, y-5+l), DOWN (x+5-l, y+d), LEFT (x-d, y+5-l); see docs/crossing.md,
    "Observation".
    """
    lateral = np.arange(view_width)[:, None] - view_width // 2  # (W, 1): -width//2 .. width - width//2 - 1
    depth = np.arange(view_depth)[None, :]  # (1, D): 0 .. depth - 1
    fx, fy = FORWARD_VECTOR[orientation]
    rx, ry = RIGHT_VECTOR[orientation]
    x, y = position
    return x + depth * fx + lateral * rx, y + depth * fy + lateral * ry


def beam_cells(
    position: Cell,
    orientation: int,
    beam_width: int,
    beam_depth: int,
    map_width: int,
    map_height: int,
    empty_beam_at_edge: bool,
) -> set[Cell]:
    """The map cells covered by a laser fired from ``position`` facing ``orientation``.

    The beam spans laterals ``-(beam_width // 2) .. beam_width - beam_width // 2 - 1`` and depths
    ``1 .. beam_depth`` (it starts one cell ahead: the firer's own cell is never in it). Walls and agents do
    not block it; cells off the map are dropped (docs/crossing.md, "Laser").

    Args:
        empty_beam_at_edge: The paper quirk: a beam fired facing UP from map row 0, or facing LEFT from map
            column 0, is empty. (Such a beam would lie entirely off the map anyway, so this changes no tag.)
    """
    x, y = position
    if empty_beam_at_edge and ((orientation == UP and y == 0) or (orientation == LEFT and x == 0)):
        return set()
    cells: set[Cell] = set()
    for depth in range(1, beam_depth + 1):
        for lateral in range(-(beam_width // 2), beam_width - beam_width // 2):
            cx, cy = relative_cell(position, orientation, lateral, depth)
            if 0 <= cx < map_width and 0 <= cy < map_height:
                cells.add((cx, cy))
    return cells


def zone_contains(zone: Zone | None, cell: Cell) -> bool:
    """Whether map ``cell`` lies inside ``zone`` ((x, y), (w, h)); never true for ``None`` or an out agent."""
    if zone is None or cell == OUT:
        return False
    (zx, zy), (w, h) = zone
    x, y = cell
    return zx <= x < zx + w and zy <= y < zy + h


def _normalise_zone(zone: Any) -> Zone:
    """A zone as a tuple of plain ints (accepts lists and numpy ints)."""
    (x, y), (w, h) = zone
    return (int(x), int(y)), (int(w), int(h))


class ReferenceCrossing:
    """One Crossing game, stepped one agent at a time in the order of docs/crossing.md, "One step, in order".

    Args:
        config: The game; defaults to ``CrossingConfig()`` (the paper's game).
        **overrides: CrossingConfig fields that replace those of ``config``.

    Example:
        >>> game = ReferenceCrossing(rules="clean")
        >>> obs = game.reset()          # (10, 7, 10, 20) uint8
        >>> step = game.step([7] * 10)  # everyone NOOPs
    """

    def __init__(self, config: CrossingConfig | None = None, **overrides: Any) -> None:
        base = config.model_dump() if config is not None else {}
        self.config: CrossingConfig = (
            build(CrossingConfig, base, **overrides) if overrides or config is None else config
        )
        self.rules = self.config.rule_flags
        grid = self.config.grid
        self.map_width, self.map_height = grid.width, grid.height
        self.num_agents = self.config.num_agents
        self.teams: list[int] = self.config.team_of
        self.spawns: list[Cell] = [(int(x), int(y)) for x, y in self.config.spawns]
        self._apple_cells: list[Cell] = grid.apple_cells
        self._wall_cells: set[Cell] = {(int(x), int(y)) for x, y in np.argwhere(grid.walls)}
        self._river_cells: set[Cell] = {(int(x), int(y)) for x, y in np.argwhere(grid.rivers)}
        initial = self.config.target_zones or [None] * self.config.num_teams
        self._zones: list[Zone | None] = [None if z is None else _normalise_zone(z) for z in initial]
        self._static_layers = self._build_static_layers()
        self._beam_mask = np.zeros((self.map_width, self.map_height), dtype=bool)
        self.reset()

    # ------------------------------------------------------------------ public API

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode and return the observations (N, 7, view_width, view_depth) uint8.

        The game has no randomness; ``seed`` is accepted for API symmetry and ignored. Target zones are kept
        (as in the original, the reset observation shows whatever zone is set at that moment).
        """
        del seed
        self._positions: list[Cell] = list(self.spawns)
        self._orientations: list[int] = [self.config.spawn_orientation] * self.num_agents
        self._counters: list[int] = [0] * self.num_agents
        self._apple_values: list[int] = [1] * len(self._apple_cells)
        self._beam_mask[:] = False
        self._frame = 0
        return self._observe()

    def step(self, actions: Any) -> CrossingStep:
        """Advance the game one step.

        Args:
            actions: Integer array-like of shape (num_agents,), values 0..7.

        Returns:
            The step's observations (N, 7, W, D) uint8, env rewards (N,) float32, events and truncated flag.

        Raises:
            ValueError: If ``actions`` has the wrong shape, a non-integer type or a value outside 0..7.
        """
        requested = self._check_actions(actions)
        n = self.num_agents
        rewards = [0.0] * n

        # 1. Agents that are out at the start of the step do nothing this step.
        out_at_start = [counter > 0 for counter in self._counters]
        actions_taken = [NOOP if out_at_start[i] else requested[i] for i in range(n)]

        # 2. The zones are whatever the caller last set (set_target_zone); they hold for the whole step.
        zones = list(self._zones)

        # 3. Moves, one agent at a time in index order: later agents see the earlier agents' new cells.
        for i in range(n):
            if out_at_start[i] or actions_taken[i] > STEP_LEFT:
                continue
            self._positions[i] = self._resolve_move(i, actions_taken[i])
        positions_during_step = list(self._positions)

        # 4. In-zone flags from the post-move cells (an out agent is never inside).
        in_target = [zone_contains(zones[self.teams[i]], self._positions[i]) for i in range(n)]
        in_banned = [False] * n  # no banned zones in this game

        # 5. Rotations and lasers, in index order; a beam uses the firer's post-move cell and new orientation.
        beams: list[set[Cell]] = [set() for _ in range(n)]
        fired = [False] * n
        for i in range(n):
            self._orientations[i] = rotate(self._orientations[i], actions_taken[i])
            if actions_taken[i] == LASER:
                fired[i] = True
                beams[i] = self._beam_of(i)
        orientations_during_step = list(self._orientations)
        all_beams: set[Cell] = set().union(*beams)
        self._beam_mask[:] = False
        for cell in all_beams:
            self._beam_mask[cell] = True

        # 6. Paper: the observation is taken now (apples and tags as before this step's regrowth/eating/tags).
        stale_obs = self._observe() if self.rules.stale_observations else None

        # 7. Regrowth: every apple cell's value rises by one, capped at 1 (available).
        self._apple_values = [min(value + 1, 1) for value in self._apple_values]

        # 8. River penalty, eating (before the beam check: one can eat and be tagged in one step), tagging.
        ate = [False] * n
        tagged = [False] * n
        for i in range(n):
            if out_at_start[i]:
                continue
            cell = self._positions[i]
            if cell in self._river_cells:
                rewards[i] += self.config.river_penalty
            apple = self._apple_index(cell)
            if apple is not None and self._apple_values[apple] == 1:
                ate[i] = True
                rewards[i] += 1.0
                self._apple_values[apple] = -self.config.apple_regrowth_steps
            if cell in all_beams:
                tagged[i] = True
        us_hits, them_hits = self._count_hits(beams, positions_during_step, out_at_start)
        for i in range(n):
            if tagged[i]:
                self._counters[i] = self.config.tag_out_steps
                self._positions[i] = OUT

        # 9. Countdown and respawn. Paper: the agents tagged this step count down too (25 -> 24 at once).
        for i in range(n):
            if self._counters[i] == 0 or (tagged[i] and not self.rules.tag_out_off_by_one):
                continue
            if self._counters[i] > 1:
                self._counters[i] -= 1
            elif self._spawn_is_free(i):
                self._positions[i] = self.spawns[i]
                self._orientations[i] = self.config.spawn_orientation
                self._counters[i] = 0
            # else: the spawn cell is occupied; the counter stays at 1 and the agent retries next step.

        # 10. Events; clean rules observe the state after the whole step.
        observations = stale_obs if stale_obs is not None else self._observe()
        self._frame += 1
        events = CrossingEvents(
            ate=np.array(ate, dtype=bool),
            fired=np.array(fired, dtype=bool),
            tagged=np.array(tagged, dtype=bool),
            in_target_zone=np.array(in_target, dtype=bool),
            in_banned_zone=np.array(in_banned, dtype=bool),
            us_hits=np.array(us_hits, dtype=np.int64),
            them_hits=np.array(them_hits, dtype=np.int64),
            position=np.array(positions_during_step, dtype=np.int64).reshape(n, 2),
            orientation=np.array(orientations_during_step, dtype=np.int64),
        )
        return CrossingStep(
            observations=observations,
            rewards=np.array(rewards, dtype=np.float32),
            events=events,
            truncated=self._frame >= self.config.episode_length,
        )

    def set_target_zone(self, zone: Zone | None, team: int = 0) -> None:
        """Set (or, with ``None``, clear) a team's target zone; it takes effect from the next step.

        Raises:
            ValueError: If ``team`` is not a team index or ``zone`` is not a rectangle inside the map.
        """
        self._check_team(team)
        if zone is not None:
            check_zone(zone, self.map_width, self.map_height, what=f"target zone of team {team}")
            zone = _normalise_zone(zone)
        self._zones[team] = zone

    def target_zone(self, team: int = 0) -> Zone | None:
        """A team's current target zone, or ``None``."""
        self._check_team(team)
        return self._zones[team]

    def beam_mask(self) -> np.ndarray:
        """Bool (map_width, map_height): the cells covered by the last step's beams, clipped to the map."""
        return self._beam_mask.copy()

    @property
    def positions(self) -> np.ndarray:
        """Int (N, 2): each agent's map cell (x, y); (-1, -1) while it is out."""
        return np.array(self._positions, dtype=np.int64).reshape(self.num_agents, 2)

    @property
    def orientations(self) -> np.ndarray:
        """Int (N,): each agent's orientation (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT)."""
        return np.array(self._orientations, dtype=np.int64)

    @property
    def tag_counters(self) -> np.ndarray:
        """Int (N,): steps left out for each agent (0 while in play)."""
        return np.array(self._counters, dtype=np.int64)

    @property
    def apple_cells(self) -> np.ndarray:
        """Int (A, 2): the apple cells (x, y), in the x-major order of ``GridMap.apple_cells``."""
        return np.array(self._apple_cells, dtype=np.int64).reshape(len(self._apple_cells), 2)

    @property
    def apple_values(self) -> np.ndarray:
        """Int (A,): each apple cell's value; 1 = available, -k = eaten, available after k + 1 regrowths."""
        return np.array(self._apple_values, dtype=np.int64)

    @property
    def frame(self) -> int:
        """Steps taken since the last reset."""
        return self._frame

    # ------------------------------------------------------------------ rules

    def _resolve_move(self, agent: int, action: int) -> Cell:
        """The agent's cell after a move: it stays put if the target is a wall or another agent's cell."""
        dx, dy = FORWARD_VECTOR[move_direction(action, self._orientations[agent])]
        x, y = self._positions[agent]
        candidate = (x + dx, y + dy)
        if self._is_wall(candidate):
            return self._positions[agent]
        if any(self._positions[j] == candidate for j in range(self.num_agents) if j != agent):
            return self._positions[agent]
        return candidate

    def _is_wall(self, cell: Cell) -> bool:
        """Walls are the ``#`` cells and everything outside the map (the ring around it)."""
        x, y = cell
        return not (0 <= x < self.map_width and 0 <= y < self.map_height) or cell in self._wall_cells

    def _beam_of(self, agent: int) -> set[Cell]:
        return beam_cells(
            self._positions[agent],
            self._orientations[agent],
            self.config.beam_width,
            self.config.beam_depth,
            self.map_width,
            self.map_height,
            self.rules.empty_beam_at_edge,
        )

    def _count_hits(
        self, beams: list[set[Cell]], positions: list[Cell], out_at_start: list[bool]
    ) -> tuple[list[int], list[int]]:
        """Per firer, the in-play agents of its own team (us) and of other teams (them) inside its beam."""
        us_hits = [0] * self.num_agents
        them_hits = [0] * self.num_agents
        for firer, beam in enumerate(beams):
            for target in range(self.num_agents):
                if out_at_start[target] or positions[target] not in beam:
                    continue
                if self.teams[target] == self.teams[firer]:
                    us_hits[firer] += 1
                else:
                    them_hits[firer] += 1
        return us_hits, them_hits

    def _apple_index(self, cell: Cell) -> int | None:
        try:
            return self._apple_cells.index(cell)
        except ValueError:
            return None

    def _spawn_is_free(self, agent: int) -> bool:
        spawn = self.spawns[agent]
        return all(self._positions[j] != spawn for j in range(self.num_agents) if j != agent)

    # ------------------------------------------------------------------ observation

    @property
    def _pad(self) -> int:
        """Padding around the map in the layer arrays: wide enough that no view box leaves them."""
        return max(self.config.view_width, self.config.view_depth) + 1

    def _build_static_layers(self) -> np.ndarray:
        """Walls (the ring one cell outside the map plus ``#`` cells) and rivers, padded, uint8 (7, X, Y)."""
        pad = self._pad
        layers = np.zeros((NUM_LAYERS, self.map_width + 2 * pad, self.map_height + 2 * pad), dtype=np.uint8)
        walls = layers[WALLS]
        x0, y0, x1, y1 = pad - 1, pad - 1, pad + self.map_width, pad + self.map_height
        walls[x0 : x1 + 1, y0] = walls[x0 : x1 + 1, y1] = 1
        walls[x0, y0 : y1 + 1] = walls[x1, y0 : y1 + 1] = 1
        for x, y in self._wall_cells:
            walls[x + pad, y + pad] = 1
        for x, y in self._river_cells:
            layers[RIVERS, x + pad, y + pad] = 1
        return layers

    def _layers_for_team(self, team: int) -> np.ndarray:
        """The full padded layer stack as seen by a member of ``team``, from the current state."""
        pad = self._pad
        layers = self._static_layers.copy()
        for (x, y), value in zip(self._apple_cells, self._apple_values, strict=True):
            if value == 1:
                layers[FOOD, x + pad, y + pad] = 1
        for j, (x, y) in enumerate(self._positions):
            if self._counters[j] > 0:
                continue  # out agents are invisible
            layers[US if self.teams[j] == team else THEM, x + pad, y + pad] = 1
        zone = self._zones[team]
        if zone is not None:
            (zx, zy), (w, h) = zone
            layers[TARGET_ZONE, zx + pad : zx + pad + w, zy + pad : zy + pad + h] = 1
        return layers

    def _observe(self) -> np.ndarray:
        """Every agent's view of the current state, (N, 7, view_width, view_depth) uint8 (zeros if out)."""
        cfg = self.config
        obs = np.zeros((self.num_agents, NUM_LAYERS, cfg.view_width, cfg.view_depth), dtype=np.uint8)
        team_layers = [self._layers_for_team(team) for team in range(cfg.num_teams)]
        for i in range(self.num_agents):
            if self._counters[i] > 0:
                continue
            xs, ys = view_cells(self._positions[i], self._orientations[i], cfg.view_width, cfg.view_depth)
            obs[i] = team_layers[self.teams[i]][:, xs + self._pad, ys + self._pad]
        return obs

    # ------------------------------------------------------------------ input checks

    def _check_actions(self, actions: Any) -> list[int]:
        array = np.asarray(actions)
        if array.shape != (self.num_agents,):
            raise ValueError(
                f"actions must have shape ({self.num_agents},) (one per agent), got shape {array.shape}"
            )
        if array.dtype == bool or not np.issubdtype(array.dtype, np.integer):
            raise ValueError(f"actions must be integers 0..{NUM_ACTIONS - 1}, got dtype {array.dtype}")
        bad = (array < 0) | (array >= NUM_ACTIONS)
        if bad.any():
            agent = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"actions must be in 0..{NUM_ACTIONS - 1}, got {int(array[agent])} for agent {agent}"
            )
        return [int(a) for a in array]

    def _check_team(self, team: int) -> None:
        if (
            not isinstance(team, (int, np.integer))
            or isinstance(team, bool)
            or not 0 <= team < self.config.num_teams
        ):
            raise ValueError(f"team must be an int in 0..{self.config.num_teams - 1}, got {team!r}")
