"""The success metric and its region are the game's: the core's old names of the Crossing's (PAPER_CROSSED_REGION,
CROSSED_INFO) are deprecated re-exports of the Crossing's own, and the learning curves name the runs' own metric."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, ClassVar

import matplotlib.axes
import pytest
from support.registry_tables import copy_registry_tables
from support.tiny_game import TinyGame

from ctma.config import dump_yaml
from ctma.eval.metrics import EpisodeMetrics, default_region, metric_region
from ctma.eval.protocol import SuccessInfo, default_success
from ctma.games.crossing.config import CROSSED, CROSSED_LABEL, PAPER_CROSSED_REGION, CrossingConfig
from ctma.report import curve_success, plot_learning_curves
from ctma.sims.protocol import SuccessMetric, register_game_config
from ctma.training.config import TrainConfig


class CatchConfig(TinyGame):
    """A 6x4 game of two agents whose success is evaders caught, summed over the episode."""

    vec_sim_id: ClassVar[str] = "test-catch-vec-v0"

    def success_metric(self) -> SuccessMetric:
        return SuccessMetric("caught", "evaders caught", False, lambda events: events.ate)


@pytest.mark.parametrize(
    ("module", "name"),
    [("ctma.eval.metrics", "PAPER_CROSSED_REGION"), ("ctma.eval", "PAPER_CROSSED_REGION")],
)
def test_the_papers_region_is_a_deprecated_name_of_the_crossings(module: str, name: str) -> None:
    import importlib

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        region = getattr(importlib.import_module(module), name)
    assert region == PAPER_CROSSED_REGION == ((31, 0), (29, 20))
    deprecations = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert len(deprecations) == 1 and deprecations[0].filename == __file__  # the caller's line, once
    assert "ctma.games.crossing.config.PAPER_CROSSED_REGION" in str(deprecations[0].message)


def test_crossed_info_is_a_deprecated_record_of_the_crossings_metric() -> None:
    with pytest.warns(DeprecationWarning, match="CROSSED_INFO is deprecated.*default_success"):
        from ctma.eval.protocol import CROSSED_INFO
    crossing = CrossingConfig().success_metric()
    assert CROSSED_INFO == SuccessInfo.of(crossing) == default_success()
    assert (CROSSED_INFO.name, CROSSED_INFO.label, CROSSED_INFO.latch) == (CROSSED, CROSSED_LABEL, True)


def test_the_default_region_is_the_default_games_metric_region() -> None:
    assert default_region() == metric_region(CrossingConfig().success_metric()) == PAPER_CROSSED_REGION
    # A metric counting in no region: crossed() still counts in the default game's region, as before.
    plain = SuccessMetric("ate", "food eaten", False, lambda events: events.ate)
    assert EpisodeMetrics(2, 3, metric=plain).crossed_region == PAPER_CROSSED_REGION


@pytest.fixture
def catch_game(monkeypatch: pytest.MonkeyPatch) -> type[CatchConfig]:
    copy_registry_tables(monkeypatch, ("sim", "game"))
    register_game_config(CatchConfig, description="a test's game")
    return CatchConfig


def _run(root: Path, config: TrainConfig) -> Path:
    """A training run directory as the plots read it: its config and a few rows of metrics."""
    root.mkdir()
    (root / "config.yaml").write_text(dump_yaml(config))
    rows = ["run,episode,crossed_ema,apples_per_agent"] + [f"0,{e},{e / 10},{e / 5}" for e in range(1, 6)]
    (root / "metrics.csv").write_text("\n".join(rows) + "\n")
    return root


def _titles(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """The keyword arguments of every ``Axes.set`` call (the plots' titles and labels)."""
    calls: list[dict[str, Any]] = []
    real = matplotlib.axes.Axes.set

    def spy(self: matplotlib.axes.Axes, **kwargs: Any) -> Any:
        calls.append(kwargs)
        return real(self, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "set", spy)
    return calls


def test_the_learning_curves_name_the_crossings_metric_as_before(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _titles(monkeypatch)
    run = _run(tmp_path / "crossing", TrainConfig(episodes=5))
    assert curve_success({"baseline": run}) == default_success()
    out = plot_learning_curves({"baseline": run}, tmp_path / "curves.png")
    assert out.read_bytes().startswith(b"\x89PNG")
    assert calls[0] == {"title": "Agents crossed (EMA 0.99)", "xlabel": "episode", "ylabel": "agents"}


def test_the_learning_curves_name_another_games_own_metric(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, catch_game: type[CatchConfig]
) -> None:
    calls = _titles(monkeypatch)
    run = _run(tmp_path / "catch", TrainConfig(env=catch_game(), episodes=5))
    assert curve_success({"follower": run, "missing": tmp_path / "nothing"}) == SuccessInfo(
        name="caught", label="evaders caught", latch=False
    )
    plot_learning_curves({"follower": run}, tmp_path / "curves.png")
    assert calls[0] == {"title": "Evaders caught (EMA 0.99)", "xlabel": "episode", "ylabel": "count"}
    # A caller that knows the metric names it; without a readable run the default game's is named.
    plot_learning_curves({"x": tmp_path / "nothing"}, tmp_path / "b.png", success=SuccessInfo(name="tag", label="tags"))
    assert calls[2]["title"] == "Tags (EMA 0.99)"
    assert curve_success({"x": tmp_path / "nothing"}) == default_success()
