"""MAgent2's ``battle_v4`` as a ctma game: our team (red) against the game's other team (blue) played by a fixed
opponent, the paper's "US versus THEM", through the public plugin API (:mod:`ctma.sims.pettingzoo`) alone. What
each piece means and why: README.md beside this file.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

import ctma.sims.pettingzoo as pz
from ctma.cultures import Culture, CultureParams, register_culture
from ctma.sims.protocol import SuccessMetric

try:
    from magent2.environments import battle_v4
    from magent2.environments.battle.battle import default_reward_args
except ImportError as error:  # MAgent2 is an extra of ctma's, not a dependency
    raise ImportError('examples/magent2 needs MAgent2: pip install -e ".[magent2]"') from error

SIM_ID = "magent2-battle-vec-v0"
MOVES = [(0, -2), (-1, -1), (0, -1), (1, -1), (-2, 0), (-1, 0), (0, 0), (1, 0), (2, 0), (-1, 1), (0, 1), (1, 1), (0, 2)]
"""Battle's actions 0..12 move by these (x, y) offsets; 13..20 attack the 8 neighbours of ATTACKS."""
ATTACKS = [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)]
KILL_REWARD = 5.0  # battle_v4's reward for a kill (not a factory argument)


def battle(opponent: str = "scripted", **kwargs: Any) -> Any:
    """battle_v4 (``kwargs``: its keyword arguments) whose blue team :func:`their_actions` plays as ``opponent``:
    ``"scripted"`` (each closes in on the nearest red agent and attacks it once adjacent), ``"random"``, ``"idle"``."""
    if opponent not in ("scripted", "random", "idle"):
        raise ValueError(f"opponent must be 'scripted', 'random' or 'idle', got {opponent!r}")
    env = battle_v4.parallel_env(**{"max_cycles": 1000, **kwargs})
    env.opponent, env.rewards = opponent, {**default_reward_args, **kwargs}
    return env


def cells(env: Any, team: int) -> dict[str, tuple[int, int]]:
    """The alive agents of ``team`` (0 red, 1 blue) and their cells (x, y)."""
    grid, handle = env.unwrapped.env, env.unwrapped.handles[team]
    first = 0 if team == 0 else sum(a.startswith("red_") for a in env.possible_agents)
    names = [f"{('red', 'blue')[team]}_{i - first}" for i in grid.get_agent_id(handle)]
    return dict(zip(names, map(tuple, grid.get_pos(handle).tolist()), strict=True))


def their_action(opponent: str, at: np.ndarray, targets: np.ndarray, rng: np.random.Generator) -> int:
    """The opponent's action for a blue agent at cell ``at`` with red agents at ``targets`` (K, 2)."""
    if opponent != "scripted" or len(targets) == 0:
        return int(rng.integers(21)) if opponent == "random" else 6
    dx, dy = targets[np.abs(targets - at).max(axis=1).argmin()] - at
    if max(abs(dx), abs(dy)) == 1:
        return 13 + ATTACKS.index((int(dx), int(dy)))
    return MOVES.index((int(np.sign(dx)), int(np.sign(dy))))


def their_actions(env: Any, others: list[str], rng: np.random.Generator) -> dict[str, int]:
    targets, theirs = np.array(list(cells(env, 0).values())).reshape(-1, 2), cells(env, 1)
    return {a: their_action(env.opponent, np.array(theirs[a]), targets, rng) for a in others}


def battle_events(env: Any, agents: list[str], before: Any, step: pz.PettingZooStepRecord) -> dict[str, np.ndarray]:
    """Kills, hits and attacks: what is left of an agent's reward once the step, attack and death terms are out."""
    fired, r = step.actions >= 13, env.rewards
    gain = step.rewards - r["step_reward"] - fired * r["attack_penalty"] - step.terminated * r["dead_penalty"]
    hits = gain > r["attack_opponent_reward"] / 2
    return {"ate": gain > KILL_REWARD / 2, "them_hits": hits, "us_hits": 0 * hits, "fired": fired}


def positions(env: Any, agents: list[str]) -> np.ndarray:
    """Our agents' cells (x, y); (-1, -1) for the dead."""
    ours = cells(env, 0)
    return np.array([ours.get(a, (-1, -1)) for a in agents])


def battlefield(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """The map [x, y]: walls, and THEM where they stand (the "food" a team is brought to)."""
    state = env.state()
    return state[..., 0] > 0, state[..., 3] > 0


class BattleConfig(pz.PettingZooGameConfig):
    """MAgent2 battle, our team against THEM (``env_kwargs``: ``map_size``, ``opponent``, battle's rewards)."""

    vec_sim_id: ClassVar[str] = SIM_ID
    factory: ClassVar[Any] = battle
    hooks: ClassVar[pz.PettingZooHooks] = pz.PettingZooHooks(
        positions=positions,
        grid=battlefield,
        events=battle_events,
        event_fields={"them_hits": bool, "us_hits": bool, "fired": bool},  # battle registers no hit on one's own
        success=SuccessMetric("kills", "opponents killed", False, lambda events: events.ate),
        opponent=their_actions,
        ours=lambda agents: [a for a in agents if a.startswith("red_")],
    )

    env_kwargs: dict[str, Any] = Field(default_factory=lambda: {"map_size": 16, "opponent": "scripted"})
    episode_length: int = Field(200, ge=1, le=1_000_000)


pz.register_pettingzoo_game(BattleConfig, description="MAgent2 battle_v4, our team against THEM (examples/magent2)")


class BattleFollower(Culture):
    """``target_reward`` per step in the target zone, ``them_hit_reward`` per attack on an opponent."""

    class Config(CultureParams):
        target_reward: float = Field(1.0, description="reward per step in the target zone")
        them_hit_reward: float = Field(0.5, description="reward per attack on an opponent")

    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        return self.config.target_reward * events.in_target_zone + self.config.them_hit_reward * events.them_hits


register_culture("battle_follower", BattleFollower)
