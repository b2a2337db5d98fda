"""Deprecated import path of the Crossing's ``planners`` module: it moved to :mod:`ctma.games.crossing.planners`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing import planners as _moved

sys.modules[__name__] = _moved
