"""PettingZoo SISL's ``pursuit_v6`` as a ctma game, through the public plugin API only (see README.md here).

The adapter (:mod:`ctma.sims.pettingzoo`) batches, seeds and pads the env and draws the target zone; this file
says where the pursuers are, what the map is and who took part in a catch, and adds a scout that looks through
the pursuers' eyes and a strategist that rehearses in the scout's sims. Run it with
``ctma --plugin examples/pursuit/pursuit.py run examples/pursuit/pursuit.yaml``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from ctma.config import ConfigError, StrictModel
from ctma.eval.leader import evaluate_leader
from ctma.roles import Scout, register_role
from ctma.roles.strategist import FixedStrategist
from ctma.roles.strategist.candidates import CandidateSetConfig
from ctma.roles.trainable import LearnedStrategist, StrategistLesson, StrategistSummary
from ctma.roles.world import CellBits, Problem, SimSpec, WorldModel, define_problem
from ctma.seeding import numpy_rng
from ctma.sims.paths import KnownMap, plan_path
from ctma.sims.pettingzoo import PettingZooGameConfig, PettingZooHooks, register_pettingzoo_game, view_cells
from ctma.sims.protocol import SuccessMetric, make_vec_sim
from ctma.sims.zones import ZoneScheduleConfig

try:
    import pettingzoo.sisl  # noqa: F401 - the game's package: an extra
except ImportError as error:
    raise ImportError(f'pursuit needs PettingZoo\'s SISL games ({error}): pip install -e ".[sisl]"') from None

# How the scout records a seen cell: an obstacle or the map's edge, an evader (the "food" of this game).
WALL_BIT, EVADER_BIT = 1, 2


def _game(env: Any) -> Any:  # the Pursuit state under PettingZoo's wrappers
    return env.unwrapped.env


def pursuer_cells(env: Any, agents: Sequence[str]) -> np.ndarray:
    """Each pursuer's map cell ``(x, y)``."""
    layer = _game(env).pursuer_layer
    return np.array([layer.get_position(int(a.rsplit("_", 1)[1])) for a in agents], dtype=np.int64)


def evader_cells(env: Any) -> np.ndarray:
    """The cells of the evaders still in play, ``(K, 2)``."""
    layer = _game(env).evader_layer
    return np.array([layer.get_position(k) for k in range(layer.n_agents())], dtype=np.int64).reshape(-1, 2)


def pursuit_map(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """Walls (the centre obstacle) and food (the evaders' cells after the reset), ``[x, y]``."""
    walls = _game(env).map_matrix == -1
    food = np.zeros_like(walls)
    food[tuple(evader_cells(env).T)] = True
    return walls, food


def catches(env: Any, agents: Sequence[str], before: tuple[np.ndarray, np.ndarray]) -> dict[str, np.ndarray]:
    """``ate``: the pursuer helped catch an evader at this step (beside it; on its cell where ``surround`` is
    off), as the env rewards it; ``caught``: evaders the team caught at this step."""
    gone_before, cells_before = before
    gone = cells_before[_game(env).evaders_gone[~gone_before]]  # the caught ones, where the game caught them
    distance = np.abs(pursuer_cells(env, agents)[:, None, :] - gone[None, :, :]).sum(axis=-1)  # (N, caught)
    took_part = (distance == (1 if _game(env).surround else 0)).any(axis=1)
    return {"ate": took_part, "caught": np.full(len(agents), len(gone), dtype=np.int64)}


class PursuitConfig(PettingZooGameConfig):
    """``pursuit_v6`` (its keyword arguments in ``env_kwargs``), one team of pursuers."""

    vec_sim_id: ClassVar[str] = "pursuit-vec-v0"
    hooks: ClassVar[PettingZooHooks] = PettingZooHooks(
        positions=pursuer_cells,
        grid=pursuit_map,
        snapshot=lambda env: (_game(env).evaders_gone.copy(), evader_cells(env)),  # before a step
        events=catches,
        event_fields={"caught": np.int64},
        success=SuccessMetric("catches", "catches taken part in", False, lambda events: events.ate),
    )
    env: str = "pettingzoo.sisl.pursuit_v6:parallel_env"


register_pettingzoo_game(PursuitConfig, description="PettingZoo SISL pursuit_v6 (examples/pursuit)")


class LookoutConfig(StrictModel):
    """How long the pursuers look around and the sims built from what they saw."""

    steps: int = Field(30, ge=0, description="steps every pursuer moves at random, recording its 7x7 view")
    follower_length: int = Field(100, ge=10, description="steps of a follower sim's episode")
    leader_length: int = Field(200, ge=10, description="steps of the leader sim's episode")
    step_cells: int = Field(3, ge=1, description="follower trajectory: cells between waypoints")
    rules: dict[str, Any] = Field(default_factory=dict, description="pursuit_v6 keyword arguments of the sims")


@register_role("scout", "lookout")
class LookoutScout(Scout):
    """All pursuers wander at random for ``steps`` steps; every cell of every view is recorded: obstacle (or the
    map's edge) as wall, an evader as food. The goal is then where the team saw the most evaders."""

    Config = LookoutConfig

    def explore(self, game: Any, seed: int | None = None, *, observer: Any = None) -> WorldModel:
        """Look around ``game`` (a :class:`PursuitConfig`) for ``steps`` steps."""
        if not isinstance(game, PursuitConfig):
            raise ConfigError(f"the lookout scout explores a PursuitConfig, got {type(game).__name__}")
        sim, rng = make_vec_sim(game, 1), numpy_rng(seed or 0, "lookout")
        obs = sim.reset(seed=seed or 0)
        world = WorldModel.for_game(game, self.id, bits=CellBits(food=EVADER_BIT, wall=WALL_BIT, river=0))
        for frame in range(self.config.steps + 1):
            for agent, position in enumerate(sim.positions[0]):
                cells = view_cells(position, game.view_width, game.view_depth).reshape(-1, 2)
                bits = np.where(obs[0, agent, 0] > 0, WALL_BIT, 0) | np.where(obs[0, agent, 2] > 0, EVADER_BIT, 0)
                seen = (cells >= 0).all(axis=1) & (cells < (game.grid.width, game.grid.height)).all(axis=1)
                world.record(cells[seen], bits.reshape(-1)[seen], frame)
                world.visit(*(int(v) for v in position))
                if observer is not None:
                    observer((frame, agent, tuple(int(v) for v in position)))
            if frame < self.config.steps:
                obs = sim.step(rng.integers(0, game.num_actions, (1, game.num_agents))).observations
        return world

    def build_sims(self, world_model: WorldModel, problem: Problem | None = None) -> list[SimSpec]:
        """The game itself (with ``rules``) three times: a zone on the goal, a zone moving from the team's centre
        to the goal (the follower sims), the leader's zone (the leader sim)."""
        problem = problem or define_problem(world_model)
        if problem.goal_zone is None or problem.goal is None:
            raise ConfigError("the lookout saw no evader: there is no goal to build sims for")
        (w, h), size = world_model.extent(), problem.goal_zone[1]
        centre = np.mean(world_model.spawn, axis=0).astype(int) - 2
        start = (int(np.clip(centre[0], 0, w - size[0])), int(np.clip(centre[1], 0, h - size[1])))
        path = plan_path(start, problem.goal, KnownMap.open_field(w, h), size)
        waypoints = list(dict.fromkeys([*path[:: self.config.step_cells], problem.goal]))
        f_len, l_len = self.config.follower_length, self.config.leader_length
        durations = [max(1, f_len // (2 * len(waypoints)))] * (len(waypoints) - 1) + [f_len]
        moving = {"kind": "trajectory", "waypoints": waypoints, "durations": durations, "size": size, "rule": "exact"}
        kinds = [
            ("follower_static", "goal_static", f_len, {"kind": "static", "zone": problem.goal_zone}),
            ("follower_trajectory", "to_goal", f_len, moving),
            ("leader", "leader", l_len, {"kind": "none"}),
        ]
        game, goal = PursuitConfig(env_kwargs=self.config.rules), {"goal": problem.goal, "goal_zone": problem.goal_zone}

        def spec(kind: str, name: str, n: int, zones: dict[str, Any]) -> SimSpec:
            config, schedule = game.model_copy(update={"episode_length": n}), ZoneScheduleConfig(**zones)
            return SimSpec(kind=kind, name=name, config=config, zones=schedule, episode_length=n, **goal)

        return [spec(*row) for row in kinds]


class RehearsalTrainConfig(StrictModel):
    """How many episodes of the scout's leader sim each pair plays."""

    episodes: int = Field(4, ge=1, description="episodes per (leader, follower) pair")


@register_role("strategist", "sim-pick")
class SimPickStrategist(FixedStrategist):
    """Plays every (leader, follower) pair in the scout's leader sim and keeps the one whose pursuers take part in
    the most catches (trainable: step 4 hands it the trained candidates)."""

    TrainConfig = RehearsalTrainConfig

    def learn(self, lesson: StrategistLesson, settings: RehearsalTrainConfig) -> LearnedStrategist:
        """Score each pair on the leader sim (catches taken part in per pursuer) and fix the best."""
        candidates = CandidateSetConfig(leaders=list(lesson.leaders), followers=list(lesson.followers))
        trial = type(self)(self.config.model_copy(update={"candidates": candidates}))
        sim = next(s for s in lesson.sims if s.kind == "leader")
        problem, scores = define_problem(lesson.world_model), {}
        for pair in trial.pairs():
            leader, actor = trial.team(pair, problem, sim.config, settings.episodes, lesson.seed)
            result = evaluate_leader(
                leader, actor, sim.config, settings.episodes, sim.episode_length, None, lesson.seed, problem=problem
            )
            scores[f"{pair.leader_id}+{pair.follower_id}"] = float(result["apples_per_agent_mean"])
        best = max(scores, key=scores.__getitem__)
        learned = type(self)(trial.config.model_copy(update={"fixed_pair": tuple(best.split("+", 1))}))
        rows = "\n".join(f"| {name} | {score:.3f} |" for name, score in scores.items())
        return LearnedStrategist(
            strategist=learned,
            summary=StrategistSummary(best_fixed=best),
            report_json=json.dumps({"scores": scores, "best": best}, indent=2),
            report_markdown=f"# sim-pick\n\n| pair | catches per pursuer |\n|---|---:|\n{rows}\n\nBest: `{best}`.",
        )
