"""Extending ctma: a new game, a new culture and a new role, then the CTMA pipeline on that game.

The game is the Crossing with a wall between the spawn and the rich pile: the wall spans the map from north to
south at x = 36 except a three-row opening near the south edge (``examples/maps/walled_crossing.txt``). A team
led straight at the rich pile walks into the wall; it has to detour through the opening.

This file adds, each in a few lines:

1. **A sim**: the map, checked to have its doorway, registered as ``"my-walled-crossing-v0"`` (a PettingZoo
   ``ParallelEnv``; ``ctma.make("my-walled-crossing-v0")`` builds it).
2. **A culture**: ``"pacifist_explorer"``, -1 per laser shot plus a small bonus the first time in an episode
   that an agent stands on a cell (and, optionally, the follower culture's reward for standing in the zone).
3. **A role**: the leader ``"doorway"``, a :class:`~ctma.roles.leaders.TrajectoryLeader` whose path stops in
   front of the wall's opening long enough for the team to bunch up, then goes through it to the goal.
4. **The pipeline**: ``examples/walled_crossing.yaml`` selects all three by id, next to built-in roles.

Run it from the repository root (``--tiny``: every step at a smoke-test budget, about a minute)::

    python examples/extend_custom_game.py --tiny
    python examples/extend_custom_game.py --out runs/walled_crossing      # the full budget of the YAML

The ids the YAML names are registered by importing this file, so the command line needs it as a plugin::

    ctma --plugin examples/extend_custom_game.py run examples/walled_crossing.yaml
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydantic import Field

import ctma
from ctma import registry
from ctma.config import ConfigError, load_config
from ctma.cultures import Culture, CultureParams, register_culture
from ctma.games.crossing import parallel_env
from ctma.games.crossing.types import CrossingEvents
from ctma.pipeline import PipelineConfig
from ctma.roles import register_role
from ctma.roles.leaders import TrajectoryLeader, TrajectoryLeaderConfig, plan_route, waypoints_every
from ctma.sims.grid import GridMap, load_map
from ctma.sims.zones import WaypointTrajectory

HERE = Path(__file__).resolve().parent
MAP_PATH = HERE / "maps" / "walled_crossing.txt"
CONFIG_PATH = HERE / "walled_crossing.yaml"
SIM_ID = "my-walled-crossing-v0"

Doorway = tuple[int, int, int]
"""``(x, first_row, last_row)``: the wall column and the rows of its opening."""


# ------------------------------------------------------------------------------------------ 1. the game


def find_doorway(walls: np.ndarray, min_cover: float = 0.75) -> Doorway | None:
    """The opening of the westernmost wall column that spans most of the map.

    Args:
        walls: Bool ``[x, y]`` wall cells (a ``GridMap.walls`` or a ``LeaderMap.walls``).
        min_cover: The fraction of its rows a column must wall off to count as a wall across the map.

    Returns:
        ``(x, first_row, last_row)`` of the longest run of free rows in that column, or ``None`` when no
        column is a wall with an opening.
    """
    height = walls.shape[1]
    for x, column in enumerate(walls):
        if column.sum() >= min_cover * height and not column.all():
            free = np.flatnonzero(~column)
            runs = np.split(free, np.flatnonzero(np.diff(free) != 1) + 1)
            opening = max(runs, key=len)
            return x, int(opening[0]), int(opening[-1])
    return None


def load_walled_map(path: Path = MAP_PATH) -> GridMap:
    """The walled Crossing's map, checked to be what this example is about.

    Raises:
        ConfigError: If the map has no wall with an opening, or the wall does not stand between the spawn row
            and every apple east of it.
    """
    grid = load_map(str(path))
    door = find_doorway(grid.walls)
    if door is None:
        raise ConfigError(f"map {str(path)!r} has no wall across it with an opening")
    if grid.walls[: door[0], 0].any() or not grid.apples[door[0] + 1 :].any():
        raise ConfigError(f"map {str(path)!r}: the wall at x={door[0]} must stand between the spawn and food")
    return grid


# The sim: a game id plus default keyword arguments, like the built-in "crossing-v0". Passing the map text
# (not its path) keeps the registered game independent of the working directory.
registry.register(
    "sim",
    SIM_ID,
    parallel_env,
    description="the Crossing with a wall and one opening between the spawn and the rich pile",
    map=load_walled_map().to_text(),
)


# ---------------------------------------------------------------------------------------- 2. the culture


class PacifistExplorer(Culture):
    """Pacifist, plus a bonus for each cell an agent stands on for the first time in an episode.

    Unlike the built-in cultures this one has state: the cells each agent has visited. The training rollout
    calls :meth:`reset` when it resets the envs for new episodes, and the visits are forgotten there. Its
    memory is thus empty at every episode boundary, where checkpoints are taken, so a resumed run stays exact.

    Its parameters are the fields of :class:`PacifistExplorer.Config`.
    """

    name = "pacifist_explorer"

    class Config(CultureParams):
        laser_penalty: float = Field(-1.0, description="reward per laser shot (the pacifist's -1)")
        visit_bonus: float = Field(0.1, description="reward for standing on a cell not visited in the episode")
        target_reward: float = Field(0.0, description="reward per step in the target zone (the follower's 5)")

    config: Config

    def __init__(self, config: Config | dict[str, float] | None = None, **params: float) -> None:
        super().__init__(config, **params)
        self._visited: np.ndarray | None = None  # bool (E, N, width, height), grown as agents range further

    def reset(self) -> None:
        """Forget every visit: new episodes start (the training rollout calls this after its env reset)."""
        self._visited = None

    def reward(self, events: CrossingEvents, env_rewards: np.ndarray) -> np.ndarray:
        num_agents = env_rewards.shape[-1]
        first = self._first_visits(np.asarray(events.position).reshape(-1, num_agents, 2))
        return (
            self.config.laser_penalty * events.fired
            + self.config.target_reward * events.in_target_zone
            + self.config.visit_bonus * first.reshape(env_rewards.shape)
        )

    def _first_visits(self, position: np.ndarray) -> np.ndarray:
        """Bool (E, N): the agent stands on a cell it had not visited this episode (and marks it visited)."""
        envs, agents, _ = position.shape
        x, y = position[..., 0], position[..., 1]
        e, n = np.nonzero(x >= 0)  # (-1, -1) while tagged out: no cell
        size = (int(x.max(initial=0)) + 1, int(y.max(initial=0)) + 1)
        if self._visited is None or self._visited.shape[:2] != (envs, agents):
            self._visited = np.zeros((envs, agents, *size), dtype=bool)
        elif size[0] > self._visited.shape[2] or size[1] > self._visited.shape[3]:
            grown = np.zeros((envs, agents, max(size[0], self._visited.shape[2]),
                              max(size[1], self._visited.shape[3])), dtype=bool)
            grown[:, :, : self._visited.shape[2], : self._visited.shape[3]] = self._visited
            self._visited = grown
        first = np.zeros((envs, agents), dtype=bool)
        first[e, n] = ~self._visited[e, n, x[e, n], y[e, n]]
        self._visited[e, n, x[e, n], y[e, n]] = True
        return first


register_culture("pacifist_explorer", PacifistExplorer)


# ------------------------------------------------------------------------------------------- 3. the role


class DoorwayLeaderConfig(TrajectoryLeaderConfig):
    """A goal-directed trajectory that waits in front of a wall's opening."""

    door_dwell: int = Field(150, ge=1, description="steps the zone waits in front of the opening")
    approach: int = Field(4, ge=1, le=20, description="cells before and after the opening to stop at")


@register_role("leader", "doorway")
class DoorwayLeader(TrajectoryLeader):
    """Leads through the opening of a wall: waits in front of it for the team, then goes through to the goal.

    Followers string out along a path; a narrow opening then lets through the few at the front, and the zone
    leaves the rest behind the wall. This leader finds the opening on the map it knows (:func:`find_doorway`),
    stops ``approach`` cells in front of it for ``door_dwell`` steps, then passes through it and goes on to
    the goal like ``goal-straight``. On a map without such a wall it is ``goal-straight``.
    """

    Config = DoorwayLeaderConfig

    def begin_episodes(self) -> None:
        """Plan the stop in front of the opening, then the way through it to the goal."""
        cfg = self.config
        assert self.leader_map is not None
        door = find_doorway(self.leader_map.walls)
        if cfg.preset is not None or cfg.waypoints is not None or door is None:
            super().begin_episodes()
            return
        start = (self.leader_map.fit_corner(cfg.start, cfg.size) if cfg.start
                 else self.leader_map.spawn_corner(cfg.size))
        goal = self.goal_corner()
        wall_x, first_row, last_row = door
        if not min(start[0], goal[0]) < wall_x < max(start[0], goal[0]):
            super().begin_episodes()  # the wall does not stand between the spawn and the goal
            return
        side = 1 if goal[0] > start[0] else -1
        w, h = cfg.size
        row = (first_row + last_row) // 2 - h // 2  # the corner that centres the zone on the opening
        before = self.leader_map.fit_corner((wall_x - side * cfg.approach - w // 2, row), cfg.size)
        after = self.leader_map.fit_corner((wall_x + side * cfg.approach - w // 2, row), cfg.size)
        route = plan_route(start, goal, self.leader_map, cfg.size, via=[before, after])
        points = waypoints_every(route.path, cfg.step_cells, route.bends)
        durations = [cfg.dwell] * (len(points) - 1) + [cfg.final_dwell]
        wait = int(np.argmin([abs(px - before[0]) + abs(py - before[1]) for px, py in points]))
        if wait < len(points) - 1:
            durations[wait] = cfg.door_dwell
        self.trajectory = WaypointTrajectory(
            points, durations, size=cfg.size, name=cfg.name or "doorway", length=cfg.length, rule=cfg.rule
        )


# ----------------------------------------------------------------------------------------- 4. the pipeline

TINY_OVERRIDES: list[str] = [
    "followers.0.params.episodes=2",
    "followers.0.params.steps=20",
    "followers.0.params.checkpoint_every=1",
    "scout.params.sims.leader_length=100",
    "leaders.3.train={generations: 1, population: 2, episodes_per_candidate: 1, final_episodes: 1,"
    " steps: 50}",
    "leader_eval_episodes=1",
    "strategist.train.variants=[barrier_east]",
    "strategist.train.held_out=[food_d37]",
    "strategist.train.evaluation={episodes: 1, steps: 50}",
    "strategist.train.policy={iterations: 50}",
    "baseline={episodes: 2, steps: 20, t0: 1.0}",
    "evaluation={episodes: 2, steps: 100, gif: true, gif_every: 50}",
]
"""``--tiny``: every step at a smoke-test budget (the same ``key=value`` form as ``ctma run --set``)."""


def load_pipeline_config(path: Path = CONFIG_PATH, overrides: Sequence[str] = ()) -> PipelineConfig:
    """The pipeline config of a YAML file, with ``key=value`` overrides.

    ``load_config`` reads a relative ``game.map`` path relative to the YAML file and keeps the map's text, so
    the run directory's ``config.yaml`` holds the whole game whatever the working directory.

    Raises:
        ConfigError: For an invalid config.
    """
    return load_config(PipelineConfig, path, overrides)


def describe_game() -> str:
    """One line about the registered sim, built through the registry like any other."""
    env = ctma.make(SIM_ID)
    grid = env.config.grid
    door = find_doorway(grid.walls)
    assert door is not None
    return (f"{SIM_ID}: {grid.width}x{grid.height}, {len(env.possible_agents)} agents, "
            f"a wall at x={door[0]} open in rows {door[1]}..{door[2]}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the pipeline of ``examples/walled_crossing.yaml``; return 0 on success, 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny", action="store_true", help="every step at a smoke-test budget")
    parser.add_argument("--out", help="the run directory (default: runs/<name>, or runs/<name>_tiny)")
    parser.add_argument("--config", default=str(CONFIG_PATH), help="the pipeline YAML")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--stop-after", choices=["scout", "followers", "leaders", "strategist", "evaluate"])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest for these nets)")
    args = parser.parse_args(argv)

    import torch

    from ctma.commands.run import run_pipeline

    torch.set_num_threads(args.threads)
    try:
        overrides = (TINY_OVERRIDES if args.tiny else []) + args.overrides
        config = load_pipeline_config(Path(args.config), overrides)
        out = Path(args.out) if args.out else Path("runs") / (config.name + ("_tiny" if args.tiny else ""))
        print(describe_game())
        run_pipeline(config, out, args.stop_after)
    except (ConfigError, ValueError, KeyError, FileNotFoundError) as error:
        print(f"extend_custom_game: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
