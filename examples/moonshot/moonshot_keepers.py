"""Play the keepers' trade-off curve of moonshot pipeline runs into docs/results/moonshot_keepers.json.

Usage::

    # one pipeline run per seed (examples/moonshot/moonshot_handset.yaml), trained at least through its leaders step
    ctma run examples/moonshot/moonshot_handset.yaml --set seed=0 --out runs/moonshot/s0 --stop-after leaders
    python examples/moonshot/moonshot_keepers.py --runs runs/moonshot/s0 runs/moonshot/s1 runs/moonshot/s2
    python scripts/gen_docs.py            # regenerate docs/moonshot.md's keepers table from the file

The late call of moonshot_handset.yaml (`goal_call+late_handoff`) moved to step 150 and made to keep the agents
eating at home until a later step (``tradeoff_curves.home_keepers_pair``), each point played
in the runs' evaluate step's game and episodes, beside the same runs' late call and eaters alone. Nothing is
written unless every evaluation finished.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "results" / "moonshot_keepers.json"


def main(argv: list[str] | None = None) -> int:
    from run_results import write_run_results
    from tradeoff_curves import keepers_results

    return write_run_results(argv, __doc__.splitlines()[0], OUT, keepers_results, "episodes per point")


if __name__ == "__main__":
    sys.exit(main())
