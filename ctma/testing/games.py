"""The game a check plays, whatever it is: the default game, and steps of a game played at random."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from ctma.sims.protocol import default_sim_id, game_config_class, make_vec_sim
from ctma.testing.base import action_count, call


def default_game() -> Any:
    """The game a check uses when none is given: the default sim's config class (the one a config without a
    ``sim`` key names, :func:`~ctma.sims.protocol.default_sim_id`) built with its defaults, through the registry."""
    return game_config_class(default_sim_id())()


def random_steps(game: Any, num_envs: int, steps: int, seed: int = 0, *, what: str = "the game") -> Iterator[Any]:
    """The steps (:class:`~ctma.sims.protocol.SimStep`) of ``num_envs`` envs of ``game`` played with uniformly
    random actions from reset (seeded), as many as ``steps`` or until the episode ends.

    Raises:
        ConformanceError: If the game's sim fails to build, reset or step (``what`` names the caller).
    """
    sim = call(f"{what}: make_vec_sim({type(game).__name__}, {num_envs})", make_vec_sim, game, num_envs)
    call(f"{what}: reset(seed={seed})", sim.reset, seed=seed, packed=True)
    rng = np.random.default_rng(seed)
    upto = action_count(sim, game)
    for frame in range(steps):
        actions = rng.integers(0, upto, (num_envs, int(game.num_agents)))
        step = call(f"{what}: step {frame} of the game", sim.step, actions, packed=True)
        yield step
        if step.truncated:
            return
