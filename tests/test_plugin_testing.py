"""ctma.testing as a plugin author uses it: their own pytest run of the checks on their registered plugins."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_TESTS = "examples/test_extend_custom_game.py"


def test_a_plugins_own_pytest_run_of_the_conformance_checks() -> None:
    """examples/test_extend_custom_game.py, run by pytest like a plugin's tests, passes all three checks."""
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-o", "addopts=", "-p", "no:cacheprovider", PLUGIN_TESTS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 passed" in result.stdout
