"""The success metric a game declares: the Crossing's is today's crossed count, another game's is its own (latched
or summed), a game declaring none counts the food eaten, a malformed one is refused in one line, and the
evaluation and pipeline reports name the game's metric, not the Crossing's."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from support.registry_tables import copy_registry_tables
from support.tiny_game import Step, TinyGame

from ctma import registry
from ctma.eval.leader import evaluate_leader
from ctma.eval.metrics import EpisodeMetrics, game_metric
from ctma.eval.protocol import EvalReport, evaluate
from ctma.games.crossing.config import PAPER_CROSSED_REGION, CrossingConfig
from ctma.sims import FOOD_EATEN, SuccessMetric, make_vec_sim, success_metric

# A small Crossing map with apples next to the spawn row, so that random agents eat on both halves of it.
FIELD = "\n".join(["............", "OOOOOOOOOOOO", "OOOOOOOOOOOO", "OOOO....OOOO", "OOOOOOOOOOOO"]) + "\n"
EAST: Any = ((6, 0), (6, 5))


def small_crossing(steps: int = 80) -> CrossingConfig:
    return CrossingConfig(map=FIELD, num_agents=4, episode_length=steps, view_width=5, view_depth=5, beam_depth=5)


def recorded_episodes(config: Any, envs: int, steps: int, seed: int) -> list[tuple[np.ndarray, Any]]:
    """(rewards, events) of every step of ``envs`` episodes played by uniformly random actions."""
    sim = make_vec_sim(config, envs)
    sim.reset(seed=seed, packed=True)
    rng = np.random.default_rng(seed)
    played = []
    for _ in range(steps):
        step = sim.step(rng.integers(0, config.num_actions, (envs, config.num_agents)), packed=True)
        played.append((step.rewards, step.events))
    return played


# ---------------------------------------------------------------------------------------------- the Crossing


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_crossings_metric_is_todays_crossed_count_on_recorded_episodes(seed: int) -> None:
    config = small_crossing()
    played = recorded_episodes(config, envs=4, steps=80, seed=seed)
    metric = success_metric(config, region=EAST)
    assert (metric.name, metric.label, metric.latch) == ("crossed", "agents crossed", True)
    today = EpisodeMetrics(4, 4, EAST)  # the crossed count as it was: no metric given
    declared = EpisodeMetrics(4, 4, EAST, metric=metric)
    renamed = EpisodeMetrics(4, 4, EAST, metric=SuccessMetric("east", "meals east", True, metric.hits))
    for rewards, events in played:
        for metrics in (today, declared, renamed):
            metrics.update(rewards, events)
    # By hand: the agents that ate at least once at x >= 6.
    by_hand = np.zeros((4, 4), dtype=bool)
    for _, events in played:
        by_hand |= events.ate & (events.position[..., 0] >= 6)
    assert by_hand.any() and not by_hand.all()  # random agents do cross here, and not all of them
    np.testing.assert_array_equal(declared.success(), by_hand.sum(axis=1))
    np.testing.assert_array_equal(declared.success(), today.crossed())
    np.testing.assert_array_equal(today.success(), today.crossed())
    np.testing.assert_array_equal(declared.success_agents(), today.crossed_agents())
    # The same hits under another name are computed from the events, not borrowed from the crossed count.
    np.testing.assert_array_equal(renamed.success(), today.crossed())
    np.testing.assert_array_equal(declared.crossed(), today.crossed())
    np.testing.assert_array_equal(declared.apples_per_agent(), today.apples_per_agent())


def test_the_crossings_default_region_is_the_papers_and_a_region_reaches_only_a_game_that_takes_one() -> None:
    game = CrossingConfig()
    assert game.success_metric() == success_metric(game) == success_metric(game, region=PAPER_CROSSED_REGION)
    assert success_metric(game).hits.region == PAPER_CROSSED_REGION
    assert success_metric(game, region=EAST).hits.region == EAST
    assert EpisodeMetrics(1, 1).metric == game.success_metric()  # the metrics' default is the Crossing's
    assert game_metric(game, None) is None  # no crossed region: nothing to count, as before
    assert success_metric(make_vec_sim(small_crossing(), 1), region=EAST).hits.region == EAST  # a sim: its config


def test_a_crossing_evaluation_report_keeps_its_bytes_and_names_agents_crossed(tmp_path: Path) -> None:
    config = small_crossing(40)
    rng = np.random.default_rng(3)

    def actor(obs: np.ndarray) -> np.ndarray:
        return rng.integers(0, 8, obs.shape[:2])

    report = evaluate(actor, config, {"episodes": 3, "steps": 40, "crossed_region": EAST, "seed": 5})
    assert report.success.name == "crossed"
    text = report.to_json()
    assert '"success"' not in text  # the Crossing's reports read and hash as they did before the field
    assert "| agents crossed (± 95% CI) |" in report.to_markdown()
    again = EvalReport.from_json(text)
    assert again == report and again.to_json() == text


# ------------------------------------------------------------------------------------------ a test-defined game


@dataclass
class TokenEvents:
    ate: np.ndarray
    position: np.ndarray
    tokens: np.ndarray


class TokenConfig(TinyGame):
    """Tokens: each step an agent that plays action 1 picks a token worth 0.5 (it also counts as eating)."""

    vec_sim_id: ClassVar[str] = "test-tokens-v0"
    observation_layers: ClassVar[int] = 1
    num_actions: ClassVar[int] = 2

    num_agents: int = 3
    episode_length: int = 12
    latch: bool = True

    def success_metric(self) -> SuccessMetric:
        if self.latch:
            return SuccessMetric("picked", "agents that picked a token", True, lambda events: events.tokens > 0)
        return SuccessMetric("tokens", "token value", False, lambda events: events.tokens)


class TokenSim:
    num_teams = 1

    def __init__(self, num_envs: int, config: TokenConfig) -> None:
        self.config, self.num_envs, self.num_agents = config, num_envs, config.num_agents
        self.width, self.height = config.grid.width, config.grid.height
        self.frame = 0

    def reset(self, seed: int | None = None, packed: bool = False) -> np.ndarray:
        self.frame = 0
        return np.zeros((self.num_envs, self.num_agents, 3, 3), dtype=np.uint8)

    def step(self, actions: np.ndarray, packed: bool = False) -> Step:
        self.frame += 1
        picked = np.asarray(actions) == 1
        position = np.zeros((self.num_envs, self.num_agents, 2), dtype=np.int64)
        events = TokenEvents(ate=picked, position=position, tokens=np.where(picked, 0.5, 0.0))
        observations = np.zeros((self.num_envs, self.num_agents, 3, 3), dtype=np.uint8)
        return Step(observations, picked.astype(np.float32), events, self.frame >= self.config.episode_length)

    def set_target_zone(self, zone: Any, team: int = 0, envs: Any = None) -> None:
        pass

    def target_zone(self, env_index: int = 0, team: int = 0) -> Any:
        return None


@pytest.fixture
def tokens(monkeypatch: pytest.MonkeyPatch) -> type[TokenConfig]:
    copy_registry_tables(monkeypatch, ("sim",))
    registry.register("sim", TokenConfig.vec_sim_id, TokenSim, description="tokens (a test's game)")
    return TokenConfig


class Scripted:
    """Plays action 1 at fixed (env, agent, step) cells: env e's agent i picks at the steps s with
    s % (i + 2) == e % (i + 2), if i <= e (agents 1 and 2 of env 0 and agent 2 of env 1 never pick)."""

    def __init__(self) -> None:
        self.frame = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        envs, agents = obs.shape[:2]
        e, i = np.meshgrid(np.arange(envs), np.arange(agents), indexing="ij")
        actions = ((self.frame % (i + 2) == e % (i + 2)) & (i <= e)).astype(np.int64)
        self.frame += 1
        return actions

    def picked(self, envs: int, agents: int, steps: int) -> np.ndarray:
        """Bool (steps, E, N): who picks at each step, written out cell by cell."""
        table = np.zeros((steps, envs, agents), dtype=bool)
        for frame in range(steps):
            for e in range(envs):
                for i in range(agents):
                    table[frame, e, i] = frame % (i + 2) == e % (i + 2) and i <= e
        return table

    def picks(self, envs: int, agents: int, steps: int) -> np.ndarray:
        """(E, N) how many times each agent picks in ``steps`` steps."""
        return self.picked(envs, agents, steps).sum(axis=0)


@pytest.mark.parametrize("latch", [True, False])
def test_a_test_defined_games_metric_is_counted_latched_or_summed(tokens: type[TokenConfig], latch: bool) -> None:
    game = tokens(latch=latch)
    picks = Scripted().picks(3, 3, 12)
    assert (picks == 0).any() and (picks > 1).any()
    report = evaluate(Scripted(), game, {"episodes": 3, "steps": 12})
    expected = (picks > 0).sum(axis=1) if latch else 0.5 * picks.sum(axis=1)
    assert report.cases[0].success == pytest.approx(expected.tolist())
    assert report.cases[0].success_mean == pytest.approx(expected.mean())
    name, label = ("picked", "agents that picked a token") if latch else ("tokens", "token value")
    assert (report.success.name, report.success.label, report.success.latch) == (name, label, latch)
    markdown = report.to_markdown()
    assert f"| {label} (± 95% CI) |" in markdown and "crossed" not in markdown
    assert EvalReport.from_json(report.to_json()).success == report.success  # recorded in the JSON
    # A latched metric counts agents (ints); the summed one keeps its fractions (0.5 per token).
    values = report.cases[0].crossed
    assert all(isinstance(v, int) for v in values) if latch else any(v % 1 == 0.5 for v in values)


@pytest.mark.parametrize("latch", [True, False])
def test_evaluate_leader_counts_a_games_metric_and_its_first_step(tokens: type[TokenConfig], latch: bool) -> None:
    from ctma.roles.leaders import NoLeader

    row = evaluate_leader(NoLeader(), Scripted(), tokens(latch=latch), 3, 12, None)
    picks = Scripted().picks(3, 3, 12)
    expected = (picks > 0).sum(axis=1) if latch else 0.5 * picks.sum(axis=1)
    assert row["crossed"] == pytest.approx(expected.tolist())
    table = Scripted().picked(3, 3, 12)
    first = [1 + int(np.argmax(table[:, e].any(axis=1))) for e in range(3)]  # the first step anyone picks
    assert row["first_crossing_mean"] == pytest.approx(np.mean(first)) and first != [1, 1, 1]
    # A majority of agents is a count of agents: only a latched metric has one (envs 1 and 2 reach it).
    if latch:
        ever = np.cumsum(table, axis=0) > 0
        majority = [1 + int(np.argmax(ever[:, e].sum(axis=1) > 1.5)) for e in (1, 2)]
        assert row["majority_crossing_mean"] == pytest.approx(np.mean(majority))
    else:
        assert row["majority_crossing_mean"] is None


def test_episode_metrics_sum_numbers_and_latch_agents_of_crafted_events() -> None:
    def events(tokens: list[list[float]]) -> TokenEvents:
        array = np.asarray(tokens)
        return TokenEvents(ate=array > 0, position=np.zeros((*array.shape, 2), dtype=np.int64), tokens=array)

    summed = EpisodeMetrics(2, 2, metric=SuccessMetric("tokens", "token value", False, lambda e: e.tokens))
    latched = EpisodeMetrics(2, 2, metric=SuccessMetric("picked", "pickers", True, lambda e: e.tokens))
    counted = EpisodeMetrics(2, 2, metric=SuccessMetric("picks", "picks", False, lambda e: e.tokens > 0))
    for step in ([[0.5, 0.0], [0.0, 0.0]], [[0.25, 1.0], [0.0, 0.0]], [[0.5, 0.0], [2.0, 0.0]]):
        for metrics in (summed, latched, counted):
            metrics.update(np.zeros((2, 2)), events(step))
    np.testing.assert_allclose(summed.success(), [2.25, 2.0])
    np.testing.assert_array_equal(latched.success(), [2, 1])
    np.testing.assert_array_equal(counted.success(), [4, 1])
    assert counted.success().dtype.kind == "i" and latched.success_agents().dtype == bool
    assert (summed.success_name, summed.success_label) == ("tokens", "token value")
    np.testing.assert_array_equal(summed.crossed(), [0, 0])  # the crossed region's count is another number


# --------------------------------------------------------------------------------------- the default, refusals


def test_a_game_declaring_no_metric_counts_the_food_eaten_summed() -> None:
    class Plain:
        vec_sim_id = "plain"

    assert success_metric(Plain()) is FOOD_EATEN
    assert (FOOD_EATEN.name, FOOD_EATEN.label, FOOD_EATEN.latch) == ("ate", "food eaten", False)
    metrics = EpisodeMetrics(1, 2, metric=success_metric(Plain()))
    for ate in ([True, False], [True, True], [False, False]):
        metrics.update(np.zeros(2), TokenEvents(np.array(ate), np.zeros((2, 2), dtype=np.int64), np.zeros(2)))
    np.testing.assert_array_equal(metrics.success(), [3])
    np.testing.assert_array_equal(metrics.success_agents(), [[2, 1]])


class _Declares:
    def __init__(self, metric: Any) -> None:
        self.metric = metric

    def success_metric(self) -> Any:
        return self.metric


def _hits(events: Any) -> np.ndarray:
    return np.asarray(events.ate)


@pytest.mark.parametrize(
    ("game", "message"),
    [
        (type("Attr", (), {"success_metric": "crossed"})(), "Attr.success_metric is a str, not a method"),
        (_Declares(42), r"_Declares.success_metric\(\) returned a int, not a success metric"),
        (_Declares(SuccessMetric("two words", "x", True, _hits)), "name 'two words', not an identifier"),
        (_Declares(SuccessMetric("class", "x", True, _hits)), "name 'class', not an identifier"),
        (_Declares(SuccessMetric("ok", "  ", True, _hits)), "label '  ', not a text"),
        (_Declares(SuccessMetric("ok", "x", 1, _hits)), "latch 1, not a bool"),  # type: ignore[arg-type]
        (_Declares(SuccessMetric("ok", "x", True, None)), "hits None, not callable"),  # type: ignore[arg-type]
    ],
)
def test_a_malformed_metric_is_refused_in_one_line_naming_the_game(game: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message) as error:
        success_metric(game)
    assert "\n" not in str(error.value)


def test_a_duck_typed_metric_is_read_as_a_success_metric() -> None:
    @dataclass(frozen=True)
    class Own:
        name: str = "caught"
        label: str = "evaders caught"
        latch: bool = False
        hits: Any = _hits

    metric = success_metric(_Declares(Own()))
    assert metric == SuccessMetric("caught", "evaders caught", False, _hits)


def test_hits_of_another_shape_or_kind_are_refused_naming_the_metric() -> None:
    events = TokenEvents(np.zeros((2, 3), bool), np.zeros((2, 3, 2), dtype=np.int64), np.zeros((2, 3)))
    wrong = EpisodeMetrics(2, 3, metric=SuccessMetric("wide", "w", False, lambda e: np.zeros((2, 4))))
    with pytest.raises(ValueError, match=r"hits of success metric 'wide' has shape \(2, 4\), expected \(2, 3\)"):
        wrong.update(np.zeros((2, 3)), events)
    text = EpisodeMetrics(2, 3, metric=SuccessMetric("words", "w", False, lambda e: np.full((2, 3), "x")))
    with pytest.raises(ValueError, match="hits of success metric 'words' must be bool or numbers"):
        text.update(np.zeros((2, 3)), events)


# ----------------------------------------------------------------------------------- reports of another game


def _row(crossed: float) -> dict:
    return {
        "crossed_mean": crossed,
        "crossed_ci": 0.5,
        "apples_per_agent_mean": 1.5,
        "apples_per_agent_ci": 0.25,
        "first_crossing_mean": 12.0,
        "majority_crossing_mean": None,
        "episodes": 2,
        "steps": 40,
        "score_mean": 0.0,
        "score_ci": None,
        "episodes_with_crossing": 1,
        "with_zone_mean": 0.0,
        "training": None,
    }


def _report(config: Any) -> str:
    from ctma.pipeline.results import LeadersResult, ScoutResult, StrategistResult
    from ctma.report import PipelineReport, pipeline_report

    return pipeline_report(
        PipelineReport(
            config=config,
            rows={"temperature baseline": _row(1.0), "CTMA team (rally+walkers)": _row(2.5)},
            team="CTMA team (rally+walkers)",
            scout=ScoutResult(
                goal=(16, 3),
                goal_zone=((15, 2), (3, 3)),
                food_in_goal=9,
                window=(3, 3),
                apples_seen=12,
                cells_known=60,
                sims=[],
            ),
            leaders=LeadersResult(sim="leader", follower="walkers", leaders={"rally": _row(2.0)}),
            strategist=StrategistResult(choice={"leader": "rally", "follower": "walkers"}, trained=False),
        )
    )


def test_the_second_games_report_names_its_own_metric_and_team_size(gathering: Any) -> None:
    config = gathering.load_pipeline_config()
    metric = success_metric(config.game)
    assert (metric.name, metric.label, metric.latch) == ("gathered", "agents gathered", True)
    report = _report(config)
    assert (
        f"| Team | Agents gathered (of {config.game.num_agents}) | Apples per agent | Steps to first "
        "gathering | Episodes |" in report  # worded from the declared label, "agents gathered"
    )
    assert "Success = agents gathered (`gathered`, each agent counted once per episode)." in report
    assert "rossed" not in report and "(of 10)" not in report and "crossing" not in report
    assert report.count("Agents gathered") == 2  # the evaluation's and the leaders' tables


def test_a_summed_metric_is_reported_without_a_team_size(tokens: type[TokenConfig]) -> None:
    from ctma.report import results_table

    info = evaluate(Scripted(), tokens(latch=False), {"episodes": 2, "steps": 6}).success
    table = results_table({"team": _row(2.0)}, num_agents=3, success=info)
    assert table.splitlines()[0] == "| Team | Token value | Apples per agent | Steps to first `tokens` | Episodes |"


@pytest.mark.slow
def test_a_tiny_second_game_pipeline_run_reports_the_games_metric(gathering: Any, tmp_path: Path) -> None:
    from ctma.pipeline import Pipeline

    config = gathering.load_pipeline_config(overrides=gathering.TINY_OVERRIDES)
    Pipeline(config, tmp_path / "run").run()
    evaluate_dir = tmp_path / "run" / "steps" / "5_evaluate"
    report = (evaluate_dir / "report.md").read_text()
    assert f"Agents gathered (of {config.game.num_agents})" in report
    assert "rossed" not in report and "(of 10)" not in report
    rows = json.loads((evaluate_dir / "eval.json").read_text())
    # The rows' crossed values are agents gathered: whole agents of the team, not the paper's region (empty here).
    assert all(0 <= row["crossed_mean"] <= config.game.num_agents for row in rows.values())
