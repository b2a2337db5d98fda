"""The default game is the one a plugin declares (ctma.sims.protocol.set_default_game): the core names none.

A config that names no ``sim`` plays the declared default (the Crossing, whose plugin declares it); with none
declared it is refused in one line naming the registered games and how to pick one; two plugins claiming the
default are refused in one line naming both. ``ctma.sims.protocol.DEFAULT_SIM`` stays importable (deprecated).
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path
from typing import ClassVar

import pytest
from pydantic import Field
from support.registry_tables import copy_registry_tables
from support.tiny_game import TinyGame

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.eval.metrics import PLACEHOLDER_REGION, default_region
from ctma.eval.protocol import EvalProtocolConfig, game_config
from ctma.games.crossing.config import PAPER_CROSSED_REGION, CrossingConfig
from ctma.pipeline.config import PipelineConfig
from ctma.sims.games import AnyGameConfig, default_game
from ctma.sims.protocol import (
    DEFAULT_GAME_NAMESPACE,
    SuccessMetric,
    ate_inside,
    default_sim_id,
    register_game_config,
    set_default_game,
)
from ctma.training.config import TrainConfig

ROOT = Path(__file__).resolve().parents[2]
TINY = "test-tiny-vec-v0"
FAR_SIDE = ((3, 0), (3, 4))


class TinyConfig(TinyGame):
    """A 6x4 game of two agents; its success is eating on the far side (map x >= 3)."""

    vec_sim_id: ClassVar[str] = TINY

    num_agents: int = Field(2, ge=1, le=6)

    def success_metric(self) -> SuccessMetric:
        return ate_inside(FAR_SIDE, "reached", "agents on the far side")


class PlainTinyConfig(TinyConfig):
    """The same game counting food eaten anywhere: a metric inside no region."""

    vec_sim_id: ClassVar[str] = "test-plain-tiny-vec-v0"

    def success_metric(self) -> SuccessMetric:
        return SuccessMetric("ate", "food eaten", False, lambda events: events.ate)


class Holder(StrictModel):
    game: AnyGameConfig = Field(default_factory=default_game)


@pytest.fixture
def isolated(monkeypatch: pytest.MonkeyPatch) -> None:
    """The registry's games and the default's claim as they are, restored after the test."""
    copy_registry_tables(monkeypatch, ("sim", "game", DEFAULT_GAME_NAMESPACE))


@pytest.fixture
def no_default(isolated: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """No plugin declares a default game (the Crossing's claim withdrawn)."""
    monkeypatch.setitem(registry._REGISTRY, DEFAULT_GAME_NAMESPACE, {})


def test_the_crossings_plugin_declares_the_default_game() -> None:
    assert default_sim_id() == CrossingConfig.vec_sim_id
    claim = registry.spec(DEFAULT_GAME_NAMESPACE, "default")
    assert claim.description == "ctma.games.crossing.plugin"  # the plugin that declared it, named in errors
    assert registry.make(DEFAULT_GAME_NAMESPACE, "default") is CrossingConfig
    assert type(default_game()) is CrossingConfig and type(build(Holder, {"game": {}}).game) is CrossingConfig


def test_default_sim_is_still_importable_with_a_deprecation() -> None:
    with pytest.warns(DeprecationWarning, match="DEFAULT_SIM is deprecated.*default_sim_id"):
        from ctma.sims.protocol import DEFAULT_SIM
    assert DEFAULT_SIM == default_sim_id()
    import ctma.sims.protocol as protocol

    with pytest.raises(AttributeError, match="has no attribute 'NO_SUCH_NAME'"):
        protocol.NO_SUCH_NAME  # noqa: B018


def test_crossing_configs_validate_and_dump_as_before() -> None:
    """A config naming no game is the Crossing's, dumped without a ``sim`` key; its crossed region is the paper's,
    left unset (so it counts the game's own metric), and dumped as it always was."""
    for config in (PipelineConfig(), TrainConfig(), EvalProtocolConfig()):
        assert config.crossed_region == PAPER_CROSSED_REGION == ((31, 0), (29, 20))
        assert "crossed_region" not in config.model_fields_set
        assert config.model_dump(mode="json")["crossed_region"] == [[31, 0], [29, 20]]
    dumped = PipelineConfig().model_dump(mode="json")["game"]
    assert "sim" not in dumped and dumped == CrossingConfig().model_dump(mode="json")
    named = build(Holder, {"game": {"sim": CrossingConfig.vec_sim_id, "num_agents": 4}})
    assert named.model_dump()["game"] == build(Holder, {"game": {"num_agents": 4}}).model_dump()["game"]
    assert "sim" not in named.model_dump()["game"]


def test_without_a_declared_default_a_config_naming_no_game_is_one_line_naming_the_games(no_default: None) -> None:
    expected = (
        r"no plugin declares a default game \(registered games: .*'crossing-vec-v0'.*\): name the game with "
        r"`sim: ID` in the config, or declare one the default in its plugin with "
        r"ctma.sims.protocol.set_default_game\(ID\)"
    )
    with pytest.raises(ValueError, match=expected) as error:
        default_sim_id()
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match=expected):
        default_game()
    with pytest.raises(ConfigError, match="game: " + expected):  # at the field, as every config error
        build(Holder, {"game": {"num_agents": 4}})
    with pytest.raises(ConfigError, match="env_config: " + expected):
        game_config({"num_agents": 4})
    # A config that names its game still reads, and dumps its sim key: no game is the one left unnamed.
    named = build(Holder, {"game": {"sim": CrossingConfig.vec_sim_id, "num_agents": 4}})
    assert type(named.game) is CrossingConfig and named.model_dump()["game"]["sim"] == CrossingConfig.vec_sim_id
    assert default_region() == PLACEHOLDER_REGION  # the configs holding a region still build


def test_a_plugin_declares_its_own_game_the_default(no_default: None) -> None:
    register_game_config(TinyConfig, description="a test's game", default=True)
    assert default_sim_id() == TINY and type(default_game()) is TinyConfig
    held = build(Holder, {"game": {"num_agents": 3}})
    assert type(held.game) is TinyConfig and held.game.num_agents == 3
    assert "sim" not in held.model_dump()["game"]  # the default game's dump names no sim
    crossing = build(Holder, {"game": {"sim": CrossingConfig.vec_sim_id}})
    assert crossing.model_dump()["game"]["sim"] == CrossingConfig.vec_sim_id  # now the Crossing must be named
    # The region a config holds by default is the declared game's own, not the Crossing's.
    assert default_region() == FAR_SIDE
    assert EvalProtocolConfig().crossed_region == FAR_SIDE and TrainConfig(env=TinyConfig()).crossed_region == FAR_SIDE


def test_a_config_on_another_game_holds_that_games_region_and_reads_back_counting_it(isolated: None) -> None:
    """The Crossing stays the default; a pipeline or training config on another game that names no region holds
    the region that game's metric counts in (not the paper's, off its 6x4 map), and its dump reads back the same."""
    register_game_config(TinyConfig, description="a test's game")
    register_game_config(PlainTinyConfig, description="a test's game")
    pipeline = build(PipelineConfig, {"game": {"sim": TINY}})
    assert pipeline.crossed_region == FAR_SIDE and "crossed_region" not in pipeline.model_fields_set
    again = build(PipelineConfig, pipeline.model_dump(mode="json"))
    assert again.crossed_region == FAR_SIDE and again.model_dump() == pipeline.model_dump()
    training = build(TrainConfig, {"env": {"sim": TINY}, "episodes": 4})
    assert training.crossed_region == FAR_SIDE
    assert build(TrainConfig, training.model_dump(mode="json")).model_dump() == training.model_dump()
    plain = build(TrainConfig, {"env": {"sim": PlainTinyConfig.vec_sim_id}})
    assert plain.crossed_region == PLACEHOLDER_REGION  # a metric in no region: a cell on every map, unread
    assert build(TrainConfig, plain.model_dump(mode="json")).crossed_region == PLACEHOLDER_REGION
    named = build(PipelineConfig, {"game": {"sim": TINY}, "crossed_region": [[0, 0], [2, 2]]})
    assert named.crossed_region == ((0, 0), (2, 2)) and "crossed_region" in named.model_fields_set
    with pytest.raises(ConfigError, match=r"crossed_region \(\(31, 0\), \(29, 20\)\) is outside the 6x4 map"):
        build(PipelineConfig, {"game": {"sim": TINY}, "crossed_region": [[31, 0], [29, 20]]})


def test_a_default_game_counting_in_no_region_gives_the_placeholder(no_default: None) -> None:
    register_game_config(PlainTinyConfig, description="a test's game")
    set_default_game(PlainTinyConfig.vec_sim_id)
    assert default_sim_id() == PlainTinyConfig.vec_sim_id
    assert default_region() == PLACEHOLDER_REGION == EvalProtocolConfig().crossed_region


def test_declaring_the_same_default_again_is_harmless_a_second_game_is_one_line_naming_both(isolated: None) -> None:
    set_default_game(CrossingConfig.vec_sim_id)  # the Crossing again (a plugin imported twice)
    assert default_sim_id() == CrossingConfig.vec_sim_id
    with pytest.raises(ValueError) as error:
        register_game_config(TinyConfig, description="a test's game", default=True)
    message = str(error.value)
    assert "\n" not in message
    assert message == (
        "two plugins declare the default game: 'crossing-vec-v0' (ctma.games.crossing.plugin) and "
        f"'{TINY}' ({__name__}); keep one set_default_game (or register_game_config(..., default=True)), and "
        "name the other game with `sim: ID` in its configs"
    )
    assert TINY not in registry.ids("game") and default_sim_id() == CrossingConfig.vec_sim_id  # nothing changed
    with pytest.raises(ValueError, match=rf"'crossing-vec-v0' \(ctma.games.crossing.plugin\) and '{TINY}' "):
        set_default_game(TINY)


def test_a_plugin_claiming_the_default_beside_the_crossing_is_refused_by_the_cli(tmp_path: Path) -> None:
    plugin = tmp_path / "my_default.py"
    plugin.write_text("from ctma.sims.protocol import set_default_game\n\nset_default_game('my-game-vec-v0')\n")
    out = tmp_path / "run"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ctma.cli",
            "--plugin",
            str(plugin),
            "run",
            str(ROOT / "examples" / "second_game.yaml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"ctma run: error: plugin {str(plugin)!r}: two plugins declare the default game: ")
    assert "'crossing-vec-v0' (ctma.games.crossing.plugin) and 'my-game-vec-v0'" in lines[0]
    assert "keep one set_default_game" in lines[0]
    assert not out.exists()


def test_the_deprecation_points_at_the_callers_line() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        import ctma.sims.protocol as protocol

        _ = protocol.DEFAULT_SIM
    assert [w.filename for w in caught if issubclass(w.category, DeprecationWarning)] == [__file__]
