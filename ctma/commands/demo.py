"""``ctma demo [--out RUN_DIR]``: the whole CTMA pipeline at a small budget (about ten minutes on 2 CPU cores)."""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path

NAME = "demo"
HELP = "run the whole CTMA pipeline on the Crossing at a small budget and write a report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="runs/demo", help="the run directory (default: runs/demo)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of the demo config")
    from ctma.commands.run import add_device_argument, add_progress_argument

    add_progress_argument(parser)
    add_device_argument(parser)


def demo_config_path() -> Path:
    """The shipped demo pipeline config."""
    return Path(str(resources.files("ctma.experiments") / "presets" / "demo.yaml"))


def run(args: argparse.Namespace) -> int:
    from ctma.commands.run import run_pipeline
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    config = load_config(PipelineConfig, demo_config_path(), args.overrides)
    args.run_dir = Path(args.out)
    run_pipeline(config, args.run_dir, device=args.device, progress=not args.no_progress)
    return 0


def resume_hint(args: argparse.Namespace) -> tuple[str | None, str] | None:
    """The same command resumes the demo from its last finished step (see :mod:`ctma.cli`)."""
    from ctma.commands.run import resume_hint as pipeline_hint

    return pipeline_hint(args)
