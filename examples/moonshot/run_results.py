"""The command line the scripts share that play pipeline runs into one committed results file
(``moonshot_keepers.py``, ``moonshot_harvest.py`` beside it): ``--runs``, ``--out``, ``--episodes``, checked
before anything plays, and the file written atomically once every evaluation finished."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

RunsResults = Callable[[Sequence[Path], "int | None"], dict[str, Any]]
"""``results(runs, episodes) -> dict``: what a script plays on the runs (``episodes``: None for the runs' own)."""


def write_run_results(argv: Sequence[str] | None, description: str, out: Path, results: RunsResults,
                      episodes_help: str) -> int:
    """Parse ``argv``, play ``results`` on the runs and write them to ``--out`` (default ``out``).

    Bad input (no pipeline run, ``--episodes`` below 1, a run lacking a candidate) exits with a one-line error
    and writes nothing.
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="the moonshot pipeline runs")
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--episodes", type=int, default=None, help=f"{episodes_help} (default: the runs')")
    args = parser.parse_args(argv)
    for run in args.runs:
        if not (run / "config.yaml").is_file():
            parser.error(f"{run} is no pipeline run directory (no config.yaml)")
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")

    import torch

    torch.set_num_threads(1)
    from ctma.config import ConfigError
    from ctma.io.files import atomic_write_text

    try:
        played = results(args.runs, args.episodes)
    except ConfigError as error:
        parser.error(str(error))
    atomic_write_text(args.out, json.dumps(played, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


__all__ = ["RunsResults", "write_run_results"]
