"""One small registry for every plugin kind: sims, cultures and roles.

Entries are registered under a namespace (``"sim"``, ``"culture"``, ``"scout"``, ...) and an id such as
``"crossing-v0"``. An entry is any callable (a class or a factory function) plus default keyword arguments;
:func:`make` calls it with the defaults updated by the caller's overrides.

Example:
    >>> from ctma import registry
    >>> registry.register("sim", "my-game-v0", MyGameEnv, size=10)   # doctest: +SKIP
    >>> env = registry.make("sim", "my-game-v0", size=12)            # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Spec:
    """A registered entry: what to call and with which default keyword arguments."""

    namespace: str
    id: str
    entry_point: Callable[..., Any]
    kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    def make(self, **overrides: Any) -> Any:
        """Build the entry with its defaults updated by ``overrides``."""
        return self.entry_point(**{**self.kwargs, **overrides})


_REGISTRY: dict[str, dict[str, Spec]] = {}


def register(
    namespace: str,
    id: str,
    entry_point: Callable[..., Any],
    *,
    description: str = "",
    override: bool = False,
    **kwargs: Any,
) -> Spec:
    """Register ``entry_point`` under ``namespace``/``id``.

    Args:
        namespace: The plugin kind, e.g. ``"sim"``, ``"culture"``, ``"scout"``, ``"leader"``.
        id: The entry's id, unique within the namespace.
        entry_point: A class or factory function.
        description: One line shown by listings and error messages.
        override: Replace an existing entry instead of raising.
        **kwargs: Default keyword arguments passed to ``entry_point``.

    Returns:
        The stored :class:`Spec`.

    Raises:
        ValueError: If the id is already registered and ``override`` is false, or is not a safe name
            (:func:`ctma.config.check_safe_name`: a role's id names its files when it has no ``name``).
    """
    from ctma.config import check_safe_name

    check_safe_name(id, f"{namespace} id")
    table = _REGISTRY.setdefault(namespace, {})
    if id in table and not override:
        raise ValueError(f"{namespace} id {id!r} is already registered; pass override=True to replace it")
    spec = Spec(namespace, id, entry_point, dict(kwargs), description)
    table[id] = spec
    return spec


def spec(namespace: str, id: str) -> Spec:
    """Return the :class:`Spec` registered under ``namespace``/``id``.

    Raises:
        KeyError: Naming the unknown id and listing the registered ones.
    """
    _ensure_builtins()
    table = _REGISTRY.get(namespace, {})
    if id not in table:
        known = ", ".join(sorted(table)) or "none"
        raise KeyError(f"unknown {namespace} id {id!r}; registered {namespace} ids: {known}")
    return table[id]


def make(namespace: str, id: str, **overrides: Any) -> Any:
    """Build the entry registered under ``namespace``/``id`` with ``overrides``."""
    return spec(namespace, id).make(**overrides)


def ids(namespace: str) -> list[str]:
    """The sorted ids registered in ``namespace``."""
    _ensure_builtins()
    return sorted(_REGISTRY.get(namespace, {}))


def namespaces() -> list[str]:
    """The namespaces that hold at least one entry."""
    _ensure_builtins()
    return sorted(ns for ns, table in _REGISTRY.items() if table)


PLUGIN_GROUP = "ctma.plugins"
"""The entry-point group of installed plugin packages: each entry names a module whose import registers it."""

_PLUGIN_MODULES: list[str] = []
_LOADED: set[str] = set()


def add_plugin_modules(*modules: str) -> None:
    """Declare modules whose import registers entries; they are imported on the first lookup, not now.

    The registry sits at the bottom of the library and names no module above it: the top-level package
    (:mod:`ctma.plugins`) declares ctma's own sims, cultures and roles this way, and an installed package
    declares its plugins as entry points of the group :data:`PLUGIN_GROUP`::

        [project.entry-points."ctma.plugins"]
        my_game = "my_package.game"
    """
    for module in modules:
        if module not in _PLUGIN_MODULES:
            _PLUGIN_MODULES.append(module)


def _ensure_builtins() -> None:
    """Import the declared plugin modules and the installed entry points not imported yet (lazily, on the
    first lookup, so that importing the registry never imports the layers above it)."""
    import importlib

    pending = [m for m in _PLUGIN_MODULES if m not in _LOADED]
    if not _LOADED:
        from importlib.metadata import entry_points

        pending += [e.value for e in entry_points(group=PLUGIN_GROUP) if e.value not in _PLUGIN_MODULES]
    for module in pending:
        _LOADED.add(module)
        importlib.import_module(module)
