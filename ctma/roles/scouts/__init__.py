"""Deprecated import path of the Crossing's scouts: they moved to :mod:`ctma.games.crossing.scouts`.

``ctma.roles.scouts`` and its modules stay importable for code written against earlier releases; each module is
the same module object as its new home, and the package gives the names of :mod:`ctma.games.crossing.scouts`.
"""

from typing import Any

from ctma.games.crossing import scouts as _moved


def __getattr__(name: str) -> Any:
    return getattr(_moved, name)


__all__ = list(_moved.__all__)
