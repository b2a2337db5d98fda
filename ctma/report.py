"""Reports: markdown tables, learning-curve plots and GIFs of a team playing."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ctma.sims.crossing.config import CrossingConfig

if TYPE_CHECKING:
    from ctma.pipeline import Pipeline


def _pm(mean: float | None, half: float | None, digits: int = 2) -> str:
    if mean is None:
        return "—"
    return f"{mean:.{digits}f}" if half is None else f"{mean:.{digits}f} ± {half:.{digits}f}"


def results_table(rows: dict[str, dict[str, Any]], highlight: str | None = None) -> str:
    """A markdown table of evaluation rows (crossed and apples per agent with 95% CIs)."""
    lines = [
        "| Team | Agents crossed (of 10) | Apples per agent | Steps to first crossing | Episodes |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, row in rows.items():
        label = f"**{name}**" if name == highlight else name
        first = row.get("first_crossing_mean")
        lines.append(
            f"| {label} | {_pm(row['crossed_mean'], row['crossed_ci'])} | "
            f"{_pm(row['apples_per_agent_mean'], row['apples_per_agent_ci'])} | "
            f"{'—' if first is None else f'{first:.0f}'} | {row['episodes']} × {row['steps']} |"
        )
    return "\n".join(lines)


def read_curve(metrics_csv: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(episodes, values) of one metric column of a training run (run 0)."""
    episodes, values = [], []
    with metrics_csv.open(newline="") as handle:
        for row in csv.DictReader(handle):
            if row.get("run", "0") == "0" and row.get(column):
                episodes.append(int(row["episode"]))
                values.append(float(row[column]))
    return np.asarray(episodes), np.asarray(values)


def plot_learning_curves(runs: dict[str, Path], path: Path) -> Path:
    """Plot crossed (EMA) and apples per agent against episodes for training runs; write a PNG atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctma.io.files import atomic_write_bytes

    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for label, run_dir in runs.items():
        metrics = run_dir / "metrics.csv"
        if not metrics.is_file():
            continue
        x, crossed = read_curve(metrics, "crossed_ema")
        left.plot(x, crossed, label=label)
        x, apples = read_curve(metrics, "apples_per_agent")
        if len(apples):
            window = max(1, len(apples) // 20)
            smooth = np.convolve(apples, np.ones(window) / window, mode="valid")
            right.plot(x[window - 1 :], smooth, label=label)
    left.set(title="Agents crossed (EMA 0.99)", xlabel="episode", ylabel="agents")
    right.set(title="Apples per agent (moving mean)", xlabel="episode", ylabel="apples")
    for axis in (left, right):
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    plt.close(figure)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def learning_curves_png(pipeline: Pipeline, path: Path) -> Path:
    """The learning curves of every follower candidate and of the temperature baseline."""
    runs = {f"follower {spec.label} (sims)": pipeline.step_dir("followers") / spec.label
            for spec in pipeline.config.followers}
    runs["temperature baseline (actual game)"] = pipeline.step_dir("evaluate") / "baseline"
    return plot_learning_curves(runs, path)


def team_gif(leader: Any, actor: Any, game: CrossingConfig, path: Path, every: int = 2, fps: int = 20) -> Path:
    """Play one episode of a (leader, follower actor) team on ``game`` and write it as a GIF.

    The leader must have been reset for one env; the episode runs in :func:`ctma.eval.episodes.play_episodes`.
    """
    from ctma.eval.episodes import EpisodeStep, play_episodes
    from ctma.sims.crossing.render import render_frame, write_video
    from ctma.sims.protocol import make_vec_sim

    env = make_vec_sim(game, 1)
    frames = []

    def keep(step: EpisodeStep) -> None:
        if step.frame % every == 0:
            frames.append(render_frame(env))

    play_episodes(env, actor, game.episode_length, zones=leader.zone_array, on_step=keep)
    write_video(frames, path, fps=fps)
    return path


def pipeline_report(
    pipeline: Pipeline,
    rows: dict[str, dict[str, Any]],
    team_label: str,
    results: dict[str, dict[str, Any]],
    curves: Path | None,
    gif: Path | None,
) -> str:
    """The markdown report of a pipeline run."""
    config = pipeline.config
    scout, leaders, strategist = results.get("scout", {}), results.get("leaders", {}), results.get("strategist", {})
    lines = [
        f"# CTMA pipeline report: {config.name}",
        "",
        f"Actual game: map `{config.game.map if chr(10) not in config.game.map else '<inline>'}`, rules "
        f"`{config.game.rules if isinstance(config.game.rules, str) else 'custom'}`, seed {config.seed}. "
        f"Crossed = ate an apple in region {config.crossed_region}.",
        "",
        "## The team against the temperature baseline (same evaluation episodes)",
        "",
        results_table(rows, highlight=team_label),
        "",
        f"Means with 95% t confidence intervals over episodes. The temperature baseline is the paper's pacifist "
        f"team trained in the actual game for {config.baseline.episodes} episodes of {config.baseline.steps} "
        f"steps from T0 = {config.baseline.t0} (Adam lr {config.baseline.lr:g}).",
        "",
        "## Step 1: scouts",
        "",
        f"Scout `{config.scout.label}` saw {scout.get('apples_seen')} apples and {scout.get('cells_known')} cells; "
        f"the strategist's goal is {scout.get('goal')} ({scout.get('food_in_goal')} apples in its 5×5 window). "
        f"Sims: {', '.join(s['name'] for s in scout.get('sims', []))}.",
        "",
        "## Step 3: leaders in the leader sim (followers frozen)",
        "",
    ]
    leader_rows = {name: {**row, "episodes": row["episodes"], "steps": row["steps"]}
                   for name, row in leaders.get("leaders", {}).items()}
    if leader_rows:
        lines += [results_table(leader_rows), ""]
        for name, row in leaders.get("leaders", {}).items():
            if "training" in row:
                t = row["training"]
                lines.append(
                    f"Leader `{name}` learned by CEM over {t['generations']} generations: score "
                    f"{t['initial_score']:.2f} (initial population) → {t['final_score']:.2f}."
                )
        lines.append("")
    choice = strategist.get("choice", {})
    lines += [
        "## Step 4: the strategist",
        "",
        f"On the actual game the master policy picks leader `{choice.get('leader')}` with followers "
        f"`{choice.get('follower')}`. On held-out variants its choice reaches "
        f"{_ratio(strategist.get('held_out_ratio'))} of the best per-variant choice "
        "(details: `steps/4_strategist/strategist.md`).",
        "",
    ]
    if curves is not None:
        lines += ["## Learning curves", "", f"![learning curves]({curves.name})", ""]
    if gif is not None:
        lines += ["## The team crossing", "", f"![team]({gif.name})", ""]
    return "\n".join(lines) + "\n"


def _ratio(value: Any) -> str:
    return "—" if value is None else f"{100 * float(value):.1f}%"
