"""A closed-loop leader that chooses its zone schedule's segments as it goes: :class:`SegmentPolicyLeader`
(``"segment-policy"``), and its learner (:func:`learn_segment_policy`, the cross-entropy method).

What it sees is what a drone over the map sees: the followers' positions (each step's events), the food on the
map it was given (the scouts' perceived map in a leader sim, the game's map otherwise; an eaten apple is
counted gone until the game's regrowth time has passed) and the step. What it decides is the next segment of
a zone schedule (:class:`~ctma.sims.zones.Segment`):

* **where** — one of the candidate targets it derives from the map: every food pile it sees (a connected
  group of apples, the largest first), the goal, and the config's named ``targets``;
* **how long and whom it waits for** — the zone travels to the target along a route round the walls, one hop
  of ``hop`` cells at a time; each hop and the target itself is a segment that holds until ``k`` of the
  followers are inside (or ``near`` cells of) the zone, or ``patience`` of the episode has passed
  (``{at: corner, wait: {count: k, near: near}, steps: patience}``); then it decides again (holding a pile
  is choosing it again).

The choice is a linear score over each candidate's features (the food still there, the followers' mean path
distance to it, whether it is the goal, the goal late in the episode, whether it is the current target);
the highest wins; ``k`` is chosen as each segment begins, a share of the team that may grow or shrink over
the episode. Its config names no call step, window or dwell: the score's weights, ``k``'s share and its change,
``near``, ``patience`` (a fraction of the episode) and ``hop`` are :class:`SegmentPolicyParams`,
which the learner sets.

Why the cross-entropy method (:func:`ctma.learn.cem.cross_entropy_search`) rather than policy gradient: the
objective is lexicographic — the game's success metric first, then food — and CEM needs only an *order* of
its candidates, so each generation is ranked by (success, food) with no weight between them; the policy has
ten parameters, and one generation is one batched rollout of the population in the leader sim.
REINFORCE would need a scalar return (a weight between crossing and food) and many more episodes for a
decision made a few times per episode.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, SafeName, StrictModel, coerce
from ctma.eval.leader import followers_with_zone, rollout_leader
from ctma.learn.cem import CEMGeneration, cross_entropy_search
from ctma.roles.base import register_role
from ctma.roles.composed import ComposedActor, ComposedFollower, ComposedFollowerConfig, RuleRef, TableRow
from ctma.roles.leaders.base import LeaderBase, LeaderConfig, LeaderMap
from ctma.roles.leaders.leader_sim import leader_sim
from ctma.roles.trainable import LeaderLesson, LeaderTrainConfig, LeaderTraining, LearnedLeader
from ctma.roles.world import Problem
from ctma.seeding import derive_seed, numpy_rng
from ctma.sims.paths import Cell, KnownMap, plan_route, reachable, waypoints_every
from ctma.sims.zones import Segment, SegmentScheduleConfig

GOAL = "goal"
"""The name of the goal among the candidate targets."""
FEATURES: tuple[str, ...] = ("food", "distance", "goal", "goal_late", "stay")
"""The features of a candidate target, in the order of the score's weights."""

POLICY_BOUNDS: dict[str, tuple[float, float]] = {
    "food": (-4.0, 4.0),
    "distance": (-4.0, 4.0),
    "goal": (-4.0, 4.0),
    "goal_late": (-4.0, 4.0),
    "stay": (-4.0, 4.0),
    "wait_fraction": (0.0, 1.0),
    "wait_late": (-1.0, 1.0),
    "near": (0.0, 3.0),
    "patience": (0.01, 0.5),
    "hop": (1.0, 10.0),
}
"""The box the learner searches, per :class:`SegmentPolicyParams` field (``near`` and ``hop`` are rounded)."""


class SegmentPolicyParams(StrictModel):
    """The policy's parameters (set by :func:`learn_segment_policy`; the defaults are the untrained policy:
    every candidate scores 0, so the first candidate, the goal, is chosen).

    The score of a candidate target is ``food * food_left + distance * mean_path_distance + goal * is_goal +
    goal_late * is_goal * elapsed + stay * is_current`` (food normalised by the richest candidate's start,
    distance by the map's width + height, ``elapsed`` the fraction of the episode played).
    """

    food: float = Field(0.0, description="weight of the food left in the candidate's zone")
    distance: float = Field(0.0, description="weight of the followers' mean path distance to it")
    goal: float = Field(0.0, description="bias of the goal")
    goal_late: float = Field(0.0, description="bias of the goal times the fraction of the episode played")
    stay: float = Field(0.0, description="bias of the current target")
    wait_fraction: float = Field(0.5, ge=0.0, le=1.0, description="the share of the team a segment waits for")
    wait_late: float = Field(
        0.0,
        ge=-1.0,
        le=1.0,
        description="its change over the episode: k = round((wait_fraction + wait_late * "
        "elapsed) * team), clipped to 0..team, chosen as each segment begins",
    )
    near: int = Field(1, ge=0, le=3, description="cells round the zone that count as inside")
    patience: float = Field(0.1, gt=0.0, le=1.0, description="a segment's longest hold, fraction of the episode")
    hop: int = Field(5, ge=1, le=64, description="cells between the route's waypoints")

    def weights(self) -> np.ndarray:
        """Float (len(FEATURES),) the score's weights."""
        return np.array([getattr(self, name) for name in FEATURES], dtype=np.float64)


class SegmentPolicyConfig(LeaderConfig):
    """A ``segment-policy`` leader: its zone ``size``, an optional ``goal``, extra named ``targets`` it may
    choose beside the food piles and the goal, how many piles it considers, and its learned ``policy``."""

    targets: dict[str, tuple[int, int]] = Field(
        default_factory=dict, description="named zone corners it may choose beside the map's food piles and the goal"
    )
    max_piles: int = Field(4, ge=0, le=32, description="the largest food piles seen that become candidates")
    policy: SegmentPolicyParams = Field(default_factory=SegmentPolicyParams)

    @field_validator("targets")
    @classmethod
    def _own_names(cls, targets: dict[str, tuple[int, int]]) -> dict[str, tuple[int, int]]:
        clash = sorted(name for name in targets if name == GOAL or name.startswith("pile_"))
        if clash:
            raise ValueError(f"targets must not be named {clash}: goal and pile_<n> are the leader's own")
        return targets


class LessonPolicy(StrictModel):
    """One policy of the team a leader learns to lead: a trained follower candidate of the pipeline (by name),
    seen through an optional view (:class:`~ctma.roles.composed.ComposedPolicy` with the run named by its
    candidate)."""

    candidate: str = Field(..., min_length=1, description="the trained follower candidate whose networks it is")
    view: RuleRef | None = Field(None, description="a registered view of the observations (default: as they are)")
    members: list[int] | None = Field(None, description="the members each agent acts with (default: its own)")
    checkpoint: int | None = Field(None, ge=0, description="the candidate's checkpoint (default: its last)")


class LessonTeam(StrictModel):
    """The frozen team a leader learns to lead in step 3: a composed follower (:mod:`ctma.roles.composed`) of the
    pipeline's trained follower candidates, its agents switched between them by registered rules."""

    policies: dict[SafeName, LessonPolicy] = Field(..., min_length=1, description="the policies by name")
    table: list[TableRow] = Field(..., min_length=1, description="which agents act with which policies, when")
    temperature: float = Field(1.0, gt=0, description="sampling temperature of every agent")

    @model_validator(mode="after")
    def _sound(self) -> LessonTeam:
        self.composition({p.candidate: p.candidate for p in self.policies.values()})  # the table's own checks
        return self

    def composition(self, runs: Mapping[str, str]) -> ComposedFollowerConfig:
        """The composed follower's config, each policy's run the directory ``runs`` names for its candidate.

        Raises:
            ConfigError: For a candidate ``runs`` does not hold (naming the trained ones).
        """
        unknown = sorted({p.candidate for p in self.policies.values()} - set(runs))
        if unknown:
            raise ConfigError(
                f"segment-policy: the team it learns to lead names {unknown}, which are not trained follower "
                f"candidates; trained: {', '.join(sorted(runs)) or 'none'}"
            )
        policies = {
            name: {"run_dir": runs[p.candidate], **p.model_dump(mode="json", exclude={"candidate"}, exclude_none=True)}
            for name, p in self.policies.items()
        }
        return ComposedFollowerConfig.model_validate(
            {
                "policies": policies,
                "table": [row.model_dump(mode="json") for row in self.table],
                "temperature": self.temperature,
            }
        )


class SegmentPolicyTrainConfig(LeaderTrainConfig):
    """The ``train:`` section of a ``segment-policy`` leader: a budget of sim episodes, the search, and whom it
    leads while it learns.

    The search plays ``population`` candidates for ``episodes_per_candidate`` episodes per generation, for as
    many generations as ``episodes`` (all included) leaves after ``final_episodes`` (the learned policy's
    score at the end, in the same sim). Candidate 0 of every generation is the search's current mean, so a
    generation whose draws are all worse keeps it among the elite.

    The frozen followers are the ``follower`` candidate's team, or with ``team`` a composed team of the trained
    candidates (:class:`LessonTeam`): the team the leader will lead, its agents switching between networks by
    the rules it will play by.
    """

    team: LessonTeam | None = Field(
        None,
        description="a composed team of the trained follower candidates to lead while learning (instead of "
        "`follower`'s team)",
    )

    episodes: int = Field(96, ge=1, le=1_000_000, description="the budget: sim episodes, all included")
    population: int = Field(8, ge=2, le=4096)
    episodes_per_candidate: int = Field(2, ge=1, le=256)
    final_episodes: int = Field(8, ge=1, le=4096)
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the sim's episode length)")
    elite_fraction: float = Field(0.25, gt=0.0, le=1.0)
    smoothing: float = Field(0.7, gt=0.0, le=1.0, description="weight of the elite in the new mean and std")
    init_std: float = Field(0.35, gt=0.0, description="initial std as a fraction of each range")
    min_std: float = Field(0.03, ge=0.0, description="std floor as a fraction of each range")
    seed: int | None = Field(None, description="root seed (default: the pipeline's, derived for this leader)")

    def named_followers(self) -> dict[str, list[str]]:
        """The ``follower`` candidate, or the trained candidates ``team``'s policies are (by field)."""
        named = super().named_followers()
        if self.team is not None:
            named["team"] = sorted({policy.candidate for policy in self.team.policies.values()})
        return named

    @property
    def generations(self) -> int:
        """Generations the budget pays for."""
        return (self.episodes - self.final_episodes) // (self.population * self.episodes_per_candidate)

    @model_validator(mode="after")
    def _affordable(self) -> SegmentPolicyTrainConfig:
        if self.team is not None and self.follower is not None:
            raise ValueError("give the followers it learns with as `follower` or as `team`, not both")
        one = self.population * self.episodes_per_candidate
        if self.generations < 1:
            raise ValueError(
                f"episodes {self.episodes} pays for no generation: one costs population * episodes_per_candidate "
                f"= {one} episodes after final_episodes {self.final_episodes}; allowed: episodes >= "
                f"{one + self.final_episodes}"
            )
        return self


# ---------------------------------------------------------------------- the map's candidate targets


@dataclass(frozen=True)
class Target:
    """A candidate target: its name, zone corner and the apples its zone holds at the start."""

    name: str
    corner: Cell
    apples: int


def food_piles(apples: np.ndarray, gap: int = 1) -> list[list[Cell]]:
    """Groups of apple cells (bool ``[x, y]``), two apples in one group when at most ``gap`` empty cells lie
    between them (Chebyshev), the largest group first (ties: the westmost, then northmost)."""
    cells = [(int(x), int(y)) for x, y in np.argwhere(apples)]
    left, groups = set(cells), []
    for cell in cells:
        if cell not in left:
            continue
        left.discard(cell)
        group, queue = [cell], deque([cell])
        while queue:
            x, y = queue.popleft()
            for other in [c for c in left if max(abs(c[0] - x), abs(c[1] - y)) <= gap + 1]:
                left.discard(other)
                group.append(other)
                queue.append(other)
        groups.append(sorted(group))
    return sorted(groups, key=lambda g: (-len(g), g[0]))


def _apples_in(apples: np.ndarray, corner: Cell, size: tuple[int, int]) -> int:
    (x, y), (w, h) = corner, size
    return int(apples[x : x + w, y : y + h].sum())


def _centre(corner: Cell, size: tuple[int, int]) -> Cell:
    return (corner[0] + size[0] // 2, corner[1] + size[1] // 2)


def path_distances(walls: np.ndarray, starts: Sequence[Cell]) -> np.ndarray:
    """Int ``[x, y]``: 4-connected steps from the nearest of ``starts`` through non-wall cells; width + height
    where unreachable (a distance longer than any path)."""
    width, height = walls.shape
    far = width + height
    dist = np.full((width, height), far, dtype=np.int64)
    queue: deque[Cell] = deque()
    for start in starts:
        if dist[start] == far:
            dist[start] = 0
            queue.append(start)
    while queue:
        x, y = queue.popleft()
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < width and 0 <= ny < height and not walls[nx, ny] and dist[nx, ny] == far:
                dist[nx, ny] = dist[x, y] + 1
                queue.append((nx, ny))
    return dist


def zone_cells(corner: Cell, size: tuple[int, int], open_cells: np.ndarray) -> list[Cell]:
    """The cells of the zone at ``corner`` that ``open_cells`` (bool ``[x, y]``) holds."""
    (x0, y0), (w, h) = corner, size
    return [(x, y) for x in range(x0, x0 + w) for y in range(y0, y0 + h) if open_cells[x, y]]


def candidate_targets(
    leader_map: KnownMap,
    apples: np.ndarray,
    size: tuple[int, int],
    goal: Cell | None,
    named: Mapping[str, tuple[int, int]],
    max_piles: int,
) -> list[Target]:
    """The targets a leader chooses among: the goal (first), the config's named corners, then the ``max_piles``
    largest food piles whose zone the team can reach from its spawn (a pile's zone centred on it, named
    ``pile_<n>`` by its rank in size; one whose zone another target's already is is left out).

    Raises:
        ConfigError: In one line: a zone larger than the map, a named target off the map, or the goal or a
            named target that walls cut off from the spawn.
    """
    w, h = size
    if w > leader_map.width or h > leader_map.height:
        raise ConfigError(
            f"segment-policy: a zone of size {tuple(size)} does not fit the {leader_map.width}x{leader_map.height} "
            f"map; allowed: size up to ({leader_map.width}, {leader_map.height})"
        )
    spawn = _centre(leader_map.spawn_corner(size), size)
    reach = reachable(leader_map.walls, spawn) & ~leader_map.walls
    targets: list[Target] = []

    def add(name: str, corner: Cell, refuse: bool) -> bool:
        if not zone_cells(corner, size, reach):  # no cell of its zone is walkable from the spawn
            if refuse:
                raise ConfigError(
                    f"segment-policy: no path for the zone from the spawn to target {name!r} at {corner} on the "
                    f"{leader_map.width}x{leader_map.height} map: walls cut it off; give a target the team can reach"
                )
            return False
        if any(t.corner == corner for t in targets):
            return False
        targets.append(Target(name, corner, _apples_in(apples, corner, size)))
        return True

    if goal is not None:
        add(GOAL, leader_map.fit_corner(goal, size), refuse=True)
    for name, corner in named.items():
        x, y = int(corner[0]), int(corner[1])
        if not (0 <= x <= leader_map.width - w and 0 <= y <= leader_map.height - h):
            raise ConfigError(
                f"segment-policy: target {name!r} at {(x, y)} is off the {leader_map.width}x{leader_map.height} "
                f"map for a zone of size {tuple(size)}; allowed: x in 0..{leader_map.width - w}, "
                f"y in 0..{leader_map.height - h}"
            )
        add(name, (x, y), refuse=True)
    piles = 0
    for index, pile in enumerate(food_piles(apples)):
        if piles == max_piles:
            break
        cx = int(round(np.mean([c[0] for c in pile])))
        cy = int(round(np.mean([c[1] for c in pile])))
        piles += add(f"pile_{index + 1}", leader_map.fit_corner((cx - w // 2, cy - h // 2), size), refuse=False)
    if not targets:
        raise ConfigError(
            "segment-policy: no candidate target: the map shows no food the team can reach and no goal or "
            "targets are given"
        )
    return targets


# ---------------------------------------------------------------------- the leader


@dataclass
class _State:
    """Per-env state of a batch of episodes."""

    target: np.ndarray  # (E,) index of the current target
    route: list[list[Cell]]  # per env: the corners left to hold, the target's last
    began: np.ndarray  # (E,) frame the current segment began
    eaten: np.ndarray  # (E, W, H) frame an apple was last eaten there (very negative: never)
    taken: list[list[tuple[Cell, str, int]]] = field(default_factory=list)  # per env: (corner, target, began)


@register_role(
    "leader", "segment-policy", description="learned closed loop: chooses each segment (where, whom to wait for)"
)
class SegmentPolicyLeader(LeaderBase):
    """A leader that chooses the next segment of its zone schedule from what it sees (module docstring).

    A *population* (:meth:`population`) plays a different :class:`SegmentPolicyParams` in each block of envs:
    how a generation of the search is played in one batched rollout.

    Attributes:
        targets: The candidate targets (after :meth:`reset`).
    """

    Config = SegmentPolicyConfig
    config: SegmentPolicyConfig
    closed_loop = True
    TrainConfig = SegmentPolicyTrainConfig  # trainable: the pipeline's step 3 calls learn()

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.members: list[SegmentPolicyParams] = [self.config.policy]
        self.targets: list[Target] = []
        self._apples: np.ndarray | None = None
        self._regrowth: int | None = None
        self._length = 1
        self._num_agents: int | None = None
        self._state: _State | None = None
        self._routes: dict[tuple[Cell, Cell, int], list[Cell]] = {}

    @classmethod
    def population(
        cls, members: Sequence[SegmentPolicyParams | Mapping[str, Any]], **config: Any
    ) -> SegmentPolicyLeader:
        """A leader whose envs are split into ``len(members)`` equal, consecutive blocks, block m playing
        ``members[m]`` (``config``: the other :class:`SegmentPolicyConfig` fields)."""
        if not members:
            raise ConfigError("a population needs at least one member")
        params = [coerce(SegmentPolicyParams, m, what="a population member") for m in members]
        leader = cls({**config, "policy": params[0].model_dump()})
        leader.members = params
        return leader

    # ------------------------------------------------------------------ the game

    def check_game(self, game: Any) -> None:
        """Refuse, before anything is played, a config the game's map cannot hold: a zone larger than the map,
        a named target off it, the config's goal or a named target that walls cut off from the spawn.

        Raises:
            ConfigError: In one line.
        """
        if getattr(game, "grid", None) is None:  # a game without a grid map has no cells to check
            return
        leader_map = LeaderMap.from_config(game)
        goal = None if self.config.goal is None else leader_map.check_cell(self.config.goal, "segment-policy: goal")
        candidate_targets(
            leader_map,
            np.asarray(game.grid.apples, dtype=bool),
            self.zone_size,
            goal,
            self.config.targets,
            self.config.max_piles,
        )

    def prepare(self, problem: Problem | None, env_config: Any) -> None:
        """The map and goal (:meth:`LeaderBase.prepare`), the food on the map and the candidate targets."""
        super().prepare(problem, env_config)
        assert self.leader_map is not None
        if env_config is not None:
            grid = getattr(env_config, "grid", None)
            apples = getattr(grid, "apples", None)
            self._apples = (
                np.zeros((self.leader_map.width, self.leader_map.height), dtype=bool)
                if apples is None
                else np.asarray(apples, dtype=bool)
            )
            regrowth = getattr(env_config, "apple_regrowth_steps", None)
            self._regrowth = int(regrowth) if isinstance(regrowth, int) else None
            self._length = int(getattr(env_config, "episode_length", 1) or 1)
            self._num_agents = int(getattr(env_config, "num_agents", 0)) or None
            self._routes = {}
        if self._apples is None:
            self._apples = np.zeros((self.leader_map.width, self.leader_map.height), dtype=bool)
        goal = self.goal_corner() if self.goal is not None else None
        self.targets = candidate_targets(
            self.leader_map, self._apples, self.zone_size, goal, self.config.targets, self.config.max_piles
        )
        walls = self.leader_map.walls
        open_cells = ~walls
        self._distances = np.stack(
            [path_distances(walls, zone_cells(t.corner, self.zone_size, open_cells)) for t in self.targets]
        )
        self._rich = max(1, max(t.apples for t in self.targets))

    # ------------------------------------------------------------------ episodes

    def _per_env(self, name: str) -> np.ndarray:
        repeats = self.num_envs // len(self.members)
        return np.repeat(np.asarray([getattr(m, name) for m in self.members], dtype=np.float64), repeats)

    def begin_episodes(self) -> None:
        """Every env starts at its first decision (frame 0)."""
        if self.num_envs % len(self.members):
            raise ValueError(
                f"a population of {len(self.members)} policies needs a multiple of {len(self.members)} envs, "
                f"got {self.num_envs}"
            )
        assert self.leader_map is not None and self._apples is not None
        E = self.num_envs
        repeats = E // len(self.members)
        self._weights = np.repeat(np.stack([m.weights() for m in self.members]), repeats, axis=0)  # (E, F)
        num_agents = self._num_agents or len(self.leader_map.spawns)
        self._team = num_agents
        self._wait = self._per_env("wait_fraction")
        self._wait_late = self._per_env("wait_late")
        self._k = np.zeros(E, dtype=np.int64)  # whom each env's current segment waits for (set as it begins)
        self._near = self._per_env("near").astype(np.int64)
        self._patience = np.maximum(1, np.rint(self._per_env("patience") * self._length)).astype(np.int64)
        self._hop = self._per_env("hop").astype(np.int64)
        width, height = self._apples.shape
        self._state = _State(
            target=np.full(E, -1, dtype=np.int64),
            route=[[] for _ in range(E)],
            began=np.zeros(E, dtype=np.int64),
            eaten=np.full((E, width, height), -(10**9), dtype=np.int64),
            taken=[[] for _ in range(E)],
        )

    def _features(self, frame: int, positions: np.ndarray) -> np.ndarray:
        """Float (E, C, F): each candidate's features in each env."""
        state = self._state
        assert state is not None and self._apples is not None
        E, C = self.num_envs, len(self.targets)
        gone = (frame - state.eaten) < (self._regrowth if self._regrowth is not None else 10**9)
        available = self._apples[None] & ~gone
        w, h = self.zone_size
        food = (
            np.stack(
                [
                    available[:, t.corner[0] : t.corner[0] + w, t.corner[1] : t.corner[1] + h].sum((1, 2))
                    for t in self.targets
                ],
                axis=1,
            )
            / self._rich
        )
        x, y = positions[..., 0], positions[..., 1]
        alive = (x >= 0) & (y >= 0)
        far = float(sum(self._apples.shape))
        per_agent = self._distances[:, np.clip(x, 0, None), np.clip(y, 0, None)]  # (C, E, N)
        count = np.maximum(alive.sum(axis=1), 1)
        distance = np.where(alive[None], per_agent, 0).sum(axis=2).T / count[:, None] / far  # (E, C)
        is_goal = np.array([t.name == GOAL for t in self.targets], dtype=np.float64)
        elapsed = frame / max(self._length, 1)
        stay = np.arange(C)[None, :] == state.target[:, None]
        features = np.zeros((E, C, len(FEATURES)))
        features[..., 0] = food
        features[..., 1] = distance
        features[..., 2] = is_goal[None]
        features[..., 3] = is_goal[None] * elapsed
        features[..., 4] = stay
        return features

    def _route(self, env: int, start: Cell, target: int) -> list[Cell]:
        end = self.targets[target].corner
        hop = int(self._hop[env])
        key = (start, end, hop)
        if key not in self._routes:
            assert self.leader_map is not None
            route = plan_route(start, end, self.leader_map, self.zone_size)  # type: ignore[arg-type]  # frozen map
            self._routes[key] = [end] if start == end else waypoints_every(route.path, hop, route.bends)
        return list(self._routes[key])

    def _decide(self, frame: int, envs: np.ndarray, positions: np.ndarray) -> None:
        """The next segment of each env in ``envs``: the best-scoring target, reached along its route."""
        state = self._state
        assert state is not None and self.leader_map is not None
        scores = np.einsum("ecf,ef->ec", self._features(frame, positions), self._weights)
        choice = np.argmax(scores, axis=1)  # the first candidate wins a tie (the goal)
        for env in (int(e) for e in np.flatnonzero(envs)):
            target = int(choice[env])
            here = state.route[env][0] if state.route[env] else self.leader_map.spawn_corner(self.zone_size)
            state.route[env] = self._route(env, here, target) if target != state.target[env] else [here]
            state.target[env] = target
            state.taken[env].append((state.route[env][0], self.targets[target].name, frame))
        self._begin(envs, frame)

    def _begin(self, envs: np.ndarray, frame: int) -> None:
        """New segments begin in ``envs`` (bool (E,)) at ``frame``: whom each waits for is chosen now."""
        state = self._state
        assert state is not None
        state.began[envs] = frame
        share = np.clip(self._wait + self._wait_late * frame / max(self._length, 1), 0.0, 1.0)
        self._k[envs] = np.rint(share * self._team).astype(np.int64)[envs]

    def _rows(self) -> np.ndarray:
        state = self._state
        assert state is not None
        w, h = self.zone_size
        return np.array([[*route[0], w, h] for route in state.route], dtype=np.int64)

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        """End the segments whose followers are with the zone (or whose patience ran out), then decide."""
        state = self._state
        assert state is not None and self.leader_map is not None
        E = self.num_envs
        if frame == 0 or events is None:
            positions = np.tile(np.asarray(self.leader_map.spawns, dtype=np.int64)[None], (E, 1, 1))
        else:
            positions = np.asarray(getattr(events, "position", events), dtype=np.int64)
        if frame == 0:
            self._decide(0, np.ones(E, dtype=bool), positions)
            return self._rows()
        ate = getattr(events, "ate", None) if events is not None else None
        if ate is not None:
            envs, agents = np.nonzero(np.asarray(ate, dtype=bool) & (positions[..., 0] >= 0))
            state.eaten[envs, positions[envs, agents, 0], positions[envs, agents, 1]] = frame - 1
        with_zone = (
            followers_with_zone(self._rows(), events, self._near) if events is not None else np.zeros(E, np.int64)
        )
        ended = ((with_zone >= self._k) & (frame - state.began >= 1)) | (frame - state.began >= self._patience)
        hops = ended & np.array([len(route) > 1 for route in state.route])
        for env in np.flatnonzero(hops):  # on to the route's next waypoint: a new segment
            state.route[env].pop(0)
            state.taken[env].append((state.route[env][0], self.targets[state.target[env]].name, frame))
        self._begin(hops, frame)
        if (decide := ended & ~hops).any():
            self._decide(frame, decide, positions)
        return self._rows()

    def schedule_taken(self, env: int = 0, length: int | None = None) -> SegmentScheduleConfig:
        """The segments env ``env`` played so far, as a :class:`~ctma.sims.zones.SegmentScheduleConfig` with
        each segment's steps as played (``length``: the episode's, default the steps played): what the policy
        chose, in the schedule's own terms.

        Raises:
            RuntimeError: Before :meth:`reset`.
        """
        if self._state is None:
            raise RuntimeError("SegmentPolicyLeader.schedule_taken() needs episodes: call reset() and play first")
        taken = self._state.taken[env]
        end = length if length is not None else self._next_frame
        segments = []
        for (corner, _, began), nxt in zip(taken, [*taken[1:], None], strict=True):
            stop = nxt[2] if nxt is not None else max(end, began + 1)
            if stop > began:
                segments.append(Segment(at=corner, steps=stop - began))
        return SegmentScheduleConfig(segments=segments, size=self.zone_size, rule="exact", name="segment-policy")

    def state_dict(self) -> dict[str, Any]:
        """The base state, plus every member's parameters for a population."""
        data = super().state_dict()
        if len(self.members) > 1:
            data["members"] = [m.model_dump(mode="json") for m in self.members]
        return data

    @classmethod
    def from_state(cls, data: Mapping[str, Any]) -> SegmentPolicyLeader:
        """A leader, or a population when the state lists ``members``."""
        config = dict(data.get("config", {}))
        if "members" in data:
            config.pop("policy", None)
            return cls.population(list(data["members"]), **config)
        return cls(config)

    def learn(self, lesson: LeaderLesson, settings: SegmentPolicyTrainConfig) -> LearnedLeader:
        """Learn the policy in the lesson's sim with its frozen followers (:func:`learn_segment_policy`)."""
        return learn_segment_policy(lesson, settings, self.config)


# ---------------------------------------------------------------------- learning


def lexicographic_ranks(success: np.ndarray, food: np.ndarray) -> np.ndarray:
    """Float (P,): each candidate's rank (0 the worst) by its success first, then its food; equal pairs share
    the mean of their ranks. The transform of a lexicographic objective into the scores CEM orders."""
    success, food = np.asarray(success, dtype=np.float64), np.asarray(food, dtype=np.float64)
    order = np.lexsort((food, success))  # ascending: success is the primary key
    ranks = np.empty(len(order), dtype=np.float64)
    ranks[order] = np.arange(len(order), dtype=np.float64)
    keys = list(zip(success.tolist(), food.tolist(), strict=True))
    for key in set(keys):
        same = [i for i, k in enumerate(keys) if k == key]
        ranks[same] = ranks[same].mean()
    return ranks


def _params(vector: np.ndarray) -> SegmentPolicyParams:
    values: dict[str, Any] = {}
    for name, value in zip(POLICY_BOUNDS, vector, strict=True):
        values[name] = int(round(float(value))) if name in ("near", "hop") else float(value)
    return SegmentPolicyParams(**values)


@dataclass
class SegmentPolicyResult:
    """What :func:`train_segment_policy` learned and what it cost.

    Attributes:
        params: The learned policy (the search's final mean).
        history: One dict per generation: ``generation``, ``success_mean`` and ``food_mean`` (over the
            population), ``best_success`` and ``best_food`` (the generation's best by the objective).
        initial: ``success`` and ``food`` of the first generation's population (the starting point).
        final: ``success`` and ``food`` of the learned policy over ``final_episodes`` episodes.
        episodes: Sim episodes played, all included.
        seconds: Wall-clock seconds.
    """

    params: SegmentPolicyParams
    history: list[dict[str, Any]]
    initial: dict[str, float]
    final: dict[str, float]
    episodes: int
    seconds: float


def train_segment_policy(
    sim: Any,
    follower: Any,
    settings: SegmentPolicyTrainConfig | Mapping[str, Any] | None = None,
    leader: SegmentPolicyConfig | Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    progress: Any = None,
) -> SegmentPolicyResult:
    """Learn a :class:`SegmentPolicyLeader`'s policy in a leader sim with the followers frozen, by CEM ranked
    by (success metric, food per agent), within ``settings.episodes`` sim episodes.

    Args:
        sim: The leader sim: a :class:`~ctma.roles.world.SimSpec` or a game config (its goal via ``leader``).
        follower: The frozen followers: ``factory(num_envs, seed) -> actor`` (or an actor).
        settings: The budget and the search (:class:`SegmentPolicyTrainConfig`).
        leader: The leader's other fields (``size``, ``targets``, ``max_piles``, ``goal``); its ``policy`` is
            the search's starting mean.
        seed: The root seed (used unless ``settings.seed`` is set).
        progress: ``progress(done, total, unit, status)``, called after each generation.

    Raises:
        ConfigError: In one line, before any episode: the schedule's map cannot hold the config (a zone larger
            than the map, a target off it, the goal or a target walled off from the spawn).
    """
    started = time.perf_counter()
    settings = coerce(SegmentPolicyTrainConfig, settings, what="the segment-policy leader's training")
    base = coerce(SegmentPolicyConfig, leader, what="a segment-policy leader config")
    goal = base.goal
    env_config, corner, region = leader_sim(sim, goal, None)
    fields = base.model_dump(mode="json", exclude={"policy", "goal"})
    fields["goal"] = list(corner)
    SegmentPolicyLeader(fields).check_game(env_config)  # the bad input is refused before any episode
    root = settings.seed if settings.seed is not None else seed
    steps = settings.steps or env_config.episode_length
    low = np.array([b[0] for b in POLICY_BOUNDS.values()])
    high = np.array([b[1] for b in POLICY_BOUNDS.values()])
    start = np.array([float(getattr(base.policy, name)) for name in POLICY_BOUNDS])
    repeats, population, generations = settings.episodes_per_candidate, settings.population, settings.generations
    history: list[dict[str, Any]] = []
    measured: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def play(members: list[SegmentPolicyParams], episodes: int, stream: str) -> tuple[np.ndarray, np.ndarray]:
        rollout = rollout_leader(
            SegmentPolicyLeader.population(members, **fields),
            follower,
            env_config,
            episodes,
            steps,
            region,
            seed=derive_seed(root, "segment-policy", stream),
        )
        shape = (len(members), episodes // len(members))
        return rollout.crossed.reshape(shape).mean(axis=1), rollout.apples_per_agent.reshape(shape).mean(axis=1)

    def score(generation: int, samples: np.ndarray) -> np.ndarray:
        success, food = play([_params(v) for v in samples], population * repeats, f"generation-{generation}")
        measured[generation] = (success, food)
        return lexicographic_ranks(success, food)

    def record(step: CEMGeneration) -> None:
        success, food = measured[step.generation]
        best = int(step.order[0])
        history.append(
            {
                "generation": step.generation,
                "success_mean": float(success.mean()),
                "food_mean": float(food.mean()),
                "best_success": float(success[best]),
                "best_food": float(food[best]),
            }
        )
        if progress is not None:
            progress(step.generation + 1, generations, "generations", f"best success {success[best]:.2f}")

    mean = cross_entropy_search(
        score,
        low,
        high,
        start,
        numpy_rng(root, "segment-policy", "sampling"),
        generations=generations,
        population=population,
        elite_fraction=settings.elite_fraction,
        smoothing=settings.smoothing,
        init_std=settings.init_std,
        min_std=settings.min_std,
        include_mean=True,
        on_generation=record,
    )
    learned = _params(mean)
    success, food = play([learned], settings.final_episodes, "final")
    first = measured[0]
    return SegmentPolicyResult(
        params=learned,
        history=history,
        initial={"success": float(first[0].mean()), "food": float(first[1].mean())},
        final={"success": float(success[0]), "food": float(food[0])},
        episodes=generations * population * repeats + settings.final_episodes,
        seconds=time.perf_counter() - started,
    )


def lesson_team(team: LessonTeam, runs: Mapping[str, str]) -> Callable[[int, int], Any]:
    """``factory(num_envs, seed) -> actor`` of ``team`` over the trained candidates' runs (loaded once; each
    call a fresh :class:`~ctma.roles.composed.ComposedActor`, its rules' state its own).

    Raises:
        ConfigError: For a candidate ``runs`` does not hold, or networks the table cannot act with.
    """
    composition = team.composition(runs)
    networks = ComposedFollower(composition.model_dump(mode="json")).networks()
    ComposedActor(composition, networks)  # teams of other sizes or views fail here, before any episode

    def factory(num_envs: int, seed: int) -> Any:
        return ComposedActor(composition, networks, seed)

    return factory


def learn_segment_policy(
    lesson: LeaderLesson, settings: SegmentPolicyTrainConfig, config: SegmentPolicyConfig | None = None
) -> LearnedLeader:
    """:meth:`SegmentPolicyLeader.learn`: :func:`train_segment_policy` in the lesson's sim, seeded with the
    lesson's seed unless ``settings`` sets one; the learned params keep the leader's other fields."""
    base = config or SegmentPolicyConfig()
    followers = lesson.followers if settings.team is None else lesson_team(settings.team, lesson.follower_runs)
    if settings.team is not None and lesson.message is not None:
        lesson.message(
            "segment-policy: leading a composed team of the candidates "
            f"{sorted({p.candidate for p in settings.team.policies.values()})} while it learns"
        )
    result = train_segment_policy(lesson.sim, followers, settings, base, seed=lesson.seed, progress=lesson.progress)
    if lesson.message is not None:
        lesson.message(f"segment-policy: {result.episodes} sim episodes in {result.seconds:.1f} s")
    params = base.model_dump(mode="json", exclude={"goal"}, exclude_unset=True)
    params["policy"] = result.params.model_dump(mode="json")
    return LearnedLeader(
        params=params,
        training=LeaderTraining(
            method="CEM ranked by (success, food)",
            initial_score=result.initial["success"],
            final_score=result.final["success"],
            generations=len(result.history),
            history=result.history,
            unit="generations",
        ),
    )


__all__ = [
    "FEATURES",
    "GOAL",
    "POLICY_BOUNDS",
    "LessonPolicy",
    "LessonTeam",
    "SegmentPolicyConfig",
    "SegmentPolicyLeader",
    "SegmentPolicyParams",
    "SegmentPolicyResult",
    "SegmentPolicyTrainConfig",
    "Target",
    "candidate_targets",
    "food_piles",
    "lexicographic_ranks",
    "learn_segment_policy",
    "lesson_team",
    "path_distances",
    "zone_cells",
    "train_segment_policy",
]
