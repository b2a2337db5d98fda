"""The strategist's held-out test in words and tables (docs/results.md's ``strategist-held-out`` block), from
docs/results/strategist_held_out.json (``python examples/strategist_held_out/run.py``).

Each chooser's figure is its share of the best per-variant choice: the mean score of its choices over the
mean of each variant's best (PROTOCOL.md). Over the five replicates: the pooled share (all held-out variants
together), the mean of the replicates' shares and its 95 % percentile-bootstrap interval over replicates
(``scipy.stats.bootstrap``), and the goal's verdict.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results" / "strategist_held_out.json"
FITS = {
    ("rank", "cross_entropy"): "by cross-entropy to each variant's rank scores",
    ("score", "cross_entropy"): "by cross-entropy to the cells' scores",
    ("score", "expected_score"): "by the expected-score objective on the cells' scores",
    ("rank", "expected_score"): "by the expected-score objective on each variant's rank scores",
}
CHOOSERS = ("rehearsal", "master policy")
BOOTSTRAP_SEED = 2026


def load(path: Path = RESULTS) -> dict[str, Any]:
    """The committed results."""
    return dict(json.loads(path.read_text()))


def pooled_share(data: Mapping[str, Any], chooser: str) -> float:
    """The chooser's score summed over every held-out variant of every replicate, over the best's sum."""
    chosen = sum(o["chosen_score"] for r in data["replicates"] for o in r["choosers"][chooser]["outcomes"])
    best = sum(o["best_score"] for r in data["replicates"] for o in r["choosers"][chooser]["outcomes"])
    return chosen / best if best else float("nan")


def share_interval(shares: list[float]) -> tuple[float, float]:
    """The 95 % percentile-bootstrap interval of the mean of the replicates' shares (the shares themselves
    where they are fewer than two or all equal)."""
    if len(shares) < 2 or max(shares) == min(shares):
        return min(shares), max(shares)
    result = stats.bootstrap(
        (np.asarray(shares),),
        np.mean,
        confidence_level=0.95,
        method="percentile",
        n_resamples=10_000,
        random_state=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def summary(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Per chooser (and the best fixed pair): the replicates' shares, their mean and interval, the pooled share,
    and whether the goal is met (the pooled share at least the goal) and met with confidence (the interval's
    lower end at least the goal)."""
    goal = float(data["design"]["goal"])
    out: dict[str, dict[str, Any]] = {}
    for chooser in CHOOSERS:
        shares = [float(r["choosers"][chooser]["ratio"]) for r in data["replicates"]]
        low, high = share_interval(shares)
        pooled = pooled_share(data, chooser)
        out[chooser] = {
            "shares": shares,
            "mean": float(np.mean(shares)),
            "ci": (low, high),
            "pooled": pooled,
            "met": pooled >= goal,
            "confident": low >= goal,
        }
    fixed = [float(r["best_fixed_ratio"]) for r in data["replicates"]]
    out["best fixed pair"] = {"shares": fixed, "mean": float(np.mean(fixed)), "ci": share_interval(fixed)}
    return out


def fitted(design: Mapping[str, Any]) -> str:
    """How the design fits its master policy, in words (a design without the field: design.yaml's fit)."""
    fit = design.get("master_policy", {"targets": "rank", "config": {"objective": "cross_entropy"}})
    words = FITS[(fit["targets"], fit["config"]["objective"])]
    return words if fit["config"].get("normalise", True) else f"{words}, unnormalised"


def table(data: Mapping[str, Any] | None = None) -> str:
    """The generated block: per-replicate shares, the summary and the verdicts."""
    data = load() if data is None else data
    design = data["design"]
    figures = summary(data)
    replicates = data["replicates"]
    n_variants = sum(len(r["variants"]) for r in replicates)
    lines = [
        f"`{data['command']}`: {len(data['pairs'])} candidate pairs; a master policy fitted "
        f"{fitted(design)} of {len(data['training_variants'])} training variants; {len(replicates)} held-out "
        "families of "
        f"{design['held_out']['draw']} variants each ({n_variants} in all), drawn from seeds "
        f"{', '.join(str(s) for s in design['held_out']['seeds'])} (the actual game's map and the training maps "
        f"skipped); every pair played {design['evaluation']['episodes']} episodes of "
        f"{design['evaluation']['steps']} steps on each, and the rehearsal its own "
        f"{design['evaluation']['episodes']} in the perceived map's game. Share = the chooser's mean agents "
        "crossed over the best per-variant choice's (pairs ranked by agents crossed, then apples per agent).",
        "",
        "| held-out seed | rehearsal | master policy | best fixed pair |",
        "|---:|---:|---:|---|",
    ]
    for r in replicates:
        shares = " | ".join(f"{100 * r['choosers'][c]['ratio']:.1f}%" for c in CHOOSERS)
        lines.append(f"| {r['seed']} | {shares} | `{r['best_fixed']}` {100 * r['best_fixed_ratio']:.1f}% |")
    lines += [
        "",
        f"| chooser | mean share [95% CI over families] | pooled share | goal ≥ {100 * design['goal']:.0f}% |",
        "|---|---|---:|---|",
    ]
    for chooser in (*CHOOSERS, "best fixed pair"):
        f = figures[chooser]
        interval = f"{100 * f['mean']:.1f}% [{100 * f['ci'][0]:.1f}%, {100 * f['ci'][1]:.1f}%]"
        if "pooled" in f:
            verdict = "met, the interval above it" if f["confident"] else "met" if f["met"] else "not met"
            lines.append(f"| {chooser} | {interval} | {100 * f['pooled']:.1f}% | {verdict} |")
        else:
            lines.append(f"| {chooser} (per family, chosen on its own held-out episodes) | {interval} | | |")
    return "\n".join(lines) + "\n"


def findings(data: Mapping[str, Any] | None = None) -> str:
    """One sentence per chooser on the goal, from :func:`summary`."""
    data = load() if data is None else data
    goal = 100 * float(data["design"]["goal"])
    words = []
    for chooser in CHOOSERS:
        f = summary(data)[chooser]
        state = (
            f"meets the {goal:.0f}% goal with its interval above it"
            if f["confident"]
            else f"meets the {goal:.0f}% goal in the pooled share, its interval reaching below it"
            if f["met"]
            else f"falls short of the {goal:.0f}% goal"
        )
        words.append(f"The {chooser} {state} ({100 * f['pooled']:.1f}% pooled).")
    return " ".join(words)
