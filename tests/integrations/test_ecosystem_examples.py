"""docs/ecosystem.md and examples/ecosystem/: the page shows every example file whole, and every example runs.

Each example runs in this process at a tiny budget through its ``main`` (which ``python
examples/ecosystem/X.py`` calls with the full budget), with examples/ecosystem on ``sys.path`` as when the
file is run as a script.
"""

from __future__ import annotations

import re
import runpy
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "ecosystem"
DOC = ROOT / "docs" / "ecosystem.md"
NOT_RUN = "<!-- not run:"

BLOCK = re.compile(r"```python\n(.*?)```", re.DOTALL)


def _run_example(name: str, monkeypatch: pytest.MonkeyPatch, **budget: Any) -> Any:
    monkeypatch.syspath_prepend(str(EXAMPLES))
    namespace = runpy.run_path(str(EXAMPLES / name), run_name="example")
    return namespace["main"](**budget)


def test_the_page_shows_every_example_file_whole_and_nothing_else_untested() -> None:
    text = DOC.read_text()
    blocks = [(m.group(1), text[: m.start()]) for m in BLOCK.finditer(text)]
    files = {path.name: path.read_text() for path in sorted(EXAMPLES.glob("*.py"))}
    assert set(files) == {"pettingzoo_random.py", "supersuit_vec.py", "sb3_ppo.py", "torchrl_ippo.py"}
    shown = [code for code, _ in blocks]
    for name, source in files.items():
        assert source in shown, f"docs/ecosystem.md must show examples/ecosystem/{name} whole, as it is"
        assert f"examples/ecosystem/{name}" in text
    for code, before in blocks:
        if code in files.values():
            continue
        # A block that is not an example file must be marked as not run, in its own section.
        section = before[before.rfind("\n## ") :]
        assert NOT_RUN in section, f"an untested code block must follow a '{NOT_RUN} ...' note:\n{code[:200]}"


def test_pettingzoo_example(monkeypatch: pytest.MonkeyPatch) -> None:
    result = _run_example("pettingzoo_random.py", monkeypatch, max_cycles=60)
    assert result["tags"] > 0 and result["respawns"] > 0  # random play with 1/8 lasers tags within 60 steps


def test_supersuit_example(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("supersuit", reason="SuperSuit is not installed (pip install -e '.[test]')")
    result = _run_example("supersuit_vec.py", monkeypatch, steps=60, num_copies=2, max_cycles=25)
    assert result["num_envs"] == 20 and result["shape"] == (20, 14, 10, 20) and result["tags"] > 0


def test_stable_baselines3_example(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    pytest.importorskip("supersuit", reason="SuperSuit is not installed (pip install -e '.[test]')")
    pytest.importorskip(
        "stable_baselines3", reason="Stable-Baselines3 is not installed (pip install -e '.[test]')"
    )
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))  # its logger's folder (default: a new one in /tmp)
    model = _run_example(
        "sb3_ppo.py", monkeypatch, total_timesteps=160, n_steps=16, batch_size=80, num_copies=1, max_cycles=20
    )
    assert model.num_timesteps == 160
    assert type(model.policy.features_extractor).__name__ == "CrossingCNN"


def test_torchrl_example(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("torchrl", reason="TorchRL is not installed (pip install -e '.[test]')")
    result = _run_example("torchrl_ippo.py", monkeypatch, total_frames=80, frames_per_batch=40, max_cycles=30)
    assert result["frames"] == 80
