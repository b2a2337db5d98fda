"""Rendering is a game's hook: each game registers the renderer that draws its sim, the core only calls it.

A *renderer* draws one env of a game's batched sim as an RGB image::

    render(sim, env_index, cell_size) -> uint8 array (H, W, 3)

``sim`` is the game's :class:`~ctma.sims.protocol.VecSim` (as :func:`~ctma.sims.protocol.make_vec_sim` built it),
``env_index`` which of its envs to draw and ``cell_size`` the pixels per map cell. A game registers it under
the id of its batched sim (the game config's ``vec_sim_id``), in the registry kind :data:`RENDERER`::

    from ctma.sims.rendering import register_renderer

    register_renderer(MyGameConfig.vec_sim_id, draw_my_game, description="my game's frames")

The command ``ctma render``, :func:`ctma.eval.episodes.record_episode` and the pipeline report's GIF draw
their frames through :func:`render_frame`, so they play any game that has a renderer; a game with none is
refused in one line (:func:`renderer_missing`) before anything is played. Writing the frames as a GIF or MP4
is :mod:`ctma.io.video`, which knows no game.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ctma import registry

RENDERER = "renderer"
"""The registry kind of renderers, by the id of the batched sim they draw."""

Renderer = Callable[[Any, int, int], np.ndarray]
"""``render(sim, env_index, cell_size) -> uint8 (H, W, 3)``: one env of a game's sim as an RGB image."""


def register_renderer(sim_id: str, render: Renderer, *, description: str = "", override: bool = False) -> registry.Spec:
    """Register ``render`` as the renderer of the batched sim ``sim_id`` (a game config's ``vec_sim_id``).

    Args:
        sim_id: The registry id of the game's batched sim.
        render: ``render(sim, env_index, cell_size) -> uint8 (H, W, 3)``, called with positional arguments.
        description: One line for listings.
        override: Replace a renderer already registered for ``sim_id``.

    Raises:
        TypeError: If ``render`` is not callable.
        ValueError: If ``sim_id`` has a renderer already and ``override`` is false.
    """
    if not callable(render):
        raise TypeError(
            f"the renderer of {sim_id!r} must be callable render(sim, env_index, cell_size), got {render!r}"
        )
    return registry.register(RENDERER, sim_id, render, description=description, override=override)


def game_id(game: Any) -> str:
    """The id a game's renderer is registered under: the ``vec_sim_id`` of a game config, or of a sim's
    ``config`` (a sim whose config names none is named by its class)."""
    for holder in (game, getattr(game, "config", None)):
        sim_id = getattr(holder, "vec_sim_id", None)
        if isinstance(sim_id, str):
            return sim_id
    return type(game).__name__


def renderer_missing(game: Any) -> str | None:
    """Why ``game`` (a game config, or its sim) cannot be drawn, in one line; ``None`` when it has a renderer."""
    sim_id = game_id(game)
    known = registry.ids(RENDERER)
    if sim_id in known:
        return None
    return (
        f"game `{sim_id}` has no renderer: register one with ctma.sims.rendering.register_renderer({sim_id!r}, "
        f"render) (games with one: {', '.join(known) or 'none'})"
    )


def check_renderer(game: Any) -> None:
    """Raise the one-line reason of :func:`renderer_missing` for a game that has no renderer.

    Raises:
        ValueError: If no renderer is registered for the game's sim.
    """
    reason = renderer_missing(game)
    if reason is not None:
        raise ValueError(reason)


def render_frame(sim: Any, env_index: int = 0, cell_size: int = 8) -> np.ndarray:
    """Draw one env of ``sim`` with the renderer its game registered.

    Args:
        sim: A game's batched sim (its ``config`` names the game).
        env_index: Which env to draw.
        cell_size: Pixels per map cell (the renderer checks the range it draws).

    Returns:
        The frame, uint8 ``(H, W, 3)``.

    Raises:
        ValueError: If the game has no renderer, or its renderer returns anything but an RGB uint8 image.
    """
    check_renderer(sim)
    render = registry.spec(RENDERER, game_id(sim)).entry_point
    frame = render(sim, env_index, cell_size)
    shape, dtype = np.shape(frame), getattr(frame, "dtype", None)
    if not isinstance(frame, np.ndarray) or frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(
            f"the renderer of game `{game_id(sim)}` returned {type(frame).__name__} {shape} {dtype}: a renderer "
            "returns an RGB image, a uint8 numpy array (H, W, 3)"
        )
    return frame


__all__ = ["RENDERER", "Renderer", "check_renderer", "game_id", "register_renderer", "render_frame", "renderer_missing"]
