"""One small registry for every plugin kind: sims, cultures and roles, and what the commands serve.

Entries are registered under a namespace (``"sim"``, ``"culture"``, ``"scout"``, ...) and an id such as
``"crossing-v0"``. An entry is any callable (a class or a factory function) plus default keyword arguments;
:func:`make` calls it with the defaults updated by the caller's overrides.

Four kinds hold what a game brings to the command line, each with its ``register_*`` function: training presets
(``ctma presets``, ``ctma train preset:NAME``), shipped teams (``ctma evaluate pretrained:NAME``), demo pipelines
(``ctma demo``) and reproductions (``ctma reproduce``). The commands look them up here, so a plugin's entries
are served exactly like the built-in game's.

Example:
    >>> from ctma import registry
    >>> registry.register("sim", "my-game-v0", MyGameEnv, size=10)   # doctest: +SKIP
    >>> env = registry.make("sim", "my-game-v0", size=12)            # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol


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


def entries(namespace: str) -> list[Spec]:
    """The entries of ``namespace`` in the order they were registered (a game's own order, e.g. its paper's)."""
    _ensure_builtins()
    return list(_REGISTRY.get(namespace, {}).values())


def registered(namespace: str, id: str) -> Spec | None:
    """The :class:`Spec` registered under ``namespace``/``id`` so far, or ``None``; imports no plugin.

    The lookups above import the declared plugins first; this one reads only what is registered already, for
    code that runs while a plugin is being imported (a registration checking the entries before it), where a
    lookup would start importing the other plugins from inside that import. It never calls the entry point.
    """
    return _REGISTRY.get(namespace, {}).get(id)


# ------------------------------------------------------------- what the commands serve (presets, teams, ...)

PRESET = "preset"
"""Training presets: each entry returns the mapping of a ``ctma train`` config (what its YAML file holds)."""
TEAM = "team"
"""Shipped teams: each entry returns the team directory (``team.json`` and its networks), ``pretrained:NAME``."""
DEMO = "demo"
"""Demo pipelines: each entry returns a :class:`Demo`, what ``ctma demo`` runs."""
REPRODUCTION = "reproduction"
"""Reproductions: each entry returns a :class:`Reproduction`, the grid ``ctma reproduce`` trains."""


@dataclass(frozen=True)
class Demo:
    """A demo pipeline: its config file, the game it plays and the shipped teams shown after it.

    Attributes:
        config: The pipeline config file (YAML) ``ctma demo`` runs.
        game: The ``vec_sim_id`` of the game it plays: ``ctma demo`` without a name runs the default game's.
        showcase: Shipped team names (:data:`TEAM` ids) evaluated beside the pipeline's team, the first one drawn.
    """

    config: Path
    game: str
    showcase: tuple[str, ...] = ()


class Reproduce(Protocol):
    """A reproduction's grid: trains presets x seeds into ``out`` and returns the report's path.

    ``ctma reproduce`` calls it with its options as keywords (``presets``, ``seeds``, ``overrides``,
    ``episodes``, ``checkpoint_every``, ``until``, ``eval_episodes``, ``backend``, ``jobs``, ``address``,
    ``device``, ``gpus_per_task``, ``report_only``, ``progress``); it checks its own names (experiments,
    presets) and raises a one-line ``ConfigError`` for an unknown one, before anything is written.
    """

    def __call__(self, out: str | Path, experiments: Sequence[str] | None = None, **options: Any) -> Path: ...


@dataclass(frozen=True)
class Reproduction:
    """A reproduction: the grid ``ctma reproduce`` trains, the game it plays and its named experiments.

    Attributes:
        run: Trains the grid and writes its report (:class:`Reproduce`).
        game: The ``vec_sim_id`` of the game: ``ctma reproduce`` without ``--of`` runs the default game's.
        experiments: The names ``--experiments`` takes (each a named set of presets).
    """

    run: Reproduce
    game: str
    experiments: tuple[str, ...] = ()


def register_preset(
    id: str, data: Callable[[], Mapping[str, Any]], *, description: str = "", override: bool = False
) -> Spec:
    """Register a training preset: ``ctma train preset:ID`` trains the config ``data()`` returns.

    Args:
        id: The preset's name.
        data: Returns the config's mapping (a ``ctma train`` YAML file's content), called on each use.
        description: The line ``ctma presets`` prints after the name.
        override: Replace a preset of the same name.
    """
    return register(PRESET, id, data, description=description, override=override)


def register_team(id: str, folder: Callable[[], Any], *, description: str = "", override: bool = False) -> Spec:
    """Register a shipped team: ``ctma evaluate pretrained:ID`` evaluates the team directory ``folder()`` returns.

    Args:
        id: The team's name.
        folder: Returns the team directory (``team.json`` and the tensor files it names): a path, or package
            data such as ``importlib.resources.files("my_game") / "teams" / "mine"``.
        description: One line for listings.
        override: Replace a team of the same name.
    """
    return register(TEAM, id, folder, description=description, override=override)


def register_demo(
    id: str,
    config: Callable[[], Any],
    *,
    game: str,
    showcase: Sequence[str] = (),
    description: str = "",
    override: bool = False,
) -> Spec:
    """Register a demo pipeline: ``ctma demo ID`` (or ``ctma demo`` for the default game's) runs it.

    Args:
        id: The demo's name.
        config: Returns the pipeline config file: a path, or package data (``importlib.resources``).
        game: The ``vec_sim_id`` of the game it plays.
        showcase: Shipped teams (:func:`register_team` ids) evaluated beside the pipeline's team afterwards.
        description: One line for listings.
        override: Replace a demo of the same name.
    """
    names = _names("showcase", showcase, f"demo {id!r}")

    def demo() -> Demo:
        return Demo(config=Path(str(config())), game=game, showcase=names)

    return register(DEMO, id, demo, description=description, override=override)


def register_reproduction(
    id: str,
    run: Reproduce,
    *,
    game: str,
    experiments: Sequence[str] = (),
    description: str = "",
    override: bool = False,
) -> Spec:
    """Register a reproduction: ``ctma reproduce --of ID`` (or ``ctma reproduce`` for the default game's) runs it.

    Args:
        id: The reproduction's name.
        run: Trains the grid and writes its report (see :class:`Reproduce`).
        game: The ``vec_sim_id`` of the game it trains.
        experiments: The names its ``--experiments`` takes.
        description: One line for listings.
        override: Replace a reproduction of the same name.
    """
    record = Reproduction(run=run, game=game, experiments=_names("experiments", experiments, f"reproduction {id!r}"))
    return register(REPRODUCTION, id, lambda: record, description=description, override=override)


def _names(argument: str, names: Sequence[str], owner: str) -> tuple[str, ...]:
    """``names`` as a tuple of non-empty strings; a bare string (whose letters a tuple would take as names) or
    anything else is refused in one line, naming ``owner`` and the argument."""
    if isinstance(names, str):
        raise TypeError(f"{owner}: {argument} must be a list of names, e.g. [{names!r}], not the string {names!r}")
    if not all(isinstance(name, str) and name for name in names):
        raise TypeError(f"{owner}: {argument} must be a list of non-empty strings, got {list(names)!r}")
    return tuple(names)


KIND_NAMES = {PRESET: "preset", TEAM: "shipped team", DEMO: "demo", REPRODUCTION: "reproduction"}
"""How errors name each kind's entries."""


def lookup(namespace: str, id: str, *, prefix: str = "") -> Spec:
    """The entry ``id`` of one of the kinds above, or a one-line error listing the registered ones.

    Args:
        namespace: :data:`PRESET`, :data:`TEAM`, :data:`DEMO` or :data:`REPRODUCTION`.
        id: The name asked for.
        prefix: How the command line writes a name (``"pretrained:"`` for teams), used in the message.

    Raises:
        ConfigError: ``unknown <kind> '<prefix><id>'; registered <kind>s: ...`` (in registration order).
    """
    from ctma.config import ConfigError

    table = {spec.id: spec for spec in entries(namespace)}
    if id not in table:
        kind = KIND_NAMES.get(namespace, namespace)
        known = ", ".join(prefix + name for name in table) or "none"
        raise ConfigError(f"unknown {kind} {prefix + id!r}; registered {kind}s: {known}")
    return table[id]


def for_game(namespace: str, game: str) -> Spec:
    """The first :data:`DEMO` or :data:`REPRODUCTION` entry registered for the game ``game`` (a ``vec_sim_id``).

    The game's own plugin registers before the ones a command line loads (``ctma --plugin``), so a plugin's
    extra demo of that game is run by name and never replaces the game's own.

    Raises:
        ConfigError: If no entry is for that game, naming the registered ones and how to choose one.
    """
    from ctma.config import ConfigError

    every = entries(namespace)
    for spec in every:
        if spec.entry_point().game == game:
            return spec
    kind = KIND_NAMES.get(namespace, namespace)
    known = ", ".join(f"{spec.id} ({spec.entry_point().game})" for spec in every) or "none"
    raise ConfigError(f"no {kind} is registered for the default game {game!r}: name one (registered {kind}s: {known})")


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
