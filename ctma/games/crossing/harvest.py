"""Where a team's apples come from: the harvest of the crossed region (pile 2 on food_d37) and of the rest of
the map (pile 1), the ripe apples left standing in the crossed region, and how many agents are there.

The paper's two numbers say how many agents crossed and how many apples the team ate; they do not say which
pile the apples came from, nor whether the agents at the rich pile harvest it well. :class:`HarvestMetrics`
splits them, per episode, against the bounds of ``docs/ceiling.md`` (``ctma.games.crossing.ceiling``: on food_d37 pile 1
yields at most 93 apples in 500 steps, pile 2 at most 367):

* **apples at home / across** — apples the team ate outside / inside the crossed region;
* **ripe apples standing across** — per step, from the episode's first apple eaten across, the crossed
  region's apples that are ripe (edible) and nobody eats: zero for a team that harvests the rich pile on its
  regrowth schedule (before anyone gets there every apple stands ripe, which is the walk, not the harvest);
* **agents across** — per step, the agents standing in the crossed region (agents out of play are nowhere).

It reads each step's events (who ate where) and the sim's apple values (:attr:`CrossingVecEnv.apple_values`,
1 = ripe) after the step; :meth:`HarvestMetrics.observe` is the ``on_step`` hook of
:func:`ctma.eval.leader.rollout_leader` and :func:`~ctma.eval.leader.evaluate_leader`.

Example::

    harvest = HarvestMetrics(episodes, num_agents=10)
    result = evaluate_leader(leader, actor, game, episodes, 500, on_step=harvest.observe)
    harvest.summary()["apples_across"]      # per episode, the team's apples eaten in the crossed region
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ctma.eval.metrics import in_region
from ctma.games.crossing.config import PAPER_CROSSED_REGION
from ctma.sims.protocol import Zone

HARVEST_KEYS = ("apples_home", "apples_across", "ripe_across", "agents_across")
"""The per-episode figures of :meth:`HarvestMetrics.summary`."""


class HarvestMetrics:
    """Accumulates one episode per env of where the team ate (see the module doc).

    Args:
        num_envs: E, the envs stepped together.
        num_agents: N, agents per env.
        crossed_region: The region whose apples count as eaten across (the crossed metric's).

    Raises:
        ValueError: If ``num_envs`` or ``num_agents`` is below 1.
    """

    def __init__(self, num_envs: int, num_agents: int, crossed_region: Zone = PAPER_CROSSED_REGION) -> None:
        if num_envs < 1 or num_agents < 1:
            raise ValueError(f"num_envs and num_agents must be >= 1, got {num_envs} and {num_agents}")
        self.num_envs, self.num_agents = int(num_envs), int(num_agents)
        self.crossed_region = crossed_region
        self.reset()

    def reset(self) -> None:
        """Start a new episode in every env."""
        E = self.num_envs
        self.steps = 0
        self._home = np.zeros(E, dtype=np.int64)
        self._across = np.zeros(E, dtype=np.int64)
        self._ripe_after = np.zeros(E, dtype=np.int64)  # ripe cell-steps across since the first apple there
        self._steps_after = np.zeros(E, dtype=np.int64)  # steps since (and including) that first apple
        self._agents_across = np.zeros(E, dtype=np.int64)  # agent-steps in the region

    def update(self, events: Any, apple_cells: np.ndarray, apple_values: np.ndarray) -> None:
        """Add one step: its events (``ate`` (E, N), ``position`` (E, N, 2)) and the apples after it.

        Args:
            events: The step's events.
            apple_cells: (A, 2) map cells of the apples, in the order of ``apple_values``.
            apple_values: (E, A) regrowth values after the step; 1 is ripe.

        Raises:
            ValueError: If the shapes do not match (E, N) agents and A apples.
        """
        shape = (self.num_envs, self.num_agents)
        ate = np.asarray(events.ate, dtype=bool)
        position = np.asarray(events.position)
        values, cells = np.asarray(apple_values), np.asarray(apple_cells)
        if ate.shape != shape or position.shape != (*shape, 2):
            raise ValueError(f"events of shape {ate.shape} / {position.shape} for {shape} agents")
        if cells.ndim != 2 or values.shape != (self.num_envs, len(cells)):
            raise ValueError(f"apple values of shape {values.shape} for {self.num_envs} envs and {len(cells)} apples")
        across = in_region(position, self.crossed_region)
        self._across += (ate & across).sum(axis=1)
        self._home += (ate & ~across).sum(axis=1)
        started = self._across > 0
        ripe = (values == 1)[:, in_region(cells, self.crossed_region)].sum(axis=1)
        self._ripe_after += np.where(started, ripe, 0)
        self._steps_after += started
        self._agents_across += across.sum(axis=1)
        self.steps += 1

    def observe(self, sim: Any, step: Any) -> None:
        """The ``on_step(sim, step)`` hook of :func:`~ctma.eval.leader.rollout_leader`: :meth:`update` with the
        step's events and the sim's apples.

        Raises:
            TypeError: If the sim does not expose ``apple_cells`` and ``apple_values`` (the Crossing's engine does).
        """
        if not (hasattr(sim, "apple_cells") and hasattr(sim, "apple_values")):
            raise TypeError(f"harvest metrics need a sim with apple_cells and apple_values, got {type(sim).__name__}")
        self.update(step.result.events, sim.apple_cells, sim.apple_values)

    def summary(self) -> dict[str, np.ndarray]:
        """Per episode (E,): ``apples_home`` and ``apples_across`` (the team's apples), ``ripe_across`` (mean
        ripe apples standing in the crossed region per step from its first apple eaten; NaN where nobody ate
        there) and ``agents_across`` (mean agents in the region per step)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            ripe = np.where(self._steps_after > 0, self._ripe_after / np.maximum(self._steps_after, 1), np.nan)
        return {
            "apples_home": self._home.astype(np.float64),
            "apples_across": self._across.astype(np.float64),
            "ripe_across": ripe,
            "agents_across": self._agents_across / max(self.steps, 1),
        }


__all__ = ["HARVEST_KEYS", "HarvestMetrics", "in_region"]
