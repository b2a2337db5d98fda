"""Where a printed run falls in a distribution of seeds: its rank and the seeds' percentile band.

One printed training curve is one draw. Against the seeds of a grid (:class:`ReproduceResults`) each printed point
gets its rank among the seeds (1 = above every seed), the seeds' 10th-90th percentile band and whether it lies
inside that band; other runs of the same preset (e.g. the original's own code, from a results file) are shown
beside it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ctma.games.crossing.paper import numbers as paper_numbers
from ctma.games.crossing.paper.results import ReproduceResults

BAND = (10.0, 90.0)
"""The percentiles of the seeds' band."""


@dataclass(frozen=True)
class Placement:
    """A printed value against the seeds' values at one episode.

    Attributes:
        episode: The episode.
        seeds: How many seeds.
        printed: The printed value.
        rank: 1 + the number of seeds above the printed value (1: above every seed; seeds + 1: below all).
        low, high: The seeds' band (:data:`BAND` percentiles, linear interpolation).
        inside: Whether ``low <= printed <= high``.
    """

    episode: int
    seeds: int
    printed: float
    rank: int
    low: float
    high: float

    @property
    def inside(self) -> bool:
        return self.low <= self.printed <= self.high


def place(episode: int, values: Sequence[float], printed: float, band: tuple[float, float] = BAND) -> Placement:
    """The placement of ``printed`` among ``values`` (at least one seed).

    Raises:
        ValueError: For no seeds, or a band that is not 0 <= low <= high <= 100.
    """
    if not values:
        raise ValueError("placing a printed value needs at least one seed")
    if not 0.0 <= band[0] <= band[1] <= 100.0:
        raise ValueError(f"band must be percentiles 0 <= low <= high <= 100, got {band}")
    array = np.asarray(values, dtype=float)
    low, high = np.percentile(array, band)
    return Placement(episode, len(array), float(printed), 1 + int((array > printed).sum()), float(low), float(high))


def curve_placements(results: ReproduceResults, preset: str) -> list[Placement]:
    """Every printed point of ``preset``'s training curve that the grid's seeds have reached."""
    episodes, values = results.curve_band(preset, "crossed_ema")
    printed = paper_numbers.PRINTED_CURVES.get(preset, {})
    return [place(e, [float(v) for v in values[:, i]], printed[e]) for i, e in enumerate(episodes) if e in printed]


def placement_table(placements: Sequence[Placement], others: Mapping[str, Mapping[int, float]] | None = None) -> str:
    """Markdown: one row per placement, with the other runs' values at the same episode."""
    others = others or {}
    lo, hi = (f"{p:g}" for p in BAND)
    head = ["episode", "seeds", f"seeds' {lo}th–{hi}th percentile", "printed", "printed's rank (1 = above all seeds)",
            "inside the band", *others]
    rows = ["| " + " | ".join(head) + " |", "|---:|---:|---:|---:|---:|---|" + "---:|" * len(others)]
    for p in placements:
        cells = [str(p.episode), str(p.seeds), f"{p.low:.2f}–{p.high:.2f}", f"{p.printed:.2f}",
                 f"{p.rank} of {p.seeds + 1}", "yes" if p.inside else "no"]
        cells += [f"{runs[p.episode]:.2f}" if p.episode in runs else "-" for runs in others.values()]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def placement_verdict(placements: Sequence[Placement]) -> str:
    """One sentence: at how many printed points the printed run lies inside, above or below the band."""
    if not placements:
        return "No printed point has been reached by every seed yet."
    inside = [p.episode for p in placements if p.inside]
    above = [p.episode for p in placements if p.printed > p.high]
    below = [p.episode for p in placements if p.printed < p.low]
    parts = [f"inside the seeds' band at {len(inside)} of {len(placements)} printed points"]
    if above:
        parts.append(f"above it at episodes {', '.join(map(str, above))}")
    if below:
        parts.append(f"below it at episodes {', '.join(map(str, below))}")
    verdict = "inside the distribution" if not above and not below else "not inside the distribution everywhere"
    return f"The printed run is {verdict}: " + "; ".join(parts) + "."


__all__ = ["BAND", "Placement", "curve_placements", "place", "placement_table", "placement_verdict"]
