"""``ctma reproduce [--experiments baseline static trajectory] [--episodes N] [--out DIR]``."""

from __future__ import annotations

import argparse

NAME = "reproduce"
HELP = "train the paper's grids, evaluate every checkpoint with its protocol, and print its tables beside ours"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--experiments", nargs="+", default=["baseline", "static", "trajectory"],
                        choices=["baseline", "static", "trajectory"], help="which of the paper's experiments")
    parser.add_argument("--episodes", type=int, help="episodes per run (default: the paper's 3000)")
    parser.add_argument("--checkpoint-every", type=int, help="checkpoint spacing (default: the paper's 500)")
    parser.add_argument("--eval-episodes", type=int, default=30, help="episodes per evaluation case (paper: 30)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="groups trained side by side in local processes")
    parser.add_argument("--out", default="runs/reproduce", help="output directory (resumable)")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ctma.experiments.reproduce import reproduce

    report = reproduce(
        args.out, args.experiments, episodes=args.episodes, checkpoint_every=args.checkpoint_every,
        eval_episodes=args.eval_episodes, seed=args.seed, jobs=args.jobs, progress=not args.no_progress,
    )
    print(report.read_text())
    print(f"report: {report}")
    return 0
