"""What every conformance check shares: its failure type and the test of one condition."""

from __future__ import annotations

from typing import Any

import numpy as np


class ConformanceError(AssertionError):
    """A plugin does not conform; the message names the plugin and what it got wrong."""


def require(condition: object, message: str) -> None:
    """Raise :class:`ConformanceError` with ``message`` unless ``condition`` holds.

    A function rather than ``assert``: the checks must also fail under ``python -O`` and outside pytest's
    assertion rewriting.
    """
    if not condition:
        raise ConformanceError(message)


def require_equal(actual: Any, expected: Any, message: str) -> None:
    """Raise :class:`ConformanceError` with ``message`` (and numpy's report) unless the arrays are equal."""
    try:
        np.testing.assert_array_equal(actual, expected)
    except AssertionError as error:
        raise ConformanceError(f"{message}\n{error}") from None
