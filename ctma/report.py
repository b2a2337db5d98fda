"""Reports: markdown tables, learning-curve plots and GIFs of a team playing."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel

from ctma.config import ConfigError
from ctma.eval.metrics import game_metric, plus_minus
from ctma.eval.protocol import SuccessInfo, default_success
from ctma.sims.protocol import takes_region

if TYPE_CHECKING:
    from ctma.pipeline.config import PipelineConfig
    from ctma.pipeline.results import LeadersResult, ScoutResult, StrategistResult
    from ctma.roles.strategist.objective import Objective


def results_table(
    rows: dict[str, dict[str, Any]],
    highlight: str | None = None,
    num_agents: int = 10,
    success: SuccessInfo | None = None,
) -> str:
    """A markdown table of evaluation rows (the success metric and apples per agent with 95% CIs).

    Args:
        rows: Evaluation rows by team label (their ``crossed_*`` values count the game's success metric).
        highlight: The label of the row shown in bold.
        num_agents: The team's size, printed in a latched metric's header (10: the Crossing's team, which
            the demo's and the paper's tables show; the pipeline's report passes its game's).
        success: The game's success metric, named in the headers (default the default game's,
            :func:`~ctma.eval.protocol.default_success`).
    """
    success = success or default_success()
    lines = [
        f"| Team | {success.header(num_agents)} | Apples per agent | Steps to first {first_words(success)} "
        "| Episodes |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, row in rows.items():
        label = f"**{name}**" if name == highlight else name
        first = row.get("first_crossing_mean")
        lines.append(
            f"| {label} | {plus_minus(row['crossed_mean'], row['crossed_ci'])} | "
            f"{plus_minus(row['apples_per_agent_mean'], row['apples_per_agent_ci'])} | "
            f"{'—' if first is None else f'{first:.0f}'} | {row['episodes']} × {row['steps']} |"
        )
    return "\n".join(lines)


def success_gerund(success: SuccessInfo) -> str | None:
    """The act the game's success metric counts, worded from its declared label: the label's last word, a past
    participle in ``-ed``, made a gerund (the Crossing's ``agents crossed``: ``crossing``); ``None`` when the
    label does not end so (``evaders caught``)."""
    words = success.label.split()
    last = words[-1] if words else ""
    return f"{last[:-2]}ing" if len(last) > 3 and last.endswith("ed") and last.isalpha() else None


def first_words(success: SuccessInfo) -> str:
    """What the first-step column counts the steps to, worded from the metric's label (:func:`success_gerund`:
    the Crossing's ``crossing``), else the metric's key."""
    return success_gerund(success) or f"`{success.name}`"


def success_words(config: PipelineConfig) -> tuple[SuccessInfo, str]:
    """The pipeline's success metric (its game's, over its ``crossed_region`` when the game counts inside a
    region) and the report's sentence defining it."""
    metric = game_metric(config.game, config.crossed_region)
    assert metric is not None  # a pipeline always names a crossed region
    info = SuccessInfo.of(metric)
    if takes_region(config.game):
        return info, f"{info.name.capitalize()} = ate an apple in region {config.crossed_region}."
    how = "each agent counted once per episode" if info.latch else "summed over the episode's steps and agents"
    return info, f"Success = {info.label} (`{info.name}`, {how})."


def read_curve(metrics_csv: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(episodes, values) of one metric column of a training run (run 0)."""
    episodes, values = [], []
    with metrics_csv.open(newline="") as handle:
        for row in csv.DictReader(handle):
            if row.get("run", "0") == "0" and row.get(column):
                episodes.append(int(row["episode"]))
                values.append(float(row[column]))
    return np.asarray(episodes), np.asarray(values)


def plot_learning_curves(runs: dict[str, Path], path: Path, success: SuccessInfo | None = None) -> Path:
    """Plot the success metric (EMA) and apples per agent against episodes for training runs; write a PNG
    atomically.

    Args:
        runs: Training run directories by label.
        path: The PNG to write.
        success: The success metric the runs' ``crossed_ema`` column counts, named in the left plot's title
            (default: the one the first run's game declares, over its config's region, :func:`curve_success`;
            the Crossing's: agents crossed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ctma.io.files import atomic_write_bytes

    success = curve_success(runs) if success is None else success
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for label, run_dir in runs.items():
        metrics = run_dir / "metrics.csv"
        if not metrics.is_file():
            continue
        x, crossed = read_curve(metrics, "crossed_ema")
        left.plot(x, crossed, label=label)
        x, apples = read_curve(metrics, "apples_per_agent")
        if len(apples):
            window = max(1, len(apples) // 20)
            smooth = np.convolve(apples, np.ones(window) / window, mode="valid")
            right.plot(x[window - 1 :], smooth, label=label)
    left.set(title=f"{success.header()} (EMA 0.99)", xlabel="episode", ylabel="agents" if success.latch else "count")
    right.set(title="Apples per agent (moving mean)", xlabel="episode", ylabel="apples")
    for axis in (left, right):
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    plt.close(figure)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def curve_success(runs: dict[str, Path]) -> SuccessInfo:
    """The success metric training runs count in their ``crossed`` columns: the one the first run's game declares,
    over its config's ``crossed_region`` when it names one (:meth:`ctma.training.config.TrainConfig.metric_region`);
    the default game's (:func:`ctma.eval.protocol.default_success`) when no run's config can be read."""
    from ctma.config import ConfigError, load_config, load_yaml
    from ctma.training.config import TrainConfig

    for run_dir in runs.values():
        try:
            config = load_config(TrainConfig, load_yaml(run_dir / "config.yaml"))
            return SuccessInfo.of_game(config.env, config.metric_region())
        except (ConfigError, OSError, ValueError):  # not a run (yet), or one an older ctma wrote: try the next
            continue
    return default_success()


def team_gif(leader: Any, actor: Any, game: Any, path: Path, every: int = 2, fps: int = 20) -> Path | None:
    """Play one episode of a (leader, follower actor) team on ``game`` and write it as a GIF.

    The leader must have been reset for one env; the episode runs in :func:`ctma.eval.episodes.play_episodes`
    and its frames are drawn by the game's renderer (:mod:`ctma.sims.rendering`). A game without one
    (:func:`gif_skipped`) is not played: nothing is written and the result is ``None`` (the report says why).
    """
    from ctma.eval.episodes import EpisodeStep, play_episodes
    from ctma.io.video import write_video
    from ctma.sims.protocol import make_vec_sim
    from ctma.sims.rendering import render_frame

    env = make_vec_sim(game, 1)
    if gif_skipped(env) is not None:
        return None
    frames = []

    def keep(step: EpisodeStep) -> None:
        if step.frame % every == 0:
            frames.append(render_frame(env))

    play_episodes(env, actor, game.episode_length, zones=leader.zone_array, on_step=keep)
    write_video(frames, path, fps=fps)
    return path


def gif_skipped(env: Any) -> str | None:
    """Why a sim's episodes cannot be drawn (``None``: they can), in one line: its game registered no renderer
    (:func:`ctma.sims.rendering.renderer_missing`)."""
    from ctma.sims.rendering import renderer_missing

    return renderer_missing(env)


def game_line(game: Any) -> str:
    """How the report names the actual game: its map file or ``<inline>`` map, or, for a game without map
    text, its sim's id."""
    text = getattr(game, "map", None)
    if isinstance(text, str) and text:
        return f"map `{text if chr(10) not in text else '<inline>'}`"
    return f"game `{getattr(game, 'vec_sim_id', type(game).__name__)}`"


@dataclass(frozen=True)
class PipelineReport:
    """What the report of a pipeline run shows.

    Attributes:
        config: The pipeline config.
        rows: The evaluation rows on the actual game, by team label.
        team: The label of the strategist's team (highlighted).
        scout: Step 1's result.
        leaders: Step 3's result.
        strategist: Step 4's result.
        curves: The learning-curve picture (shown when given).
        gif: The picture of the team playing (shown when given).
        objective: The score the strategist optimises (:mod:`ctma.roles.strategist.objective`): the report
            judges the team and the learned leaders on it (none: not judged).
        master_policy_pick: A strategist that chooses otherwise (rehearsing): the pair its master policy alone
            picks on the actual game.
    """

    config: PipelineConfig
    rows: dict[str, dict[str, Any]]
    team: str
    scout: ScoutResult
    leaders: LeadersResult
    strategist: StrategistResult
    curves: Path | None = None
    gif: Path | None = None
    objective: Objective | None = None
    master_policy_pick: str | None = None


def strategist_name(config: PipelineConfig) -> str:
    """How the report names the pipeline's strategist: the ``report_name`` its class declares itself (the
    master policy's: ``the master policy``), else ``the strategist `LABEL```."""
    from ctma import registry

    try:
        role_class = registry.spec("strategist", config.strategist.id).entry_point
    except Exception:  # noqa: BLE001 (an id the registry lost since the run: name it by its label)
        role_class = None
    # Declared by the class itself: a subclass (the rehearsal strategist is a master policy's) is another one.
    name = vars(role_class).get("report_name") if isinstance(role_class, type) else None
    return name if isinstance(name, str) and name else f"the strategist `{config.strategist.label}`"


def baseline_team(config: PipelineConfig) -> str:
    """What the temperature baseline is, by its culture: the paper's pacifist team unless the config names
    another culture (or other parameters)."""
    from ctma.pipeline.config import BASELINE_CULTURE

    culture = config.baseline.culture
    if culture.id == BASELINE_CULTURE and not culture.params:
        return f"the paper's {BASELINE_CULTURE} team"
    params = f" ({', '.join(f'{k} {v:g}' for k, v in culture.params.items())})" if culture.params else ""
    return f"a team of culture `{culture.id}`{params}"


def window_words(scout: ScoutResult) -> str:
    """The problem's window as the report names it (``5×5 window``): the scout step's window, else (a result
    stored before it held one) the goal zone's size."""
    zone = getattr(scout, "goal_zone", None)  # read softly: a result built field by field may lack it
    window = getattr(scout, "window", None) or (zone[1] if zone is not None else None)
    return "window" if window is None else f"{window[0]}×{window[1]} window"


def pipeline_report(data: PipelineReport) -> str:
    """The markdown report of a pipeline run: its numbers, sizes and role names are the config's and the
    steps' own (the game's success metric and team size, the problem's window, the strategist's name, each
    learner's method and unit), so a game that is not the Crossing gets a report in its own terms."""
    config, scout, leaders = data.config, data.scout, data.leaders
    curves, gif = data.curves, data.gif
    goal = list(scout.goal) if scout.goal is not None else None
    num_agents = int(config.game.num_agents)
    success, defined = success_words(config)
    rules = getattr(config.game, "rules", config.game.vec_sim_id)  # a game without rule sets: its sim's id
    lines = [
        f"# CTMA pipeline report: {config.name}",
        "",
        f"Actual game: {game_line(config.game)}, rules "
        f"`{rules if isinstance(rules, str) else 'custom'}`, seed {config.seed}. {defined}",
        "",
        "## The team against the temperature baseline (same evaluation episodes)",
        "",
        results_table(data.rows, highlight=data.team, num_agents=num_agents, success=success),
        "",
        f"Means with 95% t confidence intervals over episodes. The temperature baseline is "
        f"{baseline_team(config)} trained in the actual game for {config.baseline.episodes} episodes of "
        f"{config.baseline.steps} "
        f"steps from T0 = {config.baseline.t0} (Adam lr {config.baseline.lr:g}).",
        "",
        "## Step 1: scouts",
        "",
        f"Scout `{config.scout.label}` saw {scout.apples_seen} apples and {scout.cells_known} cells; "
        f"the strategist's goal is {goal} ({scout.food_in_goal} apples in its {window_words(scout)}). "
        f"Sims: {', '.join(s.name for s in scout.sims)}.",
        "",
        "## Step 3: leaders in the leader sim (followers frozen)",
        "",
    ]
    leader_rows = {name: row.model_dump() for name, row in leaders.leaders.items()}
    if leader_rows:
        lines += [results_table(leader_rows, num_agents=num_agents, success=success), ""]
        for name, row in leaders.leaders.items():
            if row.training is not None:
                t = row.training
                lines.append(
                    f"Leader `{name}` learned by {t.method} over {t.generations} {t.counted()}: score "
                    f"{t.initial_score:.2f} (initial population) → {t.final_score:.2f}."
                )
        lines.append("")
    lines += strategist_section(data, success)
    if data.objective is not None:
        lines += judged_section(data, success)
    if curves is not None:
        lines += ["## Learning curves", "", f"![learning curves]({curves.name})", ""]
    playing = f"## The team {success_gerund(success) or 'playing'}"
    if gif is not None:
        lines += [playing, "", f"![team]({gif.name})", ""]
    elif config.evaluation.gif:
        from ctma.sims.protocol import make_vec_sim

        reason = gif_skipped(make_vec_sim(config.game, 1))
        if reason is not None:
            lines += [playing, "", f"No GIF: {reason}.", ""]
    return "\n".join(lines) + "\n"


def _ratio(value: Any) -> str:
    return "—" if value is None else f"{100 * float(value):.1f}%"


# ---------------------------------------------------------------------- step 4 and the judgement


def held_out_words(config: PipelineConfig) -> str:
    """How the held-out variants were chosen, from the strategist's ``train.held_out``: ``N held-out variants
    drawn from the variant generator with seed S (none of them the actual game's map or a training variant's)``,
    the names, or ``held-out variants``."""
    held_out = (config.strategist.train or {}).get("held_out")
    if held_out is None:
        held_out = _default_held_out(config)
    if isinstance(held_out, dict) and "draw" in held_out and "seed" in held_out:
        return (
            f"{held_out['draw']} held-out variants drawn from the variant generator with seed {held_out['seed']} "
            "(none of them the actual game's map or a training variant's)"
        )
    if isinstance(held_out, list):
        return f"the held-out variants {', '.join(map(str, held_out))}"
    return "held-out variants"


def _default_held_out(config: PipelineConfig) -> Any:
    """The strategist's own default ``held_out`` (its validated ``train`` section's, as JSON), for a config that
    names none; ``None`` where the strategist has no such field."""
    from ctma.pipeline.plan import strategist_settings

    try:
        settings = strategist_settings(config)
    except ConfigError:  # the run was checked when it started; a report of it still renders
        return None
    held_out = getattr(settings, "held_out", None)
    return held_out.model_dump(mode="json") if isinstance(held_out, BaseModel) else held_out


def strategist_section(data: PipelineReport, success: SuccessInfo) -> list[str]:
    """Step 4's lines: the pick on the actual game (and the master policy's alone, for a strategist that chooses
    otherwise) and the held-out shares of the best per-variant choice."""
    config, strategist = data.config, data.strategist
    choice = strategist.choice
    lines = ["## Step 4: the strategist", ""]
    if not strategist.trained:
        lines += [
            f"On the actual game the strategist `{config.strategist.label}` picks leader `{choice.leader}` "
            f"with followers `{choice.follower}` (it does not learn).",
            "",
        ]
        return lines
    alone = (
        f"; its master policy alone would pick `{data.master_policy_pick}`"
        if data.master_policy_pick is not None
        else ""
    )
    lines.append(
        f"On the actual game {strategist_name(config)} picks leader `{choice.leader}` with followers "
        f"`{choice.follower}`{alone}."
    )
    if strategist.held_out_ratio is None:
        lines.append("It was not scored on held-out variants (details: `steps/4_strategist/strategist.md`).")
    else:
        mine = f"its choices reach {_ratio(strategist.held_out_ratio)} of the best per-variant choice"
        if strategist.master_policy_ratio is not None:
            mine += f", its master policy's alone {_ratio(strategist.master_policy_ratio)}"
        measured = (
            f" (measured on {data.objective.describe(_labels(success))}"
            f"{', its first criterion' if data.objective.lexicographic else ''})"
            if data.objective is not None
            else ""
        )
        lines.append(
            f"On {held_out_words(config)}, every candidate pair played on each variant's own episodes, {mine}"
            f"{measured} (details: `steps/4_strategist/strategist.md`)."
        )
    return [*lines, ""]


def _labels(success: SuccessInfo) -> dict[str, str]:
    return {success.name: success.label, "apples_per_agent": "apples per agent", "speed": "speed"}


def _row_values(row: dict[str, Any], success: SuccessInfo) -> dict[str, float]:
    """An evaluation row's means by metric name (what an objective compares)."""
    values = {success.name: float(row["crossed_mean"]), "apples_per_agent": float(row["apples_per_agent_mean"])}
    if row.get("speed_mean") is not None:
        values["speed"] = float(row["speed_mean"])
    return values


def _pair_rows(rows: dict[str, dict[str, Any]], team: str) -> dict[str, tuple[str, dict[str, Any]]]:
    """The evaluation rows of candidate pairs by pair name (``leader+follower``), with their labels."""
    pairs: dict[str, tuple[str, dict[str, Any]]] = {}
    for label, row in rows.items():
        if label.startswith("fixed: "):
            pairs[label.removeprefix("fixed: ")] = (label, row)
        elif label == team and label.endswith(")") and "(" in label:
            pairs[label[label.index("(") + 1 : -1]] = (label, row)
    return pairs


def comparison_words(
    objective: Objective,
    success: SuccessInfo,
    better: tuple[str, dict[str, Any]],
    worse: tuple[str, dict[str, Any]],
) -> str:
    """Why ``better`` beats ``worse`` on ``objective``, from their rows: the deciding metric's means, the
    difference, and whether it lies inside the episodes' 95% CI of the difference (the two means' half-widths
    combined as independent, √(h₁² + h₂²)); a weighted objective's: the two sums."""
    labels = _labels(success)
    (name_b, row_b), (_, row_w) = better, worse
    values_b, values_w = _row_values(row_b, success), _row_values(row_w, success)
    metric = objective.deciding(values_b, values_w)
    if metric is None:
        score_b = float(objective.scalar({k: [v] for k, v in values_b.items()})[0])
        score_w = float(objective.scalar({k: [v] for k, v in values_w.items()})[0])
        return f"`{name_b}` scores {score_b:.2f} against {score_w:.2f} ({score_b - score_w:+.2f})"
    key = "crossed" if metric == success.name else metric
    mean_b, mean_w = values_b[metric], values_w[metric]
    half_b, half_w = row_b.get(f"{key}_ci"), row_w.get(f"{key}_ci")
    if half_b is None or half_w is None:
        inside = "no CI (a single episode)"
    else:
        half = math.hypot(float(half_b), float(half_w))
        where = "inside" if abs(mean_b - mean_w) <= half else "outside"
        inside = f"{where} the episodes' 95% CI of the difference (±{half:.2f})"
    return (
        f"`{name_b}` beats it on {labels.get(metric, metric)}: {mean_b:.2f} against {mean_w:.2f} "
        f"({mean_b - mean_w:+.2f}, {inside})"
    )


def judged_section(data: PipelineReport, success: SuccessInfo) -> list[str]:
    """The report's verdicts on the score the strategist optimises, generated from the evaluation rows: is the
    CTMA team at least as good as every fixed pair, and is each learned leader at least as good as the best
    hand-set leader with the same followers; where not, which row beat it, by how much, and whether the
    difference is inside the episodes' CI."""
    objective = data.objective
    assert objective is not None
    pairs = _pair_rows(data.rows, data.team)
    described = objective.describe(_labels(success))
    lines = ["## Judged on the strategist's score", "", f"The score the strategist optimises: {described}.", ""]
    team_row = data.rows[data.team]
    values = {pair: _row_values(row, success) for pair, (_, row) in pairs.items()}
    team_values = _row_values(team_row, success)
    beaten_by = [pair for pair in pairs if objective.compare(values[pair], team_values) > 0]
    if not beaten_by:
        lines.append("The CTMA team is at least as good as every fixed pair of this report on it.")
    else:
        order = objective.ranking({k: [values[p][k] for p in beaten_by] for k in team_values})
        best = beaten_by[order[0]]
        others = len(beaten_by) - 1
        more = f" ({others} other fixed pair{'s' if others != 1 else ''} beat it too)" if others else ""
        why = comparison_words(objective, success, pairs[best], (data.team, team_row))
        lines.append(f"The CTMA team is not the best on it: {why}{more}.")
    learned = [name for name, row in data.leaders.leaders.items() if row.training is not None]
    hand_set = [name for name, row in data.leaders.leaders.items() if row.training is None]
    for leader in learned:
        for pair in [p for p in pairs if p.split("+", 1)[0] == leader]:
            follower = pair.split("+", 1)[1]
            rivals = [f"{h}+{follower}" for h in hand_set if f"{h}+{follower}" in pairs]
            if not rivals:
                continue
            order = objective.ranking({k: [values[r][k] for r in rivals] for k in values[pair]})
            rival = rivals[order[0]]
            verdict = objective.compare(values[pair], values[rival])
            if verdict >= 0:
                lines.append(
                    f"The learned leader `{leader}` (with `{follower}`) is at least as good as the best hand-set "
                    f"leader with the same followers, `{rival.split('+', 1)[0]}`."
                )
            else:
                lines.append(
                    f"The learned leader `{leader}` (with `{follower}`) is not as good as the best hand-set leader "
                    f"with the same followers: {comparison_words(objective, success, pairs[rival], pairs[pair])}."
                )
                reason = leader_sim_words(objective, success, data.leaders, leader, rival.split("+", 1)[0])
                if reason is not None and follower == data.leaders.follower:
                    lines.append(reason)
    return [*lines, ""]


def leader_sim_words(
    objective: Objective, success: SuccessInfo, leaders: LeadersResult, learned: str, rival: str
) -> str | None:
    """Why a learned leader trails the hand-set ``rival`` on the actual game, read from step 3's rows in the
    leader sim it learned in: if it trails there too, its training found nothing better even in its own sim
    (and the CI says whether the sim's episodes could tell the two apart); if it does not, the sim ranks the two
    otherwise than the actual game. None when step 3 scored either leader nowhere."""
    if learned not in leaders.leaders or rival not in leaders.leaders:
        return None
    learned_row, rival_row = leaders.leaders[learned].model_dump(), leaders.leaders[rival].model_dump()
    learned_values, rival_values = _row_values(learned_row, success), _row_values(rival_row, success)
    verdict = objective.compare(learned_values, rival_values)
    where = (
        f"in the leader sim it learned in (`{leaders.sim}`, followers frozen, {learned_row['episodes']} episodes "
        f"a leader)"
    )
    if verdict < 0:
        training = leaders.leaders[learned].training
        how = f" ({training.method}, {training.generations} {training.counted()})" if training is not None else ""
        beaten = comparison_words(objective, success, (rival, rival_row), (learned, learned_row))
        return (
            f"Why: {where} it trails `{rival}` too — {beaten} — so its training{how} found no schedule there "
            f"better than the hand-set one."
        )
    if verdict == 0:
        standing = f"ties `{rival}`"
    else:
        ahead = comparison_words(objective, success, (learned, learned_row), (rival, rival_row))
        standing = f"is ahead of `{rival}` — {ahead}"
    return (
        f"Why: {where} it {standing}: the sim does not rank the two as the actual game does, so what it learned "
        f"there does not carry over to the actual game."
    )
