"""Account for where the moonshot teams' apples come from (pile 1, pile 2) into docs/results/moonshot_harvest.json.

Usage::

    # one pipeline run per seed (examples/moonshot/moonshot_handset.yaml), trained at least through its leaders step
    ctma run examples/moonshot/moonshot_handset.yaml --set seed=0 --out runs/moonshot/s0 --stop-after leaders
    python examples/moonshot/moonshot_harvest.py --runs runs/moonshot/s0 runs/moonshot/s1 runs/moonshot/s2
    python scripts/gen_docs.py            # regenerate docs/moonshot.md's harvest table from the file

Each team of ``harvest_report.HARVEST_TEAMS`` (the eaters alone, the whole team across, the
late call, the keepers' curve) played in the runs' evaluate step's game and episodes with
``ctma.games.crossing.harvest.HarvestMetrics``: apples eaten at each pile against its bound, ripe pile-2 apples left
standing, agents at pile 2. Nothing is written unless every evaluation finished.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "results" / "moonshot_harvest.json"


def main(argv: list[str] | None = None) -> int:
    from harvest_report import harvest_results
    from run_results import write_run_results

    return write_run_results(argv, __doc__.splitlines()[0], OUT, harvest_results, "episodes per team and run")


if __name__ == "__main__":
    sys.exit(main())
