"""Built-in scouts: a drone that flies a lawn-mower sweep, and a crawler that walks the game's own agents.

Both perceive the actual game only through a sensor and record it into a
:class:`~ctma.roles.world.WorldModel`. One room per concern:

* :mod:`~ctma.games.crossing.scouts.base` — the sensors (:func:`read_window`, :func:`view_cells`,
  :func:`decode_observation`), :class:`Perception` and the shared :class:`CrossingScout` base.
* :mod:`~ctma.games.crossing.scouts.drone` — :class:`DroneScout` (``"drone"``): flies over the map and reads the window
  around itself, sweeping lanes east and west until the map is known or its step budget runs out.
* :mod:`~ctma.games.crossing.scouts.crawler` — :class:`CrawlerScout` (``"crawler"``): plays the game with some of the
  team's agents under a greedy coverage policy and learns only from their observations.
* :mod:`~ctma.games.crossing.scouts.sims` — :func:`build_sim_specs`, shared by both, turns a world model into follower
  and leader sims.
"""

from __future__ import annotations

from ctma.games.crossing.scouts.base import (
    DIRECTION_STEPS,
    TERRAIN_BITS,
    CrossingScout,
    Perception,
    decode_observation,
    read_window,
    view_cells,
    view_rects,
)
from ctma.games.crossing.scouts.crawler import CrawlerScout
from ctma.games.crossing.scouts.drone import DroneScout
from ctma.games.crossing.scouts.sims import SimBuildConfig, build_sim_specs

__all__ = [
    "DIRECTION_STEPS",
    "TERRAIN_BITS",
    "CrawlerScout",
    "CrossingScout",
    "DroneScout",
    "Perception",
    "SimBuildConfig",
    "build_sim_specs",
    "decode_observation",
    "read_window",
    "view_cells",
    "view_rects",
]
