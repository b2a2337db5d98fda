"""What the ``segment-policy`` leader's training costs: sim episodes and wall time for a stated small budget.

Step 1 as the pipeline runs it (the drone scout over food_d37, the leader sim built from what it saw), then
step 3: the leader learns in that sim with the shipped ``pretrained:moonshot`` followers frozen. The result
goes to ``cost.json`` beside this script; ``--readme`` writes its numbers into README.md's table.

    python examples/learned_leader/cost.py             # train at the stated budget, write cost.json
    python examples/learned_leader/cost.py --readme    # README.md's table from the committed cost.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import time
from pathlib import Path
from typing import Any

import torch

from ctma import registry
from ctma.games.crossing.config import CrossingConfig
from ctma.roles.leaders.segment_policy import SegmentPolicyTrainConfig, train_segment_policy
from ctma.teams import load_team

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "cost.json"
README = HERE / "README.md"
BUDGET = {"episodes": 40, "population": 8, "episodes_per_candidate": 2, "final_episodes": 8}
"""Two generations of 8 candidates x 2 episodes, then 8 episodes of the learned policy: 40 sim episodes."""
FOLLOWERS = "pretrained:moonshot"
SEED = 0


def measure() -> dict[str, Any]:
    """Scout, build the leader sim, train the leader at :data:`BUDGET`; the cost and what it learned."""
    scout = registry.make("scout", "drone")
    world = scout.explore(CrossingConfig(map="food_d37"), seed=SEED)
    sim = next(s for s in scout.build_sims(world) if s.kind == "leader")
    team = load_team(FOLLOWERS)
    settings = SegmentPolicyTrainConfig(**BUDGET)
    cpu = time.process_time()
    result = train_segment_policy(sim, lambda num_envs, seed: team.actor(seed=seed), settings, seed=SEED)
    cpu = time.process_time() - cpu
    return {
        "budget": BUDGET,
        "generations": settings.generations,
        "sim": {
            "name": sim.name,
            "steps": sim.episode_length,
            "agents": sim.config.num_agents,
            "description": sim.description,
        },
        "followers": FOLLOWERS,
        "followers_training": _followers_training(team),
        "episodes": result.episodes,
        "seconds": round(result.seconds, 1),
        "seconds_per_episode": round(result.seconds / result.episodes, 2),
        "cpu_seconds": round(cpu, 1),
        "initial": result.initial,
        "final": result.final,
        "policy": result.params.model_dump(mode="json"),
        "machine": {
            "cpu_cores": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
            "python": platform.python_version(),
            "torch": torch.__version__,
        },
        "seed": SEED,
    }


def _followers_training(team: Any) -> dict[str, Any] | None:
    """The frozen followers' own training budget as their team.json records it (its main networks' run)."""
    provenance = getattr(team.spec, "provenance", None)
    budget = getattr(provenance, "budget", None)
    if budget is None:
        return None
    return {"episodes": budget.episodes, "steps": budget.steps, "checkpoint_episode": provenance.checkpoint_episode}


def readme_table(data: dict[str, Any]) -> str:
    """The README's table of ``data`` (cost.json)."""
    budget = data["budget"]
    rows = [
        (
            "budget",
            f"{data['episodes']} sim episodes: {data['generations']} generations x {budget['population']} "
            f"candidates x {budget['episodes_per_candidate']} episodes + {budget['final_episodes']} final",
        ),
        (
            "sim",
            f"{data['sim']['name']}: {data['sim']['description']}, {data['sim']['agents']} agents, "
            f"{data['sim']['steps']} steps",
        ),
        ("frozen followers", f"`{data['followers']}`" + _trained(data.get("followers_training"))),
        (
            "wall time",
            f"{data['seconds']} s ({data['seconds_per_episode']} s per episode; {data['cpu_seconds']} s of CPU), "
            f"{data['machine']['cpu_cores']} CPU cores, torch threads: {data['machine']['torch_threads']}",
        ),
        (
            "agents crossed in the sim",
            f"{data['initial']['success']:.2f} (first generation) -> {data['final']['success']:.2f} (learned)",
        ),
        ("apples per agent in the sim", f"{data['initial']['food']:.2f} -> {data['final']['food']:.2f}"),
    ]
    lines = ["| | |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)]
    return "\n".join(lines)


def _trained(training: dict[str, Any] | None) -> str:
    if not training:
        return ""
    return (
        f" (its main networks trained for {training['episodes']} episodes of {training['steps']} steps, "
        "as its team.json records)"
    )


def write_readme(data: dict[str, Any]) -> None:
    """Replace README.md's table between its ``cost`` markers."""
    text = README.read_text()
    block = f"<!-- cost: begin -->\n{readme_table(data)}\n<!-- cost: end -->"
    new, count = re.subn(r"<!-- cost: begin -->.*?<!-- cost: end -->", block, text, flags=re.S)
    if count != 1:
        raise SystemExit(f"{README.name} has no '<!-- cost: begin -->' ... '<!-- cost: end -->' block")
    README.write_text(new)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", action="store_true", help="only write README.md's table from cost.json")
    args = parser.parse_args()
    if not args.readme:
        data = measure()
        RESULTS.write_text(json.dumps(data, indent=2) + "\n")
        print(json.dumps({k: data[k] for k in ("episodes", "seconds", "seconds_per_episode", "final")}))
    write_readme(json.loads(RESULTS.read_text()))


if __name__ == "__main__":
    main()
