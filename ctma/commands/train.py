"""``ctma train CONFIG.yaml [--set key=value ...] [--out RUN_DIR]`` / ``ctma train --resume RUN_DIR``."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

NAME = "train"
PRESET_PREFIX = "preset:"
"""A CONFIG naming a registered preset (:func:`ctma.registry.register_preset`), e.g. ``preset:baseline_t1.0_300``."""
HELP = "train a team (a YAML config or preset:NAME) into a run directory, or resume one"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", help="a YAML config file, or preset:NAME (see `ctma presets`)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set episodes=200 --set learn.t0=1.5")
    parser.add_argument("--out", help="the run directory (default: runs/<name>)")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    parser.add_argument("--episodes", type=int, metavar="N",
                        help="with --resume: train the run on to N episodes in all (only a run whose first "
                             "episodes do not depend on the budget, t0 = 1, extends)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--evaluate", action="store_true", help="evaluate every checkpoint when training ends")
    from ctma.commands.run import add_device_argument

    add_device_argument(parser)


def load_train_config(source: str, overrides: list[str]):  # noqa: ANN201 - TrainConfig, imported lazily
    """A TrainConfig from a YAML path or ``preset:NAME``, with ``key=value`` overrides."""
    from ctma import registry
    from ctma.config import load_config
    from ctma.training.config import TrainConfig

    if source.startswith(PRESET_PREFIX):
        preset = registry.lookup(registry.PRESET, source.removeprefix(PRESET_PREFIX))
        config = load_config(TrainConfig, dict(preset.make()), overrides)
    else:
        config = load_config(TrainConfig, source, overrides)
    check_bounds(config)
    return config


def check_bounds(config) -> None:  # noqa: ANN001 - TrainConfig, imported lazily
    """What the training config itself does not bound: its crossed region on the game's map.

    Raises:
        ConfigError: Naming the key and what is allowed.
    """
    from ctma.config import ConfigError
    from ctma.sims.protocol import check_zone

    grid = getattr(config.env, "grid", None)
    if grid is not None:
        try:
            check_zone(config.crossed_region, grid.width, grid.height, what="crossed_region")
        except ValueError as error:
            raise ConfigError(str(error)) from None


def run(args: argparse.Namespace) -> int:
    from ctma.training.run import train

    if args.resume:
        if args.overrides:
            raise ValueError("--set cannot change a run being resumed; resume uses the run's own config")
        config = load_train_config(args.config, []) if args.config else None
        args.run_dir = Path(args.resume)
        if args.episodes is not None:
            config = _extended(config, args.run_dir, args.episodes)
        finished = _finished_notice(args.run_dir) if args.episodes is None else None
        run_dir = train(config, args.run_dir, resume=True, progress=not args.no_progress, device=args.device)
        if finished:
            print(finished, file=sys.stderr)
    else:
        if args.episodes is not None:
            raise ValueError("--episodes extends a run being resumed (with --resume); set a new run's "
                             "budget with --set episodes=N")
        if not args.config:
            raise ValueError("give a CONFIG (a YAML file or preset:NAME), or --resume RUN_DIR")
        config = load_train_config(args.config, args.overrides)
        if not args.out:
            from ctma.config import check_safe_name

            check_safe_name(config.name, "the config's name (the run directory runs/NAME without --out)")
        args.run_dir = Path(args.out) if args.out else Path("runs") / config.name
        run_dir = train(config, args.run_dir, progress=not args.no_progress, device=args.device)
    print(f"run directory: {run_dir.path}")
    if args.evaluate:
        from ctma.commands.evaluate import evaluate_with_progress

        evaluate_with_progress(
            run_dir, list(run_dir.checkpoints()), None, progress=not args.no_progress, device=args.device
        )
    return 0


def _extended(config, path: Path, episodes: int):  # noqa: ANN001, ANN202 - TrainConfig, imported lazily
    """The run's own config (or ``config``) with a budget of ``episodes``."""
    from ctma.io.runs import RunDir
    from ctma.training.extend import extended_config
    from ctma.training.run import load_run_config

    if config is not None:
        raise ValueError("give either a CONFIG or --episodes with --resume, not both")
    own = load_run_config(RunDir.open(path, kind="train"))
    if episodes < own.episodes:
        raise ValueError(f"--episodes {episodes} must be at least the run's {own.episodes} episodes")
    return extended_config(own, episodes) if episodes > own.episodes else own


def _finished_notice(path: Path) -> str | None:
    """What to tell the user when a run asked to resume has nothing left to train (else None)."""
    from ctma.io.runs import RunDir, RunDirError
    from ctma.training.run import load_run_config

    try:
        run = RunDir.open(path, kind="train")
        config = load_run_config(run)
    except RunDirError:
        return None  # train() reports it, with the same message
    latest = run.latest_checkpoint()
    if latest is not None and latest[0] >= config.episodes:
        return f"run {str(path)!r} is already finished ({latest[0]} of {config.episodes} episodes); nothing to train"
    return None


def resume_hint(args: argparse.Namespace) -> tuple[str, str] | None:
    """Where an interrupted ``ctma train`` stopped, and the command that resumes it (see :mod:`ctma.cli`)."""
    return run_dir_hint(getattr(args, "run_dir", None))


def run_dir_hint(path: Path | None) -> tuple[str, str] | None:
    """(``stopped after episode N of M (last checkpoint: K)``, ``ctma train --resume PATH``), or None."""
    from ctma.io.runs import RunDir, RunDirError
    from ctma.training.run import load_run_config

    if path is None or not (path / "run.json").is_file():
        return None
    try:
        run = RunDir.open(path, kind="train")
        config = load_run_config(run)
    except (RunDirError, ValueError):
        return None
    rows = [row for row in run.read_metrics() if row.get("run", "0") == "0"]
    latest = run.latest_checkpoint()
    saved = latest[0] if latest is not None else 0
    where = (f"{str(path)!r} stopped after episode {len(rows)} of {config.episodes} (last checkpoint: episode "
             f"{saved}, where a resume continues)")
    return where, f"ctma train --resume {shlex.quote(str(path))}"
