"""The batched Crossing engine: many independent games stepped together with numpy.

State arrays carry a leading env axis. Agents stand on a zero-padded grid stored flat (index ``x * Y + y`` of
the padded ``[x, y]`` array), and every cell holds a bitmask of the seven observation layers, one grid per team
(the US and THEM bits depend on the observer's team). Observations are then one fancy-index gather of precomputed
per-orientation offset tables: no per-agent Python loop. Only movement, which the rules resolve one agent at a
time in index order, loops over agents, vectorised across envs.

The rules are those of ``docs/crossing.md``; :class:`ctma.games.crossing.reference.ReferenceCrossing` is the
readable oracle this engine is tested against.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ctma.games.crossing.config import (
    LASER,
    LEFT,
    NOOP,
    NUM_ACTIONS,
    NUM_LAYERS,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    UP,
    CrossingConfig,
    Zone,
    check_zone,
)
from ctma.games.crossing.types import CrossingEvents, CrossingStep

# Bit of each observation layer in the packed cell value, in layer order.
FOOD, US, THEM, WALL, RIVER, BANNED, TARGET = (1 << k for k in range(NUM_LAYERS))

# World step of each direction d (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT) as (dx, dy).
_DIRECTION_STEPS = ((0, -1), (1, 0), (0, 1), (-1, 0))


def unpack_observations(packed: np.ndarray) -> np.ndarray:
    """Unpack observations whose bit k is layer k into a uint8 layer axis.

    Args:
        packed: uint8 array of shape (..., view_width, view_depth).

    Returns:
        uint8 array of shape (..., 7, view_width, view_depth) holding 0 or 1.
    """
    packed = np.asarray(packed, dtype=np.uint8)
    out = np.empty(packed.shape[:-2] + (NUM_LAYERS,) + packed.shape[-2:], dtype=np.uint8)
    for layer in range(NUM_LAYERS):  # one shift per layer into a preallocated array beats broadcasting
        np.bitwise_and(np.right_shift(packed, layer), 1, out=out[..., layer, :, :])
    return out


class CrossingVecEnv:
    """``num_envs`` Crossing games stepped in lockstep.

    Args:
        num_envs: Number of independent games.
        config: The game; defaults to the paper's (``CrossingConfig()``).
        **overrides: Fields of :class:`CrossingConfig` that replace those of ``config``.

    Example:
        >>> env = CrossingVecEnv(4, rules="clean")
        >>> obs = env.reset()                      # (4, 10, 7, 10, 20) uint8
        >>> step = env.step(np.full((4, 10), 7))   # everyone NOOPs
    """

    def __init__(self, num_envs: int = 1, config: CrossingConfig | None = None, **overrides: Any) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if config is None:
            config = CrossingConfig(**overrides)
        elif overrides:
            config = CrossingConfig(**{**config.model_dump(), **overrides})
        self.config = config
        self.num_envs = int(num_envs)
        self.num_agents = config.num_agents
        self.num_teams = config.num_teams
        self.rules = config.rule_flags
        grid = config.grid
        self.width, self.height = grid.width, grid.height
        self.observation_shape = (NUM_LAYERS, config.view_width, config.view_depth)
        self._build_layout(config)
        self._zones = np.zeros((self.num_envs, self.num_teams, 4), dtype=np.int64)  # x, y, w, h; w = 0: none
        for team, zone in enumerate(config.target_zones or []):
            if zone is not None:
                self._zones[:, team] = _zone_array(zone)
        self._zones_dirty = np.ones((self.num_envs, self.num_teams), dtype=bool)
        self._alloc_state()
        self.reset()

    # ------------------------------------------------------------------ layout (fixed per config)

    def _build_layout(self, config: CrossingConfig) -> None:
        """Precompute the padded grid, lookup tables and offset tables that every step reuses."""
        grid = config.grid
        left = config.view_width // 2
        right = config.view_width - left - 1
        beam_side = config.beam_width // 2
        # Padding large enough that views and beams never leave the padded array.
        pad = max(left, right, config.view_depth - 1, beam_side, config.beam_depth) + 1
        self._pad = pad
        self._X, self._Y = grid.width + 2 * pad, grid.height + 2 * pad
        X, Y = self._X, self._Y
        self._cells = X * Y

        walls = np.zeros((X, Y), dtype=bool)
        walls[pad - 1 : pad + grid.width + 1, [pad - 1, pad + grid.height]] = True
        walls[[pad - 1, pad + grid.width], pad - 1 : pad + grid.height + 1] = True
        walls[pad : pad + grid.width, pad : pad + grid.height] |= grid.walls
        rivers = np.zeros((X, Y), dtype=bool)
        rivers[pad : pad + grid.width, pad : pad + grid.height] = grid.rivers
        self._wall_flat = walls.ravel()
        self._river_flat = rivers.ravel()
        self._static_bits = (walls * WALL | rivers * RIVER).astype(np.uint8).ravel()

        apple_xy = np.array(grid.apple_cells, dtype=np.int64).reshape(-1, 2)
        self._apple_xy = apple_xy
        self._apple_flat = (apple_xy[:, 0] + pad) * Y + (apple_xy[:, 1] + pad)
        self._apple_of_cell = np.full(self._cells, -1, dtype=np.int64)
        self._apple_of_cell[self._apple_flat] = np.arange(len(apple_xy))

        spawns = np.array(config.spawns, dtype=np.int64)
        self._spawn_flat = (spawns[:, 0] + pad) * Y + (spawns[:, 1] + pad)
        self._team = np.array(config.team_of, dtype=np.int64)
        self._same_team = self._team[:, None] == self._team[None, :]
        # Agent bits as seen in each team's grid: US for teammates, THEM for the others.
        self._agent_bits = np.where(
            self._team[None, :] == np.arange(self.num_teams)[:, None], US, THEM
        ).astype(np.uint8)  # [team, agent]

        # Observation offsets per orientation: view cell (lateral l, depth d) relative to the agent.
        lat = np.arange(config.view_width)[:, None] - left
        dep = np.arange(config.view_depth)[None, :]
        views = []
        for dx, dy in (
            (lat + 0 * dep, -dep + 0 * lat),  # UP: (x - left + l, y - d)
            (dep + 0 * lat, lat + 0 * dep),  # RIGHT: (x + d, y - left + l)
            (-lat + 0 * dep, dep + 0 * lat),  # DOWN: (x + left - l, y + d)
            (-dep + 0 * lat, -lat + 0 * dep),  # LEFT: (x - d, y + left - l)
        ):
            views.append(dx * Y + dy)
        self._view_offsets = np.stack(views).astype(np.int32)  # (4, W, D)

        # Flat step of each (orientation, action): moves are relative to facing, other actions stay put.
        move = np.zeros((4, NUM_ACTIONS), dtype=np.int64)
        for o in range(4):
            for a in range(4):
                step_x, step_y = _DIRECTION_STEPS[(a + o) % 4]
                move[o, a] = step_x * Y + step_y
        self._move_flat = move
        self._beam_lat = (-beam_side, config.beam_width - beam_side - 1)
        self._grid_base = (np.arange(self.num_envs)[:, None] * self.num_teams + self._team[None, :]) * self._cells

    def __setstate__(self, state: dict) -> None:
        # Pickling (copy.deepcopy, SuperSuit's vector envs, multiprocessing) stores each array on its own, so
        # the flat view of the grids would come back as a separate copy: re-link it.
        self.__dict__.update(state)
        self._grid_flat = self._grid.reshape(-1)

    def _alloc_state(self) -> None:
        E, N = self.num_envs, self.num_agents
        if E * self.num_teams * self._cells >= 2**31:  # observation gathers use int32 indices
            raise ValueError(f"num_envs={E} is too large for this map: the grids would exceed 2**31 cells")
        self._grid = np.zeros((E, self.num_teams, self._cells), dtype=np.uint8)
        self._grid_flat = self._grid.reshape(-1)
        self._occupied = np.zeros((E, self._cells), dtype=bool)
        self._pos = np.zeros((E, N), dtype=np.int64)  # padded flat cell; meaningless while out
        self._orient = np.zeros((E, N), dtype=np.int64)
        self._counter = np.zeros((E, N), dtype=np.int64)  # 0 = in play
        self._apples = np.ones((E, len(self._apple_flat)), dtype=np.int64)
        self._beams = np.zeros((E, N), dtype=bool)  # firers with a non-empty beam in the last step
        self._beam_pos = np.zeros((E, N), dtype=np.int64)
        self._beam_orient = np.zeros((E, N), dtype=np.int64)
        self.frame = 0

    # ------------------------------------------------------------------ public API

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        """Start a new episode in every env and return the first observations.

        The game has no randomness; ``seed`` is accepted for API symmetry and ignored. Target zones persist across
        resets, as in the original (set them again after reset to change them).

        Args:
            seed: Ignored (the Crossing is deterministic).
            packed: Return packed observations (bit k = layer k) instead of a layer axis.

        Returns:
            uint8 (num_envs, num_agents, 7, W, D), or (num_envs, num_agents, W, D) when ``packed``.
        """
        del seed
        E = self.num_envs
        self._pos[:] = self._spawn_flat[None, :]
        self._orient[:] = self.config.spawn_orientation
        self._counter[:] = 0
        self._apples[:] = 1
        self._beams[:] = False
        self._occupied[:] = False
        self._occupied[np.arange(E)[:, None], self._pos] = True
        self._grid[:] = self._static_bits[None, None, :]
        self._write_food_bits()
        self._zones_dirty[:] = True
        self._apply_zones()
        self._set_agent_bits(*np.nonzero(np.ones((E, self.num_agents), dtype=bool)))
        self.frame = 0
        return self._observe(self._counter == 0, packed)

    def step(self, actions: np.ndarray | Sequence[Sequence[int]], packed: bool = False) -> CrossingStep:
        """Advance every env by one step.

        Args:
            actions: Integers in 0..7 of shape (num_envs, num_agents).
            packed: Return packed observations.

        Returns:
            The :class:`CrossingStep`: observations, env rewards (apples and river penalty), events, truncation.

        Raises:
            ValueError: If ``actions`` has the wrong shape, dtype or values.
        """
        actions = self._check_actions(actions)
        E, N = self.num_envs, self.num_agents
        rules = self.rules
        envs = np.arange(E)

        # 1. Agents out of play (tagged) have their action replaced by NOOP.
        alive = self._counter == 0
        actions = np.where(alive, actions, NOOP)
        # 2. Zone masks are rebuilt from the zones set since the last step.
        self._apply_zones()
        # 3. Movement, one agent at a time in index order (later agents see earlier agents' new cells).
        old_pos = self._pos.copy()
        step_flat = self._move_flat[self._orient, actions]
        for i in range(N):
            current = self._pos[:, i]
            candidate = current + step_flat[:, i]
            ok = alive[:, i] & (step_flat[:, i] != 0) & ~self._wall_flat[candidate] & ~self._occupied[envs, candidate]
            moved = envs[ok]
            self._occupied[moved, current[ok]] = False
            self._occupied[moved, candidate[ok]] = True
            self._pos[ok, i] = candidate[ok]
        self._move_agent_bits(old_pos, alive)
        # 4. In-zone flags from the post-move positions.
        x, y = self._map_xy(self._pos)
        in_zone = alive & self._inside_team_zone(x, y)
        # 5. Rotations, then lasers fired from the post-move cell with the post-rotation orientation.
        self._orient = np.where(actions == ROTATE_RIGHT, (self._orient + 1) % 4, self._orient)
        self._orient = np.where(actions == ROTATE_LEFT, (self._orient + 3) % 4, self._orient)
        fired = actions == LASER
        beam_on = fired.copy()
        if rules.empty_beam_at_edge:
            beam_on &= ~(((self._orient == UP) & (y == 0)) | ((self._orient == LEFT) & (x == 0)))
        hits = self._beam_hits(x, y, beam_on, alive)  # (E, firer, target)
        self._beams, self._beam_pos, self._beam_orient = beam_on, self._pos.copy(), self._orient.copy()
        # 6. The paper's observation is taken here: before regrowth, eating and tagging.
        observations = self._observe(alive, packed) if rules.stale_observations else None
        # 7. Apples regrow before anyone eats.
        np.minimum(self._apples + 1, 1, out=self._apples)
        # 8. Agents in play eat the apple under them (one agent per cell), then get tagged if in a beam.
        rewards = np.zeros((E, N), dtype=np.float32)
        on_river = alive & self._river_flat[self._pos]
        rewards[on_river] += np.float32(self.config.river_penalty)
        apple = self._apple_of_cell[self._pos]
        on_apple = alive & (apple >= 0)
        ate = np.zeros((E, N), dtype=bool)
        ate[on_apple] = self._apples[np.nonzero(on_apple)[0], apple[on_apple]] == 1
        eaten_env, eaten_agent = np.nonzero(ate)
        self._apples[eaten_env, apple[ate]] = -self.config.apple_regrowth_steps
        rewards[ate] += 1.0
        self._write_food_bits()
        tagged = alive & hits.any(axis=1)
        position = np.where(alive[..., None], np.stack([x, y], axis=-1), -1)
        self._tag_out(tagged)
        orientation = self._orient.copy()  # before respawns reset it: the event is this step's orientation
        # 9. Tag countdown and respawn.
        self._countdown()
        self.frame += 1
        if observations is None:
            observations = self._observe(self._counter == 0, packed)
        team_hits = hits & alive[:, None, :]
        us_hits = (team_hits & self._same_team[None]).sum(axis=2)
        events = CrossingEvents(
            ate=ate,
            fired=fired,
            tagged=tagged,
            in_target_zone=in_zone,
            in_banned_zone=np.zeros((E, N), dtype=bool),
            us_hits=us_hits,
            them_hits=team_hits.sum(axis=2) - us_hits,
            position=position,
            orientation=orientation,
        )
        truncated = self.frame >= self.config.episode_length
        return CrossingStep(observations, rewards, events, truncated)

    def set_target_zone(self, zone: Zone | None, team: int = 0, envs: int | Sequence[int] | None = None) -> None:
        """Set (or clear, with ``None``) a team's target zone; it takes effect at the next step or reset.

        Args:
            zone: ((x, y), (w, h)) in map coordinates, inside the map, or None.
            team: The team whose zone moves.
            envs: The envs to change: None for all, one index, or a sequence of indices.

        Raises:
            ValueError: If the zone lies outside the map or the team or env index is out of range.
        """
        if not 0 <= team < self.num_teams:
            raise ValueError(f"team {team} out of range 0..{self.num_teams - 1}")
        rect = np.zeros(4, dtype=np.int64)
        if zone is not None:
            check_zone(zone, self.width, self.height, what="target zone")
            rect = _zone_array(zone)
        index = self._env_index(envs)
        self._zones[index, team] = rect
        self._zones_dirty[index, team] = True

    def target_zone(self, env_index: int = 0, team: int = 0) -> Zone | None:
        """The target zone currently set for ``team`` in env ``env_index``."""
        x, y, w, h = (int(v) for v in self._zones[env_index, team])
        return None if w == 0 else ((x, y), (w, h))

    @property
    def positions(self) -> np.ndarray:
        """(num_envs, num_agents, 2) map (x, y) of each agent, (-1, -1) while out of play."""
        x, y = self._map_xy(self._pos)
        out = self._counter != 0
        return np.where(out[..., None], -1, np.stack([x, y], axis=-1))

    @property
    def orientations(self) -> np.ndarray:
        """(num_envs, num_agents) orientation codes (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT)."""
        return self._orient.copy()

    @property
    def tag_counters(self) -> np.ndarray:
        """(num_envs, num_agents) tag-out counters; 0 while in play."""
        return self._counter.copy()

    @property
    def apple_cells(self) -> np.ndarray:
        """(num_apples, 2) map (x, y) of every apple cell, x-major order."""
        return self._apple_xy.copy()

    @property
    def apple_values(self) -> np.ndarray:
        """(num_envs, num_apples) regrowth values; 1 means the apple is available."""
        return self._apples.copy()

    def beam_mask(self, env_index: int = 0) -> np.ndarray:
        """Bool (width, height): the map cells covered by the last step's laser beams in one env."""
        mask = np.zeros((self.width, self.height), dtype=bool)
        lat_lo, lat_hi = self._beam_lat
        for firer in np.nonzero(self._beams[env_index])[0]:
            fx, fy = (int(v) for v in self._map_xy(self._beam_pos[env_index, firer]))
            for depth in range(1, self.config.beam_depth + 1):
                for lateral in range(lat_lo, lat_hi + 1):
                    cx, cy = _beam_cell(fx, fy, int(self._beam_orient[env_index, firer]), lateral, depth)
                    if 0 <= cx < self.width and 0 <= cy < self.height:
                        mask[cx, cy] = True
        return mask

    # ------------------------------------------------------------------ internals

    def _check_actions(self, actions: Any) -> np.ndarray:
        array = np.asarray(actions)
        expected = (self.num_envs, self.num_agents)
        if array.shape != expected:
            raise ValueError(f"actions must have shape (num_envs, num_agents) = {expected}, got {array.shape}")
        if array.dtype.kind not in "iu":
            raise ValueError(f"actions must be integers in 0..{NUM_ACTIONS - 1}, got dtype {array.dtype}")
        if array.size and (array.min() < 0 or array.max() >= NUM_ACTIONS):
            raise ValueError(
                f"actions must lie in 0..{NUM_ACTIONS - 1}, got values {int(array.min())}..{int(array.max())}"
            )
        return array.astype(np.int64, copy=False)

    def _env_index(self, envs: int | Sequence[int] | None) -> np.ndarray:
        if envs is None:
            return np.arange(self.num_envs)
        index = np.atleast_1d(np.asarray(envs, dtype=np.int64))
        if index.size and (index.min() < 0 or index.max() >= self.num_envs):
            raise ValueError(f"env index out of range 0..{self.num_envs - 1}: {envs!r}")
        return index

    def _map_xy(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return flat // self._Y - self._pad, flat % self._Y - self._pad

    def _inside_team_zone(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        zone = self._zones[:, self._team]  # (E, N, 4): each agent's team zone
        inside_x = (x >= zone[..., 0]) & (x < zone[..., 0] + zone[..., 2])
        return inside_x & (y >= zone[..., 1]) & (y < zone[..., 1] + zone[..., 3])

    def _beam_hits(self, x: np.ndarray, y: np.ndarray, beam_on: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """Bool (E, firer, target): target stands in firer's beam (both from post-move cells)."""
        dx = x[:, None, :] - x[:, :, None]  # target minus firer
        dy = y[:, None, :] - y[:, :, None]
        o = self._orient[:, :, None]
        depth = np.select([o == 0, o == 1, o == 2], [-dy, dx, dy], -dx)
        lateral = np.select([o == 0, o == 1, o == 2], [dx, dy, -dx], -dy)
        lat_lo, lat_hi = self._beam_lat
        inside = (depth >= 1) & (depth <= self.config.beam_depth) & (lateral >= lat_lo) & (lateral <= lat_hi)
        return inside & beam_on[:, :, None] & alive[:, :, None] & alive[:, None, :]

    def _tag_out(self, tagged: np.ndarray) -> None:
        if not tagged.any():
            return
        env_idx, agent_idx = np.nonzero(tagged)
        self._clear_agent_bits(env_idx, agent_idx)
        self._occupied[env_idx, self._pos[env_idx, agent_idx]] = False
        # The paper's counter starts at tag_out_steps and this step's countdown already takes one off.
        start = self.config.tag_out_steps + (0 if self.rules.tag_out_off_by_one else 1)
        self._counter[tagged] = start

    def _countdown(self) -> None:
        out = self._counter > 0
        if not out.any():
            return
        due = self._counter == 1
        self._counter[out & ~due] -= 1
        if not due.any():
            return
        env_idx, agent_idx = np.nonzero(due)
        spawn = self._spawn_flat[agent_idx]
        free = ~self._occupied[env_idx, spawn]  # spawn points are distinct, so respawns never collide
        env_idx, agent_idx, spawn = env_idx[free], agent_idx[free], spawn[free]
        self._pos[env_idx, agent_idx] = spawn
        self._orient[env_idx, agent_idx] = self.config.spawn_orientation
        self._counter[env_idx, agent_idx] = 0
        self._occupied[env_idx, spawn] = True
        self._set_agent_bits(env_idx, agent_idx)

    def _observe(self, visible: np.ndarray, packed: bool) -> np.ndarray:
        """Gather every agent's view; agents not ``visible`` (out of play) get all zeros."""
        # int32 indices and np.take into a fresh array are several times faster than int64 fancy indexing.
        index = self._view_offsets[self._orient]
        index += (self._grid_base + self._pos).astype(np.int32)[..., None, None]
        obs = np.empty(index.shape, dtype=np.uint8)
        np.take(self._grid_flat, index, out=obs)
        hidden = ~visible
        if hidden.any():
            obs[hidden] = 0
        return obs if packed else unpack_observations(obs)

    def _write_food_bits(self) -> None:
        food = np.where(self._apples == 1, FOOD, 0).astype(np.uint8)  # (E, A)
        cells = self._grid[:, :, self._apple_flat]
        self._grid[:, :, self._apple_flat] = (cells & ~np.uint8(FOOD)) | food[:, None, :]

    def _apply_zones(self) -> None:
        if not self._zones_dirty.any():
            return
        env_idx, team_idx = np.nonzero(self._zones_dirty)
        zones = self._zones[env_idx, team_idx]
        px = np.arange(self._X)[None, :, None] - self._pad
        py = np.arange(self._Y)[None, None, :] - self._pad
        x0, y0, w, h = (zones[:, k, None, None] for k in range(4))
        inside = (px >= x0) & (px < x0 + w) & (py >= y0) & (py < y0 + h)
        cells = self._grid[env_idx, team_idx] & ~np.uint8(TARGET)
        self._grid[env_idx, team_idx] = cells | (inside.reshape(len(env_idx), -1) * np.uint8(TARGET))
        self._zones_dirty[:] = False

    def _agent_cells(self, env_idx: np.ndarray, agent_idx: np.ndarray, pos: np.ndarray | None = None) -> np.ndarray:
        """Flat grid indices (teams, k) of the given agents' cells in every team's grid."""
        cells = self._pos[env_idx, agent_idx] if pos is None else pos
        team_base = (env_idx[None, :] * self.num_teams + np.arange(self.num_teams)[:, None]) * self._cells
        return team_base + cells[None, :]

    def _set_agent_bits(self, env_idx: np.ndarray, agent_idx: np.ndarray) -> None:
        index = self._agent_cells(env_idx, agent_idx)
        self._grid_flat[index] |= self._agent_bits[:, agent_idx]

    def _clear_agent_bits(self, env_idx: np.ndarray, agent_idx: np.ndarray, pos: np.ndarray | None = None) -> None:
        index = self._agent_cells(env_idx, agent_idx, pos)
        self._grid_flat[index] &= ~self._agent_bits[:, agent_idx]

    def _move_agent_bits(self, old_pos: np.ndarray, alive: np.ndarray) -> None:
        moved = alive & (old_pos != self._pos)
        if not moved.any():
            return
        env_idx, agent_idx = np.nonzero(moved)
        # Clear every old cell before setting any new one: a new cell may be another mover's old cell.
        self._clear_agent_bits(env_idx, agent_idx, old_pos[env_idx, agent_idx])
        self._set_agent_bits(env_idx, agent_idx)


def _zone_array(zone: Zone) -> np.ndarray:
    (x, y), (w, h) = zone
    return np.array([x, y, w, h], dtype=np.int64)


def _beam_cell(x: int, y: int, orientation: int, lateral: int, depth: int) -> tuple[int, int]:
    """Map cell at (lateral, depth) in the frame of an agent at (x, y) facing ``orientation``."""
    if orientation == 0:
        return x + lateral, y - depth
    if orientation == 1:
        return x + depth, y + lateral
    if orientation == 2:
        return x - lateral, y + depth
    return x - depth, y - lateral
