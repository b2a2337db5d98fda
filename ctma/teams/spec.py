"""What a shipped team is on disk: ``team.json`` (:class:`TeamSpec`) beside ``networks.safetensors``.

A team directory holds only what acting and evaluating need: the followers' networks (one stacked tensor per
parameter of the paper's network, its leading axis the networks; no optimizer state), the sampling
temperature, the leader (a registry id and its config, or none), the game, the evaluation and its seed rule,
and where the networks came from. The SHA-256 of ``networks.safetensors`` is recorded in ``team.json``, and
``team.json``'s own ``sha256`` covers every other value in it (the temperature, the leader, the game, the seed
rule, the tensor files' names and digests), so a changed tensor file or an edited value is refused when the team
is read (:func:`read_team_dir`), not evaluated under the same name. Tensor file names follow the safe-name rule
(:func:`ctma.config.check_safe_name`) and are read only from inside the team directory, never through a
symbolic link out of it. A ``team.json`` of the earlier format ``ctma-team-v1`` (no digest of its own) is
refused with how to re-export it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Final, Literal

import torch
from pydantic import Field, model_validator
from safetensors import SafetensorError
from safetensors.torch import load as safetensors_load
from safetensors.torch import save as safetensors_save

from ctma.config import ConfigError, SafeName, StrictModel, build
from ctma.cultures import CultureConfig
from ctma.eval.protocol import EvalProtocolConfig
from ctma.learn.networks import BatchedTeamPolicy
from ctma.roles.base import TEAM_NETWORKS_FILE
from ctma.roles.handoff import AFTER_NETWORKS_FILE, THEN_NETWORKS_FILE
from ctma.roles.refs import RoleRef
from ctma.sims.games import AnyGameConfig
from ctma.sims.zones import ZoneScheduleConfig

FORMAT: Final = "ctma-team-v2"
LEGACY_FORMATS: Final = ("ctma-team-v1",)
TENSOR_FILE_FORMAT: Final = "ctma-team-v1"
"""The format recorded in the tensor files' own metadata (unchanged since v1, so their bytes and digests are)."""
SPEC_FILE = "team.json"
NETWORKS_FILE = TEAM_NETWORKS_FILE

SeedRule = Literal["train-checkpoint", "pipeline"]
"""How the evaluation seed S seeds a team's actors.

* ``train-checkpoint`` (``ctma train``'s evaluation of a checkpoint, as the grids evaluate): case ``c`` of the
  protocol gets the actor seed ``derive_seed(derive_seed(S, "eval", checkpoint), c)``; S is the training
  run's seed by default, so the default evaluation is the one the grid published.
* ``pipeline`` (the pipeline's evaluate step): ``E = derive_seed(S, "evaluate")`` seeds the episodes, the
  leader with ``derive_seed(E, "leader")`` and the followers with ``derive_seed(E, "follower")``; S is the
  pipeline's seed by default.
"""

SEED_RULE_TEXT: dict[str, str] = {
    "train-checkpoint": 'case c acts with seed derive_seed(derive_seed(S, "eval", checkpoint), c)',
    "pipeline": 'E = derive_seed(S, "evaluate"); leader derive_seed(E, "leader"), followers derive_seed(E, "follower")',
}


class NetworksSpec(StrictModel):
    """The followers' networks: how to rebuild the policy from ``networks.safetensors``."""

    file: SafeName = Field(NETWORKS_FILE, description="the tensor file, beside team.json (a safe name)")
    sha256: str = Field(..., min_length=64, max_length=64, description="SHA-256 of the tensor file's bytes")
    num_networks: int = Field(..., ge=1)
    members_per_network: int = Field(1, ge=1, description="agents per network (1: one network per agent)")
    norm: Literal["instance", "none"] = "instance"
    stable_norm: bool = True
    skip_empty_layers: bool = True
    view_width: int = Field(10, ge=1)
    view_depth: int = Field(20, ge=1)


class EvaluationSpec(StrictModel):
    """The team's evaluation: the protocol, whether a leader moves the zone, and the seed rule."""

    kind: Literal["protocol", "leader"] = Field(
        ..., description="protocol: the protocol moves the zone (none for a baseline); leader: the team's leader"
    )
    protocol: EvalProtocolConfig = Field(
        ..., description="episodes, steps, crossed region and confidence (and, for kind protocol, the cases)"
    )
    seed_rule: SeedRule
    seed: int = Field(..., ge=0, description="the default evaluation seed S (the team's own evaluation)")
    checkpoint: int | None = Field(None, ge=1, description="train-checkpoint: the checkpoint's episode count")
    seed_rule_text: str = Field("", description="the seed rule in words (filled in from seed_rule)")

    @model_validator(mode="before")
    @classmethod
    def _rule_in_words(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("seed_rule") in SEED_RULE_TEXT:
            return {**data, "seed_rule_text": SEED_RULE_TEXT[data["seed_rule"]]}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> EvaluationSpec:
        expected = {"protocol": "train-checkpoint", "leader": "pipeline"}[self.kind]
        if self.seed_rule != expected:
            raise ValueError(
                f"an evaluation of kind {self.kind!r} takes seed_rule {expected!r}, got {self.seed_rule!r}"
            )
        if self.kind == "protocol" and self.checkpoint is None:
            raise ValueError("seed_rule 'train-checkpoint' needs the checkpoint's episode count")
        return self


class Budget(StrictModel):
    """The training budget of the followers' networks."""

    episodes: int = Field(..., ge=1)
    steps: int = Field(..., ge=1, description="steps per training episode")


class Provenance(StrictModel):
    """Where the networks came from."""

    source: Literal["train", "pipeline"] = Field(..., description="a ctma train run, or a pipeline run")
    preset: str = Field(..., description="the training config's name (the paper preset for a grid run)")
    run_label: str = Field(..., description="the run of the config the networks are")
    seed: int = Field(..., ge=0, description="the run's training seed")
    checkpoint_episode: int = Field(..., ge=1)
    budget: Budget
    config_fingerprint: str = Field(..., description="the training config's fingerprint (run.json)")
    ctma_version: str = Field(..., description="the ctma version that exported the team")


class TeamPart(StrictModel):
    """One trained team's share of a split team (:class:`~ctma.roles.split.SplitFollower`)."""

    agents: list[int] = Field(..., min_length=1, description="the agents acting with this team's networks")
    culture: CultureConfig = Field(..., description="the culture this team trained under")
    zones: list[ZoneScheduleConfig] = Field(..., description="the zone schedules this team trained with")
    provenance: Provenance


class HandoffNetworks(StrictModel):
    """A handoff team's second networks (:class:`~ctma.roles.handoff.HandoffFollower`): what each agent acts with
    once it has eaten inside the zone (the top-level networks, culture, zones and provenance are the first
    team's)."""

    networks: NetworksSpec = Field(..., description="the second team's tensor file (then.safetensors)")
    after_networks: NetworksSpec | None = Field(
        None,
        description="the networks each agent acts with once it has eaten inside the zone (after.safetensors, "
        "e.g. the clones of the second team's best harvester); none: the second team's",
    )
    then_sees_zone: bool = Field(False, description="whether these networks see the target zone")
    follow_from: int = Field(
        0, ge=0, description="the step from which agents that have not eaten in the zone follow it (before: these)"
    )
    keepers_until: int | None = Field(
        None,
        ge=0,
        description="agents that ate outside the zone lately act with these until this step (none: no keepers)",
    )
    keeper_window: int = Field(32, ge=1, description="steps since an agent last ate outside the zone, for a keeper")
    culture: CultureConfig = Field(..., description="the culture the second team trained under")
    zones: list[ZoneScheduleConfig] = Field(..., description="the zone schedules the second team trained with")
    provenance: Provenance


class FollowerRecord(StrictModel):
    """The follower role that rebuilds a team's actors (:meth:`ctma.roles.base.Follower.restore_team_part`) and
    what it recorded of itself. Absent from a ``team.json`` whose layout already names its follower (every
    ``ctma-team-v2`` file written before this field: see :func:`follower_record`)."""

    id: str = Field(..., min_length=1, description="the follower's registry id (a plugin's: load it with --plugin)")
    params: dict[str, Any] = Field(default_factory=dict, description="what the follower recorded to be rebuilt")
    networks: list[NetworksSpec] = Field(
        default_factory=list, description="the follower's own tensor files beyond the top-level networks"
    )


LAYOUT_FOLLOWERS: Final = (("handoff", "handoff"), ("parts", "split"))
"""A ``team.json`` without ``follower``: the built-in follower its layout implies, by the first field it has
(a handoff team's ``handoff``, a split team's ``parts``), else :data:`LAYOUT_DEFAULT_FOLLOWER`. A format rule of
the files written before ``follower`` existed, so that they load exactly as before and their bytes stay."""
LAYOUT_DEFAULT_FOLLOWER: Final = "reinforce"


class TeamSpec(StrictModel):
    """``team.json``: everything evaluating a shipped team needs, and its provenance."""

    format: Literal["ctma-team-v2"] = FORMAT
    name: SafeName = Field(..., description="the team's name (its folder: a safe name)")
    description: str = ""
    num_agents: int = Field(..., ge=1)
    temperature: float = Field(..., gt=0, description="the followers' sampling temperature")
    networks: NetworksSpec
    culture: CultureConfig = Field(..., description="the culture the followers trained under")
    zones: list[ZoneScheduleConfig] = Field(..., description="the zone schedules the followers trained with")
    leader: RoleRef | None = Field(None, description="the leader that moves the zone (None: no zone)")
    problem: dict[str, Any] | None = Field(None, description="kind leader: the problem the leader is reset with")
    game: AnyGameConfig = Field(..., description="the game the team is evaluated in")
    evaluation: EvaluationSpec
    provenance: Provenance
    parts: list[TeamPart] = Field(
        default_factory=list,
        description="a split team: which agents act with which trained team's networks (the top-level "
        "culture, zones and provenance are the first part's); empty for one trained team",
    )
    handoff: HandoffNetworks | None = Field(
        None, description="a handoff team: the networks each agent acts with after eating inside the zone"
    )
    follower: FollowerRecord | None = Field(
        None, description="the follower that rebuilds the team's actors (none: the one its layout implies)"
    )

    @model_validator(mode="after")
    def _parts_cover_the_team(self) -> TeamSpec:
        if self.parts and self.handoff is not None:
            raise ValueError("a team is split by agent (parts) or handed off in time (handoff), not both")
        if self.parts:
            from ctma.roles.split import check_agents_cover

            check_agents_cover([part.agents for part in self.parts], self.num_agents)
        return self

    @model_validator(mode="after")
    def _region_on_the_map(self) -> TeamSpec:
        from ctma.sims.protocol import check_zone

        # Only a region the team names is checked: one left unset counts the game's own metric over the game's
        # own region, and the default it holds is the default game's, which need not fit another game's map.
        grid = getattr(self.game, "grid", None)
        protocol = self.evaluation.protocol
        if grid is not None and "crossed_region" in protocol.model_fields_set:
            check_zone(protocol.crossed_region, grid.width, grid.height, what="evaluation.protocol.crossed_region")
        return self

    @model_validator(mode="after")
    def _distinct_tensor_files(self) -> TeamSpec:
        names = [networks.file for networks in tensor_files(self)]
        if len(set(names)) != len(names):
            raise ValueError(f"a team's tensor files must have distinct names, got {names}")
        return self

    @model_validator(mode="after")
    def _leader_matches(self) -> TeamSpec:
        if (self.leader is not None) != (self.evaluation.kind == "leader"):
            raise ValueError("a team with a leader is evaluated with kind 'leader', one without with 'protocol'")
        return self


# ---------------------------------------------------------------------- networks <-> tensors


def policy_tensors(policy: BatchedTeamPolicy) -> dict[str, torch.Tensor]:
    """The stacked parameters of ``policy`` (leading axis: its networks), as CPU tensors for the file."""
    return {name: p.detach().cpu().contiguous().clone() for name, p in policy.stacked_parameters()}


def networks_spec(policy: BatchedTeamPolicy, sha256: str, file: str = NETWORKS_FILE) -> NetworksSpec:
    """The :class:`NetworksSpec` that rebuilds ``policy`` from its tensor file ``file`` (of digest ``sha256``)."""
    return NetworksSpec(
        file=file,
        sha256=sha256,
        num_networks=policy.num_networks,
        members_per_network=policy.members_per_network,
        norm=policy.norm_kind,
        stable_norm=policy.stable_norm,
        skip_empty_layers=policy.skip_empty_layers,
        view_width=policy.view_width,
        view_depth=policy.view_depth,
    )


def tensor_file_bytes(policy: BatchedTeamPolicy) -> bytes:
    """The bytes of ``networks.safetensors`` for ``policy`` (the same policy gives the same bytes)."""
    return bytes(safetensors_save(policy_tensors(policy), metadata={"format": TENSOR_FILE_FORMAT}))


def policy_from_tensors(tensors: dict[str, torch.Tensor], spec: NetworksSpec) -> BatchedTeamPolicy:
    """The policy a tensor file holds, rebuilt as :class:`NetworksSpec` describes it.

    Raises:
        ConfigError: If the tensors do not have the networks' shapes.
    """
    states = []
    for k in range(spec.num_networks):
        try:
            states.append({name: tensor[k] for name, tensor in tensors.items()})
        except IndexError:
            raise ConfigError(f"the tensor file holds fewer than {spec.num_networks} networks") from None
    try:
        return BatchedTeamPolicy.from_network_states(
            states,
            members_per_network=spec.members_per_network,
            stable_norm=spec.stable_norm,
            skip_empty_layers=spec.skip_empty_layers,
            view_width=spec.view_width,
            view_depth=spec.view_depth,
        )
    except ValueError as error:
        raise ConfigError(f"the tensor file does not hold the team's networks: {error}") from None


# ---------------------------------------------------------------------- team directories


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def spec_digest(data: dict[str, Any]) -> str:
    """SHA-256 (hex) of a ``team.json`` mapping without its own ``sha256``, as canonical JSON (sorted keys, no
    spaces): what ``team.json``'s ``sha256`` records."""
    entries = {key: value for key, value in data.items() if key != "sha256"}
    return sha256_hex(json.dumps(entries, sort_keys=True, separators=(",", ":")).encode("utf-8"))


def team_json_text(spec: TeamSpec) -> str:
    """``team.json``'s text (fixed key order and formatting: the same spec gives the same bytes; a team without
    a handoff has no ``handoff`` key), ending in the ``sha256`` of everything before it."""
    exclude: dict[str, Any] = (
        {"handoff": True} if spec.handoff is None
        else {"handoff": {"after_networks"}} if spec.handoff.after_networks is None else {}
    )  # keys a team without them never had, so that its bytes stay as they were
    if spec.follower is None:
        exclude["follower"] = True
    data = spec.model_dump(mode="json", exclude=exclude or None)
    data["sha256"] = spec_digest(data)
    return json.dumps(data, indent=2) + "\n"


def read_team_dir(path: Path | Any, where: str) -> tuple[TeamSpec, BatchedTeamPolicy]:
    """Read a team directory (a path or an ``importlib.resources`` traversable): its spec and policy.

    Args:
        path: The directory holding ``team.json`` and the tensor file.
        where: How errors name the team (e.g. ``"pretrained:baseline"``).

    Raises:
        ConfigError: If ``team.json`` is missing, invalid, of the earlier format or edited (it does not match
            its own ``sha256``), or the tensor file is missing, outside the directory, corrupt or does not match
            the SHA-256 recorded in ``team.json``.
    """
    spec_file = path / SPEC_FILE
    if not spec_file.is_file():
        raise ConfigError(f"team {where}: no {SPEC_FILE} in {str(path)!r}")
    _check_inside(path, spec_file, where)
    try:
        data = json.loads(spec_file.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"team {where}: {SPEC_FILE} is not JSON ({error})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"team {where}: {SPEC_FILE} must hold a JSON object")
    if data.get("format") in LEGACY_FORMATS:
        raise ConfigError(
            f"team {where}: {SPEC_FILE} is of the earlier format {data['format']!r}, whose values no digest "
            "covers; export the team again from its run directory (scripts/export_team.py RUN_DIR --name NAME), "
            "or, if you trust its values, rewrite it in the current format with ctma.teams.upgrade_team_dir(PATH)"
        )
    recorded = data.pop("sha256", None)
    if recorded != spec_digest(data):
        raise ConfigError(
            f"team {where}: {SPEC_FILE} does not match its own sha256 (a value in it was edited after the team "
            "was exported); restore it, or export the team again from its run directory"
        )
    spec = build(TeamSpec, data)
    return spec, read_networks(path, spec.networks, where)


def upgrade_team_dir(path: str | Path) -> Path:
    """Rewrite a team directory's ``team.json`` of an earlier format (``ctma-team-v1``) in the current one, its
    own ``sha256`` added (its tensor files are checked against the digests it records, and left as they are).

    Only for a team whose values you trust: the digest then vouches for them as they are.

    Returns:
        The ``team.json`` written.

    Raises:
        ConfigError: If it is not an earlier format's valid team, or a tensor file does not match.
    """
    from ctma.io.files import atomic_write_text

    path = Path(path)
    spec_file = path / SPEC_FILE
    _check_inside(path, spec_file, str(path))
    try:
        data = json.loads(spec_file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"team {str(path)!r}: cannot read {SPEC_FILE} ({error})") from None
    if not isinstance(data, dict) or data.get("format") not in LEGACY_FORMATS:
        raise ConfigError(f"team {str(path)!r}: {SPEC_FILE} is not of an earlier format {list(LEGACY_FORMATS)}")
    spec = build(TeamSpec, {**data, "format": FORMAT})
    for networks in tensor_files(spec):
        read_networks(path, networks, str(path))
    atomic_write_text(spec_file, team_json_text(spec))
    return spec_file


def tensor_files(spec: TeamSpec) -> list[NetworksSpec]:
    """Every tensor file a spec names, the top-level networks first."""
    files = [spec.networks]
    if spec.handoff is not None:
        files.append(spec.handoff.networks)
        if spec.handoff.after_networks is not None:
            files.append(spec.handoff.after_networks)
    if spec.follower is not None:
        files.extend(spec.follower.networks)
    return files


def follower_record(spec: TeamSpec) -> FollowerRecord:
    """The follower that rebuilds ``spec``'s actors: its own record, else the built-in its layout implies
    (:data:`LAYOUT_FOLLOWERS`)."""
    if spec.follower is not None:
        return spec.follower
    implied = next((fid for key, fid in LAYOUT_FOLLOWERS if getattr(spec, key)), LAYOUT_DEFAULT_FOLLOWER)
    return FollowerRecord(id=implied)


def implied_by_layout(spec: TeamSpec, record: FollowerRecord) -> bool:
    """Whether ``record`` says no more than ``spec``'s layout does (then ``team.json`` leaves it out, and a
    built-in team's bytes are those it always had)."""
    return record == follower_record(spec.model_copy(update={"follower": None}))


def _check_inside(directory: Path | Any, file: Path | Any, where: str) -> None:
    """Raise unless ``file`` lies inside ``directory`` once symbolic links are followed (for a traversable
    that is not a path, such as a file inside a zip, there are no links to follow)."""
    if not isinstance(directory, Path) or not isinstance(file, Path):
        return
    if not file.resolve().is_relative_to(directory.resolve()):
        raise ConfigError(
            f"team {where}: {file.name} is a symbolic link out of the team directory {str(directory)!r}; a "
            "team's files are read only from inside it"
        )


def read_networks(path: Path | Any, networks: NetworksSpec, where: str) -> BatchedTeamPolicy:
    """The policy of one tensor file of a team directory, checked against the SHA-256 its spec records.

    Raises:
        ConfigError: If the file is missing, corrupt or does not match the SHA-256.
    """
    tensor_file = path / networks.file  # a safe name (NetworksSpec): one entry of the directory
    if not tensor_file.is_file():
        raise ConfigError(f"team {where}: its tensor file {networks.file!r} is missing")
    _check_inside(path, tensor_file, where)
    payload = tensor_file.read_bytes()
    digest = sha256_hex(payload)
    if digest != networks.sha256:
        raise ConfigError(
            f"team {where}: {networks.file} does not match the SHA-256 in {SPEC_FILE} "
            f"(it is {digest[:12]}..., expected {networks.sha256[:12]}...): the file was changed or is corrupt"
        )
    try:
        tensors = safetensors_load(payload)
    except SafetensorError as error:
        raise ConfigError(f"team {where}: {networks.file} is not a safetensors file ({error})") from None
    return policy_from_tensors(tensors, networks)


__all__ = [
    "AFTER_NETWORKS_FILE",
    "Budget",
    "EvaluationSpec",
    "FORMAT",
    "FollowerRecord",
    "LAYOUT_DEFAULT_FOLLOWER",
    "LAYOUT_FOLLOWERS",
    "HandoffNetworks",
    "LEGACY_FORMATS",
    "NETWORKS_FILE",
    "THEN_NETWORKS_FILE",
    "NetworksSpec",
    "Provenance",
    "SEED_RULE_TEXT",
    "SPEC_FILE",
    "SeedRule",
    "TeamPart",
    "TeamSpec",
    "networks_spec",
    "policy_from_tensors",
    "follower_record",
    "implied_by_layout",
    "policy_tensors",
    "read_networks",
    "read_team_dir",
    "sha256_hex",
    "spec_digest",
    "team_json_text",
    "tensor_file_bytes",
    "tensor_files",
    "upgrade_team_dir",
]
