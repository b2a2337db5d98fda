"""The Crossing as a plugin: importing this module registers everything the game brings.

It is the entry point of the group ``ctma.plugins`` that pyproject.toml declares for the Crossing, the same
mechanism a third-party game uses, and it is imported on the registry's first lookup. It registers the sims
``crossing-v0``, ``crossing-aec-v0`` and ``crossing-vec-v0`` and the game config (:mod:`ctma.games.crossing`),
the Crossing's cultures (:mod:`ctma.games.crossing.cultures`) and its scouts ``drone`` and ``crawler``
(:mod:`ctma.games.crossing.scouts`), which read its cells and observations, and its strategists
``master-policy`` and ``rehearsal`` (:mod:`ctma.games.crossing.strategist`), learned and played on its variants,
its scripted followers ``zone-seeking`` and ``food-seeking`` (:mod:`ctma.games.crossing.followers`), what it
brings to the commands (:mod:`ctma.games.crossing.catalog`: the paper's presets and reproduction, the shipped
teams and the demo) and its renderer (:mod:`ctma.games.crossing.render`, the frames of ``ctma render`` and the
report's GIF). It declares
the Crossing the default game: the one a config that names no ``sim`` plays
(:func:`ctma.sims.protocol.set_default_game`).
"""

from ctma.games.crossing import CrossingConfig, catalog, cultures, followers, render, scouts, strategist
from ctma.sims.protocol import set_default_game

set_default_game(CrossingConfig.vec_sim_id)

__all__ = ["catalog", "cultures", "followers", "render", "scouts", "strategist"]
