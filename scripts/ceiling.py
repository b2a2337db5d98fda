"""Compute the ceiling of the paper's evaluation and the scripted planners' figures; publish them.

Usage::

    python scripts/ceiling.py            # write docs/results/ceiling.json and rewrite docs/ceiling.md's table
    python scripts/ceiling.py --check    # exit 1 if the page's table differs from the committed JSON
    python scripts/ceiling.py --episodes 2 --out /tmp/ceiling.json   # a quick run elsewhere

Deterministic: the Crossing and the planners have no randomness (the protocol's seed is recorded only).
The page's block between ``<!-- begin generated: ceiling -->`` and ``<!-- end generated: ceiling -->`` is
``ctma.games.crossing.ceiling_report.ceiling_table`` of the JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "ceiling.json"
PAGE = ROOT / "docs" / "ceiling.md"
BLOCK = re.compile(r"(<!-- begin generated: ceiling -->\n)(?P<body>.*?)(<!-- end generated: ceiling -->)", re.S)


def render_page(text: str, results: dict) -> str:
    """``text`` with its ceiling block rewritten from ``results``.

    Raises:
        ValueError: If the page has no ceiling block.
    """
    from ctma.games.crossing.ceiling_report import ceiling_table

    if not BLOCK.search(text):
        raise ValueError("the page has no <!-- begin generated: ceiling --> ... <!-- end generated: ceiling --> block")
    body = ceiling_table(results)
    return BLOCK.sub(lambda m: m.group(1) + body + m.group(3), text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check the page against the committed JSON")
    parser.add_argument("--episodes", type=int, default=30, help="episodes of the evaluation (paper: 30)")
    parser.add_argument("--seed", type=int, default=0, help="the protocol's root seed")
    parser.add_argument("--out", type=Path, default=RESULTS, help="where to write the JSON")
    args = parser.parse_args(argv)
    if args.check:
        results = json.loads(RESULTS.read_text())
        text = PAGE.read_text()
        if render_page(text, results) != text:
            print(f"{PAGE.relative_to(ROOT)}: the ceiling block differs from {RESULTS.relative_to(ROOT)}; "
                  "run python scripts/ceiling.py", file=sys.stderr)
            return 1
        return 0
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    from ctma.games.crossing.ceiling_report import build_results
    from ctma.io.files import atomic_write_text

    results = build_results(episodes=args.episodes, seed=args.seed)
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    if args.out.resolve() == RESULTS.resolve():
        atomic_write_text(PAGE, render_page(PAGE.read_text(), results))
    print(json.dumps({p: {k: r[k] for k in ("crossed_mean", "apples_per_agent_mean")}
                      for p, r in results["planners"].items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
