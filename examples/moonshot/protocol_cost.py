"""The compute of PROTOCOL.md, estimated from a small timed run of moonshot.yaml: each pipeline step's seconds per
environment step, measured in the timed run, times the environment steps of the protocol's budget.

Usage::

    ctma run examples/moonshot/moonshot.yaml --out runs/moonshot_timing --no-progress \\
        $(sed 's/^/--set /' examples/moonshot/protocol_timing.txt)
    python examples/moonshot/protocol_cost.py runs/moonshot_timing --out examples/moonshot/protocol_cost.json

An environment step is one step of one game, all ten agents acting (training, trials, rehearsals and evaluation
alike). The comparison script's episodes (learned_vs_handset.py) are costed at the evaluate step's rate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml
from learned_vs_handset import COMPARISON_LEADERS, EVALUATION_SEEDS, HANDSET_PAIRS

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "moonshot.yaml"
TRAINING_SEEDS = (100, 101, 102, 103, 104)
"""PROTOCOL.md's training seeds."""
STEPS = ("followers", "leaders", "strategist", "evaluate")
MEMBERS = 10
"""Members per follower team (one network per agent)."""


def _held_out(train: dict[str, Any]) -> int:
    """How many held-out variants the strategist plays (its default family has five)."""
    held = train.get("held_out", 5)
    if isinstance(held, dict):
        return int(held["draw"])
    return int(held) if isinstance(held, int) else len(held)


def env_steps(config: dict[str, Any]) -> dict[str, int]:
    """Environment steps per pipeline step (and of the comparison script) of a moonshot.yaml-shaped config."""
    sim = int(config.get("scout", {}).get("params", {}).get("sims", {}).get("leader_length", 500))
    train = config["strategist"]["train"]
    evaluation = train["evaluation"]
    pairs = len(train["pairs"])
    played = int(evaluation["episodes"]) * int(evaluation["steps"])
    trials = sum(
        MEMBERS * int(h.get("member_trials", 8)) * 2 * 500 for h in train["handoff_followers"] if h.get("clone_best")
    )
    held_out = _held_out(train)
    variants = train["variants"] if isinstance(train["variants"], int) else len(train["variants"])
    (leader,) = config["leaders"]
    final = config["evaluation"]
    per_team = int(final["episodes"]) * int(final["steps"])
    teams = 1 + len(COMPARISON_LEADERS) + len(HANDSET_PAIRS)
    return {
        "followers": sum(
            int(f["params"]["episodes"]) * int(f["params"].get("steps", 500)) for f in config["followers"]
        ),
        "leaders": (int(leader["train"]["episodes"]) + int(config["leader_eval_episodes"])) * sim,
        "strategist": trials + (variants + held_out) * pairs * played + (1 + held_out) * pairs * played,
        "evaluate": int(config["baseline"]["episodes"]) * int(config["baseline"]["steps"]) + (1 + pairs) * per_team,
        "comparison": trials + teams * EVALUATION_SEEDS * per_team,
    }


def cost(timing_run: Path, config: Path = CONFIG) -> dict[str, Any]:
    """The protocol's estimated seconds per part and in all, from ``timing_run``'s step seconds."""
    timed_config = yaml.safe_load((timing_run / "config.yaml").read_text())
    timed = env_steps(timed_config)
    seconds = {
        s: json.loads((timing_run / "steps" / f"{i}_{s}" / "result.json").read_text())["seconds"]
        for i, s in enumerate(STEPS, start=2)
    }
    rate = {s: seconds[s] / timed[s] for s in STEPS}
    rate["comparison"] = rate["evaluate"]
    full = env_steps(yaml.safe_load(config.read_text()))
    per_seed = {part: full[part] * rate[part] for part in full}
    total = sum(per_seed.values()) * len(TRAINING_SEEDS)
    return {
        "timed": {"env_steps": timed, "seconds": seconds},
        "seconds_per_env_step": rate,
        "protocol": {
            "env_steps_per_seed": full,
            "seconds_per_seed": per_seed,
            "seeds": len(TRAINING_SEEDS),
            "core_hours": total / 3600,
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("timing_run", type=Path, help="a finished run of moonshot.yaml at the timing budget")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    from ctma.io.files import atomic_write_text

    atomic_write_text(args.out, json.dumps(cost(args.timing_run), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
