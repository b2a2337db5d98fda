"""Deprecated import path of the Crossing's ``ceiling`` module: it moved to :mod:`ctma.games.crossing.ceiling`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing import ceiling as _moved

sys.modules[__name__] = _moved
