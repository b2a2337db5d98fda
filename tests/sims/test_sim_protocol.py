"""The sim protocol (ctma.sims.protocol), game configs inside other configs (ctma.sims.games) and the
registry's lazily imported plugin modules."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from pydantic import Field

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.sims.games import AnyGameConfig
from ctma.sims.protocol import GameConfig, VecSim, make_vec_sim, row_of_zone, zone_of_row


class Holder(StrictModel):
    game: AnyGameConfig = Field(default_factory=CrossingConfig)


class PlainHolder(StrictModel):
    game: CrossingConfig = Field(default_factory=CrossingConfig)


def test_the_crossing_is_a_game_of_the_protocol() -> None:
    config = CrossingConfig(num_agents=3, episode_length=7)
    assert isinstance(config, GameConfig) and config.vec_sim_id == "crossing-vec-v0"
    sim = make_vec_sim(config, 2)
    assert type(sim) is CrossingVecEnv and isinstance(sim, VecSim)
    assert sim.num_envs == 2 and sim.config == config
    with pytest.raises(TypeError, match="names no batched sim"):
        make_vec_sim({"map": "food_d37"}, 1)  # type: ignore[arg-type]


def test_zone_rows() -> None:
    assert zone_of_row(np.array([3, 4, 5, 5])) == ((3, 4), (5, 5))
    assert zone_of_row(np.zeros(4)) is None
    assert row_of_zone(((3, 4), (5, 2))).tolist() == [3, 4, 5, 2] and row_of_zone(None).tolist() == [0] * 4


def test_a_crossing_field_validates_and_dumps_as_before() -> None:
    data = {"game": {"map": "food_d37", "num_agents": 4, "rules": "clean"}}
    held, plain = build(Holder, data), build(PlainHolder, data)
    assert type(held.game) is CrossingConfig and held.game == plain.game
    for mode in ("python", "json"):
        assert held.model_dump(mode=mode) == plain.model_dump(mode=mode)
    assert held.model_dump(exclude_defaults=True) == plain.model_dump(exclude_defaults=True)
    assert build(Holder, {"game": {"sim": "crossing-vec-v0", "num_agents": 4}}).game.num_agents == 4
    with pytest.raises(ConfigError, match="game.mapp: unknown field; allowed fields: .*view_width"):
        build(Holder, {"game": {"mapp": "x"}})
    with pytest.raises(ConfigError, match="game: unknown game id 'chess'; registered game ids: .*crossing-vec-v0"):
        build(Holder, {"game": {"sim": "chess"}})


def test_plugin_modules_are_imported_on_the_first_lookup(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "ctma_test_plugin.py").write_text(
        "from ctma import registry\nregistry.register('sim', 'test-plugin-v0', dict, description='a test')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry._REGISTRY, "sim", dict(registry._REGISTRY.get("sim", {})))
    monkeypatch.setattr(registry, "_PLUGIN_MODULES", list(registry._PLUGIN_MODULES))
    registry.add_plugin_modules("ctma_test_plugin")
    assert "ctma_test_plugin" not in sys.modules  # declared, not imported
    try:
        assert "test-plugin-v0" in registry.ids("sim")
        assert registry.make("sim", "test-plugin-v0", a=1) == {"a": 1}
    finally:
        sys.modules.pop("ctma_test_plugin", None)
        registry._LOADED.discard("ctma_test_plugin")
