"""``ctma demo`` is deterministic: one seed, the same report, so its published table can be checked (and
``scripts/gen_docs.py --check-demo`` checks the full demo's in .ci/run)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

from test_pipeline import TINY  # the tiny-budget overrides of the demo config

from ctma.cli import main


def _demo(out: Path) -> tuple[str, dict]:
    args = ["demo", "--out", str(out), "--no-progress"]
    for item in TINY:
        args += ["--set", item]
    assert main(args) == 0
    evaluate = out / "steps" / "5_evaluate"
    return (evaluate / "report.md").read_text(), json.loads((evaluate / "eval.json").read_text())


def _gen_docs() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "scripts" / "gen_docs.py"
    spec = importlib.util.spec_from_file_location("gen_docs", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_demo_twice_with_one_seed_writes_identical_reports(tmp_path: Path, capsys, monkeypatch) -> None:
    """Two runs of one seed write the same report and rows; the second reproduces the first imported as the
    published results (``gen_docs.py --check-demo RUN``), and a changed figure is shown as a diff."""
    report_a, rows_a = _demo(tmp_path / "a")
    report_b, rows_b = _demo(tmp_path / "b")
    capsys.readouterr()
    assert rows_a == rows_b
    assert report_a == report_b
    team = next(name for name in rows_a if name.startswith("CTMA team"))
    assert "temperature baseline" in rows_a and f"**{team}**" in report_a

    gen = _gen_docs()
    monkeypatch.setattr(gen, "DEMO", tmp_path / "published")
    monkeypatch.setattr(gen, "ROOT", tmp_path)
    gen.import_demo(tmp_path / "a")
    assert sorted(p.name for p in (tmp_path / "published").iterdir()) == ["eval.json", "report.md", "summary.json"]
    capsys.readouterr()
    assert gen.main(["--check-demo", str(tmp_path / "b")]) == 0
    assert "reproduces docs/results/demo/" in capsys.readouterr().out

    evaluate = tmp_path / "b" / "steps" / "5_evaluate"
    baseline = rows_b["temperature baseline"]
    changed = f"{baseline['crossed_mean']:.2f}"
    report = evaluate / "report.md"
    assert changed in report.read_text()
    report.write_text(report.read_text().replace(changed, "11.11", 1))
    assert gen.main(["--check-demo", str(tmp_path / "b")]) == 1
    printed = capsys.readouterr().out
    assert "gen_docs.py --demo" in printed and "+++ this run's report.md" in printed
    assert any(line.startswith("-") and changed in line for line in printed.splitlines())
    assert any(line.startswith("+") and "11.11" in line for line in printed.splitlines())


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
