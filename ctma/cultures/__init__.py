"""Cultures: per-agent reward shaping computed from one step's events.

A culture is a pure function ``culture(events, env_rewards) -> shaped`` where ``events`` is a
:class:`~ctma.games.crossing.types.CrossingEvents` with (E, N) or (N,) arrays and ``shaped`` is a float32 array
of ``env_rewards``' shape. The learner adds it to the env reward; metrics never see it.

Built-ins (see :mod:`ctma.cultures.builtin`): ``pacifist``, ``pacifist_follower``, ``individualist``,
``cooperative``, ``no_fragging``, ``pacifist_exile``, ``warlike``.

Build one by id::

    from ctma.cultures import CultureConfig, make_culture
    culture = make_culture(CultureConfig(id="pacifist_follower", params={"target_reward": 5.0}))
    shaped = culture(step.events, step.rewards)

A new culture is a subclass with a pydantic ``Config`` (its parameters, like a role's) plus one registration;
it can then be selected by id in YAML::

    from ctma.cultures import Culture, CultureParams, register_culture

    class Hungry(Culture):
        \"\"\"A bonus for every apple eaten.\"\"\"
        name = "hungry"

        class Config(CultureParams):
            apple_bonus: float = 0.5

        def reward(self, events, env_rewards):
            return self.config.apple_bonus * events.ate

    register_culture("hungry", Hungry)        # = ctma.registry.register("culture", "hungry", Hungry)
    make_culture("hungry", apple_bonus=2.0)

:mod:`ctma.testing` checks a culture the way the built-ins are checked (``check_culture("hungry")``).
"""

from __future__ import annotations

from typing import Any

from ctma.cultures.base import (
    Culture,
    CultureConfig,
    CultureFn,
    CultureParams,
    check_number,
    culture_ids,
    make_culture,
    register_culture,
)
from ctma.cultures.builtin import MOVED_TO_THE_CROSSING, Cooperative, Individualist


def __getattr__(name: str) -> Any:
    """The deprecated import path of the Crossing's cultures (now :mod:`ctma.games.crossing.cultures`)."""
    if name in MOVED_TO_THE_CROSSING:
        from ctma.games.crossing import cultures

        return getattr(cultures, name)
    raise AttributeError(f"module 'ctma.cultures' has no attribute {name!r}")


__all__ = [
    "Cooperative",
    "Culture",
    "CultureConfig",
    "CultureFn",
    "CultureParams",
    "Individualist",
    "NoFragging",
    "Pacifist",
    "PacifistExile",
    "PacifistFollower",
    "Warlike",
    "check_number",
    "culture_ids",
    "make_culture",
    "register_culture",
]
