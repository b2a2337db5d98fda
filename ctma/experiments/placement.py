"""Deprecated import path of the paper's ``placement`` module: it moved to :mod:`ctma.games.crossing.paper.placement`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import placement as _moved

sys.modules[__name__] = _moved
