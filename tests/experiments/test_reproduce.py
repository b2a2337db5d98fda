"""The paper's experiment grids and the reproduction report."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma.config import ConfigError
from ctma.eval.protocol import CaseResult, EvalProtocolConfig, EvalReport
from ctma.experiments import paper_numbers
from ctma.experiments.reproduce import groups, report_markdown, reproduce, scaled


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


def test_scaled_budget_keeps_annealing_over_the_episodes_trained() -> None:
    config = scaled(groups(["trajectory"])["traj_T8"], episodes=40, checkpoint_every=20, seed=5)
    assert (config.episodes, config.learn.episodes, config.checkpoint_every, config.seed) == (40, 40, 20, 5)


def _report(label: str, cases: dict[str, tuple[list[int], list[float]]], kind: str) -> EvalReport:
    results = [CaseResult.from_episodes(name, 500, crossed, apples) for name, (crossed, apples) in cases.items()]
    return EvalReport(kind=kind, label=label, protocol=EvalProtocolConfig(kind=kind), cases=results)


def test_report_puts_ours_beside_the_papers(tmp_path: Path) -> None:
    base = _report("b", {"baseline": ([6, 4], [30.0, 20.0])}, "baseline")
    trajectories = {f"T{k}": ([8, 10], [20.0, 22.0]) for k in range(1, 9)}
    paths = {"baseline_t1.0_300": {500: tmp_path / "b.json"}}
    base.save(paths["baseline_t1.0_300"][500])
    for label in ("traj_T7_t2.0", "traj_T8_t2.0"):
        paths[label] = {500: tmp_path / f"{label}.json"}
        _report(label, trajectories, "followers").save(paths[label][500])
    text = report_markdown({k: {e: str(p) for e, p in v.items()} for k, v in paths.items()})
    # Baseline cell: ours 5.00 crossed (paper 6.27), 25.00 apples (paper 27.47).
    assert "| baseline_t1.0_300 | 5.00 (6.27) / 25.00 (27.47) |" in text
    # Trajectory aggregate over T7 and T8 x 8 trajectories: 9.0 crossed, 21.0 apples; paper 8.0 / 23.1.
    assert "| 2 | crossed | 9.00 (8) |" in text
    assert "| 2 | apples/agent | 21.00 (23.1) |" in text
    assert paper_numbers.TABLE7_TRAJECTORY[2.0][0][0] == 8.0


@pytest.mark.slow
def test_tiny_reproduction_end_to_end(tmp_path: Path) -> None:
    report = reproduce(tmp_path, ["trajectory"], episodes=2, checkpoint_every=2, eval_episodes=2, progress=False)
    text = report.read_text()
    assert "Trajectory followers" in text and "| 1.5 | crossed |" in text
