"""Export one run's checkpoint of a ``ctma train`` run directory as a shipped team (``pretrained:NAME``).

Usage::

    python scripts/export_team.py RUN_DIR --run K --checkpoint N --name NAME [--out DIR]

The run directory is only read. The team directory (``team.json`` and ``networks.safetensors``) is written
atomically; the same run, checkpoint and name give byte-identical files. See docs/teams.md.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="export_team.py", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a run directory written by `ctma train`")
    parser.add_argument("--run", type=int, help="which run of the config (needed when it has several)")
    parser.add_argument("--checkpoint", type=int, help="the checkpoint's episode count (default: the latest)")
    parser.add_argument("--name", required=True, help="the team's name: pretrained:NAME once shipped")
    parser.add_argument("--out", help="the folder to write NAME/ into (default: the shipped teams' folder)")
    args = parser.parse_args(argv)
    from ctma.config import ConfigError
    from ctma.teams import export_team

    try:
        path = export_team(args.run_dir, args.name, run=args.run, checkpoint=args.checkpoint, out=args.out)
    except (ConfigError, ValueError, KeyError, FileNotFoundError) as error:
        print(f"export_team.py: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
