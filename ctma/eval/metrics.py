"""Episode metrics: the game's success metric, food per agent, and confidence intervals.

:class:`EpisodeMetrics` counts the success metric a game declares (:class:`~ctma.sims.protocol.SuccessMetric`,
read by :func:`game_metric`): latched (each agent once per episode, a count "of N") or summed over the
episode's steps. The Crossing's is the paper's *agents crossed*; with the food eaten, the paper's two numbers
(docs/crossing.md, "How the original evaluated"):

* **Agents crossed** — per episode, the number of agents that ate at least one apple inside the crossed
  region. The original tested *padded* x > 50, i.e. map x >= 31 on food_d37: any pile-2 apple counts, no
  pile-1 apple does. It is about eating, not position: an agent that reaches pile 2 without eating does not
  count.
* **Apples per agent** — apples eaten in the episode summed over agents, divided by the number of agents.
  Apples are counted from ``events.ate`` (not from rewards), so river penalties never enter.

``success()`` is the game's metric; ``crossed()`` and ``crossed_agents()`` keep counting eating inside
``crossed_region`` whatever the game (for the Crossing the same numbers). A ``crossed_region`` left unset
(:data:`GAME_REGION`) means the game's own metric with its own default region; this module names no game: the
default game, where one is needed, comes from the registry (:func:`ctma.sims.games.default_game`).

:func:`mean_ci` gives a mean and the half-width of its t-distribution confidence interval without scipy.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from typing import Any, Final, Literal

import numpy as np

from ctma.sims.games import default_game
from ctma.sims.protocol import AteInside, SuccessMetric, Zone, success_metric, takes_region

PLACEHOLDER_REGION: Zone = ((0, 0), (1, 1))
"""What a ``crossed_region`` field holds by default when the default game counts its success inside no region
(or no plugin declares a default game): the map's first cell, a zone on every map, which no metric of such a game
reads."""


def default_region() -> Zone:
    """The region a config's ``crossed_region`` field holds when the config names none: the one the default
    game's success metric counts in (:func:`ctma.sims.games.default_game`; the Crossing's: the paper's, map
    x >= 31 of food_d37), so that the files and fingerprints of the configs holding one stay as they were.

    A field left unset still counts the game's own metric over its own region (:data:`GAME_REGION`); this is only
    the value such a config holds and dumps. With no default game, or one whose metric counts inside no region,
    :data:`PLACEHOLDER_REGION`.
    """
    try:
        game = default_game()
    except ValueError:  # no plugin declares a default game
        return PLACEHOLDER_REGION
    cached = _DEFAULT_REGIONS.get(type(game))
    if cached is None:  # the class decides where its defaults' metric counts: read once per class
        cached = _DEFAULT_REGIONS[type(game)] = own_region(game)
    return cached


_DEFAULT_REGIONS: dict[type, Zone] = {}


def own_region(game: Any) -> Zone:
    """The region ``game``'s own success metric counts in (the one it declares without a run's region; the
    Crossing's: the paper's), or :data:`PLACEHOLDER_REGION` for a metric counting inside no region.

    Raises:
        ValueError: For a game whose declared metric ctma cannot count (:func:`~ctma.sims.protocol.success_metric`).
    """
    region = metric_region(success_metric(game))
    return PLACEHOLDER_REGION if region is None else region


def __getattr__(name: str) -> Any:
    # The Crossing's region, deprecated here: the core names no game's region (default_region() gives the
    # default game's).
    if name == "PAPER_CROSSED_REGION":
        import warnings

        from ctma.games.crossing.config import PAPER_CROSSED_REGION

        warnings.warn(
            "ctma.eval.metrics.PAPER_CROSSED_REGION is deprecated: it is the Crossing's, "
            "ctma.games.crossing.config.PAPER_CROSSED_REGION (ctma.eval.metrics.default_region() gives the "
            "default game's)",
            DeprecationWarning,
            stacklevel=2,
        )
        return PAPER_CROSSED_REGION
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class RegionDefault(enum.Enum):
    """The type of :data:`GAME_REGION`."""

    GAME = "the game's own region"


GAME_REGION: Final = RegionDefault.GAME
"""A ``crossed_region`` left unset: the game's success metric with its own default (the Crossing's: agents
crossed in the paper's region, map x >= 31)."""

RegionChoice = Zone | None | Literal[RegionDefault.GAME]
"""What a ``crossed_region`` argument takes: a zone (the run's region, handed to a game whose metric counts
inside one), :data:`GAME_REGION` (the game's own), or ``None`` (no rich region: a game counting inside a region
counts nothing)."""


def in_region(xy: np.ndarray, region: Zone) -> np.ndarray:
    """Bool array of the cells (``(..., 2)`` map x, y) inside ``region`` ((x, y), (w, h))."""
    (rx, ry), (rw, rh) = region
    x, y = xy[..., 0], xy[..., 1]
    return (x >= rx) & (x < rx + rw) & (y >= ry) & (y < ry + rh)


def game_metric(game: Any, crossed_region: RegionChoice = GAME_REGION) -> SuccessMetric | None:
    """The success metric the episode metrics count for ``game``: the one it declares
    (:func:`ctma.sims.protocol.success_metric`), handed ``crossed_region`` when it counts inside a region (the
    Crossing's).

    Args:
        game: A game config, or its batched sim.
        crossed_region: The run's region; :data:`GAME_REGION` (the default): the game's own default.

    Returns:
        The metric; ``None`` when the game counts inside a region and ``crossed_region`` is ``None`` (no rich
        region: nobody can cross).
    """
    if crossed_region is GAME_REGION:
        return success_metric(game)
    if crossed_region is None and takes_region(game):
        return None
    return success_metric(game, region=crossed_region)


def metric_region(metric: SuccessMetric) -> Zone | None:
    """The region a metric counts eating in (:class:`~ctma.sims.protocol.AteInside` hits, the Crossing's), or
    ``None`` for a metric of another kind."""
    return metric.hits.region if isinstance(metric.hits, AteInside) else None


class EpisodeMetrics:
    """Accumulates one episode per env from each step's env rewards and events.

    Args:
        num_envs: E, the number of envs stepped together.
        num_agents: N, agents per env.
        crossed_region: Zone ((x, y), (w, h)) in map coordinates that :meth:`crossed` counts eating inside;
            default the region ``metric`` counts in (the Crossing's), else :func:`default_region`.
        metric: The game's success metric (:func:`game_metric`) that :meth:`success` counts; default the
            default game's (:func:`ctma.sims.games.default_game`, the Crossing's: agents crossed), over
            ``crossed_region`` when one is given.

    Example:
        >>> metrics = EpisodeMetrics(num_envs, num_agents, metric=game_metric(game))  # doctest: +SKIP
        >>> for _ in range(steps):                                    # doctest: +SKIP
        ...     step = env.step(actor(obs)); metrics.update(step.rewards, step.events)
        >>> metrics.success(), metrics.apples_per_agent()             # doctest: +SKIP
    """

    def __init__(
        self,
        num_envs: int,
        num_agents: int,
        crossed_region: Zone | None = None,
        metric: SuccessMetric | None = None,
    ) -> None:
        if num_envs < 1 or num_agents < 1:
            raise ValueError(f"num_envs and num_agents must be >= 1, got {num_envs} and {num_agents}")
        if crossed_region is not None:
            (x, y), (w, h) = crossed_region
            if w < 1 or h < 1:
                raise ValueError(f"crossed_region {crossed_region!r} must have width and height >= 1")
            crossed_region = ((int(x), int(y)), (int(w), int(h)))
        if metric is None:
            metric = success_metric(default_game(), region=crossed_region)
        if crossed_region is None:
            crossed_region = metric_region(metric) or default_region()
        self.num_envs = int(num_envs)
        self.num_agents = int(num_agents)
        self.crossed_region: Zone = crossed_region
        self.metric: SuccessMetric = metric
        """The success metric :meth:`success` counts."""
        # A latched count of eating inside this very region is the crossed count itself: counted once, not twice.
        self._success_is_crossed = bool(metric.latch) and metric_region(metric) == self.crossed_region
        self.reset()

    @property
    def success_name(self) -> str:
        """The success metric's key (``"crossed"``)."""
        return self.metric.name

    @property
    def success_label(self) -> str:
        """How reports print the success metric (``"agents crossed"``)."""
        return self.metric.label

    def reset(self) -> None:
        """Forget everything: start a new episode in every env."""
        shape = (self.num_envs, self.num_agents)
        self.steps = 0
        self._crossed = np.zeros(shape, dtype=bool)
        self._apples = np.zeros(shape, dtype=np.int64)
        self._env_reward = np.zeros(shape, dtype=np.float64)
        self._success: np.ndarray = np.zeros(shape, dtype=bool if self.metric.latch else np.int64)

    def update(self, rewards: np.ndarray, events: Any) -> None:
        """Add one step.

        Args:
            rewards: Env rewards (E, N) (or (N,) when num_envs is 1).
            events: The step's events; ``ate`` (E, N) and ``position`` (E, N, 2) in map coordinates, and
                what the success metric's ``hits`` reads.

        Raises:
            ValueError: If the shapes do not match (E, N), or the metric's hits are not bool or numbers.
        """
        shape = (self.num_envs, self.num_agents)
        rewards = self._shaped(np.asarray(rewards), shape, "rewards")
        ate = self._shaped(np.asarray(events.ate, dtype=bool), shape, "events.ate")
        position = self._shaped(np.asarray(events.position), (*shape, 2), "events.position")
        inside = in_region(position, self.crossed_region)
        crossed_now = ate & inside
        self._crossed |= crossed_now
        self._apples += ate
        self._env_reward += rewards
        self._count_success(crossed_now if self._success_is_crossed else self._hits(events))
        self.steps += 1

    def _hits(self, events: Any) -> np.ndarray:
        what = f"hits of success metric {self.metric.name!r}"
        hits = self._shaped(np.asarray(self.metric.hits(events)), (self.num_envs, self.num_agents), what)
        if hits.dtype.kind not in "biuf":
            raise ValueError(f"{what} must be bool or numbers, got dtype {hits.dtype}")
        return hits

    def _count_success(self, hits: np.ndarray) -> None:
        if self.metric.latch:
            self._success |= hits.astype(bool)
        elif hits.dtype.kind in "biu" and self._success.dtype.kind == "i":
            self._success += hits.astype(np.int64)
        else:  # a metric of real numbers: its sums are floats from the first such step on
            self._success = self._success + hits.astype(np.float64)

    def _shaped(self, array: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
        # A single env may hand in arrays without the env axis (the reference implementation does).
        if array.shape == shape:
            return array
        if self.num_envs == 1 and array.shape == shape[1:]:
            return array[None]
        raise ValueError(f"{what} has shape {array.shape}, expected {shape}")

    # Per-agent arrays (E, N).
    def crossed_agents(self) -> np.ndarray:
        """Bool (E, N): the agent ate at least one apple inside the crossed region."""
        return self._crossed.copy()

    def success_agents(self) -> np.ndarray:
        """(E, N): each agent's success metric, bool for a latched one (it held at some step), else its
        hits summed over the steps (int, or float for a metric of real numbers)."""
        return self._success.copy()

    def apples_eaten(self) -> np.ndarray:
        """Int (E, N): apples eaten by each agent."""
        return self._apples.copy()

    def env_rewards(self) -> np.ndarray:
        """Float (E, N): each agent's summed env reward (apples plus river penalties)."""
        return self._env_reward.copy()

    # Per-env numbers (E,).
    def crossed(self) -> np.ndarray:
        """Int (E,): agents crossed in each env's episode."""
        return self._crossed.sum(axis=-1)

    def success(self) -> np.ndarray:
        """(E,): the success metric of each env's episode: the agents it held for (int, of ``num_agents``) for
        a latched metric, else its hits summed over steps and agents. The Crossing's equals :meth:`crossed`."""
        return self._success.sum(axis=-1)

    def apples_per_agent(self) -> np.ndarray:
        """Float (E,): apples eaten in each env's episode, summed over agents, divided by num_agents."""
        return self._apples.sum(axis=-1) / self.num_agents

    def env_reward_per_agent(self) -> np.ndarray:
        """Float (E,): env reward summed over agents, divided by the number of agents."""
        return self._env_reward.sum(axis=-1) / self.num_agents


def plus_minus(mean: float | None, half: float | None, digits: int = 2) -> str:
    """``"mean ± half"`` for tables: just the mean when there is no interval (``None`` or ``nan``, e.g. one
    sample), ``"—"`` when there is no mean."""
    if mean is None:
        return "—"
    if half is None or math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def mean_ci(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """The mean and the half-width of its two-sided t confidence interval.

    half_width = t_{(1 + confidence) / 2, n - 1} * s / sqrt(n), with s the sample standard deviation (n - 1).

    Args:
        values: The samples (e.g. one value per episode).
        confidence: The interval's coverage, in (0, 1).

    Returns:
        (mean, half_width); half_width is ``nan`` for a single sample.

    Raises:
        ValueError: For no samples, non-finite samples or a confidence outside (0, 1).
    """
    data = np.asarray(values, dtype=np.float64).ravel()
    if data.size == 0:
        raise ValueError("mean_ci needs at least one value")
    if not np.all(np.isfinite(data)):
        raise ValueError("mean_ci values must be finite")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    mean = float(data.mean())
    n = data.size
    if n < 2:
        return mean, math.nan
    std = float(data.std(ddof=1))
    return mean, t_quantile((1.0 + confidence) / 2.0, n - 1) * std / math.sqrt(n)


def t_quantile(p: float, df: float) -> float:
    """The p-quantile of Student's t distribution with ``df`` degrees of freedom.

    Found by bisection on the upper tail, computed from the regularized incomplete beta function; accurate to
    about 1e-9 relative for any df > 0 and p in (0, 1).
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p}")
    if not df > 0:
        raise ValueError(f"df must be > 0, got {df}")
    if p == 0.5:
        return 0.0
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    # Bisect on the upper tail P(T > t) = 1 - p rather than on the CDF, to avoid cancellation in 1 - tail.
    q = 1.0 - p
    lo, hi = 0.0, 1.0
    while _t_upper_tail(hi, df) > q:  # the t tails are heavy (df = 1: t_0.9999 ~ 3183), so grow the bracket
        lo, hi = hi, hi * 2.0
        if hi > 1e300:
            return math.inf
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if _t_upper_tail(mid, df) > q:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-13 * hi:
            break
    return 0.5 * (lo + hi)


def t_cdf(t: float, df: float) -> float:
    """The CDF of Student's t distribution: for t >= 0, 1 - I_x(df/2, 1/2) / 2 with x = df / (df + t^2)."""
    tail = _t_upper_tail(abs(t), df)
    return 1.0 - tail if t >= 0 else tail


def _t_upper_tail(t: float, df: float) -> float:
    """P(T > t) for t >= 0."""
    t2 = t * t
    # x and 1 - x both computed directly, so neither loses digits to cancellation near t = 0 or t = inf.
    return 0.5 * _betainc(df / 2.0, 0.5, df / (df + t2), t2 / (df + t2))


def betainc_regularized(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b) for a, b > 0 and x in [0, 1].

    Uses the continued-fraction expansion evaluated with the modified Lentz method, on the side of x where it
    converges fast (x < (a + 1) / (a + b + 2)); the other side follows from I_x(a, b) = 1 - I_{1-x}(b, a).
    """
    return _betainc(a, b, x, 1.0 - x)


def _betainc(a: float, b: float, x: float, y: float) -> float:
    """I_x(a, b) given both x and y = 1 - x."""
    if x <= 0.0:
        return 0.0
    if y <= 0.0:
        return 1.0
    if x > (a + 1.0) / (a + b + 2.0):
        return 1.0 - _betainc(b, a, y, x)
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(y)
    return math.exp(log_front) * _beta_continued_fraction(a, b, x) / a


def _beta_continued_fraction(a: float, b: float, x: float) -> float:
    """1 / (1 + d1 / (1 + d2 / (1 + ...))) with the standard coefficients d_m of the incomplete beta."""
    tiny = 1e-300
    eps = 1e-15
    c = 1.0
    d = 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    result = d
    for m in range(1, 10_000):
        # Even step: d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m)).
        coef = m * (b - m) * x / ((a + 2 * m - 1.0) * (a + 2 * m))
        d = 1.0 + coef * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + coef / c
        c = c if abs(c) > tiny else tiny
        result *= d * c
        # Odd step: d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)).
        coef = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1.0))
        d = 1.0 + coef * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + coef / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        result *= delta
        if abs(delta - 1.0) < eps:
            break
    return result
