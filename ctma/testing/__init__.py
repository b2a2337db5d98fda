"""Conformance checks for plugin authors: test your roles, sims and cultures the way ctma tests its own.

Each check builds the plugin by its registry id and drives it with the calls the pipeline, the learners and
evaluation make; it returns ``None`` when the plugin conforms and raises :class:`ConformanceError` (an
``AssertionError``, so pytest reports a failure) naming what is wrong otherwise. The checks need no pytest;
call them from your own tests once the module that registers your plugin is imported::

    # tests/test_my_plugin.py
    import my_plugin  # registers the "my-scout" scout, the "my-game-v0" sim and the "hungry" culture
    from ctma.testing import check_culture, check_role, check_sim

    def test_my_scout(tmp_path):
        check_role("scout", "my-scout")

    def test_my_game():
        check_sim("my-game-v0")

    def test_my_culture():
        check_culture("hungry")

:func:`crafted_payoffs` makes payoff tables whose best pair follows a known rule, to test a master policy's
fitting without playing an episode.

To check everything registered (ctma's built-ins included), parametrise over :func:`role_ids`,
``ctma.registry.ids("sim")`` and ``ctma.registry.ids("culture")``, as ctma's own test suite does.
"""

from __future__ import annotations

from ctma.testing.base import ConformanceError
from ctma.testing.cultures import check_culture, random_events
from ctma.testing.roles import (
    FOOD_D37_PROBLEM,
    SMALL_GAME,
    check_follower,
    check_leader,
    check_role,
    check_role_config,
    check_scout,
    check_strategist,
    role_ids,
)
from ctma.testing.sims import check_sim
from ctma.testing.strategist import crafted_payoffs

__all__ = [
    "FOOD_D37_PROBLEM",
    "SMALL_GAME",
    "ConformanceError",
    "check_culture",
    "check_follower",
    "check_leader",
    "check_role",
    "check_role_config",
    "check_scout",
    "check_sim",
    "check_strategist",
    "crafted_payoffs",
    "random_events",
    "role_ids",
]
