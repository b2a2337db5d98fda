"""The pipeline's steps. Each reads the stored results (and artifacts) of earlier steps and returns its own.

Kept apart from :mod:`ctma.pipeline` so the orchestration reads top to bottom and each step can be tested alone.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ctma.config import ConfigError
from ctma.io.files import atomic_write_text
from ctma.roles.base import make_role
from ctma.roles.world import Problem, SimSpec, WorldModel
from ctma.seeding import derive_seed

if TYPE_CHECKING:
    from ctma.pipeline import Pipeline


# ---------------------------------------------------------------------------------------------- step 1


def scout_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Scouts explore the actual game; the strategist defines the problem; the scout builds the sims."""
    config = pipeline.config
    out = pipeline.step_dir("scout")
    scout = make_role("scout", config.scout.id, config.scout.params)
    strategist = make_role("strategist", config.strategist.id, config.strategist.params)
    pipeline.message(f"scout {config.scout.label}: exploring the actual game")
    world = scout.explore(config.game, seed=derive_seed(config.seed, "scout"))
    problem = strategist.perceive(world)
    sims = scout.build_sims(world, problem)
    world.save(out / "world_model.json")
    atomic_write_text(out / "problem.json", problem.model_dump_json(indent=2) + "\n")
    atomic_write_text(
        out / "sims.json", json.dumps([s.model_dump(mode="json") for s in sims], indent=2) + "\n"
    )
    return {
        "goal": list(problem.goal) if problem.goal is not None else None,
        "goal_zone": problem.goal_zone,
        "food_in_goal": problem.food_in_goal,
        "apples_seen": len(world.apples()),
        "cells_known": len(world.known_cells()),
        "sims": [{"name": s.name, "kind": s.kind, "episode_length": s.episode_length} for s in sims],
    }


def load_world(pipeline: Pipeline) -> WorldModel:
    return WorldModel.load(pipeline.step_dir("scout") / "world_model.json")


def load_problem(pipeline: Pipeline) -> Problem:
    return Problem.model_validate_json((pipeline.step_dir("scout") / "problem.json").read_text())


def load_sims(pipeline: Pipeline) -> list[SimSpec]:
    path = pipeline.step_dir("scout") / "sims.json"
    if not path.is_file():
        raise ConfigError(f"the scout step's artifact {str(path)!r} is missing; rerun the scout step")
    return [SimSpec.model_validate(item) for item in json.loads(path.read_text())]


# ---------------------------------------------------------------------------------------------- step 2


def followers_step(pipeline: Pipeline, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Every follower candidate trains in the scouts' sims (each is a training run directory)."""
    config = pipeline.config
    sims = load_sims(pipeline)
    summaries = {}
    for spec in config.followers:
        follower = make_role("follower", spec.id, spec.params)
        run_dir = pipeline.step_dir("followers") / spec.label
        resume = (run_dir / "run.json").is_file()
        pipeline.message(f"follower {spec.label}: {'resuming' if resume else 'training'} in {len(sims)} sims")
        summaries[spec.label] = follower.train(
            sims, seed=derive_seed(config.seed, "followers", spec.label), run_dir=run_dir, resume=resume
        )
    return {"followers": summaries}


def load_follower(pipeline: Pipeline, label: str) -> Any:
    """The trained follower candidate ``label`` (loaded from its run directory)."""
    for spec in pipeline.config.followers:
        if spec.label == label:
            follower = make_role("follower", spec.id, spec.params)
            run_dir = pipeline.step_dir("followers") / label
            if not (run_dir / "run.json").is_file():
                raise ConfigError(f"follower {label!r} has no trained run in {str(run_dir)!r}")
            return follower.load(run_dir)
    raise ConfigError(f"unknown follower {label!r}; candidates: {[s.label for s in pipeline.config.followers]}")


def _read_json(path: Path) -> Any:
    if not path.is_file():
        raise ConfigError(f"artifact {str(path)!r} is missing")
    return json.loads(path.read_text())
