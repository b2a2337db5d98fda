"""Deprecated import path of the paper's ``reproduce`` module: it moved to :mod:`ctma.games.crossing.paper.reproduce`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import reproduce as _moved

sys.modules[__name__] = _moved
