"""How the master policy should be fitted, studied on training variants only (no held-out variant is read).

    python examples/strategist_held_out/design_study.py --work runs/strategist_design_study \
        --out examples/strategist_held_out/design_study.json

The study plays every candidate pair of design.yaml on a large training family (every named variant and
``--drawn`` variants drawn from the training family's own seed, the same generator stream design.yaml's 16 come
from) and asks, by k-fold cross-validation over those variants, which way of fitting the master policy and how
many training variants give the highest share of the best per-variant choice on variants the fit did not see.
Its output is what a revised design (design_v2.yaml) may be chosen on: nothing in it comes from a held-out family.

Stages are cached in ``--work`` (the CEM leader and the payoff table), so a rerun only refits.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ctma.games.crossing.strategist.payoffs import PayoffTable, payoff_table
from ctma.games.crossing.variants import NAMED_VARIANTS, variant_family
from ctma.io.files import atomic_write_text
from ctma.roles.strategist.master_policy import MasterPolicy, MasterPolicyConfig
from ctma.roles.strategist.perception import FEATURE_NAMES
from ctma.seeding import derive_seed


def _driver() -> ModuleType:
    """The sibling run.py, under the name the tests give it too (other examples have a run.py of their own)."""
    name = "strategist_held_out_run"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parent / "run.py")
        assert spec is not None and spec.loader is not None
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


driver = _driver()
Design, _cached, candidate_set, load_design = driver.Design, driver._cached, driver.candidate_set, driver.load_design

FITS: dict[str, tuple[str, dict[str, Any]]] = {
    # name: (targets, MasterPolicyConfig fields). targets "rank": each variant's rank scores in the objective's
    # order (what design.yaml's fit uses); "score": the cells' scores (the objective's first criterion, capped).
    "rank, cross-entropy (design.yaml)": ("rank", {}),
    "score, cross-entropy": ("score", {}),
    "score, expected score": ("score", {"objective": "expected_score"}),
    "score, expected score, unnormalised": ("score", {"objective": "expected_score", "normalise": False}),
}


def study_table(design: Design, work: Path, drawn: int) -> PayoffTable:
    """Every pair on every named variant and ``drawn`` variants drawn from the training family's seed."""
    family = design.training
    variants = (variant_family(list(NAMED_VARIANTS)) if family.named else []) + variant_family(
        drawn, seed=family.drawn_seed
    )
    candidates = candidate_set(design, work)
    data = _cached(
        work / f"study_table_{drawn}.json",
        lambda: payoff_table(variants, candidates, design.evaluation, derive_seed(design.seed, "train")).model_dump(
            mode="json"
        ),
    )
    return PayoffTable.model_validate(data)


def cross_validated_share(
    table: PayoffTable, design: Design, targets: str, config: MasterPolicyConfig, train_size: int, folds: int, seed: int
) -> float:
    """The pooled share (mean agents crossed of the choices over the mean of each variant's best) on each of
    ``folds`` folds of the drawn variants (what a held-out family is), each fit on ``train_size`` variants taken
    at random from the named ones and the other folds."""
    objective = design.evaluation.objective()
    scores = table.fit_scores(objective) if targets == "rank" else table.score_array()
    features = table.feature_array()
    crossed = np.asarray(table.crossed, dtype=np.float64)
    best = crossed[np.arange(len(crossed)), table.best_pairs(objective)]
    rng = np.random.default_rng(seed)
    drawn = np.flatnonzero([name not in NAMED_VARIANTS for name in table.variants])
    order = rng.permutation(drawn)
    chosen_total, best_total = 0.0, 0.0
    for fold in np.array_split(order, folds):
        rest = np.setdiff1d(np.arange(len(crossed)), fold)
        train = rng.choice(rest, size=min(train_size, len(rest)), replace=False)
        policy = MasterPolicy(table.pairs, FEATURE_NAMES, config)
        policy.fit(features[train], scores[train])
        chosen = policy.choose(features[fold])
        chosen_total += float(crossed[fold, chosen].sum())
        best_total += float(best[fold].sum())
    return chosen_total / best_total


def study(table: PayoffTable, design: Design, sizes: Sequence[int], folds: int, repeats: int) -> dict[str, Any]:
    """Each fit's cross-validated share at each training size (mean over ``repeats`` random splits)."""
    rows = []
    for name, (targets, fields) in FITS.items():
        config = MasterPolicyConfig(**fields)
        for size in sizes:
            shares = [
                cross_validated_share(table, design, targets, config, size, folds, seed=r) for r in range(repeats)
            ]
            rows.append({"fit": name, "train_variants": size, "share": float(np.mean(shares))})
            print(f"{name:40s} {size:4d} {np.mean(shares):.3f}")
    return {"variants": len(table.variants), "folds": folds, "repeats": repeats, "rows": rows}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path("runs/strategist_design_study"))
    parser.add_argument("--out", type=Path, default=Path("examples/strategist_held_out/design_study.json"))
    parser.add_argument("--drawn", type=int, default=120, help="variants drawn from the training seed")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args(argv)
    design = load_design()
    args.work.mkdir(parents=True, exist_ok=True)
    table = study_table(design, args.work, args.drawn)
    most = len(table.variants) - -(-args.drawn // args.folds)  # what the largest fold leaves to train on
    sizes = sorted({s for s in (29, 60, 90) if s < most} | {most})
    results = {"command": "python examples/strategist_held_out/design_study.py", "drawn": args.drawn}
    results.update(study(table, design, sizes, args.folds, args.repeats))
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
