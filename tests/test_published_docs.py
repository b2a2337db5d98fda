"""Every published table is generated from the committed results in docs/results/ (scripts/gen_docs.py)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _gen_docs() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _gen_docs()


@pytest.mark.parametrize("path", GEN.DOCS, ids=lambda p: p.name)
def test_published_tables_equal_what_the_committed_results_produce(path: Path) -> None:
    _, changed = GEN.regenerate(path.read_text())
    assert not changed, f"{path.name}: blocks {changed} differ from docs/results/; run python scripts/gen_docs.py"


def test_every_generator_has_its_block_in_the_docs() -> None:
    text = "".join(p.read_text() for p in GEN.DOCS)
    missing = [key for key in GEN.BLOCKS if f"<!-- begin generated: {key} -->" not in text]
    assert not missing


def test_a_hand_edited_number_is_caught() -> None:
    text = (ROOT / "README.md").read_text()
    match = next(m for m in GEN.BLOCK.finditer(text) if m["key"] == "demo-table")
    body = match["body"]
    digit = re.search(r"\d\.\d\d", body)
    assert digit is not None
    edited = body[: digit.start()] + ("9" if body[digit.start()] != "9" else "8") + body[digit.start() + 1 :]
    tampered = text.replace(body, edited, 1)
    fixed, changed = GEN.regenerate(tampered)
    assert changed == [match["key"]] and fixed == text


def test_check_mode_exits_nonzero_on_a_stale_block(tmp_path: Path, monkeypatch, capsys) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- begin generated: demo-table -->\nold\n<!-- end generated: demo-table -->\n")
    monkeypatch.setattr(GEN, "DOCS", [doc])
    monkeypatch.setattr(GEN, "ROOT", tmp_path)
    assert GEN.main(["--check"]) == 1
    assert "doc.md: demo-table" in capsys.readouterr().out
    assert doc.read_text().count("old") == 1  # --check writes nothing


def test_the_numerics_finding_holds_for_the_committed_results() -> None:
    """docs/reproducing.md's statements about `stable_norm` are true of docs/results/."""
    from ctma.experiments import paper_numbers
    from ctma.experiments.results import ReproduceResults, seed_stats

    preset = "baseline_t1.0_300"
    stable = ReproduceResults.load(GEN.GRID)
    plain = ReproduceResults.load(GEN.PLAIN_NORM)
    printed = paper_numbers.PRINTED_CURVES[preset]
    bands = {}
    for name, results in (("stable", stable), ("plain", plain)):
        episodes, band = results.curve_band(preset)
        assert band.shape[0] >= 3
        bands[name] = {e: band[:, episodes.index(e)] for e in GEN.NUMERICS_POINTS}
    for episode in GEN.NUMERICS_POINTS:
        assert bands["plain"][episode].mean() < bands["stable"][episode].mean()
    for episode in (400, 600, 800, 1000):
        assert np.ptp(bands["plain"][episode]) > np.ptp(bands["stable"][episode])
    for checkpoint in (500, 1000):
        mean, half = seed_stats(stable.values(preset, checkpoint, "crossed_mean"))
        assert abs(float(np.mean(plain.values(preset, checkpoint, "crossed_mean"))) - mean) <= half
    for episode in (400, 600, 800):
        assert (bands["stable"][episode] < printed[episode]).all()
        assert (bands["plain"][episode] < printed[episode]).all()


def test_the_demo_findings_hold_for_the_committed_report() -> None:
    """docs/results.md's statements about the demo are worded from docs/results/demo/: a comparison says "more"
    or "fewer" only where the two rows' 95% intervals over episodes do not overlap."""
    rows = json.loads((GEN.DEMO / "eval.json").read_text())
    summary = json.loads((GEN.DEMO / "summary.json").read_text())
    page = (ROOT / "docs" / "results.md").read_text()
    block = next(m["body"] for m in GEN.BLOCK.finditer(page) if m["key"] == "demo-findings")

    def word(a: dict, b: dict, key: str) -> str:
        if a[f"{key}_mean"] - a[f"{key}_ci"] > b[f"{key}_mean"] + b[f"{key}_ci"]:
            return "more"
        if a[f"{key}_mean"] + a[f"{key}_ci"] < b[f"{key}_mean"] - b[f"{key}_ci"]:
            return "fewer"
        return "not resolved"

    team, base = rows[summary["team"]], rows["temperature baseline"]
    assert (f"crossing {word(team, base, 'crossed')}, apples per agent {word(team, base, 'apples_per_agent')}."
            in block.splitlines()[0])
    learned = next(name for name in rows if "learned+" in name)
    best = max((name for name in rows if "T8+" in name or "straight+" in name), key=lambda n: rows[n]["crossed_mean"])
    leaders = block.splitlines()[1]
    assert f"{learned} (" in leaders and f"crosses most, {best} (" in leaders
    assert leaders.endswith(f"crossing {word(rows[learned], rows[best], 'crossed')}, apples per agent "
                            f"{word(rows[learned], rows[best], 'apples_per_agent')}.")
    ratio = summary["held_out_ratio"]
    assert f"reaches {100 * ratio:.1f}% of the best per-variant choice (goal ≥ 95%: " \
           f"{'met' if ratio >= 0.95 else 'not met'})" in block
    most = max(rows, key=lambda name: rows[name]["crossed_mean"])
    assert ("its pick is also the team that crosses most" in block) == (most == summary["team"])
    both = [n for n, r in rows.items() if r["crossed_mean"] >= 9.5 and word(r, base, "apples_per_agent") == "more"]
    assert ("no team crosses ≥ 9.5 agents with more apples per agent than the baseline" in block) == (not both)


def test_the_grid_findings_hold_for_the_committed_results() -> None:
    """docs/reproducing.md's statements about where the printed runs fall among the seeds are true."""
    from ctma.experiments import paper_numbers
    from ctma.experiments.results import ReproduceResults, seed_stats

    results = ReproduceResults.load(GEN.GRID)

    def points_above_every_seed(preset: str) -> tuple[int, int, int]:
        episodes, band = results.curve_band(preset)
        printed = paper_numbers.PRINTED_CURVES[preset]
        shared = [e for e in printed if e in episodes]
        above = [e for e in shared if (band[:, episodes.index(e)] < printed[e]).all()]
        one_reaches = [e for e in shared if (band[:, episodes.index(e)] >= printed[e]).sum() == 1]
        return len(above), len(shared), len(one_reaches)

    base = "baseline_t1.0_300"
    assert points_above_every_seed(base) == (12, 15, 3)
    apples, crossed = paper_numbers.BASELINE[base]
    table5_above = sum(
        max(results.values(base, c, "crossed_mean")) < crossed[k] for k, c in enumerate(paper_numbers.CHECKPOINTS)
    )
    assert table5_above == 5
    for checkpoint, k in ((2500, 4), (3000, 5)):
        values = results.values(base, checkpoint, "apples_per_agent_mean")
        assert sum(v >= apples[k] for v in values) >= 2
    traj = "traj_T8_t1.5"
    paper_crossed = paper_numbers.TABLE7_TRAJECTORY[1.5][0]
    paper_apples = paper_numbers.TABLE7_TRAJECTORY[1.5][1]
    apples_outside = []
    for k, checkpoint in enumerate(paper_numbers.CHECKPOINTS):
        mean, half = seed_stats(results.values(traj, checkpoint, "crossed_mean"))
        assert abs(mean - paper_crossed[k]) <= half, checkpoint
        mean, half = seed_stats(results.values(traj, checkpoint, "apples_per_agent_mean"))
        if abs(mean - paper_apples[k]) > half:
            apples_outside.append((checkpoint, "above" if mean > paper_apples[k] else "below"))
    assert apples_outside == [(2500, "above")]
    for case in [f"T{i}" for i in range(1, 9)]:
        assert np.mean(results.values(traj, 1000, "crossed_mean", case)) > 8.5
    assert points_above_every_seed(traj) == (5, 7, 2)


def test_the_performance_statements_hold_for_the_committed_benchmark() -> None:
    """docs/performance.md's goal statements are true of docs/results/benchmarks/train_throughput.txt."""
    lines = (GEN.BENCHMARKS / "train_throughput.txt").read_text().splitlines()
    figures = {name: float(value.split()[0]) for name, _, value in (line.partition(": ") for line in lines)
               if value and not name.startswith("#")}
    assert figures["eval_traj_T8_8x30_seconds"] <= 120
    assert figures["train_8runs_unique_views_agent_steps_per_s"] >= 15_000
    assert figures["train_8runs_agent_steps_per_s"] < 15_000
    assert figures["ratio_8runs_update_dedup_vs_plain"] > 2
    assert figures["ratio_8runs_update_unique_views_vs_dedup"] > 1
    assert figures["ratio_8runs_rollout_skip_tagged_vs_full"] > 1
    rollout, update = (figures[f"train_8runs_{part}_seconds_per_episode"] for part in ("rollout", "update"))
    assert rollout > update


def test_the_ceiling_statement_holds_for_the_committed_results() -> None:
    """docs/results.md: a perfect team crosses all ten agents and eats the bound (the relay planner)."""
    ceiling = json.loads(GEN.CEILING.read_text())
    relay, plans = ceiling["planners"]["relay"], ceiling["bounds"]["plans"]
    assert relay["crossed_mean"] == 10 and relay["apples_per_agent_mean"] == plans["free"]["per_agent"]
    assert plans["straight"]["per_agent"] < plans["free"]["per_agent"]


def test_the_moonshot_limits_hold_in_the_committed_results() -> None:
    """Each statement of docs/moonshot.md's "What it shows, and what limits it", checked against
    docs/results/moonshot.json, the keepers' and harvest results and the strategist reports copied beside them."""
    report = GEN.moonshot_code("moonshot_report")  # examples/moonshot/, outside the package
    findings, seed_summary = report.findings, report.seed_summary

    results = json.loads((ROOT / "docs" / "results" / "moonshot.json").read_text())
    keepers = json.loads((ROOT / "docs" / "results" / "moonshot_keepers.json").read_text())
    harvest = json.loads((ROOT / "docs" / "results" / "moonshot_harvest.json").read_text())
    page = (ROOT / "docs" / "moonshot.md").read_text()
    teams = results["teams"]
    runs = teams["moonshot"]["runs"]
    assert len(runs) == 3
    trajectory = teams["trajectory_followers"]["runs"]
    baseline = {row["seed"]: row for row in teams["baseline"]["runs"]}

    def pair(name: str) -> list[dict]:
        return [run["fixed_pairs"][name] for run in runs]

    # The crossing goal in every seed; more apples than the same seed's baseline in two seeds, fewer in seed 0,
    # whose baseline eats most, so the paired difference is not resolved; the baseline's interval several times
    # the team's.
    facts = findings(results)
    assert facts["crossed_goal_met"] and facts["apples_against_baseline"] == "not resolved"
    assert all(run["crossed_mean"] >= 9.5 for run in runs)
    below = [run["seed"] for run in runs
             if run["apples_per_agent_mean"] <= baseline[run["seed"]]["apples_per_agent_mean"]]
    assert below == [0] and max(baseline, key=lambda s: baseline[s]["apples_per_agent_mean"]) == 0
    team_half = seed_summary(runs, "apples_per_agent_mean")[1]
    base_mean, base_half = seed_summary(teams["baseline"]["runs"], "apples_per_agent_mean")
    assert base_half > 3 * team_half
    assert seed_summary(teams["baseline"]["runs"], "crossed_mean")[0] < 5
    # The best members' clones add crossers and apples: each keepers' late call with the clones against the keepers'
    # curve (each agent's own networks) at the same step, seed by seed.
    curve = {point["value"]: {row["seed"]: row for row in point["runs"]} for point in keepers["curve"]["points"]}
    for step in (350, 400):
        for run in runs:
            clones, own = run["fixed_pairs"][f"goal_keepers{step}+keepers_clones{step}"], curve[step][run["seed"]]
            assert clones["crossed_mean"] > own["crossed_mean"], (step, run["seed"])
            assert clones["apples_per_agent_mean"] > own["apples_per_agent_mean"], (step, run["seed"])
    # Pile 2: the clones harvest more of it than any team of own networks and leave fewer ripe apples standing; ten
    # agents across with their own networks harvest less of it than the eaters alone, with more agents there.
    harvest_mean = GEN.moonshot_code("harvest_report").team_summary

    rows = harvest["teams"]
    cloned = [label for label in rows if "clones" in label]
    own_teams = [label for label in rows if label not in cloned]
    assert len(cloned) == 2 and len(own_teams) == 6
    assert min(harvest_mean(rows[c], "apples_across")[0] for c in cloned) > max(
        harvest_mean(rows[o], "apples_across")[0] for o in own_teams)
    assert max(harvest_mean(rows[c], "ripe_across")[0] for c in cloned) < min(
        harvest_mean(rows[o], "ripe_across")[0] for o in own_teams)
    everyone, eaters = rows["everyone across, then eaters (`goal_park+handoff`)"], rows["eaters alone (`none+eater`)"]
    assert harvest_mean(everyone, "agents_across")[0] > harvest_mean(eaters, "agents_across")[0]
    assert harvest_mean(everyone, "apples_across")[0] < harvest_mean(eaters, "apples_across")[0]
    # The learned followers move the trade-off: more apples than T8 in every seed, crossing intervals overlap.
    park = pair("park+harvester")
    assert min(r["apples_per_agent_mean"] for r in park) > max(r["apples_per_agent_mean"] for r in trajectory)
    (park_c, park_h), (traj_c, traj_h) = seed_summary(park, "crossed_mean"), seed_summary(trajectory, "crossed_mean")
    assert abs(park_c - traj_c) <= park_h + traj_h
    # Split teams buy apples with crossers: mixed5 under park eats more and crosses fewer in every seed.
    for mixed, alone in zip(pair("park+mixed5"), park, strict=True):
        assert mixed["apples_per_agent_mean"] > alone["apples_per_agent_mean"]
        assert mixed["crossed_mean"] < alone["crossed_mean"]
    # Handoff teams: more apples than the harvesters alone in every seed (6.1 to 7.1 more), at least as many crossers
    # within the episodes' intervals.
    for run in runs:
        for leader in ("park", "goal_park"):
            handoff, alone = run["fixed_pairs"][f"{leader}+handoff"], run["fixed_pairs"][f"{leader}+harvester"]
            assert 6.1 <= round(handoff["apples_per_agent_mean"] - alone["apples_per_agent_mean"], 1) <= 7.1
            assert handoff["crossed_mean"] >= alone["crossed_mean"] - handoff["crossed_ci"] - alone["crossed_ci"]
    # The plain late call: fewer apples than the eaters alone in every seed, under three quarters of their pile-1
    # apples; its agents follow with networks that learned from the spawn only.
    for late, alone in zip(pair("goal_call+late_handoff"), pair("none+eater"), strict=True):
        assert late["apples_per_agent_mean"] < alone["apples_per_agent_mean"]
    late_home = rows["late call at 300 (`goal_call+late_handoff`)"]
    assert all(late["apples_home"] < 0.75 * alone["apples_home"] for late, alone in zip(late_home, eaters, strict=True))
    assert "the harvest sim starts every episode there" in page
    # The regrowth caps the apples: the straight bound; the team eats about that much, about two ripe pile-2 apples
    # standing per step.
    ceiling = json.loads((ROOT / "docs" / "results" / "ceiling.json").read_text())
    straight = ceiling["bounds"]["plans"]["straight"]["per_agent"]
    assert f"`straight` bound, {straight:.1f} apples per agent" in page
    assert abs(seed_summary(runs, "apples_per_agent_mean")[0] - straight) < 1
    assert all(1.5 < harvest_mean(rows[c], "ripe_across")[0] < 2.5 for c in cloned)
    assert "eater 3000 episodes x 300 steps" in teams["moonshot"]["budget"]
    assert teams["baseline"]["budget"].startswith("3000 episodes")
    # The best eater's clones: >= 9 crossed on food_d37 in every seed without a zone, the eaters' own networks <= 6,
    # fewer apples than the strategist's team; on walled_east above the baseline in every seed, the best candidate
    # and chosen in seeds 0 and 1, a keepers' call better and chosen in seed 2.
    for run in runs:
        cloned, own = run["fixed_pairs"]["none+eater_clones"], run["fixed_pairs"]["none+eater"]
        assert cloned["crossed_mean"] >= 9 and own["crossed_mean"] <= 6
        assert cloned["apples_per_agent_mean"] < run["apples_per_agent_mean"]
    for entry in results["held_out"]:
        (walled,) = [row for row in entry["variants"] if row["variant"] == "walled_east"]
        assert walled["scores"]["none+eater_clones"] > walled["baseline_score_mean"]
        assert walled["chosen"] == walled["best"]
        assert (walled["best"] == "none+eater_clones") == (entry["seed"] in (0, 1)), entry["seed"]
        assert entry["seed"] in (0, 1) or walled["best"].startswith("goal_keepers")
    assert "the rich pile behind a wall with a one-cell opening" in page
    # The rehearsal generalises: >= 95% of the best per-variant choice in every seed, at least the best fixed pair's
    # share; a rehearsal is 17 pairs x 8 episodes x 500 steps.
    reports = [json.loads((ROOT / "docs" / "results" / "moonshot" / f"s{run['seed']}" / "report.json").read_text())
               for run in runs]
    assert all(r["chooser"] == "rehearsal" and r["ratio"] >= 0.95 for r in reports)
    assert all(r["ratio"] >= r["best_fixed_ratio"] for r in reports)
    assert all(len(r["pairs"]) == 17 for r in reports)
    assert all(r["settings"]["evaluation"]["episodes"] == 8 and r["settings"]["evaluation"]["steps"] == 500
               for r in reports)
    import yaml

    for run in runs:
        copied = ROOT / "docs" / "results" / "moonshot" / f"s{run['seed']}" / "config.yaml"
        assert yaml.safe_load(copied.read_text())["game"]["map"] == "food_d37"
    assert "tuned on the episodes\nthat score them" in page  # the caveat on the keepers' call steps stands
    assert "held-out `walled_east` episodes" in page  # and on the eater clones, added after a prototype there
    # The shipped team is seed 0's, the seed whose team crosses fewest.
    assert min(runs, key=lambda run: run["crossed_mean"])["seed"] == 0 and "crosses fewest agents" in page


def test_the_moonshot_claims_are_worded_from_the_paired_intervals_of_the_committed_rows() -> None:
    """docs/results/moonshot.json's per-seed rows are its teams' rows with their env-steps; every comparison word
    of the generated findings is the one the paired 95% bootstrap interval allows, recomputed here from the rows;
    the goal is not stated as met unless every baseline's interval says "more"."""
    from ctma.eval.stats import paired_comparison

    comparisons = GEN.moonshot_code("comparisons")  # examples/moonshot/, outside the package
    not_yet_measured = comparisons.NOT_YET_MEASURED
    pipeline_env_steps, team_env_steps = comparisons.pipeline_env_steps, comparisons.team_env_steps

    results = json.loads(GEN.MOONSHOT.read_text())
    teams = results["teams"]
    per_seed = results["per_seed"]
    for team in ("moonshot", "baseline", "trajectory_followers"):
        rows = sorted((row for row in per_seed if row["team"] == team), key=lambda row: row["seed"])
        runs = sorted(teams[team]["runs"], key=lambda run: run["seed"])
        assert [(r["seed"], r["crossed_mean"], r["apples_per_agent_mean"]) for r in rows] == [
            (r["seed"], r["crossed_mean"], r["apples_per_agent_mean"]) for r in runs]
    configs = GEN._moonshot_configs()
    steps = {row["seed"]: row["env_steps"] for row in per_seed if row["team"] == "moonshot"}
    assert steps == {seed: team_env_steps(pipeline_env_steps(config)) for seed, config in configs.items()}
    assert {row["env_steps"] for row in per_seed if row["team"] == "baseline"} == {3000 * 300}
    assert not any(row["team"] == "compute_matched_baseline" for row in per_seed)

    def word(team: str, key: str) -> str:
        mine = {run["seed"]: run[key] for run in teams["moonshot"]["runs"]}
        theirs = {run["seed"]: run[key] for run in teams[team]["runs"]}
        seeds = sorted(mine)
        d = paired_comparison([mine[s] for s in seeds], [theirs[s] for s in seeds]).difference
        return "more" if d.low > 0 else "fewer" if d.high < 0 else "not resolved"

    readme, page = (ROOT / "README.md").read_text(), (ROOT / "docs" / "moonshot.md").read_text()
    findings = next(m["body"] for m in GEN.BLOCK.finditer(page) if m["key"] == "moonshot-findings")
    assert findings in readme
    assert f"Paired over seeds it crosses {word('baseline', 'crossed_mean')} than the baseline (" in findings
    apples = word("baseline", "apples_per_agent_mean")
    assert apples == "not resolved" and "P(improvement) 0.67: not resolved." in findings
    assert (f"it crosses {word('trajectory_followers', 'crossed_mean')} (" in findings
            and f"and eats {word('trajectory_followers', 'apples_per_agent_mean')} (" in findings)
    assert "apples per agent than every baseline, the paired 95% CI above zero): not met." in findings
    assert f"compute-matched baseline: {not_yet_measured}" in findings
    assert "the same-budget baseline's" in findings and "(more)" not in readme + page
    cells: dict[str, list[tuple[float, float]]] = {}
    for entry in results["held_out"]:
        for row in entry["variants"]:
            # The actual game's map (food_d37, in the rows of results made under the old default) is not held out.
            if row["rich_pile"] and row["variant"] != results["evaluation"]["map"]:
                cells.setdefault(row["variant"], []).append((row["chosen_score_mean"], row["baseline_score_mean"]))
    assert "food_d37, the actual game's map, is not held out and is left out of these figures" in findings
    higher = [v for v, pairs in cells.items()
              if paired_comparison([c for c, _ in pairs], [b for _, b in pairs]).difference.low > 0]
    assert (f"its score is higher (the interval above zero) on {len(higher)} of {len(cells)} such variants"
            in findings)
    matched = next(m["body"] for m in GEN.BLOCK.finditer(page) if m["key"] == "moonshot-matched")
    assert f"| 0 | {not_yet_measured} |" in matched


def test_the_cloned_baseline_is_the_shipped_baseline_s_best_member_played_on_the_moonshot_s_episodes() -> None:
    """docs/results/moonshot_cloned_baseline.json: the cloned member is the trial's best; the moonshot's rows at
    evaluation seed 0 are `ctma evaluate pretrained:moonshot`'s (the committed shipped row), so every team was
    played on its episodes; the page's words follow the episode-by-episode intervals."""
    from ctma.eval.stats import paired_comparison

    cloned = json.loads(GEN.CLONED.read_text())
    info = cloned["cloned_baseline"]
    scores = info["member_scores"]
    assert len(scores) == 10 and info["best_member"] == scores.index(max(scores))
    shipped = json.loads((GEN.SHIPPED / "moonshot.json").read_text())
    (own,) = [run for run in cloned["teams"]["moonshot"]["runs"] if run["seed"] == shipped["seed"]]
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci"):
        assert own[key] == shipped[key], key
    assert own["episodes"] == shipped["episodes"] and len(own["apples_per_agent"]) == shipped["episodes"]
    page = (ROOT / "docs" / "moonshot.md").read_text()
    for team, label in (("baseline", "`pretrained:baseline`"), ("cloned_baseline", "cloned baseline: ")):
        strata, mine, theirs = [], [], []
        for a, b in zip(cloned["teams"]["moonshot"]["runs"], cloned["teams"][team]["runs"], strict=True):
            assert a["seed"] == b["seed"]
            mine += a["apples_per_agent"]
            theirs += b["apples_per_agent"]
            strata += [a["seed"]] * len(a["apples_per_agent"])
        d = paired_comparison(mine, theirs, strata).difference
        words = "more" if d.low > 0 else "fewer" if d.high < 0 else "difference not resolved"
        (line,) = [line for line in page.splitlines() if line.startswith(f"| {label}") and "the claim" not in line
                   and "crosses" in line]
        assert line.endswith(f"apples: {words} |"), line
        assert f"{d.value:+.2f} [{d.low:+.2f}, {d.high:+.2f}]" in line


def test_the_copied_moonshot_reports_show_images_that_are_committed_beside_them() -> None:
    """docs/results/moonshot/s<seed>/report.md (a run's report, copied by examples/moonshot/moonshot.py) links its
    learning curves and team GIF; both are copied with it."""
    import re

    reports = sorted((ROOT / "docs" / "results" / "moonshot").glob("s*/report.md"))
    assert len(reports) == 3
    for report in reports:
        linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report.read_text())
        assert sorted(linked) == ["curves.png", "team.gif"], report
        for name in linked:
            assert (report.parent / name).stat().st_size > 1000, report.parent / name


def test_the_demo_budget_words_follow_the_demo_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/results.md's account of what the demo trains is worded from demo.yaml: a changed budget changes it."""
    import yaml

    from ctma.commands import demo

    config = yaml.safe_load(demo.demo_config_path().read_text())
    config["strategist"]["train"].update(variants=12, held_out={"draw": 6, "seed": 9999, "episodes": 8})
    config["followers"][0]["params"]["episodes"] = 777
    changed = tmp_path / "demo.yaml"
    changed.write_text(yaml.safe_dump(config))
    monkeypatch.setattr(demo, "demo_config_path", lambda name=None: changed)
    text = GEN.demo_budget_block()
    assert "follower team `zone_follower` 777 episodes in the scout's sims" in text
    assert "master policy fitted on 12 generated variants and both judged on 6 held out (drawn with seed 9999)" in text
    assert "within 96 sim episodes (8 candidates a generation, 2 episodes each)" in text  # the learned leader's
