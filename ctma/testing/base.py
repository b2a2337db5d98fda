"""What every conformance check shares: its failure type, the test of one condition, and how a check reads a
game's steps without knowing the game."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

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


@contextmanager
def plugin_call(what: str) -> Iterator[None]:
    """Turn an exception raised by the plugin's code inside the block into a :class:`ConformanceError`.

    A plugin that crashes on a call the protocol makes does not conform; the message says which plugin, which
    call and what it raised, where a bare traceback would point into ctma. A
    :class:`~ctma.config.ConfigError` passes through unchanged: it is how a plugin refuses input it does not
    take (a scout given another game), the documented answer to bad input rather than a defect.
    """
    from ctma.config import ConfigError

    try:
        yield
    except (ConformanceError, ConfigError):
        raise
    except Exception as error:  # noqa: BLE001 (any crash of the plugin is the finding)
        raise ConformanceError(f"{what} raised {type(error).__name__}: {error}") from error


def call(what: str, function: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``function(*args, **kwargs)``, its exceptions reported as by :func:`plugin_call`."""
    with plugin_call(what):
        return function(*args, **kwargs)
    raise AssertionError("unreachable")  # pragma: no cover (for mypy: plugin_call re-raises)


def event_fields(events: Any) -> tuple[str, ...]:
    """The field names a game's step events declare, whatever type holds them.

    In order of preference: a ``FIELDS`` tuple (what ctma's own events declare and
    :func:`~ctma.roles.base.single_env_perception` reads), a dataclass's fields, a named tuple's fields, else
    the instance's public attributes that are not methods.
    """
    declared = getattr(events, "FIELDS", None)
    if isinstance(declared, (tuple, list)) and all(isinstance(name, str) for name in declared):
        return tuple(declared)
    if dataclasses.is_dataclass(events) and not isinstance(events, type):
        return tuple(field.name for field in dataclasses.fields(events))
    named = getattr(events, "_fields", None)
    if isinstance(named, tuple):
        return tuple(str(name) for name in named)
    return tuple(
        name for name, value in sorted(vars(events).items()) if not name.startswith("_") and not callable(value)
    ) if hasattr(events, "__dict__") else ()


def env_row(events: Any, env: int) -> Any:
    """The events of one env (the env axis dropped), of the events' own type where it rebuilds from its fields.

    That is how one env's step is handed to a culture or a single-episode leader (``(N,)`` arrays).
    """
    fields = event_fields(events)
    row = {name: np.asarray(getattr(events, name))[env] for name in fields}
    try:
        return type(events)(**row)
    except TypeError:  # a type that does not rebuild from its fields by keyword: the fields alone
        return SimpleNamespace(**row)


def copy_events(events: Any) -> dict[str, np.ndarray]:
    """A copy of every declared field of ``events`` (to tell later whether someone changed them)."""
    return {name: np.array(getattr(events, name), copy=True) for name in event_fields(events)}


def action_count(*sources: Any) -> int:
    """The number of actions a game takes (a step takes ints ``0..A-1``): the first ``num_actions`` that one of
    ``sources`` (a sim, its game config) declares.

    Raises:
        ConformanceError: If none declares an int ``num_actions`` >= 1 (every
            :class:`~ctma.sims.protocol.GameConfig` declares its own; the library has no default).
    """
    for source in sources:
        value = getattr(source, "num_actions", None)
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1:
            return int(value)
    names = " nor ".join(type(source).__name__ for source in sources)
    raise ConformanceError(f"{names} declares no num_actions (actions per agent; see ctma.sims.protocol.GameConfig)")
