"""examples/second_game_entries.py, the plugin of docs/extending.md's preset/team/demo block, registers what the
page says, the way users load it (after the game's plugin)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_entries_plugin_lists_its_preset_after_the_crossings() -> None:
    command = [sys.executable, "-m", "ctma.cli", "--plugin", str(ROOT / "examples" / "second_game.py"),
               "--plugin", str(ROOT / "examples" / "second_game_entries.py"), "presets"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    names = [line.split(":")[0] for line in lines]
    assert "gems_quick: 200 episodes of 100 steps" in lines and "baseline_t1.0_300" in names
    assert names.index("gems_quick") > names.index("baseline_t1.0_300")
