"""Deprecated import path of the paper's ``results`` module: it moved to :mod:`ctma.games.crossing.paper.results`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import results as _moved

sys.modules[__name__] = _moved
