"""Deprecated import path of the Crossing scouts' ``sims`` module: it moved to :mod:`ctma.games.crossing.scouts.sims`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.scouts import sims as _moved

sys.modules[__name__] = _moved
