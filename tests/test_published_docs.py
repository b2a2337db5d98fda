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
    """docs/results.md's statements about the demo are true of docs/results/demo/."""
    import json

    rows = json.loads((GEN.DEMO / "eval.json").read_text())
    summary = json.loads((GEN.DEMO / "summary.json").read_text())
    team, base = rows[summary["team"]], rows["temperature baseline"]

    def low(row: dict, key: str) -> float:
        return row[f"{key}_mean"] - row[f"{key}_ci"]

    def high(row: dict, key: str) -> float:
        return row[f"{key}_mean"] + row[f"{key}_ci"]

    assert low(team, "crossed") > high(base, "crossed")
    assert team["apples_per_agent_mean"] < base["apples_per_agent_mean"]
    learned = next(row for name, row in rows.items() if "learned+" in name)
    hard_coded = [row for name, row in rows.items() if "T8+" in name or "straight+" in name]
    best = max(hard_coded, key=lambda row: row["crossed_mean"])
    assert abs(learned["crossed_mean"] - best["crossed_mean"]) <= max(learned["crossed_ci"], best["crossed_ci"])
    assert learned["apples_per_agent_mean"] > best["apples_per_agent_mean"]
    assert summary["held_out_ratio"] >= 0.95
    led = [row for name, row in rows.items() if name.startswith("fixed:") and "none+" not in name]
    assert max(row["crossed_mean"] for row in led) > team["crossed_mean"]
    assert not any(r["crossed_mean"] >= 9.5 and r["apples_per_agent_mean"] > base["apples_per_agent_mean"]
                   for r in rows.values())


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
    """Each statement of docs/moonshot.md's "What limits it", checked against docs/results/moonshot.json and the
    strategist reports copied beside it."""
    from ctma.experiments.moonshot_report import seed_summary

    results = json.loads((ROOT / "docs" / "results" / "moonshot.json").read_text())
    page = (ROOT / "docs" / "moonshot.md").read_text()
    teams = results["teams"]
    runs = teams["moonshot"]["runs"]
    assert len(runs) == 3
    trajectory = teams["trajectory_followers"]["runs"]
    baseline = {row["seed"]: row for row in teams["baseline"]["runs"]}

    def pair(name: str) -> list[dict]:
        return [run["fixed_pairs"][name] for run in runs]

    park = pair("park+harvester")
    harvesters = [row for run in runs for name, row in run["fixed_pairs"].items() if name.endswith("+harvester")]
    # The learned followers move the trade-off: more apples than T8 in every seed, crossing intervals overlap.
    assert min(r["apples_per_agent_mean"] for r in park) > max(r["apples_per_agent_mean"] for r in trajectory)
    (park_c, park_h), (traj_c, traj_h) = seed_summary(park, "crossed_mean"), seed_summary(trajectory, "crossed_mean")
    assert abs(park_c - traj_c) <= park_h + traj_h
    # Split teams buy apples with crossers: mixed5 under park eats more and crosses fewer in every seed; mixed2
    # under goal_park is the only learned pair at >= 9.5 crossed, in one seed, with more apples than that seed's
    # harvester pairs and fewer than the baseline.
    for mixed, alone in zip(pair("park+mixed5"), park, strict=True):
        assert mixed["apples_per_agent_mean"] > alone["apples_per_agent_mean"]
        assert mixed["crossed_mean"] < alone["crossed_mean"]
    at_goal = [(run["seed"], name, row) for run in runs for name, row in run["fixed_pairs"].items()
               if row["crossed_mean"] >= 9.5 and "food-seeking" not in name]
    assert [(seed, name) for seed, name, _ in at_goal] == [(0, "goal_park+mixed2")]
    seed0 = next(run for run in runs if run["seed"] == 0)["fixed_pairs"]
    best_harvesters = max(row["apples_per_agent_mean"] for name, row in seed0.items() if name.endswith("+harvester"))
    assert best_harvesters < at_goal[0][2]["apples_per_agent_mean"] < baseline[0]["apples_per_agent_mean"]
    # Handoff teams buy apples without losing crossers: under park and goal_park, more apples than the harvesters
    # alone in every seed (3.8 to 8.1 more), crossing equal within the episodes' intervals.
    for run in runs:
        for leader in ("park", "goal_park"):
            handoff, alone = run["fixed_pairs"][f"{leader}+handoff"], run["fixed_pairs"][f"{leader}+harvester"]
            assert 3.8 <= handoff["apples_per_agent_mean"] - alone["apples_per_agent_mean"] <= 8.1
            assert abs(handoff["crossed_mean"] - alone["crossed_mean"]) <= handoff["crossed_ci"] + alone["crossed_ci"]
    # The late call: the strategist's team in every seed, more apples than every pair carrying more than half the
    # team across (5.0 to 8.6 more than the best handoff team), 87% to 92% of the straight bound; fewer crossers
    # than the handoff teams in two seeds.
    ceiling = json.loads((ROOT / "docs" / "results" / "ceiling.json").read_text())
    straight = ceiling["bounds"]["plans"]["straight"]["per_agent"]
    assert all(run["choice"] == "CTMA team (goal_call+late_handoff) of pipeline 'moonshot'" for run in runs)
    fewer = 0
    for run in runs:
        late = run["fixed_pairs"]["goal_call+late_handoff"]
        crossers = [row for name, row in run["fixed_pairs"].items() if name != "goal_call+late_handoff"
                    and row["crossed_mean"] > 5]
        assert late["apples_per_agent_mean"] > max(row["apples_per_agent_mean"] for row in crossers)
        handoffs_here = [run["fixed_pairs"][f"{leader}+handoff"] for leader in ("park", "goal_park")]
        gain = late["apples_per_agent_mean"] - max(row["apples_per_agent_mean"] for row in handoffs_here)
        assert 5.0 <= round(gain, 1) <= 8.6
        assert 0.87 <= round(late["apples_per_agent_mean"] / straight, 2) <= 0.92
        fewer += late["crossed_mean"] < min(row["crossed_mean"] for row in handoffs_here)
    assert fewer == 2
    assert "the harvest sim starts every episode there" in page
    # The regrowth caps the apples: the straight bound, harvesters under two thirds of it and handoff teams under
    # four fifths in every seed, the baseline above nine tenths of it with fewer than half its agents across; the
    # eaters alone, trained with the baseline's budget, within 2.5 apples of their seed's baseline.
    assert f"`straight` bound, {straight:.1f} apples per agent" in page
    assert max(r["apples_per_agent_mean"] for r in harvesters) < 2 / 3 * straight
    handoffs = [row for run in runs for name, row in run["fixed_pairs"].items() if name.endswith("+handoff")
                and not name.endswith("late_handoff")]
    assert max(r["apples_per_agent_mean"] for r in handoffs) < 4 / 5 * straight
    assert seed_summary(teams["baseline"]["runs"], "apples_per_agent_mean")[0] > 0.9 * straight
    assert seed_summary(teams["baseline"]["runs"], "crossed_mean")[0] < 5
    assert "eater 3000 episodes x 300 steps" in teams["moonshot"]["budget"]
    assert teams["baseline"]["budget"].startswith("3000 episodes")
    for run in runs:
        eaters = run["fixed_pairs"]["none+eater"]["apples_per_agent_mean"]
        assert abs(eaters - baseline[run["seed"]]["apples_per_agent_mean"]) < 2.5
    # The rehearsal generalises: >= 95% of the best per-variant choice in every seed; the best fixed pair (the late
    # call in every seed) within one point of it or below; the master policy alone fits its training variants
    # (accuracy >= 0.9) but stays below 95% in every seed; a rehearsal is 14 pairs x 8 episodes x 500 steps.
    reports = [json.loads((ROOT / "docs" / "results" / "moonshot" / f"s{run['seed']}" / "report.json").read_text())
               for run in runs]
    assert all(r["chooser"] == "rehearsal" and r["ratio"] >= 0.95 for r in reports)
    assert all(r["best_fixed"] == "goal_call+late_handoff" and r["best_fixed_ratio"] - r["ratio"] < 0.01
               for r in reports)
    assert all(r["train_fit"]["accuracy"] >= 0.9 for r in reports)
    assert all(r["master_policy_ratio"] < 0.95 for r in reports)
    assert all(len(r["pairs"]) == 14 for r in reports)
    assert all(r["settings"]["evaluation"]["episodes"] == 8 and r["settings"]["evaluation"]["steps"] == 500
               for r in reports)
    rich = [row for entry in results["held_out"] for row in entry["variants"] if row["rich_pile"]]
    assert sum(row["chosen_score_mean"] > row["baseline_score_mean"] for row in rich) > len(rich) / 2

    # Where crossing does not pay the baseline stays ahead or level: with no rich pile above the choice in two seeds
    # (by less than 0.1); walled off, the choice ahead in two seeds, and in seed 0 the rehearsal picks the late call
    # where the eaters are its payoff table's best, the baseline ahead by less than 1.
    def cells(variant: str) -> list[dict]:
        return [row for entry in results["held_out"] for row in entry["variants"] if row["variant"] == variant]

    no_rich = [row["baseline_score_mean"] - row["chosen_score_mean"] for row in cells("no_rich")]
    assert sorted(margin > 0 for margin in no_rich) == [False, True, True] and max(no_rich) < 0.1
    walled = {entry["seed"]: row for entry in results["held_out"] for row in entry["variants"]
              if row["variant"] == "walled_east"}
    assert [s for s, row in sorted(walled.items()) if row["baseline_score_mean"] > row["chosen_score_mean"]] == [0]
    assert 0 < walled[0]["baseline_score_mean"] - walled[0]["chosen_score_mean"] < 1
    seed0 = reports[[run["seed"] for run in runs].index(0)]  # a report's own seed is its derived root seed
    outcome = next(o for o in seed0["outcomes"] if o["variant"] == "walled_east")
    assert outcome["best"] == "none+eater" and walled[0]["chosen"] == "goal_call+late_handoff"
    # On the baseline's episodes no candidate of seed 0 beats the baseline walled off, the best being the late
    # call; its eaters score below its baseline there; the runs' followers trained on food_d37, which has no walls.
    from ctma.experiments.moonshot_report import held_out_losses

    assert [(loss["seed"], loss["variant"], loss["candidates_above_baseline"], loss["best"])
            for loss in held_out_losses(results)] == [(0, "walled_east", 0, "goal_call+late_handoff")]
    assert walled[0]["scores"]["none+eater"] < walled[0]["baseline_score_mean"]
    assert "#" not in (ROOT / "ctma" / "sims" / "crossing" / "maps" / "food_d37.txt").read_text()
    import yaml

    for run in runs:
        copied = ROOT / "docs" / "results" / "moonshot" / f"s{run['seed']}" / "config.yaml"
        config = yaml.safe_load(copied.read_text())
        assert config["game"]["map"] == "food_d37"

    # Neither curve reaches both goals: the late call's apples rise with every later call while crossing falls
    # from the first call step to the last; every point of both curves eats less than the eaters alone and the
    # baseline; every split point is matched or beaten on both numbers by a late-call point.
    from ctma.experiments.moonshot_report import findings
    from ctma.experiments.tradeoff_curves import point_summary

    curves = results["tradeoff_curves"]
    late, split = curves["late_call"]["points"], curves["home_eaters"]["points"]

    def means(point: dict) -> tuple[float, float]:
        return point_summary(point, "crossed_mean")[0], point_summary(point, "apples_per_agent_mean")[0]

    assert [p["value"] for p in late] == sorted(p["value"] for p in late)
    late_apples = [means(p)[1] for p in late]
    assert late_apples == sorted(late_apples) and len(set(late_apples)) == len(late_apples)
    assert means(late[0])[0] > means(late[-1])[0]
    eaters = seed_summary(pair("none+eater"), "apples_per_agent_mean")[0]
    base_apples = seed_summary(teams["baseline"]["runs"], "apples_per_agent_mean")[0]
    assert max(means(p)[1] for p in late + split) < min(eaters, base_apples)
    for point in split:
        crossed, apples = means(point)
        assert any(means(q)[0] >= crossed and means(q)[1] >= apples for q in late), point["value"]
    assert findings(results)["curve_points_meeting_both_goals"] == []


def test_the_copied_moonshot_reports_show_images_that_are_committed_beside_them() -> None:
    """docs/results/moonshot/s<seed>/report.md (a run's report, copied by scripts/moonshot.py) links its learning
    curves and team GIF; both are copied with it."""
    import re

    reports = sorted((ROOT / "docs" / "results" / "moonshot").glob("s*/report.md"))
    assert len(reports) == 3
    for report in reports:
        linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report.read_text())
        assert sorted(linked) == ["curves.png", "team.gif"], report
        for name in linked:
            assert (report.parent / name).stat().st_size > 1000, report.parent / name
