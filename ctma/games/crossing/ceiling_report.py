"""The ceiling's published figures: the bounds, the scripted planners' evaluation and the paper beside them.

:func:`build_results` computes everything docs/ceiling.md reports (a JSON-compatible dict, committed as
docs/results/ceiling.json by ``python scripts/ceiling.py``); :func:`ceiling_table` renders the page's generated
table from that dict alone, so that a test can check the page against the committed file.
"""

from __future__ import annotations

from typing import Any

from ctma.eval.metrics import plus_minus
from ctma.eval.protocol import BASELINE_STEPS, PAPER_EPISODES, EvalProtocolConfig, evaluate
from ctma.games.crossing.ceiling import PLANS, CeilingBound, ceiling
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.paper.numbers import BASELINE, CHECKPOINTS, TABLE7_TRAJECTORY
from ctma.games.crossing.planners import PLANNER_PLANS, HarvestPlanner

PLAN_TITLES = {
    "free": "any team (no restriction)",
    "straight": "all walk straight to pile 2 and stay",
    "straight_return": "all walk straight to pile 2, some come back to pile 1",
    "all_cross": "every agent eats at pile 2 at least once (best split)",
}
PLANNER_BOUND = {"straight": "straight", "relay": "all_cross"}
"""The plan whose bound each planner is held to."""
FOLLOWER_STEPS = (600, 700, 900)
"""Episode lengths of the paper's follower evaluation (T8; T5-T7; T1-T4)."""


def bound_record(bound: CeilingBound) -> dict[str, Any]:
    """A bound as JSON-compatible data."""
    return {
        "plan": bound.plan,
        "steps": bound.steps,
        "total": bound.total,
        "per_agent": bound.per_agent,
        "pile1": bound.near_total,
        "pile2": bound.far_total,
        "simple_total": bound.simple_total,
        "capacity": bound.capacity,
        "cells": [
            {"cell": list(c), "pile": 2 if f else 1, "earliest": e, "first_eat": fe, "eats": n}
            for c, f, e, fe, n in zip(bound.cells, bound.far, bound.earliest, bound.first_eat, bound.eats,
                                      strict=True)
        ],
    }


def build_bounds(config: CrossingConfig | None = None, steps: int = BASELINE_STEPS) -> dict[str, Any]:
    """Every plan's bound for the paper's evaluation game, and the free bound at the follower lengths."""
    config = config if config is not None else CrossingConfig()
    return {
        "plans": {plan: bound_record(ceiling(config, plan, steps)) for plan in PLANS},
        "free_at_follower_lengths": {
            str(n): ceiling(config, "free", n).per_agent for n in FOLLOWER_STEPS
        },
    }


def evaluate_planner(
    plan: str, episodes: int = PAPER_EPISODES, seed: int = 0, config: CrossingConfig | None = None
) -> dict[str, Any]:
    """One planner through the paper's baseline evaluation protocol (30 x 500 steps, no zone)."""
    config = config if config is not None else CrossingConfig()
    planner = HarvestPlanner(config, plan=plan)  # type: ignore[arg-type]
    protocol = EvalProtocolConfig.baseline(episodes=episodes, seed=seed)
    report = evaluate(planner.actor_factory, config, protocol, factory=True, env_factory=planner.env_factory,
                      label=f"planner:{plan}")
    case = report.cases[0]
    return {
        "plan": plan,
        "bound_plan": PLANNER_BOUND[plan],
        "episodes": case.episodes,
        "steps": case.steps,
        "seed": seed,
        "crossed_mean": case.crossed_mean,
        "crossed_ci": case.crossed_ci,
        "apples_per_agent_mean": case.apples_per_agent_mean,
        "apples_per_agent_ci": case.apples_per_agent_ci,
        "apples_per_agent_min": min(case.apples_per_agent),
        "apples_per_agent_max": max(case.apples_per_agent),
    }


def paper_figures() -> dict[str, Any]:
    """The paper's numbers the page compares with (Tables 5 and 7, checkpoints 500 .. 3000)."""
    apples, crossed = BASELINE["baseline_t1.0_300"]
    return {
        "checkpoints": list(CHECKPOINTS),
        "baseline_t1.0_300": {"apples_per_agent": list(apples), "crossed": list(crossed)},
        "trajectory_followers": {
            str(t0): {"apples_per_agent": list(a), "crossed": list(c)} for t0, (c, a) in TABLE7_TRAJECTORY.items()
        },
        "baseline_best_apples": max(max(a) for a, _ in BASELINE.values()),
    }


def build_results(episodes: int = PAPER_EPISODES, seed: int = 0) -> dict[str, Any]:
    """Everything docs/ceiling.md reports (deterministic: the game and the planners have no randomness)."""
    config = CrossingConfig()
    return {
        "game": {
            "map": config.map,
            "rules": config.rules if isinstance(config.rules, str) else "custom",
            "steps": BASELINE_STEPS,
            "num_agents": config.num_agents,
            "regrowth_period": config.apple_regrowth_steps + 1,
        },
        "bounds": build_bounds(config),
        "planners": {plan: evaluate_planner(plan, episodes, seed, config) for plan in PLANNER_PLANS},
        "paper": paper_figures(),
    }


def ceiling_table(results: dict[str, Any]) -> str:
    """The generated block of docs/ceiling.md, from :func:`build_results`' dict (or the committed JSON)."""
    game = results["game"]
    plans = results["bounds"]["plans"]
    lines = [
        f"{game['map']}, `{game['rules']}` rules, {game['steps']} steps, {game['num_agents']} agents, regrowth "
        f"period {game['regrowth_period']} steps.",
        "",
        "| plan | bound, apples per agent | pile 1 | pile 2 | total | per-cell bound (no slot constraint) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for plan, record in plans.items():
        lines.append(
            f"| `{plan}`: {PLAN_TITLES.get(plan, plan)} | {record['per_agent']:.1f} | {record['pile1']} | "
            f"{record['pile2']} | {record['total']} | {record['simple_total']} |"
        )
    lines += [
        "",
        "The scripted planners (`ctma.games.crossing.planners.HarvestPlanner`) in the paper's evaluation "
        "(`EvalProtocolConfig.baseline()`: 30 episodes x 500 steps, no zone); mean ± 95% t-interval over "
        "episodes:",
        "",
        "| planner | agents crossed | apples per agent | its plan's bound | share of the bound |",
        "|---|---:|---:|---:|---:|",
    ]
    for plan, run in results["planners"].items():
        bound = plans[run["bound_plan"]]["per_agent"]
        share = run["apples_per_agent_mean"] / bound if bound else float("nan")
        lines.append(
            f"| `{plan}` ({run['episodes']} x {run['steps']}) | "
            f"{plus_minus(run['crossed_mean'], run['crossed_ci'])} | "
            f"{plus_minus(run['apples_per_agent_mean'], run['apples_per_agent_ci'])} | "
            f"{bound:.1f} (`{run['bound_plan']}`) | {100 * share:.1f}% |"
        )
    paper = results["paper"]
    checkpoints = paper["checkpoints"]
    base = paper["baseline_t1.0_300"]["apples_per_agent"]
    free = plans["free"]["per_agent"]
    lines += [
        "",
        "The paper's teams against the free bound (apples per agent per checkpoint; the followers' figures come "
        "from their 600-900-step trajectory episodes, whose free bounds are "
        + ", ".join(f"{v:.1f} at {n} steps" for n, v in results["bounds"]["free_at_follower_lengths"].items())
        + "):",
        "",
        "| team (paper) | " + " | ".join(str(c) for c in checkpoints) + " | best (share of the 500-step bound) |",
        "|---|" + "---:|" * (len(checkpoints) + 1),
        "| baseline T0 = 1.0, 300 steps (Table 5) | " + " | ".join(f"{v:.1f}" for v in base)
        + f" | {max(base):.1f} ({100 * max(base) / free:.0f}%) |",
    ]
    for t0, row in paper["trajectory_followers"].items():
        apples = row["apples_per_agent"]
        lines.append(
            f"| trajectory followers T0 = {t0} (Table 7) | " + " | ".join(f"{v:.1f}" for v in apples)
            + f" | {max(apples):.1f} (longer episodes) |"
        )
    return "\n".join(lines) + "\n"


__all__ = ["PLAN_TITLES", "PLANNER_BOUND", "build_bounds", "build_results", "ceiling_table", "evaluate_planner"]
