"""Deprecated import path of the Crossing's ``payoffs`` module (payoff tables): it moved to
:mod:`ctma.games.crossing.strategist.payoffs`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.strategist import payoffs as _moved

sys.modules[__name__] = _moved
