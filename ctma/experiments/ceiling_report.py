"""Deprecated import path of the Crossing's ``ceiling_report`` module: it moved to
:mod:`ctma.games.crossing.ceiling_report`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing import ceiling_report as _moved

sys.modules[__name__] = _moved
