"""Account for where the moonshot teams' apples come from (pile 1, pile 2) into docs/results/moonshot_harvest.json.

Usage::

    # one pipeline run per seed (examples/moonshot.yaml), trained at least through its leaders step
    ctma run examples/moonshot.yaml --set seed=0 --out runs/moonshot/s0 --stop-after leaders
    python scripts/moonshot_harvest.py --runs runs/moonshot/s0 runs/moonshot/s1 runs/moonshot/s2
    python scripts/gen_docs.py            # regenerate docs/moonshot.md's harvest table from the file

Each team of ``ctma.experiments.harvest_report.HARVEST_TEAMS`` (the eaters alone, the whole team across, the
late call, the keepers' curve) played in the runs' evaluate step's game and episodes with
``ctma.eval.harvest.HarvestMetrics``: apples eaten at each pile against its bound, ripe pile-2 apples left
standing, agents at pile 2. Nothing is written unless every evaluation finished.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "moonshot_harvest.json"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="the moonshot pipeline runs")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--episodes", type=int, default=None, help="episodes per team and run (default: the runs')")
    args = parser.parse_args(argv)
    for run in args.runs:
        if not (run / "config.yaml").is_file():
            parser.error(f"{run} is no pipeline run directory (no config.yaml)")
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")

    import torch

    torch.set_num_threads(1)
    from ctma.config import ConfigError
    from ctma.experiments.harvest_report import harvest_results
    from ctma.io.files import atomic_write_text

    try:
        results = harvest_results(args.runs, episodes=args.episodes)
    except ConfigError as error:
        parser.error(str(error))
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
