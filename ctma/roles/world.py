"""What the scouts perceived of a game, the problem the strategist sets from it, and the sims built for it.

* :class:`WorldModel` — per-cell knowledge in map coordinates, with an explicit *unknown* state: floor, apple
  cell (first and last seen, regrowths observed), wall, river; the team's spawn area; the map size as far as
  the border ring has been seen; how often each cell was observed and visited. Saved as JSON, written
  atomically.
* :func:`favourability` and :func:`goal` — the original strategist's food map: known food summed over the 5x5
  window whose north-west corner is each cell, and its argmax.
* :class:`Problem` and :func:`define_problem` — "move the team to the richest food region".
* :class:`SimSpec` — one simplified training environment (a game config, a zone schedule, a goal).

How perception maps to knowledge. A scout hands :meth:`WorldModel.record` the cells it perceived and, for
each, its observation bits; the model's :class:`CellBits` say which bit is food, wall and river. A game declares
its own with a ``cell_bits()`` method on its config (:func:`game_cell_bits`; :meth:`WorldModel.for_game` reads
it); a model made without a game reads the default game's (:func:`default_cell_bits`, the Crossing's).

The map's size. A model made for a game that declares its map (:meth:`WorldModel.for_game`, or ``map_size``)
has that size as its :attr:`~WorldModel.size` and :meth:`~WorldModel.extent`. Otherwise the model measures it,
the Crossing's way: perception does not tell empty floor from the void beyond the map's border ring (both read
as nothing), so the model leans on two facts of every Crossing map instead: map coordinates start at (0, 0),
and the map is a rectangle ringed by walls at x = -1, x = width, y = -1, y = height, with nothing beyond. The
width is known once the north ring (row -1) is seen to end, i.e. a wall at (w, -1) and something else at
(w + 1, -1); the height likewise from column -1 (or the east/south ring lines once the other dimension is
known). Until then :meth:`WorldModel.extent` falls back on the cells connected to the spawn area through known
walkable cells, which the ring keeps apart from the void.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, field_validator, model_validator

from ctma.config import ConfigError, StrictModel
from ctma.sims.games import AnyGameConfig, default_game
from ctma.sims.paths import flood
from ctma.sims.protocol import Zone, check_zone, make_vec_sim
from ctma.sims.zones import ZoneScheduleConfig, make_schedule

FORMAT = "ctma.world_model/1"
"""The ``format`` tag of a saved world model."""

DEFAULT_WINDOW = (5, 5)
"""The favourability window (w, h) of the original strategist, and the size of the paper's zones."""


class Cell(IntEnum):
    """What a world model knows of one cell."""

    UNKNOWN = 0
    FLOOR = 1  # seen empty (or the void beyond the border, which looks the same)
    APPLE = 2  # an apple was seen here at least once (it may be eaten now)
    WALL = 3
    RIVER = 4


WALKABLE = (Cell.FLOOR, Cell.APPLE, Cell.RIVER)

# Per-cell layers of a world model: dtype and the value of a cell nobody has seen.
_LAYERS: dict[str, tuple[type, int]] = {
    "state": (np.uint8, int(Cell.UNKNOWN)),
    "seen": (np.int32, 0),  # times the cell was inside a perception
    "visits": (np.int32, 0),  # steps a scout spent on the cell
    "apple_first_seen": (np.int32, -1),  # frame an apple was first seen here
    "apple_last_seen": (np.int32, -1),  # last frame an apple was seen available here
    "apple_state": (
        np.int8,
        -1,
    ),  # last perceived food at an apple cell: 1 available, 0 eaten, -1 never an apple
    "regrowths": (np.int32, 0),  # times the apple was seen eaten and then available again
}
_GROW_MARGIN = 8


@dataclass(frozen=True)
class CellBits:
    """Which bits of a perceived cell's observation value mean food (an available apple), a wall and a river;
    other bits (agents, zones) are ignored. A bit of 0 means the game has no such cell.

    A game declares its own with a method ``cell_bits(self) -> CellBits`` on its config (:func:`game_cell_bits`).

    Attributes:
        food: The bit of an available apple (food).
        wall: The bit of a wall (or, in a game that shows it so, beyond the map's edge).
        river: The bit of a river cell (walkable).
    """

    food: int
    wall: int
    river: int

    def __post_init__(self) -> None:
        for name in ("food", "wall", "river"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"CellBits.{name} must be a non-negative int bit mask, got {value!r}")


def game_cell_bits(game: Any) -> CellBits:
    """The cell bits ``game`` (a game config) declares with its ``cell_bits()`` method.

    Raises:
        ValueError: In one line naming the game, if it declares none or its ``cell_bits()`` returns no
            :class:`CellBits`.
    """
    method = getattr(game, "cell_bits", None)
    name = type(game).__name__
    if not callable(method):
        raise ValueError(
            f"game {name} declares no cell bits: pass bits=CellBits(food=..., wall=..., river=...) or declare "
            "`def cell_bits(self) -> CellBits` on its config (ctma.roles.world.CellBits)"
        )
    bits = method()
    if not isinstance(bits, CellBits):
        raise ValueError(f"{name}.cell_bits() returned a {type(bits).__name__}, not a ctma.roles.world.CellBits")
    return bits


def default_cell_bits() -> CellBits:
    """The default game's cell bits (:func:`~ctma.sims.games.default_game`; the Crossing's ``FOOD``, ``WALL``,
    ``RIVER``): what a world model made without a game reads."""
    return game_cell_bits(default_game())


def __getattr__(name: str) -> Any:
    """``CROSSING_BITS``, the deprecated name of :func:`default_cell_bits`'s value."""
    if name == "CROSSING_BITS":
        return default_cell_bits()
    raise AttributeError(f"module 'ctma.roles.world' has no attribute {name!r}")


class WorldModel:
    """A scout's knowledge of a game, in map coordinates (x east, y south; arrays indexed ``[x, y]``).

    The model stores a canvas that grows as cells are perceived; :attr:`origin` is the map cell of canvas
    index ``[0, 0]``. Read it through the map-coordinate methods (:meth:`state_at`, :meth:`layer`,
    :meth:`apples`, ...) rather than the canvas.

    Args:
        spawn: The team's spawn area, one cell (x, y) per agent, in agent order.
        source: Who built it (a scout id), for reports.
        map_size: The map's (width, height) where the game declares it (see :meth:`for_game`): then that is
            the model's :attr:`size` and :meth:`extent`. ``None``: measured from perception, the Crossing's
            way (its border ring).
        bits: Which observation bits :meth:`record` reads as food, wall and river (default: the default
            game's, :func:`default_cell_bits`).

    Raises:
        ValueError: Without a spawn cell, or for a ``map_size`` that is not two ints >= 1.
    """

    def __init__(
        self,
        spawn: Sequence[tuple[int, int]],
        source: str = "",
        *,
        map_size: tuple[int, int] | None = None,
        bits: CellBits | None = None,
    ) -> None:
        if len(spawn) == 0:
            raise ValueError("a world model needs the team's spawn area (at least one cell)")
        self.spawn: list[tuple[int, int]] = [(int(x), int(y)) for x, y in spawn]
        self.source = source
        self.map_size = _check_map_size(map_size)
        self.bits = default_cell_bits() if bits is None else bits
        self.frames = 0
        xs = [x for x, _ in self.spawn]
        ys = [y for _, y in self.spawn]
        self.origin = (min(xs) - 1, min(ys) - 1)
        shape = (max(xs) - min(xs) + 3, max(ys) - min(ys) + 3)
        self._layers: dict[str, np.ndarray] = {
            name: np.full(shape, fill, dtype=dtype) for name, (dtype, fill) in _LAYERS.items()
        }

    @classmethod
    def for_game(cls, game: Any, source: str = "", *, bits: CellBits | None = None) -> WorldModel:
        """An empty model of ``game`` (a :class:`~ctma.sims.protocol.GameConfig`): its team's spawn cells, the
        size its map declares (``game.grid.width`` x ``game.grid.height``), so that :meth:`extent` is the map's
        own whatever its border looks like to perception, and the cell bits it declares (``bits``, default
        :func:`game_cell_bits`).

        Raises:
            ValueError: If the game has no spawn cells or its map no integer width and height, or without
                ``bits`` for a game that declares no cell bits.
        """
        grid = game.grid
        bits = game_cell_bits(game) if bits is None else bits
        return cls(list(game.spawns), source, map_size=(grid.width, grid.height), bits=bits)

    # ---------------------------------------------------------------------------------------------- recording

    def record(self, cells: np.ndarray, bits: np.ndarray, frame: int) -> None:
        """Record one perception: what was seen at each cell at ``frame``.

        Args:
            cells: Int (K, 2) map cells (x, y), each at most once.
            bits: (K,) observation bits per cell, read through the model's :class:`CellBits` (food, wall,
                river; by default the default game's); other bits are ignored.
            frame: The exploration step of the perception (0 = before the first step).
        """
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        bits = np.asarray(bits).reshape(-1)
        if bits.dtype.kind not in "iub":
            raise ValueError(f"record needs integer observation bits, got dtype {bits.dtype}")
        bits = bits.astype(np.int64)
        if len(cells) != len(bits):
            raise ValueError(f"record got {len(cells)} cells and {len(bits)} bit values")
        if len(cells) == 0:
            return
        self._grow_to(cells)
        ix, iy = cells[:, 0] - self.origin[0], cells[:, 1] - self.origin[1]
        state = self._layers["state"]
        self._layers["seen"][ix, iy] += 1
        food = (bits & self.bits.food) != 0
        wall = (bits & self.bits.wall) != 0
        river = (bits & self.bits.river) != 0
        current = state[ix, iy]
        # Walls and apple cells are facts that stay; floor may turn out to be an apple cell or river later.
        new = current.copy()
        new[wall] = Cell.WALL
        new[~wall & food] = Cell.APPLE
        plain = ~wall & ~food & (current != Cell.APPLE) & (current != Cell.WALL)
        new[plain & river] = Cell.RIVER
        new[plain & ~river & (current == Cell.UNKNOWN)] = Cell.FLOOR
        state[ix, iy] = new

        apple_state = self._layers["apple_state"]
        seen_food = ~wall & food
        fx, fy = ix[seen_food], iy[seen_food]
        regrown = apple_state[fx, fy] == 0
        self._layers["regrowths"][fx[regrown], fy[regrown]] += 1
        first = self._layers["apple_first_seen"]
        first[fx, fy] = np.where(first[fx, fy] < 0, frame, first[fx, fy])
        self._layers["apple_last_seen"][fx, fy] = frame
        apple_state[fx, fy] = 1
        eaten = ~food & (new == Cell.APPLE)
        apple_state[ix[eaten], iy[eaten]] = 0
        self.frames = max(self.frames, int(frame))

    def visit(self, x: int, y: int) -> None:
        """Count one step of a scout spent on (or, for a flyer, above) map cell (x, y)."""
        self._grow_to(np.array([[x, y]]))
        self._layers["visits"][x - self.origin[0], y - self.origin[1]] += 1

    def _grow_to(self, cells: np.ndarray) -> None:
        """Enlarge the canvas (with a margin) so that every cell of ``cells`` lies on it."""
        ox, oy = self.origin
        width, height = self._layers["state"].shape
        lo_x, lo_y = int(cells[:, 0].min()), int(cells[:, 1].min())
        hi_x, hi_y = int(cells[:, 0].max()), int(cells[:, 1].max())
        if lo_x >= ox and lo_y >= oy and hi_x < ox + width and hi_y < oy + height:
            return
        new_ox = min(ox, lo_x - _GROW_MARGIN) if lo_x < ox else ox
        new_oy = min(oy, lo_y - _GROW_MARGIN) if lo_y < oy else oy
        new_w = max(ox + width, hi_x + 1 + (_GROW_MARGIN if hi_x >= ox + width else 0)) - new_ox
        new_h = max(oy + height, hi_y + 1 + (_GROW_MARGIN if hi_y >= oy + height else 0)) - new_oy
        for name, (dtype, fill) in _LAYERS.items():
            grown: np.ndarray = np.full((new_w, new_h), fill, dtype=dtype)
            grown[ox - new_ox : ox - new_ox + width, oy - new_oy : oy - new_oy + height] = self._layers[name]
            self._layers[name] = grown
        self.origin = (new_ox, new_oy)

    # ------------------------------------------------------------------------------ queries (map coordinates)

    def layer(self, name: str, x0: int, y0: int, width: int, height: int) -> np.ndarray:
        """A copy of layer ``name`` over the map rectangle x0..x0+width-1, y0..y0+height-1 (``[x, y]``).

        Cells off the canvas hold the layer's "never seen" value. Layers: ``state`` (:class:`Cell` codes),
        ``seen``, ``visits``, ``apple_first_seen``, ``apple_last_seen``, ``apple_state``, ``regrowths``.
        """
        if name not in _LAYERS:
            raise KeyError(f"unknown world-model layer {name!r}; layers: {', '.join(_LAYERS)}")
        dtype, fill = _LAYERS[name]
        out: np.ndarray = np.full((width, height), fill, dtype=dtype)
        source = self._layers[name]
        ox, oy = self.origin
        sx0, sy0 = max(x0, ox), max(y0, oy)
        sx1, sy1 = min(x0 + width, ox + source.shape[0]), min(y0 + height, oy + source.shape[1])
        if sx0 < sx1 and sy0 < sy1:
            out[sx0 - x0 : sx1 - x0, sy0 - y0 : sy1 - y0] = source[sx0 - ox : sx1 - ox, sy0 - oy : sy1 - oy]
        return out

    def state_at(self, x: int, y: int) -> Cell:
        """What is known of map cell (x, y)."""
        return Cell(int(self.layer("state", x, y, 1, 1)[0, 0]))

    def value_at(self, name: str, x: int, y: int) -> int:
        """Layer ``name`` at map cell (x, y)."""
        return int(self.layer(name, x, y, 1, 1)[0, 0])

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        """(x0, y0, width, height) of the canvas in map coordinates: every known cell lies inside it."""
        width, height = self._layers["state"].shape
        return self.origin[0], self.origin[1], width, height

    def cells(self, state: Cell | Iterable[Cell]) -> list[tuple[int, int]]:
        """Every map cell in ``state`` (one code or several), x-major order."""
        codes = [int(state)] if isinstance(state, (Cell, int)) else [int(s) for s in state]
        mask = np.isin(self._layers["state"], codes)
        ox, oy = self.origin
        return [(int(x) + ox, int(y) + oy) for x, y in np.argwhere(mask)]

    def known_cells(self) -> set[tuple[int, int]]:
        """Every map cell the model holds anything about (state other than UNKNOWN)."""
        return set(self.cells([Cell.FLOOR, Cell.APPLE, Cell.WALL, Cell.RIVER]))

    def apples(self) -> list[tuple[int, int]]:
        """Apple cells seen inside the map (an apple was seen there at least once), x-major order."""
        return [cell for cell in self.cells(Cell.APPLE) if self._on_map(cell)]

    def walls(self) -> list[tuple[int, int]]:
        """Wall cells seen, border ring included, x-major order."""
        return self.cells(Cell.WALL)

    @property
    def size(self) -> tuple[int | None, int | None]:
        """(width, height) of the map: the declared :attr:`map_size`, else where the border ring's end has been
        seen, ``None`` where not yet."""
        if self.map_size is not None:
            return self.map_size
        width = self._ring_end(axis=0, line=-1)
        height = self._ring_end(axis=1, line=-1)
        if width is None and height is not None:
            width = self._ring_end(axis=0, line=height)
        if height is None and width is not None:
            height = self._ring_end(axis=1, line=width)
        return width, height

    def _ring_end(self, axis: int, line: int) -> int | None:
        """Where a ring line ends: along row ``line`` (axis 0) or column ``line`` (axis 1), the first
        coordinate c >= 0 with a wall at c and a known non-wall at c + 1."""
        x0, y0, width, height = self.bounds
        if axis == 0:
            if not y0 <= line < y0 + height:
                return None
            states = self.layer("state", 0, line, max(x0 + width, 1), 1)[:, 0]
        else:
            if not x0 <= line < x0 + width:
                return None
            states = self.layer("state", line, 0, 1, max(y0 + height, 1))[0, :]
        ends = np.nonzero((states[:-1] == Cell.WALL) & (states[1:] != Cell.WALL) & (states[1:] != Cell.UNKNOWN))[0]
        return int(ends[0]) if len(ends) else None

    def connected(self) -> np.ndarray:
        """Bool over :attr:`bounds`: known walkable cells 4-connected to the spawn area through known walkable
        cells, on the map side of the border (x, y >= 0, and below the width/height once known)."""
        walkable = np.isin(self._layers["state"], [int(c) for c in WALKABLE]) & self._map_side_mask()
        ox, oy = self.origin
        starts = [(x - ox, y - oy) for x, y in self.spawn if walkable[x - ox, y - oy]]
        return flood(walkable, starts)

    def _map_side_mask(self) -> np.ndarray:
        """Bool over :attr:`bounds`: cells that may lie on the map (x, y >= 0; inside the size once known)."""
        ox, oy = self.origin
        width, height = self._layers["state"].shape
        xs = np.arange(width)[:, None] + ox
        ys = np.arange(height)[None, :] + oy
        size_w, size_h = self.size
        mask = (xs >= 0) & (ys >= 0)
        if size_w is not None:
            mask &= xs < size_w
        if size_h is not None:
            mask &= ys < size_h
        return mask

    def _on_map(self, cell: tuple[int, int]) -> bool:
        x, y = cell
        width, height = self.size
        return x >= 0 and y >= 0 and (width is None or x < width) and (height is None or y < height)

    def extent(self) -> tuple[int, int]:
        """(width, height) of the map as far as discovered: the declared :attr:`map_size` when the game gave
        one (the map's own, whatever its border looks like).

        Otherwise, a dimension whose border ring end was seen is exact (:attr:`size`); else it is one past the
        farthest cell connected to the spawn area (:meth:`connected`), the spawn area included.
        """
        width, height = self.size
        if width is None or height is None:
            ox, oy = self.origin
            reach = np.argwhere(self.connected())
            xs = [x for x, _ in self.spawn] + [int(x) + ox for x in reach[:, 0]]
            ys = [y for _, y in self.spawn] + [int(y) + oy for y in reach[:, 1]]
            width = width if width is not None else max(xs) + 1
            height = height if height is not None else max(ys) + 1
        return width, height

    def food_map(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        """Bool [x, y] over the map (default :meth:`extent`): cells where an apple was seen."""
        if width is None or height is None:
            width, height = self.extent()
        return self.layer("state", 0, 0, width, height) == Cell.APPLE

    # -------------------------------------------------------------------------------------------- persistence

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: metadata plus every layer over :attr:`bounds` as nested lists ``[x][y]``."""
        x0, y0, width, height = self.bounds
        return {
            "format": FORMAT,
            "source": self.source,
            "frames": self.frames,
            "spawn": [list(cell) for cell in self.spawn],
            "origin": [x0, y0],
            "shape": [width, height],
            "layers": {name: array.tolist() for name, array in self._layers.items()},
            # Only where set: a model that measures its map saves exactly as before these existed.
            **({"map_size": list(self.map_size)} if self.map_size is not None else {}),
            **({"bits": vars(self.bits)} if self.bits != default_cell_bits() else {}),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WorldModel:
        """Rebuild a model from :meth:`to_dict`'s output.

        Raises:
            ConfigError: If the format tag, a layer or a shape is wrong.
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"not a world model: format {found!r}, expected {FORMAT!r}")
        try:
            map_size = tuple(data["map_size"]) if data.get("map_size") is not None else None
            bits = CellBits(**data["bits"]) if data.get("bits") is not None else None
            model = cls(
                [tuple(cell) for cell in data["spawn"]],
                source=str(data.get("source", "")),
                map_size=map_size,
                bits=bits,
            )
        except (TypeError, ValueError) as error:
            raise ConfigError(f"world model: {error}") from None
        model.frames = int(data.get("frames", 0))
        model.origin = (int(data["origin"][0]), int(data["origin"][1]))
        shape = (int(data["shape"][0]), int(data["shape"][1]))
        layers = data.get("layers", {})
        missing = sorted(set(_LAYERS) - set(layers))
        if missing:
            raise ConfigError(f"world model is missing layers {missing}")
        for name, (dtype, _) in _LAYERS.items():
            array: np.ndarray = np.asarray(layers[name], dtype=dtype)
            if array.shape != shape:
                raise ConfigError(f"world model layer {name!r} has shape {array.shape}, expected {shape}")
            model._layers[name] = array
        return model

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON atomically (a temporary file in the same folder, then a rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w") as stream:
                json.dump(self.to_dict(), stream, separators=(",", ":"))
            os.replace(temp, path)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> WorldModel:
        """Read a model written by :meth:`save`.

        Raises:
            ConfigError: If the file is missing, not JSON, or not a world model.
        """
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"world model file {str(path)!r} does not exist")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ConfigError(f"world model file {str(path)!r} is not valid JSON: {error}") from None
        return cls.from_dict(data)

    def __eq__(self, other: object) -> bool:
        """Same knowledge: same spawn area, frames and layers over the union of both canvases."""
        if not isinstance(other, WorldModel):
            return NotImplemented
        if self.spawn != other.spawn or self.frames != other.frames or self.map_size != other.map_size:
            return False
        ax, ay, aw, ah = self.bounds
        bx, by, bw, bh = other.bounds
        x0, y0 = min(ax, bx), min(ay, by)
        width, height = max(ax + aw, bx + bw) - x0, max(ay + ah, by + bh) - y0
        return all(
            np.array_equal(self.layer(name, x0, y0, width, height), other.layer(name, x0, y0, width, height))
            for name in _LAYERS
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        width, height = self.size
        return (
            f"WorldModel(source={self.source!r}, frames={self.frames}, known={len(self.known_cells())}, "
            f"apples={len(self.apples())}, size={(width, height)})"
        )


# ---------------------------------------------------------------------------------------------- favourability


def favourability(source: WorldModel | np.ndarray, window: tuple[int, int] = DEFAULT_WINDOW) -> np.ndarray:
    """The original strategist's favourability map.

    Args:
        source: A world model (its seen apple cells over its :meth:`~WorldModel.extent`) or a food array
            ``[x, y]`` (bool or counts), e.g. a map's apples.
        window: (w, h) of the window.

    Returns:
        Int array ``[x, y]`` of the source's shape: for each cell, the food summed over the window whose
        north-west corner is that cell (x..x+w-1, y..y+h-1), truncated at the map edge. Windows are only
        anchored on map cells, unlike the original's padded array, so a goal always lies on the map.
    """
    w, h = _check_window(window)
    food = source.food_map() if isinstance(source, WorldModel) else np.asarray(source)
    if food.ndim != 2:
        raise ValueError(f"favourability needs a 2-D food array [x, y], got shape {food.shape}")
    food = food.astype(np.int64)
    width, height = food.shape
    # Summed-area table with a zero row/column in front; window ends clipped to the map.
    table = np.zeros((width + 1, height + 1), dtype=np.int64)
    table[1:, 1:] = food.cumsum(axis=0).cumsum(axis=1)
    x0 = np.arange(width)[:, None]
    y0 = np.arange(height)[None, :]
    x1 = np.minimum(x0 + w, width)
    y1 = np.minimum(y0 + h, height)
    return table[x1, y1] - table[x0, y1] - table[x1, y0] + table[x0, y0]


def goal(favourability_map: np.ndarray) -> tuple[int, int] | None:
    """The most favourable cell: the argmax of a favourability map ``[x, y]``.

    Ties go to the first cell in the ``[x, y]`` array's row-major order, i.e. the smallest x, then the
    smallest y, the order of the original's ``[x, y]`` arrays. On the full food_d37 map the goal is (54, 4),
    whose 5x5 window holds all 13 rich-pile apples.

    Returns:
        (x, y), or ``None`` when the map holds no food at all.
    """
    fav = np.asarray(favourability_map)
    if fav.ndim != 2 or fav.size == 0:
        raise ValueError(f"goal needs a non-empty 2-D favourability map [x, y], got shape {fav.shape}")
    if fav.max() <= 0:
        return None
    x, y = np.unravel_index(int(np.argmax(fav)), fav.shape)
    return int(x), int(y)


def goal_zone(goal_cell: tuple[int, int], map_size: tuple[int, int], size: tuple[int, int] = DEFAULT_WINDOW) -> Zone:
    """The zone of ``size`` whose north-west corner is ``goal_cell``, shifted (and shrunk if the map is
    smaller) to lie inside a ``map_size`` map."""
    width, height = map_size
    w, h = min(size[0], width), min(size[1], height)
    x = min(max(goal_cell[0], 0), width - w)
    y = min(max(goal_cell[1], 0), height - h)
    return ((int(x), int(y)), (int(w), int(h)))


def _check_map_size(map_size: Any) -> tuple[int, int] | None:
    """``map_size`` as (width, height) of ints >= 1, or ``None``."""
    if map_size is None:
        return None
    try:
        width, height = map_size
    except (TypeError, ValueError):
        raise ValueError(f"map_size must be (width, height), got {map_size!r}") from None
    if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1 for v in (width, height)):
        raise ValueError(f"map_size must be two ints >= 1 (width, height), got {map_size!r}")
    return int(width), int(height)


def _check_window(window: tuple[int, int]) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be (w, h), got {window!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"window (w, h) must be >= 1 in both dimensions, got {window!r}")
    return w, h


# --------------------------------------------------------------------------------------------------- problems


_PROBLEM_KINDS: dict[str, str] = {}  # kind -> description (register_problem_kind)
_SIM_KINDS: dict[str, SimKindSpec] = {}  # kind -> its spec (register_sim_kind)


@dataclass(frozen=True)
class SimKindSpec:
    """A kind of sim a scout builds, as :func:`register_sim_kind` (or a game's ``sim_kinds``) declares it.

    Attributes:
        kind: Its name (the pipeline's step 3 trains and scores leaders in the scouts' ``"leader"`` sims).
        schedules: The zone-schedule kinds (``none``, ``static``, ``trajectory``) a sim of this kind takes
            (``None``: any).
        description: One line for docs and errors.
    """

    kind: str
    schedules: tuple[str, ...] | None = None
    description: str = ""


def register_problem_kind(kind: str, description: str = "", *, override: bool = False) -> None:
    """Register a problem kind a strategist may set (:attr:`Problem.kind`), e.g. a game's own goal.

    Raises:
        ValueError: For an empty name, or one registered already (unless ``override``).
    """
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"a problem kind is a non-empty string, got {kind!r}")
    if kind in _PROBLEM_KINDS and not override:
        raise ValueError(f"problem kind {kind!r} is already registered; pass override=True to replace it")
    _PROBLEM_KINDS[kind] = description


def problem_kinds() -> list[str]:
    """The registered problem kinds, sorted."""
    return sorted(_PROBLEM_KINDS)


def register_sim_kind(
    kind: str, *, schedules: Sequence[str] | None = None, description: str = "", override: bool = False
) -> SimKindSpec:
    """Register a sim kind scouts may build (:attr:`SimSpec.kind`) for any game. A kind only one game builds
    may instead be declared by its game config (``sim_kinds``, see :func:`sim_kinds_of`).

    Args:
        kind: Its name.
        schedules: The zone-schedule kinds its sims take (``None``: any).
        description: One line.
        override: Replace a registered kind of that name.

    Raises:
        ValueError: For an empty name, an unknown schedule kind, or a kind registered already.
    """
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"a sim kind is a non-empty string, got {kind!r}")
    if kind in _SIM_KINDS and not override:
        raise ValueError(f"sim kind {kind!r} is already registered; pass override=True to replace it")
    spec = SimKindSpec(kind, _check_schedules(kind, schedules), description)
    _SIM_KINDS[kind] = spec
    return spec


def _check_schedules(kind: str, schedules: Sequence[str] | None) -> tuple[str, ...] | None:
    if schedules is None:
        return None
    allowed = ("none", "static", "trajectory")
    bad = [k for k in schedules if k not in allowed]
    if bad or isinstance(schedules, str):
        raise ValueError(
            f"sim kind {kind!r}: schedules must be zone-schedule kinds of {list(allowed)}, got {schedules!r}"
        )
    return tuple(schedules)


def sim_kinds_of(game: Any) -> dict[str, SimKindSpec]:
    """The sim kinds a sim of ``game`` may be: the registered ones and those its config class declares in a
    ``sim_kinds`` class attribute (names, or a mapping of name to the schedule kinds it takes)."""
    declared = getattr(type(game), "sim_kinds", None) or ()
    own: dict[str, SimKindSpec] = {}
    if isinstance(declared, Mapping):
        for name, schedules in declared.items():
            own[str(name)] = SimKindSpec(str(name), _check_schedules(str(name), schedules))
    else:
        own = {str(name): SimKindSpec(str(name)) for name in declared}
    return {**_SIM_KINDS, **own}


class Problem(StrictModel):
    """The problem a strategist sets from what it perceives, e.g. "move the team to the richest food region".

    Attributes:
        kind: The problem kind, one registered with :func:`register_problem_kind`; ``"reach_richest_food"``
            is the paper's.
        goal: The target cell (north-west corner of the richest window), or ``None`` when no food is known.
        goal_zone: The zone a leader should bring its followers to, or ``None``.
        window: The favourability window (w, h).
        food_in_goal: Known apple cells inside the goal's window.
        map_size: The map size (width, height) the problem was set on.
    """

    kind: str = "reach_richest_food"
    goal: tuple[int, int] | None = None
    goal_zone: Zone | None = None
    window: tuple[int, int] = DEFAULT_WINDOW
    food_in_goal: int = Field(0, ge=0)
    map_size: tuple[int, int] | None = None

    @field_validator("kind")
    @classmethod
    def _registered_kind(cls, kind: str) -> str:
        if kind not in _PROBLEM_KINDS:
            raise ValueError(
                f"unknown problem kind {kind!r}; registered: {', '.join(problem_kinds())} (register a game's own "
                "with ctma.roles.world.register_problem_kind)"
            )
        return kind


def define_problem(world_model: WorldModel, window: tuple[int, int] = DEFAULT_WINDOW) -> Problem:
    """The default problem: bring the team to the most favourable window of known food (see :func:`goal`)."""
    extent = world_model.extent()
    fav = favourability(world_model.food_map(*extent), window)
    target = goal(fav)
    if target is None:
        return Problem(window=window, map_size=extent)
    return Problem(
        goal=target,
        goal_zone=goal_zone(target, extent, window),
        window=window,
        food_in_goal=int(fav[target]),
        map_size=extent,
    )


# -------------------------------------------------------------------------------------------------- sim specs

SimKind = str
"""A sim's kind: one registered with :func:`register_sim_kind` or declared by its game (:func:`sim_kinds_of`)."""

register_problem_kind("reach_richest_food", "the paper's: move the team to the richest food region")
# The kinds the built-in scouts build (the Crossing's; any game's scouts may build them too): the pipeline's
# step 2 trains followers in the follower sims, step 3 leaders in the "leader" sim.
register_sim_kind("follower_static", schedules=["static"], description="followers learn to gather in a fixed zone")
register_sim_kind("follower_trajectory", schedules=["trajectory"], description="followers learn to follow a zone")
register_sim_kind(
    "follower_harvest",
    schedules=["trajectory"],
    description="the zone moves to the goal and parks there: followers follow, cross and harvest",
)
register_sim_kind("leader", schedules=["none"], description="a leader learns to move the zone to the goal")


class SimSpec(StrictModel):
    """One simplified training environment built by a scout from a world model.

    Attributes:
        kind: A registered kind (:func:`register_sim_kind`) or one its game declares (:func:`sim_kinds_of`).
            The built-in scouts' (the Crossing's): ``"follower_static"`` (followers learn to gather in a fixed
            zone), ``"follower_trajectory"`` (followers learn to follow a moving zone), ``"follower_harvest"``
            (on the perceived map, the zone moves to the goal and parks there: followers learn to follow,
            cross and harvest) or ``"leader"`` (a leader learns to move the zone; the schedule is ``none`` and
            the goal says where to go). A kind's registration says which zone schedules its sims take.
        name: A label, unique within one scout's output.
        config: The game of the sim (its map built only from what was perceived): a
            :class:`~ctma.games.crossing.config.CrossingConfig`, or any registered game's config
            (:data:`~ctma.sims.games.AnyGameConfig`).
        zones: The target-zone schedule (see :mod:`ctma.sims.zones`).
        episode_length: Steps per episode (equal to ``config.episode_length``).
        goal: The problem's goal cell, or ``None``.
        goal_zone: The problem's goal zone, or ``None``.
        description: One line for reports.
    """

    kind: SimKind
    name: str
    config: AnyGameConfig
    zones: ZoneScheduleConfig = Field(default_factory=ZoneScheduleConfig)
    episode_length: int = Field(..., ge=1)
    goal: tuple[int, int] | None = None
    goal_zone: Zone | None = None
    description: str = ""

    @model_validator(mode="after")
    def _consistent(self) -> SimSpec:
        if self.config.episode_length != self.episode_length:
            raise ValueError(
                f"episode_length {self.episode_length} differs from config.episode_length {self.config.episode_length}"
            )
        kinds = sim_kinds_of(self.config)
        if self.kind not in kinds:
            game = getattr(type(self.config), "vec_sim_id", type(self.config).__name__)
            raise ValueError(
                f"unknown sim kind {self.kind!r} for game {game!r}; known: {', '.join(sorted(kinds))} (register "
                "one with ctma.roles.world.register_sim_kind, or declare it in the game config's `sim_kinds`)"
            )
        grid = self.config.grid
        width, height = int(grid.width), int(grid.height)  # the protocol's map (MapLike): its size alone
        make_schedule(self.zones, map_size=(width, height))
        if self.goal is not None and not (0 <= self.goal[0] < width and 0 <= self.goal[1] < height):
            raise ValueError(f"goal {self.goal} is off the {width}x{height} map")
        if self.goal_zone is not None:
            check_zone(self.goal_zone, width, height, what="goal_zone")
        schedules = kinds[self.kind].schedules
        if schedules is not None and self.zones.kind not in schedules:
            if self.kind == "leader":
                raise ValueError("a leader sim's zone schedule must be 'none': the leader moves the zone")
            takes = " or ".join(repr(k) for k in schedules)
            raise ValueError(f"a {self.kind} sim needs a {takes} zone schedule")
        return self

    def schedule(self) -> Any:
        """The :class:`~ctma.sims.zones.ZoneSchedule` of :attr:`zones`, checked against the sim's map."""
        grid = self.config.grid
        return make_schedule(self.zones, map_size=(grid.width, grid.height))

    def make_env(self, num_envs: int = 1, **overrides: Any) -> Any:
        """The batched sim of this spec (:func:`~ctma.sims.protocol.make_vec_sim`), with its first zone set.

        Args:
            num_envs: Envs stepped together.
            **overrides: Config fields that replace the spec's (e.g. ``episode_length``).
        """
        config = type(self.config)(**{**self.config.model_dump(), **overrides}) if overrides else self.config
        env = make_vec_sim(config, num_envs)
        env.set_target_zone(self.schedule().zone_at(0))
        return env


def open_field(width: int, height: int, apples: Iterable[tuple[int, int]] = ()) -> str:
    """Map text of an empty ``width`` x ``height`` field, with apples at the given cells."""
    if width < 1 or height < 1:
        raise ValueError(f"a field needs width and height >= 1, got {width}x{height}")
    rows = [["."] * width for _ in range(height)]
    for x, y in apples:
        rows[y][x] = "O"
    return "\n".join("".join(row) for row in rows) + "\n"


def perceived_map(world_model: WorldModel, width: int | None = None, height: int | None = None) -> str:
    """Map text of what was perceived over the map (default :meth:`WorldModel.extent`): walls, apples and
    rivers where seen; unknown cells as floor."""
    if width is None or height is None:
        width, height = world_model.extent()
    state = world_model.layer("state", 0, 0, width, height)
    chars = np.full(state.shape, ".", dtype="<U1")
    chars[state == Cell.WALL] = "#"
    chars[state == Cell.APPLE] = "O"
    chars[state == Cell.RIVER] = "R"
    return "\n".join("".join(chars[:, y]) for y in range(height)) + "\n"


__all__ = [
    "DEFAULT_WINDOW",
    "FORMAT",
    "WALKABLE",
    "Cell",
    "CellBits",
    "Problem",
    "SimKind",
    "SimKindSpec",
    "SimSpec",
    "WorldModel",
    "default_cell_bits",
    "define_problem",
    "favourability",
    "game_cell_bits",
    "goal",
    "goal_zone",
    "open_field",
    "perceived_map",
    "problem_kinds",
    "register_problem_kind",
    "register_sim_kind",
    "sim_kinds_of",
]
