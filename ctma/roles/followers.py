"""Followers: a team of independent REINFORCE agents trained in the scouts' sims (CTMA step 2).

:class:`ReinforceFollower` trains the paper's team (10 independent CNNs, REINFORCE, a culture) in one or more
sims at once: every sim of the same map becomes one env of the run (multi-task: static zones and moving-zone
trajectories side by side), so one update sees every maneuver. Training goes through
:func:`ctma.training.run.train`, so a follower's training is an ordinary run directory (metrics,
checkpoints, exact resume) inside the pipeline's artifacts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator

from ctma.config import ConfigError, StrictModel, build, check_like, field_like
from ctma.cultures import CultureConfig
from ctma.learn.reinforce import ReinforceConfig
from ctma.roles.base import TEAM_NETWORKS_FILE, Actor, ActorFactory, Follower, TeamExport, TeamExporter, register_role
from ctma.roles.capabilities import PAPER_TRAJECTORIES, game_capabilities
from ctma.roles.world import SimSpec
from ctma.training.config import TrainConfig


class ReinforceFollowerConfig(StrictModel):
    """How a follower team is trained (the fields its training config takes are declared, and checked, as
    :class:`~ctma.training.config.TrainConfig` and :class:`~ctma.learn.reinforce.ReinforceConfig` declare
    them)."""

    episodes: int = field_like(TrainConfig, "episodes", 300, "training episodes (updates)")
    t0: float = field_like(ReinforceConfig, "t0", 1.5, "starting softmax temperature")
    lr: float = field_like(ReinforceConfig, "lr", 1e-3, "Adam learning rate")
    repeats: int = Field(1, ge=1, le=64, description="envs per sim in each update")
    culture: CultureConfig = Field(
        default_factory=lambda: CultureConfig(id="pacifist_follower"), description="the follower culture"
    )
    sim_kinds: list[Literal["follower_static", "follower_trajectory", "follower_harvest", "leader"]] = Field(
        ["follower_trajectory"], description="which of the scouts' sims to train in"
    )
    steps: int | None = Field(None, ge=1, description="steps per episode (default: the longest sim's)")
    checkpoint_every: int = field_like(TrainConfig, "checkpoint_every", 100, "checkpoint every N episodes")
    eval_temperature: Literal["final"] | float = Field(
        "final", description="sampling temperature of the actor: the last training temperature, or a value"
    )
    run_dir: str | None = Field(None, description="a trained team's run directory to act from (no training)")

    @field_validator("t0", "lr")
    @classmethod
    def _reinforce_rules(cls, value: float, info: ValidationInfo) -> float:
        return check_like(ReinforceConfig, str(info.field_name), value)  # type: ignore[no-any-return]

    @field_validator("steps")
    @classmethod
    def _train_rules(cls, steps: int | None) -> int | None:
        return steps if steps is None else check_like(TrainConfig, "steps", steps)  # type: ignore[no-any-return]


def _own_evaluation(env: Any, sims: Sequence[SimSpec]) -> dict[str, Any]:
    """How a run in a game without the paper's trajectories is evaluated: the baseline protocol, crossed in the
    sims' goal zone (else the whole map). Nothing for a game that has them: the paper's protocol, as always.

    The default protocol evaluates a follower run on the paper's trajectories, which lie on the paper's 60x20
    map only; on another game's map its first waypoint would be refused.
    """
    if PAPER_TRAJECTORIES in game_capabilities(env):
        return {}
    grid = getattr(env, "grid", None)
    whole = None if grid is None else ((0, 0), (grid.width, grid.height))
    region = next((s.goal_zone for s in sims if s.goal_zone is not None), whole)
    if region is None:  # no map and no goal: the game's own region check decides
        return {"evaluation": {"kind": "baseline"}}
    return {"crossed_region": region, "evaluation": {"kind": "baseline", "crossed_region": region}}


@register_role("follower", "reinforce")
class ReinforceFollower(Follower):
    """The paper's follower team: independent CNN policies trained with REINFORCE under a culture.

    It needs nothing of a game beyond the sim protocol: in a game without the paper's trajectories its run is
    evaluated by the baseline protocol in the sims' goal zone.
    """

    Config = ReinforceFollowerConfig

    def __init__(self, config: StrictModel | Mapping[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__(config, **overrides)
        self.run_dir: Path | None = Path(self.config.run_dir) if self.config.run_dir else None
        self.device: Any = "cpu"  # where actors run; set by train() and load()

    def train_config(self, sims: Sequence[SimSpec], seed: int = 0, name: str = "followers") -> Any:
        """The :class:`~ctma.training.config.TrainConfig` that trains this team in ``sims``.

        Raises:
            ConfigError: If no sim has one of the configured kinds, or the sims are on different maps.
        """
        from ctma.training.config import TrainConfig

        cfg = self.config
        chosen = [s for s in sims if s.kind in cfg.sim_kinds]
        if not chosen:
            kinds = sorted({s.kind for s in sims})
            raise ConfigError(
                f"no sim of kinds {cfg.sim_kinds} to train followers in (sims have kinds {kinds})"
            )
        maps = {s.config.map for s in chosen}
        if len(maps) != 1:
            raise ConfigError(f"follower sims must share one map to train together, got {len(maps)} maps")
        env = chosen[0].config
        steps = cfg.steps or max(s.episode_length for s in chosen)
        return build(
            TrainConfig,
            {
                **_own_evaluation(env, chosen),
                "name": name,
                "seed": seed,
                "episodes": cfg.episodes,
                "steps": steps,
                "envs_per_run": len(chosen) * cfg.repeats,
                "env": env,  # the config itself: any registered game (a dump would read back as a Crossing)
                "culture": cfg.culture.model_dump(),
                "zones": [s.zones.model_dump() for s in chosen],
                "learn": {"t0": cfg.t0, "lr": cfg.lr},
                "checkpoint_every": min(cfg.checkpoint_every, cfg.episodes),
            },
        )

    def continues(self, sims: Sequence[SimSpec], *, seed: int, run_dir: str | Path) -> bool:
        """Whether the run in ``run_dir`` is this team's training in ``sims`` (the same config) or one this
        config extends exactly to a larger budget (:mod:`ctma.training.extend`: the eaters at t0 = 1)."""
        from ctma.training.run import can_continue

        return can_continue(self.train_config(sims, seed), run_dir)

    def train(
        self,
        sims: Sequence[SimSpec],
        *,
        seed: int = 0,
        run_dir: str | Path | None = None,
        resume: bool = False,
        progress: bool = False,
        callbacks: Sequence[Any] = (),
        device: str | Any = "cpu",
        **options: Any,
    ) -> dict[str, Any]:
        """Train the team in ``sims`` into ``run_dir`` (a ctma training run directory), its networks on
        ``device`` (``"auto"``, ``"cpu"``, ``"cuda"``; later actors use it too).

        Returns:
            A summary: episodes, the final crossed EMA and apples per agent, the run directory.
        """
        from ctma.training.run import train

        if options:
            raise ConfigError(f"unknown follower training options: {sorted(options)}")
        if run_dir is None:
            raise ConfigError("ReinforceFollower.train needs a run_dir for its checkpoints")
        config = self.train_config(sims, seed)
        # Resumed with its config: the same run continues, a grown budget extends it exactly, anything else is
        # refused (ctma.training.run.train).
        run = train(config, run_dir, resume=resume, progress=progress, callbacks=callbacks, device=device)
        self.run_dir = run.path
        self.device = device
        rows = run.read_metrics()
        last = rows[-1] if rows else {}
        return {
            "episodes": len(rows),
            "crossed_ema": float(last.get("crossed_ema", "nan") or "nan"),
            "apples_per_agent": float(last.get("apples_per_agent", "nan") or "nan"),
            "run_dir": str(run.path),
        }

    def load(self, run_dir: str | Path, device: str | Any = "cpu") -> ReinforceFollower:
        """Use the team trained in ``run_dir`` (e.g. when a pipeline resumes), acting on ``device``."""
        self.run_dir = Path(run_dir)
        self.device = device
        return self

    def actor(self, *, seed: int = 0, temperature: float | None = None, checkpoint: int | None = None,
              **options: Any) -> Actor:
        """A sampling actor of the trained team.

        Args:
            seed: Seed of the action-sampling stream.
            temperature: Sampling temperature (default: the configured ``eval_temperature``).
            checkpoint: Which checkpoint (default: the latest).
        """
        from ctma.io.runs import RunDir
        from ctma.training.run import load_trainer

        if options:
            raise ConfigError(f"unknown follower actor options: {sorted(options)}")
        if self.run_dir is None:
            raise ConfigError("this follower has not been trained or loaded yet (call train() or load())")
        _, trainer, _ = load_trainer(RunDir.open(self.run_dir), checkpoint, device=self.device)
        if temperature is None and self.config.eval_temperature != "final":
            temperature = float(self.config.eval_temperature)
        return trainer.actor(0, temperature=temperature, seed=seed)

    # ------------------------------------------------------------------ a team directory (docs/teams.md)

    def export_team_part(self, exporter: TeamExporter) -> TeamExport:
        """The trained team's networks (its run's latest checkpoint, the run's own evaluation), sampling at the
        configured ``eval_temperature`` (``"final"``: the run's last training temperature).

        Raises:
            ConfigError: If the follower has no trained run to export (neither trained nor given a run_dir).
        """
        if self.run_dir is None:
            raise ConfigError(
                f"follower {self.id!r} has no trained networks to export: train it first, or give its run_dir"
            )
        trained = exporter.trained(self.run_dir)
        final = self.config.eval_temperature == "final"
        temperature = trained.spec.temperature if final else float(self.config.eval_temperature)
        return TeamExport(
            spec={**trained.spec.model_dump(), "temperature": temperature},
            networks={TEAM_NETWORKS_FILE: trained.policy},
        )

    @classmethod
    def restore_team_part(cls, spec: Any, networks: Mapping[str, Any]) -> ActorFactory:
        """A sampling actor of the team's networks at its temperature (one stream for the whole team)."""
        return policy_actors(networks[spec.networks.file], float(spec.temperature))


def policy_actors(policy: Any, temperature: float) -> ActorFactory:
    """``seed -> PolicyActor(policy, temperature, seed)``: the actors of one team of networks."""
    from ctma.learn.rollout import PolicyActor

    def factory(seed: int) -> Actor:
        return PolicyActor(policy, temperature, seed)

    return factory
