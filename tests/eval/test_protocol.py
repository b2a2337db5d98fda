"""The evaluation protocol on the real batched engine with scripted actors, and the report's I/O."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ctma.config import ConfigError
from ctma.eval.protocol import (
    CaseResult,
    EvalProtocolConfig,
    EvalReport,
    aggregate,
    aggregate_markdown,
    case_seed,
    evaluate,
    protocol_cases,
)
from ctma.games.crossing.config import BACKWARD, FORWARD, NOOP, ROTATE_RIGHT, STEP_RIGHT, CrossingConfig

pytest.importorskip("ctma.games.crossing.engine")
from ctma.games.crossing.engine import CrossingVecEnv  # noqa: E402

# Agent 0 walks south 5 cells, turns east and walks to pile 1's (14, 5), then stands there.
PLAN_0 = [BACKWARD] * 5 + [ROTATE_RIGHT] + [FORWARD] * 14
# Agent 9 turns east, walks row 0 to x = 56, then steps south (its right) over (56, 4), (56, 5) to (56, 6).
PLAN_9 = [ROTATE_RIGHT] + [FORWARD] * 47 + [STEP_RIGHT] * 6
# Agent 9 eats (56, 4) at step 51, (56, 5) at 52, (56, 6) at 53, then (56, 6) again every 16 steps (it regrows
# after 15); agent 0 eats (14, 5) at step 19 and every 16 steps after.


def expected_apples(steps: int) -> tuple[int, int]:
    """Apples eaten by agent 0 and agent 9 in an episode of ``steps`` steps (hand-computed from the rules)."""
    agent0 = (steps - 1 - 19) // 16 + 1
    agent9 = 2 + (steps - 1 - 53) // 16 + 1
    return agent0, agent9


def scripted_factory(crossers: np.ndarray | None = None):
    """A factory of fresh scripted actors; ``crossers[b]`` says whether agent 9 of env b makes the trip."""
    calls: list[tuple[str, int]] = []

    def factory(case: str, num_envs: int):
        calls.append((case, num_envs))
        frame = [0]
        go = np.ones(num_envs, dtype=bool) if crossers is None else np.asarray(crossers, dtype=bool)

        def actor(obs: np.ndarray) -> np.ndarray:
            assert obs.dtype == np.uint8 and obs.shape == (num_envs, 10, 10, 20)
            actions = np.full(obs.shape[:2], NOOP)
            f = frame[0]
            frame[0] += 1
            if f < len(PLAN_0):
                actions[:, 0] = PLAN_0[f]
            if f < len(PLAN_9):
                actions[go, 9] = PLAN_9[f]
            return actions

        return actor

    factory.calls = calls  # type: ignore[attr-defined]
    return factory


class SpyEnv:
    """Wraps the engine, recording when zones are set and how many agents stand in the zone per step."""

    def __init__(self, num_envs: int, config: CrossingConfig) -> None:
        self.env = CrossingVecEnv(num_envs, config=config)
        self.num_envs, self.num_agents = num_envs, config.num_agents
        self.zone_calls: list[tuple[int, object]] = []
        self.in_zone = np.zeros((num_envs, config.num_agents), dtype=np.int64)
        self.steps = 0

    def reset(self, seed=None, packed=False):
        return self.env.reset(seed=seed, packed=packed)

    def set_target_zone(self, zone, team=0, envs=None):
        self.zone_calls.append((self.env.frame, zone))
        self.env.set_target_zone(zone, team=team, envs=envs)

    def step(self, actions, packed=False):
        step = self.env.step(actions, packed=packed)
        self.in_zone += step.events.in_target_zone
        self.steps += 1
        return step


def test_noop_actor_gives_zero() -> None:
    report = evaluate(lambda obs: np.full(obs.shape[:2], NOOP), None, EvalProtocolConfig(episodes=4))
    (case,) = report.cases
    assert case.case == "baseline" and case.steps == 500 and case.episodes == 4
    assert case.crossed == [0, 0, 0, 0] and case.apples_per_agent == [0.0] * 4
    assert case.crossed_mean == 0.0 and case.crossed_ci == 0.0


def test_scripted_baseline_exact() -> None:
    factory = scripted_factory()
    report = evaluate(factory, None, EvalProtocolConfig(episodes=3))
    a0, a9 = expected_apples(500)
    assert (a0, a9) == (31, 30)
    case = report.case("baseline")
    # Agent 9 ate on pile 2 (x >= 31): 1 crossed; agent 0 ate only on pile 1 (x < 31).
    assert case.crossed == [1, 1, 1]
    assert case.apples_per_agent == pytest.approx([(a0 + a9) / 10] * 3)
    assert case.env_reward_per_agent == pytest.approx([6.1] * 3)
    assert factory.calls == [("baseline", 3)]


def test_steps_override() -> None:
    report = evaluate(scripted_factory(), None, EvalProtocolConfig(episodes=2, steps=53))
    # 53 steps: agent 9 has eaten (56, 4) and (56, 5) but not yet (56, 6) (step index 53 is the 54th step).
    case = report.cases[0]
    assert case.steps == 53 and case.crossed == [1, 1]
    a0 = (53 - 1 - 19) // 16 + 1
    assert case.apples_per_agent == pytest.approx([(a0 + 2) / 10] * 2)


def test_episodes_differ_per_env_and_ci() -> None:
    crossers = np.arange(30) % 2 == 1
    report = evaluate(scripted_factory(crossers), None, EvalProtocolConfig())
    case = report.case("baseline")
    assert case.episodes == 30
    assert case.crossed == [int(c) for c in crossers]
    a0, a9 = expected_apples(500)
    assert case.apples_per_agent == pytest.approx([(a0 + (a9 if c else 0)) / 10 for c in crossers])
    assert case.crossed_mean == 0.5
    s = math.sqrt(30 * 0.25 / 29)
    assert case.crossed_ci == pytest.approx(2.045230 * s / math.sqrt(30), rel=1e-6)
    assert case.apples_per_agent_ci == pytest.approx(2.045230 * (a9 / 10) * s / math.sqrt(30), rel=1e-6)


def test_followers_trajectories_lengths_and_values() -> None:
    factory = scripted_factory()
    protocol = EvalProtocolConfig(kind="followers", episodes=2, trajectories=["T8", "t5", "T1"])
    report = evaluate(factory, None, protocol)
    assert report.case_names == ["T8", "T5", "T1"]
    assert [c.steps for c in report.cases] == [600, 700, 900]
    assert factory.calls == [("T8", 2), ("T5", 2), ("T1", 2)]
    for case in report.cases:
        a0, a9 = expected_apples(case.steps)
        assert case.crossed == [1, 1]
        assert case.apples_per_agent == pytest.approx([(a0 + a9) / 10] * 2)
    assert report.case("T8").apples_per_agent_mean == pytest.approx(7.4)


def test_zones_follow_the_schedule() -> None:
    spies: list[SpyEnv] = []

    def env_factory(num_envs: int, config: CrossingConfig) -> SpyEnv:
        spies.append(SpyEnv(num_envs, config))
        return spies[-1]

    protocol = EvalProtocolConfig(kind="followers", episodes=2, trajectories=["T8"])
    evaluate(scripted_factory(), None, protocol, env_factory=env_factory)
    (spy,) = spies
    assert spy.steps == 600 and spy.env.config.episode_length == 600
    # The first waypoint is set right after reset (frame 0), then each switch before its frame is stepped.
    assert spy.zone_calls == [(0, ((15, 0), (5, 5))), (99, ((35, 2), (5, 5))), (199, ((55, 5), (5, 5)))]
    # Agent 9 crosses (15..19, 0) at steps 6..10 while zone 1 is up, then sits at (56, 6) in zone 3 for frames
    # 199..599; agent 0 never enters a zone.
    expected = np.zeros((2, 10), dtype=np.int64)
    expected[:, 9] = 5 + 401
    np.testing.assert_array_equal(spy.in_zone, expected)


def test_baseline_clears_a_configured_zone() -> None:
    spies: list[SpyEnv] = []

    def env_factory(num_envs: int, config: CrossingConfig) -> SpyEnv:
        spies.append(SpyEnv(num_envs, config))
        return spies[-1]

    config = CrossingConfig(target_zones=[((20, 0), (5, 5))])
    evaluate(
        lambda o: np.full(o.shape[:2], NOOP),
        config,
        EvalProtocolConfig(episodes=1, steps=3),
        env_factory=env_factory,
    )
    assert spies[0].zone_calls == [(0, None)]


def test_plain_actor_and_explicit_factory_flag() -> None:
    seen: list[int] = []

    def actor(obs: np.ndarray) -> np.ndarray:
        seen.append(obs.shape[0])
        return np.full(obs.shape[:2], NOOP)

    evaluate(actor, None, EvalProtocolConfig(episodes=2, steps=4))
    assert seen == [2, 2, 2, 2]

    class TwoArgActor:  # looks like a factory by signature; the flag says otherwise
        def __call__(self, obs, extra=None):
            return np.full(obs.shape[:2], NOOP)

    evaluate(TwoArgActor(), None, EvalProtocolConfig(episodes=1, steps=2), factory=False)


def test_bad_actor_shape() -> None:
    with pytest.raises(ValueError, match=r"actions of shape \(2,\), expected \(2, 10\)"):
        evaluate(lambda obs: np.zeros(obs.shape[0], dtype=int), None, EvalProtocolConfig(episodes=2, steps=1))


def test_explicit_schedules_and_custom_map_size() -> None:
    protocol = EvalProtocolConfig(
        kind="followers",
        episodes=1,
        steps=5,
        schedules=[
            {"kind": "static", "name": "s2"},
            {"kind": "trajectory", "name": "mine", "waypoints": [[0, 0]]},
        ],
    )
    report = evaluate(lambda o: np.full(o.shape[:2], NOOP), None, protocol)
    assert report.case_names == ["s2", "mine"]
    assert [c.steps for c in report.cases] == [5, 5]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kind": "followers", "trajectories": ["T9"]}, "unknown trajectory 'T9'; allowed: T1, T2"),
        ({"kind": "followers", "trajectories": []}, "must not be empty"),
        ({"kind": "followers", "trajectories": ["T1", "t1"]}, "must not repeat"),
        ({"kind": "baseline", "trajectories": ["T1"]}, "takes no trajectories"),
        (
            {"kind": "followers", "schedules": [{"kind": "static", "zone": [[0, 0], [1, 1]]}]},
            "distinct `name`",
        ),
        ({"episodes": 0}, "episodes"),
        ({"steps": 0}, "steps"),
        ({"kind": "followup"}, "kind"),
        ({"episods": 30}, "unknown field"),
        ({"confidence": 1.5}, "confidence"),
    ],
)
def test_bad_protocols(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        evaluate(lambda o: o, None, data)


def test_zone_off_a_smaller_map() -> None:
    small = "\n".join(["." * 30] * 10)
    config = CrossingConfig(map=small)
    protocol = EvalProtocolConfig(kind="followers", trajectories=["T8"], episodes=1)
    with pytest.raises(ConfigError, match="waypoint 1 of trajectory 'T8'.*outside the 30x10 map"):
        evaluate(lambda o: np.full(o.shape[:2], NOOP), config, protocol)
    with pytest.raises(ConfigError, match="zone_team 1 out of range"):
        evaluate(lambda o: o, None, EvalProtocolConfig(zone_team=1))


def test_protocol_cases_defaults() -> None:
    followers = protocol_cases(EvalProtocolConfig.followers(), map_size=(60, 20))
    assert [s.name for s in followers] == ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8"]
    assert [s.length for s in followers] == [900] * 4 + [700] * 3 + [600]
    (baseline,) = protocol_cases(EvalProtocolConfig.baseline())
    assert baseline.name == "baseline" and baseline.length == 500 and baseline.zone_at(0) is None
    assert case_seed(0, "T1") == case_seed(0, "T1") != case_seed(0, "T2") != case_seed(1, "T2")


def _paper_report(label: str, crossed: list[float], apples: list[float]) -> EvalReport:
    cases = [
        CaseResult(
            case=f"T{i + 1}",
            episodes=30,
            steps=600,
            crossed_mean=c,
            apples_per_agent_mean=a,
            crossed=[],
            apples_per_agent=[],
            env_reward_per_agent=[],
        )
        for i, (c, a) in enumerate(zip(crossed, apples, strict=True))
    ]
    return EvalReport(kind="followers", label=label, protocol=EvalProtocolConfig.followers(), cases=cases)


def test_aggregate_reproduces_paper_table6_from_table8() -> None:
    # The paper's Table 8 (printed by the original: docs/crossing.md, "What the original printed"), T0 = 2.0,
    # checkpoint 500: the s2 and s3 columns for T1..T8.
    s2 = _paper_report(
        "s2",
        [7.13, 7.53, 7.67, 6.53, 5.97, 7.13, 6.83, 6.90],
        [19.18, 18.77, 18.65, 16.56, 14.46, 15.49, 16.14, 14.12],
    )
    s3 = _paper_report(
        "s3",
        [5.77, 6.13, 6.33, 5.37, 5.13, 5.00, 5.23, 4.90],
        [20.01, 21.17, 20.34, 21.06, 17.97, 17.50, 17.29, 16.45],
    )
    row = aggregate([s2, s3], name="followers T0=2.0 ep500")
    assert row.num_cases == 16
    assert row.crossed == pytest.approx(99.55 / 16)
    assert row.apples_per_agent == pytest.approx(285.16 / 16)
    assert (
        round(row.crossed, 1) == 6.2 and round(row.apples_per_agent, 1) == 17.8
    )  # the paper's Table 6 values
    assert row.sources[0] == "s2:T1" and row.sources[-1] == "s3:T8"
    sub = aggregate([s2], cases=["T7", "T8"])
    assert sub.crossed == pytest.approx((6.83 + 6.90) / 2)
    with pytest.raises(KeyError, match="no case 'T9'"):
        aggregate([s2], cases=["T9"])
    with pytest.raises(ValueError, match="at least one case"):
        aggregate([])
    table = aggregate_markdown([row])
    assert "| followers T0=2.0 ep500 | 6.22 | 17.82 | 16 |" in table


def test_report_json_roundtrip_atomic_and_markdown(tmp_path: Path) -> None:
    crossers = np.arange(4) % 2 == 0
    report = evaluate(
        scripted_factory(crossers),
        None,
        EvalProtocolConfig(kind="followers", episodes=4, trajectories=["T8", "T7"], seed=3),
        label="scripted",
        meta={"temperature": 1.0},
    )
    assert report.case("T8").seed == case_seed(3, "T8") and report.case("T7").seed == case_seed(3, "T7")
    path = tmp_path / "reports" / "eval.json"
    text = report.to_json(path)
    assert path.is_file() and json.loads(path.read_text()) == json.loads(text)
    assert sorted(p.name for p in path.parent.iterdir()) == ["eval.json"]  # no temp file left behind
    again = EvalReport.from_json(path)
    assert again == report
    assert EvalReport.from_json(text) == report
    assert EvalReport.load(path) == report
    report.save(path)  # overwriting works too
    assert EvalReport.load(path) == report
    markdown = report.to_markdown()
    assert markdown.startswith("### scripted")
    t8 = report.case("T8")
    assert f"| T8 | 4 | 600 | {t8.crossed_mean:.2f} ± {t8.crossed_ci:.2f} |" in markdown
    assert "| mean of cases |" in markdown
    with pytest.raises(KeyError, match="cases: T8, T7"):
        report.case("T1")


def test_report_from_bad_json(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        EvalReport.from_json(tmp_path / "missing.json")
    with pytest.raises(ConfigError, match="not a valid evaluation report"):
        EvalReport.from_json('{"kind": "baseline"}')


def test_single_episode_has_no_ci() -> None:
    report = evaluate(scripted_factory(), None, EvalProtocolConfig(episodes=1, steps=60))
    case = report.cases[0]
    assert case.crossed_ci is None and case.apples_per_agent_ci is None
    assert EvalReport.from_json(report.to_json()) == report
    assert "| baseline | 1 | 60 | 1.00 |" in report.to_markdown()
