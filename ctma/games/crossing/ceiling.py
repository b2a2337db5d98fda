"""The ceiling: an upper bound on the apples a perfect team can eat in one Crossing episode.

The bound rests on three facts of the game (docs/crossing.md, "One step, in order", "Apples", "Tag-out and
respawn"), all read from :class:`~ctma.games.crossing.config.CrossingConfig`:

1. **Regrowth is deterministic and per cell.** Eating sets the cell's value to ``-apple_regrowth_steps`` and
   every step adds one (capped at 1) before anyone eats, so an apple eaten at step t is edible again at
   step ``t + P`` with the *period* ``P = apple_regrowth_steps + 1`` (16 in the paper), whatever its
   neighbours do. Two eats of one cell are at least P steps apart.
2. **Agents walk one cell per step.** Agent j, spawned at s_j, stands on cell c after step t (0-based) only
   if ``t >= d(s_j, c) - 1``, d the breadth-first distance around walls (:mod:`ctma.sims.paths`). Other
   agents only block; a tag only sends an agent back to its own spawn, ``tag_out_steps - 1`` steps later
   under the ``paper`` rules (``tag_out_steps`` under ``clean``), so it never brings a cell closer.
3. **An agent eats at most one apple per step**, the one under it.

A *plan* restricts where agents may eat (e.g. "everybody walks straight to pile 2 and stays"). For every
agent j and apple cell c the plan gives the steps at which j may eat at c (a union of intervals that contains
every step at which j *can* be there under the plan); :func:`plan_windows` builds them. The bound is then

* **per cell:** a cell whose first eat is at step f is eaten at most ``eats(U_c, f)`` times, the greedy count
  of P-spaced steps from f inside U_c, the union over agents of the cell's windows (greedy earliest is
  optimal for points at least P apart in a union of intervals);
* **first eats are distinct (agent, step) slots** (fact 3): the first eats of the cells are an injective map
  cell -> (j, t) with t in j's window for the cell, so the team eats at most
  ``max over such maps of sum_c eats(U_c, f_c)`` apples, a maximum-weight assignment
  (:func:`max_weight_assignment`); a cell may stay uneaten (weight 0);
* **capacity:** and at most one apple per agent per allowed step in total.

Each relaxation only drops constraints (walks need not be continuous between slots, later eats need no
agent, beams need no firer), so the result is an upper bound for every team, learned or scripted, lasers
included. :func:`ceiling` computes it; the simple per-cell bound (every cell first eaten at its earliest
step) is reported beside it.

Plans (``PLANS``): ``free`` (no restriction), ``straight`` (every agent walks a shortest route to pile 2
without waiting, eating at pile 1 only as it passes, and stays), ``straight_return`` (as ``straight``, but
agents may come back to pile 1 after their first pile-2 apple, walking or by being tagged) and ``all_cross``
(every agent eats at pile 2 at least once: an agent may stay at pile 1 as long as it can still reach pile 2
before the end, or come back after eating there). Pile 2 is the apples inside the crossed region
(:data:`~ctma.eval.metrics.PAPER_CROSSED_REGION`), pile 1 the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ctma.eval.metrics import PAPER_CROSSED_REGION
from ctma.games.crossing.config import CrossingConfig
from ctma.sims.paths import breadth_first
from ctma.sims.protocol import Zone

Cell = tuple[int, int]
Interval = tuple[int, int]
"""Inclusive step range (first, last)."""
Plan = Literal["free", "straight", "straight_return", "all_cross"]
PLANS: tuple[Plan, ...] = ("free", "straight", "straight_return", "all_cross")
UNREACHABLE = 1 << 30


# ---------------------------------------------------------------------- counting eats


def regrowth_period(config: CrossingConfig) -> int:
    """P: the fewest steps between two eats of one apple cell (eaten at t, edible again at t + P)."""
    return config.apple_regrowth_steps + 1


def merge_intervals(intervals: Sequence[Interval]) -> list[Interval]:
    """The union of inclusive integer intervals: sorted, disjoint, non-adjacent (empty ones dropped)."""
    merged: list[Interval] = []
    for lo, hi in sorted((int(a), int(b)) for a, b in intervals if a <= b):
        if merged and lo <= merged[-1][1] + 1:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def max_eats(intervals: Sequence[Interval], period: int, first: int | None = None) -> int:
    """The most steps, pairwise at least ``period`` apart, that lie in ``intervals`` (and are ``>= first``).

    Taking each step as early as possible is optimal (an exchange argument), so this is a greedy count.
    """
    if period < 1:
        raise ValueError(f"period must be >= 1, got {period}")
    count = 0
    earliest = -UNREACHABLE if first is None else int(first)
    for lo, hi in merge_intervals(intervals):
        start = max(lo, earliest)
        if start <= hi:
            k = (hi - start) // period + 1
            count += k
            earliest = start + k * period
    return count


# ---------------------------------------------------------------------- distances


def distance_field(config: CrossingConfig, sources: Sequence[Cell]) -> np.ndarray:
    """Int (width, height): breadth-first steps from the nearest of ``sources`` around walls.

    Cells no source reaches hold ``UNREACHABLE``.
    """
    grid = config.grid
    walls = grid.walls.tolist()
    width, height = grid.width, grid.height
    search = breadth_first(
        [tuple(map(int, s)) for s in sources],
        lambda c: 0 <= c[0] < width and 0 <= c[1] < height and not walls[c[0]][c[1]],
    )
    # breadth_first records parents, not depths: walk the parents (each cell once) to get the depths.
    depth: dict[Cell, int] = {}
    for cell in search.parents:  # insertion order is the search order, so a parent is always seen first
        parent = search.parents[cell]
        depth[cell] = 0 if parent is None else depth[parent] + 1
    out = np.full((width, height), UNREACHABLE, dtype=np.int64)
    for (x, y), d in depth.items():
        out[x, y] = d
    return out


def earliest_step(distance: int) -> int:
    """The first step (0-based) after which an agent ``distance`` cells away can stand on a cell."""
    return max(int(distance) - 1, 0)


def tag_out_duration(config: CrossingConfig) -> int:
    """Steps a tagged agent spends off the map before it stands on its spawn again (paper: 24, clean: 25)."""
    return config.tag_out_steps - (1 if config.rule_flags.tag_out_off_by_one else 0)


@dataclass(frozen=True)
class Geometry:
    """The distances a bound needs, for one game.

    Attributes:
        cells: The apple cells, x-major (the engine's apple order).
        far: Per apple cell, whether it lies in the crossed region (pile 2).
        from_spawn: Int (agents, width, height): distance from each agent's spawn.
        from_cell: Int (apples, width, height): distance from each apple cell.
        to_far: Int (width, height): distance to the nearest pile-2 cell.
    """

    cells: list[Cell]
    far: np.ndarray
    from_spawn: np.ndarray
    from_cell: np.ndarray
    to_far: np.ndarray

    @classmethod
    def of(cls, config: CrossingConfig, crossed_region: Zone = PAPER_CROSSED_REGION) -> Geometry:
        """Measure ``config``'s map by breadth-first search."""
        cells = config.grid.apple_cells
        (rx, ry), (rw, rh) = crossed_region
        far = np.array([rx <= x < rx + rw and ry <= y < ry + rh for x, y in cells], dtype=bool)
        from_spawn = np.stack([distance_field(config, [s]) for s in config.spawns])
        shape = (config.grid.width, config.grid.height)
        from_cell = np.stack([distance_field(config, [c]) for c in cells]) if cells else np.zeros((0, *shape))
        far_cells = [c for c, f in zip(cells, far, strict=True) if f]
        to_far = distance_field(config, far_cells) if far_cells else np.full(shape, UNREACHABLE)
        return cls(cells, far, from_spawn, from_cell.astype(np.int64), to_far)


# ---------------------------------------------------------------------- plans


def plan_windows(
    config: CrossingConfig,
    plan: Plan,
    steps: int,
    crossed_region: Zone = PAPER_CROSSED_REGION,
    geometry: Geometry | None = None,
) -> list[list[list[Interval]]]:
    """Per agent and apple cell, the steps at which the agent may eat there under ``plan`` (see the module).

    Returns:
        ``windows[j][a]``: inclusive intervals of steps in 0..steps-1 for agent j and apple a (x-major order).

    Raises:
        ValueError: For an unknown plan, ``steps < 1``, or a plan other than ``free`` on a map without
            apples in ``crossed_region``.
    """
    if plan not in PLANS:
        raise ValueError(f"unknown plan {plan!r}; allowed: {', '.join(PLANS)}")
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    geo = geometry if geometry is not None else Geometry.of(config, crossed_region)
    if plan != "free" and not geo.far.any():
        raise ValueError(f"plan {plan!r} sends agents to pile 2, but no apple lies in the crossed region "
                         f"{crossed_region}; use plan 'free' or pass the region of the far pile")
    last = steps - 1
    out_steps = tag_out_duration(config)
    far_index = np.nonzero(geo.far)[0]
    windows: list[list[list[Interval]]] = []
    for j in range(config.num_agents):
        spawn_d = geo.from_spawn[j]
        far_d = [int(spawn_d[geo.cells[q]]) for q in far_index]
        first_far = min((earliest_step(d) for d in far_d if d < UNREACHABLE), default=UNREACHABLE)
        agent: list[list[Interval]] = []
        for a, cell in enumerate(geo.cells):
            d = int(spawn_d[cell])
            if d >= UNREACHABLE:
                agent.append([])
                continue
            arrive = earliest_step(d)
            if plan == "free" or geo.far[a]:
                agent.append([(arrive, last)])
                continue
            # A pile-1 cell under a plan that sends the agent to pile 2.
            intervals: list[Interval] = []
            if plan == "all_cross":
                # It may stay as long as it can still walk to pile 2 and eat there by the last step.
                to_far = int(geo.to_far[cell])
                if to_far < UNREACHABLE:
                    intervals.append((arrive, last - to_far))
            elif any(d + int(geo.from_cell[q][cell]) == fd for q, fd in zip(far_index, far_d, strict=True)):
                intervals.append((arrive, arrive))  # on a shortest route to pile 2, passed without waiting
            if plan in ("straight_return", "all_cross") and first_far < UNREACHABLE:
                intervals.append((_return_step(geo, j, a, far_index, out_steps), last))
            agent.append(merge_intervals([(lo, min(hi, last)) for lo, hi in intervals]))
        windows.append(agent)
    return windows


def _return_step(geo: Geometry, agent: int, apple: int, far_index: np.ndarray, out_steps: int) -> int:
    """The earliest step agent ``agent`` can stand on pile-1 cell ``apple`` after eating at pile 2.

    Either it walks back from the pile-2 cell it ate at, or it is tagged in the step it eats (eating comes
    before tagging) and walks from its spawn after the tag-out.
    """
    spawn_d = geo.from_spawn[agent]
    cell = geo.cells[apple]
    best = UNREACHABLE
    for q in far_index:
        eat = earliest_step(int(spawn_d[geo.cells[q]]))
        walk = eat + int(geo.from_cell[q][cell])
        tagged = eat + out_steps + max(int(spawn_d[cell]), 1)
        best = min(best, walk, tagged)
    return best


# ---------------------------------------------------------------------- the bound


@dataclass(frozen=True)
class CeilingBound:
    """An upper bound on the apples of one episode, and how it was reached.

    Attributes:
        plan: The plan bounded.
        steps: Episode length.
        num_agents: Agents in the team.
        period: Regrowth period P.
        cells: Apple cells, x-major.
        far: Per cell, whether it is a pile-2 (crossed-region) cell.
        earliest: Per cell, the earliest step any agent may eat there (``UNREACHABLE`` if none).
        first_eat: Per cell, its first-eat step in the maximising assignment (``None``: never eaten).
        eats: Per cell, the bound on its eats given ``first_eat``.
        simple_total: The per-cell bound with every cell first eaten at ``earliest``.
        capacity: One apple per agent per allowed step.
        total: The bound: min(assignment bound, capacity).
    """

    plan: str
    steps: int
    num_agents: int
    period: int
    cells: list[Cell]
    far: list[bool]
    earliest: list[int]
    first_eat: list[int | None]
    eats: list[int]
    simple_total: int
    capacity: int
    total: int
    notes: dict[str, int] = field(default_factory=dict)

    @property
    def per_agent(self) -> float:
        """The bound on apples per agent (the paper's second number)."""
        return self.total / self.num_agents

    @property
    def far_total(self) -> int:
        """The part of the assignment bound eaten at pile 2."""
        return sum(e for e, f in zip(self.eats, self.far, strict=True) if f)

    @property
    def near_total(self) -> int:
        """The part of the assignment bound eaten at pile 1."""
        return sum(e for e, f in zip(self.eats, self.far, strict=True) if not f)


def ceiling(
    config: CrossingConfig | None = None,
    plan: Plan = "free",
    steps: int | None = None,
    crossed_region: Zone = PAPER_CROSSED_REGION,
) -> CeilingBound:
    """The upper bound on the apples a team can eat in one episode under ``plan`` (see the module doc).

    Args:
        config: The game (default: the paper's, food_d37 with 10 agents).
        plan: One of :data:`PLANS`.
        steps: Episode length (default: the config's ``episode_length``, 500 in the paper's evaluation).
        crossed_region: The region whose apples form pile 2.

    Raises:
        ValueError: For an unknown plan or ``steps < 1``.
    """
    config = config if config is not None else CrossingConfig()
    steps = config.episode_length if steps is None else int(steps)
    period = regrowth_period(config)
    geo = Geometry.of(config, crossed_region)
    windows = plan_windows(config, plan, steps, crossed_region, geo)
    num_cells = len(geo.cells)
    union = [merge_intervals([iv for agent in windows for iv in agent[a]]) for a in range(num_cells)]
    earliest = [u[0][0] if u else UNREACHABLE for u in union]
    simple = sum(max_eats(u, period) for u in union)

    # Candidate first-eat slots: the first num_cells steps of each window suffice (an agent matched later in
    # a window has a free earlier step in it, which is worth at least as much).
    slots = sorted({
        (j, t)
        for j, agent in enumerate(windows)
        for a in range(num_cells)
        for lo, hi in agent[a]
        for t in range(lo, min(hi, lo + num_cells - 1) + 1)
    })
    weight = np.full((num_cells, len(slots) + num_cells), -np.inf)
    for col, (j, t) in enumerate(slots):
        for a in range(num_cells):
            if any(lo <= t <= hi for lo, hi in windows[j][a]):
                weight[a, col] = max_eats(union[a], period, first=t)
    weight[np.arange(num_cells), len(slots) + np.arange(num_cells)] = 0.0  # the cell is never eaten
    assignment = max_weight_assignment(weight) if num_cells else []
    first_eat: list[int | None] = []
    eats: list[int] = []
    for a, col in enumerate(assignment):
        if col < len(slots) and weight[a, col] > 0:
            first_eat.append(slots[col][1])
            eats.append(int(weight[a, col]))
        else:
            first_eat.append(None)
            eats.append(0)
    capacity = sum(
        sum(hi - lo + 1 for lo, hi in merge_intervals([iv for a in range(num_cells) for iv in agent[a]]))
        for agent in windows
    )
    return CeilingBound(
        plan=plan,
        steps=steps,
        num_agents=config.num_agents,
        period=period,
        cells=list(geo.cells),
        far=[bool(f) for f in geo.far],
        earliest=earliest,
        first_eat=first_eat,
        eats=eats,
        simple_total=simple,
        capacity=capacity,
        total=min(sum(eats), capacity),
    )


def max_weight_assignment(weight: np.ndarray) -> list[int]:
    """For an (n, m) weight matrix with n <= m (``-inf`` = forbidden), the column of each row in a
    maximum-weight assignment of rows to distinct columns (the Hungarian method, O(n^2 m)).

    Raises:
        ValueError: If n > m or no assignment avoids every forbidden entry.
    """
    weight = np.asarray(weight, dtype=np.float64)
    n, m = weight.shape
    if n > m:
        raise ValueError(f"need at least as many columns as rows, got {n} x {m}")
    finite = np.isfinite(weight)
    big = (np.abs(weight[finite]).sum() + 1.0) * (n + 1) if finite.any() else 1.0
    cost = np.where(finite, -weight, big)
    # Potentials u (rows) and v (columns); p[j] = the row matched to column j (1-based, 0 = none);
    # column 0 is a virtual column.
    u = np.zeros(n + 1)
    v = np.zeros(m + 1)
    p = np.zeros(m + 1, dtype=np.int64)
    way = np.zeros(m + 1, dtype=np.int64)
    for i in range(1, n + 1):
        p[0] = i
        j0 = 0
        minv = np.full(m + 1, np.inf)
        used = np.zeros(m + 1, dtype=bool)
        while True:
            used[j0] = True
            i0 = p[j0]
            reduced = cost[i0 - 1] - u[i0] - v[1:]
            free = ~used[1:]
            better = free & (reduced < minv[1:])
            minv[1:][better] = reduced[better]
            way[1:][better] = j0
            candidates = np.where(free, minv[1:], np.inf)
            j1 = int(np.argmin(candidates)) + 1
            delta = candidates[j1 - 1]
            u[p[used]] += delta
            v[used] -= delta
            minv[1:][free] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
    columns = [-1] * n
    for j in range(1, m + 1):
        if p[j]:
            columns[p[j] - 1] = j - 1
    if any(not finite[i, c] for i, c in enumerate(columns)):
        raise ValueError("no assignment avoids every forbidden entry")
    return columns


__all__ = [
    "PLANS",
    "CeilingBound",
    "Geometry",
    "Plan",
    "ceiling",
    "distance_field",
    "earliest_step",
    "max_eats",
    "max_weight_assignment",
    "merge_intervals",
    "plan_windows",
    "regrowth_period",
    "tag_out_duration",
]
