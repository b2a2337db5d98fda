"""The config of a training run: the game, the culture, the zone schedule, REINFORCE and bookkeeping.

One YAML file describes one run directory. It may hold several *runs* of the same shape (e.g. seeds, or the
starting temperatures of the paper's grid) that train together in one process, sharing each step's batched
forward while each keeps its own parameters, optimizer and per-episode update.

Example (the paper's baseline, T0 = 1.0, 300 steps)::

    name: baseline_t1.0_300
    episodes: 3000
    steps: 300
    culture: {id: pacifist, params: {laser_penalty: -1.0}}
    zones: {kind: none}
    learn: {t0: 1.0, max_grad_norm: 8000}
    checkpoint_every: 500
    evaluation: {kind: baseline}
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ctma.config import SafeName, StrictModel
from ctma.cultures import CultureConfig
from ctma.eval.metrics import GAME_REGION, RegionDefault, default_region, own_region
from ctma.eval.protocol import EvalProtocolConfig
from ctma.learn.reinforce import ReinforceConfig
from ctma.sims.games import AnyGameConfig, default_game
from ctma.sims.protocol import Zone, check_zone
from ctma.sims.zones import ZoneScheduleConfig


class RunOverride(StrictModel):
    """One run of a multi-run config: what differs from the shared settings."""

    label: str | None = Field(None, description="a name for the run in metrics and reports")
    seed: int | None = Field(None, ge=0, description="the run's root seed (default: config seed + run index)")
    t0: float | None = Field(None, ge=1.0, le=1000.0, description="the run's starting temperature")
    lr: float | None = Field(None, gt=0.0, le=1.0, description="the run's Adam learning rate")
    zones: ZoneScheduleConfig | None = Field(None, description="the run's own zone schedule")


class TrainConfig(StrictModel):
    """Everything that defines a training run directory (see the module docstring)."""

    name: SafeName = Field("train", description="the experiment's name (runs/NAME by default: a safe name)")
    seed: int = Field(0, ge=0, description="root seed; run i defaults to seed + i")
    episodes: int = Field(3000, ge=1, le=10_000_000, description="episodes to train")
    steps: int = Field(300, ge=1, le=1_000_000, description="steps per episode")
    envs_per_run: int = Field(1, ge=1, le=4096, description="episodes per update per run (1 = the paper)")
    env: AnyGameConfig = Field(
        default_factory=default_game, description="the training game (the Crossing, or {sim: ID, ...})"
    )
    culture: CultureConfig = Field(default_factory=CultureConfig, description="team reward shaping")
    zones: ZoneScheduleConfig | list[ZoneScheduleConfig] = Field(
        default_factory=ZoneScheduleConfig,
        description="target-zone schedule; a list gives env b of every run schedule b mod len (multi-task)",
    )
    learn: ReinforceConfig = Field(default_factory=ReinforceConfig, description="REINFORCE hyperparameters")
    runs: list[RunOverride] | None = Field(None, description="several runs of the same shape in one process")
    checkpoint_every: int = Field(500, ge=1, description="save a checkpoint every N episodes (and at the end)")
    crossed_region: Zone = Field(
        default_factory=default_region, description="region of the crossed metric (map x >= 31)"
    )
    tensorboard: bool = Field(False, description="also write TensorBoard event files (needs ctma[tensorboard])")
    evaluation: EvalProtocolConfig | None = Field(
        None, description="the evaluation protocol; default: baseline without a zone, followers with one"
    )
    eval_temperature: Literal["checkpoint"] | float = Field(
        "checkpoint", description="'checkpoint' (the training temperature at the save, as the paper) or a value"
    )

    @model_validator(mode="after")
    def _consistent(self) -> TrainConfig:
        # The temperature anneals over the run's episodes unless the learn section says otherwise.
        if "episodes" not in self.learn.model_fields_set and self.learn.episodes != self.episodes:
            self.learn = self.learn.model_copy(update={"episodes": self.episodes})
        if isinstance(self.eval_temperature, float) and self.eval_temperature <= 0:
            raise ValueError(f"eval_temperature must be 'checkpoint' or > 0, got {self.eval_temperature}")
        if self.runs is not None and not self.runs:
            raise ValueError("runs, when given, must hold at least one run")
        if isinstance(self.zones, list) and not self.zones:
            raise ValueError("zones, when a list, must hold at least one schedule")
        if isinstance(self.zones, list) and any(r.zones is not None for r in self.runs or []):
            raise ValueError("runs may override zones only when `zones` is a single schedule, not a list")
        labels = [r.label for r in self.runs or [] if r.label is not None]
        if len(set(labels)) != len(labels):
            raise ValueError(f"run labels must be unique, got {labels}")
        if "crossed_region" not in self.model_fields_set:
            # Hold (and dump) the game's own region, not another game's: the run's config.yaml reads back with it
            # named, so a resumed run counts the same metric and a small map does not refuse it. The Crossing's
            # is the paper's, as always. (Set in __dict__: it stays unset, and assigning would validate again.)
            self.__dict__["crossed_region"] = own_region(self.env)
        grid = getattr(self.env, "grid", None)  # a game without a grid map checks its own region
        # The default is the paper map's region: a config on another map that never names one (a map-loading
        # test, a culture study) is not refused for a metric it did not ask about; one it names must fit.
        if grid is not None and "crossed_region" in self.model_fields_set:
            check_zone(self.crossed_region, grid.width, grid.height, what="crossed_region")
        return self

    @property
    def num_runs(self) -> int:
        """Number of runs trained together."""
        return len(self.runs) if self.runs else 1

    def run_seeds(self) -> list[int]:
        """The root seed of each run."""
        overrides = self.runs or [RunOverride()]
        return [o.seed if o.seed is not None else self.seed + i for i, o in enumerate(overrides)]

    def run_labels(self) -> list[str]:
        """A label per run (given, or ``run{i}``)."""
        overrides = self.runs or [RunOverride()]
        return [o.label or f"run{i}" for i, o in enumerate(overrides)]

    def run_learn_configs(self) -> list[ReinforceConfig]:
        """Each run's REINFORCE config: the shared one with the run's overrides."""
        configs = []
        for override in self.runs or [RunOverride()]:
            update = {k: v for k, v in (("t0", override.t0), ("lr", override.lr)) if v is not None}
            configs.append(self.learn.model_copy(update=update) if update else self.learn)
        return configs

    def zone_schedules(self) -> list[ZoneScheduleConfig]:
        """The zone schedules as a list (one entry when a single schedule is configured)."""
        return list(self.zones) if isinstance(self.zones, list) else [self.zones]

    def run_zone_schedules(self) -> list[ZoneScheduleConfig] | None:
        """Each run's zone schedule when some run overrides it (else None: all runs share ``zones``)."""
        overrides = self.runs or []
        if isinstance(self.zones, list) or all(r.zones is None for r in overrides):
            return None
        return [r.zones if r.zones is not None else self.zones for r in overrides]

    def metric_region(self) -> Zone | Literal[RegionDefault.GAME]:
        """The region the run counts its game's success metric in (training's ``crossed`` curve, the default
        evaluation): ``crossed_region`` when the config names one, else
        :data:`~ctma.eval.metrics.GAME_REGION`, the game's own (the Crossing's is the paper's, the field's
        default: the same numbers)."""
        return self.crossed_region if "crossed_region" in self.model_fields_set else GAME_REGION

    def evaluation_protocol(self) -> EvalProtocolConfig:
        """The evaluation protocol: the configured one, or the paper's for this kind of run (counting the
        metric in the config's ``crossed_region`` when it names one, else in the game's own region)."""
        if self.evaluation is not None:
            return self.evaluation
        kinds = {z.kind for z in self.zone_schedules() + (self.run_zone_schedules() or [])}
        kind = "baseline" if kinds == {"none"} else "followers"
        if "crossed_region" in self.model_fields_set:
            return EvalProtocolConfig(kind=kind, crossed_region=self.crossed_region)
        return EvalProtocolConfig(kind=kind)
