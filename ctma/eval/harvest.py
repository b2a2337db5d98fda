"""Deprecated import path of the Crossing's ``harvest`` module: it moved to :mod:`ctma.games.crossing.harvest`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing import harvest as _moved

sys.modules[__name__] = _moved
