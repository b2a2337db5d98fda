"""Regenerate every published table of the README and docs/ from the committed results in docs/results/.

Usage::

    python scripts/gen_docs.py            # rewrite the generated blocks (and the band plots)
    python scripts/gen_docs.py --check    # exit 1 naming each block that differs from the results
    python scripts/gen_docs.py --demo     # run the full `ctma demo` afresh, import its results, rewrite the docs
    python scripts/gen_docs.py --check-demo            # run the full `ctma demo` afresh; exit 1 with a diff
    python scripts/gen_docs.py --check-demo runs/demo  # the same for a finished demo run
    python scripts/gen_docs.py --import-demo runs/demo      # copy a finished `ctma demo` run's results in
    python scripts/gen_docs.py --import-grid DIR NAME       # copy DIR/reproduce.json to docs/results/NAME.json
    python benchmarks/train_throughput.py > docs/results/benchmarks/train_throughput.txt   # then regenerate

A generated block sits between ``<!-- begin generated: KEY -->`` and ``<!-- end generated: KEY -->``; its text is
a pure function of the results files, so a hand edit inside a block, or a results file that changed without the
docs, is caught by ``--check`` (and by tests/test_published_docs.py).

The demo's published numbers (docs/results/demo/: report.md, eval.json, summary.json) are what ``ctma demo``
prints on the machine class the project is checked on (2-core x86-64 CPU, one torch thread, the pinned torch),
and ``.ci/run`` enforces it: ``--check-demo`` runs the full demo (10 to 25 minutes on 2 cores, by the load) into a fresh
temporary directory and fails, printing a unified diff of each file, when its report, its evaluation rows or its
summary (all but the seconds it took) differ from the committed ones. A change of the code that changes what
the demo trains (a default of ctma.learn, say) therefore needs its results regenerated in the same commit, in
one command::

    python scripts/gen_docs.py --demo

which runs the full demo into a fresh temporary directory (never a stale run directory, whose finished steps
the pipeline would keep), imports it (``--import-demo``) and rewrites every generated block and plot; commit
docs/results/demo/ and the docs it changed.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
GRID = RESULTS / "reproduce.json"
PLAIN_NORM = RESULTS / "numerics_plain_norm.json"
DEMO = RESULTS / "demo"
BENCHMARKS = RESULTS / "benchmarks"
CEILING = RESULTS / "ceiling.json"
MOONSHOT = RESULTS / "moonshot.json"
KEEPERS = RESULTS / "moonshot_keepers.json"
HARVEST = RESULTS / "moonshot_harvest.json"
CLONED = RESULTS / "moonshot_cloned_baseline.json"
SHIPPED = RESULTS / "moonshot" / "shipped"
MOONSHOT_CODE = ROOT / "examples" / "moonshot"
"""The moonshot's experiment code (reports, trade-off curves, comparisons): one result's, kept outside the
installed package and imported from here by path (:func:`moonshot_code`)."""
DOCS = [ROOT / "README.md", ROOT / "docs" / "reproducing.md", ROOT / "docs" / "results.md",
        ROOT / "docs" / "performance.md", ROOT / "docs" / "ceiling.md", ROOT / "docs" / "moonshot.md",
        ROOT / "docs" / "architecture.md", ROOT / "docs" / "games.md"]
NUMERICS_POINTS = (200, 400, 600, 800, 1000)
BLOCK = re.compile(r"(<!-- begin generated: (?P<key>[\w.-]+) -->\n)(?P<body>.*?)(<!-- end generated: (?P=key) -->)",
                   re.S)


def _grid():  # noqa: ANN202 - ReproduceResults, imported lazily so --help works without the package
    from ctma.games.crossing.paper.results import ReproduceResults

    return ReproduceResults.load(GRID)


def _lines(lines: list[str]) -> str:
    return "\n".join(lines) + "\n"


def grid_block(preset: str) -> Callable[[], str]:
    """The checkpoint table, the last checkpoint's cases and the curve table of one preset of the grid."""

    def render() -> str:
        from ctma.games.crossing.paper.tables import case_table, checkpoint_table, curve_table

        results = _grid()
        seeds = results.seeds_of(preset)
        lines = [
            f"{len(seeds)} seeds ({', '.join(map(str, seeds))}), {results.grid.episodes.get(preset, 0)} of 3000 "
            f"episodes trained; evaluation {results.grid.eval_episodes} episodes per case; mean ± 95% t-interval "
            "over seeds.",
            "",
            *checkpoint_table(results, preset),
        ]
        checkpoints = results.checkpoints_of(preset)
        rows = [r for r in results.runs if r.preset == preset and checkpoints and r.checkpoint == checkpoints[-1]]
        if rows and len(rows[0].cases) > 1:
            lines += ["", f"Checkpoint {checkpoints[-1]}, per evaluation trajectory:", "",
                      *case_table(results, preset, checkpoints[-1])]
        lines += ["", "Training curve (crossed EMA 0.99), the seeds against the original's printed points:", "",
                  *curve_table(results, preset)]
        return _lines(lines)

    return render


def numerics_block(preset: str) -> Callable[[], str]:
    """The first 1000 episodes of one preset with ``stable_norm`` on (the default) and off, side by side."""

    def render() -> str:
        from ctma.games.crossing.paper.results import ReproduceResults
        from ctma.games.crossing.paper.tables import variants_checkpoint_table, variants_curve_table

        variants = {"stable_norm (default)": _grid(), "plain norm": ReproduceResults.load(PLAIN_NORM)}
        lines = ["Crossed EMA during training:", "", *variants_curve_table(variants, preset, NUMERICS_POINTS), "",
                 "Evaluation (30 episodes × 500 steps per seed):", "",
                 *variants_checkpoint_table(variants, preset, (500, 1000))]
        return _lines(lines)

    return render


def demo_block() -> str:
    """The table of the full `ctma demo` report: every team on the same evaluation episodes."""
    from ctma.report import results_table

    rows = json.loads((DEMO / "eval.json").read_text())
    summary = json.loads((DEMO / "summary.json").read_text())
    team = summary["team"]
    ratio = summary.get("held_out_ratio")
    held_out = "—" if ratio is None else f"{100 * ratio:.1f}%"
    return _lines([
        results_table(rows, highlight=team),
        "",
        f"`ctma demo` (seed {summary['seed']}): followers trained {summary['follower_episodes']} episodes in the "
        f"scout's sims, the temperature baseline {summary['baseline_episodes']} episodes in the actual game; "
        f"evaluation {summary['eval_episodes']} episodes × {summary['eval_steps']} steps on food_d37 (`paper` rules), "
        f"mean ± 95% t-interval over episodes. The strategist picks **{team}**; on its held-out variants its choice "
        f"reaches {held_out} of the best per-variant choice.",
    ])


def demo_budget_block() -> str:
    """What the demo trains, worded from its config (``ctma/games/crossing/presets/demo.yaml``), so that the
    words cannot drift from the file."""
    from ctma.commands.demo import demo_config_path
    from ctma.config import load_config
    from ctma.pipeline.config import PipelineConfig

    path = demo_config_path()
    config = load_config(PipelineConfig, path)
    followers = "; ".join(
        f"follower team `{f.label}` {f.params['episodes']} episodes in the scout's sims" for f in config.followers
    )
    learned = [
        f"leader `{leader.label}` (`{leader.id}`) learned in the leader sim with those followers frozen, within "
        f"{leader.train['episodes']} sim episodes ({leader.train['population']} candidates a generation, "
        f"{leader.train['episodes_per_candidate']} episodes each)"
        for leader in config.leaders
        if leader.train
    ]
    hand_set = [f"`{leader.label}`" for leader in config.leaders if not leader.train]
    strategist = config.strategist
    train = dict(strategist.train or {}) if strategist is not None else {}
    held_out = train.get("held_out") or {}
    words = [f"{followers}; the hand-set leaders {', '.join(hand_set)}"]
    words += learned
    if strategist is not None:
        words.append(
            f"the `{strategist.id}` strategist, its master policy fitted on {train.get('variants')} generated variants "
            f"and both judged on {held_out.get('draw')} held out (drawn with seed {held_out.get('seed')})"
        )
    baseline = config.baseline
    words.append(
        f"the temperature baseline {baseline.episodes} episodes of {baseline.steps} steps in the actual game "
        f"(T0 = {baseline.t0}, lr {baseline.lr})"
    )
    rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name
    return _lines([f"The demo config (`{rel}`) trains for minutes: {'; '.join(words)}."])


@functools.cache
def _held_out_results() -> ModuleType:
    """examples/strategist_held_out/results.py, loaded once for every design's block."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "strategist_held_out_results", ROOT / "examples" / "strategist_held_out" / "results.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def strategist_held_out_block(results_name: str) -> Callable[[], str]:
    """A design of the strategist's held-out test (examples/strategist_held_out/results.py), from its results file
    in docs/results/ (``python examples/strategist_held_out/run.py [--design ...]``)."""

    def render() -> str:
        module = _held_out_results()
        data = module.load(ROOT / "docs" / "results" / results_name)
        return _lines([module.table(data).rstrip("\n"), "", module.findings(data)])

    return render


def _apart(team: dict, other: dict, key: str) -> str:
    """``more``/``fewer`` where two rows' 95% t-intervals over episodes do not overlap, else ``not resolved``."""
    low, high = team[f"{key}_mean"] - team[f"{key}_ci"], team[f"{key}_mean"] + team[f"{key}_ci"]
    other_low, other_high = other[f"{key}_mean"] - other[f"{key}_ci"], other[f"{key}_mean"] + other[f"{key}_ci"]
    return "more" if low > other_high else "fewer" if high < other_low else "not resolved"


def _figures(row: dict) -> str:
    return (f"{row['crossed_mean']:.2f} ± {row['crossed_ci']:.2f} crossed, {row['apples_per_agent_mean']:.2f} ± "
            f"{row['apples_per_agent_ci']:.2f} apples per agent")


def demo_findings() -> dict:
    """What the committed demo report shows, as the words its intervals allow (one training seed: the intervals
    are over the evaluation episodes, and a word is given only where two rows' intervals do not overlap)."""
    rows = json.loads((DEMO / "eval.json").read_text())
    summary = json.loads((DEMO / "summary.json").read_text())
    team, base = rows[summary["team"]], rows["temperature baseline"]
    learned_name = next(name for name in rows if "learned+" in name)
    hard_coded = {name: row for name, row in rows.items() if "T8+" in name or "straight+" in name}
    best_name = max(hard_coded, key=lambda name: hard_coded[name]["crossed_mean"])
    most_name = max(rows, key=lambda name: rows[name]["crossed_mean"])
    return {
        "team": summary["team"], "crossed_vs_baseline": _apart(team, base, "crossed"),
        "apples_vs_baseline": _apart(team, base, "apples_per_agent"),
        "learned": learned_name, "best_hard_coded": best_name,
        "learned_crossed": _apart(rows[learned_name], hard_coded[best_name], "crossed"),
        "learned_apples": _apart(rows[learned_name], hard_coded[best_name], "apples_per_agent"),
        "held_out_ratio": summary["held_out_ratio"], "crosses_most": most_name,
        "both_goals": [name for name, row in rows.items()
                       if row["crossed_mean"] >= 9.5 and _apart(row, base, "apples_per_agent") == "more"],
    }


def demo_findings_block() -> str:
    """docs/results.md's statements about the demo, worded from the committed report (:func:`demo_findings`)."""
    rows = json.loads((DEMO / "eval.json").read_text())
    facts = demo_findings()
    ratio = facts["held_out_ratio"]
    goal = ("no team crosses ≥ 9.5 agents with more apples per agent than the baseline" if not facts["both_goals"]
            else "crossing ≥ 9.5 agents with more apples per agent than the baseline: "
            + ", ".join(facts["both_goals"]))
    pick = ("its pick is also the team that crosses most on the actual game" if facts["crosses_most"] == facts["team"]
            else f"its pick is not the team that crosses most on the actual game ({facts['crosses_most']}: "
            f"{rows[facts['crosses_most']]['crossed_mean']:.2f} crossed)")
    return _lines([
        f"* **The team against the baseline.** The strategist's team, {facts['team']} ({_figures(rows[facts['team']])}"
        f"), against the temperature baseline of the same budget ({_figures(rows['temperature baseline'])}): "
        f"crossing {facts['crossed_vs_baseline']}, apples per agent {facts['apples_vs_baseline']}.",
        f"* **Leaders.** The learned leader's team, {facts['learned']} ({_figures(rows[facts['learned']])}), against "
        f"the hard-coded trajectory that crosses most, {facts['best_hard_coded']} "
        f"({_figures(rows[facts['best_hard_coded']])}): crossing {facts['learned_crossed']}, apples per agent "
        f"{facts['learned_apples']}.",
        "* **The strategist.** On its held-out variants its choice reaches "
        + ("—" if ratio is None else f"{100 * ratio:.1f}%") + " of the best per-variant choice (goal ≥ 95%: "
        + ("met" if ratio is not None and ratio >= 0.95 else "not met") + f"); on food_d37 itself {pick}.",
        f"* **The moonshot goal at the demo's budget:** {goal}.",
        "",
        "One training seed: each ± is a 95% t-interval over the 30 evaluation episodes, and a comparison says "
        "\"more\" or \"fewer\" only where the two intervals do not overlap (\"not resolved\" otherwise); it shows "
        "what the pipeline does at this budget, not how reliably over training seeds.",
    ])


def benchmark_block(name: str) -> Callable[[], str]:
    """The lines of one committed benchmark output (``name: figure unit``) as a table, in the order printed."""

    def render() -> str:
        text = (BENCHMARKS / f"{name}.txt").read_text()
        header = [line[2:] for line in text.splitlines() if line.startswith("# ")]
        lines = [f"`python benchmarks/{name}.py`" + (f" ({header[0]})" if header else "") + ":", "",
                 "| case | figure | unit |", "|---|---:|---|"]
        for line in text.splitlines():
            if ": " not in line or line.startswith("#"):
                continue
            case, _, value = line.partition(": ")
            figure, _, unit = value.strip().partition(" ")
            lines.append(f"| `{case.strip()}` | {figure} | {unit} |")
        return _lines(lines)

    return render


def _benchmark_figures(name: str) -> dict[str, float]:
    text = (BENCHMARKS / f"{name}.txt").read_text()
    return {case.strip(): float(value.split()[0]) for case, _, value in
            (line.partition(": ") for line in text.splitlines() if not line.startswith("#")) if value}


def _duration(seconds: float) -> str:
    return f"about {seconds / 3600:.1f} h" if seconds >= 5400 else f"about {max(1, round(seconds / 60))} min"


def tour_times_block() -> str:
    """The README tour's table: each command's work at full budget and its time at the benchmarked rates."""
    from ctma.games.crossing.paper.presets import PRESETS

    bench = _benchmark_figures("train_throughput")
    one_run, many_runs = bench["train_1run_agent_steps_per_s"], bench["train_8runs_agent_steps_per_s"]
    traj = 3000 * PRESETS["traj_T8_t1.5"]["steps"] * 10
    base = 3000 * PRESETS["baseline_t1.0_300"]["steps"] * 10
    grid = sum(3000 * p["steps"] * 10 for name, p in PRESETS.items() if name.startswith("baseline_"))
    evaluation = 6 * bench["eval_traj_T8_8x30_seconds"]
    demo = json.loads((DEMO / "summary.json").read_text())["seconds"]
    rows = [
        ("`ctma render`", "one 600-step episode and its GIF: seconds", "`--steps 100`"),
        ("`ctma train preset:traj_T8_t1.5`",
         f"3000 episodes × 500 steps = {traj / 1e6:.0f} M agent-steps: {_duration(traj / one_run)} "
         f"(a 300-step baseline preset: {base / 1e6:.0f} M, {_duration(base / one_run)})",
         "`--set episodes=20`"),
        ("`ctma evaluate RUN --all-checkpoints`",
         f"6 checkpoints × 8 trajectories × 30 episodes: {_duration(evaluation)}", "`--checkpoint N --episodes 2`"),
        ("`ctma reproduce --experiments baseline`",
         f"16 presets × 3000 episodes = {grid / 1e6:.0f} M agent-steps per seed: {_duration(grid / many_runs)} "
         "with the runs of one shape sharing a process", "`--episodes 20 --checkpoint-every 10 --eval-episodes 5`"),
        ("`ctma demo`", f"the whole pipeline: {_duration(demo)}",
         "`--set followers.0.params.episodes=20 --set baseline.episodes=20`"),
    ]
    lines = ["| command | full budget | try it small |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    lines += ["", "Times at the training and evaluation rates of the committed benchmark "
              "([docs/performance.md](docs/performance.md)); the demo's is the sum of its steps' times in its "
              "committed report."]
    return _lines(lines)


def ceiling_block() -> str:
    """The ceiling page's bounds and scripted teams, from docs/results/ceiling.json (``python scripts/ceiling.py``
    recomputes that file)."""
    import json

    from ctma.games.crossing.ceiling_report import ceiling_table

    return ceiling_table(json.loads(CEILING.read_text()))


def ceiling_teams_block() -> str:
    """Teams of the 500-step evaluation against the ceiling: the bounds, the scripted planners, the grid's
    baseline at its last checkpoint (mean over seeds) and the committed demo's teams."""
    from ctma.games.crossing.paper.results import seed_stats

    ceiling = json.loads(CEILING.read_text())
    plans, planners = ceiling["bounds"]["plans"], ceiling["planners"]
    free = plans["free"]["per_agent"]
    rows = [
        ("bound: any team", "—", f"{free:.1f}", "100%"),
        ("bound: all walk straight to pile 2 and stay", "—", f"{plans['straight']['per_agent']:.1f}",
         f"{100 * plans['straight']['per_agent'] / free:.0f}%"),
    ]
    for name, row in planners.items():
        rows.append((f"scripted `{name}` planner (sees everything)", f"{row['crossed_mean']:.2f}",
                     f"{row['apples_per_agent_mean']:.2f}", f"{100 * row['apples_per_agent_mean'] / free:.0f}%"))
    grid = _grid()
    base = "baseline_t1.0_300"
    last = max(grid.checkpoints_of(base))
    crossed_seeds = grid.values(base, last, "crossed_mean")
    crossed, apples = seed_stats(crossed_seeds), seed_stats(grid.values(base, last, "apples_per_agent_mean"))
    seeds = len(crossed_seeds)
    rows.append((f"`{base}` at {last} episodes ({seeds} seeds, mean ± 95% CI over seeds)",
                 f"{crossed[0]:.2f} ± {crossed[1]:.2f}", f"{apples[0]:.2f} ± {apples[1]:.2f}",
                 f"{100 * apples[0] / free:.0f}%"))
    for name, row in json.loads((DEMO / "eval.json").read_text()).items():
        rows.append((f"`ctma demo`: {name}", f"{row['crossed_mean']:.2f} ± {row['crossed_ci']:.2f}",
                     f"{row['apples_per_agent_mean']:.2f} ± {row['apples_per_agent_ci']:.2f}",
                     f"{100 * row['apples_per_agent_mean'] / free:.0f}%"))
    lines = ["| team | agents crossed (of 10) | apples per agent | share of the bound |", "|---|---:|---:|---:|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    lines += ["", "food_d37, `paper` rules, 30 episodes × 500 steps, no zone for the baseline; bounds and planners "
              "from `docs/results/ceiling.json` (`python scripts/ceiling.py`), the baseline from "
              "`docs/results/reproduce.json`, the demo from `docs/results/demo/`."]
    return _lines(lines)


def moonshot_code(module: str) -> ModuleType:
    """A module of the moonshot's experiment code, ``examples/moonshot/<module>.py`` (its modules import each
    other by name, so their folder goes on ``sys.path``, as a script run from it has it)."""
    import importlib

    if str(MOONSHOT_CODE) not in sys.path:
        sys.path.insert(0, str(MOONSHOT_CODE))
    return importlib.import_module(module)


def moonshot_block(table: str, module: str = "moonshot_report") -> Callable[[], str]:
    """One table of docs/moonshot.md (``examples/moonshot/<module>.py``'s ``<table>``), from
    docs/results/moonshot.json (``python examples/moonshot/moonshot.py``)."""

    def render() -> str:
        renderer = getattr(moonshot_code(module), table)
        return str(renderer(json.loads(MOONSHOT.read_text())))

    return render


def _moonshot_configs() -> dict[int, dict]:
    """The moonshot runs' configs, copied beside the results by examples/moonshot/moonshot.py, by seed."""
    import yaml

    results = json.loads(MOONSHOT.read_text())
    return {run["seed"]: yaml.safe_load((RESULTS / "moonshot" / f"s{run['seed']}" / "config.yaml").read_text())
            for run in results["teams"]["moonshot"]["runs"]}


def findings_block() -> str:
    """The moonshot's verdicts (``moonshot_report.findings_text``), from docs/results/moonshot.json and the
    shipped pair's comparison with the cloned baseline (docs/results/moonshot_cloned_baseline.json)."""
    report = moonshot_code("moonshot_report")
    return report.findings_text(json.loads(MOONSHOT.read_text()), json.loads(CLONED.read_text()))


def matched_block() -> str:
    """Every team beside what it was given (env-steps), over seeds, and the moonshot paired with each baseline
    (``examples/moonshot/comparisons.py``)."""
    comparisons = moonshot_code("comparisons")
    committed_rows, rows_of = comparisons.committed_rows, comparisons.rows_of
    results, cloned = json.loads(MOONSHOT.read_text()), json.loads(CLONED.read_text())
    rows = committed_rows(results)
    notes = ("Mean and IQM over training seeds, 95% percentile intervals of a stratified bootstrap over seeds "
             "(`ctma.eval.stats`: scipy.stats.bootstrap, 10,000 resamples, seeded)")
    if {len(rows_of(rows, team)) for team in ("moonshot", "baseline", "trajectory_followers")} == {3}:
        notes += "; with 3 seeds the interval of a mean runs from the lowest seed to the highest"
    notes += "."
    if not rows_of(rows, "compute_matched_baseline"):
        notes += (" The compute-matched baseline is not trained yet: it is the temperature baseline trained for "
                  "the moonshot's env-steps per seed.")
    return _lines([comparisons.matched_table(results, cloned), notes, "",
                   comparisons.compute_text(results, _moonshot_configs())])


def paired_block() -> str:
    """The moonshot paired with each baseline over training seeds (``examples/moonshot/comparisons.py``)."""
    return _lines([
        moonshot_code("comparisons").paired_table(json.loads(MOONSHOT.read_text())),
        "Each moonshot seed against the baseline's seed of the same number (different training runs, each "
        "evaluated 30 × 500 steps on its own episodes): the mean of the differences with its bootstrap "
        "interval, and P(improvement), the share of (moonshot seed, baseline seed) pairs where the moonshot's "
        "figure is higher (ties half). A claim says \"more\" or \"fewer\" only where the difference's interval "
        "excludes zero.",
    ])


def shipped_pair_block() -> str:
    """The shipped pair and the cloned baseline on the same episodes (docs/results/moonshot_cloned_baseline.json,
    ``python examples/moonshot/moonshot_cloned_baseline.py``)."""
    return moonshot_code("comparisons").shipped_table(json.loads(MOONSHOT.read_text()), json.loads(CLONED.read_text()))


def keepers_block() -> str:
    """The keepers' trade-off curve (docs/results/moonshot_keepers.json, ``python
    examples/moonshot/moonshot_keepers.py``) against the same-budget baseline of docs/results/moonshot.json, and
    what it shows."""
    from ctma.eval.metrics import plus_minus
    from ctma.games.crossing.paper.results import seed_summary

    curves = moonshot_code("tradeoff_curves")
    keepers, moonshot = json.loads(KEEPERS.read_text()), json.loads(MOONSHOT.read_text())
    baseline = seed_summary(moonshot["teams"]["baseline"]["runs"], "apples_per_agent_mean")
    verdicts = curves.keepers_verdicts(keepers)
    seeds = ", ".join(str(run["seed"]) for run in keepers["runs"])
    evaluation = keepers["evaluation"]
    return _lines([
        curves.keepers_table(keepers, moonshot["teams"]["baseline"]["runs"]),
        "",
        f"{evaluation['map']}, `{evaluation['rules']}` rules, {evaluation['episodes']} episodes × "
        f"{evaluation['steps']} steps per seed (seeds {seeds}), each run's evaluate-step episodes; mean over "
        f"seeds ± 95% t-interval; the baseline's {plus_minus(*baseline)} apples per agent from "
        "docs/results/moonshot.json.",
        "",
        f"It eats most with the keepers held until {verdicts['most_apples_at']}: {verdicts['crossed']:.2f} agents "
        f"crossed and {verdicts['apples']:.2f} apples per agent, against {verdicts['eaters_crossed']:.2f} and "
        f"{verdicts['eaters_apples']:.2f} for the same runs' eaters alone ("
        + ("more crossed, as many apples or more" if verdicts["beats_eaters_on_both"] else
           "not better on both") + ").",
        "",
        _same_runs_text(keepers, moonshot),
    ])


def _same_runs_text(keepers: dict, moonshot: dict) -> str:
    """Whether the keepers' runs are those behind docs/results/moonshot.json: their late call's figures, seed by
    seed, against the committed ones."""
    pair = moonshot_code("tradeoff_curves").KEEPERS_REFERENCES[0]  # the late call the keepers' curve starts from
    committed = {run["seed"]: run["fixed_pairs"][pair] for run in moonshot["teams"]["moonshot"]["runs"]}
    keys = ("crossed_mean", "apples_per_agent_mean")
    rows = [row for row in keepers["references"][pair] if row["seed"] in committed]
    if len(rows) == len(committed) and all(all(row[k] == committed[row["seed"]][k] for k in keys) for row in rows):
        return ("These are the runs behind the tables above: their late call's figures here equal those of "
                "docs/results/moonshot.json in every seed.")
    return ("The same late call in these runs and in the runs behind the tables above (same config and seeds, other "
            "networks): " + "; ".join(
                f"seed {row['seed']}: {row['crossed_mean']:.2f} crossed / {row['apples_per_agent_mean']:.2f} apples "
                f"against {committed[row['seed']]['crossed_mean']:.2f} / "
                f"{committed[row['seed']]['apples_per_agent_mean']:.2f}" for row in rows) + ".")


def harvest_block() -> str:
    """Each moonshot team's harvest of each pile (docs/results/moonshot_harvest.json, ``python
    examples/moonshot/moonshot_harvest.py``), and what it shows."""
    harvest_report = moonshot_code("harvest_report")
    harvest = json.loads(HARVEST.read_text())
    verdicts = harvest_report.harvest_verdicts(harvest)
    seeds = ", ".join(str(run["seed"]) for run in harvest["runs"])
    evaluation = harvest["evaluation"]
    return _lines([
        harvest_report.harvest_table(harvest),
        "",
        f"{evaluation['map']}, `{evaluation['rules']}` rules, {evaluation['episodes']} episodes × "
        f"{evaluation['steps']} steps per seed (seeds {seeds}), each run's evaluate-step episodes; per episode, "
        "mean over seeds ± 95% t-interval; the piles' bounds from `ctma.games.crossing.ceiling` (`free` plan).",
        "",
        f"The eaters alone harvest {100 * verdicts['eaters_home_share']:.0f}% of pile 1's bound and "
        f"{100 * verdicts['eaters_across_share']:.0f}% of pile 2's, with {verdicts['eaters_agents_across']:.1f} "
        f"agents there leaving {verdicts['eaters_ripe_standing']:.1f} ripe apples standing per step; the rest of "
        f"pile 2's bound is {verdicts['missing_across_per_agent']:.1f} apples per agent. Pile 2's best harvest "
        f"here, {100 * verdicts['best_across_share']:.0f}% of its bound with "
        f"{verdicts['best_ripe_standing']:.1f} ripe apples standing per step, is that of "
        f"{verdicts['best_across_team']}.",
    ])


def shipped_block() -> str:
    """The shipped teams' own evaluations (``ctma evaluate pretrained:NAME --json``), committed beside the
    moonshot results, as `ctma demo` prints them."""
    from ctma.teams.showcase import shipped_table

    rows = {path.stem: json.loads(path.read_text()) for path in sorted(SHIPPED.glob("*.json"))}
    return _lines([shipped_table(rows), "", "`ctma evaluate pretrained:NAME --json FILE` writes each row "
                   "(30 episodes × 500 steps on food_d37, `paper` rules, each team's own seed); `ctma demo` "
                   "prints the same table after its pipeline."])


def fidelity_block(name: str) -> Callable[[], str]:
    """A block of the learning-dynamics differential (examples/fidelity/report.py), from
    docs/results/fidelity/."""

    def render() -> str:
        sys.path.insert(0, str(ROOT / "examples" / "fidelity"))
        import report  # examples/fidelity/report.py

        return str(getattr(report, name)()).rstrip("\n") + "\n"

    return render


def placement_block(preset: str) -> Callable[[], str]:
    """Each printed point of ``preset``'s curve among the grid's seeds (and the original code's own runs)."""

    def render() -> str:
        from ctma.games.crossing.paper.placement import curve_placements, placement_table, placement_verdict

        placements = curve_placements(_grid(), preset)
        original = json.loads((RESULTS / "fidelity" / "original_code.json").read_text())
        others = {
            f"the original's code, {run['label']}": dict(zip(run["episodes"], run["crossed_ema"], strict=True))
            for run in original["runs"] if original["preset"] == preset
        }
        return _lines([placement_table(placements, others), "", placement_verdict(placements)])

    return render


def game_results_block(name: str) -> Callable[[], str]:
    """A game's results from docs/results/NAME.json (examples/NAME/results.py): per-seed rows and the summary."""

    def render() -> str:
        data = json.loads((RESULTS / f"{name}.json").read_text())
        summary = data["summary"]

        def interval(key: str) -> str:
            mean, (low, high) = summary[key]["mean"], summary[key]["ci"]
            return f"{mean:.2f} [{low:.2f}, {high:.2f}]"

        lines = [f"`{data['command']}` ({data['metric']}; {len(data['seeds'])} training seeds):", "",
                 "| seed | CTMA team (the strategist's pick) | CTMA | flat baseline | random team |",
                 "|---|---|---:|---:|---:|"]
        for seed, row in sorted(data["seeds"].items(), key=lambda item: int(item[0])):
            figures = " | ".join(f"{row[team]:.2f}" for team in ("ctma", "flat", "random"))
            lines.append(f"| {seed} | {row['ctma_team']} | {figures} |")
        lines += ["", "| team | mean [95% CI over seeds] |", "|---|---|",
                  f"| CTMA | {interval('ctma')} |", f"| flat baseline | {interval('flat')} |",
                  f"| random team | {interval('random')} |",
                  f"| CTMA - flat (paired) | {interval('ctma_minus_flat')} |"]
        low, high = summary["ctma_minus_flat"]["ci"]
        verdict = ("above zero: the CTMA team beats the flat baseline" if low > 0 else
                   "below zero: the flat baseline beats the CTMA team" if high < 0 else
                   "holding zero: the CTMA team and the flat baseline are not told apart")
        led = sum("none+" not in row["ctma_team"] for row in data["seeds"].values())
        lines += ["", f"The paired difference's interval is {verdict} at this budget. The strategist picked a "
                  f"leader other than `none` in {led} of {len(data['seeds'])} seeds."]
        if len(data["seeds"]) < 5:
            lines[-1] += (f" With {len(data['seeds'])} seeds a bootstrap interval is no wider than the seeds' own "
                          "range, so it understates the uncertainty: a first measurement, not a settled claim.")
        return _lines(lines)

    return render


def layers_remaining_block() -> str:
    """The core modules that still import a game and the import cycles left, from tests/test_layers.py."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ctma_test_layers", ROOT / "tests" / "test_layers.py")
    assert spec is not None and spec.loader is not None
    layers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(layers)
    if layers.KNOWN_GAME_IMPORTS:
        lines = ["Core modules that still import a game, each with the reason it must change:", "",
                 "| core module | why it must change |", "|---|---|"]
        lines += [f"| `{module}` | {reason} |" for module, reason in sorted(layers.KNOWN_GAME_IMPORTS.items())]
    else:
        lines = ["No core module imports a game."]
    lines.append("")
    if layers.KNOWN_CYCLES:
        lines.append("Import cycles left:")
        lines.append("")
        for cycle, reason in sorted(layers.KNOWN_CYCLES.items(), key=lambda item: sorted(item[0])):
            lines.append(f"* {', '.join(f'`{m}`' for m in sorted(cycle))}: {reason}")
    else:
        lines.append("No import cycle is left.")
    return _lines(lines)


BLOCKS: dict[str, Callable[[], str]] = {
    "layers-remaining": layers_remaining_block,
    "games-pursuit": game_results_block("pursuit"),
    "games-magent2": game_results_block("magent2"),
    "placement-baseline_t1.0_300": placement_block("baseline_t1.0_300"),
    "placement-traj_T8_t1.5": placement_block("traj_T8_t1.5"),
    "fidelity-first-updates": fidelity_block("first_updates_block"),
    "fidelity-differential": fidelity_block("differential_block"),
    "moonshot-teams": moonshot_block("team_table"),
    "moonshot-seeds": moonshot_block("seed_table"),
    "moonshot-held-out": moonshot_block("held_out_table"),
    "moonshot-curves": moonshot_block("curve_table", "tradeoff_curves"),
    "moonshot-findings": findings_block,
    "moonshot-matched": matched_block,
    "moonshot-paired": paired_block,
    "moonshot-shipped-pair": shipped_pair_block,
    "moonshot-keepers": keepers_block,
    "moonshot-harvest": harvest_block,
    "shipped-teams": shipped_block,
    "ceiling-teams": ceiling_teams_block,
    "ceiling": ceiling_block,
    "tour-times": tour_times_block,
    "bench-env_throughput": benchmark_block("env_throughput"),
    "bench-train_throughput": benchmark_block("train_throughput"),
    "bench-pettingzoo_adapter": benchmark_block("pettingzoo_adapter"),
    "bench-learner_scale": benchmark_block("learner_scale"),
    "demo-table": demo_block,
    "demo-budget": demo_budget_block,
    "strategist-held-out": strategist_held_out_block("strategist_held_out.json"),
    "strategist-held-out-v2": strategist_held_out_block("strategist_held_out_v2.json"),
    "demo-findings": demo_findings_block,
    "grid-baseline_t1.0_300": grid_block("baseline_t1.0_300"),
    "grid-traj_T8_t1.5": grid_block("traj_T8_t1.5"),
    "numerics-baseline_t1.0_300": numerics_block("baseline_t1.0_300"),
}


def regenerate(text: str, blocks: dict[str, Callable[[], str]] = BLOCKS) -> tuple[str, list[str]]:
    """The text with every generated block rewritten, and the keys of the blocks that changed.

    Raises:
        KeyError: For a block whose key has no generator.
    """
    changed: list[str] = []

    def replace(match: re.Match[str]) -> str:
        key = match["key"]
        if key not in blocks:
            raise KeyError(f"generated block {key!r} has no generator; known: {', '.join(blocks)}")
        body = blocks[key]()
        if body != match["body"]:
            changed.append(key)
        return match.group(1) + body + match.group(4)

    return BLOCK.sub(replace, text), changed


def plots() -> list[Path]:
    """The seed-band plots of the grid's presets, written beside the results."""
    from ctma.games.crossing.paper.tables import band_plot

    results = _grid()
    written = [band_plot(results, preset, RESULTS / f"curves_{preset}.png") for preset in results.presets()]
    plot = moonshot_code("moonshot_report").tradeoff_plot(json.loads(MOONSHOT.read_text()),
                                                          RESULTS / "moonshot_tradeoff.png")
    return [*written, plot]


def demo_summary(run_dir: Path) -> dict:
    """The summary of a finished `ctma demo` run that docs/results/demo/summary.json holds: its seed, the team the
    strategist chose, its held-out ratio, the budgets, and the seconds its steps took."""
    import yaml

    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    strategist = json.loads(next((run_dir / "steps").glob("4_*/result.json")).read_text())
    seconds = sum(json.loads(p.read_text()).get("seconds", 0.0) for p in (run_dir / "steps").glob("*/result.json"))
    rows = json.loads((run_dir / "steps" / "5_evaluate" / "eval.json").read_text())
    return {
        "seed": config.get("seed", 0),
        "team": next(name for name in rows if name.startswith("CTMA team")),
        "held_out_ratio": strategist.get("held_out_ratio"),
        "follower_episodes": config["followers"][0].get("params", {}).get("episodes"),
        "baseline_episodes": config.get("baseline", {}).get("episodes"),
        "eval_episodes": config.get("evaluation", {}).get("episodes"),
        "eval_steps": config.get("evaluation", {}).get("steps"),
        "seconds": round(seconds, 1),
    }


DEMO_TIMING = ("seconds",)
"""The summary's fields that depend on the machine's speed, not on what the demo computes: never compared."""


def _finished_demo(run_dir: Path) -> Path:
    evaluate = run_dir / "steps" / "5_evaluate"
    if not (evaluate / "eval.json").is_file():
        raise SystemExit(f"{evaluate / 'eval.json'} does not exist: run `ctma demo` to the end first")
    return evaluate


def demo_files(run_dir: Path) -> dict[str, str]:
    """What a finished `ctma demo` run publishes, as the text of each file of docs/results/demo/."""
    evaluate = _finished_demo(run_dir)
    rows = json.loads((evaluate / "eval.json").read_text())
    return {
        "report.md": (evaluate / "report.md").read_text(),
        "eval.json": json.dumps(rows, indent=2) + "\n",
        "summary.json": json.dumps(demo_summary(run_dir), indent=2) + "\n",
    }


def import_demo(run_dir: Path) -> None:
    """Copy a finished `ctma demo` run's evaluation rows, summary and report into docs/results/demo/."""
    files = demo_files(run_dir)
    DEMO.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (DEMO / name).write_text(text)


def _comparable(name: str, text: str) -> str:
    """A demo file's text with the machine-dependent fields left out (the summary's timings)."""
    if name != "summary.json":
        return text
    summary = {k: v for k, v in json.loads(text).items() if k not in DEMO_TIMING}
    return json.dumps(summary, indent=2) + "\n"


def demo_differences(run_dir: Path) -> list[str]:
    """The unified diff of each file of docs/results/demo/ that a finished `ctma demo` run does not reproduce
    (committed against the run's; the summary without its timings); empty when the run reproduces them all."""
    import difflib

    diffs = []
    for name, text in demo_files(run_dir).items():
        path = DEMO / name
        committed = _comparable(name, path.read_text()) if path.is_file() else ""
        produced = _comparable(name, text)
        if committed != produced:
            diffs.append("".join(difflib.unified_diff(
                committed.splitlines(keepends=True), produced.splitlines(keepends=True),
                fromfile=f"committed {path.relative_to(ROOT)}", tofile=f"this run's {name}")))
    return diffs


def check_demo(run_dir: Path) -> int:
    """Print whether a finished `ctma demo` run reproduces docs/results/demo/ (a diff per file if not); 0 if it
    does, else 1."""
    diffs = demo_differences(run_dir)
    if not diffs:
        print(f"`ctma demo` reproduces docs/results/demo/ ({', '.join(demo_files(run_dir))})")
        return 0
    print("`ctma demo` no longer prints the committed docs/results/demo/: if the change is meant, regenerate it "
          "with `python scripts/gen_docs.py --demo` and commit it.\n")
    print("\n".join(diffs))
    return 1


def run_demo(run_dir: Path) -> Path:
    """Run the full `ctma demo` (the shipped config, no overrides) into ``run_dir``, which must not exist.

    Raises:
        SystemExit: If ``run_dir`` exists (its finished steps would be kept, not recomputed), or the demo fails.
    """
    from ctma.cli import main as ctma

    if run_dir.exists():
        raise SystemExit(f"{run_dir} exists: the demo is checked and regenerated in a fresh directory")
    if ctma(["demo", "--out", str(run_dir), "--no-progress"]) != 0:
        raise SystemExit("`ctma demo` failed")
    return run_dir


def _imported(run_dir: Path) -> int:
    import_demo(run_dir)
    return 0


def _with_fresh_demo(action: Callable[[Path], int]) -> int:
    """``action`` on a full `ctma demo` run made in a temporary directory, removed afterwards."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="ctma-demo-") as tmp:
        return action(run_demo(Path(tmp) / "demo"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if a block is stale")
    parser.add_argument("--demo", action="store_true",
                        help="run the full `ctma demo` in a fresh directory, import it and regenerate the docs")
    parser.add_argument("--check-demo", nargs="?", const="", metavar="RUN_DIR",
                        help="exit 1 with a diff unless a full `ctma demo` (run afresh, or RUN_DIR) reproduces "
                        "docs/results/demo/")
    parser.add_argument("--import-demo", type=Path, metavar="RUN_DIR")
    parser.add_argument("--import-grid", nargs=2, metavar=("DIR", "NAME"))
    args = parser.parse_args(argv)
    if args.check_demo is not None:
        if args.check or args.demo or args.import_demo or args.import_grid:
            parser.error("--check-demo runs alone")
        return check_demo(Path(args.check_demo)) if args.check_demo else _with_fresh_demo(check_demo)
    if args.demo and args.import_demo:
        parser.error("--demo makes its own run: give --demo or --import-demo, not both")
    if args.demo and args.check:
        parser.error("--demo rewrites the docs; check them with --check afterwards")
    if args.demo:
        _with_fresh_demo(_imported)
    if args.import_demo:
        import_demo(args.import_demo)
    if args.import_grid:
        source, name = Path(args.import_grid[0]) / "reproduce.json", args.import_grid[1]
        shutil.copyfile(source, RESULTS / f"{name}.json")
    stale = []
    for path in DOCS:
        text = path.read_text()
        new, changed = regenerate(text)
        stale += [f"{path.relative_to(ROOT)}: {key}" for key in changed]
        if changed and not args.check:
            path.write_text(new)
    if args.check:
        if stale:
            print("stale generated blocks (run `python scripts/gen_docs.py`):\n  " + "\n  ".join(stale))
            return 1
        print("every generated block matches docs/results/")
        return 0
    plots()
    print("\n".join(f"rewrote {s}" for s in stale) or "every generated block was up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
