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


def test_demo_shows_the_shipped_teams_as_ctma_evaluate_scores_them(tmp_path: Path, capsys) -> None:
    """After its pipeline the demo evaluates pretrained:moonshot and pretrained:baseline (at the demo's evaluation
    episodes), prints them beside its own team and draws the moonshot team; each row is `ctma evaluate`'s."""
    _demo(tmp_path / "demo")
    printed = capsys.readouterr().out
    shipped = tmp_path / "demo" / "shipped"
    assert (shipped / "shipped.gif").stat().st_size > 0
    page = (shipped / "shipped.md").read_text()
    assert "`pretrained:moonshot`" in page and "`pretrained:baseline`" in page and "CTMA team" in page
    assert page in printed
    for name in ("moonshot", "baseline"):
        row = json.loads((shipped / f"{name}.json").read_text())
        out = tmp_path / f"{name}.json"
        assert main(["evaluate", f"pretrained:{name}", "--episodes", str(row["episodes"]), "--json", str(out),
                     "--no-progress"]) == 0
        alone = json.loads(out.read_text())
        assert row["episodes"] == 2 and row["team"] == f"pretrained:{name}"
        for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "cases"):
            assert row[key] == alone[key]
