"""The crawler scout (``"crawler"``): plays the game with one or more of the team's agents (the others stay
put) and learns only from their observations. Its policy is greedy coverage: take the single action (a move or
a turn) whose next view holds the most unknown cells; when none shows anything new, walk the shortest known
path (:func:`~ctma.sims.paths.breadth_first`) to the nearest cell from which something unknown can be seen.
Walking onto apples eats them, so it also sees them regrow.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from pydantic import Field, field_validator

from ctma.config import ConfigError, StrictModel
from ctma.games.crossing.config import (
    BACKWARD,
    FORWARD,
    NOOP,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
)
from ctma.games.crossing.engine import US, CrossingVecEnv
from ctma.games.crossing.scouts.base import (
    DIRECTION_STEPS,
    CrossingScout,
    Observer,
    Perception,
    decode_observation,
    view_cells,
    view_rects,
)
from ctma.games.crossing.scouts.sims import SimBuildConfig
from ctma.roles.base import GameLike, register_role
from ctma.roles.world import (
    Cell,
    WorldModel,
)
from ctma.sims.paths import breadth_first


@register_role("scout", "crawler")
class CrawlerScout(CrossingScout):
    """Explores by playing: drives some of the team's agents with a greedy coverage policy.

    The crawlers perceive only their own observations (the game's view box, decoded with their pose) and know
    their own pose (read from the engine as proprioception). Other agents of the game take NOOP. Each step,
    each crawler in turn takes the move or turn whose next view holds the most unknown cells of interest
    (cells on the map side of the border ring: x, y >= -1, and up to the ring once the size is known); cells
    another crawler will see this step do not count twice. With nothing new in reach of one action it walks,
    by the shortest path over known walkable cells, towards the nearest cell from which something unknown can
    be seen; it avoids cells where it sees a teammate. Ties are broken at random from ``seed``. It stops when
    no crawler has anything left to see or the step budget runs out.
    """

    class Config(StrictModel):
        """Parameters of :class:`CrawlerScout`."""

        steps: int = Field(400, ge=0, le=1_000_000, description="steps of the game to play")
        agents: list[int] = Field([0], min_length=1, description="the game agents that crawl (one team)")
        stop_when_complete: bool = Field(
            True,
            description="stop once nothing is left to see; else turn on the spot, watching, until `steps`",
        )
        sims: SimBuildConfig = Field(default_factory=SimBuildConfig)

        @field_validator("agents")
        @classmethod
        def _distinct(cls, agents: list[int]) -> list[int]:
            if len(set(agents)) != len(agents) or min(agents) < 0:
                raise ValueError(f"agents must be distinct indices >= 0, got {agents}")
            return agents

    def explore(
        self, game: GameLike, seed: int | None = None, *, observer: Observer | None = None
    ) -> WorldModel:
        """Crawl the game; see :meth:`Scout.explore`."""
        config = self.config
        env = self._game_env(game)
        agents = list(config.agents)
        if max(agents) >= env.num_agents:
            raise ConfigError(f"crawler agents {agents} out of range 0..{env.num_agents - 1}")
        teams = {env.config.team_of[i] for i in agents}
        if len(teams) != 1:
            raise ConfigError(
                f"crawler agents {agents} belong to several teams {sorted(teams)}; use one team"
            )
        spawn = self._team_spawn(env, teams.pop())
        world = WorldModel(spawn, source=f"scout:{self.id or type(self).__name__}")
        from ctma.seeding import (
            numpy_rng,
        )  # here, not at the top: ctma.seeding imports torch, and the registry
        # imports this module whenever it loads the built-in roles

        rng = numpy_rng(0 if seed is None else seed, "scout", "crawler")
        planner = _CoveragePlanner(env.config.view_width, env.config.view_depth)
        observations = env.reset(packed=True)[0]
        self._perceive(env, world, agents, observations, 0, observer)
        actions = np.full((env.num_envs, env.num_agents), NOOP, dtype=np.int64)
        for _ in range(config.steps):
            poses = self._poses(env, agents)
            chosen = planner.plan(world, poses, self._teammates(agents, poses, observations), rng)
            if all(action is None for action in chosen) and config.stop_when_complete:
                break
            # A crawler with nothing left to see keeps turning on the spot: it watches food regrow around it.
            actions[0, agents] = [ROTATE_RIGHT if action is None else action for action in chosen]
            observations = env.step(actions, packed=True).observations[0]
            self._perceive(env, world, agents, observations, env.frame, observer)
        return world

    @staticmethod
    def _poses(env: CrossingVecEnv, agents: Sequence[int]) -> list[tuple[int, int, int] | None]:
        """Each crawler's (x, y, orientation) from proprioception, or None while it is tagged out."""
        positions, orientations = env.positions[0], env.orientations[0]
        return [
            None
            if positions[i, 0] < 0
            else (int(positions[i, 0]), int(positions[i, 1]), int(orientations[i]))
            for i in agents
        ]

    @staticmethod
    def _teammates(
        agents: Sequence[int], poses: Sequence[tuple[int, int, int] | None], observations: np.ndarray
    ) -> set[tuple[int, int]]:
        """Cells where the crawlers see a teammate now (their observations' US layer), their own excluded."""
        seen: set[tuple[int, int]] = set()
        for agent, pose in zip(agents, poses, strict=True):
            if pose is None:
                continue
            cells = view_cells(pose[0], pose[1], pose[2], *observations[agent].shape)
            mask = (observations[agent] & np.uint8(US)) != 0
            seen.update((int(cx), int(cy)) for cx, cy in cells[mask])
        return seen - {(p[0], p[1]) for p in poses if p is not None}

    def _perceive(
        self,
        env: CrossingVecEnv,
        world: WorldModel,
        agents: Sequence[int],
        observations: np.ndarray,
        frame: int,
        observer: Observer | None,
    ) -> None:
        """Record each crawler's observation, decoded with its pose."""
        for agent, pose in zip(agents, self._poses(env, agents), strict=True):
            if pose is None:
                continue  # a tagged agent's observation is all zeros: nothing was seen
            x, y, orientation = pose
            cells, bits = decode_observation(observations[agent], x, y, orientation)
            world.record(cells, bits, frame)
            world.visit(x, y)
            if observer is not None:
                observer(Perception(frame, cells, bits, (x, y), orientation, agent))


class _CoveragePlanner:
    """Greedy coverage over a world model: information gain of each action, then shortest paths."""

    def __init__(self, view_width: int, view_depth: int) -> None:
        self.view_width = view_width
        self.view_depth = view_depth
        self.rects = view_rects(view_width, view_depth)

    def plan(
        self,
        world: WorldModel,
        poses: Sequence[tuple[int, int, int] | None],
        teammates: set[tuple[int, int]],
        rng: np.random.Generator,
    ) -> list[int | None]:
        """One action per crawler (None: nothing left to see, or tagged out).

        Args:
            world: What is known so far.
            poses: Each crawler's (x, y, orientation), None while tagged out.
            teammates: Cells where the crawlers currently see a teammate (to be walked around).
            rng: Tie-breaking.
        """
        box_x0, box_y0, interest = self._interest(world)
        walkable = world.connected()
        ox, oy = world.origin
        # Earlier crawlers move first (index order), so a later one must avoid where they are going.
        claimed: set[tuple[int, int]] = set()
        actions: list[int | None] = []
        for pose in poses:
            if pose is None:
                actions.append(None)
                continue
            gains = self._gains(interest)
            others = {(p[0], p[1]) for p in poses if p is not None and p != pose}
            blocked = (teammates | others | claimed) - {(pose[0], pose[1])}
            action, next_pose = self._choose(pose, gains, (box_x0, box_y0), walkable, (ox, oy), blocked, rng)
            actions.append(action)
            if next_pose is not None:
                claimed.add((next_pose[0], next_pose[1]))
                # Cells this crawler will see next step are not worth another crawler's step.
                x0, x1, y0, y1 = self._rect(next_pose)
                interest[
                    max(x0 - box_x0, 0) : max(x1 - box_x0 + 1, 0),
                    max(y0 - box_y0, 0) : max(y1 - box_y0 + 1, 0),
                ] = False
        return actions

    def _interest(self, world: WorldModel) -> tuple[int, int, np.ndarray]:
        """(x0, y0, bool [x, y]): unknown cells worth seeing, over a box from the ring's north-west corner."""
        width, height = world.size
        reach = world.connected()
        ox, oy = world.origin
        cells = np.argwhere(reach)
        far_x = int(cells[:, 0].max()) + ox if len(cells) else max(x for x, _ in world.spawn)
        far_y = int(cells[:, 1].max()) + oy if len(cells) else max(y for _, y in world.spawn)
        reach_out = max(self.view_width, self.view_depth)
        x1 = width if width is not None else far_x + reach_out
        y1 = height if height is not None else far_y + reach_out
        box_w, box_h = x1 + 2, y1 + 2  # from -1 to x1, y1 inclusive
        state = world.layer("state", -1, -1, box_w, box_h)
        return -1, -1, state == Cell.UNKNOWN

    def _gains(self, interest: np.ndarray) -> np.ndarray:
        """Int (4, box_w, box_h): interesting cells in the view box of each orientation from each box cell."""
        box_w, box_h = interest.shape
        table = np.zeros((box_w + 1, box_h + 1), dtype=np.int64)
        table[1:, 1:] = interest.cumsum(axis=0).cumsum(axis=1)
        xs = np.arange(box_w)[:, None]
        ys = np.arange(box_h)[None, :]
        gains = np.empty((4, box_w, box_h), dtype=np.int64)
        for o, (dx0, dx1, dy0, dy1) in enumerate(self.rects):
            a0 = np.clip(xs + dx0, 0, box_w)
            a1 = np.clip(xs + dx1 + 1, 0, box_w)
            b0 = np.clip(ys + dy0, 0, box_h)
            b1 = np.clip(ys + dy1 + 1, 0, box_h)
            gains[o] = table[a1, b1] - table[a0, b1] - table[a1, b0] + table[a0, b0]
        return gains

    def _choose(
        self,
        pose: tuple[int, int, int],
        gains: np.ndarray,
        box_origin: tuple[int, int],
        walkable: np.ndarray,
        canvas_origin: tuple[int, int],
        blocked: set[tuple[int, int]],
        rng: np.random.Generator,
    ) -> tuple[int | None, tuple[int, int, int] | None]:
        """The action for one crawler and its pose after the action (None when it has nothing to do)."""
        x, y, o = pose
        bx, by = box_origin
        box_w, box_h = gains.shape[1:]

        def gain(cx: int, cy: int, orientation: int) -> int:
            ix, iy = cx - bx, cy - by
            return int(gains[orientation, ix, iy]) if 0 <= ix < box_w and 0 <= iy < box_h else 0

        def free(cx: int, cy: int) -> bool:
            ix, iy = cx - canvas_origin[0], cy - canvas_origin[1]
            inside = 0 <= ix < walkable.shape[0] and 0 <= iy < walkable.shape[1]
            return inside and bool(walkable[ix, iy]) and (cx, cy) not in blocked

        options: list[tuple[int, int, tuple[int, int, int]]] = [
            (gain(x, y, (o + 1) % 4), ROTATE_RIGHT, (x, y, (o + 1) % 4)),
            (gain(x, y, (o + 3) % 4), ROTATE_LEFT, (x, y, (o + 3) % 4)),
        ]
        for action in (FORWARD, STEP_RIGHT, BACKWARD, STEP_LEFT):
            dx, dy = DIRECTION_STEPS[(action + o) % 4]
            if free(x + dx, y + dy):
                options.append((gain(x + dx, y + dy, o), action, (x + dx, y + dy, o)))
        best = max(value for value, _, _ in options)
        if best > 0:
            ties = [option for option in options if option[0] == best]
            _, action, next_pose = ties[int(rng.integers(len(ties)))]
            return action, next_pose
        return self._walk_to_frontier(pose, gains, box_origin, free, rng)

    def _walk_to_frontier(
        self,
        pose: tuple[int, int, int],
        gains: np.ndarray,
        box_origin: tuple[int, int],
        free: Callable[[int, int], bool],
        rng: np.random.Generator,
    ) -> tuple[int | None, tuple[int, int, int] | None]:
        """First step of the shortest known path to the nearest cell with something unknown in view."""
        x, y, o = pose
        bx, by = box_origin
        best_view = gains.max(axis=0)
        box_w, box_h = best_view.shape

        def sees_unknown(cell: tuple[int, int]) -> bool:
            ix, iy = cell[0] - bx, cell[1] - by
            return 0 <= ix < box_w and 0 <= iy < box_h and best_view[ix, iy] > 0

        def shuffled_neighbours(cell: tuple[int, int]) -> list[tuple[int, int]]:
            # A fresh random order per expanded cell, so that ties between frontier cells break at random.
            steps = [DIRECTION_STEPS[d] for d in rng.permutation(4)]
            return [(cell[0] + dx, cell[1] + dy) for dx, dy in steps]

        search = breadth_first([(x, y)], lambda c: free(*c), sees_unknown, shuffled_neighbours)
        parents, target = search.parents, search.goal
        if target is None:
            return None, None
        if target == (x, y):
            # Something unknown lies behind: turn towards the orientation that sees most.
            facing = int(np.argmax(gains[:, x - bx, y - by]))
            action = ROTATE_RIGHT if (facing - o) % 4 in (1, 2) else ROTATE_LEFT
            return action, (x, y, (o + (1 if action == ROTATE_RIGHT else 3)) % 4)
        step = target
        while parents[step] != (x, y):
            step = parents[step]  # type: ignore[assignment]
        direction = DIRECTION_STEPS.index((step[0] - x, step[1] - y))
        return (direction - o) % 4, (step[0], step[1], o)

    def _rect(self, pose: tuple[int, int, int]) -> tuple[int, int, int, int]:
        """Map rectangle (x0, x1, y0, y1), inclusive, of the view from ``pose``."""
        x, y, o = pose
        dx0, dx1, dy0, dy1 = self.rects[o]
        return x + dx0, x + dx1, y + dy0, y + dy1
