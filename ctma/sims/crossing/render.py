"""Deprecated import path of the Crossing's ``render`` module: it moved to :mod:`ctma.games.crossing.render`.

The old path stays importable and is the same module object, so ``isinstance`` checks and registrations agree.
"""

import sys

from ctma.games.crossing import render as _moved

sys.modules[__name__] = _moved
