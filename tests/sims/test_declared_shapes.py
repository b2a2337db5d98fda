"""A game's declarations are checked when its plugin registers it (ctma.sims.protocol.register_game_config), not
at its first use: shapes, agents, teams, spawns and success metric that contradict each other, or the sim's, are
refused in one line naming the class, its module (the plugin), the problem and the fix, and nothing is
registered; through ``ctma --plugin F`` and through an entry point the line names the plugin too."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from support.registry_tables import copy_registry_tables
from support.tiny_game import TinyGame

from ctma import registry
from ctma.config import StrictModel
from ctma.games.crossing.config import CrossingConfig
from ctma.sims.protocol import SuccessMetric, ate_inside, check_declared_game, register_game_config

ROOT = Path(__file__).resolve().parents[2]
MODULE = f"(module {__name__})"


class TinyConfig(TinyGame):
    """A consistent 6x4 game of two agents in one team."""

    vec_sim_id: ClassVar[str] = "test-tiny-shapes-vec-v0"

    def success_metric(self) -> SuccessMetric:
        return ate_inside(((3, 0), (3, 4)), "reached", "agents on the far side")


@pytest.fixture(autouse=True)
def _isolated(monkeypatch: pytest.MonkeyPatch) -> None:
    copy_registry_tables(monkeypatch, ("sim", "game"))


def _variant(name: str, **members: Any) -> type:
    """A TinyConfig of its own sim id whose class members ``members`` replace."""
    return type(name, (TinyConfig,), {"vec_sim_id": f"test-{name.lower()}-vec-v0", "__module__": __name__, **members})


class TinySim:
    """A sim class that declares its own shapes (the learner reads a sim's attributes before its config's)."""

    num_actions = 4
    view_width = 3

    def __init__(self, num_envs: int, config: Any) -> None:
        self.num_envs, self.config = num_envs, config


BAD_GAMES: dict[str, tuple[dict[str, Any], str]] = {
    "OneAction": ({"num_actions": 1}, r"declares num_actions = 1: declare an integer >= 2 \(actions per agent"),
    "NoLayers": ({"observation_layers": 0}, "declares observation_layers = 0: declare an integer >= 1"),
    "HalfView": ({"view_depth": 2.5}, r"declares view_depth = 2\.5: declare an integer >= 1"),
    "Teamless": (
        {"team_of": property(lambda self: [0])},
        "gives team_of for 1 agents and declares num_agents = 2: team_of needs one team per agent",
    ),
    "TeamTwo": (
        {"team_of": property(lambda self: [0, 1])},
        r"gives team_of \[0, 1\] with num_teams = 1: each agent's team must be in 0..0",
    ),
    "OneSpawn": (
        {"spawns": property(lambda self: [(0, 0)])},
        "gives 1 spawn cells for num_agents = 2: spawns needs one cell per agent",
    ),
    "OffMap": (
        {"spawns": property(lambda self: [(0, 0), (6, 1)])},
        r"gives spawn cells \[\(6, 1\)\] off its 6x4 map: every spawn must lie on the map",
    ),
    "BadMetric": (
        {"success_metric": lambda self: SuccessMetric("two words", "x", True, lambda events: events.ate)},
        r"declares a success metric ctma cannot count: .*returned name 'two words', not an identifier",
    ),
    "RaisingMetric": (
        {"success_metric": lambda self: 1 / 0},
        r"declares a success_metric\(\) that raises ZeroDivisionError: division by zero",
    ),
}


@pytest.mark.parametrize("name", sorted(BAD_GAMES))
def test_a_game_declaring_what_contradicts_itself_is_refused_as_it_registers(name: str) -> None:
    members, problem = BAD_GAMES[name]
    config_class = _variant(name, **members)
    with pytest.raises(ValueError, match=rf"^game config {name} \(module {__name__}\) {problem}") as error:
        register_game_config(config_class, description="a bad game")
    assert "\n" not in str(error.value)
    assert config_class.vec_sim_id not in registry.ids("game")  # nothing registered


def test_a_sim_class_declaring_other_shapes_than_its_config_is_refused() -> None:
    registry.register("sim", "test-tinysim-vec-v0", TinySim, description="a test's sim")
    consistent = _variant("TinySim", num_actions=4)
    register_game_config(consistent, description="a test's game")  # num_actions 4 and view_width 3 agree
    assert registry.make("game", consistent.vec_sim_id) == consistent()
    other = _variant("TinySim", num_actions=5)
    with pytest.raises(ValueError) as error:
        register_game_config(other, description="a test's game", override=True)
    assert str(error.value) == (
        f"game config TinySim {MODULE} declares num_actions = 5 and its sim 'test-tinysim-vec-v0' (TinySim) "
        "declares num_actions = 4: declare it once, on the config (the learner reads the sim's, the roles the "
        "config's)"
    )
    assert registry.spec("game", consistent.vec_sim_id).entry_point is consistent  # the first one stays


def test_a_class_with_required_fields_is_checked_on_what_the_class_declares() -> None:
    class NeedsMap(StrictModel):
        vec_sim_id: ClassVar[str] = "test-needs-map-vec-v0"
        num_actions: ClassVar[int] = 5
        map: str  # no default: built by its user, checked by ctma.testing.check_sim then

    register_game_config(NeedsMap, description="a test's game")
    assert NeedsMap.vec_sim_id in registry.ids("game")

    class NeedsMapOneAction(NeedsMap):
        vec_sim_id: ClassVar[str] = "test-needs-map-one-action-vec-v0"
        num_actions: ClassVar[int] = 1

    with pytest.raises(ValueError, match=r"NeedsMapOneAction .* declares num_actions = 1: declare an integer >= 2"):
        register_game_config(NeedsMapOneAction)


def test_what_a_game_does_not_declare_is_not_asked_for_here() -> None:
    class MapOnly(StrictModel):  # a game read by a map scout only: no shapes, no teams
        vec_sim_id: ClassVar[str] = "test-map-only-vec-v0"
        episode_length: int = 10

    check_declared_game(MapOnly)
    check_declared_game(CrossingConfig)  # the Crossing's declarations hold
    check_declared_game(TinyConfig)


def test_a_plugin_declaring_inconsistent_shapes_is_refused_by_the_cli_and_nothing_is_written(tmp_path: Path) -> None:
    plugin = tmp_path / "bad_game.py"
    plugin.write_text(
        "from typing import ClassVar\n\n"
        "from ctma.games.crossing.config import CrossingConfig\n"
        "from ctma.sims.protocol import register_game_config\n\n\n"
        "class Lopsided(CrossingConfig):\n"
        "    vec_sim_id: ClassVar[str] = 'lopsided-vec-v0'\n\n"
        "    @property\n"
        "    def team_of(self):\n"
        "        return [0] * (self.num_agents - 1)\n\n\n"
        "register_game_config(Lopsided, description='the Crossing, one team short')\n"
    )
    out = tmp_path / "run"
    config = ROOT / "examples" / "second_game.yaml"
    result = subprocess.run(
        [sys.executable, "-m", "ctma.cli", "--plugin", str(plugin), "run", str(config), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0] == (
        f"ctma run: error: plugin {str(plugin)!r}: game config Lopsided (module ctma_plugin_bad_game) gives team_of "
        "for 9 agents and declares num_agents = 10: team_of needs one team per agent"
    )
    assert not out.exists()


def test_an_entry_point_declaring_inconsistent_shapes_is_refused_naming_its_module(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "ctma_test_bad_entry.py").write_text(
        "from typing import ClassVar\n\n"
        "from ctma.games.crossing.config import CrossingConfig\n"
        "from ctma.sims.protocol import register_game_config\n\n\n"
        "class Mute(CrossingConfig):\n"
        "    vec_sim_id: ClassVar[str] = 'mute-vec-v0'\n"
        "    num_actions: ClassVar[int] = 1\n\n\n"
        "register_game_config(Mute, description='the Crossing without a choice')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_PLUGIN_MODULES", list(registry._PLUGIN_MODULES))
    registry.add_plugin_modules("ctma_test_bad_entry")  # as an installed entry point is loaded: on a lookup
    try:
        with pytest.raises(ValueError) as error:
            registry.ids("game")
        assert str(error.value) == (
            "game config Mute (module ctma_test_bad_entry) declares num_actions = 1: declare an integer >= 2 "
            "(actions per agent: a policy needs a choice)"
        )
        assert "mute-vec-v0" not in registry.ids("game")
    finally:
        sys.modules.pop("ctma_test_bad_entry", None)
        registry._LOADED.discard("ctma_test_bad_entry")


def test_views_below_the_papers_network_are_the_learners_to_refuse_not_the_registration() -> None:
    # The protocol allows any view from 1x1 (a scripted-only game); the learner names the smallest it takes.
    small = _variant("SmallView", view_width=1, view_depth=1)
    register_game_config(small, description="a test's game")
    game = registry.make("game", small.vec_sim_id)
    assert (game.view_width, game.view_depth) == (1, 1) and np.array_equal(game.grid.apples, np.ones((6, 4), bool))
