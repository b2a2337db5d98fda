"""Conformance of every registered role, through the checks ctma ships for plugin authors (ctma.testing).

Each test is parametrised over ``ctma.registry.ids(kind)`` for the role kinds scout, follower, leader and
strategist, so a role registered (``@register_role``) by a module imported before collection is checked
without a new test; what each check asks of a role is in :mod:`ctma.testing.roles`.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma import registry
from ctma.config import ConfigError
from ctma.roles.base import Leader, register_role
from ctma.roles.leaders import TrajectoryLeader
from ctma.testing import (
    SMALL_GAME,
    ConformanceError,
    check_follower,
    check_leader,
    check_role,
    check_role_config,
    check_scout,
    check_strategist,
    role_ids,
)

ASSEMBLED = {("follower", "split"), ("follower", "handoff"), ("follower", "composed")}
"""Roles built from other trained roles (a composed, split or handoff team needs trained teams' run directories):
they have no defaults to build from and do not train, so tests/roles/test_split.py, tests/roles/test_handoff.py and
tests/roles/test_composed_follower.py run these checks with trained teams."""


@pytest.mark.parametrize(("kind", "role_id"), [r for r in role_ids() if r not in ASSEMBLED])
def test_every_role_builds_and_has_a_strict_config(kind: str, role_id: str) -> None:
    check_role_config(kind, role_id)


@pytest.mark.parametrize("scout_id", registry.ids("scout"))
def test_every_scout_builds_sims_that_run(scout_id: str) -> None:
    check_scout(scout_id)


@pytest.mark.parametrize("follower_id", [f for f in registry.ids("follower") if ("follower", f) not in ASSEMBLED])
def test_every_follower_trains_a_tiny_episode_and_acts(follower_id: str, tmp_path: Path) -> None:
    check_follower(follower_id, workdir=tmp_path)


@pytest.mark.parametrize("leader_id", registry.ids("leader"))
def test_every_leader_gives_zones_inside_the_map(leader_id: str) -> None:
    check_leader(leader_id)


@pytest.mark.parametrize("strategist_id", registry.ids("strategist"))
def test_every_strategist_perceives_and_chooses_a_candidate(strategist_id: str) -> None:
    check_strategist(strategist_id)


# ------------------------------------------------------------------------------------------ the checks fail


@pytest.fixture
def off_map_leader():
    """A leader that sends its zone off the map at frame 5: a bug the leader check must catch."""

    @register_role("leader", "test-off-map")
    class OffMap(TrajectoryLeader):
        """Follows a paper trajectory, then jumps off the map."""

        def plan_zones(self, frame, events):
            rows = super().plan_zones(frame, events)
            if frame >= 5:
                rows = rows.copy()
                rows[:, :] = (58, 18, 5, 5)
            return rows

    yield "test-off-map"
    registry._REGISTRY["leader"].pop("test-off-map", None)


def test_the_leader_check_catches_a_zone_off_the_map(off_map_leader: str) -> None:
    with pytest.raises(ConformanceError, match=r"leader 'test-off-map' at frame 5: zone .* is outside the 60x20"):
        check_leader(off_map_leader)


@pytest.fixture
def loose_config_leader():
    """A leader whose config accepts anything (not a StrictModel): the config check must catch it."""
    from pydantic import BaseModel, ConfigDict

    class Loose(BaseModel):
        model_config = ConfigDict(extra="allow")

    @register_role("leader", "test-loose")
    class LooseLeader(Leader):
        """Never shows a zone; its config takes any key."""

        Config = Loose

        def plan_zones(self, frame, events):
            import numpy as np

            return np.zeros((self.num_envs, 4), dtype=np.int64)

    yield "test-loose"
    registry._REGISTRY["leader"].pop("test-loose", None)


def test_the_config_check_catches_a_loose_config(loose_config_leader: str) -> None:
    with pytest.raises(ConformanceError, match="leader 'test-loose'"):
        check_role("leader", loose_config_leader)


def test_check_role_names_an_unknown_kind() -> None:
    with pytest.raises(ValueError, match="unknown role kind 'scuot'; allowed: scout, follower, leader, strategist"):
        check_role("scuot", "drone")


def test_check_role_takes_a_game_for_scouts_only() -> None:
    with pytest.raises(ValueError, match="game= is for scouts .*not for a leader"):
        check_role("leader", "none", game=SMALL_GAME)


def test_a_scout_of_another_game_passes_the_scout_check_on_its_own_game(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util
    import sys

    registry.namespaces()
    for namespace in ("sim", "game", "culture", "scout", "follower", "leader", "strategist"):
        monkeypatch.setitem(registry._REGISTRY, namespace, dict(registry._REGISTRY.get(namespace, {})))
    path = Path(__file__).resolve().parents[2] / "examples" / "second_game.py"
    spec = importlib.util.spec_from_file_location("second_game", path)
    assert spec is not None and spec.loader is not None
    gathering = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "second_game", gathering)  # its dataclasses look their module up
    spec.loader.exec_module(gathering)
    game = gathering.load_pipeline_config().game
    check_role("scout", "walker", game=game)  # explores the Gathering and builds Gathering sims that run
    with pytest.raises(ConfigError, match="the walker scout's game takes a GatheringConfig, got CrossingConfig"):
        check_role("scout", "walker")  # the default game is a Crossing, which it does not explore
