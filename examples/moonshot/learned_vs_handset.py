"""The learned leader against the hand-set ones on finished runs of moonshot.yaml (PROTOCOL.md): per-seed rows and
paired differences with 95% stratified-bootstrap intervals, written to a small json.

Usage::

    for s in 100 101 102 103 104; do
      ctma run examples/moonshot/moonshot.yaml --set seed=$s --out runs/moonshot_learned/s$s
    done
    python examples/moonshot/learned_vs_handset.py runs/moonshot_learned/s10[0-4] --out learned_vs_handset.json

In every run the *learned* team is the strategist's choice (every pair it may choose is led by the learned leader).
Each comparison leader of moonshot_handset.yaml (:data:`COMPARISON_LEADERS`: the paper's T8, ``goal_park`` and the
keepers' calls) leads the same run's follower team (the learned team's followers, the same networks and members);
each hand-set keepers' call also plays with its own hand-set followers (:data:`HANDSET_PAIRS`, built from the same
run's networks and member trials). Every team plays the run's evaluation episodes (its ``evaluation`` section) on
:data:`EVALUATION_SEEDS` roots: the evaluate step's own, whose learned row must reproduce the run's recorded one,
and two more derived from the run's seed, used by nothing else.

The objective is the strategist's: agents crossed counted up to 9.5, then apples per agent
(:func:`objective_key`). A seed's figures are the means over its evaluation seeds; the paired differences
(learned minus comparison) are over training seeds (``ctma.eval.stats.paired_comparison``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ctma.config import ConfigError

HERE = Path(__file__).resolve().parent
HANDSET = HERE / "moonshot_handset.yaml"
"""The hand-set form of the moonshot config: where the comparison leaders and keepers' followers are defined."""
COMPARISON_LEADERS = ("T8", "goal_park", "goal_keepers350", "goal_keepers400")
"""The hand-set leaders the learned one is judged against, each leading the learned team's followers."""
HANDSET_PAIRS = (("goal_keepers350", "keepers_clones350"), ("goal_keepers400", "keepers_clones400"))
"""The hand-set keepers' calls with their own hand-set followers (as moonshot_handset.yaml pairs them)."""
EVALUATION_SEEDS = 3
"""Evaluation roots per training seed: the evaluate step's own, then ``derive_seed(seed, "protocol", k)``."""
CROSSED_AT_LEAST = 9.5
"""The objective's first criterion: agents crossed, counted up to this many."""
LEARNED = "learned"
"""The learned team's row name."""


def objective_key(crossed: float, apples: float) -> tuple[float, float]:
    """The strategist's objective as a sort key: crossed up to :data:`CROSSED_AT_LEAST` first, then apples per
    agent (a team that crosses 9.5 or more is judged on its apples alone)."""
    return (min(crossed, CROSSED_AT_LEAST), apples)


def evaluation_roots(config: Any) -> list[int]:
    """The roots of a run's evaluation episodes: the evaluate step's, then two derived from the run's seed."""
    from ctma.pipeline.steps import evaluation_seed
    from ctma.seeding import derive_seed

    return [evaluation_seed(config), *(derive_seed(config.seed, "protocol", k) for k in range(1, EVALUATION_SEEDS))]


def handset_candidates(lesson: Any, handset: Path = HANDSET) -> tuple[dict[str, Any], dict[str, Any]]:
    """The comparison leaders and the hand-set keepers' followers of ``handset``, built over ``lesson``'s trained
    followers (the run's networks), the keepers' members chosen by the same member trials as the run's own.

    Raises:
        ConfigError: If ``handset`` lacks a comparison leader or keepers' follower.
    """
    from ctma.games.crossing.strategist.training import HandoffCandidate, MasterPolicyTrainConfig, member_trials
    from ctma.roles.strategist import LeaderCandidate

    config = yaml.safe_load(handset.read_text())
    leaders = {spec.get("name", spec["id"]): spec for spec in config["leaders"]}
    handoffs = {spec["name"]: spec for spec in config["strategist"]["train"]["handoff_followers"]}
    wanted = {follower for _, follower in HANDSET_PAIRS}
    missing = sorted(({*COMPARISON_LEADERS} - set(leaders)) | (wanted - set(handoffs)))
    if missing:
        raise ConfigError(f"{handset}: no {missing} among its leaders and handoff followers")
    built = {
        name: LeaderCandidate(name=name, id=leaders[name]["id"], params=leaders[name].get("params", {}))
        for name in COMPARISON_LEADERS
    }
    settings = MasterPolicyTrainConfig(handoff_followers=[handoffs[name] for name in sorted(wanted)])
    trials = member_trials(settings, lesson)
    followers = {
        name: HandoffCandidate.model_validate(handoffs[name]).follower_candidate(lesson.followers, trials.get(name))
        for name in sorted(wanted)
    }
    return built, followers


def run_rows(run: Path, episodes: int | None = None, handset: Path = HANDSET) -> list[dict[str, Any]]:
    """One finished run's rows: every team on every evaluation root (:func:`evaluation_roots`).

    Raises:
        ConfigError: If the run's evaluate step has not finished, or the learned team's row on the evaluate
            step's own episodes differs from the run's recorded one.
    """
    from ctma.config import load_config, load_yaml
    from ctma.eval.leader import evaluate_leader
    from ctma.pipeline import PipelineConfig, RunLayout
    from ctma.pipeline.steps import evaluation_game, load_strategist, load_world, strategist_lesson
    from ctma.roles.strategist import candidate_team

    layout = RunLayout(Path(run))
    if not layout.evaluation.is_file():
        raise ConfigError(f"{run}: its evaluate step has not finished (no {layout.evaluation.name})")
    config = load_config(PipelineConfig, load_yaml(layout.path / "config.yaml"))
    strategist = load_strategist(layout)
    candidates = strategist.config.candidates
    choice = json.loads((layout.step_dir("strategist") / "result.json").read_text())["choice"]
    chosen_leader, chosen_follower = choice["leader"], choice["follower"]
    if chosen_leader != LEARNED:
        raise ConfigError(f"{run}: its strategist chose a pair led by {chosen_leader!r}, not by {LEARNED!r}")
    leaders, followers = handset_candidates(strategist_lesson(config, layout), handset)
    follower = candidates.follower(chosen_follower)
    teams = {LEARNED: (candidates.leader(LEARNED), follower)}
    teams.update({f"{name}+{chosen_follower}": (leader, follower) for name, leader in leaders.items()})
    teams.update({f"{lead}+{own}": (leaders[lead], followers[own]) for lead, own in HANDSET_PAIRS})
    problem = strategist.perceive(load_world(layout))
    game = evaluation_game(config)
    count = episodes or config.evaluation.episodes
    rows = []
    for index, root in enumerate(evaluation_roots(config)):
        for team, pair in teams.items():
            leader, actor = candidate_team(*pair, problem, game, count, root)
            result = evaluate_leader(
                leader, actor, game, count, config.evaluation.steps, config.crossed_region, root, problem=problem
            )
            rows.append(
                {
                    "seed": config.seed,
                    "evaluation_seed": index,
                    "team": team,
                    "crossed_mean": result["crossed_mean"],
                    "apples_per_agent_mean": result["apples_per_agent_mean"],
                    "episodes": count,
                }
            )
    _check_reproduces(run, layout, f"CTMA team ({chosen_leader}+{chosen_follower})", rows[0], count)
    return rows


def _check_reproduces(run: Path, layout: Any, label: str, row: dict[str, Any], episodes: int) -> None:
    """The learned team on the evaluate step's own episodes must be the run's recorded row of its team."""
    recorded = json.loads(layout.evaluation.read_text()).get(label)
    if recorded is None or recorded.get("episodes") != episodes:
        return  # another number of episodes: nothing recorded to compare with
    differs = [k for k in ("crossed_mean", "apples_per_agent_mean") if recorded[k] != row[k]]
    if differs:
        raise ConfigError(f"{run}: the learned team does not reproduce the run's recorded {label!r} ({differs})")


def seed_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (training seed, team): the means over its evaluation seeds, with the objective's key."""
    import numpy as np

    grouped: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for row in rows:
        grouped.setdefault((row["seed"], row["team"]), []).append(row)
    out = []
    for (seed, team), cells in sorted(grouped.items()):
        crossed = float(np.mean([c["crossed_mean"] for c in cells]))
        apples = float(np.mean([c["apples_per_agent_mean"] for c in cells]))
        out.append(
            {
                "seed": seed,
                "team": team,
                "crossed_mean": crossed,
                "apples_per_agent_mean": apples,
                "evaluation_seeds": len(cells),
                "objective": list(objective_key(crossed, apples)),
            }
        )
    return out


def comparisons(per_seed: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The learned team against each other team, paired over training seeds: per seed whether it is at least as
    good on the objective, and the mean difference of crossed and of apples with its 95% stratified-bootstrap
    interval (none with fewer than two seeds); ``best hand-set`` is, per seed, the best of the other teams by
    the objective."""
    from ctma.eval.stats import paired_comparison

    by_team: dict[str, dict[int, dict[str, Any]]] = {}
    for row in per_seed:
        by_team.setdefault(row["team"], {})[row["seed"]] = row
    learned = by_team.pop(LEARNED)
    seeds = sorted(learned)
    best = {s: max((by_team[t][s] for t in by_team), key=lambda r: tuple(r["objective"])) for s in seeds}
    out: dict[str, Any] = {}
    for team, rows in [*sorted(by_team.items()), ("best hand-set", best)]:
        entry: dict[str, Any] = {
            "at_least_as_good": {str(s): tuple(learned[s]["objective"]) >= tuple(rows[s]["objective"]) for s in seeds},
        }
        if team == "best hand-set":
            entry["teams"] = {str(s): rows[s]["team"] for s in seeds}
        for metric in ("crossed_mean", "apples_per_agent_mean"):
            ours, theirs = [learned[s][metric] for s in seeds], [rows[s][metric] for s in seeds]
            difference = sum(a - b for a, b in zip(ours, theirs, strict=True)) / len(seeds)
            interval = None
            if len(seeds) >= 2:
                paired = paired_comparison(ours, theirs)
                interval = [paired.difference.low, paired.difference.high]
            entry[metric] = {"difference": difference, "ci95": interval}
        out[team] = entry
    return out


def compare(runs: Sequence[Path], episodes: int | None = None, handset: Path = HANDSET) -> dict[str, Any]:
    """The comparison of ``runs``: every row, the per-seed rows and the paired comparisons."""
    rows = [row for run in runs for row in run_rows(run, episodes, handset)]
    per_seed = seed_rows(rows)
    return {
        "objective": {"crossed_at_least": CROSSED_AT_LEAST, "then": "apples_per_agent"},
        "rows": rows,
        "per_seed": per_seed,
        "comparisons": comparisons(per_seed),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished pipeline runs of moonshot.yaml")
    parser.add_argument("--out", type=Path, required=True, help="the json written")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per team (default: the runs')")
    parser.add_argument("--handset", type=Path, default=HANDSET, help="the hand-set config of the comparisons")
    args = parser.parse_args(argv)
    try:
        result = compare(args.runs, args.episodes, args.handset)
    except ConfigError as error:
        print(f"learned_vs_handset: {error}", file=sys.stderr)
        return 2
    from ctma.io.files import atomic_write_text

    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
