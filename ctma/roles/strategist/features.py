"""Deprecated import path of the Crossing's ``features`` module (strategist features): it moved to
:mod:`ctma.games.crossing.strategist.features`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.strategist import features as _moved

sys.modules[__name__] = _moved
