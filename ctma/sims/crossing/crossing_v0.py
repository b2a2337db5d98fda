"""Deprecated import path of the Crossing's ``crossing_v0`` module: it moved to :mod:`ctma.games.crossing.crossing_v0`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import crossing_v0 as _moved

sys.modules[__name__] = _moved
