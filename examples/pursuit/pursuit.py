"""PettingZoo SISL's ``pursuit_v6`` as a ctma game, through the public plugin API only (see README.md here).

The adapter (:mod:`ctma.sims.pettingzoo`) batches, seeds and pads the env and draws the target zone; this file
says where the pursuers are, what the map is and who took part in a catch. Every role is a built-in: the
``map-reader`` scout reads the map built here, the ``simulate`` strategist plays the pairs in its sims. Run it with
``ctma --plugin examples/pursuit/pursuit.py run examples/pursuit/pursuit.yaml``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from ctma.sims.pettingzoo import PettingZooGameConfig, PettingZooHooks, register_pettingzoo_game
from ctma.sims.protocol import SuccessMetric

try:
    import pettingzoo.sisl  # noqa: F401 - the game's package: an extra
except ImportError as error:
    raise ImportError(f'pursuit needs PettingZoo\'s SISL games ({error}): pip install -e ".[sisl]"') from None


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
