"""ctma.games.crossing.paper.placement: a printed point's rank among seeds, the 10th-90th band, the verdict."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma.games.crossing.paper import numbers as paper_numbers
from ctma.games.crossing.paper.placement import curve_placements, place, placement_table, placement_verdict
from ctma.games.crossing.paper.results import ReproduceResults

GRID = Path(__file__).resolve().parents[2] / "docs" / "results" / "reproduce.json"


def test_rank_counts_the_seeds_above_and_the_band_interpolates() -> None:
    values = [float(v) for v in range(1, 11)]  # 1..10
    p = place(600, values, 9.5)
    assert p.rank == 2 and p.seeds == 10  # only seed value 10 is above
    assert p.low == pytest.approx(1.9) and p.high == pytest.approx(9.1) and not p.inside
    assert place(600, values, 5.0).inside and place(600, values, 11.0).rank == 1
    assert place(600, values, 0.0).rank == 11


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one seed"):
        place(200, [], 1.0)
    with pytest.raises(ValueError, match="percentiles"):
        place(200, [1.0], 1.0, band=(90.0, 10.0))


def test_verdict_names_the_points_outside() -> None:
    points = [place(200, [0.2, 0.5, 0.8], 0.52), place(400, [1.0, 1.5, 2.0], 2.8)]
    text = placement_verdict(points)
    assert text.startswith("The printed run is not inside the distribution everywhere")
    assert "inside the seeds' band at 1 of 2" in text and "above it at episodes 400" in text
    assert placement_verdict(points[:1]).startswith("The printed run is inside the distribution")


def test_the_committed_grid_places_every_printed_baseline_point() -> None:
    results = ReproduceResults.load(GRID)
    placements = curve_placements(results, "baseline_t1.0_300")
    assert [p.episode for p in placements] == sorted(paper_numbers.PRINTED_CURVES["baseline_t1.0_300"])
    table = placement_table(placements, {"original s13": {600: 4.59}})
    assert "| 600 |" in table and "4.59" in table and table.count("\n") == len(placements) + 1
