"""The simulate-and-pick strategist (``ctma.roles.strategist.simulate``, id ``"simulate"``): every candidate
pair played in the scouts' sims of any game, the pick lexicographic in success then food; the Crossing's
``rehearsal`` picks as before; bad configs refused in one line; the second game's pipeline picks through it.

The test game, *Lane*, is a 10x1 corridor with food at x = 1 (by the spawn) and x = 8 (in the goal zone
x 7..9); an agent standing on food eats every step. Its followers are scripted, so every number below follows
from the rules: a team that walks to the goal while it sees a zone sees the leader's first zone in its second
observation (the first is the reset's), so in 12 steps it eats once at x = 1 and 4 times at x = 8 (5 apples
each, both agents succeed); a team that steps onto x = 1 and stays eats 12 times and never succeeds; a team
that stands still eats nothing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import Field

from ctma import registry
from ctma.config import ConfigError, StrictModel
from ctma.roles import register_role
from ctma.roles.leaders import LeaderBase
from ctma.roles.scripted import ScriptedFollower
from ctma.roles.strategist import (
    CandidateSetConfig,
    FollowerCandidate,
    LeaderCandidate,
    SimulateStrategist,
    SimulationSettings,
    pair_name,
    simulate_pairs,
)
from ctma.roles.trainable import StrategistLesson, train_settings
from ctma.roles.world import SimSpec
from ctma.sims.protocol import SuccessMetric, ate_inside, register_game_config
from ctma.sims.zones import ZoneScheduleConfig

ROOT = Path(__file__).resolve().parents[2]
SIM_ID = "test-lane-vec-v0"
PLAIN_ID = "test-plain-lane-vec-v0"
LANE = "." + "O" + "......" + "O" + "."  # food at x = 1 and x = 8
GOAL_ZONE = ((7, 0), (3, 1))
STAY, EAST = 0, 1


# ------------------------------------------------------------------------------------------ the test game


@dataclass(frozen=True)
class LaneMap:
    width: int
    height: int
    walls: np.ndarray
    apples: np.ndarray


class PlainLaneConfig(StrictModel):
    """Lane: agents on a corridor; one standing on food eats every step. This one declares no success metric
    (the protocol's food eaten scores it)."""

    vec_sim_id: ClassVar[str] = PLAIN_ID
    num_teams: ClassVar[int] = 1
    observation_layers: ClassVar[int] = 1
    view_width: ClassVar[int] = 1
    view_depth: ClassVar[int] = 1
    num_actions: ClassVar[int] = 2

    map: str = LANE
    num_agents: int = 2
    episode_length: int = Field(12, ge=1)

    @property
    def grid(self) -> LaneMap:
        food = np.array([c == "O" for c in self.map])[:, None]
        return LaneMap(len(self.map), 1, np.zeros_like(food), food)

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(0, 0)] * self.num_agents

    @property
    def team_of(self) -> list[int]:
        return [0] * self.num_agents


class LaneConfig(PlainLaneConfig):
    """Lane with its success metric (the GameConfig of ``test-lane-vec-v0``)."""

    vec_sim_id: ClassVar[str] = SIM_ID

    def success_metric(self, region: Any = None) -> SuccessMetric:
        """Lane's success: the agents that ate inside the region the run names (default: the goal zone)."""
        return ate_inside(GOAL_ZONE if region is None else region, "reached", "agents that ate at the goal")


@dataclass
class LaneEvents:
    ate: np.ndarray
    position: np.ndarray
    in_target_zone: np.ndarray


@dataclass
class LaneStep:
    observations: np.ndarray
    rewards: np.ndarray
    events: LaneEvents
    truncated: bool


class LaneVecEnv:
    """The batched Lane: action 1 moves east, 0 stays; an agent's observation is 1 while a zone is set."""

    num_teams = 1

    def __init__(self, num_envs: int, config: PlainLaneConfig) -> None:
        self.config, self.num_envs, self.num_agents = config, int(num_envs), config.num_agents
        self.food = config.grid.apples[:, 0]
        self.zones = np.zeros((self.num_envs, 4), dtype=np.int64)
        self.reset()

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.x = np.zeros((self.num_envs, self.num_agents), dtype=np.int64)
        self.frame = 0
        return self._observe()

    def step(self, actions: np.ndarray, packed: bool = False) -> LaneStep:
        self.x = np.minimum(self.x + (np.asarray(actions) == EAST), len(self.food) - 1)
        ate = self.food[self.x]
        self.frame += 1
        position = np.stack([self.x, np.zeros_like(self.x)], axis=-1)
        x0, w = self.zones[:, 0:1], self.zones[:, 2:3]
        events = LaneEvents(ate, position, (w > 0) & (self.x >= x0) & (self.x < x0 + w))
        return LaneStep(self._observe(), ate.astype(np.float32), events, self.frame >= self.config.episode_length)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        row = [0, 0, 0, 0] if zone is None else [*zone[0], *zone[1]]
        self.zones[slice(None) if envs is None else envs] = row

    def _observe(self) -> np.ndarray:
        zoned = (self.zones[:, 2] > 0).astype(np.uint8)
        return np.broadcast_to(zoned[:, None, None, None], (self.num_envs, self.num_agents, 1, 1)).copy()


class WalkActor:
    """Walks east ``cells`` times (only while a zone is set, if ``needs_zone``), then stays."""

    def __init__(self, cells: int, needs_zone: bool) -> None:
        self.cells, self.needs_zone, self.moved = cells, needs_zone, None

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        shape = observations.shape[:2]
        if self.moved is None:
            self.moved = np.zeros(shape, dtype=np.int64)
        go = self.moved < self.cells
        if self.needs_zone:
            go &= observations.reshape(*shape, -1)[..., 0] > 0
        self.moved += go
        return np.where(go, EAST, STAY)


class LaneFollower(ScriptedFollower):
    """A scripted Lane team: walks ``cells`` east (waiting for a zone if ``needs_zone``)."""

    requires: ClassVar[frozenset[str]] = frozenset()
    cells: ClassVar[int] = 0
    needs_zone: ClassVar[bool] = False

    def make_actor(self, config: Any, seed: int) -> Any:
        return WalkActor(self.cells, self.needs_zone)


class Grazer(LaneFollower):
    """Steps onto the food by the spawn and stays."""

    cells = 1


class Stand(LaneFollower):
    """Never moves."""


class ZoneWalker(LaneFollower):
    """Walks to the far food while it sees a zone."""

    cells, needs_zone = 8, True


class Beacon(LeaderBase):
    """Holds the zone on the goal from the first step."""

    def plan_zones(self, frame: int, events: Any) -> np.ndarray:
        (x, y), (w, h) = self.goal_corner(), (3, 1)
        return np.tile([x, y, w, h], (self.num_envs, 1))


@pytest.fixture(autouse=True)
def _lane(monkeypatch: pytest.MonkeyPatch) -> None:
    """The game and its roles, registered for each test only."""
    registry.namespaces()
    for namespace in ("sim", "game", "culture", "scout", "follower", "leader", "strategist"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    registry.register("sim", SIM_ID, LaneVecEnv, description="test lane")
    register_game_config(LaneConfig, description="test lane")
    registry.register("sim", PLAIN_ID, LaneVecEnv, description="test lane without a success metric")
    register_game_config(PlainLaneConfig, description="test lane without a success metric")
    for role_id, cls in (("test-grazer", Grazer), ("test-stand", Stand), ("test-zone-walker", ZoneWalker)):
        register_role("follower", role_id)(cls)
    register_role("leader", "test-beacon")(Beacon)


def lane_sim(
    name: str = "leader", kind: str = "leader", goal_zone: Any = GOAL_ZONE, game: type[PlainLaneConfig] = LaneConfig
) -> SimSpec:
    """A sim of Lane as a scout builds one (a follower sim with a static zone on the goal)."""
    zones = ZoneScheduleConfig(kind="none") if kind == "leader" else ZoneScheduleConfig(kind="static", zone=GOAL_ZONE)
    return SimSpec(
        kind=kind, name=name, config=game(), zones=zones, episode_length=12, goal=(8, 0), goal_zone=goal_zone
    )


def lane_candidates() -> CandidateSetConfig:
    return CandidateSetConfig(
        leaders=[{"name": "none", "id": "none"}, {"name": "beacon", "id": "test-beacon"}],
        followers=[
            {"name": "stand", "id": "test-stand"},
            {"name": "grazer", "id": "test-grazer"},
            {"name": "walker", "id": "test-zone-walker"},
        ],
        pairs=[("none", "stand"), ("none", "grazer"), ("none", "walker"), ("beacon", "walker")],
    )


def lane_strategist(**simulation: Any) -> SimulateStrategist:
    made = registry.make(
        "strategist",
        "simulate",
        candidates=lane_candidates().model_dump(),
        simulation={"episodes": 3, **simulation},
        seed=5,
    )
    assert isinstance(made, SimulateStrategist)
    return made


# ------------------------------------------------------------------------------------------ the pick


def test_it_plays_every_pair_in_the_sims_and_picks_the_one_that_succeeds() -> None:
    strategist = lane_strategist()
    table = strategist.simulate([lane_sim()])
    assert table.pairs == ["none+stand", "none+grazer", "none+walker", "beacon+walker"]
    # From the rules: only the team led by a zone walks to the goal (2 agents succeed, 1 + 4 apples each).
    assert table.success == [[0.0, 0.0, 0.0, 2.0]]
    assert table.food == [[0.0, 12.0, 0.0, 5.0]]
    picked = strategist.picked(table)
    assert picked.config.pick == ("beacon", "walker")
    assert picked.choose(None) == ("beacon", "walker")  # type: ignore[arg-type]
    # Stored as {"id", "config"} and rebuilt by id, it keeps its pick.
    data = picked.state_dict()
    assert data["id"] == "simulate"
    assert registry.make("strategist", data["id"], **data["config"]).choose(None) == ("beacon", "walker")  # type: ignore[arg-type]


def test_the_objective_is_lexicographic_in_the_order_the_config_gives() -> None:
    table = lane_strategist().simulate([lane_sim()])
    food_first = lane_strategist(objective=["food", "success"]).picked(table)
    assert food_first.config.pick == ("none", "grazer")  # 12 apples beat 5, whatever the success
    # Pairs that tie on every criterion keep the candidates' order: stand (0, 0) before walker-unled (0, 0).
    assert [table.pairs[k] for k in table.ranking(["success", "food"])] == [
        "beacon+walker",
        "none+grazer",
        "none+stand",
        "none+walker",
    ]


def test_success_is_the_games_own_metric_over_the_sims_goal_zone() -> None:
    # Lane counts success inside the region the run names: the sim's goal zone. Moved to the food by the spawn,
    # the zone makes the grazers successful (and the walkers, who pass it, too: once each).
    table = lane_strategist().simulate([lane_sim(goal_zone=((0, 0), (2, 1)))])
    assert table.success == [[0.0, 2.0, 0.0, 2.0]] and table.success_label == "agents that ate at the goal"
    assert table.pairs[table.best(["success", "food"])] == "none+grazer"
    # A game that declares no metric is scored by the protocol's food eaten: every apple of the team, summed.
    plain = lane_strategist().simulate([lane_sim(game=PlainLaneConfig)])
    assert plain.success == [[0.0, 24.0, 0.0, 10.0]] and plain.success_label == "food eaten"


def test_it_plays_the_configured_sims_by_kind_or_name_and_averages_over_them() -> None:
    home = ((0, 0), (2, 1))  # a field whose goal zone is the food by the spawn: grazers and walkers eat there
    sims = [lane_sim("field", "follower_static", home), lane_sim("leader")]
    both = lane_strategist(sims=["leader", "field"]).simulate(sims)
    assert both.sims == ["field", "leader"]  # the scouts' order
    assert both.success == [[0.0, 2.0, 0.0, 2.0], [0.0, 0.0, 0.0, 2.0]]
    assert both.criterion("success").tolist() == [0.0, 1.0, 0.0, 2.0]  # the mean over the 2 sims
    assert lane_strategist(sims=["follower_static"]).simulate(sims).sims == ["field"]
    with pytest.raises(
        ConfigError,
        match=r"^sims \['harvest'\] match none of the scouts' sims; their kinds: "
        r"follower_static, leader; names: field, leader$",
    ):
        lane_strategist(sims=["harvest"]).simulate(sims)
    with pytest.raises(ConfigError, match="has no sims to play: step 1"):
        lane_strategist().simulate([])


def test_the_episodes_are_seeded_the_same_for_every_pair() -> None:
    settings = SimulationSettings(episodes=2, steps=10)
    first = simulate_pairs([lane_sim()], lane_candidates(), settings, seed=11)
    assert first == simulate_pairs([lane_sim()], lane_candidates(), settings, seed=11)
    assert first.steps == [10]
    assert first.food[0][3] == 3.0  # 10 steps: once at x = 1, then at x = 8 after steps 9 and 10


def test_untrained_it_picks_the_first_pair() -> None:
    assert lane_strategist().choose(None) == ("none", "stand")  # type: ignore[arg-type]


def test_it_learns_from_a_pipelines_lesson() -> None:
    candidates = lane_candidates()
    messages: list[str] = []
    lesson = StrategistLesson(
        leaders=candidates.leaders,
        followers=[FollowerCandidate(name="walker", id="test-zone-walker")],
        seed=4,
        root_seed=0,
        game=LaneConfig(),
        sims=[lane_sim("field", "follower_static", None), lane_sim()],
        message=messages.append,
    )
    settings = train_settings(SimulateStrategist, {"episodes": 2, "scripted_followers": []}, "strategist.train")
    learned = SimulateStrategist().learn(lesson, settings)  # type: ignore[arg-type]
    strategist = learned.strategist
    assert isinstance(strategist, SimulateStrategist)
    assert [pair_name(p) for p in strategist.pairs()] == ["none+walker", "beacon+walker"]
    assert strategist.config.pick == ("beacon", "walker") and strategist.config.seed == 4  # the lesson's seed
    report = json.loads(learned.report_json)
    assert report["picked"] == "beacon+walker" and report["table"]["sims"] == ["leader"]  # the default: leader
    assert "Picked: `beacon+walker`." in learned.report_markdown
    assert messages == ["strategist: simulating 2 pairs in 1 sims (leader), 2 episodes each"]


BAD_CONFIGS = [
    ({"objective": ["success", "success"]}, "objective names a criterion twice"),
    ({"objective": ["speed"]}, "strategist.train.objective.0: Input should be 'success' or 'food'"),
    ({"objective": []}, "strategist.train.objective: List should have at least 1 item"),
    ({"episodes": 0}, "strategist.train.episodes: Input should be greater than or equal to 1"),
    ({"sims": []}, "strategist.train.sims: List should have at least 1 item"),
    ({"steps": 0}, "strategist.train.steps: Input should be greater than or equal to 1"),
    ({"episode": 3}, "strategist.train.episode: unknown field; allowed fields: "),
]


@pytest.mark.parametrize(("section", "message"), BAD_CONFIGS)
def test_bad_train_sections_are_refused_in_one_line(section: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        train_settings(SimulateStrategist, section, "strategist.train")
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_a_pick_that_is_no_candidate_pair_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"pick \['beacon', 'stand'\] is not a candidate pair"):
        SimulateStrategist(candidates=lane_candidates(), pick=("beacon", "stand"))


def test_it_needs_nothing_of_a_game_beyond_the_protocol_and_its_candidates_needs() -> None:
    assert SimulateStrategist.requires == frozenset()
    assert SimulateStrategist().requirements() == {}  # it learns: the pipeline's candidates are checked as roles


# ------------------------------------------------------------------------------------------ the Crossing


def test_the_crossings_rehearsal_picks_as_before() -> None:
    from ctma.games.crossing.variants import VariantSpec, make_variant
    from ctma.roles import make_role
    from ctma.roles.strategist import perceive

    candidates = CandidateSetConfig(
        leaders=[
            LeaderCandidate(name="straight", id="goal-straight", params={"step_cells": 6, "dwell": 20}),
            LeaderCandidate(name="none", id="none"),
        ],
        followers=[
            FollowerCandidate(name="zone", id="zone-seeking"),
            FollowerCandidate(name="food", id="food-seeking"),
        ],
        pairs=[("straight", "zone"), ("none", "food"), ("none", "zone")],
    )
    rehearsal = make_role(
        "strategist",
        "rehearsal",
        {
            "candidates": candidates.model_dump(),
            "rehearsal": {"episodes": 2, "steps": 300, "game": {"num_agents": 4}},
            "rehearsal_seed": 3,
        },
    )
    # The picks of the rehearsal strategist as it was before the simulate strategist existed (computed with
    # this very setting on that code, commit 0b86002): the paper's map wants the trip, a walled pile does not.
    expected = {"food_d37": "straight+zone", "walled_pile-east": "none+food"}
    for variant in (
        make_variant("food_d37"),
        make_variant(VariantSpec(kind="walled_pile", parameters={"place": "east"}, seed=3)),
    ):
        key = "food_d37" if variant.name == "food_d37" else "walled_pile-east"
        assert pair_name(rehearsal.choose(perceive(variant))) == expected[key]  # type: ignore[attr-defined]


# ------------------------------------------------------------------------------------------ the second game


def test_the_second_games_pipeline_picks_through_it(
    gathering: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ctma.pipeline import Pipeline, RunLayout
    from ctma.pipeline.steps import load_strategist

    monkeypatch.setenv("CTMA_NUM_THREADS", "1")
    config = gathering.load_pipeline_config(overrides=gathering.TINY_OVERRIDES)
    assert config.strategist.id == "simulate"
    results = Pipeline(config, tmp_path / "run").run(stop_after="strategist")
    report = json.loads((tmp_path / "run" / "steps" / "4_strategist" / "report.json").read_text())
    pipeline_pairs = [f"{leader.label}+{f.label}" for leader in config.leaders for f in config.followers]
    assert report["table"]["pairs"] == pipeline_pairs  # the pipeline's own leaders and trained followers
    assert report["table"]["sims"] == ["leader"]  # played in the scouts' leader sim of Gathering
    choice = results["strategist"].choice
    assert f"{choice.leader}+{choice.follower}" == report["picked"] == report["ranking"][0]
    stored = load_strategist(RunLayout(tmp_path / "run"))
    assert isinstance(stored, SimulateStrategist) and stored.config.pick == (choice.leader, choice.follower)


# ------------------------------------------------------------------------------------------ the fixed strategist


def test_the_fixed_strategist_is_fixed_among_the_pipelines_own_candidates(
    gathering: ModuleType, tmp_path: Path
) -> None:
    from ctma.pipeline import Pipeline
    from ctma.pipeline.plan import make_plan, planned_lesson
    from ctma.roles import make_role

    fixed = "strategist={id: fixed, params: {fixed_pair: [rally, gatherers]}}"
    config = gathering.load_pipeline_config(overrides=[fixed])
    settings = make_plan(config).strategist
    assert settings is not None  # it learns: step 4 hands it the pipeline's leaders and followers
    learned = make_role("strategist", "fixed", config.strategist.params).learn(planned_lesson(config), settings)  # type: ignore[attr-defined]
    assert [pair_name(p) for p in learned.strategist.pairs()] == [
        "none+gatherers",
        "straight+gatherers",
        "rally+gatherers",
    ]
    assert learned.strategist.choose(None) == ("rally", "gatherers")
    # A pair the pipeline does not have is refused before step 1, in one line naming the pipeline's pairs.
    ghost = gathering.load_pipeline_config(
        overrides=["strategist={id: fixed, params: {fixed_pair: [ghost, gatherers]}}"]
    )
    with pytest.raises(
        ConfigError,
        match=r"^strategist.train: fixed_pair \['ghost', 'gatherers'\] is not a candidate "
        r"pair; the pipeline's pairs: none\+gatherers, straight\+gatherers, "
        r"rally\+gatherers$",
    ):
        Pipeline(ghost, tmp_path / "run")
    assert not (tmp_path / "run").exists()
