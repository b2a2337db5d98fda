"""Teams to evaluate: a ``ctma train`` run's checkpoint, the team a pipeline's strategist chose, or a team
shipped with the package (``pretrained:NAME``), all evaluated by one call.

* :func:`load_team` — a TEAM argument as ``ctma evaluate`` takes it, as a :class:`Team`.
* :meth:`Team.evaluate` — the team's evaluation (by default its own published one), a :class:`TeamEvaluation`
  with ``crossed_mean``, ``apples_per_agent_mean`` and their confidence intervals.
* :func:`shipped_team_names` — the shipped teams; :func:`export_team` writes one (``scripts/export_team.py``).
* :func:`team_from_follower` — any follower that exports itself (``Follower.export_team_part``, a plugin's too)
  as a team; :func:`write_team_dir` writes it, :func:`load_team` reads it back through its
  ``restore_team_part``.
* :class:`TeamSpec` — a shipped team's ``team.json`` (see docs/teams.md).

Example:
    >>> from ctma.teams import load_team                                     # doctest: +SKIP
    >>> result = load_team("pretrained:baseline").evaluate(episodes=4)
    >>> result.crossed_mean, result.apples_per_agent_mean
"""

from __future__ import annotations

from ctma.teams.export import export_team, write_team_dir
from ctma.teams.loading import (
    PRETRAINED_PREFIX,
    lead_team,
    load_pretrained,
    load_team,
    pretrained_root,
    shipped_team_names,
    team_from_follower,
    team_from_pipeline_run,
    team_from_train_run,
)
from ctma.teams.spec import (
    EvaluationSpec,
    FollowerRecord,
    NetworksSpec,
    Provenance,
    TeamPart,
    TeamSpec,
    upgrade_team_dir,
)
from ctma.teams.teams import CaseScore, NetworkTeam, PipelineTeam, Team, TeamEvaluation

__all__ = [
    "PRETRAINED_PREFIX",
    "CaseScore",
    "EvaluationSpec",
    "FollowerRecord",
    "NetworkTeam",
    "NetworksSpec",
    "PipelineTeam",
    "Provenance",
    "Team",
    "TeamEvaluation",
    "TeamPart",
    "TeamSpec",
    "export_team",
    "lead_team",
    "load_pretrained",
    "load_team",
    "pretrained_root",
    "shipped_team_names",
    "team_from_follower",
    "team_from_pipeline_run",
    "team_from_train_run",
    "upgrade_team_dir",
    "write_team_dir",
]
