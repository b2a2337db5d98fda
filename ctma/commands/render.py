"""``ctma render``: play one Crossing episode with a scripted or random actor and write it as a GIF or MP4.

Examples::

    ctma render --out crossing.gif                         # paper trajectory T8, evaluation durations
    ctma render --trajectory 4 --rules clean --out t4.gif
    ctma render --zone 20 1 --steps 300 --actor random --out static.mp4
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ctma.games.crossing.config import CrossingConfig
from ctma.sims.protocol import check_zone

NAME = "render"
HELP = "Render one Crossing episode (a moving or static zone, a scripted or random actor) to a GIF or MP4."

ZONE_SIZE = (5, 5)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options to ``parser``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--trajectory", type=int, metavar="K", default=None,
        help="move the zone along the paper's trajectory T<K>, K in 1..8 (default 8)",
    )
    where.add_argument("--zone", type=int, nargs=2, metavar=("X", "Y"), default=None,
                       help="a static 5x5 zone with north-west corner (X, Y) instead of a trajectory")
    parser.add_argument("--durations", choices=("eval", "train"), default="eval",
                        help="the paper's waypoint durations: eval (last 400 steps) or train (all 100)")
    parser.add_argument("--rules", choices=("paper", "clean"), default="paper", help="rule set")
    parser.add_argument("--steps", type=int, default=None,
                        help="steps to play (default: the trajectory's length, or 500 for a static zone)")
    parser.add_argument("--actor", choices=("scripted", "random"), default="scripted",
                        help="scripted zone seeker (default) or uniform random actions")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actor's random choices")
    parser.add_argument("--cell-size", type=int, default=8, help="pixels per map cell (1..64)")
    parser.add_argument("--every", type=int, default=2, help="keep every N-th frame (default 2)")
    parser.add_argument("--fps", type=float, default=15.0, help="frames per second of the video")
    parser.add_argument("--out", default="crossing.gif", help="output .gif or .mp4 (default crossing.gif)")


def run(args: argparse.Namespace) -> int:
    """Render the episode; bad arguments raise ``ValueError`` with a one-line message."""
    from ctma.eval.episodes import record_episode
    from ctma.games.crossing.render import check_video_path
    from ctma.games.crossing.scripted import RandomActor, ZoneSeekingActor
    from ctma.io.files import naming_the_file
    from ctma.sims.zones import StaticZone, paper_trajectory

    out = check_video_path(args.out)
    check_writable(out)
    _check_range("--cell-size", args.cell_size, 1, 64)
    _check_range("--every", args.every, 1, None)
    if args.steps is not None:
        _check_range("--steps", args.steps, 1, None)
    if not args.fps > 0:
        raise ValueError(f"--fps must be > 0, got {args.fps}")

    config = CrossingConfig(rules=args.rules)
    if args.zone is not None:
        zone = (tuple(args.zone), ZONE_SIZE)
        try:
            check_zone(zone, config.grid.width, config.grid.height, what="--zone")
        except ValueError as error:
            raise ValueError(f"{error} (X and Y are the zone's north-west corner; the zone is 5x5)") from None
        schedule = StaticZone(zone, name=f"static {args.zone[0]},{args.zone[1]}")
        label = f"static zone {zone}"
    else:
        k = 8 if args.trajectory is None else args.trajectory
        _check_range("--trajectory", k, 1, 8)
        schedule = paper_trajectory(f"T{k}", mode=args.durations)
        label = f"trajectory T{k} ({args.durations} durations)"
    steps = args.steps or schedule.length or config.episode_length
    check_frame_memory(steps, args.every, config.grid.width, config.grid.height, args.cell_size)

    if args.actor == "scripted":
        actor = ZoneSeekingActor(config, seed=args.seed)
    else:
        actor = RandomActor(seed=args.seed)
    start = time.perf_counter()
    existed = out.exists()
    try:
        with naming_the_file(out):  # the video writer's error names no file: name the one being written
            frames = record_episode(
                actor, config, schedule=schedule, steps=steps, path=out, every=args.every, fps=args.fps,
                cell_size=args.cell_size,
            )
    except OSError:
        if not existed:
            out.unlink(missing_ok=True)  # no half-written video left behind
        raise
    seconds = time.perf_counter() - start
    print(f"wrote {out}: {len(frames)} frames of {steps} steps, {label}, {args.rules} rules, "
          f"{args.actor} actor, {seconds:.1f} s")
    return 0


MAX_FRAME_BYTES = 2 << 30
"""The most memory the frames of one video may take (2 GiB): they are held until the video is written."""


def check_frame_memory(steps: int, every: int, width: int, height: int, cell_size: int) -> None:
    """Refuse a video whose frames would not fit in :data:`MAX_FRAME_BYTES`, before any is drawn.

    Raises:
        ValueError: Naming the options and the largest ``--steps`` that fits.
    """
    frame = (width * cell_size) * (height * cell_size) * 3
    frames = steps // every + 1
    if frames * frame > MAX_FRAME_BYTES:
        most = max((MAX_FRAME_BYTES // frame - 1) * every, 1)
        raise ValueError(
            f"--steps {steps} with --every {every} and --cell-size {cell_size} needs {frames} frames of "
            f"{frame / 2**20:.1f} MiB ({frames * frame / 2**30:.1f} GiB, over the {MAX_FRAME_BYTES >> 30} GiB "
            f"allowed); use --steps {most} or fewer, a larger --every or a smaller --cell-size"
        )


def check_writable(path: Path) -> None:
    """Raise the OSError a write of ``path`` would meet (read-only, no space, no permission), before any work.

    Missing parent directories are created, as the write would; they are removed again if the check fails.
    """
    import tempfile

    created = []
    parent = path.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    try:
        for directory in reversed(created):
            directory.mkdir()
        with tempfile.TemporaryFile(dir=path.parent):
            pass
    except OSError as error:
        for directory in created:
            if directory.is_dir():
                directory.rmdir()
        raise OSError(error.errno, error.strerror, str(path)) from None


def _check_range(option: str, value: int, low: int, high: int | None) -> None:
    if value < low or (high is not None and value > high):
        allowed = f"{low}..{high}" if high is not None else f">= {low}"
        raise ValueError(f"{option} must be {allowed}, got {value}")
