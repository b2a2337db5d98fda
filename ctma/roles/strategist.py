"""The strategist (CTMA step 4): perceive the problem, then pick the leader and follower policies for it.

Perception follows the original strategist: the *favourability* of each cell is the food summed over the 5x5
window whose north-west corner is that cell (truncated at the map edge;
:func:`ctma.roles.world.favourability`), and the goal is its argmax — map (54, 4) on food_d37, whose window
holds all 13 rich-pile apples. On top of the goal, :func:`perceive` computes the features a master policy
needs to tell problems apart (:data:`FEATURE_NAMES`): where the goal is, how rich it is, how much food lies
near the spawn already, how far the goal is along a walkable path, whether walls stand in between or enclose
it.

The *master policy* (:class:`MasterPolicy`) maps those features to one of a candidate set of (leader,
follower) pairs (:class:`CandidateSetConfig`). It is learned on a family of game variants
(:mod:`ctma.sims.crossing.variants`) where no fixed pair is right everywhere:

1. every candidate pair plays every training variant (:func:`payoff_table`: batched episodes, a
   :class:`~ctma.roles.leaders.LeaderScore` per episode mixing agents crossed, apples per agent and speed);
2. a softmax-linear policy over the standardised features is fitted to that table. The default objective is a
   cross-entropy to *soft* targets — a softmax of each variant's range-normalised scores at a low temperature
   — so that near-ties between pairs do not force arbitrary labels (``objective="cross_entropy"``). The
   alternative, ``"expected_score"``, is the full-information contextual-bandit policy gradient: maximise the
   policy's expected normalised score. Both are convex-ish, deterministic full-batch gradient descent from
   zero weights.

:func:`train_strategist` does both and reports, on held-out variants, the strategist's choice against every
fixed choice and against the best choice per variant (:class:`StrategistReport`; the headline is the ratio of
the strategist's mean score to the per-variant best's).

Registered strategists: ``"master-policy"`` (:class:`MasterPolicyStrategist`, a learned policy) and
``"fixed"`` (:class:`FixedStrategist`, always the same pair: the favourability goal with no choice, like the
original). Candidate followers are the scripted ones (:data:`SCRIPTED_FOLLOWERS`: ``"zone-seeking"``, which
walks to the zone it sees, and ``"food-seeking"``, a baseline-like actor that ignores zones and stays near the
food it sees) or any follower role in the registry.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.roles.base import Actor, PolicyChoice, Strategist, make_role, register_role
from ctma.roles.leaders import (
    LeaderBase,
    LeaderMap,
    LeaderScore,
    evaluate_leader,
    line_cells,
    plan_path,
)
from ctma.roles.world import DEFAULT_WINDOW, Cell, Problem, WorldModel, favourability, goal, goal_zone
from ctma.seeding import derive_seed, numpy_rng
from ctma.sims.crossing.config import (
    FORWARD,
    NOOP,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    STEP_LEFT,
    STEP_RIGHT,
    CrossingConfig,
    Zone,
)
from ctma.sims.crossing.engine import FOOD, US, WALL
from ctma.sims.crossing.scripted import ZoneSeekingActor
from ctma.sims.crossing.variants import Variant
from ctma.sims.grid import GridMap, load_map

# ---------------------------------------------------------------------- perception

FEATURE_NAMES: tuple[str, ...] = (
    "goal_x",
    "goal_y",
    "goal_food",
    "spawn_food",
    "food_gain",
    "path_length",
    "detour",
    "walls_between",
    "goal_enclosure",
    "total_food",
)
"""The perception features, in the order of :meth:`PerceivedProblem.feature_vector`:

* ``goal_x``, ``goal_y`` — the goal corner over the map width / height (0 without food);
* ``goal_food`` — food in the goal's window over the window's cells;
* ``spawn_food`` — the richest window within ``near_spawn`` cells of the spawn's zone, likewise;
* ``food_gain`` — ``goal_food - spawn_food``: what the trip is worth;
* ``path_length`` — the zone's walkable path from the spawn to the goal, in cells over (width + height);
* ``detour`` — that path over the straight (Chebyshev) distance, minus 1;
* ``walls_between`` — 1 when a wall lies on the straight line from the spawn's zone centre to the goal's;
* ``goal_enclosure`` — the largest fraction of wall cells on a ring 1..3 cells outside the goal window;
* ``total_food`` — apple cells over 100.
"""


class PerceivedProblem(Problem):
    """A :class:`~ctma.roles.world.Problem` with what the strategist perceived around it.

    Attributes:
        features: :data:`FEATURE_NAMES` to values.
        spawn: The team's spawn cells.
        source: What was perceived (a variant's name, ``"world_model"``, a map name).
    """

    features: dict[str, float] = Field(default_factory=dict)
    spawn: list[tuple[int, int]] = Field(default_factory=list)
    source: str = ""

    def feature_vector(self) -> np.ndarray:
        """Float (F,) in :data:`FEATURE_NAMES` order (missing features are 0)."""
        return np.array([float(self.features.get(name, 0.0)) for name in FEATURE_NAMES], dtype=np.float64)


@dataclass(frozen=True)
class Terrain:
    """Food, walls and spawn cells of a map as the strategist sees them (arrays ``[x, y]``)."""

    food: np.ndarray
    walls: np.ndarray
    spawn: tuple[tuple[int, int], ...]
    source: str = ""

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return int(self.food.shape[0]), int(self.food.shape[1])


PerceptionSource = WorldModel | Variant | CrossingConfig | GridMap | str


def terrain_of(source: PerceptionSource, spawn: Sequence[tuple[int, int]] | None = None) -> Terrain:
    """What a source shows of the map.

    Args:
        source: A :class:`WorldModel` (seen apples and walls over its extent), a :class:`Variant`, a
            :class:`CrossingConfig`, a :class:`GridMap`, or a map (shipped name, path or text).
        spawn: The team's spawn cells (default: the world model's, or the game's default spawn points).

    Raises:
        ConfigError: For an unknown source type or an unloadable map.
    """
    if isinstance(source, WorldModel):
        width, height = source.extent()
        food = source.food_map(width, height)
        walls = source.layer("state", 0, 0, width, height) == Cell.WALL
        return Terrain(food, walls, tuple(spawn or source.spawn), source.source or "world_model")
    if isinstance(source, Variant):
        config = source.config()
        return Terrain(
            config.grid.apples.copy(), config.grid.walls.copy(), tuple(spawn or config.spawns), source.name
        )
    if isinstance(source, CrossingConfig):
        return Terrain(
            source.grid.apples.copy(),
            source.grid.walls.copy(),
            tuple(spawn or source.spawns),
            source.grid.name,
        )
    if isinstance(source, GridMap):
        grid = source
    elif isinstance(source, str):
        try:
            grid = load_map(source)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    else:
        raise ConfigError(
            f"cannot perceive a {type(source).__name__}; pass a WorldModel, Variant, CrossingConfig, GridMap "
            "or map"
        )
    default_spawn = [(i, 0) for i in range(min(10, grid.width))]
    return Terrain(grid.apples.copy(), grid.walls.copy(), tuple(spawn or default_spawn), grid.name)


def perceive(
    source: PerceptionSource,
    window: tuple[int, int] = DEFAULT_WINDOW,
    near_spawn: int = 12,
    spawn: Sequence[tuple[int, int]] | None = None,
) -> PerceivedProblem:
    """The strategist's perception: the favourability goal and the features of the problem.

    Args:
        source: What to perceive (see :func:`terrain_of`).
        window: The favourability window (w, h), also the zone size.
        near_spawn: Windows whose corner lies within this many cells (Chebyshev) of the spawn's zone corner
            count as "near the spawn".
        spawn: Spawn cells override.

    Returns:
        A :class:`PerceivedProblem` (``goal`` ``None`` when no food is known; its features are then 0 but
        ``walls_between`` and ``total_food``).
    """
    terrain = terrain_of(source, spawn)
    width, height = terrain.size
    fav = favourability(terrain.food, window)
    target = goal(fav)
    leader_map = LeaderMap(width, height, terrain.walls, terrain.spawn)
    zone_size = goal_zone((0, 0), (width, height), window)[1]
    cells = float(zone_size[0] * zone_size[1])
    start = leader_map.spawn_corner(zone_size)
    features = dict.fromkeys(FEATURE_NAMES, 0.0)
    features["total_food"] = float(terrain.food.sum()) / 100.0
    if target is None:
        return PerceivedProblem(
            window=window,
            map_size=(width, height),
            features=features,
            spawn=list(terrain.spawn),
            source=terrain.source,
        )
    zone = goal_zone(target, (width, height), window)
    corner = zone[0]
    xs, ys = np.meshgrid(np.arange(width), np.arange(height), indexing="ij")
    near = np.maximum(np.abs(xs - start[0]), np.abs(ys - start[1])) <= near_spawn
    spawn_food = float(fav[near].max()) if near.any() else 0.0
    path = plan_path(start, corner, leader_map, zone_size)
    straight = max(abs(corner[0] - start[0]), abs(corner[1] - start[1]))
    half = (zone_size[0] // 2, zone_size[1] // 2)
    centre_line = line_cells(
        (start[0] + half[0], start[1] + half[1]), (corner[0] + half[0], corner[1] + half[1])
    )
    features.update(
        goal_x=corner[0] / width,
        goal_y=corner[1] / height,
        goal_food=float(fav[target]) / cells,
        spawn_food=spawn_food / cells,
        food_gain=(float(fav[target]) - spawn_food) / cells,
        path_length=(len(path) - 1) / (width + height),
        detour=(len(path) - 1) / max(straight, 1) - 1.0,
        walls_between=float(any(terrain.walls[x, y] for x, y in centre_line)),
        goal_enclosure=_ring_walls(terrain.walls, zone),
    )
    return PerceivedProblem(
        goal=target,
        goal_zone=zone,
        window=window,
        food_in_goal=int(fav[target]),
        map_size=(width, height),
        features=features,
        spawn=list(terrain.spawn),
        source=terrain.source,
    )


def _ring_walls(walls: np.ndarray, zone: Zone, max_distance: int = 3) -> float:
    """How walled-in ``zone`` is: the largest wall fraction of a ring 1..``max_distance`` cells outside it.

    Cells off the map are left out, so a goal by the map edge is not "enclosed" by the edge alone.
    """
    (x, y), (w, h) = zone
    width, height = walls.shape
    best = 0.0
    for d in range(1, max_distance + 1):
        x0, y0, x1, y1 = x - d, y - d, x + w - 1 + d, y + h - 1 + d
        ring = [(cx, cy) for cx in range(x0, x1 + 1) for cy in (y0, y1)]
        ring += [(cx, cy) for cx in (x0, x1) for cy in range(y0 + 1, y1)]
        on_map = [(cx, cy) for cx, cy in ring if 0 <= cx < width and 0 <= cy < height]
        if on_map:
            best = max(best, float(np.mean([walls[cx, cy] for cx, cy in on_map])))
    return best


# ---------------------------------------------------------------------- candidate followers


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


ScriptedFollowerFactory = Callable[..., Actor]
"""``factory(config: CrossingConfig, seed: int, **params) -> actor``."""

SCRIPTED_FOLLOWERS: dict[str, ScriptedFollowerFactory] = {
    "zone-seeking": lambda config, seed, **params: ZoneSeekingActor(config, seed=seed, **params),
    "food-seeking": lambda config, seed, **params: FoodSeekingActor(config, seed=seed, **params),
}
"""Scripted follower actors a candidate set can name (add one with :func:`register_scripted_follower`)."""


def register_scripted_follower(name: str, factory: ScriptedFollowerFactory, override: bool = False) -> None:
    """Make ``factory(config, seed, **params) -> actor`` available to candidate sets under ``name``."""
    if name in SCRIPTED_FOLLOWERS and not override:
        raise ValueError(f"scripted follower {name!r} exists; pass override=True to replace it")
    SCRIPTED_FOLLOWERS[name] = factory


# ---------------------------------------------------------------------- candidate sets


class LeaderCandidate(StrictModel):
    """A leader policy the strategist may pick: a name, a registry ``"leader"`` id and its parameters."""

    name: str = Field(..., min_length=1)
    id: str = Field(..., description="a registered leader id, e.g. none, goal-straight, feedback, paper-T8")
    params: dict[str, Any] = Field(default_factory=dict, description="config fields of the leader")

    @field_validator("id")
    @classmethod
    def _registered(cls, leader_id: str) -> str:
        known = registry.ids("leader")
        if leader_id not in known:
            raise ValueError(f"unknown leader id {leader_id!r}; registered leader ids: {', '.join(known)}")
        return leader_id


class FollowerCandidate(StrictModel):
    """A follower policy the strategist may pick: a scripted follower or a registry ``"follower"`` role."""

    name: str = Field(..., min_length=1)
    id: str = Field(..., description="a scripted follower (zone-seeking, food-seeking) or a follower role id")
    params: dict[str, Any] = Field(default_factory=dict)

    @field_validator("id")
    @classmethod
    def _known(cls, follower_id: str) -> str:
        if follower_id not in SCRIPTED_FOLLOWERS and follower_id not in registry.ids("follower"):
            known = sorted(SCRIPTED_FOLLOWERS) + registry.ids("follower")
            raise ValueError(f"unknown follower id {follower_id!r}; known: {', '.join(known)}")
        return follower_id


class CandidateSetConfig(StrictModel):
    """The (leader, follower) pairs a master policy chooses from.

    ``pairs`` lists (leader name, follower name); default: every leader with every follower.
    """

    leaders: list[LeaderCandidate]
    followers: list[FollowerCandidate]
    pairs: list[tuple[str, str]] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> CandidateSetConfig:
        if not self.leaders or not self.followers:
            raise ValueError("the candidate set is empty: it needs at least one leader and one follower")
        for what, items in (("leader", self.leaders), ("follower", self.followers)):
            names = [c.name for c in items]
            if len(set(names)) != len(names):
                raise ValueError(f"{what} candidate names must be unique, got {names}")
        if self.pairs is not None:
            if not self.pairs:
                raise ValueError("the candidate set is empty: pairs must not be an empty list")
            leaders = {c.name for c in self.leaders}
            followers = {c.name for c in self.followers}
            for leader, follower in self.pairs:
                if leader not in leaders:
                    raise ValueError(
                        f"pair ({leader}, {follower}): unknown leader {leader!r}; known: {sorted(leaders)}"
                    )
                if follower not in followers:
                    raise ValueError(
                        f"pair ({leader}, {follower}): unknown follower {follower!r}; "
                        f"known: {sorted(followers)}"
                    )
            if len(set(self.pairs)) != len(self.pairs):
                raise ValueError("pairs must not repeat")
        return self

    def pair_list(self) -> list[PolicyChoice]:
        """Every candidate pair, in order."""
        if self.pairs is not None:
            return [PolicyChoice(leader, follower) for leader, follower in self.pairs]
        return [
            PolicyChoice(leader.name, follower.name) for leader in self.leaders for follower in self.followers
        ]

    def leader(self, name: str) -> LeaderCandidate:
        """The leader candidate called ``name``."""
        for candidate in self.leaders:
            if candidate.name == name:
                return candidate
        raise KeyError(f"unknown leader candidate {name!r}; candidates: {[c.name for c in self.leaders]}")

    def follower(self, name: str) -> FollowerCandidate:
        """The follower candidate called ``name``."""
        for candidate in self.followers:
            if candidate.name == name:
                return candidate
        raise KeyError(f"unknown follower candidate {name!r}; candidates: {[c.name for c in self.followers]}")


def pair_name(choice: PolicyChoice) -> str:
    """``"leader+follower"``."""
    return f"{choice.leader_id}+{choice.follower_id}"


def default_candidates(feedback_params: Mapping[str, Any] | None = None) -> CandidateSetConfig:
    """A small candidate set: zone-following teams under five leaders, and a zone-ignoring baseline team.

    Leaders: ``none``, three goal-directed trajectories (straight, east-then-south, south-then-east; waypoints
        every
    10 cells, 60 steps each) and the ``feedback`` leader (``feedback_params``: e.g. a
    :class:`~ctma.roles.leaders.CEMResult`'s ``config.model_dump()``, default its defaults). Followers:
    ``zone-seeking`` and ``food-seeking``. A zone-ignoring follower plays the same episodes under every
    leader, so it is paired with ``none`` only.
    """
    params = {
        k: v for k, v in dict(feedback_params or {}).items() if k != "goal"
    }  # the goal is the problem's
    trajectory = {"step_cells": 10, "dwell": 60, "final_dwell": 400}
    leaders = [
        LeaderCandidate(name="none", id="none"),
        LeaderCandidate(name="straight", id="goal-straight", params=trajectory),
        LeaderCandidate(name="east-then-south", id="goal-east-then-south", params=trajectory),
        LeaderCandidate(name="south-then-east", id="goal-south-then-east", params=trajectory),
        LeaderCandidate(name="feedback", id="feedback", params=params),
    ]
    followers = [
        FollowerCandidate(name="zone-seeking", id="zone-seeking"),
        FollowerCandidate(name="food-seeking", id="food-seeking"),
    ]
    pairs = [(leader.name, "zone-seeking") for leader in leaders] + [("none", "food-seeking")]
    return CandidateSetConfig(leaders=leaders, followers=followers, pairs=pairs)


def make_candidate_leader(candidate: LeaderCandidate) -> LeaderBase:
    """A fresh leader for ``candidate`` (reset it with the problem before use)."""
    leader = registry.make("leader", candidate.id, **candidate.params)
    if not isinstance(leader, LeaderBase):
        raise ConfigError(f"leader {candidate.id!r} does not have the batched leader interface (reset/zones)")
    return leader


def make_candidate_follower(candidate: FollowerCandidate, config: CrossingConfig, seed: int) -> Actor:
    """The actor of ``candidate`` for the game ``config``, seeded with ``seed``."""
    if candidate.id in SCRIPTED_FOLLOWERS:
        return SCRIPTED_FOLLOWERS[candidate.id](config, seed, **candidate.params)
    role = make_role("follower", candidate.id, candidate.params)
    return role.actor(seed=seed)  # type: ignore[attr-defined]


# ---------------------------------------------------------------------- payoffs


class PayoffTable(StrictModel):
    """Scores of every candidate pair on every variant.

    Attributes:
        variants: Variant names (rows).
        pairs: Pair names ``"leader+follower"`` (columns).
        scores: Mean episode score, ``scores[v][k]``.
        crossed: Mean agents crossed.
        apples_per_agent: Mean apples per agent.
        features: Each variant's perception features (:data:`FEATURE_NAMES` order).
    """

    variants: list[str]
    pairs: list[str]
    scores: list[list[float]]
    crossed: list[list[float]]
    apples_per_agent: list[list[float]]
    features: list[list[float]]

    def score_array(self) -> np.ndarray:
        """Float (V, K)."""
        return np.asarray(self.scores, dtype=np.float64).reshape(len(self.variants), len(self.pairs))

    def feature_array(self) -> np.ndarray:
        """Float (V, F)."""
        return np.asarray(self.features, dtype=np.float64).reshape(len(self.variants), -1)


class EvaluationSettings(StrictModel):
    """How each pair is played on each variant."""

    episodes: int = Field(8, ge=1, le=10_000, description="episodes per (variant, pair), one batch")
    steps: int = Field(600, ge=1, description="steps per episode")
    score: LeaderScore = Field(default_factory=LeaderScore)
    game: dict[str, Any] = Field(default_factory=dict, description="other CrossingConfig fields (e.g. rules)")
    window: tuple[int, int] = DEFAULT_WINDOW
    near_spawn: int = Field(12, ge=0)


def payoff_table(
    variants: Sequence[Variant],
    candidates: CandidateSetConfig,
    settings: EvaluationSettings | None = None,
    seed: int = 0,
    progress: Callable[[str, str, dict[str, Any]], None] | None = None,
) -> PayoffTable:
    """Play every candidate pair on every variant (:func:`~ctma.roles.leaders.evaluate_leader`, one batch).

    The leader goes to the perceived goal of each variant; the crossed region is the variant's rich region
    (none: nobody crosses). Episode seeds derive from ``seed``, the variant and the pair, so cells are
    reproducible one by one.

    Args:
        variants: The games.
        candidates: The pairs.
        settings: Episodes, steps, score.
        seed: Root seed.
        progress: Called with (variant name, pair name, evaluation dict) after each cell.
    """
    if not variants:
        raise ConfigError("payoff_table needs at least one variant")
    settings = settings or EvaluationSettings()
    pairs = candidates.pair_list()
    scores, crossed, apples, features = [], [], [], []
    for variant in variants:
        config = variant.config(**settings.game, episode_length=settings.steps)
        problem = perceive(variant, settings.window, settings.near_spawn)
        features.append(problem.feature_vector().tolist())
        row_s, row_c, row_a = [], [], []
        for choice in pairs:
            leader = make_candidate_leader(candidates.leader(choice.leader_id))
            follower = candidates.follower(choice.follower_id)
            cell_seed = derive_seed(seed, "payoff", variant.name, pair_name(choice))

            def factory(
                num_envs: int,
                actor_seed: int,
                follower: FollowerCandidate = follower,
                config: CrossingConfig = config,
            ) -> Actor:
                return make_candidate_follower(follower, config, actor_seed)

            result = evaluate_leader(
                leader,
                factory,
                config,
                settings.episodes,
                settings.steps,
                variant.rich_region,
                cell_seed,
                problem=problem,
                score=settings.score,
            )
            row_s.append(result["score_mean"])
            row_c.append(result["crossed_mean"])
            row_a.append(result["apples_per_agent_mean"])
            if progress is not None:
                progress(variant.name, pair_name(choice), result)
        scores.append(row_s)
        crossed.append(row_c)
        apples.append(row_a)
    return PayoffTable(
        variants=[v.name for v in variants],
        pairs=[pair_name(c) for c in pairs],
        scores=scores,
        crossed=crossed,
        apples_per_agent=apples,
        features=features,
    )


# ---------------------------------------------------------------------- the master policy


class MasterPolicyConfig(StrictModel):
    """How the softmax-linear master policy is fitted (full-batch gradient descent from zero weights)."""

    objective: Literal["cross_entropy", "expected_score"] = Field(
        "cross_entropy",
        description="cross_entropy: to soft targets softmax(normalised score / target_temperature); "
        "expected_score: maximise the expected normalised score (contextual-bandit policy gradient)",
    )
    target_temperature: float = Field(0.05, gt=0.0, description="softness of the cross-entropy targets")
    l2: float = Field(1e-2, ge=0.0, description="weight decay on the non-bias weights")
    lr: float = Field(0.5, gt=0.0)
    iterations: int = Field(3000, ge=1, le=1_000_000)


class MasterPolicy:
    """A softmax-linear policy over standardised perception features, one logit per candidate pair.

    Args:
        pairs: The candidate pair names, one per output.
        feature_names: The feature names, one per input (default :data:`FEATURE_NAMES`).
        config: How :meth:`fit` trains.
    """

    def __init__(
        self,
        pairs: Sequence[str],
        feature_names: Sequence[str] = FEATURE_NAMES,
        config: MasterPolicyConfig | None = None,
    ) -> None:
        if len(pairs) == 0:
            raise ConfigError("a master policy needs at least one candidate pair")
        self.pairs = list(pairs)
        self.feature_names = list(feature_names)
        self.config = config or MasterPolicyConfig()
        F, K = len(self.feature_names), len(self.pairs)
        self.weights = np.zeros((F + 1, K))  # last row: bias
        self.feature_mean = np.zeros(F)
        self.feature_scale = np.ones(F)

    def _design(self, features: np.ndarray) -> np.ndarray:
        features = np.atleast_2d(np.asarray(features, dtype=np.float64))
        if features.shape[1] != len(self.feature_names):
            raise ValueError(f"expected {len(self.feature_names)} features, got {features.shape[1]}")
        standard = (features - self.feature_mean) / self.feature_scale
        return np.column_stack([standard, np.ones(len(standard))])

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Float (V, K) choice probabilities for features (V, F) (or one vector (F,))."""
        logits = self._design(features) @ self.weights
        logits -= logits.max(axis=1, keepdims=True)
        p = np.exp(logits)
        return p / p.sum(axis=1, keepdims=True)

    def choose(self, features: np.ndarray) -> np.ndarray:
        """Int (V,) indices of the most probable pair (ties: the first)."""
        return self.probabilities(features).argmax(axis=1)

    def fit(self, features: np.ndarray, scores: np.ndarray) -> dict[str, float]:
        """Fit to a payoff table.

        Args:
            features: Float (V, F), one row per variant.
            scores: Float (V, K), each pair's score on each variant (higher is better).

        Returns:
            ``loss`` (final objective), ``accuracy`` (share of variants where the chosen pair is a best one)
            and ``regret`` (mean normalised score lost to the best pair).
        """
        X = np.asarray(features, dtype=np.float64)
        S = np.asarray(scores, dtype=np.float64)
        if X.ndim != 2 or S.ndim != 2 or len(X) != len(S) or S.shape[1] != len(self.pairs):
            raise ValueError(
                f"features (V, F) and scores (V, {len(self.pairs)}) must agree, got {X.shape}, {S.shape}"
            )
        if len(X) == 0:
            raise ValueError("fit needs at least one variant")
        self.feature_mean = X.mean(axis=0)
        scale = X.std(axis=0)
        self.feature_scale = np.where(scale > 1e-9, scale, 1.0)  # constant features stay as they are
        design = self._design(X)
        low, high = S.min(axis=1, keepdims=True), S.max(axis=1, keepdims=True)
        normalised = (S - low) / np.where(high - low > 1e-12, high - low, 1.0)  # 1 = the variant's best
        cfg = self.config
        if cfg.objective == "cross_entropy":
            z = (normalised - 1.0) / cfg.target_temperature
            targets = np.exp(z)
            targets /= targets.sum(axis=1, keepdims=True)
        penalty = np.ones_like(self.weights)
        penalty[-1] = 0.0  # no decay on the bias
        weights = np.zeros_like(self.weights)
        V = len(X)
        loss = math.nan
        for _ in range(cfg.iterations):
            logits = design @ weights
            logits -= logits.max(axis=1, keepdims=True)
            p = np.exp(logits)
            p /= p.sum(axis=1, keepdims=True)
            if cfg.objective == "cross_entropy":
                grad_logits = (p - targets) / V
                loss = float(-(targets * np.log(p + 1e-300)).sum() / V)
            else:
                expected = (p * normalised).sum(axis=1, keepdims=True)
                grad_logits = -p * (normalised - expected) / V  # d(-E[score]) / d logits
                loss = float(-expected.mean())
            grad = design.T @ grad_logits + cfg.l2 * penalty * weights
            loss += 0.5 * cfg.l2 * float((penalty * weights**2).sum())
            weights -= cfg.lr * grad
        self.weights = weights
        chosen = self.choose(X)
        rows = np.arange(V)
        return {
            "loss": loss,
            "accuracy": float(np.mean(S[rows, chosen] >= high[:, 0] - 1e-12)),
            "regret": float(np.mean(1.0 - normalised[rows, chosen])),
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return {
            "pairs": self.pairs,
            "feature_names": self.feature_names,
            "config": self.config.model_dump(),
            "weights": self.weights.tolist(),
            "feature_mean": self.feature_mean.tolist(),
            "feature_scale": self.feature_scale.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MasterPolicy:
        """Rebuild from :meth:`to_dict`'s output.

        Raises:
            ConfigError: If a field is missing or the shapes disagree.
        """
        try:
            policy = cls(
                data["pairs"], data["feature_names"], build(MasterPolicyConfig, dict(data.get("config", {})))
            )
            weights = np.asarray(data["weights"], dtype=np.float64)
            mean = np.asarray(data["feature_mean"], dtype=np.float64)
            scale = np.asarray(data["feature_scale"], dtype=np.float64)
        except KeyError as error:
            raise ConfigError(f"master policy data is missing {error}") from None
        F, K = len(policy.feature_names), len(policy.pairs)
        if weights.shape != (F + 1, K) or mean.shape != (F,) or scale.shape != (F,):
            raise ConfigError(f"master policy arrays do not match {F} features and {K} pairs")
        policy.weights, policy.feature_mean, policy.feature_scale = weights, mean, scale
        return policy


# ---------------------------------------------------------------------- strategists


class StrategistConfig(StrictModel):
    """A strategist: how it perceives, its candidate pairs and (once trained) its master policy."""

    window: tuple[int, int] = Field(DEFAULT_WINDOW, description="favourability window (w, h)")
    near_spawn: int = Field(12, ge=0, description="cells around the spawn's zone that count as near it")
    candidates: CandidateSetConfig = Field(default_factory=default_candidates)
    policy: dict[str, Any] | None = Field(None, description="a trained MasterPolicy's to_dict()")
    fixed_pair: tuple[str, str] | None = Field(
        None, description="fixed strategist: the (leader, follower) names"
    )


class _CandidateStrategist(Strategist):
    """Shared perception and team building of the strategists here."""

    Config = StrategistConfig

    def perceive(self, world_model: PerceptionSource) -> PerceivedProblem:  # type: ignore[override]
        """The problem perceived from a world model (or variant, game config, map): see :func:`perceive`."""
        return perceive(world_model, self.config.window, self.config.near_spawn)

    def pairs(self) -> list[PolicyChoice]:
        """The candidate pairs."""
        return self.config.candidates.pair_list()

    def team(
        self,
        choice: PolicyChoice,
        problem: Problem,
        env_config: CrossingConfig,
        num_envs: int = 1,
        seed: int = 0,
    ) -> tuple[LeaderBase, Actor]:
        """A pair's leader (reset toward the problem's goal for ``num_envs`` episodes) and follower actor.

        Raises:
            KeyError: If ``choice`` names no candidate.
            ConfigError: If the goal is off the game's map.
        """
        candidates = self.config.candidates
        leader = make_candidate_leader(candidates.leader(choice.leader_id))
        leader.reset(problem, num_envs=num_envs, seed=derive_seed(seed, "leader"), env_config=env_config)
        actor = make_candidate_follower(
            candidates.follower(choice.follower_id), env_config, derive_seed(seed, "follower")
        )
        return leader, actor


@register_role("strategist", "master-policy", description="a learned master policy over perceived features")
class MasterPolicyStrategist(_CandidateStrategist):
    """Picks the pair its trained :class:`MasterPolicy` rates best for the perceived problem.

    Untrained, it picks the first candidate pair. Train it with :func:`train_strategist` (or :meth:`fit`).
    """

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.policy: MasterPolicy | None = None
        if self.config.policy is not None:
            self.policy = MasterPolicy.from_dict(self.config.policy)
            expected = [pair_name(c) for c in self.pairs()]
            if self.policy.pairs != expected:
                raise ConfigError(
                    f"the policy's pairs {self.policy.pairs} differ from the candidates' {expected}"
                )

    def fit(self, table: PayoffTable, config: MasterPolicyConfig | None = None) -> dict[str, float]:
        """Fit the master policy to a payoff table over this strategist's candidate pairs."""
        expected = [pair_name(c) for c in self.pairs()]
        if table.pairs != expected:
            raise ConfigError(
                f"the payoff table's pairs {table.pairs} differ from the candidates' {expected}"
            )
        self.policy = MasterPolicy(expected, FEATURE_NAMES, config)
        stats = self.policy.fit(table.feature_array(), table.score_array())
        self.config = self.config.model_copy(update={"policy": self.policy.to_dict()})
        return stats

    def choose(self, problem: Problem) -> PolicyChoice:
        """The pair for ``problem`` (a :class:`PerceivedProblem`; a plain Problem's features count as 0)."""
        pairs = self.pairs()
        if self.policy is None:
            return pairs[0]
        features = (
            problem.feature_vector()
            if isinstance(problem, PerceivedProblem)
            else np.zeros(len(FEATURE_NAMES))
        )
        return pairs[int(self.policy.choose(features)[0])]

    def state_dict(self) -> dict[str, Any]:
        """JSON-able config, trained policy included."""
        return {"id": self.id, "config": self.config.model_dump(mode="json")}


@register_role("strategist", "fixed", description="the favourability goal and always the same pair")
class FixedStrategist(_CandidateStrategist):
    """Always one pair (``fixed_pair``; default the first candidate): the original's goal, no choice."""

    def choose(self, problem: Problem) -> PolicyChoice:
        if self.config.fixed_pair is not None:
            choice = PolicyChoice(*self.config.fixed_pair)
            self.config.candidates.leader(choice.leader_id)
            self.config.candidates.follower(choice.follower_id)
            return choice
        return self.pairs()[0]


# ---------------------------------------------------------------------- training and report


class StrategistTrainConfig(StrictModel):
    """Training and evaluating a master-policy strategist on variant families."""

    evaluation: EvaluationSettings = Field(default_factory=EvaluationSettings)
    policy: MasterPolicyConfig = Field(default_factory=MasterPolicyConfig)
    seed: int = Field(0, description="root seed of every episode")


class VariantOutcome(StrictModel):
    """One held-out variant: what the strategist chose and what was best."""

    variant: str
    chosen: str
    chosen_score: float
    best: str
    best_score: float


class StrategistReport(StrictModel):
    """Held-out results of a trained strategist.

    Attributes:
        pairs: Candidate pair names.
        train: The training payoff table.
        test: The held-out payoff table.
        outcomes: Per held-out variant: chosen and best pair with scores.
        strategist_score: Mean score of the strategist's choices over the held-out variants.
        oracle_score: Mean of the best score per held-out variant.
        fixed_scores: Mean held-out score of always choosing each pair.
        ratio: ``strategist_score / oracle_score`` (the target is >= 0.95).
        best_fixed: The fixed pair with the best held-out mean; ``best_fixed_ratio`` its ratio to the oracle.
        train_fit: The policy fit's statistics on the training variants (loss, accuracy, regret).
        test_accuracy: Share of held-out variants where the strategist picked a best pair.
        seed: The root seed.
        settings: The training config.
    """

    pairs: list[str]
    train: PayoffTable
    test: PayoffTable
    outcomes: list[VariantOutcome]
    strategist_score: float
    oracle_score: float
    fixed_scores: dict[str, float]
    ratio: float
    best_fixed: str
    best_fixed_ratio: float
    train_fit: dict[str, float]
    test_accuracy: float
    seed: int
    settings: dict[str, Any] = Field(default_factory=dict)

    def to_json(self, indent: int | None = 2) -> str:
        """The report as JSON."""
        return json.dumps(self.model_dump(mode="json"), indent=indent)

    def to_markdown(self, digits: int = 2) -> str:
        """Summary and per-variant tables in markdown."""
        f = f"{{:.{digits}f}}"
        lines = [
            "### Strategist on held-out variants",
            "",
            f"{len(self.train.variants)} training variants, {len(self.test.variants)} held-out, "
            f"{len(self.pairs)} candidate pairs, seed {self.seed}. "
            "Score = mean episode score (higher is better).",
            "",
            "| choice | mean score | ratio to best per variant |",
            "|---|---:|---:|",
            f"| **strategist** | {f.format(self.strategist_score)} | {f.format(self.ratio)} |",
            f"| best per variant (oracle) | {f.format(self.oracle_score)} | 1.00 |",
        ]
        for name, score in sorted(self.fixed_scores.items(), key=lambda kv: -kv[1]):
            ratio = score / self.oracle_score if self.oracle_score else math.nan
            lines.append(f"| fixed {name} | {f.format(score)} | {f.format(ratio)} |")
        lines += [
            "",
            f"Held-out accuracy (a best pair picked): {f.format(self.test_accuracy)}; "
            f"training fit: accuracy {f.format(self.train_fit.get('accuracy', math.nan))}, "
            f"regret {f.format(self.train_fit.get('regret', math.nan))}.",
            "",
            "| held-out variant | chosen | score | best | best score |",
            "|---|---|---:|---|---:|",
        ]
        for o in self.outcomes:
            lines.append(
                f"| {o.variant} | {o.chosen} | {f.format(o.chosen_score)} | {o.best} | "
                f"{f.format(o.best_score)} |"
            )
        return "\n".join(lines) + "\n"


def report_on(
    strategist: MasterPolicyStrategist,
    train: PayoffTable,
    test: PayoffTable,
    train_fit: dict[str, float],
    seed: int = 0,
    settings: dict[str, Any] | None = None,
) -> StrategistReport:
    """Compare a fitted strategist's held-out choices with every fixed choice and the per-variant best."""
    if strategist.policy is None:
        raise ConfigError("the strategist has no master policy: fit it first")
    S = test.score_array()
    chosen = strategist.policy.choose(test.feature_array())
    rows = np.arange(len(S))
    best = S.argmax(axis=1)
    strategist_score = float(S[rows, chosen].mean())
    oracle = float(S[rows, best].mean())
    fixed = {name: float(S[:, k].mean()) for k, name in enumerate(test.pairs)}
    best_fixed = max(fixed, key=lambda name: fixed[name])
    outcomes = [
        VariantOutcome(
            variant=test.variants[v],
            chosen=test.pairs[chosen[v]],
            chosen_score=float(S[v, chosen[v]]),
            best=test.pairs[best[v]],
            best_score=float(S[v, best[v]]),
        )
        for v in rows
    ]
    return StrategistReport(
        pairs=list(test.pairs),
        train=train,
        test=test,
        outcomes=outcomes,
        strategist_score=strategist_score,
        oracle_score=oracle,
        fixed_scores=fixed,
        ratio=strategist_score / oracle if oracle else math.nan,
        best_fixed=best_fixed,
        best_fixed_ratio=fixed[best_fixed] / oracle if oracle else math.nan,
        train_fit=dict(train_fit),
        test_accuracy=float(np.mean(S[rows, chosen] >= S[rows, best] - 1e-12)),
        seed=seed,
        settings=dict(settings or {}),
    )


def train_strategist(
    train_variants: Sequence[Variant],
    test_variants: Sequence[Variant],
    candidates: CandidateSetConfig | None = None,
    config: StrategistTrainConfig | Mapping[str, Any] | None = None,
    progress: Callable[[str, str, dict[str, Any]], None] | None = None,
) -> tuple[MasterPolicyStrategist, StrategistReport]:
    """Learn a master policy on training variants and report on held-out ones.

    Args:
        train_variants: Variants the payoff table for fitting is played on.
        test_variants: Held-out variants (names should not repeat the training ones).
        candidates: The pairs (default :func:`default_candidates`).
        config: Episodes, steps, score, policy fitting, seed.
        progress: Called after each (variant, pair) evaluation.

    Returns:
        The trained :class:`MasterPolicyStrategist` and its :class:`StrategistReport`.

    Raises:
        ConfigError: For empty variant lists or candidate sets.
    """
    if config is None:
        config = StrategistTrainConfig()
    elif isinstance(config, Mapping):
        config = build(StrategistTrainConfig, dict(config))
    if not train_variants or not test_variants:
        raise ConfigError("train_strategist needs at least one training and one held-out variant")
    candidates = candidates or default_candidates()
    settings = config.evaluation
    strategist = MasterPolicyStrategist(
        candidates=candidates, window=settings.window, near_spawn=settings.near_spawn
    )
    train = payoff_table(train_variants, candidates, settings, derive_seed(config.seed, "train"), progress)
    test = payoff_table(test_variants, candidates, settings, derive_seed(config.seed, "test"), progress)
    fit = strategist.fit(train, config.policy)
    report = report_on(strategist, train, test, fit, config.seed, config.model_dump(mode="json"))
    return strategist, report


def crafted_payoffs(
    features: np.ndarray,
    rule: Callable[[np.ndarray], int],
    num_pairs: int,
    seed: int = 0,
    noise: float = 0.05,
) -> np.ndarray:
    """A synthetic payoff table for tests and demos: pair ``rule(x)`` scores 1, the others less (noisy)."""
    rng = numpy_rng(seed, "crafted-payoffs")
    scores = rng.uniform(0.2, 0.8, size=(len(features), num_pairs)) + rng.normal(
        0, noise, (len(features), num_pairs)
    )
    for v, x in enumerate(features):
        scores[v, rule(x)] = 1.0
    return scores


__all__ = [
    "FEATURE_NAMES",
    "SCRIPTED_FOLLOWERS",
    "CandidateSetConfig",
    "EvaluationSettings",
    "FixedStrategist",
    "FollowerCandidate",
    "FoodSeekingActor",
    "LeaderCandidate",
    "MasterPolicy",
    "MasterPolicyConfig",
    "MasterPolicyStrategist",
    "PayoffTable",
    "PerceivedProblem",
    "StrategistConfig",
    "StrategistReport",
    "StrategistTrainConfig",
    "Terrain",
    "VariantOutcome",
    "crafted_payoffs",
    "default_candidates",
    "make_candidate_follower",
    "make_candidate_leader",
    "pair_name",
    "payoff_table",
    "perceive",
    "register_scripted_follower",
    "report_on",
    "terrain_of",
    "train_strategist",
]
