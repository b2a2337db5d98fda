"""A plugin's own tests: ctma's conformance checks on the sim, culture and leader of extend_custom_game.py.

Run them as a plugin author would, with pytest: ``python -m pytest examples/test_extend_custom_game.py``.
"""

import extend_custom_game  # registers the "my-walled-crossing-v0" sim, "pacifist_explorer" and "doorway"

from ctma.testing import check_culture, check_role, check_sim


def test_the_walled_crossing_is_a_conforming_sim():
    check_sim(extend_custom_game.SIM_ID)


def test_the_pacifist_explorer_is_a_conforming_culture():
    check_culture("pacifist_explorer")


def test_the_doorway_leader_is_a_conforming_role():
    check_role("leader", "doorway")
