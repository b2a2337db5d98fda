"""Every published table is generated from the committed results in docs/results/ (scripts/gen_docs.py)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _gen_docs() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _gen_docs()


@pytest.mark.parametrize("path", GEN.DOCS, ids=lambda p: p.name)
def test_published_tables_equal_what_the_committed_results_produce(path: Path) -> None:
    _, changed = GEN.regenerate(path.read_text())
    assert not changed, f"{path.name}: blocks {changed} differ from docs/results/; run python scripts/gen_docs.py"


def test_every_generator_has_its_block_in_the_docs() -> None:
    text = "".join(p.read_text() for p in GEN.DOCS)
    missing = [key for key in GEN.BLOCKS if f"<!-- begin generated: {key} -->" not in text]
    assert not missing


def test_a_hand_edited_number_is_caught() -> None:
    text = (ROOT / "README.md").read_text()
    match = GEN.BLOCK.search(text)
    assert match is not None
    body = match["body"]
    digit = re.search(r"\d\.\d\d", body)
    assert digit is not None
    edited = body[: digit.start()] + ("9" if body[digit.start()] != "9" else "8") + body[digit.start() + 1 :]
    tampered = text.replace(body, edited, 1)
    fixed, changed = GEN.regenerate(tampered)
    assert changed == [match["key"]] and fixed == text


def test_check_mode_exits_nonzero_on_a_stale_block(tmp_path: Path, monkeypatch, capsys) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- begin generated: demo-table -->\nold\n<!-- end generated: demo-table -->\n")
    monkeypatch.setattr(GEN, "DOCS", [doc])
    monkeypatch.setattr(GEN, "ROOT", tmp_path)
    assert GEN.main(["--check"]) == 1
    assert "doc.md: demo-table" in capsys.readouterr().out
    assert doc.read_text().count("old") == 1  # --check writes nothing
