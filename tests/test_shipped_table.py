"""ctma.teams.showcase.shipped_table: the shipped teams' table names the rows' own success metric and team size."""

from __future__ import annotations

import json
from pathlib import Path

from ctma.teams.showcase import shipped_table

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results" / "moonshot" / "shipped"


def _rows() -> dict[str, dict]:
    return {name: json.loads((SHIPPED / f"{name}.json").read_text()) for name in ("baseline", "moonshot")}


def _heading(table: str) -> str:
    return table.splitlines()[0].split(" | ")[3]


def test_the_crossings_rows_count_agents_crossed_of_their_team_of_ten() -> None:
    rows = _rows()
    table = shipped_table(rows)
    assert _heading(table) == "agents crossed (of 10)"
    assert f"| `pretrained:moonshot` | {rows['moonshot']['label']} | 30 × 500, seed" in table


def test_another_games_metric_and_team_size_head_the_column() -> None:
    rows = _rows()
    for row in rows.values():
        row["protocol"]["game"]["num_agents"] = 4
        row["success"] = {"name": "caught", "label": "pursuers that caught", "latch": True}
    assert _heading(shipped_table(rows)) == "pursuers that caught (of 4)"
    for row in rows.values():
        row["success"] = {"name": "catches", "label": "catches per pursuer", "latch": False}
    assert _heading(shipped_table(rows)) == "catches per pursuer"  # a summed metric is not out of the team


def test_rows_of_different_metrics_or_sizes_say_so_rather_than_name_one() -> None:
    rows = _rows()
    rows["baseline"]["success"] = {"name": "caught", "label": "pursuers that caught", "latch": True}
    assert _heading(shipped_table(rows)) == "success (each row's own metric)"
    rows = _rows()
    rows["baseline"]["protocol"]["game"]["num_agents"] = 12
    assert _heading(shipped_table(rows)) == "agents crossed"
