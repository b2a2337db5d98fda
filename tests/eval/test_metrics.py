"""Episode metrics on crafted events, and the t confidence intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctma.eval.metrics import EpisodeMetrics, betainc_regularized, mean_ci, t_quantile
from ctma.games.crossing.config import PAPER_CROSSED_REGION
from ctma.games.crossing.types import CrossingEvents


def events(ate: list[list[bool]], position: list[list[tuple[int, int]]]) -> CrossingEvents:
    ate_a = np.asarray(ate, dtype=bool)
    zeros = np.zeros(ate_a.shape, dtype=bool)
    return CrossingEvents(
        ate=ate_a,
        fired=zeros,
        tagged=zeros,
        in_target_zone=zeros,
        in_banned_zone=zeros,
        us_hits=zeros.astype(int),
        them_hits=zeros.astype(int),
        position=np.asarray(position, dtype=np.int64),
        orientation=zeros.astype(int),
    )


def test_region_boundary_x30_vs_x31() -> None:
    m = EpisodeMetrics(num_envs=1, num_agents=3)
    assert m.crossed_region == PAPER_CROSSED_REGION == ((31, 0), (29, 20))
    # Agent 0 eats at x = 30 (no), agent 1 at x = 31 (yes), agent 2 stands at x = 56 without eating (no).
    m.update(
        np.array([[1, 1, 0]], dtype=np.float32), events([[True, True, False]], [[(30, 5), (31, 5), (56, 6)]])
    )
    np.testing.assert_array_equal(m.crossed_agents(), [[False, True, False]])
    np.testing.assert_array_equal(m.crossed(), [1])
    np.testing.assert_allclose(m.apples_per_agent(), [2 / 3])


def test_crossing_is_sticky_and_counts_agents_once() -> None:
    m = EpisodeMetrics(num_envs=2, num_agents=2)
    # Env 0: agent 0 eats twice on pile 2; env 1: agent 1 eats once on pile 2 then once on pile 1.
    m.update(
        np.ones((2, 2), np.float32) * [[1, 0], [0, 1]],
        events([[True, False], [False, True]], [[(56, 6), (0, 0)], [(0, 0), (55, 5)]]),
    )
    m.update(
        np.ones((2, 2), np.float32) * [[1, 0], [0, 1]],
        events([[True, False], [False, True]], [[(57, 6), (1, 0)], [(0, 0), (14, 5)]]),
    )
    np.testing.assert_array_equal(m.crossed(), [1, 1])
    np.testing.assert_array_equal(m.apples_eaten(), [[2, 0], [0, 2]])
    np.testing.assert_allclose(m.apples_per_agent(), [1.0, 1.0])
    assert m.steps == 2


def test_apples_counted_from_events_not_rewards() -> None:
    m = EpisodeMetrics(num_envs=1, num_agents=2)
    # A river penalty of -1 on agent 1 while agent 0 eats: 1 apple, env reward 0 in total.
    m.update(np.array([[1.0, -1.0]], np.float32), events([[True, False]], [[(40, 3), (40, 4)]]))
    np.testing.assert_allclose(m.apples_per_agent(), [0.5])
    np.testing.assert_allclose(m.env_reward_per_agent(), [0.0])
    np.testing.assert_allclose(m.env_rewards(), [[1.0, -1.0]])


def test_out_of_play_agents_never_cross() -> None:
    m = EpisodeMetrics(num_envs=1, num_agents=1, crossed_region=((0, 0), (60, 20)))
    # (-1, -1) is outside any region inside the map, even one that covers the whole map.
    m.update(np.zeros((1, 1), np.float32), events([[True]], [[(-1, -1)]]))
    np.testing.assert_array_equal(m.crossed(), [0])


def test_custom_region_limits_y_too() -> None:
    m = EpisodeMetrics(num_envs=1, num_agents=2, crossed_region=((50, 5), (10, 5)))
    m.update(np.ones((1, 2), np.float32), events([[True, True]], [[(56, 4), (56, 5)]]))
    np.testing.assert_array_equal(m.crossed_agents(), [[False, True]])


def test_single_env_accepts_unbatched_arrays_and_reset() -> None:
    m = EpisodeMetrics(num_envs=1, num_agents=2)
    ev = events([[True, False]], [[(40, 0), (0, 0)]])
    flat = CrossingEvents(**{k: getattr(ev, k)[0] for k in CrossingEvents.FIELDS})
    m.update(np.array([1.0, 0.0], np.float32), flat)
    np.testing.assert_array_equal(m.crossed(), [1])
    m.reset()
    np.testing.assert_array_equal(m.crossed(), [0])
    assert m.steps == 0


def test_shape_errors() -> None:
    m = EpisodeMetrics(num_envs=2, num_agents=2)
    with pytest.raises(ValueError, match=r"rewards has shape \(1, 2\), expected \(2, 2\)"):
        m.update(np.zeros((1, 2), np.float32), events([[True, False]], [[(0, 0), (0, 0)]]))
    with pytest.raises(ValueError, match="num_envs and num_agents"):
        EpisodeMetrics(0, 10)
    with pytest.raises(ValueError, match="width and height"):
        EpisodeMetrics(1, 1, crossed_region=((0, 0), (0, 5)))


@pytest.mark.parametrize(
    ("p", "df", "expected"),
    [
        (0.975, 29, 2.045230),
        (0.975, 1, 12.706205),
        (0.975, 2, 4.302653),
        (0.975, 9, 2.262157),
        (0.95, 5, 2.015048),
        (0.995, 10, 3.169273),
        (0.9995, 3, 12.923979),
        (0.975, 1000, 1.962339),
        (0.975, 1e9, 1.959964),
        (0.025, 29, -2.045230),
        (0.5, 7, 0.0),
    ],
)
def test_t_quantile_known_values(p: float, df: float, expected: float) -> None:
    assert t_quantile(p, df) == pytest.approx(expected, abs=2e-6)


def test_t_quantile_against_scipy_when_available() -> None:
    stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 4, 7, 29, 30, 99, 2.5, 0.7):
        for p in (0.55, 0.8, 0.9, 0.975, 0.999, 0.999999):
            assert t_quantile(p, df) == pytest.approx(stats.t.ppf(p, df), rel=1e-8)


def test_betainc_known_values() -> None:
    # I_x(1, 1) = x; I_x(a, 1) = x^a; I_0.5(a, a) = 0.5.
    assert betainc_regularized(1.0, 1.0, 0.3) == pytest.approx(0.3, abs=1e-14)
    assert betainc_regularized(3.0, 1.0, 0.7) == pytest.approx(0.343, abs=1e-14)
    assert betainc_regularized(4.5, 4.5, 0.5) == pytest.approx(0.5, abs=1e-14)
    assert betainc_regularized(2.0, 3.0, 0.0) == 0.0 and betainc_regularized(2.0, 3.0, 1.0) == 1.0


def test_mean_ci_by_hand() -> None:
    values = [1.0, 2.0, 3.0, 4.0]
    mean, half = mean_ci(values)
    # s = sqrt(5/3), t(0.975, 3) = 3.182446.
    assert mean == 2.5
    assert half == pytest.approx(3.182446 * math.sqrt(5 / 3) / 2, rel=1e-6)
    mean, half90 = mean_ci(values, confidence=0.90)
    assert half90 == pytest.approx(2.353363 * math.sqrt(5 / 3) / 2, rel=1e-6)


def test_mean_ci_30_episodes() -> None:
    values = np.arange(30, dtype=float)  # s = sqrt(77.5)
    mean, half = mean_ci(values)
    assert mean == 14.5
    assert half == pytest.approx(2.045230 * math.sqrt(77.5) / math.sqrt(30), rel=1e-6)


def test_mean_ci_edge_cases() -> None:
    assert mean_ci([5.0, 5.0, 5.0]) == (5.0, 0.0)
    mean, half = mean_ci([3.0])
    assert mean == 3.0 and math.isnan(half)
    with pytest.raises(ValueError, match="at least one"):
        mean_ci([])
    with pytest.raises(ValueError, match="confidence"):
        mean_ci([1.0, 2.0], confidence=1.0)
    with pytest.raises(ValueError, match="finite"):
        mean_ci([1.0, float("nan")])
