"""The culture plugin interface: a pure function of one step's events to a per-agent shaped reward.

A culture never changes the environment reward. It returns the *extra* reward ``c`` that a learner adds to the
env reward ``r`` (the learner's per-step total is ``r + c``); metrics keep counting ``r`` alone.

Cultures live in the ``"culture"`` namespace of :mod:`ctma.registry` and are built by id with
:func:`make_culture`. Like a role, a culture declares its parameters in a nested pydantic ``Config`` (numbers,
unknown keys rejected); a culture that needs team membership declares a ``teams`` field (team index per agent,
``None`` = all in team 0), which :func:`make_culture` fills only for the cultures that declare it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from numbers import Real
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from pydantic import ConfigDict, Field

from ctma import registry
from ctma.config import ConfigError, StrictModel, coerce

NAMESPACE = "culture"

# Keyword arguments that describe the game rather than the culture; make_culture forwards them only to the
# cultures whose Config declares them, so a trainer can pass them without knowing the culture.
CONTEXT_PARAMS = ("teams",)


class CultureParams(StrictModel):
    """A culture without parameters; the base of every culture's ``Config``.

    Numbers must be finite: a NaN or infinite reward weight is always a mistake.
    """

    model_config = ConfigDict(allow_inf_nan=False)


@runtime_checkable
class CultureFn(Protocol):
    """Anything that maps one step's events and env rewards to a per-agent shaped reward."""

    def __call__(self, events: Any, env_rewards: np.ndarray) -> np.ndarray: ...


class Culture(ABC):
    """Base class of the cultures.

    Subclasses set :attr:`name`, declare their parameters in a nested ``class Config(CultureParams)`` and
    implement :meth:`reward`, reading the parameters from ``self.config``. Calling the culture checks shapes and
    returns float32. Cultures should be pure functions of one step's events; one that must remember something
    within an episode (e.g. cells already visited) defines a ``reset()`` method, which the training rollout
    calls at the start of every batch of episodes.

    Attributes:
        name: The culture's name in messages (registered cultures use their id).
        Config: The pydantic model of the culture's parameters.
        config: This instance's validated parameters.

    Args:
        config: A ``Config`` instance or a mapping of its fields (default: all defaults).
        **params: Fields that replace those of ``config``.

    Raises:
        ConfigError: On an unknown or invalid parameter, naming it and the allowed ones.

    Example:
        >>> class Thrifty(Culture):
        ...     name = "thrifty"
        ...     class Config(CultureParams):
        ...         apple_bonus: float = 0.5
        ...     def reward(self, events, env_rewards):
        ...         return self.config.apple_bonus * events.ate
        >>> Thrifty(apple_bonus=2.0).params()
        {'apple_bonus': 2.0}
    """

    name: ClassVar[str] = "culture"
    Config: ClassVar[type[CultureParams]] = CultureParams

    def __init__(self, config: CultureParams | Mapping[str, Any] | None = None, **params: Any) -> None:
        self.config = coerce(type(self).Config, config, what=f"culture {self.name!r}", copy=True, **params)

    @abstractmethod
    def reward(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        """The shaped reward of each agent for this step (any numeric array of ``env_rewards``' shape)."""

    def __call__(self, events: Any, env_rewards: np.ndarray) -> np.ndarray:
        """Shaped reward, float32, with the shape of ``env_rewards`` ((E, N) or (N,)).

        Raises:
            ValueError: If the result does not have the shape of ``env_rewards``.
        """
        env_rewards = np.asarray(env_rewards)
        out = np.asarray(self.reward(events, env_rewards), dtype=np.float32)
        if out.shape != env_rewards.shape:
            # A scalar result (e.g. a culture with no shaping) is broadcast; anything else is a bug.
            if out.ndim == 0:
                return np.full(env_rewards.shape, out, dtype=np.float32)
            raise ValueError(
                f"culture {self.name!r} returned shape {out.shape}, expected the env rewards' shape "
                f"{env_rewards.shape}"
            )
        return out

    def params(self) -> dict[str, Any]:
        """The culture's parameters and their values."""
        return self.config.model_dump()

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({inner})"


class CultureConfig(StrictModel):
    """Which culture to use and its parameters.

    Example (YAML): ``{id: pacifist_follower, params: {target_reward: 5.0}}``.
    """

    id: str = Field("pacifist", description="a registered culture id (see ctma.registry.ids('culture'))")
    params: dict[str, float] = Field(default_factory=dict, description="the culture's numeric parameters")


def check_number(name: str, value: Any) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is a finite real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(float(value)):
        raise ValueError(f"parameter {name!r} must be a finite number, got {value!r}")
    return float(value)


def register_culture(
    id: str,
    entry_point: Callable[..., CultureFn],
    *,
    description: str = "",
    override: bool = False,
    **defaults: Any,
) -> registry.Spec:
    """Register a culture class (or a factory returning a culture) under ``id``.

    A thin wrapper around ``ctma.registry.register("culture", id, entry_point, **defaults)``.

    Args:
        id: The culture id used in configs.
        entry_point: A :class:`Culture` subclass (its ``Config`` declares the parameters), or any callable
            taking the parameters as keyword arguments and returning a culture.
        description: One line shown in listings; defaults to the first line of the entry point's docstring.
        override: Replace an existing registration instead of raising.
        **defaults: Default parameter values.

    Returns:
        The registry's :class:`~ctma.registry.Spec`.
    """
    if not description and entry_point.__doc__:
        description = entry_point.__doc__.strip().splitlines()[0]
    return registry.register(
        NAMESPACE, id, entry_point, description=description, override=override, **defaults
    )


def culture_ids() -> list[str]:
    """The registered culture ids, sorted."""
    return registry.ids(NAMESPACE)


def make_culture(config_or_id: CultureConfig | Mapping[str, Any] | str, **params: Any) -> CultureFn:
    """Build a registered culture.

    Args:
        config_or_id: A :class:`CultureConfig`, a mapping with its fields, or a culture id.
        **params: Parameter overrides (they win over ``config.params``), plus context keywords such as
            ``teams`` that are passed only to the cultures whose ``Config`` declares them.

    Returns:
        The culture, a callable ``culture(events, env_rewards) -> float32 array``.

    Raises:
        ConfigError: If the id is unknown (the message lists the known ids), a parameter is unknown (the
            message lists the culture's parameters) or a value is invalid.
    """
    if isinstance(config_or_id, str):
        config = CultureConfig(id=config_or_id)
    else:
        config = coerce(CultureConfig, config_or_id, what="culture", also=("an id string",))

    known = culture_ids()
    if config.id not in known:
        raise ConfigError(f"unknown culture id {config.id!r}; known cultures: {', '.join(known)}")
    spec = registry.spec(NAMESPACE, config.id)
    declared = _declared_params(spec.entry_point)

    merged: dict[str, Any] = {**config.params, **params}
    kwargs: dict[str, Any] = {}
    for key, value in merged.items():
        if key in CONTEXT_PARAMS:
            if declared is not None and key in declared:
                kwargs[key] = value
            continue
        if declared is not None and key not in declared:
            allowed = ", ".join(p for p in declared if p not in CONTEXT_PARAMS) or "none"
            raise ConfigError(f"culture {config.id!r} has no parameter {key!r}; its parameters: {allowed}")
        try:
            kwargs[key] = check_number(key, value)
        except ValueError as error:
            raise ConfigError(f"culture {config.id!r}: {error}") from None
    try:
        culture = spec.make(**kwargs)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"culture {config.id!r}: {error}") from None
    if not callable(culture):
        raise ConfigError(f"culture {config.id!r} built {culture!r}, which is not callable")
    return culture


def _declared_params(entry_point: Callable[..., Any]) -> list[str] | None:
    """The parameter names a :class:`Culture` subclass declares in its ``Config``; ``None`` for a plain factory.

    A plain factory gets the numeric parameters it is given (an unknown one fails as its call does) and no
    context keywords.
    """
    if isinstance(entry_point, type) and issubclass(entry_point, Culture):
        return list(entry_point.Config.model_fields)
    return None
