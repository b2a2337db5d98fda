"""TEAM arguments: a training run directory, a pipeline run directory or a shipped team ``pretrained:NAME``.

:func:`load_team` turns one into a :class:`~ctma.teams.teams.Team`; :func:`team_from_train_run` builds the
:class:`~ctma.teams.spec.TeamSpec` of one run's checkpoint (what :mod:`ctma.teams.export` writes out).
Shipped teams are package data under ``ctma/pretrained/NAME/``, read through :mod:`importlib.resources`.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from ctma.config import ConfigError
from ctma.eval.protocol import EvalProtocolConfig
from ctma.learn.networks import BatchedTeamPolicy
from ctma.teams.spec import (
    AFTER_NETWORKS_FILE,
    SPEC_FILE,
    THEN_NETWORKS_FILE,
    Budget,
    EvaluationSpec,
    HandoffNetworks,
    Provenance,
    TeamPart,
    TeamSpec,
    networks_spec,
    read_networks,
    read_team_dir,
    sha256_hex,
    tensor_file_bytes,
)
from ctma.teams.teams import NetworkTeam, PipelineTeam, Team

PRETRAINED_PREFIX = "pretrained:"


def pretrained_root() -> Any:
    """The folder of the shipped teams (package data ``ctma/pretrained``), an ``importlib.resources``
    traversable."""
    return resources.files("ctma") / "pretrained"


def shipped_team_names() -> list[str]:
    """The names of the shipped teams (``pretrained:NAME``), sorted."""
    root = pretrained_root()
    if not root.is_dir():
        return []
    return sorted(item.name for item in root.iterdir() if item.is_dir() and (item / SPEC_FILE).is_file())


def load_pretrained(name: str, device: Any = "cpu") -> NetworkTeam:
    """The shipped team ``name``, its tensors checked against the SHA-256 in its ``team.json``.

    Raises:
        ConfigError: For a name that is not shipped (listing the shipped ones) or a changed tensor file.
    """
    names = shipped_team_names()
    if name not in names:
        shipped = ", ".join(f"{PRETRAINED_PREFIX}{n}" for n in names) or "none"
        raise ConfigError(f"no shipped team {PRETRAINED_PREFIX}{name}; shipped teams: {shipped}")
    source = f"{PRETRAINED_PREFIX}{name}"
    return _read_network_team(pretrained_root() / name, source, "pretrained", device)


def _read_network_team(path: Any, source: str, kind: Any, device: Any) -> NetworkTeam:
    """A team directory's team: its spec, its networks and (a handoff team) its second networks."""
    spec, policy = read_team_dir(path, source)
    handoff = spec.handoff
    then = read_networks(path, handoff.networks, source) if handoff is not None else None
    after = (read_networks(path, handoff.after_networks, source)
             if handoff is not None and handoff.after_networks is not None else None)
    return NetworkTeam(spec, policy, source, kind, device=device, then_policy=then, after_policy=after)


def load_team(
    argument: str | Path, *, run: int | None = None, checkpoint: int | None = None, device: Any = "cpu"
) -> Team:
    """The team a TEAM argument names.

    Args:
        argument: ``pretrained:NAME``, a team directory (``team.json`` and its networks, as
            ``scripts/export_team.py`` writes it), a ``ctma train`` run directory or a pipeline run directory.
        run: A training run directory's run (needed when its config has several).
        checkpoint: A training run directory's checkpoint episode (default: the latest).
        device: Where the networks act.

    Raises:
        ConfigError / RunDirError: For a name that is not shipped, a path that is no run directory, a pipeline
            whose strategist has not chosen a team yet, or a run or checkpoint the directory does not have.
    """
    text = str(argument)
    is_pretrained = text.startswith(PRETRAINED_PREFIX)
    if (run is not None or checkpoint is not None) and (is_pretrained or is_pipeline_run(Path(text))):
        raise ConfigError("--run and --checkpoint choose among a training run directory's networks only")
    if is_pretrained:
        return load_pretrained(text[len(PRETRAINED_PREFIX) :], device=device)
    path = Path(text)
    if (path / SPEC_FILE).is_file():
        if run is not None or checkpoint is not None:
            raise ConfigError("--run and --checkpoint choose among a training run directory's networks only")
        return _read_network_team(path, str(path), "directory", device)
    if is_pipeline_run(path):
        return pipeline_team(path, device=device)
    return team_from_train_run(path, run=run, checkpoint=checkpoint, device=device)


def is_pipeline_run(path: Path) -> bool:
    """Whether ``path`` is a pipeline run directory (it has the pipeline's marker)."""
    from ctma.pipeline import RunLayout

    return RunLayout(path).read_marker() is not None


def pipeline_team(path: Path, device: Any = "cpu") -> PipelineTeam:
    """The team a pipeline run's strategist chose.

    Raises:
        RunDirError: If its strategist step (step 4) has not finished, naming the training runs it has.
    """
    from ctma.io.runs import RunDirError
    from ctma.pipeline import RunLayout

    layout = RunLayout(path)
    if not layout.result_path("strategist").is_file():
        trained = sorted(p.parent for p in path.glob("steps/*/*/run.json"))
        raise RunDirError(
            f"{str(path)!r} is a pipeline run directory; evaluate one of its teams once step 4 (strategist) "
            "has finished, or one of its training runs: " + (", ".join(str(p) for p in trained) or "none yet")
        )
    return PipelineTeam(path, device=device)


def team_from_train_run(
    path: str | Path,
    *,
    run: int | None = None,
    checkpoint: int | None = None,
    name: str | None = None,
    device: Any = "cpu",
) -> NetworkTeam:
    """One run's checkpoint of a ``ctma train`` run directory as a team, evaluated as ``ctma train``'s
    evaluation of that checkpoint is (the run's protocol, temperature and seeds).

    Args:
        path: The run directory.
        run: Which run of the config (default: its only one).
        checkpoint: The checkpoint's episode count (default: the latest).
        name: The team's name (default: the run's label).
        device: Where the networks act.

    Raises:
        ConfigError / RunDirError: For a path that is no run directory, a run index out of range (or none given
            for a config of several runs), or a checkpoint the run does not have.
    """
    from ctma.io.runs import RunDir
    from ctma.training.run import load_run_config, load_trainer

    run_dir = RunDir.open(path, kind="train")
    config = load_run_config(run_dir)
    labels = config.run_labels()
    if run is None and config.num_runs > 1:
        raise ConfigError(
            f"{str(path)!r} holds {config.num_runs} runs ({', '.join(labels)}); choose one with --run K "
            f"(0..{config.num_runs - 1})"
        )
    index = 0 if run is None else int(run)
    if not 0 <= index < config.num_runs:
        raise ConfigError(
            f"run {index} does not exist in {str(path)!r}: its config has {config.num_runs} run(s), indices "
            f"0..{config.num_runs - 1} ({', '.join(labels)})"
        )
    config, trainer, episode = load_trainer(run_dir, checkpoint)
    policy = trainer.policy_for_run(index)
    temperature = (
        trainer.last_temperature(index) if config.eval_temperature == "checkpoint" else float(config.eval_temperature)
    )
    zones = config.run_zone_schedules()
    seed = config.run_seeds()[index]
    from ctma import __version__

    spec = TeamSpec(
        name=name or labels[index],
        description=(
            f"run {labels[index]} of {config.name} (seed {seed}, {config.culture.id} culture, "
            f"T0 = {config.run_learn_configs()[index].t0:g}) after {episode} of {config.episodes} training "
            f"episodes x {config.steps} steps"
        ),
        num_agents=trainer.num_agents,
        temperature=temperature,
        networks=networks_spec(policy, sha256_hex(tensor_file_bytes(policy))),
        culture=config.culture,
        zones=[zones[index]] if zones else config.zone_schedules(),
        leader=None,
        game=config.env,
        evaluation=EvaluationSpec(
            kind="protocol",
            protocol=EvalProtocolConfig.model_validate(config.evaluation_protocol().model_dump()),
            seed_rule="train-checkpoint",
            seed=seed,
            checkpoint=episode,
        ),
        provenance=Provenance(
            source="train",
            preset=config.name,
            run_label=labels[index],
            seed=seed,
            checkpoint_episode=episode,
            budget=Budget(episodes=config.episodes, steps=config.steps),
            config_fingerprint=str(run_dir.info["fingerprint"]),
            ctma_version=__version__,
        ),
    )
    return NetworkTeam(spec, policy, str(path), "train", device=device)


def team_from_pipeline_run(path: str | Path, *, name: str | None = None, device: Any = "cpu") -> NetworkTeam:
    """The team a pipeline run's strategist chose, as networks with a leader: evaluated as the pipeline's
    evaluate step evaluates it (its game, episodes and steps, the ``pipeline`` seed rule), so the default
    evaluation of the team equals the pipeline's ``eval.json`` row.

    Args:
        path: The pipeline run directory (its strategist step finished).
        name: The team's name (default: the pipeline's name).
        device: Where the networks act.

    Raises:
        ConfigError / RunDirError: If the strategist has not chosen yet, or chose a follower that has no trained
            networks (a scripted follower).
    """
    from ctma.eval.protocol import EvalProtocolConfig
    from ctma.roles.refs import RoleRef
    from ctma.roles.world import Problem

    team = pipeline_team(Path(path), device=device)
    candidates = team.strategist.config.candidates
    follower = candidates.follower(team.choice.follower_id)
    if follower.id == "split":
        networks = _split_networks(follower.params, device)
        temperature: Any = float(follower.params.get("temperature", 1.0))
    elif follower.id == "handoff":
        networks = _handoff_networks(follower.params, device)
        temperature = float(follower.params.get("temperature", 1.0))
    else:
        run_dir = follower.params.get("run_dir")
        if follower.id != "reinforce" or not run_dir:
            raise ConfigError(
                f"the strategist of {str(path)!r} chose the follower {follower.name!r} ({follower.id}), which has "
                "no trained networks to export; only trained follower teams (reinforce, or split or handed off "
                "between them) can be"
            )
        networks = team_from_train_run(run_dir, run=0, device=device)
        temperature = follower.params.get("eval_temperature", "final")
    leader = candidates.leader(team.choice.leader_id)
    settings = team.config.evaluation
    problem = Problem.model_validate(team.problem.model_dump(include=set(Problem.model_fields)))
    spec = TeamSpec.model_validate(
        {
            **networks.spec.model_dump(),
            "name": name or team.config.name,
            "description": f"{team.label}; its followers: {networks.spec.description}",
            "temperature": networks.spec.temperature if temperature == "final" else float(temperature),
            "leader": RoleRef(id=leader.id, name=leader.name, params=leader.params).model_dump(),
            "problem": problem.model_dump(mode="json"),
            "game": team.config.game.model_copy(update={"episode_length": settings.steps}),
            "evaluation": EvaluationSpec(
                kind="leader",
                protocol=EvalProtocolConfig(
                    episodes=settings.episodes, steps=settings.steps, crossed_region=team.config.crossed_region
                ),
                seed_rule="pipeline",
                seed=team.default_seed,
            ).model_dump(),
            "provenance": {**networks.spec.provenance.model_dump(), "source": "pipeline"},
        }
    )
    return NetworkTeam(
        spec, networks.policy, str(path), "pipeline", device=device, then_policy=networks.then_policy,
        after_policy=networks.after_policy,
    )


def _split_networks(params: dict[str, Any], device: Any) -> NetworkTeam:
    """A split follower team (:class:`~ctma.roles.split.SplitFollower` params) as networks: the combined policy,
    each part's provenance, the first part's culture and zones at the top level."""
    from ctma.roles.split import SplitFollowerConfig, combine_parts

    config = SplitFollowerConfig.model_validate(params)
    teams = [team_from_train_run(part.run_dir, run=0, checkpoint=part.checkpoint) for part in config.parts]
    # A part's chosen members (clones included) are exported as the networks its agents act with.
    policy = combine_parts(list(config.parts), [_chosen_members(t.policy, p) for p, t in zip(config.parts, teams,
                                                                                              strict=True)])
    parts = [
        TeamPart(agents=part.agents, culture=t.spec.culture, zones=t.spec.zones, provenance=t.spec.provenance)
        for part, t in zip(config.parts, teams, strict=True)
    ]
    shares = "; ".join(f"agents {p.agents}: {t.spec.description}{_part_members_text(p)}"
                       for p, t in zip(config.parts, teams, strict=True))
    spec = teams[0].spec.model_copy(
        update={
            "name": "split",
            "description": f"a split team ({shares})",
            "num_agents": config.num_agents,
            "temperature": config.temperature,
            "networks": networks_spec(policy, sha256_hex(tensor_file_bytes(policy))),
            "parts": parts,
        }
    )
    return NetworkTeam(TeamSpec.model_validate(spec.model_dump()), policy, teams[0].source, "train", device=device)


def _handoff_networks(params: dict[str, Any], device: Any) -> NetworkTeam:
    """A handoff follower team (:class:`~ctma.roles.handoff.HandoffFollower` params) as networks: the first
    team's spec at the top level, the second team's networks, culture, zones and provenance in ``handoff``."""
    from ctma.roles.handoff import HandoffFollowerConfig

    config = HandoffFollowerConfig.model_validate(params)
    first = team_from_train_run(config.first.run_dir, run=0, checkpoint=config.first.checkpoint)
    then = team_from_train_run(config.then.run_dir, run=0, checkpoint=config.then.checkpoint)
    if then.policy.num_members != first.policy.num_members:
        raise ConfigError(
            f"handoff teams must be of one size: first has {first.policy.num_members} agents, "
            f"then {then.policy.num_members}"
        )
    # Members chosen from a team are exported as the networks the agents act with (clones included).
    first_policy, then_policy = _chosen_members(first.policy, config.first), _chosen_members(then.policy, config.then)
    after_policy = None
    if config.after_handoff is not None:
        after = team_from_train_run(config.after_handoff.run_dir, run=0, checkpoint=config.after_handoff.checkpoint)
        after_policy = _chosen_members(after.policy, config.after_handoff)
    handoff = HandoffNetworks(
        networks=networks_spec(then_policy, sha256_hex(tensor_file_bytes(then_policy)), THEN_NETWORKS_FILE),
        after_networks=None if after_policy is None else networks_spec(
            after_policy, sha256_hex(tensor_file_bytes(after_policy)), AFTER_NETWORKS_FILE),
        then_sees_zone=config.then_sees_zone,
        follow_from=config.follow_from,
        keepers_until=config.keepers_until,
        keeper_window=config.keeper_window,
        culture=then.spec.culture,
        zones=then.spec.zones,
        provenance=then.spec.provenance,
    )
    spec = first.spec.model_copy(
        update={
            "name": "handoff",
            "description": (
                f"a late-call team ({then.spec.description} until step {config.follow_from}, then for the agents "
                f"not yet in the zone {first.spec.description} until they eat in it)"
                if config.follow_from
                else f"a handoff team ({first.spec.description}, then {then.spec.description})"
            ) + _members_text(config),
            "temperature": config.temperature,
            "networks": networks_spec(first_policy, sha256_hex(tensor_file_bytes(first_policy))),
            "handoff": handoff,
        }
    )
    return NetworkTeam(
        TeamSpec.model_validate(spec.model_dump()), first_policy, first.source, "train", device=device,
        then_policy=then_policy, after_policy=after_policy,
    )


def _chosen_members(policy: BatchedTeamPolicy, run: Any) -> BatchedTeamPolicy:
    """``policy`` with the members ``run`` (a :class:`~ctma.roles.assembled.TrainedRun`) chooses, if any."""
    from ctma.roles.assembled import with_members

    return policy if run.members is None else with_members(policy, run.members, what=run.run_dir)


def _part_members_text(part: Any) -> str:
    """Which members a split part's agents act as ("" when each acts as itself)."""
    if part.members is None:
        return ""
    chosen = sorted(set(part.members))
    plural = "s" if len(chosen) > 1 else ""
    return f", acting as member{plural} {', '.join(map(str, chosen))} of {Path(part.run_dir).name}"


def _members_text(config: Any) -> str:
    """What a handoff team's chosen members are, for its description ("" when every agent acts as itself)."""
    parts = []
    for what, run in (("follows", config.first), ("eats at home", config.then),
                      ("eats once handed off", config.after_handoff)):
        if run is not None and run.members is not None:
            chosen = sorted(set(run.members))
            parts.append(f"{what} as member{'s' if len(chosen) > 1 else ''} {', '.join(map(str, chosen))} of "
                         f"{Path(run.run_dir).name}")
    return f"; every agent {'; '.join(parts)}" if parts else ""


def lead_team(
    team: NetworkTeam,
    leader: Any,
    *,
    episodes: int = 30,
    steps: int = 500,
    seed: int | None = None,
    crossed_region: Any = None,
    problem: Any = None,
) -> NetworkTeam:
    """The same follower networks with a leader moving their zone, evaluated as a pipeline's evaluate step
    evaluates its team (``episodes`` x ``steps`` on the team's game, the ``pipeline`` seed rule).

    Args:
        team: A team of follower networks (e.g. :func:`team_from_train_run`).
        leader: A :class:`~ctma.roles.refs.RoleRef` or its mapping, e.g. ``{"id": "paper-T8", "name": "T8"}``.
        episodes: Evaluation episodes.
        steps: Steps per episode.
        seed: The default evaluation seed (default: the team's).
        crossed_region: The crossed metric's region (default: the team's protocol's).
        problem: A :class:`~ctma.roles.world.Problem` (or its mapping) for goal-directed leaders.

    Raises:
        ConfigError: If the leader is not a registered leader, or a budget is out of range.

    Example:
        >>> followers = team_from_train_run("runs/traj_T8", run=0)  # doctest: +SKIP
        >>> lead_team(followers, {"id": "paper-T8"}).evaluate().cases[0].crossed_mean  # doctest: +SKIP
    """
    from ctma.config import build
    from ctma.roles.refs import RoleRef
    from ctma.roles.strategist import LeaderCandidate, make_candidate_leader

    ref = build(RoleRef, leader) if not isinstance(leader, RoleRef) else leader
    make_candidate_leader(build(LeaderCandidate, ref.model_dump()))  # an unknown id or bad params fail here
    region = crossed_region if crossed_region is not None else team.spec.evaluation.protocol.crossed_region
    protocol = build(EvalProtocolConfig, {"episodes": episodes, "steps": steps, "crossed_region": region})
    evaluation = EvaluationSpec(
        kind="leader", protocol=protocol, seed_rule="pipeline", seed=team.default_seed if seed is None else seed
    )
    problem_data = problem.model_dump(mode="json") if hasattr(problem, "model_dump") else problem
    spec = team.spec.model_copy(
        update={
            "leader": ref,
            "problem": problem_data,
            "game": team.spec.game.model_copy(update={"episode_length": steps}),
            "evaluation": evaluation,
        }
    )
    return NetworkTeam(TeamSpec.model_validate(spec.model_dump()), team.policy, team.source, team.kind,
                       device=next(team.policy.parameters()).device, then_policy=team.then_policy,
                       after_policy=team.after_policy)


__all__ = [
    "PRETRAINED_PREFIX",
    "lead_team",
    "load_pretrained",
    "load_team",
    "is_pipeline_run",
    "pipeline_team",
    "pretrained_root",
    "shipped_team_names",
    "team_from_pipeline_run",
    "team_from_train_run",
]
