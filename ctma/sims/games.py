"""Game configs inside other configs: :data:`AnyGameConfig`, the field type of "the game" in a pipeline,
training or sim config.

A mapping without a ``sim`` key is a :class:`~ctma.games.crossing.config.CrossingConfig` (validated, and
dumped, exactly as before games could be chosen); ``{sim: ID, ...}`` is the config class registered for the
batched sim ``ID`` with :func:`ctma.sims.protocol.register_game_config`, and dumps with its ``sim`` key, so
a saved config reads back as the same game.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Annotated, Any

from pydantic import PlainSerializer, SerializationInfo, ValidationInfo, WrapValidator

from ctma.games.crossing.config import CrossingConfig
from ctma.sims.protocol import DEFAULT_SIM, SIM_KEY, as_game_config


def _validate_game(value: Any, crossing: Callable[[Any], CrossingConfig], info: ValidationInfo) -> Any:
    """The Crossing through its own validation (its errors name its fields); other games by their ``sim``."""
    if isinstance(value, CrossingConfig):
        return value
    if isinstance(value, Mapping) and str(value.get(SIM_KEY, DEFAULT_SIM)) == DEFAULT_SIM:
        return crossing({k: v for k, v in value.items() if k != SIM_KEY})
    return as_game_config(value, info.context)


def _dump_game(value: Any, info: SerializationInfo) -> dict[str, Any]:
    data: dict[str, Any] = value.model_dump(
        mode=info.mode,
        by_alias=bool(info.by_alias),
        exclude_unset=info.exclude_unset,
        exclude_defaults=info.exclude_defaults,
        exclude_none=info.exclude_none,
    )
    if value.vec_sim_id != DEFAULT_SIM:
        data = {SIM_KEY: value.vec_sim_id, **data}  # the Crossing's dump stays as it always was
    return data


AnyGameConfig = Annotated[
    CrossingConfig, WrapValidator(_validate_game), PlainSerializer(_dump_game, when_used="always")
]
"""Any registered game's config (a :class:`~ctma.sims.protocol.GameConfig`); the Crossing's by default."""

__all__ = ["AnyGameConfig"]
