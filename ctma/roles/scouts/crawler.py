"""Deprecated import path of the Crossing scouts' ``crawler`` module: it moved to
:mod:`ctma.games.crossing.scouts.crawler`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.scouts import crawler as _moved

sys.modules[__name__] = _moved
