"""``ctma evaluate RUN_DIR [--checkpoint N] [--run K] [--episodes E] [--temperature T]``, and the team form
``ctma evaluate TEAM [--seed S] [--episodes N] [--json FILE]`` (:mod:`ctma.teams.command`)."""

from __future__ import annotations

import argparse
from typing import Any

NAME = "evaluate"
HELP = "evaluate a run's checkpoint (writes RUN_DIR/eval/*), or a team: pretrained:NAME, a pipeline run, --json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", metavar="TEAM", help="a `ctma train` run directory, a pipeline run directory, "
                        "a team directory or a shipped team pretrained:NAME (docs/teams.md)")
    parser.add_argument("--checkpoint", type=int, help="episode count of the checkpoint (default: the latest)")
    parser.add_argument("--all-checkpoints", action="store_true", help="evaluate every checkpoint")
    parser.add_argument("--run", type=int, action="append", help="which run of a multi-run config (default all)")
    parser.add_argument("--episodes", type=int, help="episodes per case (default: the protocol's, 30)")
    parser.add_argument("--temperature", type=float, help="sampling temperature (default: the checkpoint's)")
    parser.add_argument("--seed", type=int, help="team form: the evaluation seed (default: the team's own)")
    parser.add_argument("--json", metavar="FILE", help="team form: write crossed_mean (the game's success metric), "
                        "apples_per_agent_mean, CIs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    from ctma.commands.run import add_device_argument

    add_device_argument(parser)


def run(args: argparse.Namespace) -> int:
    from ctma.io.runs import RunDir
    from ctma.teams.command import evaluate_team_command, is_team_evaluation

    if is_team_evaluation(args):
        return evaluate_team_command(args)
    run_dir = RunDir.open(args.run_dir, kind="train")
    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.temperature is not None and not args.temperature > 0:
        raise ValueError(f"--temperature must be > 0, got {args.temperature}")
    if args.all_checkpoints and args.checkpoint is not None:
        raise ValueError("give --checkpoint N or --all-checkpoints, not both")
    checkpoints = list(run_dir.checkpoints()) if args.all_checkpoints else [args.checkpoint]
    evaluate_with_progress(
        run_dir, checkpoints, args.run, episodes=args.episodes, temperature=args.temperature,
        progress=not args.no_progress, device=args.device,
    )
    return 0


def evaluate_with_progress(
    run_dir: Any,
    checkpoints: list[int | None],
    runs: list[int] | None,
    *,
    episodes: int | None = None,
    temperature: float | None = None,
    progress: bool = True,
    device: str = "cpu",
) -> None:
    """Evaluate checkpoints of a run, one progress bar per evaluated run, and print each report (its success
    column is the game's metric, :attr:`ctma.eval.protocol.EvalReport.success`)."""
    from ctma.progress import ProgressDisplay
    from ctma.training.run import evaluate_checkpoint

    if not checkpoints:
        raise ValueError(f"run {str(run_dir.path)!r} has no checkpoint yet")
    with ProgressDisplay(progress) as display:

        def on_progress(label: str, done: int, total: int) -> None:
            if done == 1:
                display.start(label, total, f"evaluate {label}", completed=0, unit="steps")
            display.update(label, done)

        for checkpoint in checkpoints:
            reports = evaluate_checkpoint(
                run_dir, checkpoint, runs, episodes=episodes, temperature=temperature, on_progress=on_progress,
                device=device,
            )
            for report in reports.values():
                display.log(report.to_markdown(title=report.label) + "\n")
