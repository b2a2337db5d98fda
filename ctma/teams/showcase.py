"""The shipped teams, evaluated and drawn: what ``ctma demo`` shows after its small-budget pipeline.

:func:`show_shipped` runs each shipped team's own evaluation (``ctma evaluate pretrained:NAME``), writes each
evaluation as JSON and a GIF of the first team's episode, and returns the rows; :func:`shipped_table` renders
rows as the markdown table the demo prints and docs/moonshot.md publishes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ctma.eval.metrics import plus_minus


def default_showcase() -> tuple[str, ...]:
    """The shipped teams the default game's demo shows, in order (the Crossing's: moonshot, then baseline)."""
    from ctma import registry
    from ctma.sims.protocol import default_sim_id

    demo = registry.for_game(registry.DEMO, default_sim_id()).make()
    return tuple(demo.showcase)


def __getattr__(name: str) -> Any:
    # SHOWCASE was a fixed tuple of the Crossing's team names; the teams a demo shows are now registered with it.
    if name == "SHOWCASE":
        return default_showcase()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def shipped_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """A markdown table of shipped teams' evaluations (``TeamEvaluation`` JSON dicts by team name), its success
    column named by the rows' metric (the default game's where a row names none) and, for a count of agents,
    out of the team size the rows' games share."""
    lines = [
        f"| shipped team | what it is | evaluation | {_success_heading(rows)} | apples per agent |",
        "|---|---|---|---:|---:|",
    ]
    for name, row in rows.items():
        lines.append(
            f"| `pretrained:{name}` | {row['label']} | {row['episodes']} × {row['steps']}, seed {row['seed']} | "
            f"{plus_minus(row['crossed_mean'], row['crossed_ci'])} | "
            f"{plus_minus(row['apples_per_agent_mean'], row['apples_per_agent_ci'])} |"
        )
    return "\n".join(lines)


def _success_heading(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """The success column's heading: the metric's label, with "(of N)" where it counts agents of a team of N."""
    from ctma.eval.protocol import SuccessInfo, default_success

    metrics = [
        SuccessInfo.model_validate(row["success"]) if "success" in row else default_success() for row in rows.values()
    ]
    if not metrics or any(metric != metrics[0] for metric in metrics):
        return "success (each row's own metric)"
    metric = metrics[0]
    sizes = {row.get("protocol", {}).get("game", {}).get("num_agents") for row in rows.values()}
    size = sizes.pop() if len(sizes) == 1 else None
    # SuccessInfo.header's "(of N)" rule, on the label as written (the header capitalises it).
    return metric.label + metric.header(size if isinstance(size, int) else None)[len(metric.label) :]


def show_shipped(
    out: Path,
    names: Sequence[str] | None = None,
    *,
    episodes: int | None = None,
    gif: bool = True,
    gif_every: int = 3,
) -> dict[str, dict[str, Any]]:
    """Evaluate shipped teams (each with its own evaluation; ``episodes`` overrides the count) into
    ``out/NAME.json``, and draw the first one's first episode as ``out/shipped.gif``.

    Args:
        out: The folder to write into (created).
        names: Shipped team names (``pretrained:NAME``; default: the default game's demo's, :func:`default_showcase`).
        episodes: Episodes per evaluation (default: each team's own, 30).
        gif: Whether to draw the GIF.
        gif_every: Render every n-th step into the GIF.

    Returns:
        The evaluations as JSON dicts, by name.

    Raises:
        ConfigError: For a name that is no shipped team (listing the shipped ones).
    """
    import json

    from ctma.teams.loading import PRETRAINED_PREFIX, load_team

    names = tuple(default_showcase() if names is None else names)
    teams = {name: load_team(PRETRAINED_PREFIX + name) for name in names}  # every name checked before any work
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, Any]] = {}
    for name, team in teams.items():
        evaluation = team.evaluate(episodes=episodes)
        evaluation.to_json(out / f"{name}.json")
        rows[name] = json.loads(evaluation.to_json())
    if gif and names:
        from ctma.report import team_gif
        from ctma.teams.teams import NetworkTeam

        first = teams[names[0]]
        assert isinstance(first, NetworkTeam)  # a shipped team is networks with their spec
        leader, actor, game = first.one_episode()
        team_gif(leader, actor, game, out / "shipped.gif", every=gif_every)
    return rows


__all__ = ["default_showcase", "shipped_table", "show_shipped"]
