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
    return Path(str(resources.files("ctma.games.crossing") / "presets" / "demo.yaml"))


def run(args: argparse.Namespace) -> int:
    from ctma.commands.run import run_pipeline
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    config = load_config(PipelineConfig, demo_config_path(), args.overrides)
    args.run_dir = Path(args.out)
    results = run_pipeline(config, args.run_dir, device=args.device, progress=not args.no_progress)
    if "evaluate" in results:
        show_shipped_teams(args.run_dir, config)
    return 0


def show_shipped_teams(run_dir: Path, config: object) -> Path:
    """Evaluate the shipped teams (moonshot and baseline) beside the pipeline's team, print the table and write
    it with a GIF of the moonshot team to ``run_dir/shipped/``."""
    import json

    from ctma.io.files import atomic_write_text
    from ctma.report import results_table
    from ctma.teams.showcase import shipped_table, show_shipped

    settings = config.evaluation  # type: ignore[attr-defined]
    out = run_dir / "shipped"
    print(f"evaluating the shipped teams: {settings.episodes} episodes x 500 steps each")
    rows = show_shipped(out, episodes=settings.episodes, gif=settings.gif, gif_every=settings.gif_every)
    pipeline_rows = json.loads((run_dir / "steps" / "5_evaluate" / "eval.json").read_text())
    own = {name: row for name, row in pipeline_rows.items() if not name.startswith("fixed: ")}
    lines = ["## The shipped teams beside this run", "", shipped_table(rows), "",
             "This run, at the demo's small budget (its report: `steps/5_evaluate/report.md`):", "",
             results_table(own)]
    if settings.gif:
        lines += ["", "![the shipped moonshot team](shipped.gif)"]
    text = "\n".join(lines) + "\n"
    atomic_write_text(out / "shipped.md", text)
    print(text)
    print(f"shipped teams: {out / 'shipped.md'}")
    return out


def resume_hint(args: argparse.Namespace) -> tuple[str | None, str] | None:
    """The same command resumes the demo from its last finished step (see :mod:`ctma.cli`)."""
    from ctma.commands.run import resume_hint as pipeline_hint

    return pipeline_hint(args)
