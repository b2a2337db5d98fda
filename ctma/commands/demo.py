"""``ctma demo [NAME] [--out RUN_DIR]``: the whole CTMA pipeline at a small budget (about ten minutes on 2 CPU
cores for the Crossing's).

The demo is a registered one (:func:`ctma.registry.register_demo`): by default the default game's (the
Crossing's, ``ctma/games/crossing/presets/demo.yaml``), or a plugin's ``ctma --plugin F demo NAME``. After the
pipeline, the shipped teams the demo names are evaluated beside the pipeline's team.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "demo"
HELP = "run the whole CTMA pipeline at a small budget (the default game's demo, or NAME) and write a report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", metavar="NAME",
                        help="a registered demo (default: the default game's, the Crossing's)")
    parser.add_argument("--out", default="runs/demo", help="the run directory (default: runs/demo)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of the demo config")
    from ctma.commands.run import add_device_argument, add_progress_argument

    add_progress_argument(parser)
    add_device_argument(parser)


def registered_demo(name: str | None = None):  # noqa: ANN201 - a ctma.registry.Demo
    """The registered demo ``name``, or the default game's.

    Raises:
        ConfigError: For an unknown name (listing the registered ones), or a default game with none or several.
    """
    from ctma import registry
    from ctma.sims.protocol import default_sim_id

    if name is not None:
        return registry.lookup(registry.DEMO, name).make()
    return registry.for_game(registry.DEMO, default_sim_id()).make()


def demo_config_path(name: str | None = None) -> Path:
    """The pipeline config file of the registered demo ``name`` (default: the default game's)."""
    return Path(registered_demo(name).config)


def run(args: argparse.Namespace) -> int:
    from ctma.commands.run import run_pipeline
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    demo = registered_demo(args.name)
    config = load_config(PipelineConfig, demo.config, args.overrides)
    args.run_dir = Path(args.out)
    results = run_pipeline(config, args.run_dir, device=args.device, progress=not args.no_progress)
    if "evaluate" in results and demo.showcase:
        show_shipped_teams(args.run_dir, config, demo.showcase)
    return 0


def show_shipped_teams(run_dir: Path, config: object, names: tuple[str, ...] | None = None) -> Path:
    """Evaluate shipped teams (``names``, default the default game's demo's: the Crossing's moonshot and
    baseline) beside the pipeline's team, print the table and write it with a GIF of the first team to
    ``run_dir/shipped/``."""
    import json

    from ctma.io.files import atomic_write_text
    from ctma.report import results_table
    from ctma.teams.showcase import shipped_table, show_shipped

    names = tuple(names) if names is not None else registered_demo().showcase
    settings = config.evaluation  # type: ignore[attr-defined]
    out = run_dir / "shipped"
    print(f"evaluating the shipped teams: {settings.episodes} episodes x 500 steps each")
    rows = show_shipped(out, names, episodes=settings.episodes, gif=settings.gif, gif_every=settings.gif_every)
    pipeline_rows = json.loads((run_dir / "steps" / "5_evaluate" / "eval.json").read_text())
    own = {name: row for name, row in pipeline_rows.items() if not name.startswith("fixed: ")}
    lines = ["## The shipped teams beside this run", "", shipped_table(rows), "",
             "This run, at the demo's small budget (its report: `steps/5_evaluate/report.md`):", "",
             results_table(own)]
    if settings.gif and names:
        lines += ["", f"![the shipped {names[0]} team](shipped.gif)"]
    text = "\n".join(lines) + "\n"
    atomic_write_text(out / "shipped.md", text)
    print(text)
    print(f"shipped teams: {out / 'shipped.md'}")
    return out


def resume_hint(args: argparse.Namespace) -> tuple[str | None, str] | None:
    """The same command resumes the demo from its last finished step (see :mod:`ctma.cli`)."""
    from ctma.commands.run import resume_hint as pipeline_hint

    return pipeline_hint(args)
