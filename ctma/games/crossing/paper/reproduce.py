"""Reproduce the paper's experiments: train (preset, seed) grids, evaluate every checkpoint, report beside the paper.

A grid is a set of presets (``ctma presets``) times a set of seeds. Runs of the same shape (presets that differ
only in T0 or the zone, and all their seeds) share one process, one multi-run training directory, so the 6-run
baseline grid at 300 steps costs far less than 6 separate runs while each run keeps its own per-episode
REINFORCE update. The paper's experiments are named sets of presets:

* ``baseline`` — Table 3: one group per episode length (300: 6 T0 values; 600: 6; 1200: 4).
* ``static`` — Table 4: zones s1/s2/s3 x T0 1.5/2.0, 300 steps, one group.
* ``trajectory`` — Table 5: T7 (600 steps) and T8 (500 steps), T0 1.5/2.0 each, one group per trajectory.

Every run has an explicit seed and a run inside a batch equals the run alone, so a run's numbers do not depend on
its group or on the backend (local process pool or Ray, :mod:`ctma.experiments.backends`) that trained it. Each
group's directory resumes: finished training and existing evaluation reports are skipped. The results land in
``reproduce.json`` (:mod:`ctma.games.crossing.paper.results`), the tables and plots are made from it
(:mod:`ctma.games.crossing.paper.tables`).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ctma.config import ConfigError, build
from ctma.games.crossing.paper.presets import (
    BASELINE_GRID,
    EXPERIMENTS,
    FOLLOWER_T0,
    PRESETS,
    STATIC_ZONES,
    TRAJECTORY_STEPS,
)
from ctma.io.files import atomic_write_text
from ctma.training.config import TrainConfig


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


def seed_groups(
    presets: Sequence[str], seeds: Sequence[int], overrides: Sequence[str] = ()
) -> dict[str, TrainConfig]:
    """Training groups for a (preset, seed) grid: presets of one shape share a group (one process).

    Every run of a group is one (preset, seed) pair labelled ``{preset}_s{seed}`` with that explicit seed, so
    a run's numbers do not depend on which group or backend trains it (a run in a batch equals the run alone).

    Args:
        presets: Preset names (see ``ctma presets``).
        seeds: The root seeds; each preset is trained once per seed.
        overrides: ``key=value`` overrides applied to every preset (e.g. ``learn.stable_norm=false``).

    Raises:
        ConfigError: For an unknown preset, no seeds, repeated seeds or a bad override.
    """
    from ctma.config import apply_override

    unknown = [p for p in presets if p not in PRESETS]
    if unknown:
        raise ConfigError(f"unknown presets {unknown}; see `ctma presets` for the {len(PRESETS)} names")
    if not presets or not seeds:
        raise ConfigError("a seed grid needs at least one preset and one seed")
    if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise ConfigError(f"seeds must be distinct and >= 0, got {list(seeds)}")
    shaped: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for name in dict.fromkeys(presets):
        data = copy.deepcopy(PRESETS[name])
        for item in overrides:
            apply_override(data, item)
        shaped.setdefault(_shape_key(data), []).append((name, data))
    named = {frozenset(c.run_labels()): name for name, c in groups().items()}
    out: dict[str, TrainConfig] = {}
    for members in shaped.values():
        # A whole experiment group keeps its short name (baseline_300, static, traj_T8, ...).
        group_name = named.get(frozenset(n for n, _ in members)) or "+".join(n for n, _ in members)
        base = copy.deepcopy(members[0][1])
        base["name"] = group_name
        base["seed"] = min(seeds)
        base["runs"] = [
            {"label": f"{name}_s{seed}", "seed": seed, "t0": data["learn"]["t0"], "zones": data["zones"]}
            for name, data in members
            for seed in seeds
        ]
        out[group_name] = build(TrainConfig, base)
    return out


def _shape_key(data: dict[str, Any]) -> str:
    """What must be equal for presets to share one process: all but the name, T0 and the zone schedule."""
    import json

    rest = copy.deepcopy(data)
    rest.pop("name", None)
    rest.pop("zones", None)
    rest.get("learn", {}).pop("t0", None)
    return json.dumps(rest, sort_keys=True, default=str)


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


def experiment_presets(experiments: Sequence[str]) -> list[str]:
    """The presets of the chosen experiments, in the paper's order (each group's runs, group by group)."""
    return [label for config in groups(experiments).values() for label in config.run_labels()]


def scaled(
    config: TrainConfig, episodes: int | None, checkpoint_every: int | None, seed: int | None = None
) -> TrainConfig:
    """A group with another budget (the temperature still anneals over the episodes trained)."""
    data = config.model_dump(mode="json")
    if seed is not None:
        data["seed"] = seed
    if episodes is not None:
        data["episodes"] = episodes
        data["learn"].pop("episodes", None)
    if checkpoint_every is not None:
        data["checkpoint_every"] = checkpoint_every
    return build(TrainConfig, data)


def run_group(
    config: TrainConfig,
    out: str | Path,
    eval_episodes: int,
    progress: bool = False,
    *,
    until: int | None = None,
    device: str = "cpu",
    train_runs: bool = True,
) -> dict[str, dict[int, str]]:
    """Train (or resume) one group, then evaluate each of its checkpoints; return the report paths.

    Finished training and existing evaluation reports are skipped, so calling it again after a crash (or on a
    retried worker) resumes where the group stopped.

    Args:
        config: The group's config.
        out: The grid's output directory; the group lives in ``out / config.name``.
        eval_episodes: Episodes per evaluation case.
        progress: Show a progress bar.
        until: Train only up to this episode (the schedules stay those of the full run), e.g. to look at the
            first 1000 episodes of a 3000-episode grid and continue it later.
        device: Where the networks run (``"cpu"``, ``"cuda"`` or ``"auto"``).
        train_runs: False evaluates the checkpoints the group already has and trains nothing (a group without
            a run directory yet gives no reports).

    Returns:
        ``{run label: {checkpoint episode: path of its evaluation report (JSON)}}``.
    """
    from ctma.io.runs import RunDir
    from ctma.training.run import eval_report_paths, evaluate_checkpoint, train

    run_dir = Path(out) / config.name
    target = config.episodes if until is None else min(until, config.episodes)
    labels = config.run_labels()
    if not train_runs and not (run_dir / "run.json").is_file():
        return {label: {} for label in labels}
    if (run_dir / "run.json").is_file():
        run = RunDir.open(run_dir)
        latest = run.latest_checkpoint()
        if train_runs and (latest is None or latest[0] < target):
            run = train(config, run_dir, resume=True, progress=progress, stop_after=target, device=device)
    else:
        run = train(config, run_dir, progress=progress, stop_after=target, device=device)
    reports: dict[str, dict[int, str]] = {label: {} for label in labels}
    for episode in sorted(e for e in run.checkpoints() if e <= target):
        paths = [eval_report_paths(run, episode, label)[0] for label in labels]
        missing = [r for r, path in enumerate(paths) if not path.is_file()]
        if missing:
            evaluate_checkpoint(run, episode, missing, episodes=eval_episodes, device=device)
        for label, path in zip(labels, paths, strict=True):
            reports[label][episode] = str(path)
    return reports


def check_existing(configs: Sequence[TrainConfig], out: Path) -> None:
    """Refuse, before anything is trained, a group directory that holds a run of another config.

    Raises:
        ConfigError: Naming the directory and what to do.
    """
    from ctma.io.runs import RunDir
    from ctma.training.run import fingerprint, load_run_config

    for config in configs:
        run_dir = out / config.name
        if not (run_dir / "run.json").is_file():
            continue
        own = load_run_config(RunDir.open(run_dir))
        if fingerprint(own) != fingerprint(config):
            raise ConfigError(
                f"{str(run_dir)!r} holds a run of another configuration; rerun `ctma reproduce` with the options "
                "that started it (--presets, --seeds, --episodes, --checkpoint-every, --set) or choose a new --out"
            )


def plan(
    *,
    experiments: Sequence[str] | None = None,
    presets: Sequence[str] | None = None,
    seeds: Sequence[int] = (0,),
    overrides: Sequence[str] = (),
    episodes: int | None = None,
    checkpoint_every: int | None = None,
) -> tuple[list[str], list[TrainConfig]]:
    """The presets and the training groups of a grid (validated; nothing is written).

    Raises:
        ConfigError: For unknown experiments or presets, bad seeds, overrides or budgets.
    """
    names = list(presets or [])
    if experiments or not names:
        names += experiment_presets(experiments or EXPERIMENTS)
    names = list(dict.fromkeys(names))
    configs = [scaled(c, episodes, checkpoint_every) for c in seed_groups(names, seeds, overrides).values()]
    return names, configs


def reproduce(
    out: str | Path,
    experiments: Sequence[str] | None = None,
    *,
    presets: Sequence[str] | None = None,
    seeds: Sequence[int] = (0,),
    overrides: Sequence[str] = (),
    episodes: int | None = None,
    checkpoint_every: int | None = None,
    until: int | None = None,
    eval_episodes: int = 30,
    backend: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    device: str = "cpu",
    gpus_per_task: float | None = None,
    report_only: bool = False,
    progress: bool = True,
) -> Path:
    """Train, evaluate and report a (preset, seed) grid into ``out``; return the markdown report's path.

    Writes ``out/reproduce.json`` (:class:`~ctma.games.crossing.paper.results.ReproduceResults`), ``out/reproduce.md``
    (tables beside the paper's numbers) and ``out/curves_{preset}.png`` (seed bands). Each group resumes where it
    stopped, so a grid that was stopped and started again skips finished work.

    Args:
        out: The grid's directory.
        experiments: The paper's experiments (``baseline``, ``static``, ``trajectory``), as presets.
        presets: Presets to train (with ``experiments``: both); neither means every experiment.
        seeds: Root seeds; every preset is trained once per seed.
        overrides: ``key=value`` overrides for every preset (e.g. ``learn.stable_norm=false``).
        episodes: Episodes per run instead of the paper's 3000 (the temperature anneals over them).
        checkpoint_every: Checkpoint spacing instead of the paper's 500.
        until: Train only up to this episode (see :func:`run_group`).
        eval_episodes: Episodes per evaluation case (the paper: 30).
        backend: ``"local"`` (in-process, or a process pool for ``jobs`` > 1) or ``"ray"``.
        jobs: Groups trained side by side (local default 1; Ray default: all the cluster's CPUs).
        address: A Ray cluster's address (``backend="ray"``; default: a local Ray started for the grid).
        device: Where the networks run. On Ray, ``cuda`` is checked on the workers (the driver may have no GPU)
            and each task reserves ``gpus_per_task`` GPUs.
        gpus_per_task: Ray only: GPUs each group reserves (default 1 with an explicit ``cuda`` device, else 0;
            a fraction lets groups share a GPU).
        report_only: Train nothing: evaluate the checkpoints the grid has so far and report them (e.g. while
            the grid trains elsewhere).
        progress: Show progress.

    Raises:
        ConfigError: For bad options or an ``out`` holding a grid of other options (before anything is written).
    """
    from ctma.experiments.backends import run_groups
    from ctma.games.crossing.paper.results import CURVE_EVERY, collect
    from ctma.games.crossing.paper.tables import band_plot, grid_markdown

    out = Path(out)
    if jobs is not None and jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    if eval_episodes < 2:
        raise ConfigError(f"eval_episodes must be >= 2 (for confidence intervals), got {eval_episodes}")
    if until is not None and until < 1:
        raise ConfigError(f"until must be >= 1, got {until}")
    gpus = _gpus_per_task(backend, device, gpus_per_task)  # a bad or missing device fails before anything is written
    names, configs = plan(experiments=experiments, presets=presets, seeds=seeds, overrides=overrides,
                          episodes=episodes, checkpoint_every=checkpoint_every)
    check_existing(configs, out)
    in_place = progress and (jobs or 1) == 1 and backend == "local"  # per-run bars only in this process
    tasks = [
        {"config": config, "out": str(out), "eval_episodes": eval_episodes, "progress": in_place,
         "until": until, "device": device, "train_runs": not report_only}
        for config in configs
    ]
    run_groups(run_group, tasks, backend=backend, jobs=jobs, address=address,  # type: ignore[arg-type]
               shared_dir=out if backend == "ray" else None, progress=progress and (jobs or 1) > 1,
               gpus_per_task=gpus)
    shortest = min(c.episodes for c in configs)
    # The original printed its curves every 200 episodes; a small-budget grid still gets ~10 points.
    curve_every = CURVE_EVERY if shortest >= 10 * CURVE_EVERY else max(1, shortest // 10)
    results = collect([out / c.name for c in configs], presets=names, seeds=list(seeds),
                      overrides=list(overrides), eval_episodes=eval_episodes, curve_every=curve_every)
    results.save(out / "reproduce.json")
    for preset in names:
        band_plot(results, preset, out / f"curves_{preset}.png")
    report = out / "reproduce.md"
    atomic_write_text(report, grid_markdown(results))
    return report


def _gpus_per_task(backend: str, device: str, gpus_per_task: float | None) -> float:
    """The GPUs each Ray task reserves; checks the device (here, or only its name when Ray's workers run it)."""
    from ctma.learn.device import check_device_name, resolve_device, wants_cuda

    if gpus_per_task is not None and not gpus_per_task >= 0:
        raise ConfigError(f"gpus_per_task must be >= 0, got {gpus_per_task!r}")
    if backend != "ray":
        if gpus_per_task:
            raise ConfigError("gpus_per_task is for --backend ray; the local backend uses this machine's GPUs")
        resolve_device(device)
        return 0.0
    check_device_name(device)  # the driver may have no GPU; the workers resolve the device themselves
    if gpus_per_task is not None:
        return float(gpus_per_task)
    return 1.0 if wants_cuda(device) else 0.0
