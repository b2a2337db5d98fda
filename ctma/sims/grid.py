"""ASCII grid maps shared by grid games: parsing, validation and padding.

A map is text, one line per row. Arrays are indexed ``[x, y]``: x is the column (0 at the west edge, growing
east) and y is the row (0 at the north edge, growing south), as in the Crossing's original implementation.

Characters:
    ``.``  empty floor
    ``O``  an apple (food)
    ``#``  a wall
    ``R``  river (walkable; an optional per-step penalty)
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

EMPTY, APPLE, WALL, RIVER = ".", "O", "#", "R"
MAP_CHARS = {EMPTY: "empty", APPLE: "apple", WALL: "wall", RIVER: "river"}


class MapError(ValueError):
    """A map is malformed; the message says where and what is allowed."""


@dataclass(frozen=True)
class GridMap:
    """A parsed map in map coordinates (arrays indexed ``[x, y]``).

    Attributes:
        name: Where the map came from (a shipped name, a file path, or ``"<string>"``).
        width: Number of columns (x extent).
        height: Number of rows (y extent).
        apples: Boolean (width, height): cells that start with an apple.
        walls: Boolean (width, height): wall cells inside the map (the border ring is added by the games).
        rivers: Boolean (width, height): river cells.
    """

    name: str
    width: int
    height: int
    apples: np.ndarray
    walls: np.ndarray
    rivers: np.ndarray

    @property
    def apple_cells(self) -> list[tuple[int, int]]:
        """Apple cells as (x, y), in x-major order (the order the games index apples)."""
        return [(int(x), int(y)) for x, y in np.argwhere(self.apples)]

    def inside(self, x: int, y: int) -> bool:
        """Whether map cell (x, y) lies inside the map."""
        return 0 <= x < self.width and 0 <= y < self.height

    def to_text(self) -> str:
        """The map back as ASCII text."""
        rows = []
        for y in range(self.height):
            row = []
            for x in range(self.width):
                if self.walls[x, y]:
                    row.append(WALL)
                elif self.apples[x, y]:
                    row.append(APPLE)
                elif self.rivers[x, y]:
                    row.append(RIVER)
                else:
                    row.append(EMPTY)
            rows.append("".join(row))
        return "\n".join(rows) + "\n"


def shipped_maps() -> list[str]:
    """Names of the maps that ship with ctma (e.g. ``"food_d37"``)."""
    folder = resources.files("ctma.games.crossing") / "maps"
    return sorted(p.name[:-4] for p in folder.iterdir() if p.name.endswith(".txt"))


def load_map(source: str) -> GridMap:
    """Load a map from a shipped name, a path to an ASCII file, or the map text itself.

    Args:
        source: ``"food_d37"`` (a shipped map), a file path, or text containing at least one newline.

    Raises:
        MapError: If the map cannot be found or is malformed.
    """
    if "\n" in source:
        return parse_map(source, name="<string>")
    shipped = resources.files("ctma.games.crossing") / "maps" / f"{source}.txt"
    if shipped.is_file():
        return parse_map(shipped.read_text(), name=source)
    path = Path(source)
    if path.is_file():
        return parse_map(path.read_text(), name=str(path))
    raise MapError(
        f"map {source!r} is neither a shipped map ({', '.join(shipped_maps())}), an existing file, "
        "nor map text (text must contain newlines)"
    )


def parse_map(text: str, name: str = "<string>") -> GridMap:
    """Parse ASCII map text (see the module docstring for the characters).

    Raises:
        MapError: On an empty map, ragged rows or unknown characters, naming the row and column.
    """
    lines = [line.rstrip("\r") for line in text.split("\n")]
    while lines and not lines[-1].strip():
        lines.pop()
    while lines and not lines[0].strip():
        lines.pop(0)
    if not lines:
        raise MapError(f"map {name}: it is empty")
    width = len(lines[0])
    for y, line in enumerate(lines):
        if len(line) != width:
            raise MapError(
                f"map {name}: row {y} has {len(line)} characters, row 0 has {width} (rows must be equal)"
            )
        for x, char in enumerate(line):
            if char not in MAP_CHARS:
                allowed = ", ".join(f"{c!r} ({what})" for c, what in MAP_CHARS.items())
                raise MapError(f"map {name}: unknown character {char!r} at x={x}, y={y}; allowed: {allowed}")
    grid = np.array([list(line) for line in lines]).T  # [x, y]
    return GridMap(
        name=name,
        width=width,
        height=len(lines),
        apples=grid == APPLE,
        walls=grid == WALL,
        rivers=grid == RIVER,
    )


def reachable(walls: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Bool [x, y]: the cells 4-connected to ``start`` through non-wall cells (``start`` included).

    The same as :func:`ctma.sims.paths.reachable`, which holds the search.
    """
    # Imported here: ctma.sims.paths builds on the zone module, whose game config imports this module.
    from ctma.sims.paths import reachable as search

    return search(walls, start)
