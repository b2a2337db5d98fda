"""Deprecated import path of the paper's ``tables`` module: it moved to :mod:`ctma.games.crossing.paper.tables`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import tables as _moved

sys.modules[__name__] = _moved
