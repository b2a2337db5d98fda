"""Deprecated import path of the Crossing's ``training`` module (master policy's training): it moved to
:mod:`ctma.games.crossing.strategist.training`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.strategist import training as _moved

sys.modules[__name__] = _moved
