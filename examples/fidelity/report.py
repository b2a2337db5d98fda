"""The differential's tables and verdicts, rendered from docs/results/fidelity/differential.json.

``scripts/gen_docs.py`` writes :func:`differential_block` into docs/reproducing.md (block
``fidelity-differential``); ``tests/experiments/test_fidelity.py`` checks that the page holds what the file
gives.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "fidelity" / "differential.json"
FIRST_UPDATES = RESULTS.with_name("first_updates.json")
SIDE_NAMES = {
    "original": "the original's maths (per agent)",
    "ctma": "ctma, `stable_norm` (default)",
    "ctma_plain_norm": "ctma, `stable_norm=false`",
    "original_code": "the original's own code (rebuilt)",
}
#: The side trained by the original implementation's own code, and the seeds per side the criterion needs.
ORIGINAL_CODE = "original_code"
MIN_SEEDS = 5
#: Checkpoints of issue 23's criterion.
CRITERION_EPISODES = ("600", "800", "1000")
#: The criterion of issue 23 for "indistinguishable": the interval of the difference holds 0 and |difference|
#: is at most this many crossers.
CROSSED_TOLERANCE = 0.5
#: The same numbers applied to apples per agent (mean over the 100 episodes up to a checkpoint): issue 23
#: asks for "the same for apples".
APPLES_TOLERANCE = 0.5
#: Learning-dynamics rows of the window table: (diagnostic, label, format).
DYNAMICS = (
    ("grad_norm", "gradient norm (mean over agents)", "{:.0f}"),
    ("clipped", "share of agents the 8000 clip acted on", "{:.3f}"),
    ("grad_norm.norm1.bias", "gradient norm, norm1 shift", "{:.0f}"),
    ("grad_norm.head.weight", "gradient norm, head weights", "{:.1f}"),
    ("adam_v.norm1.bias", "Adam second moment, norm1 shift", "{:.3g}"),
    ("adam_v.head.weight", "Adam second moment, head weights", "{:.3g}"),
    ("abs.norm1.bias", "mean abs, norm1 shift", "{:.4f}"),
    ("abs.conv1.bias", "mean abs, conv1 bias", "{:.4f}"),
    ("tagged_fraction", "tagged agent-steps", "{:.3f}"),
    ("laser_fraction", "laser among the others", "{:.3f}"),
)


def load(path: Path = RESULTS) -> dict[str, Any]:
    """The committed results file."""
    return json.loads(path.read_text())


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else float("nan")


def _side_values(data: dict[str, Any], side: str, *path: str) -> list[float]:
    out = []
    for summary in data["sides"].get(side, {}).values():
        node: Any = summary
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, (int, float)):
            out.append(float(node))
    return out


def _sides(data: dict[str, Any]) -> list[str]:
    return [s for s in SIDE_NAMES if s in data["sides"]]


def _ci(item: dict[str, Any] | None, digits: int = 2) -> str:
    if not item:
        return "-"
    if math.isnan(item["low"]):  # one seed on a side: a difference, no interval
        return f"{item['difference']:+.{digits}f} [no interval: one seed]"
    return f"{item['difference']:+.{digits}f} [{item['low']:+.{digits}f}, {item['high']:+.{digits}f}]"


def outcome_table(data: dict[str, Any]) -> str:
    """Crossed EMA at each checkpoint, apples and the first crossing: per side (mean, seed values) and the
    differences with their intervals."""
    sides = _sides(data)
    pairs = list(data["comparisons"])
    counts = {s: len(data["sides"][s]) for s in sides}
    head = ["measure", *(f"{SIDE_NAMES[s]} ({counts[s]} seed{'' if counts[s] == 1 else 's'})" for s in sides), *pairs]
    rows = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    trained = [_side_values(data, s, "episodes") for s in sides]
    rows.append(
        "| "
        + " | ".join(
            [
                "episodes trained (per seed)",
                *(f"{int(min(t))}" + ("" if min(t) == max(t) else f"–{int(max(t))}") for t in trained),
                *("" for _ in pairs),
            ]
        )
        + " |"
    )
    measures = [(("crossed_ema", c), f"crossed EMA at {c}") for c in ("200", "400", "600", "800", "1000")]
    measures += [(("apples_100", c), f"apples per agent, episodes {int(c) - 99}–{c}") for c in ("600", "800", "1000")]
    measures += [
        (("apples_last_100",), "apples per agent, the last 100 episodes trained"),
        (("first_crossing_episode",), "episode of the first crossing"),
    ]
    for path, label in measures:
        cells = [label]
        for side in sides:
            values = _side_values(data, side, *path)
            missing = len(data["sides"][side]) - len(values)
            text = f"{_mean(values):.2f} ({', '.join(f'{v:.2f}' for v in values)})" if values else "-"
            cells.append(text + (f"; {missing} seeds none yet" if values and missing else ""))
        for pair in pairs:
            cells.append(_ci(data["comparisons"][pair].get("/".join(path))))
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def dynamics_table(data: dict[str, Any]) -> str:
    """Each learning-dynamics diagnostic per window of episodes: the sides' means over seeds."""
    sides = _sides(data)
    head = ["diagnostic", "episodes", *(SIDE_NAMES[s] for s in sides)]
    rows = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(sides)]
    for key, label, fmt in DYNAMICS:
        for window in data["windows"]:
            values = [_side_values(data, s, "windows", window, key) for s in sides]
            if not any(values):
                continue
            start, stop = (int(x) for x in window.split("-"))
            span = f"{start + 1}" if stop - start == 1 else f"{start + 1}–{stop}"
            cells = [label, span, *((fmt.format(_mean(v)) if v else "-") for v in values)]
            rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def verdicts(data: dict[str, Any]) -> list[str]:
    """One sentence per compared pair: indistinguishable at 600, 800 and 1000 episodes or not, by the
    criterion (interval holds 0, |difference| <= :data:`CROSSED_TOLERANCE`)."""
    out = []
    for pair, items in data["comparisons"].items():
        if pair.startswith(f"{ORIGINAL_CODE} - "):
            continue  # :func:`original_code_verdicts` words these
        checks = [items.get(f"crossed_ema/{c}") for c in ("600", "800", "1000")]
        if not all(checks):
            out.append(f"`{pair}`: not every checkpoint has both sides yet.")
            continue
        held = [c["low"] <= 0.0 <= c["high"] and abs(c["difference"]) <= CROSSED_TOLERANCE for c in checks]
        words = ", ".join(f"{c['difference']:+.2f}" for c in checks)
        if all(held):
            verdict = "indistinguishable at 600, 800 and 1000 episodes"
        else:
            failed = [e for e, ok in zip(("600", "800", "1000"), held, strict=True) if not ok]
            verdict = f"not shown indistinguishable (fails at {', '.join(failed)} episodes)"
        out.append(
            f"`{pair}`: crossed-EMA differences {words}; {verdict} "
            f"(95 % bootstrap interval holds 0 and |difference| ≤ {CROSSED_TOLERANCE})."
        )
    return out


def _held(item: dict[str, Any], tolerance: float) -> bool:
    """Issue 23's criterion: the interval holds 0 and |difference| <= ``tolerance`` (never with no interval)."""
    if math.isnan(item["low"]) or math.isnan(item["high"]):
        return False
    return bool(item["low"] <= 0.0 <= item["high"] and abs(item["difference"]) <= tolerance)


def original_code_verdicts(data: dict[str, Any]) -> list[str]:
    """One sentence per comparison of the original's own code with a ctma side, by issue 23's criterion on the
    crossed EMA and apples at 600, 800 and 1000 episodes; it says plainly when a side has fewer than
    :data:`MIN_SEEDS` seeds."""
    n = len(data["sides"].get(ORIGINAL_CODE, {}))
    if n == 0:
        return [
            f"The original's own code: no seed has finished its episodes yet (0 of the {MIN_SEEDS} the "
            "criterion needs), so there is no comparison with it yet."
        ]
    out = []
    for other in ("ctma", "ctma_plain_norm"):
        pair = f"{ORIGINAL_CODE} - {other}"
        items = data["comparisons"].get(pair, {})
        crossed = [items.get(f"crossed_ema/{c}") for c in CRITERION_EPISODES]
        apples = [items.get(f"apples_100/{c}") for c in CRITERION_EPISODES]
        if not all(crossed) or not all(apples):
            out.append(f"`{pair}`: not every checkpoint of 600, 800 and 1000 episodes has both sides yet.")
            continue
        n_a, n_b = int(crossed[0]["n_a"]), int(crossed[0]["n_b"])
        failed = [
            f"crossed at {e}"
            for e, c in zip(CRITERION_EPISODES, crossed, strict=True)
            if not _held(c, CROSSED_TOLERANCE)
        ]
        failed += [
            f"apples at {e}" for e, a in zip(CRITERION_EPISODES, apples, strict=True) if not _held(a, APPLES_TOLERANCE)
        ]
        crossed_words = ", ".join(f"{c['difference']:+.2f}" for c in crossed)
        apples_words = ", ".join(f"{a['difference']:+.2f}" for a in apples)
        figures = (
            f"crossed-EMA differences {crossed_words}, apples per agent {apples_words} at 600, 800 and 1000 episodes"
        )
        if min(n_a, n_b) < MIN_SEEDS:
            at_these = (
                "the criterion holds at these seeds"
                if not failed
                else f"at these seeds the criterion fails ({', '.join(failed)})"
            )
            verdict = (
                f"only {n_a} seed{'s' if n_a != 1 else ''} of the original's code against {n_b} of "
                f"{SIDE_NAMES[other]}, fewer than the {MIN_SEEDS} per side the criterion needs: no "
                f"verdict yet ({at_these})"
            )
        elif not failed:
            verdict = "indistinguishable at 600, 800 and 1000 episodes, in crossed and in apples"
        else:
            verdict = f"not shown indistinguishable (fails: {', '.join(failed)})"
        out.append(
            f"`{pair}`: {figures}; {verdict} (criterion: 95 % bootstrap interval holds 0 and "
            f"|difference| ≤ {CROSSED_TOLERANCE} crossers, ≤ {APPLES_TOLERANCE} apples per agent)."
        )
    return out


def seeds_line(data: dict[str, Any]) -> str:
    """How many seeds each side of the whole runs has, the original's own code included when it has none."""
    counts = [f"{SIDE_NAMES[s]} {len(data['sides'][s])}" for s in _sides(data)]
    if ORIGINAL_CODE not in data["sides"]:
        counts.append(f"{SIDE_NAMES[ORIGINAL_CODE]} 0")
    return f"Seeds per side (each trained to its last episode): {', '.join(counts)}."


def differential_block(data: dict[str, Any] | None = None) -> str:
    """The generated block of docs/reproducing.md."""
    data = load() if data is None else data
    parts = [
        seeds_line(data),
        "",
        outcome_table(data),
        "",
        "Differences are first side minus second, with 95 % percentile-bootstrap intervals over seeds "
        f"({data['bootstrap']['resamples']} resamples, seed {data['bootstrap']['seed']}).",
        "",
        *(f"* {v}" for v in verdicts(data)),
        *(f"* {v}" for v in original_code_verdicts(data)),
        "",
        "Learning dynamics, means over seeds of each window's mean over episodes:",
        "",
        dynamics_table(data),
    ]
    return "\n".join(parts)


def _window_mean(data: dict[str, Any], side: str, window: str, key: str) -> float:
    return _mean(_side_values(data, side, "windows", window, key))


def first_updates_findings(data: dict[str, Any]) -> list[str]:
    """Generated sentences on the first updates: the first update's gradient norm per side, and the norm1
    shift's Adam second moment over updates 2-10 relative to the original's maths."""
    sides = _sides(data)
    first = ", ".join(f"{SIDE_NAMES[s]} {_window_mean(data, s, '0-1', 'grad_norm'):.0f}" for s in sides)
    out = [f"First update, gradient norm before the clip (mean over agents and seeds): {first}."]
    if "original" in sides:
        base = _window_mean(data, "original", "1-10", "adam_v.norm1.bias")
        ratios = ", ".join(
            f"{SIDE_NAMES[s]} {_window_mean(data, s, '1-10', 'adam_v.norm1.bias') / base:.2f}×"
            for s in sides
            if s != "original"
        )
        out.append(f"Updates 2–10, Adam's second moment of the norm1 shift relative to the original's maths: {ratios}.")
    crossed = [v for s in sides for v in _side_values(data, s, "windows", "0-1", "crossed")]
    crossing = sum(v > 0 for v in crossed)
    out.append(
        f"No seed of any side crossed anyone in its first episode ({len(crossed)} first episodes)."
        if crossing == 0
        else f"{crossing} of {len(crossed)} first episodes crossed at least one agent."
    )
    return out


def first_updates_block(data: dict[str, Any] | None = None) -> str:
    """The generated block of the first updates (docs/reproducing.md)."""
    data = load(FIRST_UPDATES) if data is None else data
    seeds = ", ".join(f"{SIDE_NAMES[s]}: {len(data['sides'][s])}" for s in _sides(data))
    return "\n".join(
        [
            f"Seeds per side: {seeds}. Means over seeds of each window's mean over updates:",
            "",
            dynamics_table(data),
            "",
            *(f"* {line}" for line in first_updates_findings(data)),
        ]
    )


if __name__ == "__main__":
    print(differential_block())
