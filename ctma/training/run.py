"""Run a training config into a run directory: metrics, checkpoints, resume, evaluation of checkpoints.

:func:`train` is what ``ctma train`` calls. A run killed at any moment and resumed with :func:`train` on the same
directory (``resume=True``) continues from its last checkpoint: the metrics written after it are dropped and the
trainer's parameters, optimizer moments and sampling streams are restored, so the resumed run ends bit-identical
to an uninterrupted one with the same seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from ctma.config import ConfigError, build, dump_yaml, load_config, load_yaml
from ctma.cultures import make_culture
from ctma.eval.protocol import EvalReport, evaluate
from ctma.io.checkpoint import CheckpointError, config_fingerprint, load_checkpoint, save_checkpoint
from ctma.io.locks import lock_run_dir
from ctma.io.runs import MetricsLog, RunDir, RunDirError
from ctma.learn.device import resolve_device
from ctma.learn.networks import game_network_sizes
from ctma.learn.trainer import MultiRunTrainer
from ctma.seeding import derive_seed
from ctma.sims.zones import make_schedule
from ctma.training.config import TrainConfig
from ctma.training.extend import (
    checkpoint_fingerprints,
    extend_run,
    extension_blocker,
    finish_interrupted_extension,
)

RUN_KIND = "train"
CHECKPOINT_KIND = "trainer"
# "crossed" and "crossed_ema" hold the game's success metric (the Crossing's: agents crossed) under the columns
# metrics.csv always had, so that every run's file reads as before.
METRIC_FIELDS = [
    "episode", "run", "label", "seed", "temperature", "env_reward", "culture_reward", "apples_per_agent",
    "crossed", "crossed_ema", "grad_norm_max", "wall_s",
]

EpisodeCallback = Callable[[list[dict[str, Any]]], Any]


def build_trainer(
    config: TrainConfig, callbacks: Sequence[EpisodeCallback] = (), *, device: str | torch.device = "cpu"
) -> MultiRunTrainer:
    """The multi-run trainer a config describes (fresh parameters from the runs' seeds), its networks on
    ``device`` (see :func:`resolve_device`; a runtime choice, not part of the config)."""
    env = config.env.model_copy(update={"episode_length": config.steps})
    size = (env.grid.width, env.grid.height)
    schedules = [make_schedule(z, map_size=size) for z in config.zone_schedules()]
    per_run = config.run_zone_schedules()
    culture = make_culture(config.culture, teams=env.team_of)
    trainer = MultiRunTrainer(
        config.run_seeds(),
        config.run_learn_configs(),
        env=env,
        steps=config.steps,
        envs_per_run=config.envs_per_run,
        culture=culture,
        zone_schedule=[make_schedule(z, map_size=size) for z in per_run] if per_run else schedules[0],
        callbacks=list(callbacks),
        crossed_region=config.metric_region(),
        device=resolve_device(device),
    )
    if len(schedules) > 1:
        # Multi-task runs: env b of every run follows schedule b mod len (the rollout takes one per env).
        trainer.zone_schedules = [
            schedules[b % len(schedules)] for _ in range(config.num_runs) for b in range(config.envs_per_run)
        ]
    return trainer


def check_trainer_inputs(config: TrainConfig) -> None:
    """Check what :func:`build_trainer` would refuse, without building its networks, optimiser or sims:
    validating a config (``ctma train``, a ``Pipeline``'s plan) must cost nothing and allocate nothing.

    Checked: every zone schedule on the game's map, the culture with the game's teams, and the shapes the
    game declares against what the network takes (:func:`~ctma.learn.networks.game_network_sizes`).

    Raises:
        ConfigError: For a culture id or params the registry refuses.
        ValueError: For a zone off the map or shapes the network cannot take, in one line.
    """
    env = config.env.model_copy(update={"episode_length": config.steps})
    size = (env.grid.width, env.grid.height)
    for zone in [*config.zone_schedules(), *(config.run_zone_schedules() or [])]:
        make_schedule(zone, map_size=size)
    make_culture(config.culture, teams=env.team_of)
    game_network_sizes(env)


def fingerprint(config: TrainConfig) -> str:
    """The fingerprint that ties checkpoints to the config that made them."""
    return config_fingerprint(config)


def train(
    config: TrainConfig | None,
    out: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
    callbacks: Sequence[EpisodeCallback] = (),
    device: str | torch.device = "cpu",
) -> RunDir:
    """Train ``config`` into the run directory ``out`` (or resume it).

    Args:
        config: The config; with ``resume`` it may be None (the run's own config is used) and otherwise must
            equal the run's config.
        out: The run directory: new (or empty) unless ``resume``.
        resume: Continue the run in ``out`` from its last checkpoint (a finished run is left as it is).
        progress: Show a progress bar with ETA.
        stop_after: Stop after this many episodes in total (as if killed after a checkpoint-free stretch);
            used by tests and by runs on a time budget.
        callbacks: Extra callables called with each episode's per-run metrics.
        device: Where the networks train: ``"auto"``, ``"cpu"``, ``"cuda"`` (see :func:`resolve_device`). Not
            part of the config: a run may resume on another device.

    Returns:
        The run directory.

    Raises:
        ConfigError / RunDirError / CheckpointError: For a bad config, a directory that is not a run (or would
            be overwritten) or a checkpoint from another config or corrupt. Nothing is written in those cases.
        RunDirInUseError: If another process is writing the run directory (each holds its lock).
    """
    out = Path(out)
    device = resolve_device(device)  # a bad device name fails before anything is written
    if resume:
        RunDir.open(out, kind=RUN_KIND)  # a path that is not a run gets no lock file
        existed = True
    else:
        if config is None:
            raise ConfigError("a config is needed to start a new run")
        check_config(config)
        RunDir.check_new(out)
        existed = out.exists()
    with lock_run_dir(out):
        run, config, start_episode, state = _open_run(config, out, resume, existed)
        if start_episode < config.episodes:  # a finished run resumes to itself: nothing to train
            _train_episodes(run, config, start_episode, state, progress, stop_after, callbacks, device=device)
    return run


def check_config(config: TrainConfig) -> None:
    """Check everything a run of ``config`` needs before anything is written (registry ids, the zone schedules
    and the evaluation protocol on the map, the tensorboard extra).

    Raises:
        ConfigError: Naming what is wrong.
    """
    from ctma.eval.protocol import protocol_cases

    check_trainer_inputs(config)
    grid = config.env.grid
    protocol_cases(config.evaluation_protocol(), map_size=(grid.width, grid.height))
    if config.tensorboard:
        _require_tensorboard()


def _train_episodes(
    run: RunDir,
    config: TrainConfig,
    start_episode: int,
    state: dict[str, Any] | None,
    progress: bool,
    stop_after: int | None,
    callbacks: Sequence[EpisodeCallback],
    *,
    device: torch.device,
) -> None:
    """The training loop of :func:`train` (the caller holds the run directory's lock)."""
    run_fingerprint = run.info["fingerprint"]
    trainer = build_trainer(config, callbacks, device=device)
    if state is not None:
        trainer.load_state_dict(state)
    log = MetricsLog(run, METRIC_FIELDS, keep_until_episode=start_episode)
    writer = _tensorboard_writer(run) if config.tensorboard else None
    labels = config.run_labels()
    end = config.episodes if stop_after is None else min(config.episodes, stop_after)
    try:
        with _progress(progress, config.name, start_episode, config.episodes, trainer.success.name) as advance:
            for episode in range(start_episode, end):
                began = time.perf_counter()
                metrics = trainer.train_episode()
                wall = time.perf_counter() - began
                for row in metrics:
                    log.append(_metric_row(row, labels, wall))
                    if writer is not None:
                        _write_tensorboard(writer, row, labels)
                done = episode + 1
                if done % config.checkpoint_every == 0 or done == config.episodes:
                    save_checkpoint(
                        run.checkpoint_path(done),
                        {"trainer": trainer.state_dict(), "episode": done},
                        kind=CHECKPOINT_KIND,
                        fingerprint=run_fingerprint,
                    )
                advance(metrics)
                if trainer.stop_requested:
                    break
    finally:
        log.close()
        if writer is not None:
            writer.close()


def _open_run(
    config: TrainConfig | None, out: Path, resume: bool, existed: bool
) -> tuple[RunDir, TrainConfig, int, dict[str, Any] | None]:
    """Create or reopen the run directory (its lock held); return it, its config, the first episode to train
    and the state."""
    if not resume:
        if config is None:
            raise ConfigError("a config is needed to start a new run")
        run = RunDir.create(
            out, kind=RUN_KIND, config_yaml=dump_yaml(config), fingerprint=fingerprint(config), existed=existed
        )
        return run, config, 0, None
    run = RunDir.open(out, kind=RUN_KIND)
    run.remove_orphans()
    finish_interrupted_extension(run)
    own = load_run_config(run)
    if config is not None and fingerprint(config) != fingerprint(own):
        why = extension_blocker(own, config, _episodes_trained(run))
        if why is not None:
            raise ConfigError(
                f"the config given differs from the run's own config in {str(out)!r} and cannot extend it: "
                f"{why}; resume without a config (or with the same one)"
            )
        extend_run(run, own, config)
        own = config
    latest = run.latest_checkpoint()
    if latest is None:
        return run, own, 0, None
    episode, path = latest
    return run, own, episode, _load_state(run, path, own)


def can_continue(config: TrainConfig, out: str | Path) -> bool:
    """Whether ``train(config, out, resume=True)`` continues the run in ``out``: a run of the same config, or
    one that ``config`` extends exactly to a larger budget (:mod:`ctma.training.extend`)."""
    try:
        run = RunDir.open(out, kind=RUN_KIND)
        own = load_run_config(run)
    except (RunDirError, ConfigError):
        return False
    return fingerprint(config) == fingerprint(own) or extension_blocker(own, config, _episodes_trained(run)) is None


def _episodes_trained(run: RunDir) -> int:
    """The episodes a run has trained, as far as it can resume: its latest checkpoint's."""
    latest = run.latest_checkpoint()
    return latest[0] if latest else 0


def _load_state(run: RunDir, path: Path, config: TrainConfig) -> dict[str, Any]:
    """The trainer state of checkpoint ``path`` for the run's current ``config``, checked against the configs
    the run has had."""
    state, header = load_checkpoint(path, kind=CHECKPOINT_KIND)
    if header["fingerprint"] not in checkpoint_fingerprints(run):
        raise CheckpointError(
            f"checkpoint {str(path)!r} comes from another configuration (fingerprint {header['fingerprint']}, "
            f"this run's is {run.info['fingerprint']}); resume with the run's own config"
        )
    trainer_state = dict(state["trainer"])
    if header["fingerprint"] != run.info["fingerprint"]:
        # Saved before the run was extended: its schedule length was the old budget's, which the extension
        # check found to make no difference to the episodes trained so far.
        meta = dict(trainer_state["meta"])
        now = config.run_learn_configs()
        meta["configs"] = [
            {**saved, "episodes": mine.episodes} for saved, mine in zip(meta["configs"], now, strict=True)
        ]
        trainer_state["meta"] = meta
    return trainer_state


def load_run_config(run: RunDir) -> TrainConfig:
    """The config stored in a run directory, read back as it was written (no path in it is resolved again)."""
    return load_config(TrainConfig, load_yaml(run.path / "config.yaml"))


def load_trainer(
    run: RunDir, checkpoint: int | None = None, *, device: str | torch.device = "cpu"
) -> tuple[TrainConfig, MultiRunTrainer, int]:
    """A trainer restored from one of a run's checkpoints (default: the latest), its networks on ``device``
    (checkpoints hold CPU tensors: any device loads any checkpoint).

    Raises:
        ConfigError: If the run has no checkpoint, or not the one asked for (listing those it has).
    """
    config = load_run_config(run)
    checkpoints = run.checkpoints()
    if not checkpoints:
        raise ConfigError(f"run {str(run.path)!r} has no checkpoint yet")
    episode = checkpoint if checkpoint is not None else max(checkpoints)
    if episode not in checkpoints:
        raise ConfigError(f"run {str(run.path)!r} has no checkpoint {episode}; it has {sorted(checkpoints)}")
    # The fingerprints recorded in the marker: later ctma versions may add config fields with defaults.
    trainer = build_trainer(config, device=device)
    trainer.load_state_dict(_load_state(run, checkpoints[episode], config))
    return config, trainer, episode


def evaluate_checkpoint(
    run: RunDir,
    checkpoint: int | None = None,
    runs: Sequence[int] | None = None,
    *,
    episodes: int | None = None,
    temperature: float | None = None,
    protocol_overrides: dict[str, Any] | None = None,
    write: bool = True,
    on_progress: Callable[[str, int, int], None] | None = None,
    device: str | torch.device = "cpu",
) -> dict[int, EvalReport]:
    """Evaluate a checkpoint of a run with its evaluation protocol, one report per run of the config.

    Args:
        run: The run directory.
        checkpoint: Episode count of the checkpoint (default: the latest).
        runs: Which runs of a multi-run config (default: all).
        episodes: Override the protocol's episodes per case.
        temperature: Override the sampling temperature (default: the config's ``eval_temperature``).
        protocol_overrides: Other fields of the protocol to override.
        write: Write ``eval/ep{N}_{label}.json`` and ``.md`` into the run directory (holding its lock).
        on_progress: Called as ``on_progress(label, steps_done, steps_total)`` while each run is evaluated.
        device: Where the policies run (see :func:`resolve_device`); the engine stays on the CPU.

    Returns:
        The reports by run index.

    Raises:
        ConfigError: For a checkpoint the run does not have, a run index out of range, or a bad override.
        RunDirInUseError: With ``write``, if another process is writing the run directory.
    """
    config = load_run_config(run)
    device = resolve_device(device)
    chosen = list(range(config.num_runs)) if runs is None else list(runs)
    bad = [r for r in chosen if not 0 <= r < config.num_runs]
    if bad:
        raise ConfigError(
            f"run {bad[0]} does not exist in {str(run.path)!r}: its config has {config.num_runs} run(s), "
            f"indices 0..{config.num_runs - 1} ({', '.join(config.run_labels())})"
        )
    if not write:
        return _evaluate_runs(
            run, checkpoint, chosen, episodes, temperature, protocol_overrides, False, on_progress, device=device
        )
    with lock_run_dir(run.path):
        return _evaluate_runs(
            run, checkpoint, chosen, episodes, temperature, protocol_overrides, True, on_progress, device=device
        )


def _evaluate_runs(
    run: RunDir,
    checkpoint: int | None,
    runs: list[int],
    episodes: int | None,
    temperature: float | None,
    protocol_overrides: dict[str, Any] | None,
    write: bool,
    on_progress: Callable[[str, int, int], None] | None,
    *,
    device: torch.device,
) -> dict[int, EvalReport]:
    """The body of :func:`evaluate_checkpoint` (runs checked; the lock held when writing)."""
    config, trainer, episode = load_trainer(run, checkpoint, device=device)
    protocol = config.evaluation_protocol()
    update = dict(protocol_overrides or {})
    if episodes is not None:
        update["episodes"] = episodes
    if update:
        protocol = build(type(protocol), {**protocol.model_dump(), **update})
    labels = config.run_labels()
    reports = {}
    for r in runs:
        temp = _eval_temperature(config, trainer, r, temperature)
        seed = derive_seed(config.run_seeds()[r], "eval", episode)

        def factory(case: str, num_envs: int, r: int = r, temp: float = temp, seed: int = seed) -> Any:
            return trainer.actor(r, temperature=temp, seed=derive_seed(seed, case))

        label = f"{config.name}/{labels[r]}@{episode}"

        def step_progress(done: int, total: int, label: str = label) -> None:
            if on_progress is not None:
                on_progress(label, done, total)

        report = evaluate(
            factory, config.env, protocol, factory=True, label=label,
            meta={"checkpoint": episode, "run": labels[r], "temperature": temp}, on_progress=step_progress,
        )
        reports[r] = report
        if write:
            json_path, md_path = eval_report_paths(run, episode, labels[r])
            report.to_json(json_path)
            from ctma.io.files import atomic_write_text

            atomic_write_text(md_path, report.to_markdown(title=report.label) + "\n")
    return reports


def eval_report_paths(run: RunDir, episode: int, label: str) -> tuple[Path, Path]:
    """Where the evaluation of checkpoint ``episode`` of run ``label`` is written (JSON, markdown)."""
    stem = f"ep{episode:06d}_{label}"  # labels may hold dots (t1.0), so no with_suffix
    return run.path / "eval" / f"{stem}.json", run.path / "eval" / f"{stem}.md"


def _eval_temperature(config: TrainConfig, trainer: MultiRunTrainer, run: int, override: float | None) -> float:
    if override is not None:
        if not override > 0:
            raise ConfigError(f"temperature must be > 0, got {override}")
        return float(override)
    if config.eval_temperature == "checkpoint":
        return trainer.last_temperature(run)
    return float(config.eval_temperature)


def _metric_row(row: dict[str, Any], labels: list[str], wall: float) -> dict[str, Any]:
    return {
        "episode": row["episode"],
        "run": row["run"],
        "label": labels[row["run"]],
        "seed": row["seed"],
        "temperature": row["temperature"],
        "env_reward": _mean(row["env_reward"]),
        "culture_reward": _mean(row["culture_reward"]),
        "apples_per_agent": row["apples_per_agent"],
        "crossed": row["crossed"],
        "crossed_ema": row["crossed_ema"],
        "grad_norm_max": max(row["grad_norm"]) if row["grad_norm"] else 0.0,
        "wall_s": wall,
    }


def _mean(values: Any) -> float:
    values = list(values) if isinstance(values, (list, tuple)) else [values]
    return float(sum(values) / len(values)) if values else math.nan


def _require_tensorboard() -> Any:
    """torch's SummaryWriter class, or a ConfigError naming the extra to install."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as error:  # tensorboard is an optional extra
        raise ConfigError(f"tensorboard: true needs the extra: pip install 'ctma[tensorboard]' ({error})") from None
    return SummaryWriter


def _tensorboard_writer(run: RunDir) -> Any:
    return _require_tensorboard()(log_dir=str(run.path / "tensorboard"))


def _write_tensorboard(writer: Any, row: dict[str, Any], labels: list[str]) -> None:
    label = labels[row["run"]]
    for key in ("crossed", "crossed_ema", "apples_per_agent", "temperature"):
        writer.add_scalar(f"{label}/{key}", row[key], row["episode"])
    writer.add_scalar(f"{label}/env_reward", _mean(row["env_reward"]), row["episode"])
    writer.add_scalar(f"{label}/culture_reward", _mean(row["culture_reward"]), row["episode"])


class _progress:
    """Progress with ETA over episodes (see :mod:`ctma.progress`; a no-op when disabled), showing the EMA of
    the game's success metric (named ``metric``: the Crossing's ``crossed``)."""

    def __init__(self, enabled: bool, name: str, start: int, total: int, metric: str) -> None:
        self.enabled, self.name, self.start, self.total, self.metric = enabled, name, start, total, metric
        self._display: Any = None

    def __enter__(self) -> Callable[[list[dict[str, Any]]], None]:
        if not self.enabled:
            return lambda metrics: None
        from ctma.progress import ProgressDisplay

        self._display = ProgressDisplay()
        self._display.start("train", self.total, f"train {self.name}", completed=self.start, unit="episodes")

        def advance(metrics: list[dict[str, Any]]) -> None:
            ema = " ".join(f"{m['crossed_ema']:.2f}" for m in metrics[:4])
            self._display.advance("train", status=f"{self.metric} EMA {ema}")

        return advance

    def __exit__(self, *exc: Any) -> None:
        if self._display is not None:
            self._display.close()
