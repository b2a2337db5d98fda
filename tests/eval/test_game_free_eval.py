"""The evaluation and training core count the game's own success metric, with the game's own default region when
a run names none; the Crossing's numbers, dumps and defaults stay what they were.

Patch is a test-defined game: each agent walks one cell east per step (wrapping), eats when it plays action 1,
and its success metric counts the meals eaten inside a region, by default its own patch (x < 2), latched or
summed. Its sim writes down, by its own rules, every meal it served inside the patch: the counts the core must
report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from ctma import registry
from ctma.config import StrictModel, build, dump_yaml
from ctma.eval import PAPER_CROSSED_REGION
from ctma.eval.leader import evaluate_leader
from ctma.eval.metrics import GAME_REGION, EpisodeMetrics, game_metric
from ctma.eval.protocol import CROSSED_INFO, EvalReport, default_success, evaluate, protocol_region
from ctma.games.crossing.config import CrossingConfig
from ctma.learn.trainer import MultiRunTrainer
from ctma.sims import SuccessMetric, ate_inside
from ctma.sims.protocol import AteInside, Zone, register_game_config
from ctma.teams.teams import CaseScore, TeamEvaluation
from ctma.training.config import TrainConfig
from ctma.training.run import build_trainer, train

PATCH: Zone = ((0, 0), (2, 3))
"""Patch's own region: the two west columns of its 6x3 map."""
EAST: Zone = ((4, 0), (2, 3))


@dataclass(frozen=True)
class PatchMap:
    width: int = 6
    height: int = 3

    @property
    def walls(self) -> np.ndarray:
        return np.zeros((self.width, self.height), dtype=bool)

    @property
    def apples(self) -> np.ndarray:
        return np.ones((self.width, self.height), dtype=bool)


@dataclass
class PatchEvents:
    ate: np.ndarray
    position: np.ndarray


@dataclass
class PatchStep:
    observations: np.ndarray
    rewards: np.ndarray
    events: PatchEvents
    truncated: bool


class PatchConfig(StrictModel):
    """Patch's config: its shapes, and its success metric (meals inside a region, by default its patch)."""

    vec_sim_id: ClassVar[str] = "test-patch-v0"
    num_teams: ClassVar[int] = 1
    observation_layers: ClassVar[int] = 2
    view_width: ClassVar[int] = 3
    view_depth: ClassVar[int] = 3
    num_actions: ClassVar[int] = 3

    num_agents: int = 3
    episode_length: int = 20
    summed: bool = False

    @property
    def grid(self) -> PatchMap:
        return PatchMap()

    @property
    def team_of(self) -> list[int]:
        return [0] * self.num_agents

    @property
    def spawns(self) -> list[tuple[int, int]]:
        return [(i, i % 3) for i in range(self.num_agents)]

    def success_metric(self, region: Zone | None = None) -> SuccessMetric:
        where = PATCH if region is None else region
        if self.summed:
            return SuccessMetric("meals", "meals in the patch", False, AteInside(where))
        return ate_inside(where, "patched", "agents that ate in the patch")


class PatchSim:
    """The batched Patch. Per finished episode it logs, by its own rules, the (E,) meals it served inside the
    patch (``served``) and the agents that ate there at least once (``eaters``)."""

    num_teams = 1
    served: ClassVar[list[np.ndarray]] = []
    eaters: ClassVar[list[np.ndarray]] = []

    def __init__(self, num_envs: int, config: PatchConfig) -> None:
        self.config, self.num_envs, self.num_agents = config, num_envs, config.num_agents
        self.width, self.height = config.grid.width, config.grid.height
        self.frame = 0
        self.meals = np.zeros((num_envs, self.num_agents), dtype=np.int64)

    def _observations(self) -> np.ndarray:
        # Bit 0 in the centre cell, bit 1 on even frames: something to see, never the all-zero view.
        obs = np.zeros((self.num_envs, self.num_agents, 3, 3), dtype=np.uint8)
        obs[:, :, 1, 1] = 1 | (2 * (self.frame % 2 == 0))
        return obs

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.frame = 0
        self.meals[:] = 0
        return self._observations()

    def step(self, actions: np.ndarray, packed: bool = False) -> PatchStep:
        ate = np.asarray(actions) == 1
        x = (np.arange(self.num_agents)[None, :] + self.frame) % self.width  # one cell east per step
        position = np.stack([np.broadcast_to(x, ate.shape), np.ones(ate.shape, dtype=np.int64)], axis=-1)
        self.meals += ate & (x < 2)
        self.frame += 1
        done = self.frame >= self.config.episode_length
        if done:
            PatchSim.served.append(self.meals.sum(axis=1))
            PatchSim.eaters.append((self.meals > 0).sum(axis=1))
        return PatchStep(self._observations(), ate.astype(np.float32), PatchEvents(ate, position), done)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        pass

    def target_zone(self, env_index: int = 0, team: int = 0) -> Any:
        return None


@pytest.fixture
def patch(monkeypatch: pytest.MonkeyPatch) -> type[PatchConfig]:
    registry.namespaces()  # the built-ins first, so that the copies below hold them
    for namespace in ("sim", "game"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    registry.register("sim", PatchConfig.vec_sim_id, PatchSim, description="Patch (a test's game)")
    register_game_config(PatchConfig, description="Patch (a test's game)")
    PatchSim.served.clear()
    PatchSim.eaters.clear()
    return PatchConfig


class EatEveryOther:
    """Plays action 1 (eat) on even steps and 0 otherwise, in every env."""

    def __init__(self) -> None:
        self.frame = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        actions = np.full(obs.shape[:2], 1 if self.frame % 2 == 0 else 0, dtype=np.int64)
        self.frame += 1
        return actions


def patch_meals_by_hand(agents: int, steps: int, region: Zone) -> tuple[int, int]:
    """(agents that ate in ``region``, meals eaten in it) of one EatEveryOther episode of Patch, step by step."""
    (rx, _), (rw, _) = region
    ate_there = [0] * agents
    for frame in range(0, steps, 2):
        for agent in range(agents):
            if rx <= (agent + frame) % 6 < rx + rw:
                ate_there[agent] += 1
    return sum(1 for n in ate_there if n), sum(ate_there)


# ------------------------------------------------------------------------ the game's own region, unless named


def test_a_protocol_without_a_region_counts_the_games_own_and_one_with_a_region_counts_it(
    patch: type[PatchConfig],
) -> None:
    own = evaluate(EatEveryOther(), patch(), {"episodes": 2, "steps": 4})
    named = evaluate(EatEveryOther(), patch(), {"episodes": 2, "steps": 4, "crossed_region": EAST})
    agents_own, _ = patch_meals_by_hand(3, 4, PATCH)
    agents_east, _ = patch_meals_by_hand(3, 4, EAST)
    assert own.cases[0].crossed == [agents_own] * 2 and named.cases[0].crossed == [agents_east] * 2
    assert (agents_own, agents_east) == (2, 1)  # the two regions are told apart (agents 0, 1 west; 2 east)
    meals = evaluate(EatEveryOther(), patch(summed=True), {"episodes": 1, "steps": 12})
    assert meals.cases[0].crossed == [patch_meals_by_hand(3, 12, PATCH)[1]] and meals.success.name == "meals"
    assert own.success.label == "agents that ate in the patch"
    # The dumped protocol holds the field's default, as every Crossing report did.
    assert own.protocol.model_dump(mode="json")["crossed_region"] == [[31, 0], [29, 20]]


def test_evaluate_leader_counts_the_games_own_region_when_none_is_named(patch: type[PatchConfig]) -> None:
    from ctma.roles.leaders import NoLeader

    def follower(num_envs: int, seed: int) -> EatEveryOther:
        return EatEveryOther()

    own = evaluate_leader(NoLeader(), follower, patch(), 2, 4)
    east = evaluate_leader(NoLeader(), follower, patch(), 2, 4, EAST)
    nowhere = evaluate_leader(NoLeader(), follower, patch(), 2, 4, None)
    assert own["crossed"] == [patch_meals_by_hand(3, 4, PATCH)[0]] * 2 == [2, 2]
    assert east["crossed"] == [patch_meals_by_hand(3, 4, EAST)[0]] * 2 == [1, 1]
    assert nowhere["crossed"] == [0, 0]  # no rich region: nobody can cross


# --------------------------------------------------------------------------------- training counts ITS metric


@pytest.mark.parametrize("summed", [False, True])
def test_a_trainers_crossed_curve_counts_the_games_metric(patch: type[PatchConfig], summed: bool) -> None:
    trainer = MultiRunTrainer([0, 1], {"t0": 5.0}, env=patch(summed=summed), steps=12, envs_per_run=2)
    assert trainer.success == patch(summed=summed).success_metric()
    history = trainer.train(3)
    truth = PatchSim.served if summed else PatchSim.eaters  # one batched episode (4 envs) per trained episode
    assert len(truth) == 3 and sum(int(t.sum()) for t in truth) > 0  # random play eats in the patch
    ema: list[float | None] = [None, None]
    for rows, counted in zip(history, truth, strict=True):
        for r, row in enumerate(rows):
            expected = float(counted[2 * r : 2 * r + 2].mean())  # run r owns envs 2r and 2r + 1
            assert row["crossed"] == expected
            previous = ema[r]
            ema[r] = expected if previous is None else 0.99 * previous + 0.01 * expected
            assert row["crossed_ema"] == pytest.approx(ema[r])


def test_a_training_runs_metrics_count_the_games_metric_in_its_own_region(
    patch: type[PatchConfig], tmp_path: Path
) -> None:
    config = build(
        TrainConfig,
        {
            "name": "patch",
            "episodes": 3,
            "steps": 10,
            "checkpoint_every": 3,
            "env": {"sim": patch.vec_sim_id, "summed": True},
            "culture": {"id": "individualist"},
            "learn": {"t0": 5.0},
        },
    )
    assert config.metric_region() is GAME_REGION  # the config names no region
    assert build_trainer(config).success.hits == AteInside(PATCH)  # the game's own, not the paper's region
    PatchSim.served.clear()
    run = train(config, tmp_path / "run", progress=False)
    rows = run.read_metrics()
    assert len(PatchSim.served) == 3 and sum(int(m.sum()) for m in PatchSim.served) > 0
    assert [float(row["crossed"]) for row in rows] == [float(m.mean()) for m in PatchSim.served]
    named = build(TrainConfig, {**config.model_dump(mode="json"), "crossed_region": [[4, 0], [2, 3]]})
    assert build_trainer(named).success.hits == AteInside(EAST)


# ------------------------------------------------------------------------------- the Crossing stays the same


def test_the_crossings_defaults_stay_the_papers() -> None:
    crossing = CrossingConfig()
    assert PAPER_CROSSED_REGION == ((31, 0), (29, 20)) == crossing.success_metric().hits.region
    assert CROSSED_INFO == default_success() and CROSSED_INFO.label == "agents crossed"
    assert game_metric(crossing) == crossing.success_metric() == EpisodeMetrics(1, 1).metric
    # A config that names no region dumps the paper's, and trains and evaluates in it.
    config = TrainConfig()
    assert "crossed_region:\n- - 31\n  - 0\n- - 29\n  - 20\n" in dump_yaml(config)
    protocol = config.evaluation_protocol()
    assert protocol.crossed_region == PAPER_CROSSED_REGION
    assert game_metric(crossing, protocol_region(protocol)) == crossing.success_metric(PAPER_CROSSED_REGION)
    assert build_trainer(config).success == crossing.success_metric()


def test_a_team_evaluation_names_its_games_metric_and_the_crossings_keeps_its_bytes(
    patch: type[PatchConfig],
) -> None:
    report = evaluate(EatEveryOther(), patch(summed=True), {"episodes": 2, "steps": 12})
    case = report.cases[0]
    fields: dict[str, Any] = {
        "team": "t",
        "kind": "train",
        "label": "l",
        "seed": 0,
        "seed_rule": "r",
        "episodes": 2,
        "steps": 12,
        "protocol": {"description": "two episodes"},
        "confidence": 0.95,
        "crossed_mean": case.crossed_mean,
        "crossed_ci": case.crossed_ci,
        "apples_per_agent_mean": case.apples_per_agent_mean,
        "apples_per_agent_ci": case.apples_per_agent_ci,
        "ctma_version": "0",
        "cases": [
            CaseScore(
                case="baseline",
                crossed_mean=case.crossed_mean,
                crossed_ci=case.crossed_ci,
                apples_per_agent_mean=case.apples_per_agent_mean,
                apples_per_agent_ci=case.apples_per_agent_ci,
                crossed=case.crossed,
                apples_per_agent=case.apples_per_agent,
            )
        ],
    }
    patched = TeamEvaluation(**fields, success=report.success)
    assert "| meals in the patch (± 95% CI) |" in patched.to_markdown() and "crossed" not in patched.to_markdown()
    assert TeamEvaluation.model_validate_json(patched.to_json()).success == report.success
    crossing = TeamEvaluation(**fields)
    assert '"success"' not in crossing.to_json() and "| agents crossed (± 95% CI) |" in crossing.to_markdown()
    assert EvalReport.from_json(report.to_json()).success.name == "meals"
