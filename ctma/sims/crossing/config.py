"""Deprecated import path of the Crossing's ``config`` module: it moved to :mod:`ctma.games.crossing.config`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import config as _moved

sys.modules[__name__] = _moved
