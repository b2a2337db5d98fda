"""Deprecated import path of the Crossing's ``types`` module: it moved to :mod:`ctma.games.crossing.types`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import types as _moved

sys.modules[__name__] = _moved
