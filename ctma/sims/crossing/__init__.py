"""Deprecated import path of the Crossing: the game moved to :mod:`ctma.games.crossing`.

``ctma.sims.crossing`` and its modules (``ctma.sims.crossing.config``, ``.engine``, ...) stay importable for code
written against earlier releases; each module is the same module object as its new home, and the package gives
the names of :mod:`ctma.games.crossing`.
"""

from typing import Any

from ctma.games import crossing as _moved


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)


__all__ = list(_moved.__all__)
