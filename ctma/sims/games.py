"""Game configs inside other configs: :data:`AnyGameConfig`, the field type of "the game" in a pipeline,
training or sim config.

A mapping without a ``sim`` key is the default game's config (the config class registered for
:func:`~ctma.sims.protocol.default_sim_id`, the game a plugin declares the default with
:func:`~ctma.sims.protocol.set_default_game`: the Crossing's plugin does; validated, and dumped, exactly as before
games could be chosen); ``{sim: ID, ...}`` is the config class registered for the batched sim ``ID`` with
:func:`ctma.sims.protocol.register_game_config`, and dumps with its ``sim`` key, so a saved config reads back as
the same game. This module names no game: the classes come from the registry.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, PlainSerializer, SerializationInfo, ValidationInfo

from ctma.sims.protocol import SIM_KEY, as_game_config, default_sim_id, game_config_class, set_default_game


def default_game() -> Any:
    """A config of the default game (the one a config that names no ``sim`` plays, declared by its plugin with
    :func:`~ctma.sims.protocol.set_default_game`), with its defaults.

    Raises:
        ValueError: In one line listing the registered games and how to pick one, if no plugin declares one.
    """
    return game_config_class(default_sim_id())()


def _validate_game(value: Any, info: ValidationInfo) -> Any:
    """A game config instance is kept; a mapping becomes the config class its ``sim`` names (default game)."""
    if isinstance(value, BaseModel) and isinstance(getattr(type(value), "vec_sim_id", None), str):
        return value
    if isinstance(value, Mapping) and (SIM_KEY not in value or str(value[SIM_KEY]) == _default_or_none()):
        fields = {k: v for k, v in value.items() if k != SIM_KEY}
        config_class: type[BaseModel] = game_config_class(default_sim_id())
        return config_class.model_validate(fields, context=info.context)
    return as_game_config(value, info.context)


def _dump_game(value: Any, info: SerializationInfo) -> dict[str, Any]:
    data: dict[str, Any] = value.model_dump(
        mode=info.mode,
        by_alias=bool(info.by_alias),
        exclude_unset=info.exclude_unset,
        exclude_defaults=info.exclude_defaults,
        exclude_none=info.exclude_none,
    )
    if value.vec_sim_id != _default_or_none():
        data = {SIM_KEY: value.vec_sim_id, **data}  # the default game's dump stays as it always was
    return data


def _default_or_none() -> str | None:
    """The default game's sim id, or ``None`` while no plugin declares one (then every game names its sim)."""
    try:
        return default_sim_id()
    except ValueError:
        return None


class _DefaultGameKeys:
    """Marks the game field for :func:`ctma.config.format_validation_error`: an unknown key under it lists the
    default game's fields."""

    @staticmethod
    def keys_model() -> type[BaseModel]:
        model: type[BaseModel] = game_config_class(default_sim_id())
        return model


AnyGameConfig = Annotated[
    Any, BeforeValidator(_validate_game), PlainSerializer(_dump_game, when_used="always"), _DefaultGameKeys()
]
"""Any registered game's config (a :class:`~ctma.sims.protocol.GameConfig`); the default game's by default."""

__all__ = ["AnyGameConfig", "default_game", "set_default_game"]
