"""Evaluate the moonshot team's runs and the teams it is compared with into docs/results/moonshot.json.

Usage::

    # one pipeline run per seed (examples/moonshot/moonshot_handset.yaml), then the grid's run directories
    python examples/moonshot/moonshot.py --runs runs/moonshot/s0 runs/moonshot/s1 runs/moonshot/s2 --grid runs/grid
    python scripts/gen_docs.py            # regenerate docs/moonshot.md and the trade-off plot from the file

``--grid`` is a ``ctma reproduce --presets baseline_t1.0_300 traj_T8_t1.5 --seeds 3`` output directory (the one
docs/results/reproduce.json was imported from): the T8 followers are evaluated from its checkpoints, the
baseline's figures are read from the committed grid results. Without that directory, ``--grid-rows FILE`` takes
the grid's teams from an earlier results file made with ``--grid`` (its T8 and baseline rows, and the baseline's
rows on the held-out variants): evaluating the same networks on the same episode seeds gives the same figures,
so only the runs are played again. Each run's small results (eval.json, report.md with
its learning curves and team GIF, strategist report) are copied to docs/results/moonshot/s<seed>/. Nothing is
written unless every evaluation finished.

    python examples/moonshot/moonshot.py --runs runs/moonshot/s0 runs/moonshot/s1 runs/moonshot/s2 \
        --grid-rows docs/results/moonshot.json

``--per-seed FILE`` plays nothing: it adds to a results file made by an earlier version of this script its
``per_seed`` rows (``comparisons.per_seed_rows``: ``{team, seed, crossed_mean,
apples_per_agent_mean, env_steps}`` of the moonshot, the baseline and the T8 followers, the moonshot's env-steps
counted from the run configs copied beside it), which every new results file carries::

    python examples/moonshot/moonshot.py --per-seed docs/results/moonshot.json

``--reuse FILE`` goes further, for runs that retrained the same networks (the pipeline is deterministic, so a
run of the same seed and follower configs does) and changed only their candidates: besides the grid's rows it
takes each run's trade-off curves and every candidate's held-out score from FILE, and plays only the candidates
FILE lacks (and the choice, where it was not FILE's). It first checks that the networks are the same: each
run's evaluate-step rows (eval.json) must equal, bit for bit, the rows of the same teams in the eval.json copied
beside FILE (``moonshot/s<seed>/eval.json``), else it refuses, naming the row that differs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
COPIED = ("steps/5_evaluate/eval.json", "steps/5_evaluate/report.md", "steps/5_evaluate/curves.png",
          "steps/5_evaluate/team.gif", "steps/4_strategist/report.json", "steps/4_strategist/strategist.md",
          "config.yaml")
"""Each run's small results, copied beside the page (report.md shows curves.png and team.gif)."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-seed", type=Path, metavar="FILE",
                        help="only add the per_seed rows to the results file FILE (nothing is played)")
    parser.add_argument("--runs", nargs="+", type=Path, help="the moonshot pipeline runs")
    grid_source = parser.add_mutually_exclusive_group()
    grid_source.add_argument("--grid", type=Path, help="the grid's ctma reproduce output directory")
    grid_source.add_argument("--grid-rows", type=Path,
                             help="an earlier results file made with --grid: its grid teams' rows are reused")
    grid_source.add_argument("--reuse", type=Path,
                             help="an earlier results file of the same networks: its grid rows, trade-off curves "
                             "and candidates' held-out scores are reused")
    parser.add_argument("--out", type=Path, default=RESULTS / "moonshot.json")
    parser.add_argument("--episodes", type=int, default=30, help="evaluation episodes per team and seed")
    parser.add_argument("--jobs", type=int, default=1, help="runs evaluated side by side, one process each")
    args = parser.parse_args(argv)
    if args.per_seed is not None:
        if args.runs or args.grid or args.grid_rows or args.reuse:
            parser.error("--per-seed reads its results file alone: give no --runs, --grid, --grid-rows or --reuse")
        return _add_per_seed(parser, args.per_seed)
    if not args.runs:
        parser.error("--runs is required (or --per-seed FILE)")
    if args.grid is None and args.grid_rows is None and args.reuse is None:
        parser.error("one of --grid, --grid-rows or --reuse is required")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")

    import torch

    torch.set_num_threads(1)
    from comparisons import per_seed_rows
    from moonshot_report import baseline_rows, evaluate_trajectory_followers, strategist_summary

    from ctma.config import load_config, load_yaml
    from ctma.experiments.results import ReproduceResults
    from ctma.io.files import atomic_write_text
    from ctma.io.runs import RunDir
    from ctma.pipeline import PipelineConfig
    from ctma.training.run import load_run_config

    for run in args.runs:
        missing = [name for name in COPIED if not (run / name).is_file()]
        if missing:
            parser.error(f"{run} is no finished pipeline run: it lacks {', '.join(missing)}")
    for preset in ("traj_T8_t1.5", "baseline_t1.0_300") if args.grid is not None else ():
        if not (args.grid / preset / "run.json").is_file():
            parser.error(f"--grid {args.grid} lacks the run directory {preset}/ of a ctma reproduce grid")

    configs = [load_config(PipelineConfig, load_yaml(run / "config.yaml")) for run in args.runs]
    recorded = _recorded_grid(parser, args, [config.seed for config in configs])
    if args.reuse is not None:
        for run, config in zip(args.runs, configs, strict=True):
            _check_same_networks(parser, run, args.reuse.parent / "moonshot" / f"s{config.seed}" / "eval.json")
    # Every trained follower team of the runs (the split teams are assembled from them, trained nothing).
    budget = "; ".join(
        f"{f.label} {f.params['episodes']} episodes x {f.params.get('steps') or 500} steps"
        for f in configs[0].followers
    )
    if recorded is None:
        grid = ReproduceResults.load(RESULTS / "reproduce.json")
        baseline_seeds = load_run_config(RunDir.open(args.grid / "baseline_t1.0_300", kind="train")).run_seeds()
        trajectory = evaluate_trajectory_followers(args.grid / "traj_T8_t1.5", episodes=args.episodes)
        baseline = baseline_rows(grid)
    else:
        trajectory = recorded["teams"]["trajectory_followers"]["runs"]
        baseline = recorded["teams"]["baseline"]["runs"]
    held_out_baselines = {row["seed"]: row["variants"] for row in recorded["held_out"]} if recorded else {}
    tasks = [
        (run, args.episodes, None if recorded else args.grid / "baseline_t1.0_300",
         None if recorded else baseline_seeds.index(config.seed), held_out_baselines.get(config.seed),
         args.reuse is not None)
        for run, config in zip(args.runs, configs, strict=True)
    ]
    if args.jobs == 1:
        parts = [_run_results(*task) for task in tasks]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            parts = list(pool.map(_run_results, *zip(*tasks, strict=True)))

    if args.reuse is not None:
        assert recorded is not None
        for part, config in zip(parts, configs, strict=True):
            part["curves"] = _recorded_curves(parser, recorded, config.seed)
    results = {
        "evaluation": {"map": "food_d37", "rules": "paper", "episodes": args.episodes, "steps": 500},
        "teams": {
            "moonshot": {
                "budget": budget,
                "runs": [part["moonshot"] for part in parts],
            },
            "trajectory_followers": {"budget": "3000 episodes x 500 steps", "runs": trajectory},
            "baseline": {"budget": "3000 episodes x 300 steps", "runs": baseline},
        },
        "ceiling": _ceiling(),
        "tradeoff_curves": _merged_curves([part["curves"] for part in parts]),
        "held_out": [
            {
                "seed": config.seed,
                "variants": part["held_out"],
                "strategist": strategist_summary(run),
            }
            for run, config, part in zip(args.runs, configs, parts, strict=True)
        ],
    }
    results["per_seed"] = per_seed_rows(results, {config.seed: load_yaml(run / "config.yaml")
                                                  for run, config in zip(args.runs, configs, strict=True)})
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    for run, config in zip(args.runs, configs, strict=True):
        target = args.out.parent / "moonshot" / f"s{config.seed}"
        for name in COPIED:
            destination = target / Path(name).name
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(run / name, destination)
    print(f"wrote {args.out} and {args.out.parent / 'moonshot'}/")
    return 0


def _add_per_seed(parser: argparse.ArgumentParser, path: Path) -> int:
    """Add the per-seed rows to the results file ``path`` (its moonshot runs' configs copied beside it)."""
    from comparisons import per_seed_rows

    from ctma.config import load_yaml
    from ctma.io.files import atomic_write_text

    if not path.is_file():
        parser.error(f"--per-seed {path} is no file")
    results = json.loads(path.read_text())
    seeds = [run["seed"] for run in results["teams"]["moonshot"]["runs"]]
    copies = {seed: path.parent / "moonshot" / f"s{seed}" / "config.yaml" for seed in seeds}
    missing = [str(copy) for copy in copies.values() if not copy.is_file()]
    if missing:
        parser.error(f"--per-seed needs the runs' configs copied beside {path}; missing: {', '.join(missing)}")
    results["per_seed"] = per_seed_rows(results, {seed: load_yaml(copy) for seed, copy in copies.items()})
    atomic_write_text(path, json.dumps(results, indent=1) + "\n")
    print(f"added {len(results['per_seed'])} per-seed rows to {path}")
    return 0


def _run_results(run: Path, episodes: int, baseline_run: Path | None, baseline_index: int | None,
                 recorded_baseline: list[dict] | None, reuse: bool = False) -> dict:
    """One run's part of the results (a process of its own with ``--jobs``): its team, its trade-off curves
    (none with ``reuse``: they are the recorded ones) and its held-out rows."""
    import torch

    torch.set_num_threads(1)
    from moonshot_report import evaluate_moonshot, held_out_against_baseline
    from tradeoff_curves import tradeoff_sweeps

    return {
        "moonshot": evaluate_moonshot([run], episodes=episodes)[0],
        "curves": None if reuse else tradeoff_sweeps([run], episodes=episodes),
        "held_out": held_out_against_baseline(run, baseline_run, baseline_index, episodes=episodes,
                                              recorded_baseline=recorded_baseline, reuse_candidates=reuse),
    }


def _check_same_networks(parser: argparse.ArgumentParser, run: Path, recorded_eval: Path) -> None:
    """Refuse (naming the row) unless ``run``'s evaluate-step rows equal the recorded rows of the same teams."""
    if not recorded_eval.is_file():
        parser.error(f"--reuse needs the earlier evaluation {recorded_eval} beside its results file")
    now = json.loads((run / "steps" / "5_evaluate" / "eval.json").read_text())
    before = json.loads(recorded_eval.read_text())
    shared = [name for name in now if name in before]
    if not shared:
        parser.error(f"{run}: no team of its evaluation is in {recorded_eval}; nothing shows the networks are the same")
    for name in shared:
        if now[name] != before[name]:
            parser.error(f"{run}: its evaluation of {name!r} differs from {recorded_eval}: not the same networks, "
                         "so nothing can be reused")


def _recorded_curves(parser: argparse.ArgumentParser, recorded: dict, seed: int) -> dict:
    """The trade-off curves of one seed's run from an earlier results file (each point's row of that seed)."""
    curves = json.loads(json.dumps(recorded.get("tradeoff_curves", {})))
    for name, curve in curves.items():
        for point in curve["points"]:
            rows = [row for row in point["runs"] if row.get("seed") == seed]
            if len(rows) != 1:
                parser.error(f"--reuse: the {name} curve's point {point.get('value')} has no row of seed {seed}")
            point["runs"] = rows
    if not curves:
        parser.error("--reuse: the results file has no trade-off curves")
    return curves


def _merged_curves(per_run: list[dict]) -> dict:
    """The runs' trade-off curves as one: each point's rows in the runs' order, named where a run names it."""
    merged = json.loads(json.dumps(per_run[0]))
    for curves in per_run[1:]:
        for name, curve in curves.items():
            for point, other in zip(merged[name]["points"], curve["points"], strict=True):
                point["runs"] += other["runs"]
                point["pair"] = point["pair"] or other["pair"]
    return merged


def _recorded_grid(parser: argparse.ArgumentParser, args: argparse.Namespace, seeds: list[int]) -> dict | None:
    """The results file of ``--grid-rows`` or ``--reuse`` (None with ``--grid``), checked to hold the grid's rows
    of every run's seed at this evaluation's episodes."""
    path, option = (args.grid_rows, "--grid-rows") if args.grid_rows is not None else (args.reuse, "--reuse")
    if path is None:
        return None
    if not path.is_file():
        parser.error(f"{option} {path} is no file")
    recorded = json.loads(path.read_text())
    if recorded.get("evaluation", {}).get("episodes") != args.episodes:
        parser.error(f"{option} {path} was evaluated on {recorded.get('evaluation', {}).get('episodes')} "
                     f"episodes, not --episodes {args.episodes}")
    held = {row["seed"] for row in recorded.get("held_out", [])}
    missing = [seed for seed in seeds if seed not in held]
    if missing:
        parser.error(f"{option} {path} has no held-out baseline rows of seeds {missing}")
    return recorded


def _ceiling() -> dict:
    ceiling = json.loads((RESULTS / "ceiling.json").read_text())
    return {
        "free": ceiling["bounds"]["plans"]["free"]["per_agent"],
        "planners": {
            plan: {k: run[k] for k in ("crossed_mean", "apples_per_agent_mean")}
            for plan, run in ceiling["planners"].items()
        },
    }


if __name__ == "__main__":
    sys.exit(main())
