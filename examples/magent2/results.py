"""MAgent2 battle results over training seeds: the CTMA team (the strategist's choice) against the flat baseline (the
same REINFORCE learner in the actual battle, no leader, no zone) and a random team, at a small budget.

Each seed is one pipeline run of ``battle.yaml`` with :data:`BUDGET` (resumed where it stopped); the random team
plays the same number of evaluation episodes of the actual battle. THEM are the ``idle`` opponent: at this budget
neither our trained team nor the flat one kills any of the ``scripted`` or ``random`` opponents, so they would give
no signal (found on exploratory runs, whose seeds are not among the results' seeds). The figure is kills per agent
of ours (the game's success metric over the episode, per agent), a seed's evaluation mean; across seeds: the mean
with its 95 % bootstrap interval, and the paired CTMA - flat difference::

    python examples/magent2/results.py --seeds 100 101 102 --runs runs/magent2_results --out docs/results/magent2.json

It also writes the training curves of the followers and the flat baseline beside it (``magent2_curves.png``).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ctma.io.files import atomic_write_text

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
OPPONENT = "idle"
"""THEM at this budget: the scripted and random opponents give no kills to learn from or to compare."""
BUDGET: list[str] = [
    f"game.env_kwargs={{map_size: 16, opponent: {OPPONENT}}}",
    f"scout.params={{follower_length: 100, leader_length: 200, step_cells: 2, game: {{env_kwargs: {{map_size: 16, "
    f"opponent: {OPPONENT}}}}}}}",
    "followers.0.params.episodes=200",
    "followers.0.params.checkpoint_every=50",
    "leader_eval_episodes=4",
    "strategist.train.episodes=4",
    "baseline={episodes: 200, steps: 100, t0: 1.0, culture: {id: warlike}}",
    "evaluation={episodes: 16, steps: 200, gif: false}",
]
"""The small budget of every seed's run: the followers' 200 updates of one 100-step episode (the scout's zone sims,
against the idle THEM) against the flat baseline's 200 updates of one 100-step episode of the actual battle (trained
with ``warlike``, paid for hits as the followers' ``battle_follower`` is, without the zone); then 16 evaluation
episodes of 200 steps."""
CURVES = ("CTMA followers (zone sims)", "flat baseline (actual battle)")


def run_seed(seed: int, runs: Path) -> Path:
    """Run (or resume) seed ``seed``'s pipeline into ``runs/s<seed>``; return the run directory."""
    out = runs / f"s{seed}"
    sets = [arg for item in [*BUDGET, f"seed={seed}"] for arg in ("--set", item)]
    plugin, config = HERE / "magent2_battle.py", HERE / "battle.yaml"
    command = [sys.executable, "-m", "ctma.cli", "--plugin", str(plugin), "run", str(config), "--out", str(out)]
    env = {**os.environ, "CTMA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    subprocess.run([*command, "--no-progress", *sets], cwd=ROOT, env=env, check=True)
    return out


def random_team(game: Any, episodes: int, steps: int, seed: int) -> float:
    """Kills per agent of uniformly random actions against the same THEM, the mean over ``episodes`` episodes."""
    from ctma.seeding import derive_seed, numpy_rng
    from ctma.sims.protocol import make_vec_sim

    sim = make_vec_sim(game.model_copy(update={"episode_length": steps}), episodes)
    sim.reset(seed=derive_seed(seed, "random-team"))
    rng, kills = numpy_rng(seed, "random-team", "actions"), np.zeros((episodes, sim.num_agents))
    for _ in range(steps):
        kills += sim.step(rng.integers(0, game.num_actions, (episodes, sim.num_agents))).events.ate
    return float(kills.mean())


def training_curve(metrics: Path) -> list[float]:
    """Kills per agent of each training episode of a run (its ``metrics.csv``)."""
    with metrics.open(newline="") as handle:
        return [float(row["apples_per_agent"]) for row in csv.DictReader(handle)]


def plot_curves(curves: Mapping[str, list[list[float]]], path: Path) -> Path:
    """The training curves (mean over seeds, each seed faint) of the followers and the flat baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 3.5))
    for (name, runs), colour in zip(curves.items(), ("tab:blue", "tab:orange"), strict=False):
        length = min(len(run) for run in runs)  # a curve per seed, cut to the shortest so they average
        values = np.array([run[:length] for run in runs])
        for run in values:
            axes.plot(run, color=colour, alpha=0.25, linewidth=0.8)
        axes.plot(values.mean(axis=0), color=colour, label=name)
    axes.set_xlabel("training episode (update)")
    axes.set_ylabel("kills per agent")
    axes.set_title(f"battle_v4 against the {OPPONENT} THEM: training, 100-step episodes")
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def summary_of(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The statistics across seeds of per-seed ``rows`` ({seed: {ctma, flat, random, ctma_team}}): each team's mean
    with its 95 % bootstrap interval, and the paired CTMA - flat difference with its interval.

    Raises:
        ValueError: when ``rows`` is empty or a row lacks one of ``ctma``, ``flat``, ``random``.
    """
    from ctma.eval.stats import paired_comparison, seed_statistics

    if not rows:
        raise ValueError("rows is empty: give at least one seed's {ctma, flat, random, ctma_team}")
    for seed, row in rows.items():
        missing = [team for team in ("ctma", "flat", "random") if team not in row]
        if missing:
            raise ValueError(f"seed {seed}'s row lacks {missing}: each row needs ctma, flat, random")
    summary: dict[str, Any] = {}
    for team in ("ctma", "flat", "random"):
        stats = seed_statistics([float(rows[s][team]) for s in rows]).mean
        summary[team] = {"mean": stats.value, "ci": [stats.low, stats.high]}
    paired = paired_comparison([float(rows[s]["ctma"]) for s in rows], [float(rows[s]["flat"]) for s in rows])
    summary["ctma_minus_flat"] = {
        "mean": paired.difference.value,
        "ci": [paired.difference.low, paired.difference.high],
    }
    return summary


def seed_row(run: Path, seed: int) -> dict[str, Any]:
    """A finished run's figures: the CTMA team's and the flat baseline's evaluation means, a random team's."""
    from ctma.config import load_config
    from ctma.pipeline import PipelineConfig

    evaluation = json.loads((run / "steps" / "5_evaluate" / "eval.json").read_text())
    ctma_name = next(name for name in evaluation if name.startswith("CTMA team ("))
    config = load_config(PipelineConfig, run / "config.yaml")
    return {
        "ctma": evaluation[ctma_name]["apples_per_agent_mean"],
        "flat": evaluation["temperature baseline"]["apples_per_agent_mean"],
        "random": random_team(config.game, config.evaluation.episodes, config.evaluation.steps, seed),
        "ctma_team": ctma_name,
    }


def summarize(seeds: Sequence[int], runs: Path) -> dict[str, Any]:
    """Every finished seed's figures, the statistics across them, and the training curves."""
    sys.path.insert(0, str(HERE))
    import magent2_battle  # noqa: F401 - registers the game the runs' configs name

    rows: dict[str, dict[str, Any]] = {}
    curves: dict[str, list[list[float]]] = {name: [] for name in CURVES}
    for seed in seeds:
        run = runs / f"s{seed}"
        if not (run / "steps" / "5_evaluate" / "eval.json").exists():
            continue  # not finished: the json holds the seeds that are
        steps = run / "steps"
        curves[CURVES[0]].append(training_curve(steps / "2_followers" / "fighters" / "metrics.csv"))
        curves[CURVES[1]].append(training_curve(steps / "5_evaluate" / "baseline" / "metrics.csv"))
        rows[str(seed)] = seed_row(run, seed)
    return {
        "metric": f"kills per agent of ours (evaluation mean of a seed) against the {OPPONENT} opponent, chosen "
        "because the scripted and random opponents give no kills at this budget",
        "budget": BUDGET,
        "command": "python examples/magent2/results.py --seeds " + " ".join(map(str, seeds)),
        "seeds": rows,
        "summary": summary_of(rows),
        "training_curves": curves,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    parser.add_argument("--runs", type=Path, default=Path("runs/magent2_results"))
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "magent2.json")
    parser.add_argument("--summarize-only", action="store_true", help="summarize the seeds that have finished")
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
