"""Record the actions of the split, handoff, late-call, keepers' and clone teams as their legacy follower classes'
actors chose them, which tests/roles/test_composed_follower.py replays with their composed forms.

Every team is assembled from the shipped teams' networks (``pretrained:moonshot``'s three tensor files and
``pretrained:baseline``'s), led by ``pretrained:moonshot``'s own leader toward its problem's goal, and plays
``EPISODES`` x ``STEPS`` on its game with fixed seeds. ``legacy_followers.npz`` and ``legacy_rows.json`` (the
small-budget evaluation rows of both shipped teams) were written by this script on the commit before the composed
follower, when ``HandoffActor`` and the split team's ``PolicyActor`` were their own implementations (see the git
history of ctma/roles/handoff.py); run today, it writes the composed forms' actions, which must be the same::

    python tests/roles/data/record_legacy_followers.py
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

EPISODES = 2
STEPS = 300
SEED = 11
ROW_EPISODES = 2
HERE = Path(__file__).resolve().parent


def shipped_networks() -> dict[str, Any]:
    """The shipped tensor files as teams of networks: moonshot's ``first``, ``then``, ``after``, the baseline's."""
    from ctma.teams import load_team

    moonshot, baseline = load_team("pretrained:moonshot"), load_team("pretrained:baseline")
    return {
        "first": moonshot.policy,
        "then": moonshot.then_policy,
        "after": moonshot.after_policy,
        "baseline": baseline.policy,
    }


def legacy_actors(nets: dict[str, Any]) -> dict[str, Any]:
    """``name -> factory(seed) -> actor`` of each legacy team."""
    from ctma.learn.rollout import PolicyActor
    from ctma.roles.assembled import with_members
    from ctma.roles.handoff import HandoffActor
    from ctma.roles.split import SplitPart, combine_parts

    parts = [SplitPart(run_dir="first", agents=[0, 1, 2, 3, 4]), SplitPart(run_dir="baseline", agents=[5, 6, 7, 8, 9])]
    split = combine_parts(parts, [nets["first"], nets["baseline"]])
    clones = with_members(nets["baseline"], [2] * 10)
    first, then, after = nets["first"], nets["baseline"], nets["after"]
    return {
        "split": lambda seed: PolicyActor(split, 1.0, seed),
        "clone": lambda seed: PolicyActor(clones, 1.0, seed),
        "handoff": lambda seed: HandoffActor(first, then, 1.0, seed),
        "handoff_sees_zone": lambda seed: HandoffActor(first, then, 0.8, seed, then_sees_zone=True, after=clones),
        "late_call": lambda seed: HandoffActor(first, then, 1.0, seed, follow_from=100),
        "keepers": lambda seed: HandoffActor(
            nets["first"], nets["then"], 1.0, seed, follow_from=150, keepers_until=250, keeper_window=32, after=after
        ),
    }


class Recorder:
    """Wraps an actor and keeps every action it chose (E, N) per step."""

    def __init__(self, actor: Any) -> None:
        self.actor, self.actions = actor, []

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        actions = self.actor(obs)
        self.actions.append(np.asarray(actions).copy())
        return actions

    def reset(self) -> None:
        getattr(self.actor, "reset", lambda: None)()

    def after_step(self, events: Any) -> None:
        getattr(self.actor, "after_step", lambda events: None)(events)


def play(factory: Any) -> np.ndarray:
    """The actions (steps, E, N) of ``factory``'s actor led by pretrained:moonshot's leader, seeded by SEED."""
    from ctma.eval.leader import evaluate_leader
    from ctma.roles.world import Problem
    from ctma.seeding import derive_seed
    from ctma.teams import load_team

    team = load_team("pretrained:moonshot")
    recorders: list[Recorder] = []

    def make(num_envs: int, seed: int) -> Recorder:
        recorders.append(Recorder(factory(seed)))
        return recorders[-1]

    game = team.spec.game.model_copy(update={"episode_length": STEPS})
    evaluate_leader(
        team.make_leader(),
        make,
        game,
        EPISODES,
        STEPS,
        team.spec.evaluation.protocol.crossed_region,
        derive_seed(SEED, "evaluate"),
        problem=Problem.model_validate(team.spec.problem),
    )
    (recorder,) = recorders
    return np.stack(recorder.actions).astype(np.int8)


def rows() -> dict[str, Any]:
    """Both shipped teams' evaluation at ROW_EPISODES episodes (their own seeds): per-episode numbers, means."""
    from ctma.teams import load_team

    found = {}
    for name in ("baseline", "moonshot"):
        result = load_team(f"pretrained:{name}").evaluate(episodes=ROW_EPISODES)
        found[name] = [
            {
                "crossed": list(map(float, case.crossed)),
                "apples_per_agent": list(map(float, case.apples_per_agent)),
                "crossed_mean": case.crossed_mean,
                "apples_per_agent_mean": case.apples_per_agent_mean,
            }
            for case in result.cases
        ]
    return found


def main() -> None:
    nets = shipped_networks()
    recorded = {name: play(factory) for name, factory in legacy_actors(nets).items()}
    np.savez_compressed(HERE / "legacy_followers.npz", **recorded)
    (HERE / "legacy_rows.json").write_text(json.dumps(rows(), indent=1) + "\n")


if __name__ == "__main__":
    main()
