"""The pipeline's config: which role plays each part (by registry id), how learned roles train, and the
baseline and evaluation the team is compared with.

Role ``params`` and ``train`` sections are validated against the chosen role's own ``Config`` and
``TrainConfig`` when a :class:`~ctma.pipeline.Pipeline` is built (:mod:`ctma.pipeline.plan`): the role is
only known once the registry is.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from ctma.config import ConfigError, SafeName, StrictModel, check_like, field_like
from ctma.cultures import CultureConfig
from ctma.eval.budget import budget_field
from ctma.eval.metrics import default_region, own_region
from ctma.learn.reinforce import ReinforceConfig
from ctma.roles.refs import RoleRef
from ctma.sims.games import AnyGameConfig, default_game
from ctma.sims.protocol import Zone, check_zone
from ctma.training.config import TrainConfig

StepName = Literal["scout", "followers", "leaders", "strategist", "evaluate"]
STEP_ORDER: tuple[str, ...] = ("scout", "followers", "leaders", "strategist", "evaluate")


class RoleSpec(RoleRef):
    """A role chosen by registry id, with its parameters (the role's own Config fields) and, for a role the
    pipeline trains, its training settings. Its name (or, without one, its id) names its files in the run
    directory, so it follows the safe-name rule (:func:`ctma.config.check_safe_name`)."""

    name: SafeName | None = Field(None, description="a name for it among the candidates (default: the id)")

    train: dict[str, Any] | None = Field(
        None, description="how the pipeline trains it: the fields of the role's TrainConfig (trainable roles)"
    )


BASELINE_CULTURE = "pacifist"
"""The baseline's culture unless its config names one: the paper's pacifist team."""


class BaselineConfig(StrictModel):
    """The temperature baseline the team is compared with: a team of the actual game trained without a leader,
    by default the paper's pacifist team.

    Each field is declared (and checked) as the training config it goes to declares it.
    """

    episodes: int = field_like(TrainConfig, "episodes", 300)
    steps: int = field_like(TrainConfig, "steps", 300)
    t0: float = field_like(ReinforceConfig, "t0", 1.0)
    lr: float = field_like(ReinforceConfig, "lr", 1e-3, "Adam learning rate (give it the followers' for a fair match)")
    culture: CultureConfig = Field(
        default_factory=lambda: CultureConfig(id=BASELINE_CULTURE),
        description="the baseline team's culture: a registered culture id and its params (default: pacifist)",
    )

    @field_validator("t0", "lr")
    @classmethod
    def _reinforce_rules(cls, value: float, info: ValidationInfo) -> float:
        return check_like(ReinforceConfig, str(info.field_name), value)  # type: ignore[no-any-return]

    @field_validator("culture", mode="before")
    @classmethod
    def _culture_id(cls, value: Any) -> Any:
        return {"id": value} if isinstance(value, str) else value  # `culture: hungry` names the id alone

    @field_validator("culture")
    @classmethod
    def _registered_culture(cls, culture: CultureConfig) -> CultureConfig:
        from ctma.cultures import make_culture

        try:  # an unknown id or parameter, named with the registered ones, before anything is written
            make_culture(culture)
        except ConfigError as error:
            raise ValueError(str(error)) from None
        return culture

    @model_serializer(mode="wrap")
    def _default_culture_unsaid(self, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
        # The default culture is left out of the dump, so a config that names none dumps (and fingerprints)
        # exactly as before the field existed: published runs stay current.
        data = handler(self)
        if isinstance(data, dict) and self.culture == CultureConfig(id=BASELINE_CULTURE):
            data.pop("culture", None)
        return data


class PipelineEvaluationConfig(StrictModel):
    """The final evaluation on the actual game (the paper's baseline protocol: 30 episodes x 500 steps)."""

    episodes: int = budget_field("episodes", 30, "episodes of the team and of the baseline", at_least=2, at_most=10_000)
    steps: int = budget_field("steps", 500, at_most=1_000_000)
    gif: bool = Field(True, description="write a GIF of the team's first evaluation episode")
    gif_every: int = Field(2, ge=1, description="render every n-th step into the GIF")


class PipelineConfig(StrictModel):
    """Everything one pipeline run does; every role is chosen by id and configured here."""

    name: SafeName = Field("ctma", description="the run's name (runs/NAME by default: a safe name)")
    seed: int = Field(0, ge=0)
    game: AnyGameConfig = Field(
        default_factory=default_game, description="the actual game (the Crossing; {sim: ID, ...} for another)"
    )
    crossed_region: Zone = Field(default_factory=default_region, description="the far region of the crossed metric")
    scout: RoleSpec = Field(default_factory=lambda: RoleSpec(id="drone"))
    followers: list[RoleSpec] = Field(
        default_factory=lambda: [RoleSpec(id="reinforce", name="zone_follower")],
        description="follower candidates, each trained in the scouts' sims",
    )
    leaders: list[RoleSpec] = Field(
        default_factory=lambda: [
            RoleSpec(id="none"),
            RoleSpec(
                id="goal-straight",
                name="straight",
                params={"step_cells": 10, "dwell": 60, "final_dwell": 400},
            ),
            RoleSpec(id="feedback", name="learned", train={}),
        ],
        description="leader candidates (those with a `train` section learn in the leader sim)",
    )
    strategist: RoleSpec = Field(default_factory=lambda: RoleSpec(id="master-policy", train={}))
    leader_eval_episodes: int = Field(
        8, ge=1, le=10_000, description="episodes scoring each leader in the sim"
    )
    baseline: BaselineConfig = Field(default_factory=BaselineConfig)
    evaluation: PipelineEvaluationConfig = Field(default_factory=PipelineEvaluationConfig)
    steps: list[StepName] = Field(list(STEP_ORDER), description="the steps to run, in order")

    @field_validator("steps")
    @classmethod
    def _steps_in_order(cls, steps: list[str]) -> list[str]:
        if not steps:
            raise ValueError(f"steps must name at least one step of {list(STEP_ORDER)}")
        positions = [STEP_ORDER.index(s) for s in steps]
        if positions != sorted(positions) or len(set(positions)) != len(positions):
            raise ValueError(
                f"steps must be in the pipeline's order {list(STEP_ORDER)} without repeats, got {steps}"
            )
        return steps

    @field_validator("followers", "leaders")
    @classmethod
    def _unique_labels(cls, specs: list[RoleSpec]) -> list[RoleSpec]:
        if not specs:
            raise ValueError("at least one candidate is needed")
        labels = [s.label for s in specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"candidate names must be unique, got {labels} (give each a `name`)")
        return specs

    @model_validator(mode="after")
    def _region_on_the_map(self) -> PipelineConfig:
        if "crossed_region" not in self.model_fields_set:
            # The game's own region (the Crossing's: the paper's, as always), not the default game's: held and
            # dumped, so a config on another map is not refused for a region it never named. (Set in __dict__:
            # it stays unset, and assigning would validate again.)
            self.__dict__["crossed_region"] = own_region(self.game)
        grid = getattr(self.game, "grid", None)  # a game of another sim without a grid map is its own to check
        if grid is not None:
            check_zone(self.crossed_region, grid.width, grid.height, what="crossed_region")
        return self

    def identity(self) -> dict[str, Any]:
        """The config as JSON without ``steps``: which steps run does not change what a step computes, so a
        run may be resumed with more steps."""
        return self.model_dump(mode="json", exclude={"steps"})
