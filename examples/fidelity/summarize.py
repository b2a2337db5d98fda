"""Summarise the differential's per-episode rows into the committed results file.

Reads ``<runs>/<side>_s<seed>.jsonl`` (written by differential.py, or for the side ``original_code`` by a
driver of the original implementation's own code, see examples/fidelity/README.md) and writes
``docs/results/fidelity/differential.json``:

* per side and seed: the crossed EMA (0.99 / 0.01, started at the first episode's value, as ctma's trainer
  and the original's notebook log it) and apples per agent over the 100 episodes up to each checkpoint,
  apples per agent over the last 100 episodes, the episode of the first crossing;
* per side, seed and diagnostic: its mean over each window of episodes (:data:`WINDOWS`);
* per diagnostic, window and pair of sides: the difference of the means over seeds with its 95 % bootstrap
  interval (``scipy.stats.bootstrap``, the two sides' seeds resampled independently, seeded).

Usage::

    python examples/fidelity/summarize.py runs/fidelity [--out docs/results/fidelity/differential.json] \
        [--keep docs/results/fidelity/differential.json]

``--keep`` carries over the seeds an earlier results file summarised whose rows the folder no longer holds (a
run folder does not move to the next machine; the committed summaries do).
"""

from __future__ import annotations

import argparse
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import bootstrap

EMA_DECAY = 0.99
CHECKPOINTS = (200, 400, 600, 800, 1000)
#: Windows of 0-based episodes [start, stop) over which each diagnostic is averaged.
WINDOWS = ((0, 1), (1, 10), (10, 50), (50, 200), (200, 600), (600, 1000))
#: The pairs of sides compared (first minus second).
PAIRS = (
    ("original", "ctma"),
    ("original", "ctma_plain_norm"),
    ("ctma_plain_norm", "ctma"),
    ("original_code", "ctma"),
    ("original_code", "ctma_plain_norm"),
)
#: Episodes over which apples per agent are averaged before each checkpoint.
APPLES_SPAN = 100
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 2026
DEFAULT_OUT = Path("docs/results/fidelity/differential.json")
_FILE = re.compile(r"^(?P<side>[a-z_]+)_s(?P<seed>\d+)\.jsonl$")


def crossed_ema(crossed: Sequence[float]) -> np.ndarray:
    """The crossed EMA after each episode (started at the first episode's value)."""
    out = np.empty(len(crossed))
    ema = float(crossed[0]) if len(crossed) else 0.0
    for i, value in enumerate(crossed):
        ema = float(value) if i == 0 else EMA_DECAY * ema + (1.0 - EMA_DECAY) * float(value)
        out[i] = ema
    return out


def seed_summary(rows: list[dict[str, float]]) -> dict[str, Any]:
    """Headline figures and window means of one seed's rows."""
    crossed = [r["crossed"] for r in rows]
    ema = crossed_ema(crossed)
    first = next((int(r["episode"]) + 1 for r in rows if r["crossed"] > 0), None)
    keys = sorted(k for k in rows[0] if k != "episode")
    windows = {}
    for start, stop in WINDOWS:
        part = rows[start:stop]
        if len(part) == stop - start:
            windows[f"{start}-{stop}"] = {k: float(np.mean([r[k] for r in part])) for k in keys}
    return {
        "episodes": len(rows),
        "crossed_ema": {str(c): float(ema[c - 1]) for c in CHECKPOINTS if c <= len(rows)},
        "apples_100": {
            str(c): float(np.mean([r["apples_per_agent"] for r in rows[c - APPLES_SPAN : c]]))
            for c in CHECKPOINTS
            if APPLES_SPAN <= c <= len(rows)
        },
        "apples_last_100": float(np.mean([r["apples_per_agent"] for r in rows[-100:]])),
        "first_crossing_episode": first,
        "windows": windows,
    }


def difference_ci(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """mean(a) - mean(b) with its 95 % percentile-bootstrap interval over the two samples of seeds."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    diff = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return {"difference": diff, "low": float("nan"), "high": float("nan"), "n_a": len(x), "n_b": len(y)}
    result = bootstrap(
        (x, y),
        lambda u, v, axis=-1: np.mean(u, axis=axis) - np.mean(v, axis=axis),
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=0.95,
        method="percentile",
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    ci = result.confidence_interval
    return {"difference": diff, "low": float(ci.low), "high": float(ci.high), "n_a": len(x), "n_b": len(y)}


def load_runs(directory: Path) -> dict[str, dict[int, list[dict[str, float]]]]:
    """Every complete (side, seed) file of a differential directory."""
    runs: dict[str, dict[int, list[dict[str, float]]]] = {}
    for path in sorted(directory.iterdir()):
        match = _FILE.match(path.name)
        if match:
            rows = [json.loads(line) for line in path.read_text().splitlines() if line]
            runs.setdefault(match["side"], {})[int(match["seed"])] = rows
    return runs


def _values(summaries: dict[int, dict[str, Any]], path: tuple[str, ...]) -> list[float]:
    values = []
    for summary in summaries.values():
        node: Any = summary
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, (int, float)):
            values.append(float(node))
    return values


def kept_seeds(
    previous: dict[str, Any], runs: dict[str, dict[int, list[dict[str, float]]]]
) -> dict[str, dict[int, Any]]:
    """The (side, seed) summaries of an earlier results file whose rows ``runs`` does not hold (a machine's run
    folder is not kept; the committed summaries are), to be compared beside the rows that are there."""
    kept: dict[str, dict[int, Any]] = {}
    for side, seeds in previous.get("sides", {}).items():
        for seed, summary in seeds.items():
            if int(seed) not in runs.get(side, {}):
                kept.setdefault(side, {})[int(seed)] = summary
    return kept


def summarize(
    runs: dict[str, dict[int, list[dict[str, float]]]], kept: dict[str, dict[int, Any]] | None = None
) -> dict[str, Any]:
    """The results file's content, every seed cut to the episodes all of them have reached (so that the sides
    are compared on the same episodes); ``kept`` adds seeds summarised before (:func:`kept_seeds`), each of
    which must have reached exactly that many episodes.

    Raises:
        ValueError: If a kept seed's episodes differ from the rows' common length (its summary cannot be cut).
    """
    kept = kept or {}
    lengths = [len(rows) for seeds in runs.values() for rows in seeds.values()]
    kept_lengths = {(side, seed): int(s["episodes"]) for side, seeds in kept.items() for seed, s in seeds.items()}
    common = min(lengths) if lengths else min(kept_lengths.values())
    wrong = sorted(f"{side} seed {seed} ({n})" for (side, seed), n in kept_lengths.items() if n != common)
    if wrong:
        raise ValueError(
            f"kept seeds {', '.join(wrong)} were summarised at other episode counts than the rows' {common}: "
            "give their rows, or train the other seeds to the same episodes"
        )
    runs = {side: {seed: rows[:common] for seed, rows in seeds.items()} for side, seeds in runs.items()}
    sides: dict[str, dict[int, Any]] = {
        side: {seed: seed_summary(rows) for seed, rows in seeds.items()} for side, seeds in runs.items()
    }
    for side, seeds in kept.items():
        sides.setdefault(side, {}).update(seeds)
    sides = {side: dict(sorted(seeds.items())) for side, seeds in sides.items()}
    headline = [("crossed_ema", str(c)) for c in CHECKPOINTS] + [("apples_100", str(c)) for c in CHECKPOINTS]
    headline += [("apples_last_100",), ("first_crossing_episode",)]
    comparisons: dict[str, Any] = {}
    for a, b in PAIRS:
        if a not in sides or b not in sides:
            continue
        pair: dict[str, Any] = {}
        for path in headline:
            va, vb = _values(sides[a], path), _values(sides[b], path)
            if va and vb:
                pair["/".join(path)] = difference_ci(va, vb)
        keys = sorted({k for s in sides[a].values() for w in s["windows"].values() for k in w})
        for start, stop in WINDOWS:
            window = f"{start}-{stop}"
            for key in keys:
                va = _values(sides[a], ("windows", window, key))
                vb = _values(sides[b], ("windows", window, key))
                if va and vb:
                    pair[f"{window}/{key}"] = difference_ci(va, vb)
        comparisons[f"{a} - {b}"] = pair
    return {
        "format": 1,
        "preset": "baseline_t1.0_300",
        "ema_decay": EMA_DECAY,
        "windows": [f"{s}-{e}" for s, e in WINDOWS],
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "method": "percentile"},
        "sides": {side: {str(seed): s for seed, s in seeds.items()} for side, seeds in sides.items()},
        "comparisons": comparisons,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument(
        "--keep", type=Path, default=None, metavar="RESULTS",
        help="an earlier results file (e.g. the committed one) whose seeds without rows here are kept",
    )
    args = parser.parse_args(argv)
    if not args.runs.is_dir():
        parser.error(f"{args.runs} is not a directory of differential rows")
    if args.keep is not None and not args.keep.is_file():
        parser.error(f"--keep {args.keep}: no such results file")
    runs = load_runs(args.runs)
    kept = kept_seeds(json.loads(args.keep.read_text()), runs) if args.keep is not None else {}
    if not runs and not kept:
        parser.error(f"{args.runs} holds no <side>_s<seed>.jsonl file")
    try:
        summary = summarize(runs, kept)
    except ValueError as error:
        parser.error(str(error))
    content = json.dumps(summary, indent=1, sort_keys=True) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(content)
    os.replace(tmp, args.out)
    counts = {side: len(seeds) for side, seeds in summary["sides"].items()}
    print(f"wrote {args.out}: sides {', '.join(f'{s} ({n} seeds)' for s, n in sorted(counts.items()))}"
          + (f"; kept from {args.keep}: {sum(len(v) for v in kept.values())} seeds" if kept else ""))


if __name__ == "__main__":
    main()
