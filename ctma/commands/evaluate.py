"""``ctma evaluate RUN_DIR [--checkpoint N] [--run K] [--episodes E] [--temperature T]``."""

from __future__ import annotations

import argparse

NAME = "evaluate"
HELP = "evaluate a run's checkpoint with the paper's protocol (writes RUN_DIR/eval/*.json and *.md)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", help="a run directory written by `ctma train`")
    parser.add_argument("--checkpoint", type=int, help="episode count of the checkpoint (default: the latest)")
    parser.add_argument("--all-checkpoints", action="store_true", help="evaluate every checkpoint")
    parser.add_argument("--run", type=int, action="append", help="which run of a multi-run config (default all)")
    parser.add_argument("--episodes", type=int, help="episodes per case (default: the protocol's, 30)")
    parser.add_argument("--temperature", type=float, help="sampling temperature (default: the checkpoint's)")
    from ctma.commands.run import add_device_argument

    add_device_argument(parser)


def run(args: argparse.Namespace) -> int:
    from ctma.experiments.train import evaluate_checkpoint
    from ctma.io.runs import RunDir

    run_dir = RunDir.open(args.run_dir, kind="train")
    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    checkpoints = list(run_dir.checkpoints()) if args.all_checkpoints else [args.checkpoint]
    for checkpoint in checkpoints:
        reports = evaluate_checkpoint(
            run_dir, checkpoint, args.run, episodes=args.episodes, temperature=args.temperature,
            device=args.device,
        )
        for report in reports.values():
            print(report.to_markdown(title=report.label))
            print()
    return 0
