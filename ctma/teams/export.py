"""Write a team directory (``team.json`` and ``networks.safetensors``) atomically and deterministically.

:func:`export_team` takes one run's checkpoint of a ``ctma train`` run directory, or a pipeline run's chosen
team (:func:`~ctma.teams.loading.team_from_pipeline_run`); the same run, checkpoint and name always give
byte-identical files (no timestamps, fixed key order, the tensors in a fixed order). The new
directory is written beside the target under a temporary name and moved into place in one rename, so a
reader sees the old team or the new one, never half of one.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from ctma.config import ConfigError
from ctma.io.files import atomic_write_bytes, atomic_write_text
from ctma.teams.loading import is_pipeline_run, team_from_pipeline_run, team_from_train_run
from ctma.teams.spec import SPEC_FILE, TeamSpec, sha256_hex, team_json_text, tensor_file_bytes, tensor_files
from ctma.teams.teams import NetworkTeam

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


def package_pretrained_dir() -> Path:
    """The folder the registered shipped teams lie in (the Crossing's ``ctma/games/crossing/pretrained`` in the
    source tree), where shipped teams are exported to by default (:func:`ctma.teams.loading.pretrained_root`)."""
    from ctma.teams.loading import pretrained_root

    return pretrained_root()


def check_name(name: str) -> str:
    """``name`` if it can name a shipped team (lower-case letters, digits, ``_`` and ``-``).

    Raises:
        ConfigError: Naming what is allowed.
    """
    if not NAME_PATTERN.match(name):
        raise ConfigError(
            f"team name {name!r} is not allowed: use 1-64 lower-case letters, digits, '_' or '-', starting "
            "with a letter or digit"
        )
    return name


def export_team(
    run_dir: str | Path,
    name: str,
    *,
    run: int | None = None,
    checkpoint: int | None = None,
    out: str | Path | None = None,
) -> Path:
    """Export one run's checkpoint of a training run directory, or the team a pipeline run's strategist chose
    (its trained followers' networks and its leader), as the team ``name``.

    Args:
        run_dir: The ``ctma train`` or pipeline run directory (only read).
        name: The team's name (its folder, and ``pretrained:NAME`` once shipped).
        run: Which run of the config (needed when it has several).
        checkpoint: The checkpoint's episode count (default: the latest).
        out: The folder the team directory goes into (default: the shipped teams' folder,
            :func:`package_pretrained_dir`).

    Returns:
        The team directory written.

    Raises:
        ConfigError / RunDirError: For a bad name, run or checkpoint (nothing is written).
    """
    check_name(name)
    if is_pipeline_run(Path(run_dir)):
        if run is not None or checkpoint is not None:
            raise ConfigError("--run and --checkpoint choose among a training run directory's networks only")
        team = team_from_pipeline_run(run_dir, name=name)
    else:
        team = team_from_train_run(run_dir, run=run, checkpoint=checkpoint, name=name)
    return write_team_dir(team, Path(out) if out is not None else package_pretrained_dir())


def write_team_dir(team: NetworkTeam, root: Path) -> Path:
    """Write ``team`` as ``root/<its name>/`` atomically (replacing a team of that name)."""
    spec: TeamSpec = team.spec
    # Every tensor file the spec names with its bytes, checked against the digest the spec records (NetworkTeam
    # holds a policy for each, whichever follower exported them).
    payloads = {}
    for networks in tensor_files(spec):
        payloads[networks.file] = tensor_file_bytes(team.files[networks.file].cpu())
        if sha256_hex(payloads[networks.file]) != networks.sha256:
            raise ConfigError(f"team {spec.name}: its {networks.file} differs from the SHA-256 its spec records")
    target = root / spec.name
    staging = root / f".{spec.name}.tmp-{os.getpid()}"
    old = root / f".{spec.name}.old-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir(parents=True)
        for file, payload in payloads.items():
            atomic_write_bytes(staging / file, payload)
        atomic_write_text(staging / SPEC_FILE, team_json_text(spec))
        if target.exists():
            os.replace(target, old)
        os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if old.exists() and not target.exists():
            os.replace(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return target


__all__ = ["NAME_PATTERN", "check_name", "export_team", "package_pretrained_dir", "write_team_dir"]
