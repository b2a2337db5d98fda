"""``ctma demo`` is deterministic: one seed, the same report, so its published table can be checked."""

from __future__ import annotations

import json
from pathlib import Path

from test_pipeline import TINY  # the tiny-budget overrides of the demo config

from ctma.cli import main


def _demo(out: Path) -> tuple[str, dict]:
    args = ["demo", "--out", str(out), "--no-progress"]
    for item in TINY:
        args += ["--set", item]
    assert main(args) == 0
    evaluate = out / "steps" / "5_evaluate"
    return (evaluate / "report.md").read_text(), json.loads((evaluate / "eval.json").read_text())


def test_demo_twice_with_one_seed_writes_identical_reports(tmp_path: Path, capsys) -> None:
    report_a, rows_a = _demo(tmp_path / "a")
    report_b, rows_b = _demo(tmp_path / "b")
    capsys.readouterr()
    assert rows_a == rows_b
    assert report_a == report_b
    team = next(name for name in rows_a if name.startswith("CTMA team"))
    assert "temperature baseline" in rows_a and f"**{team}**" in report_a
