"""``ctma train CONFIG.yaml [--set key=value ...] [--out RUN_DIR]`` / ``ctma train --resume RUN_DIR``."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "train"
HELP = "train a team (a YAML config or preset:NAME) into a run directory, or resume one"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", help="a YAML config file, or preset:NAME (see `ctma presets`)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set episodes=200 --set learn.t0=1.5")
    parser.add_argument("--out", help="the run directory (default: runs/<name>)")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--evaluate", action="store_true", help="evaluate every checkpoint when training ends")
    from ctma.commands.run import add_device_argument

    add_device_argument(parser)


def load_train_config(source: str, overrides: list[str]):  # noqa: ANN201 - TrainConfig, imported lazily
    """A TrainConfig from a YAML path or ``preset:NAME``, with ``key=value`` overrides."""
    from ctma.config import apply_override, build, load_yaml
    from ctma.experiments.config import TrainConfig
    from ctma.experiments.paper import preset_dict

    if source.startswith("preset:"):
        import copy

        data = copy.deepcopy(preset_dict(source.split(":", 1)[1]))
    else:
        data = load_yaml(source)
    for item in overrides:
        apply_override(data, item)
    return build(TrainConfig, data)


def run(args: argparse.Namespace) -> int:
    from ctma.experiments.train import evaluate_checkpoint, train

    if args.resume:
        if args.overrides:
            raise ValueError("--set cannot change a run being resumed; resume uses the run's own config")
        config = load_train_config(args.config, []) if args.config else None
        run_dir = train(config, args.resume, resume=True, progress=not args.no_progress, device=args.device)
    else:
        if not args.config:
            raise ValueError("give a CONFIG (a YAML file or preset:NAME), or --resume RUN_DIR")
        config = load_train_config(args.config, args.overrides)
        out = Path(args.out) if args.out else Path("runs") / config.name
        run_dir = train(config, out, progress=not args.no_progress, device=args.device)
    print(f"run directory: {run_dir.path}")
    if args.evaluate:
        for episode in run_dir.checkpoints():
            for report in evaluate_checkpoint(run_dir, episode, device=args.device).values():
                print(report.to_markdown(title=report.label))
    return 0
