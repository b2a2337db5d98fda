"""A plugin's own tests: ctma's conformance checks on the game, culture and roles of second_game.py.

Gathering is not a Crossing map, so every check is given the game (and, for the roles that work on what a
scout perceived, the scout that explores it). Run them as a plugin author would, with pytest:
``python -m pytest examples/test_second_game.py``.
"""

import second_game  # registers the "gathering-vec-v0" sim and its config, "gathering_follower" and the roles

from ctma.testing import check_culture, check_role, check_sim

GAME = second_game.load_pipeline_config().game  # the GatheringConfig of examples/second_game.yaml


def test_gathering_is_a_conforming_sim():
    check_sim("gathering-vec-v0", game=GAME)


def test_its_culture_conforms_on_its_own_events():
    check_culture("gathering_follower", game=GAME)


def test_its_roles_conform_on_its_own_game():
    check_role("scout", "walker", game=GAME)
    check_role("follower", "gathering-reinforce", game=GAME, scout="walker")
    check_role("leader", "rally", game=GAME, scout="walker")
    check_role("strategist", "simulate", game=GAME, scout="walker")  # the built-in strategist it uses
