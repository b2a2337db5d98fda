"""TEAM arguments: a training run directory, a pipeline run directory or a shipped team ``pretrained:NAME``.

:func:`load_team` turns one into a :class:`~ctma.teams.teams.Team`; :func:`team_from_train_run` builds the
:class:`~ctma.teams.spec.TeamSpec` of one run's checkpoint (what :mod:`ctma.teams.export` writes out).
Shipped teams are the team directories games and plugins register (:func:`ctma.registry.register_team`; the
Crossing's are package data of :mod:`ctma.games.crossing`), read through :mod:`importlib.resources`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from ctma.config import ConfigError, build
from ctma.eval.protocol import EvalProtocolConfig
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.refs import RoleRef
from ctma.teams.spec import (
    NETWORKS_FILE,
    SPEC_FILE,
    Budget,
    EvaluationSpec,
    FollowerRecord,
    NetworksSpec,
    Provenance,
    TeamSpec,
    implied_by_layout,
    networks_spec,
    read_networks,
    read_team_dir,
    sha256_hex,
    tensor_file_bytes,
    tensor_files,
)
from ctma.teams.teams import NetworkTeam, PipelineTeam, Team

if TYPE_CHECKING:
    from ctma.roles.base import Follower

PRETRAINED_PREFIX = "pretrained:"


def team_folder(name: str) -> Any:
    """The team directory registered as the shipped team ``name`` (:func:`ctma.registry.register_team`): a path
    or an ``importlib.resources`` traversable.

    Raises:
        ConfigError: For a name no game or plugin registered, listing the registered ones.
    """
    from ctma import registry

    names = shipped_team_names()
    if name not in names:
        shipped = ", ".join(f"{PRETRAINED_PREFIX}{n}" for n in names) or "none"
        raise ConfigError(f"no shipped team {PRETRAINED_PREFIX}{name}; shipped teams: {shipped}")
    return registry.spec(registry.TEAM, name).make()


def pretrained_root() -> Path:
    """The folder the registered shipped teams lie in, when they share one (the Crossing's package data
    ``ctma/games/crossing/pretrained``): where ``scripts/export_team.py`` writes a new team by default.

    Raises:
        ConfigError: If no team is registered, or the registered teams lie in different folders.
    """
    import os

    folders = {os.path.dirname(str(team_folder(name))) for name in shipped_team_names()}
    if len(folders) != 1:
        found = ", ".join(sorted(folders)) or "none"
        raise ConfigError(f"the shipped teams lie in no single folder (folders: {found}): name the folder")
    return Path(folders.pop())


def shipped_team_names() -> list[str]:
    """The names of the shipped teams (``pretrained:NAME``) games and plugins registered, sorted."""
    from ctma import registry

    return registry.ids(registry.TEAM)


def load_pretrained(name: str, device: Any = "cpu") -> NetworkTeam:
    """The shipped team ``name``, its tensors checked against the SHA-256 in its ``team.json``.

    Raises:
        ConfigError: For a name that is not shipped (listing the shipped ones) or a changed tensor file.
    """
    source = f"{PRETRAINED_PREFIX}{name}"
    return _read_network_team(team_folder(name), source, "pretrained", device)


def _read_network_team(path: Any, source: str, kind: Any, device: Any) -> NetworkTeam:
    """A team directory's team: its spec and every tensor file it names, each checked against its SHA-256; its
    follower (the one it records, or the built-in its layout implies) rebuilds the actors."""
    spec, policy = read_team_dir(path, source)
    others = {entry.file: read_networks(path, entry, source) for entry in tensor_files(spec)[1:]}
    return NetworkTeam(spec, policy, source, kind, device=device, networks=others)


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
    from ctma.version import __version__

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
    try:
        networks = team_from_follower(follower, device=device)
    except ConfigError as error:
        raise ConfigError(f"the strategist of {str(path)!r} chose the follower {follower.name!r}: {error}") from None
    leader = candidates.leader(team.choice.leader_id)
    settings = team.config.evaluation
    problem = Problem.model_validate(team.problem.model_dump(include=set(Problem.model_fields)))
    spec = TeamSpec.model_validate(
        {
            **networks.spec.model_dump(),
            "name": name or team.config.name,
            "description": f"{team.label}; its followers: {networks.spec.description}",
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
    return NetworkTeam(spec, networks.policy, str(path), "pipeline", device=device, networks=networks.networks)


class _Exporter:
    """What :func:`team_from_follower` lends a follower exporting itself (:class:`~ctma.roles.base.TeamExporter`)."""

    def trained(self, run_dir: str | Path, checkpoint: int | None = None) -> NetworkTeam:
        return team_from_train_run(run_dir, run=0, checkpoint=checkpoint)

    def networks_entry(self, policy: BatchedTeamPolicy, file: str) -> NetworksSpec:
        return networks_spec(policy, sha256_hex(tensor_file_bytes(policy)), file)


def team_from_follower(
    follower: Follower | RoleRef | dict[str, Any], *, name: str | None = None, device: Any = "cpu"
) -> NetworkTeam:
    """A follower role as a team of networks, through its own export (:meth:`Follower.export_team_part
    <ctma.roles.base.Follower.export_team_part>`): any registered follower that implements it, a plugin's too.
    The team is evaluated as the follower's export says (its trained run's own evaluation, for the built-ins);
    :func:`lead_team` puts a leader over it, :func:`~ctma.teams.export.write_team_dir` writes it.

    Args:
        follower: A follower instance, or its registry id and config (a :class:`~ctma.roles.refs.RoleRef`, a
            strategist's follower candidate or their mapping).
        name: The team's name (default: the one the follower's export gives).
        device: Where the networks act.

    Raises:
        ConfigError: If the follower is unknown, cannot be exported (naming it and the method to implement), or
            exports something that is no team (no ``networks.safetensors``, an unsafe file name, a bad value).
    """
    from ctma.roles.base import Follower, make_role

    if not isinstance(follower, Follower):
        ref = follower if isinstance(follower, RoleRef) else build(RoleRef, _as_ref(follower))
        try:
            made = make_role("follower", ref.id, ref.params)
        except KeyError as error:
            raise ConfigError(f"{error.args[0]} (load the plugin that registers it: ctma --plugin MODULE_OR_FILE)"
                              ) from None
        assert isinstance(made, Follower)  # the follower namespace holds Follower classes only
        follower = made
    role_id = follower.id or type(follower).__name__
    exported = follower.export_team_part(_Exporter())
    files = dict(exported.networks)
    main = files.pop(NETWORKS_FILE, None)
    for file, policy in [(NETWORKS_FILE, main), *files.items()]:
        if not isinstance(policy, BatchedTeamPolicy):
            raise ConfigError(f"follower {role_id!r} exported {file!r} as {type(policy).__name__}, not the "
                              "networks of a team (a BatchedTeamPolicy); its export must give networks.safetensors")
    assert main is not None  # checked above
    data = {key: value for key, value in dict(exported.spec).items() if key not in ("networks", "follower", "sha256")}
    if name is not None:
        data["name"] = name
    data["networks"] = networks_spec(main, sha256_hex(tensor_file_bytes(main))).model_dump()
    named = {entry.file for entry in tensor_files(_exported_spec(data, role_id))}
    record = FollowerRecord(
        id=role_id,
        params=dict(exported.params),
        networks=[networks_spec(p, sha256_hex(tensor_file_bytes(p)), f) for f, p in files.items() if f not in named],
    )
    spec = _exported_spec({**data, "follower": record.model_dump()}, role_id)
    if implied_by_layout(spec, record):  # a built-in's team.json stays as it always was
        spec = spec.model_copy(update={"follower": None})
    source = getattr(follower, "run_dir", None) or f"follower {role_id}"
    return NetworkTeam(spec, main, str(source), "train", device=device, networks=files)


def _exported_spec(data: dict[str, Any], role_id: str) -> TeamSpec:
    """The :class:`TeamSpec` of a follower's export, a bad value named as the follower's."""
    try:
        return build(TeamSpec, data)
    except ConfigError as error:
        raise ConfigError(f"the team follower {role_id!r} exports is invalid: {error}") from None


def _as_ref(follower: Any) -> dict[str, Any]:
    """A follower candidate or mapping as :class:`~ctma.roles.refs.RoleRef` fields."""
    if hasattr(follower, "model_dump"):
        follower = follower.model_dump()
    return {key: follower[key] for key in ("id", "name", "params") if key in follower}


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
                       device=next(team.policy.parameters()).device, networks=team.networks)


__all__ = [
    "PRETRAINED_PREFIX",
    "lead_team",
    "load_pretrained",
    "load_team",
    "is_pipeline_run",
    "pipeline_team",
    "pretrained_root",
    "shipped_team_names",
    "team_folder",
    "team_from_follower",
    "team_from_pipeline_run",
    "team_from_train_run",
]
