"""RGB frames of the Crossing: its renderer, registered for ``crossing-vec-v0`` (:mod:`ctma.sims.rendering`).

A frame shows the map with its one-cell wall ring, so map cell (x, y) occupies the pixels
``[(y + 1) * cell_size, (y + 2) * cell_size) x [(x + 1) * cell_size, (x + 2) * cell_size)`` (see
:func:`cell_slices`). What is drawn, bottom to top:

* floor (dark grey), walls (the border ring and ``#``, grey), rivers (teal);
* available apples (green squares);
* the last step's laser beams (a translucent yellow overlay);
* agents in play (squares in their team's colour: team 0 blue, then red, orange, magenta, ...), each with a
  white bar on the side it faces; tagged-out agents are not drawn;
* each team's target zone (a bright green outline along the zone's edge cells).

Only the public state of :class:`~ctma.games.crossing.engine.CrossingVecEnv` is read, so frames show the true
state after a step (not the paper's stale observations).

:func:`render_text` draws the same state as text (the PettingZoo env's ``ansi`` mode) and :class:`HumanWindow`
shows frames in a matplotlib window (its ``human`` mode). Playing and recording an episode is
:func:`ctma.eval.episodes.record_episode` (the one episode loop, with the frames of the game's renderer); writing
frames as a GIF or MP4 is :mod:`ctma.io.video` (``write_video``, ``check_video_path``, still importable here).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.io.video import VIDEO_EXTENSIONS, check_video_path, write_video  # noqa: F401 (their old home)
from ctma.sims.rendering import register_renderer

FLOOR = (22, 22, 26)
WALL = (115, 115, 120)
RIVER = (20, 120, 140)
APPLE = (40, 185, 60)
BEAM = (255, 220, 0)
BEAM_ALPHA = 0.45
ZONE = (0, 255, 0)
MARKER = (245, 245, 245)
TEAM_COLOURS = ((50, 110, 255), (230, 60, 60), (240, 160, 30), (200, 70, 200), (240, 240, 90), (150, 90, 40))
"""Agent colour of each team (cycled for more teams). Team 0 is blue, as in the paper's figures."""


def cell_slices(x: int, y: int, cell_size: int = 8) -> tuple[slice, slice]:
    """The (rows, columns) pixel slices of map cell (x, y) in a frame; x = -1 or y = -1 is the wall ring."""
    return (
        slice((y + 1) * cell_size, (y + 2) * cell_size),
        slice((x + 1) * cell_size, (x + 2) * cell_size),
    )


def frame_shape(width: int, height: int, cell_size: int = 8) -> tuple[int, int, int]:
    """Shape (H, W, 3) of the frames of a width x height map."""
    return ((height + 2) * cell_size, (width + 2) * cell_size, 3)


def render_frame(vec_env: CrossingVecEnv, env_index: int = 0, cell_size: int = 8) -> np.ndarray:
    """Draw one env of the engine as an RGB image.

    Args:
        vec_env: The engine.
        env_index: Which of its envs to draw.
        cell_size: Pixels per cell (>= 1; details such as facing markers need >= 4).

    Returns:
        uint8 array of shape ``frame_shape(width, height, cell_size)``.

    Raises:
        ValueError: If ``cell_size`` or ``env_index`` is out of range, or the sim is not the Crossing's
            (:func:`check_drawable`).
    """
    check_drawable(vec_env)
    if not isinstance(cell_size, (int, np.integer)) or not 1 <= cell_size <= 64:
        raise ValueError(f"cell_size must be an integer in 1..64, got {cell_size!r}")
    if not 0 <= env_index < vec_env.num_envs:
        raise ValueError(f"env_index {env_index} out of range 0..{vec_env.num_envs - 1}")
    width, height = vec_env.width, vec_env.height
    grid = vec_env.config.grid
    inset = 0 if cell_size < 4 else max(1, cell_size // 8)

    # Whole-cell layers are drawn at one pixel per cell, then scaled up in one go.
    cells = np.empty((width + 2, height + 2, 3), dtype=np.float32)  # [x, y] with the ring at 0 and -1
    cells[:] = FLOOR
    walls = np.ones((width + 2, height + 2), dtype=bool)
    walls[1:-1, 1:-1] = grid.walls
    cells[walls] = WALL
    cells[1:-1, 1:-1][grid.rivers] = RIVER
    beams = np.zeros((width + 2, height + 2), dtype=bool)
    beams[1:-1, 1:-1] = vec_env.beam_mask(env_index)
    frame = np.repeat(np.repeat(cells.transpose(1, 0, 2), cell_size, axis=0), cell_size, axis=1)

    available = vec_env.apple_cells[vec_env.apple_values[env_index] == 1]
    for x, y in available:
        _fill_cell(frame, int(x), int(y), cell_size, inset, APPLE)

    # The beam overlay goes under the agents: anyone standing in a beam is tagged and not drawn anyway.
    beam_pixels = np.repeat(np.repeat(beams.T, cell_size, axis=0), cell_size, axis=1)
    frame[beam_pixels] = (1 - BEAM_ALPHA) * frame[beam_pixels] + BEAM_ALPHA * np.asarray(BEAM, np.float32)

    teams = vec_env.config.team_of
    positions = vec_env.positions[env_index]
    orientations = vec_env.orientations[env_index]
    for i, (x, y) in enumerate(positions):
        if x < 0:  # tagged out
            continue
        colour = TEAM_COLOURS[teams[i] % len(TEAM_COLOURS)]
        _draw_agent(frame, int(x), int(y), int(orientations[i]), cell_size, inset, colour)

    for team in range(vec_env.num_teams):
        zone = vec_env.target_zone(env_index, team=team)
        if zone is not None:
            _draw_outline(frame, zone, cell_size, ZONE)
    return np.clip(np.rint(frame), 0, 255).astype(np.uint8)


def _fill_cell(frame: np.ndarray, x: int, y: int, cell_size: int, inset: int, colour: Sequence[int]) -> None:
    rows, cols = cell_slices(x, y, cell_size)
    frame[rows.start + inset : rows.stop - inset, cols.start + inset : cols.stop - inset] = colour


def _draw_agent(
    frame: np.ndarray, x: int, y: int, orientation: int, cell_size: int, inset: int, colour: Sequence[int]
) -> None:
    """A filled square with a bar on the side the agent faces (0 UP, 1 RIGHT, 2 DOWN, 3 LEFT)."""
    _fill_cell(frame, x, y, cell_size, inset, colour)
    if cell_size < 4:
        return
    rows, cols = cell_slices(x, y, cell_size)
    lo, hi = inset, cell_size - inset  # the square's extent within the cell
    bar = max(1, cell_size // 4)
    quarter = cell_size // 4
    along = slice(quarter, cell_size - quarter)  # the middle half of the facing side
    if orientation == 0:
        r, c = slice(lo, lo + bar), along
    elif orientation == 1:
        r, c = along, slice(hi - bar, hi)
    elif orientation == 2:
        r, c = slice(hi - bar, hi), along
    else:
        r, c = along, slice(lo, lo + bar)
    frame[rows.start + r.start : rows.start + r.stop, cols.start + c.start : cols.start + c.stop] = MARKER


def _draw_outline(frame: np.ndarray, zone: Any, cell_size: int, colour: Sequence[int]) -> None:
    """A frame along the inner edge of the zone's border cells."""
    (x, y), (w, h) = zone
    top, left = (y + 1) * cell_size, (x + 1) * cell_size
    bottom, right = (y + h + 1) * cell_size, (x + w + 1) * cell_size
    line = max(1, cell_size // 8)
    frame[top : top + line, left:right] = colour
    frame[bottom - line : bottom, left:right] = colour
    frame[top:bottom, left : left + line] = colour
    frame[top:bottom, right - line : right] = colour


TEXT_FLOOR, TEXT_WALL, TEXT_RIVER, TEXT_APPLE, TEXT_ZONE = ".", "#", "R", "O", "+"
DRAWN_STATE: tuple[str, ...] = (
    "config.grid.walls", "config.grid.rivers", "config.team_of", "beam_mask", "apple_cells", "apple_values",
    "positions", "orientations", "target_zone", "num_teams",
)
"""What :func:`render_frame` and :func:`render_text` read of a sim: the Crossing engine's public state."""


def missing_state(vec_env: Any) -> list[str]:
    """The parts of :data:`DRAWN_STATE` a sim lacks (empty for the Crossing's engine): another game's sim,
    whose state is its own, cannot be drawn as a Crossing."""
    absent = []
    for path in DRAWN_STATE:
        holder = vec_env
        for name in path.split("."):
            holder = getattr(holder, name, None)
            if holder is None:
                absent.append(path)
                break
    return absent


def check_drawable(vec_env: Any) -> None:
    """Raise a one-line :class:`ValueError` naming what a sim lacks for the Crossing's renderer.

    Raises:
        ValueError: If the sim lacks part of :data:`DRAWN_STATE`.
    """
    absent = missing_state(vec_env)
    if absent:
        game = getattr(getattr(vec_env, "config", None), "vec_sim_id", type(vec_env).__name__)
        raise ValueError(
            f"the Crossing's renderer cannot draw a {game} sim: it lacks {', '.join(absent)} (it draws the "
            "Crossing's engine state only)"
        )


TEXT_AGENTS = ("^>v<", "NESW")
"""Agent glyphs by orientation (UP, RIGHT, DOWN, LEFT): team 0, then every other team."""


def render_text(vec_env: CrossingVecEnv, env_index: int = 0) -> str:
    """Draw one env of the engine as text, one line per row, the wall ring included.

    Cells use the map format's characters (``.`` floor, ``#`` wall, ``R`` river, ``O`` available apple), ``+``
    marks floor inside a target zone, and each agent in play is drawn facing its orientation: ``^ > v <`` for
    team 0, ``N E S W`` for the other teams. A last line lists the agents that are tagged out.

    Raises:
        ValueError: If ``env_index`` is out of range, or the sim is not the Crossing's (:func:`check_drawable`).
    """
    check_drawable(vec_env)
    if not 0 <= env_index < vec_env.num_envs:
        raise ValueError(f"env_index {env_index} out of range 0..{vec_env.num_envs - 1}")
    width, height = vec_env.width, vec_env.height
    grid = vec_env.config.grid
    cells = np.full((width + 2, height + 2), TEXT_WALL, dtype="<U1")  # [x, y] with the ring at 0 and -1
    inner = cells[1:-1, 1:-1]
    inner[:] = TEXT_FLOOR
    for team in range(vec_env.num_teams):
        zone = vec_env.target_zone(env_index, team=team)
        if zone is not None:
            (zx, zy), (zw, zh) = zone
            inner[zx : zx + zw, zy : zy + zh] = TEXT_ZONE
    inner[grid.rivers] = TEXT_RIVER
    inner[grid.walls] = TEXT_WALL
    for x, y in vec_env.apple_cells[vec_env.apple_values[env_index] == 1]:
        inner[x, y] = TEXT_APPLE
    teams = vec_env.config.team_of
    out = []
    positions, orientations = vec_env.positions[env_index], vec_env.orientations[env_index]
    for i, ((x, y), facing) in enumerate(zip(positions, orientations, strict=True)):
        if x < 0:
            out.append(f"agent_{i}")
            continue
        inner[x, y] = TEXT_AGENTS[min(teams[i], 1)][int(facing)]
    rows = ["".join(cells[:, y]) for y in range(height + 2)]
    rows.append("tagged out: " + (", ".join(out) if out else "none"))
    return "\n".join(rows)


class HumanWindow:
    """A matplotlib window showing RGB frames, for the PettingZoo env's ``human`` render mode.

    Without an interactive matplotlib backend (no display, or ``MPLBACKEND=Agg``) it shows nothing and warns
    once, so code written for a desktop also runs on a headless machine.

    Args:
        title: The window title.
        fps: Frames per second: :meth:`show` pauses 1/fps seconds so that the window keeps up.
    """

    def __init__(self, title: str = "crossing", fps: float = 15) -> None:
        self.title = title
        self.fps = float(fps)
        self._figure: Any = None
        self._image: Any = None
        self._headless: bool | None = None

    @property
    def headless(self) -> bool:
        """True when matplotlib has no interactive backend (frames are then dropped)."""
        if self._headless is None:
            import matplotlib
            import matplotlib.pyplot  # noqa: F401  (resolves the default backend)

            self._headless = matplotlib.get_backend().lower() in _non_interactive_backends()
            if self._headless:
                warnings.warn(
                    f"render_mode='human' needs an interactive matplotlib backend, got "
                    f"{matplotlib.get_backend()!r} (no display?): nothing is drawn; use "
                    "render_mode='rgb_array' for frames",
                    stacklevel=3,
                )
        return self._headless

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` (H, W, 3) uint8 in the window, opening it on the first call."""
        if self.headless:
            return
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            self._figure = plt.figure(self.title)
            axes = self._figure.add_axes((0, 0, 1, 1))
            axes.set_axis_off()
            self._image = axes.imshow(frame, interpolation="nearest")
        else:
            self._image.set_data(frame)
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        """Close the window (nothing to do if none was opened)."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = self._image = None


def _non_interactive_backends() -> set[str]:
    try:
        from matplotlib.backends import BackendFilter, backend_registry
    except ImportError:  # matplotlib < 3.9
        return {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
    return set(backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE))


register_renderer(
    CrossingConfig.vec_sim_id, render_frame, description="the Crossing's map, apples, beams, agents and target zones"
)
