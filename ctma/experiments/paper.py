"""Deprecated import path of the paper's ``paper`` module: it moved to :mod:`ctma.games.crossing.paper.presets`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import presets as _moved

sys.modules[__name__] = _moved
