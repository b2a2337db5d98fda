"""Tables and plots of a grid's results (:class:`~ctma.games.crossing.paper.results.ReproduceResults`) beside the paper.

Everything here is a pure function of a results file, so every published number can be regenerated (and
checked) from committed results: ``python scripts/gen_docs.py`` rewrites the generated blocks of the docs.

Per preset and checkpoint the tables show the mean over seeds with its 95% t-interval, the paper's value and
how many seeds lie above it; the curve tables do the same for the training curves' printed points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from ctma.games.crossing.paper import numbers as paper_numbers
from ctma.games.crossing.paper.results import ReproduceResults, seed_stats

NO_PAPER_VALUE = "—"


def paper_checkpoint_value(preset: str, checkpoint: int, metric: str) -> tuple[float | None, str]:
    """The paper's value of ``metric`` ("crossed" or "apples") for a preset's checkpoint, and its source.

    Baseline presets have their own row in Table 5. Follower presets are compared with the paper's aggregate
    rows (Table 7 for trajectories: the mean over the 8 evaluation trajectories of the T7- and T8-trained teams;
    Table 6 for static zones s2/s3), because the original never printed the per-setting tables (8, 9).
    """
    if checkpoint not in paper_numbers.CHECKPOINTS:
        return None, "the paper evaluated checkpoints 500, 1000, ..., 3000 only"
    k = paper_numbers.CHECKPOINTS.index(checkpoint)
    if preset in paper_numbers.BASELINE:
        apples, crossed = paper_numbers.BASELINE[preset]
        return (crossed if metric == "crossed" else apples)[k], "Table 5"
    t0 = _t0_of(preset)
    if preset.startswith("traj_") and t0 in paper_numbers.TABLE7_TRAJECTORY:
        crossed, apples = paper_numbers.TABLE7_TRAJECTORY[t0]
        return (crossed if metric == "crossed" else apples)[k], "Table 7 (mean of the T7 and T8 teams)"
    if preset.startswith(("static_s2", "static_s3")) and t0 in paper_numbers.TABLE6_STATIC:
        crossed, apples = paper_numbers.TABLE6_STATIC[t0]
        return (crossed if metric == "crossed" else apples)[k], "Table 6 (mean of the s2 and s3 teams)"
    return None, "the paper printed no value for this setting"


def _t0_of(preset: str) -> float | None:
    tail = preset.rsplit("_t", 1)[-1].split("_")[0]
    try:
        return float(tail)
    except ValueError:
        return None


def _fmt(mean: float, half: float, digits: int = 2) -> str:
    if math.isnan(mean):
        return NO_PAPER_VALUE
    if math.isnan(half):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


def _above(values: Sequence[float], paper: float | None) -> str:
    if paper is None or not values:
        return NO_PAPER_VALUE
    return f"{sum(v > paper for v in values)}/{len(values)}"


def _paper(value: float | None) -> str:
    return NO_PAPER_VALUE if value is None else f"{value:g}"


def checkpoint_table(results: ReproduceResults, preset: str) -> list[str]:
    """Markdown lines: per checkpoint, ours over seeds (mean ± 95% CI) beside the paper's value."""
    lines = [
        "| checkpoint | seeds | agents crossed | paper | seeds above | apples per agent | paper | seeds above |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    sources: set[str] = set()
    for checkpoint in results.checkpoints_of(preset):
        crossed = results.values(preset, checkpoint, "crossed_mean")
        apples = results.values(preset, checkpoint, "apples_per_agent_mean")
        paper_crossed, source = paper_checkpoint_value(preset, checkpoint, "crossed")
        paper_apples, _ = paper_checkpoint_value(preset, checkpoint, "apples")
        sources.add(source)
        lines.append(
            f"| {checkpoint} | {len(crossed)} | {_fmt(*seed_stats(crossed))} | {_paper(paper_crossed)} | "
            f"{_above(crossed, paper_crossed)} | {_fmt(*seed_stats(apples))} | {_paper(paper_apples)} | "
            f"{_above(apples, paper_apples)} |"
        )
    lines += ["", f"Paper column: {'; '.join(sorted(sources))}." if sources else "No checkpoint evaluated yet."]
    return lines


def case_table(results: ReproduceResults, preset: str, checkpoint: int) -> list[str]:
    """Markdown lines: each evaluation case (trajectory) at one checkpoint, mean ± 95% CI over seeds."""
    rows = [r for r in results.runs if r.preset == preset and r.checkpoint == checkpoint]
    cases = list(rows[0].cases) if rows else []
    lines = ["| case | seeds | agents crossed | apples per agent |", "|---|---:|---:|---:|"]
    for case in cases:
        crossed = results.values(preset, checkpoint, "crossed_mean", case)
        apples = results.values(preset, checkpoint, "apples_per_agent_mean", case)
        lines.append(f"| {case} | {len(crossed)} | {_fmt(*seed_stats(crossed))} | {_fmt(*seed_stats(apples))} |")
    return lines


def curve_table(results: ReproduceResults, preset: str, points: Sequence[int] | None = None) -> list[str]:
    """Markdown lines: the crossed-EMA curve over seeds (mean ± CI, range) beside the paper's printed points."""
    episodes, band = results.curve_band(preset, "crossed_ema")
    printed = paper_numbers.PRINTED_CURVES.get(preset, {})
    lines = ["| episode | seeds | crossed EMA | seed range | paper | seeds above |", "|---:|---:|---:|---:|---:|---:|"]
    for i, episode in enumerate(episodes):
        if points is not None and episode not in points:
            continue
        values = [float(v) for v in band[:, i]]
        paper = printed.get(episode)
        lines.append(
            f"| {episode} | {len(values)} | {_fmt(*seed_stats(values))} | {min(values):.2f}–{max(values):.2f} | "
            f"{_paper(paper)} | {_above(values, paper)} |"
        )
    return lines


def grid_markdown(results: ReproduceResults, title: str = "Reproduction of the paper's experiments") -> str:
    """The whole report of a grid: per preset the checkpoint table, the last checkpoint's cases, the curve."""
    lines = [f"# {title}", ""]
    grid = results.grid
    lines += [
        f"Seeds {', '.join(map(str, grid.seeds))}; evaluation {grid.eval_episodes} episodes per case; "
        f"mean ± 95% t-interval over seeds"
        + (f"; overrides {', '.join(grid.overrides)}" if grid.overrides else "") + ".",
        "",
    ]
    for preset in results.presets():
        lines += [f"## {preset} ({grid.episodes.get(preset, 0)} episodes trained)", ""]
        lines += [*checkpoint_table(results, preset), ""]
        checkpoints = results.checkpoints_of(preset)
        if checkpoints:
            rows = [r for r in results.runs if r.preset == preset and r.checkpoint == checkpoints[-1]]
            if rows and len(rows[0].cases) > 1:
                lines += [f"Checkpoint {checkpoints[-1]}, per evaluation case:", ""]
                lines += [*case_table(results, preset, checkpoints[-1]), ""]
        lines += ["Training curve (crossed EMA 0.99):", "", *curve_table(results, preset), ""]
    return "\n".join(lines)


def variants_curve_table(
    variants: Mapping[str, ReproduceResults], preset: str, points: Sequence[int]
) -> list[str]:
    """Markdown lines: one preset's crossed-EMA curve under several variants (e.g. numerics), side by side."""
    names = list(variants)
    header = "| episode | " + " | ".join(f"{n}: mean ± CI (seed values)" for n in names) + " | paper |"
    lines = [header, "|---:|" + "---:|" * len(names) + "---:|"]
    printed = paper_numbers.PRINTED_CURVES.get(preset, {})
    for episode in points:
        cells = []
        for name in names:
            episodes, band = variants[name].curve_band(preset, "crossed_ema")
            if episode not in episodes:
                cells.append(NO_PAPER_VALUE)
                continue
            values = [float(v) for v in band[:, episodes.index(episode)]]
            cells.append(f"{_fmt(*seed_stats(values))} ({', '.join(f'{v:.2f}' for v in values)})")
        lines.append(f"| {episode} | " + " | ".join(cells) + f" | {_paper(printed.get(episode))} |")
    return lines


def variants_checkpoint_table(
    variants: Mapping[str, ReproduceResults], preset: str, checkpoints: Sequence[int]
) -> list[str]:
    """Markdown lines: one preset's evaluated checkpoints under several variants, side by side."""
    names = list(variants)
    header = "| checkpoint | metric | " + " | ".join(names) + " | paper |"
    lines = [header, "|---:|---|" + "---:|" * len(names) + "---:|"]
    for checkpoint in checkpoints:
        for metric, key in (("crossed", "crossed_mean"), ("apples", "apples_per_agent_mean")):
            cells = [_fmt(*seed_stats(v.values(preset, checkpoint, key))) for v in variants.values()]
            paper, _ = paper_checkpoint_value(preset, checkpoint, metric)
            label = "agents crossed" if metric == "crossed" else "apples per agent"
            lines.append(f"| {checkpoint} | {label} | " + " | ".join(cells) + f" | {_paper(paper)} |")
    return lines


def band_plot(results: ReproduceResults, preset: str, path: str | Path) -> Path:
    """A PNG of the preset's training curves: each seed, the seeds' range as a band, the paper's printed points.

    Returns:
        The path written (atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctma.io.files import atomic_write_bytes

    figure, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, metric, ylabel in ((axes[0], "crossed_ema", "agents crossed (EMA)"),
                               (axes[1], "apples_ema", "apples per agent (EMA)")):
        episodes, band = results.curve_band(preset, metric)
        if len(episodes):
            ax.fill_between(episodes, band.min(axis=0), band.max(axis=0), alpha=0.25, label="seed range")
            for row in band:
                ax.plot(episodes, row, lw=0.6, alpha=0.6)
            ax.plot(episodes, band.mean(axis=0), lw=2, label=f"mean of {band.shape[0]} seeds")
        if metric == "crossed_ema":
            printed = paper_numbers.PRINTED_CURVES.get(preset, {})
            if printed:
                ax.plot(list(printed), list(printed.values()), "ko", ms=4, label="paper (printed)")
        ax.set_xlabel("episode")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    figure.suptitle(preset)
    figure.tight_layout()
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    plt.close(figure)
    path = Path(path)
    atomic_write_bytes(path, buffer.getvalue())
    return path

