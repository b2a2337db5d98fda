"""The Crossing as a plugin: importing this module registers everything the game brings.

It is the entry point of the group ``ctma.plugins`` that pyproject.toml declares for the Crossing, the same
mechanism a third-party game uses, and it is imported on the registry's first lookup. It registers the sims
``crossing-v0``, ``crossing-aec-v0`` and ``crossing-vec-v0`` and the game config (:mod:`ctma.games.crossing`),
the Crossing's cultures (:mod:`ctma.games.crossing.cultures`) and its scouts ``drone`` and ``crawler``
(:mod:`ctma.games.crossing.scouts`), which read its cells and observations, and its strategists
``master-policy`` and ``rehearsal`` (:mod:`ctma.games.crossing.strategist`), learned and played on its variants.
"""

from ctma.games.crossing import cultures, scouts, strategist

__all__ = ["cultures", "scouts", "strategist"]
