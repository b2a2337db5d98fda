"""ctma.testing as a plugin author uses it: their own pytest run of the checks on their registered plugins."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    ("plugin_tests", "passed"),
    [
        ("examples/test_extend_custom_game.py", 3),  # a new Crossing map: the checks' default game
        ("examples/test_second_game.py", 3),  # a game that is not a Crossing map, checked on itself
        ("examples/magent2/test_magent2.py", 10),  # MAgent2 battle through the PettingZoo adapter, whole pipeline
    ],
)
def test_a_plugins_own_pytest_run_of_the_conformance_checks(plugin_tests: str, passed: int) -> None:
    """The example's plugin tests, run by pytest like a plugin's tests, pass every check."""
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-o", "addopts=", "-p", "no:cacheprovider", plugin_tests],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{passed} passed" in result.stdout
