"""MAgent2's ``battle_v4`` as a ctma game: our team (red) against the game's other team (blue) played by a fixed
opponent, the paper's "US versus THEM", through the public plugin API (:mod:`ctma.sims.pettingzoo`) alone. What
each piece means and why: README.md beside this file.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pettingzoo import ParallelEnv
from pydantic import Field

import ctma.sims.pettingzoo as pz
from ctma.config import StrictModel
from ctma.cultures import Culture, CultureParams, register_culture
from ctma.roles import Scout, register_role
from ctma.roles.world import CellBits, SimSpec, WorldModel, define_problem
from ctma.sims.protocol import SuccessMetric, make_vec_sim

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


class UsVersusThem(ParallelEnv):
    """battle_v4 whose blue team is played by ``opponent`` (``"scripted"``: each closes in on the nearest red
    agent and attacks it once adjacent; ``"random"``; ``"idle"``); the env's agents are the red team's."""

    metadata = {"name": "magent2_battle_us_versus_them"}

    def __init__(self, map_size: int = 16, max_cycles: int = 1000, opponent: str = "scripted", **rewards: float):
        if opponent not in ("scripted", "random", "idle"):
            raise ValueError(f"opponent must be 'scripted', 'random' or 'idle', got {opponent!r}")
        self.raw = battle_v4.parallel_env(map_size=map_size, max_cycles=max_cycles, **rewards)
        self.opponent, self.rewards = opponent, {**default_reward_args, **rewards}
        self.possible_agents = [a for a in self.raw.possible_agents if a.startswith("red_")]
        self.observation_space, self.action_space = self.raw.observation_space, self.raw.action_space
        self.state, self.rng = self.raw.state, np.random.default_rng(0)

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[dict, dict]:
        observations, infos = self.raw.reset(seed=seed)
        self.rng, self.agents = self.rng if seed is None else np.random.default_rng(seed), list(self.possible_agents)
        self.events = {k: np.zeros(len(self.agents), bool) for k in ("ate", "them_hits", "us_hits", "fired")}
        return {a: observations[a] for a in self.agents}, {a: infos[a] for a in self.agents}

    def cells(self, team: int) -> dict[str, tuple[int, int]]:
        """The alive agents of ``team`` (0 red, 1 blue) and their cells (x, y)."""
        grid, handle = self.raw.unwrapped.env, self.raw.unwrapped.handles[team]
        first = 0 if team == 0 else len(self.possible_agents)
        names = [f"{('red', 'blue')[team]}_{i - first}" for i in grid.get_agent_id(handle)]
        return dict(zip(names, map(tuple, grid.get_pos(handle).tolist()), strict=True))

    def their_action(self, at: np.ndarray, targets: np.ndarray) -> int:
        """The opponent's action for a blue agent at cell ``at`` with red agents at ``targets`` (K, 2)."""
        if self.opponent != "scripted" or len(targets) == 0:
            return int(self.rng.integers(21)) if self.opponent == "random" else 6
        dx, dy = targets[np.abs(targets - at).max(axis=1).argmin()] - at
        if max(abs(dx), abs(dy)) == 1:
            return 13 + ATTACKS.index((int(dx), int(dy)))
        return MOVES.index((int(np.sign(dx)), int(np.sign(dy))))

    def step(self, actions: dict[str, int]) -> tuple[dict, ...]:
        targets = np.array(list(self.cells(0).values())).reshape(-1, 2)
        theirs = {a: self.their_action(np.array(at), targets) for a, at in self.cells(1).items()}
        observations, reward, term, trunc, info = self.raw.step({**actions, **theirs})
        fired = np.array([actions.get(a, 0) >= 13 for a in self.possible_agents])
        died = np.array([a in actions and term.get(a, False) for a in self.possible_agents])
        got = np.array([reward.get(a, 0.0) if a in actions else 0.0 for a in self.possible_agents])
        r = self.rewards  # what is left of the reward once the step, attack and death terms are taken out
        gain = got - r["step_reward"] - fired * r["attack_penalty"] - died * r["dead_penalty"]
        hits = gain > r["attack_opponent_reward"] / 2
        self.events = {"ate": gain > KILL_REWARD / 2, "them_hits": hits, "us_hits": 0 * hits, "fired": fired}
        self.agents = [a for a in self.raw.agents if a in self.possible_agents]
        return tuple({a: d[a] for a in actions if a in d} for d in (observations, reward, term, trunc, info))


def positions(env: UsVersusThem, agents: list[str]) -> np.ndarray:
    """Our agents' cells (x, y); (-1, -1) for the dead."""
    cells = env.cells(0)
    return np.array([cells.get(a, (-1, -1)) for a in agents])


def battlefield(env: UsVersusThem) -> tuple[np.ndarray, np.ndarray]:
    """The map [x, y]: walls, and THEM where they stand (the "food" a team is brought to)."""
    state = env.state()
    return state[..., 0] > 0, state[..., 3] > 0


class BattleConfig(pz.PettingZooGameConfig):
    """MAgent2 battle, our team against THEM (``env_kwargs``: ``map_size``, ``opponent``, battle's rewards)."""

    vec_sim_id: ClassVar[str] = SIM_ID
    hooks: ClassVar[pz.PettingZooHooks] = pz.PettingZooHooks(
        positions=positions,
        grid=battlefield,
        events=lambda env, agents, before: env.events,
        event_fields={"them_hits": bool, "us_hits": bool, "fired": bool},  # battle registers no hit on one's own
        success=SuccessMetric("kills", "opponents killed", False, lambda events: events.ate),
    )

    env: str = Field(f"{__name__}:UsVersusThem", description="the env factory (this module's)")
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


class LookoutConfig(StrictModel):
    opponent: Literal["scripted", "random", "idle"] = Field("scripted", description="the THEM its sims play")
    follower_length: int = Field(100, ge=10, description="steps of a follower sim episode")
    leader_length: int = Field(200, ge=10, description="steps of a leader sim episode")


@register_role("scout", "battle-lookout")
class Lookout(Scout):
    """Sees the battlefield from above at the start of a battle (the env's global state: walls and THEM)."""

    Config = LookoutConfig

    def explore(self, game: Any, seed: int | None = None, *, observer: Any = None) -> WorldModel:
        config = game if isinstance(game, BattleConfig) else BattleConfig.model_validate(game)
        walls, them = battlefield(make_vec_sim(config, 1).envs[0])  # battle lays a map out by its size alone
        world = WorldModel.for_game(config, source=self.id, bits=CellBits(food=1, wall=2, river=0))
        world.record(np.argwhere(walls | ~walls), (2 * walls + them).ravel(), 0)
        return world

    def build_sims(self, world_model: WorldModel, problem: Any = None) -> list[SimSpec]:
        """Battles of the perceived size: a zone parked on THEM, a zone moving from our spawn to THEM (followers),
        and the leader's battle."""
        problem = problem or define_problem(world_model)
        (x, y), (gx, gy) = np.mean(world_model.spawn, axis=0).astype(int).tolist(), problem.goal_zone[0]
        f, n = self.config.follower_length, self.config.leader_length
        advance = {"waypoints": [(x, y), ((x + gx) // 2, gy), (gx, gy)], "durations": [f // 4, f // 4, f]}
        zones = [{"kind": "static", "zone": problem.goal_zone}, {"kind": "trajectory", "rule": "exact", **advance}]
        goal, size = {"goal": problem.goal, "goal_zone": problem.goal_zone}, world_model.extent()[0]
        game = {"env_kwargs": {"map_size": size, "opponent": self.config.opponent}}
        sims = [("follower_static", "parked", f, zones[0]), ("follower_trajectory", "advance", f, zones[1])]
        return [
            SimSpec(kind=k, name=m, config=BattleConfig(**game, episode_length=t), episode_length=t, zones=z, **goal)
            for k, m, t, z in [*sims, ("leader", "battle", n, {"kind": "none"})]
        ]
