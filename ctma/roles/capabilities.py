"""What a role needs from a game, what a game offers, and the check that pairs them before step 1.

A *capability* is a named thing a game offers beyond the sim protocol (:mod:`ctma.sims.protocol`), or the
protocol's map. A role declares the capabilities it needs (:attr:`ctma.roles.base.Role.requires`, or
:meth:`~ctma.roles.base.Role.requirements` when they depend on its config); a game config declares the ones it
offers in a class attribute ``capabilities``::

    class MyGameConfig(StrictModel):
        vec_sim_id: ClassVar[str] = "my-game-v0"
        capabilities: ClassVar[frozenset[str]] = frozenset({"my-terrain"})   # beyond the protocol

    @register_role("scout", "surveyor")
    class Surveyor(Scout):
        requires = frozenset({"grid", "my-terrain"})

A game that declares nothing offers nothing beyond the protocol (its ``grid`` counts as :data:`GRID`); a role
that declares nothing needs nothing. :func:`check_pairing` refuses a role whose needs a game lacks, in one line
that names the role, the missing capability and the registered roles of the same kind that would work.
:data:`CAPABILITIES` is the vocabulary of ctma's built-ins; a plugin may name capabilities of its own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from ctma import registry
from ctma.config import ConfigError

GRID = "grid"
"""The protocol's map: ``config.grid`` (size, walls, food cells) and the agents' spawn cells."""
CROSSING_OBSERVATIONS = "crossing-observations"
"""The Crossing's observations and cells (packed layers food, us, them, walls, rivers, banned, target zone)."""
CROSSING_VARIANTS = "crossing-variants"
"""Crossing maps of the game (variants, a perceived map's game) can be generated and played."""
PAPER_TRAJECTORIES = "paper-trajectories"
"""The paper's trajectories T1..T8 and static zones lie on the game's map."""

CAPABILITIES: dict[str, str] = {
    GRID: "a discrete grid map: the game config's `grid` (width, height, walls, food cells) and spawn cells, "
    "as the sim protocol's GameConfig has them (every game whose config has a `grid` offers it)",
    CROSSING_OBSERVATIONS: "observations and cells in the Crossing's layout: packed egocentric views "
    "(E, N, W, D) whose bit k is layer k of food, us, them, walls, rivers, banned zone, target zone, agents "
    "with orientations, the Crossing's engine to read cells from",
    CROSSING_VARIANTS: "Crossing maps of the game can be generated and played: the variant families a master "
    "policy trains on, the game of a perceived map a rehearsal plays",
    PAPER_TRAJECTORIES: "the paper's trajectories T1..T8 and static zones lie on the game's map (its 60x20 "
    "layout): the paper's evaluation protocol and its preset leaders",
}
"""The capabilities ctma's built-in roles need, each with what a game must give for it."""

Requirements = Mapping[str, str]
"""A role's needs: each capability, with the part of the role that needs it ("" for the role itself)."""


def game_capabilities(game: Any) -> frozenset[str]:
    """What a game config offers: the capabilities its class declares, and :data:`GRID` when it has a map.

    Args:
        game: A game config (a :class:`~ctma.sims.protocol.GameConfig`).
    """
    declared = getattr(type(game), "capabilities", ())
    if isinstance(declared, str):  # a single name, not its letters
        declared = (declared,)
    offered = set(declared)
    if _has_grid(game):
        offered.add(GRID)
    return frozenset(offered)


def _has_grid(game: Any) -> bool:
    """Whether ``game`` has a protocol map (a ``grid`` with ``width``, ``height`` and ``walls``)."""
    try:
        grid = getattr(game, "grid", None)
    except (AttributeError, TypeError, ValueError):  # a map that cannot be read is no map
        return False
    return grid is not None and all(hasattr(grid, name) for name in ("width", "height", "walls"))


def game_name(game: Any) -> str:
    """How a message names a game: its batched sim's id."""
    return str(getattr(type(game), "vec_sim_id", type(game).__name__))


def role_requirements(role: Any) -> dict[str, str]:
    """A role's needs (:meth:`~ctma.roles.base.Role.requirements`; a role object without it needs nothing)."""
    needs = getattr(role, "requirements", None)
    return dict(needs()) if callable(needs) else {}


def describe(capability: str) -> str:
    """``'name' (what it means)`` for a capability of the vocabulary, ``'name'`` for a plugin's own."""
    meaning = CAPABILITIES.get(capability)
    return f"{capability!r} ({meaning.split(':')[0]})" if meaning else repr(capability)


def working_ids(
    kind: str, offered: Iterable[str], make: Callable[[str, str], Any], *, configured: bool = False
) -> list[str]:
    """The registered ids of ``kind`` whose roles, built from their defaults, need nothing beyond ``offered``.

    Args:
        kind: The role kind.
        offered: What the game offers.
        make: Builds a role by ``(kind, id)`` from its defaults (:func:`ctma.roles.base.make_role`); an id that
            does not build from its defaults (it has required fields) is judged by its class's ``requires``.
        configured: Instead, the ids that need more only through their default params (their class's own
            ``requires`` is offered): they work with other params (e.g. other candidates).
    """
    offered = set(offered)
    working = []
    for role_id in registry.ids(kind):
        own = set(getattr(registry.spec(kind, role_id).entry_point, "requires", ()))
        try:
            needs = set(role_requirements(make(kind, role_id)))
        except (ConfigError, ValueError, TypeError, KeyError):
            needs = own
        if (needs <= offered) != configured and (not configured or own <= offered):
            working.append(role_id)
    return working


def working_line(kind: str, offered: Iterable[str], make: Callable[[str, str], Any], but: str = "") -> str:
    """``"<kind>s that work with it: a, b"``, or, when none does as it is, those that would with other params."""
    offered = set(offered)
    working = [i for i in working_ids(kind, offered, make) if i != but]
    if working:
        return f"{kind}s that work with it: {', '.join(working)}"
    others = working_ids(kind, offered, make, configured=True)  # the refused one too: other params may do
    if others:
        return f"no {kind} works with it from its defaults; with other params: {', '.join(others)}"
    return f"{kind}s that work with it: none registered (register one of your own)"


def missing(role: Any, game: Any) -> dict[str, str]:
    """The capabilities ``role`` needs that ``game`` does not offer, each with the part that needs it."""
    offered = game_capabilities(game)
    return {cap: part for cap, part in role_requirements(role).items() if cap not in offered}


def check_pairing(
    where: str, kind: str, role_id: str, label: str, role: Any, game: Any, make: Callable[[str, str], Any]
) -> None:
    """Refuse ``role`` on ``game`` when it needs a capability the game lacks, in one line.

    Args:
        where: The config key of the role (``"followers.0"``).
        kind: The role kind.
        role_id: The id the role is registered under (one class may hold several, as ``paper-T8``).
        label: The role's name among the candidates.
        role: The built role.
        game: The game config.
        make: Builds a role by ``(kind, id)`` from its defaults (for the list of those that would work).

    Raises:
        ConfigError: ``followers.0: follower 'x' (id reinforce) needs 'paper-trajectories' (...), which game
            'my-game-v0' does not offer (it offers: grid); followers that work with it: none, ...``.
    """
    lacking = missing(role, game)
    if not lacking:
        return
    needs = ", ".join(
        describe(cap) + (f" for {part}" if part else "") for cap, part in sorted(lacking.items())
    )
    offered = sorted(game_capabilities(game))
    raise ConfigError(
        f"{where}: {kind} {label!r} (id {role_id}) needs {needs}, which game {game_name(game)!r} does not "
        f"offer (it offers: {', '.join(offered) or 'nothing beyond the sim protocol'}); "
        f"{working_line(kind, offered, make, but=role_id)}"
    )


# ---------------------------------------------------------------------- the table of docs/extending.md


def capability_table(kinds: Iterable[str] = ("scout", "follower", "leader", "strategist"),
                     make: Callable[[str, str], Any] | None = None) -> str:
    """The markdown table of every built-in role (an id registered by a ``ctma.`` module) and what it needs
    from a game, built from their declarations (docs/extending.md holds it; a test compares the two).

    Args:
        kinds: The role kinds, in the table's order.
        make: Builds a role by ``(kind, id)`` from its defaults (default :func:`ctma.roles.base.make_role`).
    """
    from ctma.roles.base import make_role

    build = make or make_role
    lines = ["| kind | id | needs from the game | works with any grid game |", "|---|---|---|---|"]
    for kind in kinds:
        for role_id in registry.ids(kind):
            entry = registry.spec(kind, role_id).entry_point
            if not str(getattr(entry, "__module__", "")).startswith("ctma."):
                continue  # a plugin's role: not a built-in
            try:
                needs = role_requirements(build(kind, role_id))
            except (ConfigError, ValueError, TypeError, KeyError):
                needs = dict.fromkeys(getattr(entry, "requires", ()), "")
            listed = ", ".join(f"`{cap}`" + (f" ({part})" if part else "") for cap, part in sorted(needs.items()))
            anywhere = "yes" if set(needs) <= {GRID} else "no"
            lines.append(f"| {kind} | `{role_id}` | {listed or 'nothing'} | {anywhere} |")
    return "\n".join(lines)


def doc_block() -> str:
    """What docs/extending.md holds between its capability-table markers: the vocabulary, then the roles."""
    return vocabulary_table() + "\n\n" + capability_table()


def vocabulary_table() -> str:
    """The markdown table of :data:`CAPABILITIES` (docs/extending.md holds it)."""
    lines = ["| capability | what a game offering it gives |", "|---|---|"]
    lines += [f"| `{name}` | {meaning} |" for name, meaning in CAPABILITIES.items()]
    return "\n".join(lines)


__all__ = [
    "CAPABILITIES",
    "CROSSING_OBSERVATIONS",
    "CROSSING_VARIANTS",
    "GRID",
    "PAPER_TRAJECTORIES",
    "Requirements",
    "capability_table",
    "check_pairing",
    "describe",
    "doc_block",
    "game_capabilities",
    "game_name",
    "missing",
    "role_requirements",
    "vocabulary_table",
    "working_ids",
    "working_line",
]
