"""``ctma render``: play one episode of a game with a scripted or random actor and write it as a GIF or MP4.

The game is the default game (the Crossing on food_d37) or the one ``--game`` names; its frames are drawn by the
renderer it registered (:mod:`ctma.sims.rendering`), so a game without one is refused in one line before
anything is played.

Examples::

    ctma render --out crossing.gif                         # paper trajectory T8, evaluation durations
    ctma render --trajectory 4 --rules clean --out t4.gif
    ctma render --zone 20 1 --steps 300 --actor random --out static.mp4
    ctma --plugin my_game.py render --game my-game-vec-v0 --zone 2 1 --zone-size 3 3 --actor random --out g.gif
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ctma.sims.protocol import check_zone

NAME = "render"
HELP = "Render one episode of a game (a moving or static zone, a scripted or random actor) to a GIF or MP4."

ZONE_SIZE = (5, 5)
"""The default size of ``--zone``: the paper's zones."""
SCRIPTED = "zone-seeking"
"""The follower ``--actor scripted`` plays: the registered scripted zone seeker (the Crossing's)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options to ``parser``."""
    parser.add_argument(
        "--game",
        metavar="SIM_OR_YAML",
        default=None,
        help="the game: a registered game's sim id (its config's defaults), or a YAML file of a "
        "game config (`sim: ID` and its fields; a pipeline or training config gives its "
        "`game`); default the default game, the Crossing",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--trajectory",
        type=int,
        metavar="K",
        default=None,
        help="move the zone along the paper's trajectory T<K>, K in 1..8 (default 8)",
    )
    where.add_argument(
        "--zone",
        type=int,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="a static zone with north-west corner (X, Y) instead of a trajectory",
    )
    parser.add_argument(
        "--zone-size",
        type=int,
        nargs=2,
        metavar=("W", "H"),
        default=list(ZONE_SIZE),
        help="the size of the --zone (default 5 5, the paper's)",
    )
    parser.add_argument(
        "--durations",
        choices=("eval", "train"),
        default="eval",
        help="the paper's waypoint durations: eval (last 400 steps) or train (all 100)",
    )
    parser.add_argument(
        "--rules",
        choices=("paper", "clean"),
        default=None,
        help="the Crossing's rule set (default paper): sets the game's `rules` field",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="steps to play (default: the trajectory's length, or the game's episode length for a static zone)",
    )
    parser.add_argument(
        "--actor",
        default="scripted",
        metavar="ACTOR",
        help="scripted (the zone-seeking follower, default), random (uniform actions) or the id "
        "of a registered scripted follower",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the actor's random choices")
    parser.add_argument("--cell-size", type=int, default=8, help="pixels per map cell (1..64)")
    parser.add_argument("--every", type=int, default=2, help="keep every N-th frame (default 2)")
    parser.add_argument("--fps", type=float, default=15.0, help="frames per second of the video")
    parser.add_argument("--out", default="crossing.gif", help="output .gif or .mp4 (default crossing.gif)")


def run(args: argparse.Namespace) -> int:
    """Render the episode; bad arguments raise ``ValueError`` with a one-line message."""
    from ctma.eval.episodes import record_episode
    from ctma.io.files import naming_the_file
    from ctma.io.video import check_video_path
    from ctma.sims.rendering import check_renderer, game_id
    from ctma.sims.zones import StaticZone, paper_trajectory

    out = check_video_path(args.out)
    check_writable(out)
    _check_range("--cell-size", args.cell_size, 1, 64)
    _check_range("--every", args.every, 1, None)
    if args.steps is not None:
        _check_range("--steps", args.steps, 1, None)
    if not args.fps > 0:
        raise ValueError(f"--fps must be > 0, got {args.fps}")

    config = load_game(args.game, args.rules)
    check_renderer(config)  # before an actor is built or a step played
    width, height = int(config.grid.width), int(config.grid.height)
    if args.zone is not None:
        size = (int(args.zone_size[0]), int(args.zone_size[1]))
        zone = (tuple(args.zone), size)
        try:
            check_zone(zone, width, height, what="--zone")
        except ValueError as error:
            raise ValueError(
                f"{error} (X and Y are the zone's north-west corner; the zone is {size[0]}x{size[1]}, --zone-size)"
            ) from None
        schedule = StaticZone(zone, name=f"static {args.zone[0]},{args.zone[1]}")
        label = f"static zone {zone}"
    else:
        k = 8 if args.trajectory is None else args.trajectory
        _check_range("--trajectory", k, 1, 8)
        schedule = paper_trajectory(f"T{k}", mode=args.durations)
        try:
            schedule.validate(width, height)
        except ValueError:  # the paper's trajectories are drawn on its 60x20 map
            raise ValueError(
                f"--trajectory {k}: the paper's T{k} (on its 60x20 map) leaves the {width}x{height} map of game "
                f"`{game_id(config)}`; give a static --zone X Y (and --zone-size W H) inside it"
            ) from None
        label = f"trajectory T{k} ({args.durations} durations)"
    steps = args.steps or schedule.length or config.episode_length
    check_frame_memory(steps, args.every, width, height, args.cell_size)

    actor = make_actor(args.actor, config, args.seed)
    start = time.perf_counter()
    existed = out.exists()
    try:
        with naming_the_file(out):  # the video writer's error names no file: name the one being written
            frames = record_episode(
                actor,
                config,
                schedule=schedule,
                steps=steps,
                path=out,
                every=args.every,
                fps=args.fps,
                cell_size=args.cell_size,
            )
    except OSError:
        if not existed:
            out.unlink(missing_ok=True)  # no half-written video left behind
        raise
    seconds = time.perf_counter() - start
    rules = getattr(config, "rules", None)
    game = f"{rules} rules" if isinstance(rules, str) else f"game `{game_id(config)}`"
    actor_name = args.actor if args.actor in ("scripted", "random") else f"{args.actor!r}"
    print(f"wrote {out}: {len(frames)} frames of {steps} steps, {label}, {game}, {actor_name} actor, {seconds:.1f} s")
    return 0


def load_game(spec: str | None, rules: str | None = None) -> Any:
    """The game ``--game`` names: a registered game's sim id (its config's defaults), or a YAML file of a game
    config (the file's ``game`` mapping when it has one, as a pipeline or training config does); ``None`` is the
    default game. ``rules`` sets the game's ``rules`` field (the Crossing's rule set).

    Raises:
        ConfigError: For an unknown sim id, a file that holds no game config, an invalid field, or ``rules``
            for a game without that field, naming what is allowed.
    """
    from ctma.config import CONFIG_DIR, ConfigError, build, load_yaml
    from ctma.sims.protocol import SIM_KEY, default_sim_id, game_config_class

    where = f"--game {spec}" if spec is not None else "the default game"
    context: dict[str, Any] | None = None
    if spec is None:
        data: dict[str, Any] = {}
    elif spec.lower().endswith((".yaml", ".yml")) or Path(spec).is_file():
        raw = load_yaml(spec)
        inner = raw.get("game")
        data = dict(inner) if isinstance(inner, Mapping) else dict(raw)
        context = {CONFIG_DIR: Path(spec).parent}
    else:
        data = {SIM_KEY: spec}
    sim_id = str(data.pop(SIM_KEY, None) or default_sim_id())
    try:
        config_class = game_config_class(sim_id)
    except KeyError as error:
        raise ConfigError(f"{where}: {error.args[0]}") from None
    if rules is not None:
        if "rules" not in getattr(config_class, "model_fields", {}):
            raise ConfigError(
                f"--rules sets the game's `rules` field (the Crossing's rule set): game `{sim_id}` has none"
            )
        data["rules"] = rules
    try:
        return build(config_class, data, context=context)
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from None


def make_actor(name: str, config: Any, seed: int) -> Any:
    """The actor ``--actor`` names: ``random`` (uniform actions), ``scripted`` (the registered zone-seeking
    follower) or the id of a registered scripted follower, refused in one line for a game it cannot play.

    Raises:
        ValueError: For an id that is no scripted follower, naming those registered.
        ConfigError: For a follower that needs what the game does not offer (:mod:`ctma.roles.capabilities`).
    """
    from ctma.eval.episodes import RandomActor
    from ctma.roles.base import make_role
    from ctma.roles.capabilities import check_pairing
    from ctma.roles.scripted import scripted_follower_ids

    if name == "random":
        return RandomActor(int(config.num_actions), seed=seed)
    role_id = SCRIPTED if name == "scripted" else name
    known = scripted_follower_ids()
    if role_id not in known:
        raise ValueError(
            f"--actor {name!r} is not an actor: use scripted, random or a scripted follower's id "
            f"({', '.join(known) or 'none registered'})"
        )
    follower = make_role("follower", role_id)
    check_pairing("--actor", "follower", role_id, role_id, follower, config, make_role)
    return follower.actor(config=config, seed=seed)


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
