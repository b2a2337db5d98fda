"""Pursuit results over training seeds: the CTMA team (the strategist's choice) against the flat baseline (the same
REINFORCE learner in the actual game, no leader, no zone) and a random team, at a small budget.

Each seed is one pipeline run of ``pursuit.yaml`` with :data:`BUDGET` (resumed where it stopped); the random team
plays the same number of evaluation episodes of the actual game. The figure is catches taken part in per pursuer
(the game's success metric over the episode, per agent), a seed's evaluation mean; across seeds: the mean with its
95 % bootstrap interval, and the paired CTMA - flat difference::

    python examples/pursuit/results.py --seeds 0 1 2 --runs runs/pursuit_results --out docs/results/pursuit.json

It also writes the training curves of the followers and the flat baseline beside it (``pursuit_curves.png``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ctma.io.files import atomic_write_text

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BUDGET: list[str] = [
    "scout.params={follower_length: 100, leader_length: 200}",
    "followers.0.params.episodes=20",
    "followers.0.params.checkpoint_every=10",
    "leaders.2.train={generations: 2, population: 4, episodes_per_candidate: 1, final_episodes: 2, steps: 200}",
    "leader_eval_episodes=2",
    "strategist.train.episodes=2",
    "baseline={episodes: 20, steps: 100, t0: 1.0, culture: {id: individualist}}",
    "evaluation={episodes: 8, steps: 200, gif: false}",
]
"""The small budget of every seed's run: the followers' 20 updates of one 100-step episode (the scout's moving-zone
sim, the ``reinforce`` follower's default) against the flat baseline's 20 updates of one 100-step episode of the
actual game, the same env-steps; then 8 evaluation episodes of 200 steps."""


def run_seed(seed: int, runs: Path) -> Path:
    """Run (or resume) seed ``seed``'s pipeline into ``runs/s<seed>``; return the run directory."""
    out = runs / f"s{seed}"
    sets = [arg for item in [*BUDGET, f"seed={seed}"] for arg in ("--set", item)]
    command = [
        sys.executable,
        "-m",
        "ctma.cli",
        "--plugin",
        str(HERE / "pursuit.py"),
        "run",
        str(HERE / "pursuit.yaml"),
        "--out",
        str(out),
        "--no-progress",
        *sets,
    ]
    env = {**os.environ, "CTMA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    subprocess.run(command, cwd=ROOT, env=env, check=True)
    return out


def random_team(game: Any, episodes: int, steps: int, seed: int) -> float:
    """Catches taken part in per pursuer of uniformly random actions, the mean over ``episodes`` episodes."""
    from ctma.seeding import derive_seed, numpy_rng
    from ctma.sims.protocol import make_vec_sim

    sim = make_vec_sim(game.model_copy(update={"episode_length": steps}), episodes)
    sim.reset(seed=derive_seed(seed, "random-team"))
    rng, took_part = numpy_rng(seed, "random-team", "actions"), np.zeros((episodes, sim.num_agents))
    for _ in range(steps):
        took_part += sim.step(rng.integers(0, game.num_actions, (episodes, sim.num_agents))).events.ate
    return float(took_part.mean())


def training_curve(metrics: Path) -> list[float]:
    """Catches taken part in per pursuer of each training episode of a run (its ``metrics.csv``)."""
    import csv

    with metrics.open() as handle:
        return [float(row["apples_per_agent"]) for row in csv.DictReader(handle)]


def plot_curves(curves: dict[str, list[list[float]]], path: Path) -> Path:
    """The training curves (mean over seeds, each seed faint) of the followers and the flat baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 3.5))
    for (name, runs), colour in zip(curves.items(), ("tab:blue", "tab:orange"), strict=False):
        values = np.array(runs)
        for run in values:
            axes.plot(run, color=colour, alpha=0.25, linewidth=0.8)
        axes.plot(values.mean(axis=0), color=colour, label=name)
    axes.set_xlabel("training episode (update)")
    axes.set_ylabel("catches taken part in per pursuer")
    axes.set_title("pursuit_v6: training, 100-step episodes")
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def summarize(seeds: Sequence[int], runs: Path) -> dict[str, Any]:
    """Every seed's figures and the statistics across seeds."""
    sys.path.insert(0, str(HERE))
    import pursuit  # noqa: F401 - registers the game the runs' configs name

    from ctma.config import load_config
    from ctma.eval.stats import paired_comparison, seed_statistics
    from ctma.pipeline import PipelineConfig

    rows: dict[str, dict[str, float]] = {}
    curves: dict[str, list[list[float]]] = {"CTMA followers (moving-zone sim)": [], "flat baseline (actual game)": []}
    for seed in seeds:
        steps = runs / f"s{seed}" / "steps"
        curves["CTMA followers (moving-zone sim)"].append(
            training_curve(steps / "2_followers" / "pursuers" / "metrics.csv")
        )
        curves["flat baseline (actual game)"].append(training_curve(steps / "5_evaluate" / "baseline" / "metrics.csv"))
        evaluation = json.loads((runs / f"s{seed}" / "steps" / "5_evaluate" / "eval.json").read_text())
        ctma_name = next(name for name in evaluation if name.startswith("CTMA team ("))
        config = load_config(PipelineConfig, runs / f"s{seed}" / "config.yaml")
        rows[str(seed)] = {
            "ctma": evaluation[ctma_name]["apples_per_agent_mean"],
            "flat": evaluation["temperature baseline"]["apples_per_agent_mean"],
            "random": random_team(config.game, config.evaluation.episodes, config.evaluation.steps, seed),
            "ctma_team": ctma_name,
        }
    summary: dict[str, Any] = {}
    for team in ("ctma", "flat", "random"):
        stats = seed_statistics([rows[s][team] for s in rows]).mean
        summary[team] = {"mean": stats.value, "ci": [stats.low, stats.high]}
    paired = paired_comparison([rows[s]["ctma"] for s in rows], [rows[s]["flat"] for s in rows])
    summary["ctma_minus_flat"] = {
        "mean": paired.difference.value,
        "ci": [paired.difference.low, paired.difference.high],
    }
    return {
        "metric": "catches taken part in per pursuer (evaluation mean of a seed)",
        "budget": BUDGET,
        "command": "python examples/pursuit/results.py --seeds " + " ".join(map(str, seeds)),
        "seeds": rows,
        "summary": summary,
        "training_curves": curves,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--runs", type=Path, default=Path("runs/pursuit_results"))
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "pursuit.json")
    parser.add_argument("--summarize-only", action="store_true", help="the runs are finished: only summarize them")
    args = parser.parse_args()
    if not args.summarize_only:
        for seed in args.seeds:
            run_seed(seed, args.runs)
    results = summarize(args.seeds, args.runs)
    atomic_write_text(args.out, json.dumps(results, indent=2) + "\n")  # never a half-written results file
    plot = plot_curves(results["training_curves"], args.out.with_name(args.out.stem + "_curves.png"))
    print(f"wrote {args.out} and {plot}")


if __name__ == "__main__":
    main()
