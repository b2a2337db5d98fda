"""Deprecated import path of the Crossing's ``reference`` module: it moved to :mod:`ctma.games.crossing.reference`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import reference as _moved

sys.modules[__name__] = _moved
