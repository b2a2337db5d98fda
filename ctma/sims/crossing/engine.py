"""Deprecated import path of the Crossing's ``engine`` module: it moved to :mod:`ctma.games.crossing.engine`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import engine as _moved

sys.modules[__name__] = _moved
