"""Scripted baseline actors for demos and tests (not learners).

An actor maps packed observations ``(B, N, view_width, view_depth)`` uint8 (bit k = layer k) to actions
``(B, N)``; see ``docs/architecture.md``.

* :class:`ZoneSeekingActor` — walks to the target-zone cells it sees and waits there; otherwise heads east.
* :class:`FoodSeekingActor` — ignores zones: walks to the nearest food it sees, else wanders.
* :class:`RandomActor` — uniform random actions.

All are deterministic given their seed and the observations they receive.
"""

from __future__ import annotations

import numpy as np

from ctma.games.crossing.config import (
    BACKWARD,
    FORWARD,
    NOOP,
    NUM_ACTIONS,
    RIGHT,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
    CrossingConfig,
)
from ctma.games.crossing.engine import FOOD, TARGET, US, WALL

_MOVES = np.array([FORWARD, STEP_RIGHT, BACKWARD, STEP_LEFT, ROTATE_RIGHT, ROTATE_LEFT])


class ZoneSeekingActor:
    """A follower written by hand: it goes to the target zone it can see.

    Per agent, from its own observation only:

    1. Out of play (an all-zero view; an agent in play always sees itself): NOOP.
    2. Standing in the zone: step forward while the cell ahead is free zone (making room for the others),
       else NOOP (stay and collect the zone bonus).
    3. Zone cells in view that no teammate occupies: aim at the nearest one (Manhattan distance in the view,
       ties broken at random). Ahead at least as far as to the side: FORWARD (a sideways step when a teammate
       or wall blocks the cell ahead); further to the side than ahead: a sideways step; level with the agent
       (beside it): rotate to face it.
    4. No zone in view: wander east, turning back west at a wall ahead (and east again at the next). The
       view shows nothing behind the agent and not its orientation, so it tracks its own heading by dead
       reckoning: the spawn orientation after :meth:`reset` and after every all-zero view (respawns face it),
       plus its own rotations.

    With probability ``explore`` (cases 3 and 4 only) it takes a random move or rotation instead, which
    unblocks queues and lets it glimpse zones outside its view. It never fires its laser.

    Args:
        config: The game (view size and spawn orientation); default the paper's.
        seed: Seed of its random choices.
        explore: Probability of a random move or rotation.
    """

    def __init__(self, config: CrossingConfig | None = None, seed: int = 0, explore: float = 0.05) -> None:
        config = config if config is not None else CrossingConfig()
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"explore must lie in [0, 1], got {explore}")
        self.explore = explore
        self.spawn_orientation = config.spawn_orientation
        self.view_shape = (config.view_width, config.view_depth)
        self.left = config.view_width // 2  # the agent's own lateral index
        self._rng = np.random.default_rng(seed)
        lateral = np.arange(config.view_width)[:, None] - self.left
        depth = np.arange(config.view_depth)[None, :]
        self._distance = (np.abs(lateral) + depth).astype(np.float64).ravel()
        self._lateral = np.broadcast_to(lateral, self.view_shape).ravel()
        self._depth = np.broadcast_to(depth, self.view_shape).ravel()
        self._heading: np.ndarray | None = None
        self._wander: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the tracked headings; call it after the env's reset. The random stream goes on."""
        self._heading = None
        self._wander = None

    def __call__(self, packed: np.ndarray) -> np.ndarray:
        """Actions (B, N) int64 for packed observations (B, N, W, D)."""
        packed = np.asarray(packed, dtype=np.uint8)
        if packed.ndim != 4 or packed.shape[2:] != self.view_shape:
            width, depth = self.view_shape
            raise ValueError(f"expected packed observations (B, N, {width}, {depth}), got {packed.shape}")
        batch = packed.shape[:2]
        if self._heading is None or self._heading.shape != batch:
            self._heading = np.full(batch, self.spawn_orientation, dtype=np.int64)
        if self._wander is None or self._wander.shape != batch:
            self._wander = np.full(batch, RIGHT, dtype=np.int64)
        flat = packed.reshape(*batch, -1)
        own = self.left * self.view_shape[1]  # flat index of (lateral = left, depth = 0)
        ahead = own + 1 if self.view_shape[1] > 1 else own
        out = (flat[..., own] & US) == 0
        in_zone = (flat[..., own] & TARGET) != 0
        blocked = (flat[..., ahead] & (US | WALL)) != 0
        if ahead == own:
            blocked = np.ones(batch, dtype=bool)
        free_ahead = ~blocked & ((flat[..., ahead] & TARGET) != 0)

        # Free zone cells: zone bit set and no teammate there (the agent's own cell is handled apart).
        free = ((flat & TARGET) != 0) & ((flat & US) == 0)
        noise = self._rng.random(flat.shape) * 0.5  # < 1: breaks ties only
        score = np.where(free, self._distance + noise, np.inf)
        target = score.argmin(axis=-1)
        sees_zone = np.isfinite(score.min(axis=-1))
        lateral, depth = self._lateral[target], self._depth[target]
        side = np.where(lateral > 0, STEP_RIGHT, np.where(lateral < 0, STEP_LEFT,
                        np.where(self._rng.random(batch) < 0.5, STEP_RIGHT, STEP_LEFT)))
        forward = np.where(blocked, side, FORWARD)  # go round a teammate or wall instead of queueing
        seek = np.where(
            depth == 0,
            np.where(lateral > 0, ROTATE_RIGHT, ROTATE_LEFT),
            np.where(depth >= np.abs(lateral), forward, side),
        )

        # Wander east; turn back west at a wall (and east again at the next one).
        heading = self._heading
        turn_back = (heading == self._wander) & blocked & ((flat[..., ahead] & WALL) != 0)
        self._wander = np.where(turn_back, (self._wander + 2) % 4, self._wander)
        wander = np.select(
            [heading == self._wander, (self._wander - heading) % 4 == 3],
            [np.where(blocked, side, FORWARD), ROTATE_LEFT],
            ROTATE_RIGHT,
        )
        actions = np.where(sees_zone, seek, wander)
        explore = self._rng.random(batch) < self.explore
        actions = np.where(explore, _MOVES[self._rng.integers(0, len(_MOVES), batch)], actions)
        # In the zone: move deeper while the cell ahead is free zone (leaves room for the others), else wait.
        actions = np.where(in_zone, np.where(free_ahead, FORWARD, NOOP), actions)
        actions = np.where(out, NOOP, actions)

        turn = (actions == ROTATE_RIGHT).astype(np.int64) - (actions == ROTATE_LEFT)
        self._heading = np.where(out, self.spawn_orientation, (heading + turn) % 4)
        return actions.astype(np.int64)


class RandomActor:
    """Uniform random actions in ``0..num_actions-1``, from its own seeded stream.

    Args:
        num_actions: Number of actions (8 in the Crossing).
        seed: Seed of the stream.
    """

    def __init__(self, num_actions: int = NUM_ACTIONS, seed: int = 0) -> None:
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1, got {num_actions}")
        self.num_actions = num_actions
        self._rng = np.random.default_rng(seed)

    def __call__(self, packed: np.ndarray) -> np.ndarray:
        """Actions (B, N) int64 for observations whose first two axes are (B, N)."""
        return self._rng.integers(0, self.num_actions, size=np.shape(packed)[:2], dtype=np.int64)


class FoodSeekingActor:
    """A baseline-like follower that ignores zones: it walks to the nearest food it sees, else wanders.

    Per agent, from its own packed observation: out of play (all-zero view) NOOP; food in view (its own cell
    excluded: that apple is being eaten) — aim at the nearest (Manhattan in the view, ties at random): rotate
        to
    face it when it is level, step forward when it is at least as far ahead as aside (sideways round a
    teammate or wall ahead), else step sideways; no food in view — rotate with probability ``turn`` (either
    way), else step forward (rotate when blocked). It never fires. Like the paper's baseline it tends to stay
    by the first food it finds, the local optimum.

    Args:
        config: The game (view size); default the paper's.
        seed: Seed of its random choices.
        turn: Probability of a random rotation while wandering.
    """

    follows_zone = False

    def __init__(self, config: CrossingConfig | None = None, seed: int = 0, turn: float = 0.25) -> None:
        config = config if config is not None else CrossingConfig()
        if not 0.0 <= turn <= 1.0:
            raise ValueError(f"turn must lie in [0, 1], got {turn}")
        self.turn = turn
        self.view_shape = (config.view_width, config.view_depth)
        self.left = config.view_width // 2
        self._rng = np.random.default_rng(seed)
        lateral = np.arange(config.view_width)[:, None] - self.left
        depth = np.arange(config.view_depth)[None, :]
        distance = (np.abs(lateral) + depth).astype(np.float64)
        distance[self.left, 0] = np.inf  # its own cell
        self._distance = distance.ravel()
        self._lateral = np.broadcast_to(lateral, self.view_shape).ravel()
        self._depth = np.broadcast_to(depth, self.view_shape).ravel()

    def reset(self) -> None:
        """Nothing to forget (it keeps no per-episode state); the random stream goes on."""

    def __call__(self, packed: np.ndarray) -> np.ndarray:
        """Actions (B, N) int64 for packed observations (B, N, W, D)."""
        packed = np.asarray(packed, dtype=np.uint8)
        if packed.ndim != 4 or packed.shape[2:] != self.view_shape:
            raise ValueError(
                f"expected packed observations (B, N, {self.view_shape[0]}, {self.view_shape[1]}), "
                f"got {packed.shape}"
            )
        batch = packed.shape[:2]
        flat = packed.reshape(*batch, -1)
        own = self.left * self.view_shape[1]
        out = (flat[..., own] & US) == 0
        if self.view_shape[1] > 1:
            blocked = (flat[..., own + 1] & (US | WALL)) != 0
        else:
            blocked = np.ones(batch, dtype=bool)
        score = np.where((flat & FOOD) != 0, self._distance + self._rng.random(flat.shape) * 0.5, np.inf)
        target = score.argmin(axis=-1)
        sees_food = np.isfinite(score.min(axis=-1))
        lateral, depth = self._lateral[target], self._depth[target]
        coin = self._rng.random(batch) < 0.5
        side = np.where(
            lateral > 0, STEP_RIGHT, np.where(lateral < 0, STEP_LEFT, np.where(coin, STEP_RIGHT, STEP_LEFT))
        )
        seek = np.where(
            depth == 0,
            np.where(lateral > 0, ROTATE_RIGHT, ROTATE_LEFT),
            np.where(depth >= np.abs(lateral), np.where(blocked, side, FORWARD), side),
        )
        turn = np.where(coin, ROTATE_RIGHT, ROTATE_LEFT)
        wander = np.where(blocked | (self._rng.random(batch) < self.turn), turn, FORWARD)
        actions = np.where(sees_food, seek, wander)
        return np.where(out, NOOP, actions).astype(np.int64)


__all__ = ["FoodSeekingActor", "RandomActor", "ZoneSeekingActor"]
