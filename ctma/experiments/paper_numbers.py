"""Deprecated import path of the paper's ``paper_numbers`` module: it moved to :mod:`ctma.games.crossing.paper.numbers`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.paper import numbers as _moved

sys.modules[__name__] = _moved
