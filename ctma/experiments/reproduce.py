"""Reproduce the paper's experiments: train its grids, evaluate every checkpoint, print its tables beside ours.

Configs of the same shape share one process (one multi-run training directory), so the 6-run baseline grid
at 300 steps costs far less than 6 separate runs while each run keeps its own per-episode REINFORCE update:

* ``baseline`` — Table 3: one group per episode length (300: 6 T0 values; 600: 6; 1200: 4).
* ``static`` — Table 4: zones s1/s2/s3 x T0 1.5/2.0, 300 steps, one group.
* ``trajectory`` — Table 5: T7 (600 steps) and T8 (500 steps), T0 1.5/2.0 each, one group per trajectory.

Groups run one after another, or side by side in a local process pool (``jobs``). Each group's directory can be
resumed: finished training and existing evaluation reports are skipped.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from ctma.config import ConfigError, build
from ctma.eval.protocol import EvalReport
from ctma.experiments import paper_numbers
from ctma.experiments.config import TrainConfig
from ctma.experiments.paper import BASELINE_GRID, FOLLOWER_T0, PRESETS, STATIC_ZONES, TRAJECTORY_STEPS
from ctma.io.files import atomic_write_text

EXPERIMENTS = ("baseline", "static", "trajectory")


def groups(experiments: Sequence[str] = EXPERIMENTS) -> dict[str, TrainConfig]:
    """The training groups (one multi-run TrainConfig each) of the chosen experiments."""
    unknown = [e for e in experiments if e not in EXPERIMENTS]
    if unknown:
        raise ConfigError(f"unknown experiments {unknown}; allowed: {', '.join(EXPERIMENTS)}")
    out: dict[str, TrainConfig] = {}
    if "baseline" in experiments:
        for steps in (300, 600, 1200):
            names = [f"baseline_t{_t0(t0)}_{steps}" for t0, lengths in BASELINE_GRID.items() if steps in lengths]
            out[f"baseline_{steps}"] = _group(f"baseline_{steps}", names, "t0")
    if "static" in experiments:
        names = [f"static_{zone}_t{_t0(t0)}" for zone in STATIC_ZONES for t0 in FOLLOWER_T0]
        out["static"] = _group("static", names, "zones")
    if "trajectory" in experiments:
        for trajectory in TRAJECTORY_STEPS:
            names = [f"traj_{trajectory}_t{_t0(t0)}" for t0 in FOLLOWER_T0]
            out[f"traj_{trajectory}"] = _group(f"traj_{trajectory}", names, "t0")
    return out


def _t0(t0: float) -> str:
    return f"{t0:g}" if t0 != int(t0) else f"{t0:.1f}"


def _group(name: str, presets: list[str], varies: str) -> TrainConfig:
    """One multi-run config from presets that differ only in T0 (and, for ``varies="zones"``, the zone)."""
    base = copy.deepcopy(PRESETS[presets[0]])
    base["name"] = name
    runs = []
    for preset_name in presets:
        preset = PRESETS[preset_name]
        run: dict[str, Any] = {"label": preset_name, "t0": preset["learn"]["t0"]}
        if varies == "zones":
            run["zones"] = preset["zones"]
        runs.append(run)
    base["runs"] = runs
    return build(TrainConfig, base)


def scaled(config: TrainConfig, episodes: int | None, checkpoint_every: int | None, seed: int) -> TrainConfig:
    """A group with another budget (the temperature still anneals over the episodes trained)."""
    data = config.model_dump(mode="json")
    data["seed"] = seed
    if episodes is not None:
        data["episodes"] = episodes
        data["learn"].pop("episodes", None)
    if checkpoint_every is not None:
        data["checkpoint_every"] = checkpoint_every
    return build(TrainConfig, data)


def run_group(config: TrainConfig, out: Path, eval_episodes: int, progress: bool = False) -> dict[str, Any]:
    """Train (or resume) one group, then evaluate each checkpoint of each run; return report paths."""
    from ctma.experiments.train import eval_report_paths, evaluate_checkpoint, train
    from ctma.io.runs import RunDir

    run_dir = out / config.name
    if (run_dir / "run.json").is_file():
        run = RunDir.open(run_dir)
        latest = run.latest_checkpoint()
        if latest is None or latest[0] < config.episodes:
            run = train(config, run_dir, resume=True, progress=progress)
    else:
        run = train(config, run_dir, progress=progress)
    labels = config.run_labels()
    reports: dict[str, dict[int, str]] = {label: {} for label in labels}
    for episode in run.checkpoints():
        paths = [eval_report_paths(run, episode, label)[0] for label in labels]
        missing = [r for r, path in enumerate(paths) if not path.is_file()]
        if missing:
            evaluate_checkpoint(run, episode, missing, episodes=eval_episodes)
        for label, path in zip(labels, paths, strict=True):
            reports[label][episode] = str(path)
    return reports


def reproduce(
    out: str | Path,
    experiments: Sequence[str] = EXPERIMENTS,
    *,
    episodes: int | None = None,
    checkpoint_every: int | None = None,
    eval_episodes: int = 30,
    seed: int = 0,
    jobs: int = 1,
    progress: bool = True,
) -> Path:
    """Train, evaluate and report the chosen experiments into ``out``; return the report's path."""
    out = Path(out)
    if jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    if eval_episodes < 2:
        raise ConfigError(f"eval_episodes must be >= 2 (for confidence intervals), got {eval_episodes}")
    configs = [scaled(c, episodes, checkpoint_every, seed) for c in groups(experiments).values()]
    if jobs == 1:
        results = [run_group(c, out, eval_episodes, progress) for c in configs]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(run_group, configs, [out] * len(configs), [eval_episodes] * len(configs)))
    paths: dict[str, dict[int, str]] = {}
    for result in results:
        paths.update(result)
    report = out / "reproduce.md"
    atomic_write_text(report, report_markdown(paths))
    return report


def report_markdown(paths: dict[str, dict[int, str]]) -> str:
    """Our numbers beside the paper's, per experiment and checkpoint."""
    reports = {label: {ep: EvalReport.load(p) for ep, p in by_ep.items()} for label, by_ep in paths.items()}
    lines = ["# Reproduction of the paper's experiments", ""]
    baseline = {k: v for k, v in reports.items() if k.startswith("baseline_")}
    if baseline:
        lines += ["## Baseline (paper Table 5): crossed / apples per agent, ours (paper)", ""]
        lines += _baseline_table(baseline)
    for kind, table, settings in (
        ("static", paper_numbers.TABLE6_STATIC, ("s2", "s3")),
        ("traj", paper_numbers.TABLE7_TRAJECTORY, ("T7", "T8")),
    ):
        rows = {k: v for k, v in reports.items() if k.startswith(f"{kind}_")}
        if rows:
            title = "Static followers (paper Table 6)" if kind == "static" else "Trajectory followers (paper Table 7)"
            lines += [f"## {title}: mean over the 8 trajectories and settings {settings}, ours (paper)", ""]
            lines += _aggregate_table(rows, table, settings)
    return "\n".join(lines) + "\n"


def _cell(ours: float | None, paper: float | None) -> str:
    text = "—" if ours is None else f"{ours:.2f}"
    return text if paper is None else f"{text} ({paper:g})"


def _baseline_table(reports: dict[str, dict[int, EvalReport]]) -> list[str]:
    episodes = sorted({ep for by_ep in reports.values() for ep in by_ep})
    lines = ["| Config | " + " | ".join(str(e) for e in episodes) + " |", "|---" * (len(episodes) + 1) + "|"]
    for label, by_ep in reports.items():
        paper_apples, paper_crossed = paper_numbers.BASELINE.get(label, ((), ()))
        cells = []
        for ep in episodes:
            report = by_ep.get(ep)
            k = paper_numbers.CHECKPOINTS.index(ep) if ep in paper_numbers.CHECKPOINTS else None
            if report is None:
                cells.append("—")
                continue
            case = report.cases[0]
            pc = paper_crossed[k] if k is not None and paper_crossed else None
            pa = paper_apples[k] if k is not None and paper_apples else None
            cells.append(f"{_cell(case.crossed_mean, pc)} / {_cell(case.apples_per_agent_mean, pa)}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _aggregate_table(
    reports: dict[str, dict[int, EvalReport]],
    paper: dict[float, tuple[tuple[float, ...], tuple[float, ...]]],
    settings: tuple[str, ...],
) -> list[str]:
    from ctma.eval.protocol import aggregate

    episodes = sorted({ep for by_ep in reports.values() for ep in by_ep})
    lines = ["| T0 | metric | " + " | ".join(str(e) for e in episodes) + " |", "|---" * (len(episodes) + 2) + "|"]
    for t0 in FOLLOWER_T0:
        labels = [label for label in reports if label.endswith(f"_t{_t0(t0)}") and any(s in label for s in settings)]
        crossed_cells, apples_cells = [], []
        for ep in episodes:
            chosen = [reports[label][ep] for label in labels if ep in reports[label]]
            k = paper_numbers.CHECKPOINTS.index(ep) if ep in paper_numbers.CHECKPOINTS else None
            pc, pa = (paper[t0][0][k], paper[t0][1][k]) if k is not None and t0 in paper else (None, None)
            if len(chosen) != len(labels) or not chosen:
                crossed_cells.append(_cell(None, pc))
                apples_cells.append(_cell(None, pa))
                continue
            row = aggregate(chosen)
            crossed_cells.append(_cell(row.crossed, pc))
            apples_cells.append(_cell(row.apples_per_agent, pa))
        lines.append(f"| {t0:g} | crossed | " + " | ".join(crossed_cells) + " |")
        lines.append(f"| {t0:g} | apples/agent | " + " | ".join(apples_cells) + " |")
    return [*lines, ""]
