"""``ctma reproduce [--of NAME] [--experiments ...] [--presets NAME ...] [--seeds N] [--backend local|ray]``.

The grid is a registered reproduction (:func:`ctma.registry.register_reproduction`): by default the default
game's (the Crossing's is the paper's, :mod:`ctma.games.crossing.paper.reproduce`), or a plugin's ``--of NAME``.
"""

from __future__ import annotations

import argparse

NAME = "reproduce"
HELP = "train the paper's grids over seeds, evaluate every checkpoint, and print its tables beside ours"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--of", dest="reproduction", metavar="NAME",
                        help="the registered reproduction to run (default: the default game's, the paper's)")
    parser.add_argument("--experiments", nargs="+", metavar="NAME",
                        help="the reproduction's experiments, e.g. the paper's baseline, static, trajectory "
                        "(default: all unless --presets is given)")
    parser.add_argument("--presets", nargs="+", metavar="NAME", help="presets to train (see `ctma presets`)")
    parser.add_argument("--seeds", type=int, default=1, metavar="N",
                        help="train every preset with N seeds: --seed, --seed + 1, ... (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="the first seed (default 0)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of every preset, e.g. --set learn.stable_norm=false")
    parser.add_argument("--episodes", type=int, help="episodes per run (default: the paper's 3000)")
    parser.add_argument("--checkpoint-every", type=int, help="checkpoint spacing (default: the paper's 500)")
    parser.add_argument("--until", type=int, metavar="EPISODE",
                        help="train only up to this episode for now (schedules stay the full run's); "
                             "run again without it to continue")
    parser.add_argument("--report-only", action="store_true",
                        help="train nothing: evaluate the checkpoints the grid has so far and write its report")
    parser.add_argument("--eval-episodes", type=int, default=30, help="episodes per evaluation case (paper: 30)")
    parser.add_argument("--backend", choices=["local", "ray"], default="local",
                        help="local: this process or a local process pool (--jobs); ray: Ray tasks")
    parser.add_argument("--address", help="the Ray cluster's address (default: start a local Ray for the grid)")
    parser.add_argument("--jobs", type=int,
                        help="groups trained side by side (local default 1; ray default: all its CPUs)")
    parser.add_argument("--device", default="cpu", help="where the networks run: auto, cpu or cuda")
    parser.add_argument("--gpus-per-task", type=float, default=None,
                        help="ray: GPUs each group reserves (default 1 with --device cuda, else 0; 0.25 = four "
                        "groups per GPU)")
    parser.add_argument("--out", default="runs/reproduce", help="output directory (resumable)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def resume_hint(args: argparse.Namespace) -> tuple[str | None, str]:
    """Where an interrupted grid stopped and what resumes it: the same command (see :mod:`ctma.cli`)."""
    from ctma.cli import command_line

    where = f"{args.out} keeps every finished checkpoint and evaluation"
    return where, command_line(args)


def reproduction(name: str | None):  # noqa: ANN201 - a ctma.registry.Reproduction
    """The registered reproduction ``name``, or the default game's.

    Raises:
        ConfigError: For an unknown name (listing the registered ones), or a default game with none or several.
    """
    from ctma import registry
    from ctma.sims.protocol import default_sim_id

    if name is not None:
        return registry.lookup(registry.REPRODUCTION, name).make()
    return registry.for_game(registry.REPRODUCTION, default_sim_id()).make()


def run(args: argparse.Namespace) -> int:
    from ctma.config import ConfigError

    chosen = reproduction(args.reproduction)
    unknown = [name for name in args.experiments or [] if name not in chosen.experiments]
    if unknown:
        raise ConfigError(f"unknown experiments {unknown}; allowed: {', '.join(chosen.experiments) or 'none'}")
    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.address and args.backend != "ray":
        raise ConfigError("--address is for --backend ray")
    report = chosen.run(
        args.out, args.experiments, presets=args.presets,
        seeds=list(range(args.seed, args.seed + args.seeds)), overrides=args.overrides,
        episodes=args.episodes, checkpoint_every=args.checkpoint_every, until=args.until,
        eval_episodes=args.eval_episodes, backend=args.backend, jobs=args.jobs, address=args.address,
        device=args.device, gpus_per_task=args.gpus_per_task, report_only=args.report_only,
        progress=not args.no_progress,
    )
    print(report.read_text())
    print(f"report: {report}  results: {report.with_name('reproduce.json')}")
    return 0
