"""The results of a (preset, seed) grid as data: ``reproduce.json``.

A grid's results are small (metrics and curves, no weights), so they can be committed and every published table
and plot regenerated from them (:mod:`ctma.games.crossing.paper.tables`). The file holds:

* ``runs`` — one row per (preset, seed, checkpoint): the evaluation's ``crossed_mean`` and
  ``apples_per_agent_mean`` (for follower presets the mean over the evaluation trajectories, each trajectory's
  values under ``cases``);
* ``curves`` — one row per (preset, seed): the training curves sampled every ``curve_every`` episodes, the
  crossed EMA (0.99, as the original printed it) and the same EMA of apples per agent.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from ctma.config import StrictModel
from ctma.eval.metrics import mean_ci
from ctma.eval.protocol import EvalReport
from ctma.io.files import atomic_write_text

FORMAT = 1
CURVE_EVERY = 200
EMA_DECAY = 0.99


class CaseValues(StrictModel):
    """One evaluation case of one checkpoint (a trajectory, or the baseline case)."""

    crossed_mean: float
    crossed_ci: float | None = None
    apples_per_agent_mean: float
    apples_per_agent_ci: float | None = None


class RunRow(StrictModel):
    """The evaluation of one checkpoint of one (preset, seed) run."""

    preset: str
    seed: int
    checkpoint: int
    crossed_mean: float = Field(description="agents crossed; for followers the mean over the cases")
    apples_per_agent_mean: float = Field(description="apples per agent; for followers the mean over the cases")
    cases: dict[str, CaseValues] = Field(description="each case's values (the 8 trajectories, or 'baseline')")


class CurveRow(StrictModel):
    """The training curves of one (preset, seed) run, sampled every ``curve_every`` episodes."""

    preset: str
    seed: int
    episodes: list[int]
    crossed_ema: list[float]
    apples_ema: list[float]


class GridInfo(StrictModel):
    """What the grid was: its presets, seeds, overrides and evaluation budget."""

    presets: list[str]
    seeds: list[int]
    overrides: list[str] = Field(default_factory=list)
    episodes: dict[str, int] = Field(description="episodes trained so far, per preset (the least over seeds)")
    eval_episodes: int
    curve_every: int = CURVE_EVERY


class ReproduceResults(StrictModel):
    """A grid's results file (see the module docstring)."""

    format: int = FORMAT
    ctma_version: str
    grid: GridInfo
    runs: list[RunRow]
    curves: list[CurveRow]

    def save(self, path: str | Path) -> None:
        """Write the results atomically as JSON."""
        atomic_write_text(path, self.model_dump_json(indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> ReproduceResults:
        """Read a results file written by :meth:`save`."""
        return cls.model_validate_json(Path(path).read_text())

    def presets(self) -> list[str]:
        """The presets, in grid order."""
        return list(self.grid.presets)

    def seeds_of(self, preset: str) -> list[int]:
        """The seeds that have at least one evaluated checkpoint of ``preset``."""
        return sorted({r.seed for r in self.runs if r.preset == preset})

    def checkpoints_of(self, preset: str) -> list[int]:
        """The evaluated checkpoints of ``preset`` (over all seeds)."""
        return sorted({r.checkpoint for r in self.runs if r.preset == preset})

    def values(self, preset: str, checkpoint: int, metric: str, case: str | None = None) -> list[float]:
        """One value per seed of ``metric`` at ``checkpoint`` (a case's value when ``case`` is given)."""
        rows = sorted((r for r in self.runs if r.preset == preset and r.checkpoint == checkpoint),
                      key=lambda r: r.seed)
        if case is None:
            return [float(getattr(r, metric)) for r in rows]
        return [float(getattr(r.cases[case], metric)) for r in rows if case in r.cases]

    def curve_band(self, preset: str, metric: str = "crossed_ema") -> tuple[list[int], np.ndarray]:
        """The episodes every seed has reached and a (seeds, points) array of ``metric`` there."""
        rows = [c for c in self.curves if c.preset == preset]
        if not rows:
            return [], np.zeros((0, 0))
        length = min(len(c.episodes) for c in rows)
        episodes = rows[0].episodes[:length]
        return episodes, np.array([getattr(c, metric)[:length] for c in sorted(rows, key=lambda c: c.seed)])


def seed_stats(values: Sequence[float]) -> tuple[float, float]:
    """Mean and 95% t-interval half-width over seeds (``nan`` half-width for one seed)."""
    return mean_ci(values) if len(values) else (math.nan, math.nan)


def seed_summary(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[float, float]:
    """Mean over seeds of each seed's ``key`` and the 95% t half-width (``nan`` for one seed)."""
    return seed_stats([float(row[key]) for row in rows])


def split_label(label: str) -> tuple[str, int]:
    """``"{preset}_s{seed}"`` -> (preset, seed), the labels :func:`~ctma.games.crossing.paper.reproduce.seed_groups`
    gives."""
    preset, _, seed = label.rpartition("_s")
    if not preset or not seed.isdigit():
        raise ValueError(f"run label {label!r} is not of the form PRESET_sSEED")
    return preset, int(seed)


def run_rows(label: str, reports: Mapping[int, EvalReport]) -> list[RunRow]:
    """The rows of one run from its evaluation reports (checkpoint -> report)."""
    preset, seed = split_label(label)
    rows = []
    for checkpoint in sorted(reports):
        report = reports[checkpoint]
        cases = {
            c.case: CaseValues(
                crossed_mean=c.crossed_mean, crossed_ci=c.crossed_ci,
                apples_per_agent_mean=c.apples_per_agent_mean, apples_per_agent_ci=c.apples_per_agent_ci,
            )
            for c in report.cases
        }
        rows.append(RunRow(
            preset=preset, seed=seed, checkpoint=checkpoint,
            crossed_mean=float(np.mean([c.crossed_mean for c in cases.values()])),
            apples_per_agent_mean=float(np.mean([c.apples_per_agent_mean for c in cases.values()])),
            cases=cases,
        ))
    return rows


def curve_rows(metrics: Iterable[Mapping[str, str]], every: int = CURVE_EVERY) -> list[CurveRow]:
    """Training curves per run label from a run directory's ``metrics.csv`` rows.

    The crossed EMA is the one the trainer logged; the apples EMA uses the same recurrence (0.99, started at
    the first episode's value). Points are taken after every ``every`` episodes.
    """
    by_label: dict[str, list[tuple[int, float, float]]] = {}
    for row in metrics:
        if not row.get("crossed_ema") or not row.get("apples_per_agent"):
            continue  # the last line of a metrics file a run is still writing
        by_label.setdefault(row["label"], []).append(
            (int(row["episode"]), float(row["crossed_ema"]), float(row["apples_per_agent"]))
        )
    curves = []
    for label, rows in by_label.items():
        rows.sort()
        preset, seed = split_label(label)
        episodes, crossed, apples = [], [], []
        ema: float | None = None
        for episode, crossed_ema, apples_per_agent in rows:
            ema = apples_per_agent if ema is None else EMA_DECAY * ema + (1.0 - EMA_DECAY) * apples_per_agent
            if (episode + 1) % every == 0:
                episodes.append(episode + 1)
                crossed.append(round(crossed_ema, 6))
                apples.append(round(ema, 6))
        curves.append(CurveRow(preset=preset, seed=seed, episodes=episodes, crossed_ema=crossed, apples_ema=apples))
    return curves


def collect(
    group_dirs: Sequence[Path],
    *,
    presets: Sequence[str],
    seeds: Sequence[int],
    overrides: Sequence[str],
    eval_episodes: int,
    curve_every: int = CURVE_EVERY,
) -> ReproduceResults:
    """The results of a grid from its group run directories (their metrics and evaluation reports).

    Args:
        group_dirs: The groups' run directories.
        presets: The grid's presets, in report order.
        seeds: The grid's seeds.
        overrides: The overrides applied to every preset.
        eval_episodes: Episodes per evaluation case.
        curve_every: Sample the training curves after every this many episodes (the original printed 200).
    """
    from ctma.io.runs import RunDir
    from ctma.training.run import eval_report_paths, load_run_config
    from ctma.version import __version__

    runs: list[RunRow] = []
    curves: list[CurveRow] = []
    trained: dict[str, int] = {}
    for path in group_dirs:
        if not (Path(path) / "run.json").is_file():
            continue  # a group not started yet has no results
        run = RunDir.open(path)
        config = load_run_config(run)
        metrics = run.read_metrics()
        curves += curve_rows(metrics, curve_every)
        last: dict[str, int] = {}
        for row in metrics:
            last[row["label"]] = max(last.get(row["label"], 0), int(row["episode"]) + 1)
        for label in config.run_labels():
            preset, _ = split_label(label)
            trained[preset] = min(trained.get(preset, 10**9), last.get(label, 0))
            reports = {}
            for checkpoint in run.checkpoints():
                report_path = eval_report_paths(run, checkpoint, label)[0]
                if report_path.is_file():
                    reports[checkpoint] = EvalReport.load(report_path)
            runs += run_rows(label, reports)
    order = {p: i for i, p in enumerate(presets)}
    runs.sort(key=lambda r: (order.get(r.preset, len(order)), r.seed, r.checkpoint))
    curves.sort(key=lambda c: (order.get(c.preset, len(order)), c.seed))
    return ReproduceResults(
        ctma_version=__version__,
        grid=GridInfo(presets=list(presets), seeds=list(seeds), overrides=list(overrides),
                      episodes={p: trained.get(p, 0) for p in presets}, eval_episodes=eval_episodes,
                      curve_every=curve_every),
        runs=runs,
        curves=curves,
    )

