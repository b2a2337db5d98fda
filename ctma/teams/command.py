"""``ctma evaluate TEAM [--seed S] [--episodes N] [--json FILE]``: the team form of the evaluate command.

A TEAM is a shipped team ``pretrained:NAME``, a team directory, a pipeline run directory or a ``ctma train``
run directory (one run: ``--run K``; ``--checkpoint N``, default the latest). A training run directory given
without ``--seed`` or ``--json`` keeps the run-directory form (its protocol's reports written into
``RUN_DIR/eval/``); every other TEAM, and a run directory with either option, is evaluated here: the report
goes to standard output and, with ``--json``, to FILE (written atomically). Nothing is written into a run
directory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ctma.config import ConfigError
from ctma.teams.loading import PRETRAINED_PREFIX, load_team
from ctma.teams.spec import SPEC_FILE


def is_team_evaluation(args: argparse.Namespace) -> bool:
    """Whether ``ctma evaluate``'s arguments ask for the team form (see the module docstring)."""
    from ctma.pipeline import RunLayout

    team = str(args.run_dir)
    if team.startswith(PRETRAINED_PREFIX) or args.json is not None or args.seed is not None:
        return True
    path = Path(team)
    return (path / SPEC_FILE).is_file() or RunLayout(path).read_marker() is not None


def evaluate_team_command(args: argparse.Namespace) -> int:
    """Load the TEAM, evaluate it, print its report and write ``--json``.

    Raises:
        ConfigError: For options the team form does not take, or a bad TEAM (before anything is written).
    """
    from ctma.learn.device import resolve_device
    from ctma.progress import ProgressDisplay

    if args.all_checkpoints:
        raise ConfigError("--all-checkpoints evaluates a run directory's checkpoints into RUN_DIR/eval; "
                          "drop --seed and --json for that")
    if args.temperature is not None:
        raise ConfigError("--temperature applies to a run directory's own evaluation (without --seed and "
                          "--json); a team acts at its own temperature")
    if args.run is not None and len(args.run) > 1:
        raise ConfigError(f"evaluate one run of the directory as a team, got --run {args.run}")
    if args.episodes is not None and args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.json is not None and Path(args.json).is_dir():
        raise ConfigError(f"--json {args.json!r} is a directory; give a file path")
    team = load_team(
        args.run_dir,
        run=args.run[0] if args.run else None,
        checkpoint=args.checkpoint,
        device=resolve_device(args.device),
    )
    with ProgressDisplay(not args.no_progress) as display:

        def on_progress(done: int, total: int) -> None:
            if done == 1:
                display.start(team.source, total, f"evaluate {team.source}", completed=0, unit="steps")
            display.update(team.source, done)

        result = team.evaluate(seed=args.seed, episodes=args.episodes, on_progress=on_progress)
        display.log(result.to_markdown())
    if args.json is not None:
        result.to_json(args.json)
    return 0


__all__ = ["evaluate_team_command", "is_team_evaluation"]
