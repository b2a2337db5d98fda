"""Deprecated import path of the Crossing's ``rehearsal`` module (rehearsal strategist): it moved to
:mod:`ctma.games.crossing.strategist.rehearsal`.

The old path stays importable and is the same module object.
"""

import sys

from ctma.games.crossing.strategist import rehearsal as _moved

sys.modules[__name__] = _moved
