"""Deprecated import path of the Crossing scouts' ``base`` module: it moved to :mod:`ctma.games.crossing.scouts.base`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.scouts import base as _moved

sys.modules[__name__] = _moved
