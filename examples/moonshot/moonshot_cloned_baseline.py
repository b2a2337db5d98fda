"""Play the shipped moonshot team, the shipped baseline and the cloned baseline on the same episodes into
docs/results/moonshot_cloned_baseline.json.

Usage::

    python examples/moonshot/moonshot_cloned_baseline.py     # about 3 minutes per evaluation seed on one core
    python scripts/gen_docs.py                               # regenerate the moonshot's matched-baseline tables

The cloned baseline is the moonshot's member selection applied to the baseline's networks, with no training:
each of ``pretrained:baseline``'s ten members' clone teams (every agent acting with that member's network)
plays 8 episodes of the baseline's own training game (food_d37, 300 steps, no zone) on a trial seed of its own,
scored by apples per agent, as moonshot_handset.yaml's ``eater_clones`` candidate chooses its eater; every agent
then acts with the best member's network (``moonshot_report.cloned_baseline``). The three teams
then play ``pretrained:moonshot``'s evaluation episodes (30 x 500 steps, `paper` rules) at evaluation seeds 0
(the shipped teams' own), 777 and 2027; every episode's figures are written, so the teams are compared episode by
episode. Only the shipped networks of training seed 0 exist, so these rows are one training seed's. Nothing is
written unless every evaluation finished.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "results" / "moonshot_cloned_baseline.json"


def main(argv: list[str] | None = None) -> int:
    from moonshot_report import SHIPPED_EVALUATION_SEEDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SHIPPED_EVALUATION_SEEDS),
                        help="evaluation seeds (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=30, help="episodes per team and evaluation seed")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error(f"--episodes must be >= 2 (an interval over episodes needs two), got {args.episodes}")
    if len(set(args.seeds)) != len(args.seeds):
        parser.error(f"--seeds must differ from each other, got {args.seeds}")

    import torch

    torch.set_num_threads(1)
    from moonshot_report import shipped_comparison

    from ctma.io.files import atomic_write_text

    results = shipped_comparison(args.seeds, args.episodes)
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
