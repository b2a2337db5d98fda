"""The games that ship with ctma, each a plugin like any other.

A game here is registered exactly as a third-party game is: its package is a plugin module named by an entry
point of the group ``ctma.plugins`` (see pyproject.toml), imported on the registry's first lookup. The core of
ctma (everything outside ``ctma.games``) reaches a game only through :mod:`ctma.sims.protocol` and the registry.

* :mod:`ctma.games.crossing` — the Crossing of the paper: the batched engine, the reference implementation, the
  PettingZoo env, its maps and variants.
"""
