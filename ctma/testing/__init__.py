"""Conformance checks for plugin authors: test your game, roles and cultures the way ctma tests its own.

Each check drives the plugin with the calls the pipeline, the learners and evaluation make, and asks what the
documented protocols say (:mod:`ctma.sims.protocol`, :mod:`ctma.cultures.base`, :mod:`ctma.roles.base`) and
nothing more; it returns ``None`` when the plugin conforms and raises :class:`ConformanceError` (an
``AssertionError``, so pytest reports a failure) naming the plugin and what is wrong otherwise. The checks
need no pytest; call them from your own tests once the module that registers your plugin is imported. A
plugin of another game is checked on that game: pass its config as ``game=`` (and, for followers, leaders and
strategists, the scout that explores it as ``scout=``)::

    # tests/test_my_plugin.py
    import my_plugin  # registers the "my-game-vec-v0" sim and its config, "my-scout", "hungry", "my-leader"
    from ctma.testing import check_culture, check_role, check_sim

    GAME = my_plugin.MyGameConfig(map=...)

    def test_my_game():
        check_sim("my-game-vec-v0", game=GAME)

    def test_my_culture():
        check_culture("hungry", game=GAME)

    def test_my_roles():
        check_role("scout", "my-scout", game=GAME)
        check_role("leader", "my-leader", game=GAME, scout="my-scout")

Without ``game=`` the checks play the default game (the Crossing on food_d37; :data:`SMALL_GAME` for scouts).

:func:`crafted_payoffs` makes payoff tables whose best pair follows a known rule, to test a master policy's
fitting without playing an episode.

To check everything registered (ctma's built-ins included), parametrise over :func:`role_ids`,
``ctma.registry.ids("sim")`` and ``ctma.registry.ids("culture")``, as ctma's own test suite does.
"""

from __future__ import annotations

from typing import Any

from ctma.testing.base import ConformanceError
from ctma.testing.cultures import check_culture
from ctma.testing.games import default_game
from ctma.testing.roles import (
    FOOD_D37_PROBLEM,
    check_follower,
    check_leader,
    check_role,
    check_role_config,
    check_scout,
    check_strategist,
    role_ids,
    small_game,
)
from ctma.testing.sims import check_events, check_game_config, check_sim, check_vec_sim
from ctma.testing.strategist import crafted_payoffs


def __getattr__(name: str) -> Any:
    """``SMALL_GAME`` (built on first use, through the registry) and ``random_events`` (the Crossing's test
    helper, :func:`ctma.games.crossing.testing.random_events`; a deprecated path)."""
    if name == "SMALL_GAME":
        return small_game()
    if name == "random_events":
        from ctma.testing import cultures

        return cultures.random_events
    raise AttributeError(f"module 'ctma.testing' has no attribute {name!r}")


__all__ = [
    "FOOD_D37_PROBLEM",
    "SMALL_GAME",  # noqa: F822 (built on first use by __getattr__)
    "ConformanceError",
    "check_culture",
    "check_events",
    "check_follower",
    "check_game_config",
    "check_leader",
    "check_role",
    "check_role_config",
    "check_scout",
    "check_sim",
    "check_strategist",
    "check_vec_sim",
    "crafted_payoffs",
    "default_game",
    "role_ids",
    "small_game",
]
