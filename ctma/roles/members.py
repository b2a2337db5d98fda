"""A trained team's best member for one phase of a handoff team, chosen by clone trials in the sim the team
trained in.

A follower team trains one network per agent (``share_parameters: false``, the paper's), and its agents learn
different trades from their spawns: in the hand-set moonshot's eaters one network harvests the rich pile all
episode while another never leaves home, and some harvester networks follow the zone across in every episode
while others lose it. A handoff team (:mod:`ctma.roles.handoff`) can give a phase to the member that does it
best: every agent follows with the clone of the best follower (``first``'s ``members``), and once across harvests
with the clone of the best harvester (``after_handoff``). Which member is best is measured, never assumed:

* :func:`follow_scores` — each member's clone team (every agent acting with that member's network) plays the
  ``first`` team's own training game and zone schedule (the scouts' harvest sim in a pipeline); its score is
  the mean number of agents that ate in the crossed region (the crossed metric).
* :func:`clone_scores` — the same trial for any metric (``crossed`` or ``apples_per_agent``), e.g. which of
  the eaters' members makes a whole team of eaters harvest most (a clone team of its own,
  :class:`~ctma.roles.strategist.training.CloneCandidate`).
* :func:`harvest_scores` — the handoff team (following with ``first``, agents that have not crossed acting with
  ``then``) whose agents, once handed off, act with member k's clones; the same game; its score is the apples
  per agent.

Every member plays the same episode seeds (common random numbers), and the trials use seeds of their own
(a pipeline derives them from its strategist's seed), never the evaluation's. :func:`best_member` takes the
highest score, the lowest index on ties.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.rollout import PolicyActor
from ctma.roles.assembled import TrainedRun, trained_policy, with_members
from ctma.roles.handoff import HandoffActor
from ctma.sims.protocol import Zone


@dataclass(frozen=True)
class TrialGame:
    """Where a member trial plays: a game config, the zone schedule moving the zone, the crossed region and the
    steps per episode (a trained team's own: :func:`training_game`)."""

    env: Any
    schedule: Any
    crossed_region: Zone
    steps: int


def training_game(run: TrainedRun) -> TrialGame:
    """The game a trained team learned in: its env config, its zone schedule, its crossed region and steps.

    Raises:
        ConfigError: If the run is no training run directory, or it trained on several zone schedules.
    """
    from ctma.config import ConfigError
    from ctma.io.runs import RunDir
    from ctma.sims.zones import make_schedule
    from ctma.training.run import load_run_config

    config = load_run_config(RunDir.open(run.run_dir))
    zones = config.zones if isinstance(config.zones, list) else [config.zones]
    if len(zones) != 1:
        raise ConfigError(f"{run.run_dir} trained on {len(zones)} zone schedules; a trial plays one")
    return TrialGame(config.env, make_schedule(zones[0]), config.crossed_region, int(config.steps))


def play_trial(game: TrialGame, actor: Any, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Episodes of ``actor`` in ``game``, side by side: per episode, agents crossed and apples per agent."""
    from ctma.eval.episodes import play_episodes, schedule_zones
    from ctma.eval.leader import with_episode_length
    from ctma.eval.metrics import EpisodeMetrics
    from ctma.sims.protocol import make_vec_sim

    sim = make_vec_sim(with_episode_length(game.env, game.steps), episodes)
    metrics = EpisodeMetrics(episodes, sim.num_agents, game.crossed_region)
    play_episodes(sim, actor, game.steps, zones=schedule_zones(game.schedule, episodes), seed=seed,
                  on_step=lambda step: metrics.update(step.result.rewards, step.result.events))
    return {"crossed": metrics.crossed().astype(np.float64), "apples": metrics.apples_per_agent()}


def clones(policy: BatchedTeamPolicy, member: int) -> BatchedTeamPolicy:
    """A team of ``policy``'s size whose every agent acts with member ``member``'s network."""
    return with_members(policy, [member] * policy.num_members)


CloneMetric = Literal["crossed", "apples_per_agent"]
"""What a clone trial scores: agents that ate in the crossed region, or apples per agent (episode means)."""

_TRIAL_KEYS: dict[str, str] = {"crossed": "crossed", "apples_per_agent": "apples"}


def clone_scores_of(policy: BatchedTeamPolicy, game: TrialGame, metric: CloneMetric = "crossed", episodes: int = 8,
                    seed: int = 0, temperature: float = 1.0) -> list[float]:
    """Per member of ``policy``: the mean ``metric`` of its clone team in ``game`` (every member on the same
    episode seeds).

    Raises:
        ValueError: If ``metric`` is no clone metric (naming the known ones).
    """
    from ctma.seeding import derive_seed

    if metric not in _TRIAL_KEYS:
        raise ValueError(f"unknown clone metric {metric!r}; known: {', '.join(_TRIAL_KEYS)}")
    scores = []
    for member in range(policy.num_members):
        actor = PolicyActor(clones(policy, member), temperature, derive_seed(seed, "actor"))
        played = play_trial(game, actor, episodes, derive_seed(seed, "episodes"))
        scores.append(float(played[_TRIAL_KEYS[metric]].mean()))
    return scores


def follow_scores_of(policy: BatchedTeamPolicy, game: TrialGame, episodes: int = 8, seed: int = 0,
                     temperature: float = 1.0) -> list[float]:
    """Per member of ``policy``: the mean agents crossed by its clone team in ``game``."""
    return clone_scores_of(policy, game, "crossed", episodes, seed, temperature)


def harvest_scores_of(following: BatchedTeamPolicy, home: BatchedTeamPolicy, eating: BatchedTeamPolicy,
                      game: TrialGame, episodes: int = 8, seed: int = 0, temperature: float = 1.0) -> list[float]:
    """Per member of ``eating``: the apples per agent in ``game`` of the handoff team that follows with
    ``following``, acts with ``home`` before it has eaten in the zone, and with that member's clones after."""
    from ctma.seeding import derive_seed

    scores = []
    for member in range(eating.num_members):
        actor = HandoffActor(following, home, temperature, derive_seed(seed, "actor"), after=clones(eating, member))
        scores.append(float(play_trial(game, actor, episodes, derive_seed(seed, "episodes"))["apples"].mean()))
    return scores


def clone_scores(run: TrainedRun, metric: CloneMetric = "crossed", episodes: int = 8, seed: int = 0,
                 temperature: float = 1.0) -> list[float]:
    """Per member of ``run``: the mean ``metric`` of its clone team in ``run``'s own training game (every member
    of the team, whatever ``run.members`` chooses)."""
    policy = trained_policy(run.model_copy(update={"members": None}))
    return clone_scores_of(policy, training_game(run), metric, episodes, seed, temperature)


def follow_scores(first: TrainedRun, episodes: int = 8, seed: int = 0, temperature: float = 1.0) -> list[float]:
    """Per member of ``first``: the mean agents crossed by its clone team in ``first``'s training game."""
    return clone_scores(first, "crossed", episodes, seed, temperature)


def harvest_scores(first: TrainedRun, then: TrainedRun, episodes: int = 8, seed: int = 0,
                   temperature: float = 1.0) -> list[float]:
    """Per member of ``then``: the apples per agent of the handoff team (``first`` as given, ``then`` for the
    agents not handed off) whose agents act with that member's clones once handed off, in ``first``'s training
    game."""
    eating = trained_policy(then.model_copy(update={"members": None}))  # every member, each as itself
    home = eating if then.members is None else with_members(eating, then.members, what=then.run_dir)
    return harvest_scores_of(trained_policy(first), home, eating, training_game(first), episodes, seed, temperature)


def best_member(scores: Sequence[float]) -> int:
    """The member with the highest score (the lowest index on ties).

    Raises:
        ValueError: If there are no scores.
    """
    if not scores:
        raise ValueError("best_member needs at least one score")
    return int(np.argmax(np.asarray(scores, dtype=np.float64)))


__all__ = [
    "CloneMetric",
    "TrialGame",
    "best_member",
    "clone_scores",
    "clone_scores_of",
    "clones",
    "follow_scores",
    "follow_scores_of",
    "harvest_scores",
    "harvest_scores_of",
    "play_trial",
    "training_game",
]
