"""A leader sim as the learners read it: the game config, the goal's zone corner and the crossed region."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from ctma.config import ConfigError, format_validation_error
from ctma.roles.leaders.base import LeaderMap
from ctma.roles.world import SimSpec
from ctma.sims.paths import Cell
from ctma.sims.protocol import SIM_KEY, Zone, as_game_config, default_sim_id, game_config_class
from ctma.sims.zones import ZONE_SIZE


def leader_sim(sim: Any, goal: Cell | None, crossed_region: Zone | None) -> tuple[Any, Cell, Zone]:
    """The game config, goal corner and crossed region of a leader sim.

    Args:
        sim: A :class:`~ctma.roles.world.SimSpec` (its config and goal), a game config, or a game config's
            fields (``sim`` names the game; default the Crossing).
        goal: The goal corner (default: the sim's goal zone, else its goal).
        crossed_region: Where eating counts as crossing (default: the goal's zone).

    Raises:
        ConfigError: For another kind of sim, or no goal.
    """
    if isinstance(sim, SimSpec):
        config = sim.config
        goal = goal if goal is not None else (sim.goal_zone[0] if sim.goal_zone is not None else sim.goal)
    elif isinstance(getattr(sim, "vec_sim_id", None), str) or isinstance(sim, Mapping):
        try:
            config = as_game_config(sim)
        except ValidationError as error:
            fields = dict(sim)
            model = game_config_class(str(fields[SIM_KEY]) if SIM_KEY in fields else default_sim_id())
            raise ConfigError(f"a leader sim: {format_validation_error(error, model)}") from None
        except ValueError as error:  # an unknown `sim` (or none while no game is the default)
            raise ConfigError(f"a leader sim: {error}") from None
    else:
        raise ConfigError(f"a leader sim must be a SimSpec, a game config or a mapping, got {type(sim).__name__}")
    if goal is None:
        raise ConfigError("the leader sim has no goal: pass goal=(x, y) or a SimSpec with a goal")
    leader_map = LeaderMap.from_config(config)
    corner = leader_map.fit_corner(leader_map.check_cell(goal, "goal"), ZONE_SIZE)
    region = crossed_region if crossed_region is not None else (corner, ZONE_SIZE)
    return config, corner, region


__all__ = ["leader_sim"]
