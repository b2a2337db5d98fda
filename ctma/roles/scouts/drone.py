"""Deprecated import path of the Crossing scouts' ``drone`` module: it moved to :mod:`ctma.games.crossing.scouts.drone`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.scouts import drone as _moved

sys.modules[__name__] = _moved
