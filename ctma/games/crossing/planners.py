"""A scripted planning team for the Crossing that sees the whole state: the yardstick for the ceiling.

:class:`HarvestPlanner` is not a learner. It reads the engine's state (positions, orientations, tag counters,
apple values) and steers every agent so that an agent stands on each apple cell the moment it regrows,
which is what the ceiling (:mod:`ctma.games.crossing.ceiling`) counts. It never fires its laser.

Each step, for every env:

1. **Duties.** Every agent serves pile 1 (the apples outside the crossed region) or pile 2 (inside it).
   ``plan="straight"``: everyone serves pile 2 from the start (pile-1 apples are eaten only in passing).
   ``plan="relay"``: a *keeper* serves pile 1 from the start; a *returner* walks to pile 2, eats one apple
   there and comes back to pile 1; once it stands on a pile-1 cell the keeper leaves, eats one pile-2 apple
   and stays. Everybody else serves pile 2. All ten agents eat at pile 2 at least once (they all cross)
   and pile 1 is never left unattended. The keeper also leaves when it has just enough time left to cross.
2. **Assignment.** Each apple cell is *due* at the step it is edible again. Cells are taken in order of due
   step, then north to south; each gets the free agent of its pile that can be there with the least
   lateness (ties: the nearer, then the lower index). A cell on which another agent stands belongs to that
   agent. At pile 2, an agent that must still eat there chooses first; agents still more than a regrowth
   period from their pile keep the cell they chose (re-matching them every step makes them zig-zag).
3. **Moves**, simulated in the engine's index order so that no move is wasted on a cell that will be taken:
   a step that shortens the breadth-first distance to the agent's cell, heading for the nearest edible
   apple on its shortest routes when it is the nearest agent passing it, and keeping off the other pile's
   apples otherwise; around agents that block the way, a search that treats them as walls. An agent on its
   cell waits there (it eats when the apple regrows).

The game and the planner have no randomness, so every episode of a batch is the same episode; the planner
computes each distinct state once per step.

Use it through the evaluation protocol, which builds the env with the planner's ``env_factory``::

    planner = HarvestPlanner(plan="relay")
    report = evaluate(planner.actor_factory, protocol=EvalProtocolConfig.baseline(),
                      env_factory=planner.env_factory, factory=True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ctma.eval.metrics import PAPER_CROSSED_REGION
from ctma.games.crossing.ceiling import UNREACHABLE, Geometry
from ctma.games.crossing.config import NOOP, CrossingConfig
from ctma.sims.paths import breadth_first
from ctma.sims.protocol import Zone

PlannerPlan = Literal["straight", "relay"]
PLANNER_PLANS: tuple[PlannerPlan, ...] = ("straight", "relay")

# World steps (dx, dy) of the directions 0 UP, 1 RIGHT, 2 DOWN, 3 LEFT; a move action a goes (a + o) mod 4.
_STEPS = ((0, -1), (1, 0), (0, 1), (-1, 0))
NEAR, FAR = 0, 1
_KEEP_MARGIN = 8  # steps of spare time the keeper keeps for its walk to pile 2


@dataclass
class _Memory:
    """What one env's team remembers between steps: the relay's progress and the agents' commitments."""

    returner_crossed: bool = False
    keeper_relieved: bool = False
    keeper_crossed: bool = False
    targets: tuple[int, ...] = ()  # the apple each agent headed for last step (-1: none)
    target_due: tuple[int, ...] = ()  # that apple's due step when it was chosen

    def copy(self) -> _Memory:
        return _Memory(self.returner_crossed, self.keeper_relieved, self.keeper_crossed, self.targets,
                       self.target_due)

    def key(self) -> bytes:
        flags = bytes([self.returner_crossed, self.keeper_relieved, self.keeper_crossed])
        return flags + np.array(self.targets + self.target_due, dtype=np.int64).tobytes()


class HarvestPlanner:
    """A scripted team that harvests both piles on the regrowth schedule (see the module docstring).

    Args:
        config: The game (default: the paper's). Its map, spawns, regrowth and team size are used.
        plan: ``"straight"`` (all to pile 2 and stay) or ``"relay"`` (everyone crosses, pile 1 kept).
        crossed_region: The region whose apples form pile 2.
        keeper: Agent that keeps pile 1 (relay); default the agent farthest from pile 2.
        returner: Agent that comes back to pile 1 (relay); default the agent next farthest from pile 2.

    Raises:
        ValueError: For an unknown plan, a map without apples on both sides, or bad agent indices.
    """

    def __init__(
        self,
        config: CrossingConfig | None = None,
        plan: PlannerPlan = "relay",
        crossed_region: Zone = PAPER_CROSSED_REGION,
        keeper: int | None = None,
        returner: int | None = None,
    ) -> None:
        if plan not in PLANNER_PLANS:
            raise ValueError(f"unknown plan {plan!r}; allowed: {', '.join(PLANNER_PLANS)}")
        self.config = config if config is not None else CrossingConfig()
        self.plan = plan
        self.geometry = Geometry.of(self.config, crossed_region)
        geo = self.geometry
        if not geo.far.any():
            raise ValueError(f"the map has no apple inside the crossed region {crossed_region}")
        self.num_agents = self.config.num_agents
        self.regrowth = self.config.apple_regrowth_steps
        self.pile = np.where(geo.far, FAR, NEAR)
        self.cell_index = {cell: a for a, cell in enumerate(geo.cells)}
        self.walls = self.config.grid.walls
        spawn_to_far = [int(geo.to_far[s]) for s in self.config.spawns]
        by_distance = sorted(range(self.num_agents), key=lambda j: (-spawn_to_far[j], j))
        self.keeper = by_distance[0] if keeper is None else int(keeper)
        self.returner = by_distance[1 % self.num_agents] if returner is None else int(returner)
        if plan == "relay":
            if not (~geo.far).any():
                raise ValueError("the relay plan needs apples outside the crossed region (pile 1)")
            if self.num_agents < 2:
                raise ValueError("the relay plan needs at least 2 agents (a keeper and a returner)")
            for name, j in (("keeper", self.keeper), ("returner", self.returner)):
                if not 0 <= j < self.num_agents:
                    raise ValueError(f"{name} {j} out of range 0..{self.num_agents - 1}")
            if self.keeper == self.returner:
                raise ValueError("keeper and returner must be different agents")
        self.env: Any = None
        self.episode_length = self.config.episode_length
        self._memory: list[_Memory] = []

    # ------------------------------------------------------------------ wiring into the protocol

    def bind(self, env: Any) -> Any:
        """Watch ``env`` (the Crossing's batched sim, :class:`~ctma.games.crossing.engine.CrossingVecEnv`); returns it.

        Raises:
            ValueError: If the env plays another map, team size, spawns or regrowth than the planner's config.
        """
        theirs, mine = env.config, self.config
        for name in ("map", "num_agents", "spawns", "apple_regrowth_steps"):
            if getattr(theirs, name) != getattr(mine, name):
                raise ValueError(f"the env's {name} ({getattr(theirs, name)!r}) differs from the planner's "
                                 f"({getattr(mine, name)!r}); build the planner with the env's config")
        self.env = env
        self.episode_length = theirs.episode_length
        self._memory = [_Memory() for _ in range(env.num_envs)]
        return env

    def env_factory(self, num_envs: int, config: CrossingConfig) -> Any:
        """``env_factory(num_envs, config)`` for :func:`ctma.eval.protocol.evaluate`: the config's batched sim
        (:func:`~ctma.sims.protocol.make_vec_sim`), bound."""
        from ctma.sims.protocol import make_vec_sim

        return self.bind(make_vec_sim(config, num_envs))

    def actor_factory(self, case: str, num_envs: int) -> HarvestPlanner:
        """``factory(case, num_envs)`` for :func:`ctma.eval.protocol.evaluate`: the planner itself."""
        del case, num_envs
        return self

    # ------------------------------------------------------------------ acting

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Actions (E, N) for the bound env's current state (the observations are not needed)."""
        env = self.env
        if env is None:
            raise RuntimeError("HarvestPlanner is not bound to an env: build the env with planner.env_factory")
        if env.frame == 0 or len(self._memory) != env.num_envs:
            self._memory = [_Memory() for _ in range(env.num_envs)]
        positions = env.positions
        orientations = env.orientations
        values = env.apple_values
        counters = env.tag_counters
        now = int(env.frame)
        actions = np.full((env.num_envs, self.num_agents), NOOP, dtype=np.int64)
        cache: dict[bytes, tuple[np.ndarray, _Memory]] = {}
        for e in range(env.num_envs):
            memory = self._memory[e]
            key = b"".join(
                np.ascontiguousarray(a).tobytes() for a in (positions[e], orientations[e], values[e], counters[e])
            ) + memory.key()
            if key not in cache:
                state = memory.copy()
                cache[key] = (self._act(now, positions[e], orientations[e], values[e], state), state)
            actions[e], state = cache[key]
            self._memory[e] = state.copy()
        return actions

    def _act(
        self, now: int, positions: np.ndarray, orientations: np.ndarray, values: np.ndarray, memory: _Memory
    ) -> np.ndarray:
        """One env's actions; updates ``memory`` (relay roles)."""
        alive = positions[:, 0] >= 0
        cell_of = [tuple(int(v) for v in p) for p in positions]
        # An apple whose value is -regrowth was eaten in the last step, by the agent standing on it.
        just_ate = [
            alive[j] and cell_of[j] in self.cell_index and values[self.cell_index[cell_of[j]]] == -self.regrowth
            for j in range(self.num_agents)
        ]
        duty = self._duties(now, cell_of, alive, just_ate, memory)
        due = now + np.maximum(0, -values)
        targets = self._assign(now, cell_of, alive, due, duty, memory)
        return self._moves(now, cell_of, orientations, alive, due, targets, duty)

    def _duties(
        self, now: int, cell_of: list[tuple[int, int]], alive: np.ndarray, just_ate: list[bool], memory: _Memory
    ) -> np.ndarray:
        """The pile each agent serves this step (NEAR or FAR)."""
        duty = np.full(self.num_agents, FAR)
        if self.plan == "straight":
            return duty
        keeper, returner = self.keeper, self.returner
        on_far = [just_ate[j] and self.pile[self.cell_index[cell_of[j]]] == FAR for j in range(self.num_agents)]
        memory.returner_crossed = bool(memory.returner_crossed or on_far[returner])
        memory.keeper_crossed = bool(memory.keeper_crossed or on_far[keeper])
        # Home: on or next to a pile-1 cell (the keeper may be standing on the only one).
        returner_home = bool(alive[returner]) and min(
            int(self.geometry.from_cell[a][cell_of[returner]]) for a in np.nonzero(self.pile == NEAR)[0]
        ) <= 1
        if memory.returner_crossed and returner_home:
            memory.keeper_relieved = True
        if alive[keeper] and not memory.keeper_crossed:
            left = self.episode_length - 1 - now
            if int(self.geometry.to_far[cell_of[keeper]]) + _KEEP_MARGIN >= left:
                memory.keeper_relieved = True  # no time to wait for the returner any longer
        duty[keeper] = FAR if memory.keeper_relieved else NEAR
        duty[returner] = NEAR if memory.returner_crossed else FAR
        return duty

    def _assign(
        self,
        now: int,
        cell_of: list[tuple[int, int]],
        alive: np.ndarray,
        due: np.ndarray,
        duty: np.ndarray,
        memory: _Memory,
    ) -> list[int | None]:
        """The apple index each agent heads for (None: none assigned)."""
        geo = self.geometry
        apples = range(len(geo.cells))
        occupant = {cell_of[j]: j for j in range(self.num_agents) if alive[j]}
        targets: list[int | None] = [None] * self.num_agents
        taken: set[int] = set()

        def arrival(j: int, a: int) -> int:
            holder = occupant.get(geo.cells[a])
            if holder is not None and holder != j:
                return UNREACHABLE  # another agent stands there: the cell is its
            return now + max(int(geo.from_cell[a][cell_of[j]]) - 1, 0)

        def give(a: int, agents: list[int]) -> None:
            """Give apple a to the agent of ``agents`` that can be there with the least lateness."""
            scores = [(max(0, arrival(j, a) - int(due[a])), arrival(j, a), j) for j in agents
                      if targets[j] is None and duty[j] == self.pile[a] and arrival(j, a) < UNREACHABLE]
            if scores:
                targets[min(scores)[2]] = a
                taken.add(a)

        period = self.regrowth + 1
        live = [j for j in range(self.num_agents) if alive[j]]
        pile_distance = {j: min(int(geo.from_cell[a][cell_of[j]]) for a in apples if self.pile[a] == duty[j])
                         for j in live}
        present = [j for j in live if pile_distance[j] <= period]
        away = [j for j in live if pile_distance[j] > period]
        must_cross = []
        if self.plan == "relay":
            must_cross = [j for j, done in ((self.returner, memory.returner_crossed),
                                            (self.keeper, memory.keeper_crossed)) if not done and duty[j] == FAR]
        # 1. At pile 2, an agent that must still eat there (relay) takes the apple it can eat soonest.
        for j in must_cross:
            if j in present:
                options = [(max(arrival(j, a), int(due[a])), a) for a in apples
                           if self.pile[a] == FAR and a not in taken and arrival(j, a) < UNREACHABLE]
                if options:
                    targets[j] = min(options)[1]
                    taken.add(targets[j])
        # 2. Agents at their pile (within a regrowth period of it) serve its apples in order of due step.
        for a in sorted(apples, key=lambda a: (int(due[a]), int(geo.cells[a][1]), a)):
            if a not in taken:
                give(a, present)
        # 3. Agents on their way keep the apple they chose while it stays free and uneaten (re-matching every
        # step makes them zig-zag), else take what the agents at the pile left.
        away.sort(key=lambda j: (j not in must_cross, j))
        for j in away:
            a, chosen_due = (memory.targets[j], memory.target_due[j]) if memory.targets else (-1, -1)
            if a >= 0 and a not in taken and duty[j] == self.pile[a]:
                if int(due[a]) == max(chosen_due, now) and arrival(j, a) < UNREACHABLE:
                    targets[j] = a
                    taken.add(a)
        for a in sorted(apples, key=lambda a: (int(due[a]), int(geo.cells[a][1]), a)):
            if a not in taken:
                give(a, away)
        memory.targets = tuple(-1 if a is None else a for a in targets)
        memory.target_due = tuple(-1 if a is None else int(due[a]) for a in targets)
        return targets

    def _moves(
        self,
        now: int,
        cell_of: list[tuple[int, int]],
        orientations: np.ndarray,
        alive: np.ndarray,
        due: np.ndarray,
        targets: list[int | None],
        duty: np.ndarray,
    ) -> np.ndarray:
        """Actions that walk each agent toward its target, resolving moves in the engine's index order."""
        geo = self.geometry
        width, height = self.config.grid.width, self.config.grid.height
        occupied = {cell_of[j] for j in range(self.num_agents) if alive[j]}
        goals = [self._goal(cell_of[j], targets[j], int(duty[j])) if alive[j] else None
                 for j in range(self.num_agents)]
        # An edible apple on an agent's shortest route is worth the visit only to the nearest such agent (ties:
        # lower index): the others would find it eaten, and crowding onto one route costs steps in the
        # index-order moves.
        claimed: dict[int, list[tuple[int, int]]] = {}
        for a in range(len(geo.cells)):
            if due[a] > now:
                continue
            passing = [
                j for j, g in enumerate(goals)
                if g is not None and int(geo.from_cell[a][cell_of[j]]) + int(geo.from_cell[g][geo.cells[a]])
                == int(geo.from_cell[g][cell_of[j]])
            ]
            if passing:
                nearest = min(passing, key=lambda j: (int(geo.from_cell[a][cell_of[j]]), j))
                claimed.setdefault(nearest, []).append(geo.cells[a])
        actions = np.full(self.num_agents, NOOP, dtype=np.int64)
        for j in range(self.num_agents):
            if not alive[j]:
                continue
            here = cell_of[j]
            goal = goals[j]
            if goal is None or geo.cells[goal] == here:
                continue
            field = geo.from_cell[goal]
            d_here = int(field[here])
            options = []
            for direction, (dx, dy) in enumerate(_STEPS):
                nxt = (here[0] + dx, here[1] + dy)
                if not (0 <= nxt[0] < width and 0 <= nxt[1] < height) or self.walls[nxt]:
                    continue
                if int(field[nxt]) != d_here - 1 or nxt in occupied:
                    continue
                # Prefer eating a claimed apple now, then heading for the nearest one still on the way.
                on_way = [int(geo.from_cell[self.cell_index[c]][nxt]) for c in claimed.get(j, [])
                          if int(geo.from_cell[self.cell_index[c]][nxt]) + int(field[c]) == d_here - 1]
                # Keep off the other pile's apples otherwise: they are someone else's to eat on time.
                foreign = nxt in self.cell_index and self.pile[self.cell_index[nxt]] != duty[j]
                options.append((min(on_way, default=UNREACHABLE), foreign, direction, nxt))
            if not options:
                step = self._detour(here, goal, occupied)
                if step is None:
                    continue
                direction, nxt = step
            else:
                _, _, direction, nxt = min(options)
            actions[j] = (direction - int(orientations[j])) % 4
            occupied.discard(here)
            occupied.add(nxt)
        return actions

    def _goal(self, here: tuple[int, int], target: int | None, duty: int) -> int | None:
        """The apple an agent walks to: its own, else (still on its way) its pile's nearest, else none."""
        if target is not None:
            return target
        if here in self.cell_index and self.pile[self.cell_index[here]] == duty:
            return None  # parked on an apple of its pile: it eats there when the apple regrows
        own = [a for a in range(len(self.geometry.cells)) if self.pile[a] == duty]
        nearest = min(own, key=lambda a: (int(self.geometry.from_cell[a][here]), a))
        if int(self.geometry.from_cell[nearest][here]) > 1:
            return nearest  # walk toward its pile even with no apple of its own yet
        return None

    def _detour(
        self, here: tuple[int, int], goal: int, occupied: set[tuple[int, int]]
    ) -> tuple[int, tuple[int, int]] | None:
        """The first step of a shortest path to apple ``goal`` that treats the other agents as walls."""
        target = self.geometry.cells[goal]
        width, height = self.config.grid.width, self.config.grid.height
        walls = self.walls
        search = breadth_first(
            [target],
            lambda c: 0 <= c[0] < width and 0 <= c[1] < height and not walls[c] and (c not in occupied or c == here),
            is_goal=lambda c: c == here,
        )
        if search.goal is None:
            return None
        parent = search.parents[here]
        if parent is None or parent in occupied:
            return None
        dx, dy = parent[0] - here[0], parent[1] - here[1]
        return _STEPS.index((dx, dy)), parent


__all__ = ["PLANNER_PLANS", "HarvestPlanner", "PlannerPlan"]
