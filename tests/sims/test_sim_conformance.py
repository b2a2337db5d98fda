"""Conformance of every registered sim, through the check ctma ships for plugin authors (ctma.testing).

Parametrised over ``ctma.registry.ids("sim")``, so a game registered by a module imported before collection
is checked without a new test; what the check asks of a sim is in :func:`ctma.testing.check_sim`.
"""

from __future__ import annotations

import pytest

from ctma import registry
from ctma.games.crossing import parallel_env
from ctma.testing import ConformanceError, check_sim


@pytest.mark.parametrize("sim_id", registry.ids("sim"))
def test_every_sim_conforms(sim_id: str) -> None:
    check_sim(sim_id)


@pytest.fixture
def lenient_sim():
    """A sim whose factory swallows any keyword: the unknown-keyword check must catch it."""

    def factory(**options: object):
        return parallel_env()

    registry.register("sim", "test-lenient-v0", factory, description="takes any keyword")
    yield "test-lenient-v0"
    registry._REGISTRY["sim"].pop("test-lenient-v0", None)


def test_the_sim_check_catches_a_silently_ignored_keyword(lenient_sim: str) -> None:
    with pytest.raises(ConformanceError, match="'test-lenient-v0' accepted the unknown keyword 'no_such_option_xyz'"):
        check_sim(lenient_sim, cycles=5)
