"""The paper's experiment grids over seeds, their results file and the tables beside the paper."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from ctma.cli import main
from ctma.config import ConfigError
from ctma.eval.protocol import CaseResult, EvalProtocolConfig, EvalReport
from ctma.games.crossing.paper.reproduce import groups, plan, run_group, scaled, seed_groups
from ctma.games.crossing.paper.results import CurveRow, GridInfo, ReproduceResults, RunRow, curve_rows, run_rows
from ctma.games.crossing.paper.tables import checkpoint_table, curve_table, paper_checkpoint_value
from ctma.io.runs import RunDir

TINY = ["steps=20", "evaluation.steps=40"]


def test_groups_share_a_process_per_shape() -> None:
    grid = groups()
    assert sorted(grid) == ["baseline_1200", "baseline_300", "baseline_600", "static", "traj_T7", "traj_T8"]
    assert [r.t0 for r in grid["baseline_300"].runs] == [1.0, 1.25, 1.5, 2.0, 4.0, 8.0]
    assert [r.t0 for r in grid["baseline_1200"].runs] == [1.5, 2.0, 4.0, 8.0]
    assert grid["baseline_1200"].steps == 1200
    static = grid["static"]
    assert [(r.label, r.zones.name, r.t0) for r in static.runs][:2] == [
        ("static_s1_t1.5", "s1", 1.5), ("static_s1_t2.0", "s1", 2.0)
    ]
    assert (grid["traj_T7"].steps, grid["traj_T8"].steps) == (600, 500)
    assert grid["traj_T8"].zones.mode == "train"
    with pytest.raises(ConfigError, match="unknown experiments"):
        groups(["baselines"])


def test_seed_groups_pair_every_preset_with_every_seed() -> None:
    grid = seed_groups(["traj_T8_t1.5", "baseline_t1.0_300", "traj_T8_t2.0"], [3, 4, 5])
    # T8 at both T0 is the paper's whole trajectory group: it keeps the group's short name.
    assert sorted(grid) == ["baseline_t1.0_300", "traj_T8"]
    traj = grid["traj_T8"]
    assert traj.run_labels() == [f"traj_T8_t{t}_s{s}" for t in ("1.5", "2.0") for s in (3, 4, 5)]
    assert traj.run_seeds() == [3, 4, 5, 3, 4, 5]
    assert [c.t0 for c in traj.run_learn_configs()] == [1.5] * 3 + [2.0] * 3
    assert traj.steps == 500 and traj.episodes == 3000
    assert list(seed_groups(["static_s1_t1.5", "static_s2_t1.5"], [0])) == ["static_s1_t1.5+static_s2_t1.5"]
    names, configs = plan(experiments=["baseline"], seeds=[0, 1])
    assert [c.name for c in configs] == ["baseline_300", "baseline_600", "baseline_1200"]
    assert len(names) == 16 and configs[0].num_runs == 12


def test_seed_groups_apply_overrides_and_reject_bad_input() -> None:
    (config,) = seed_groups(["baseline_t1.0_300"], [0], ["learn.stable_norm=false", "steps=20"]).values()
    assert config.learn.stable_norm is False and config.steps == 20
    with pytest.raises(ConfigError, match="unknown presets"):
        seed_groups(["baseline_t9_300"], [0])
    with pytest.raises(ConfigError, match="distinct"):
        seed_groups(["baseline_t1.0_300"], [1, 1])


def _metrics_by_label(run_dir: Path) -> dict[str, list[tuple[str, str, str]]]:
    rows: dict[str, list[tuple[str, str, str]]] = {}
    for row in RunDir.open(run_dir).read_metrics():
        rows.setdefault(row["label"], []).append((row["episode"], row["crossed"], row["grad_norm_max"]))
    return rows


def test_a_runs_numbers_do_not_depend_on_its_group(tmp_path: Path) -> None:
    """A (preset, seed) run trains the same whether it shares a process with other presets and seeds or not."""
    (big,) = [scaled(c, 3, 3) for c in seed_groups(["baseline_t1.0_300", "baseline_t2.0_300"], [0, 1], TINY).values()]
    (alone,) = [scaled(c, 3, 3) for c in seed_groups(["baseline_t2.0_300"], [1], TINY).values()]
    run_group(big, tmp_path / "big", eval_episodes=2)
    run_group(alone, tmp_path / "alone", eval_episodes=2)
    together = _metrics_by_label(tmp_path / "big" / big.name)["baseline_t2.0_300_s1"]
    assert together == _metrics_by_label(tmp_path / "alone" / alone.name)["baseline_t2.0_300_s1"]
    report = "eval/ep000003_baseline_t2.0_300_s1.json"
    a = EvalReport.load(tmp_path / "big" / big.name / report).cases[0]
    b = EvalReport.load(tmp_path / "alone" / alone.name / report).cases[0]
    assert (a.crossed, a.apples_per_agent) == (b.crossed, b.apples_per_agent)


def _cli(out: Path, *extra: str) -> int:
    args = ["reproduce", "--presets", "baseline_t1.0_300", "--seeds", "2", "--episodes", "4",
            "--checkpoint-every", "2", "--eval-episodes", "2", "--out", str(out), "--no-progress"]
    for item in TINY:
        args += ["--set", item]
    return main([*args, *extra])


def test_reproduce_cli_writes_results_tables_and_plots_and_resumes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "grid"
    assert _cli(out, "--report-only") == 0  # nothing trained yet: an empty report, no run directory
    assert ReproduceResults.load(out / "reproduce.json").runs == [] and not (out / "baseline_t1.0_300").exists()
    assert _cli(out, "--until", "2") == 0
    partial = ReproduceResults.load(out / "reproduce.json")
    assert partial.grid.episodes == {"baseline_t1.0_300": 2}
    assert {(r.seed, r.checkpoint) for r in partial.runs} == {(0, 2), (1, 2)}
    assert _cli(out) == 0  # continues the same grid to the end
    results = ReproduceResults.load(out / "reproduce.json")
    assert results.grid.seeds == [0, 1] and results.grid.episodes == {"baseline_t1.0_300": 4}
    assert [(r.seed, r.checkpoint) for r in results.runs] == [(0, 2), (0, 4), (1, 2), (1, 4)]
    # Every row is its evaluation report's numbers.
    group = out / "baseline_t1.0_300"
    for row in results.runs:
        report = EvalReport.load(group / "eval" / f"ep{row.checkpoint:06d}_baseline_t1.0_300_s{row.seed}.json")
        assert row.crossed_mean == report.cases[0].crossed_mean
        assert row.apples_per_agent_mean == report.cases[0].apples_per_agent_mean
    # Curves: one row per seed, the crossed EMA the trainer logged.
    logged = {(r["label"], int(r["episode"]) + 1): float(r["crossed_ema"]) for r in RunDir.open(group).read_metrics()}
    for curve in results.curves:
        for episode, value in zip(curve.episodes, curve.crossed_ema, strict=True):
            assert value == pytest.approx(logged[(f"baseline_t1.0_300_s{curve.seed}", episode)])
    assert (out / "curves_baseline_t1.0_300.png").read_bytes()[:4] == b"\x89PNG"
    assert "| 4 | 2 |" in (out / "reproduce.md").read_text()
    # Started again: nothing is retrained or re-evaluated.
    stamps = {p: p.stat().st_mtime_ns for p in group.rglob("*") if p.is_file() and p.suffix != ".csv"}
    assert _cli(out) == 0
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}
    capsys.readouterr()


def test_reproduce_cli_refuses_another_grid_in_the_same_out(tmp_path: Path, capsys) -> None:
    out = tmp_path / "grid"
    assert _cli(out, "--until", "2") == 0
    before = sorted(p for p in out.rglob("*"))
    capsys.readouterr()
    assert _cli(out, "--set", "learn.lr=0.01") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds a run of another configuration" in err[0] and "--out" in err[0]
    assert sorted(p for p in out.rglob("*")) == before


def test_reproduce_on_ray_gives_the_local_backends_numbers(tmp_path: Path, capsys) -> None:
    pytest.importorskip("ray", reason="the ray backend needs ctma[ray]")
    args = ["--presets", "baseline_t1.0_300", "baseline_t2.0_300", "--seeds", "2", "--until", "2"]
    assert _cli(tmp_path / "local", *args) == 0
    assert _cli(tmp_path / "ray", *args, "--backend", "ray", "--jobs", "2") == 0
    capsys.readouterr()
    local = ReproduceResults.load(tmp_path / "local" / "reproduce.json")
    on_ray = ReproduceResults.load(tmp_path / "ray" / "reproduce.json")
    assert len(local.runs) == 4 and local.runs == on_ray.runs and local.curves == on_ray.curves


def test_reproduce_cli_rejects_bad_options_before_writing(tmp_path: Path, capsys) -> None:
    out = tmp_path / "nothing"
    assert main(["reproduce", "--presets", "nope", "--out", str(out)]) == 2
    assert "unknown presets ['nope']" in capsys.readouterr().err
    assert main(["reproduce", "--presets", "baseline_t1.0_300", "--seeds", "0", "--out", str(out)]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().err
    assert main(["reproduce", "--presets", "baseline_t1.0_300", "--device", "tpu", "--out", str(out)]) == 2
    assert "tpu" in capsys.readouterr().err
    assert not out.exists()


def _grid(values: dict[int, list[float]], preset: str = "baseline_t1.0_300") -> ReproduceResults:
    runs = [
        RunRow(preset=preset, seed=seed, checkpoint=checkpoint, crossed_mean=v, apples_per_agent_mean=30.0 + v,
               cases={})
        for checkpoint, vs in values.items() for seed, v in enumerate(vs)
    ]
    curves = [CurveRow(preset=preset, seed=s, episodes=[200, 400], crossed_ema=[0.1 * (s + 1), 3.0 + s],
                       apples_ema=[1.0, 2.0]) for s in range(3)]
    grid = GridInfo(presets=[preset], seeds=[0, 1, 2], episodes={preset: 3000}, eval_episodes=30)
    return ReproduceResults(ctma_version="test", grid=grid, runs=runs, curves=curves)


def test_checkpoint_table_shows_seed_mean_ci_and_the_papers_value() -> None:
    lines = checkpoint_table(_grid({500: [4.0, 5.0, 6.0], 1000: [6.5, 7.0, 5.0]}), "baseline_t1.0_300")
    # mean 5, s = 1, t(0.975, 2) = 4.303 -> half-width 4.303 / sqrt(3) = 2.48; paper 6.27 crossed, 27.47 apples.
    assert lines[2] == "| 500 | 3 | 5.00 ± 2.48 | 6.27 | 0/3 | 35.00 ± 2.48 | 27.47 | 3/3 |"
    assert lines[3].startswith("| 1000 | 3 | 6.17 ± ") and "| 6 | 2/3 |" in lines[3]
    assert lines[-1] == "Paper column: Table 5."


def test_curve_table_places_the_printed_curve_among_the_seeds() -> None:
    lines = curve_table(_grid({500: [1.0, 2.0, 3.0]}), "baseline_t1.0_300")
    # Seeds' crossed EMA at 400: 3, 4, 5; the original printed 2.80 there.
    assert lines[3] == "| 400 | 3 | 4.00 ± 2.48 | 3.00–5.00 | 2.8 | 3/3 |"


def test_paper_values_name_their_source_or_say_why_there_is_none() -> None:
    assert paper_checkpoint_value("traj_T8_t1.5", 3000, "crossed") == (8.9, "Table 7 (mean of the T7 and T8 teams)")
    assert paper_checkpoint_value("static_s2_t2.0", 500, "apples")[0] == 17.8
    value, why = paper_checkpoint_value("static_s1_t2.0", 500, "crossed")
    assert value is None and "printed no value" in why
    assert paper_checkpoint_value("baseline_t1.0_300", 700, "crossed")[0] is None


def test_run_rows_average_the_trajectories() -> None:
    cases = [CaseResult.from_episodes(f"T{k}", 600, [k, k], [2.0 * k, 2.0 * k]) for k in range(1, 9)]
    report = EvalReport(kind="followers", label="x", protocol=EvalProtocolConfig(kind="followers"), cases=cases)
    (row,) = run_rows("traj_T8_t1.5_s7", {500: report})
    assert (row.preset, row.seed, row.checkpoint) == ("traj_T8_t1.5", 7, 500)
    assert row.crossed_mean == 4.5 and row.apples_per_agent_mean == 9.0 and row.cases["T3"].crossed_mean == 3


def test_curve_rows_sample_the_ema_after_every_interval() -> None:
    metrics = [{"label": "p_s0", "episode": str(e), "crossed_ema": str(e / 10), "apples_per_agent": "10"}
               for e in range(6)]
    (curve,) = curve_rows(metrics, every=3)
    assert curve.episodes == [3, 6] and curve.crossed_ema == [0.2, 0.5]
    assert curve.apples_ema == [10.0, 10.0] and not math.isnan(curve.apples_ema[0])


def test_results_file_round_trips(tmp_path: Path) -> None:
    grid = _grid({500: [1.0, 2.0, 3.0]})
    grid.save(tmp_path / "r.json")
    assert ReproduceResults.load(tmp_path / "r.json") == grid
    assert json.loads((tmp_path / "r.json").read_text())["runs"][0]["crossed_mean"] == 1.0


def test_the_old_experiments_paths_are_the_papers_modules() -> None:
    """Code written against ``ctma.experiments.*`` keeps working: each old path is its new home's module object."""
    import importlib

    moved = {"paper": "presets", "paper_numbers": "numbers", "reproduce": "reproduce", "results": "results",
             "tables": "tables", "placement": "placement"}
    for old, new in moved.items():
        home = importlib.import_module(f"ctma.games.crossing.paper.{new}")
        assert importlib.import_module(f"ctma.experiments.{old}") is home
    from ctma.experiments.paper import PRESETS, preset
    from ctma.experiments.results import ReproduceResults

    assert len(PRESETS) == 26 and preset("baseline_t1.0_300").steps == 300
    assert ReproduceResults.__module__ == "ctma.games.crossing.paper.results"
