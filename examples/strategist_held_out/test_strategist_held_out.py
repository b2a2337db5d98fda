"""The strategist's held-out test (PROTOCOL.md): its design is frozen as the protocol says, the driver runs every
stage at a tiny budget and resumes from its stage files to the same results, and the generated words follow
the figures."""

from __future__ import annotations

import copy
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _module(name: str) -> ModuleType:
    """``examples/strategist_held_out/<name>.py``, under a name of its own (other examples have a results.py)."""
    spec = importlib.util.spec_from_file_location(f"strategist_held_out_{name}", HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # pydantic resolves the module's annotations through it
    spec.loader.exec_module(module)
    return module


run = _module("run")
results = _module("results")
study = _module("design_study")


OWN_REPORT = re.compile(
    r"<!-- begin generated: (strategist-held-out(?:-v2)?) -->\n.*?<!-- end generated: \1 -->", re.DOTALL
)


def _without_own_report(text: str) -> str:
    """The text less this test's own generated reports (docs/results.md prints the seeds they drew from)."""
    return OWN_REPORT.sub("", text)


DESIGNS = [run.DESIGN, HERE / "design_v2.yaml"]


@pytest.mark.parametrize("design_path", DESIGNS, ids=lambda p: p.name)
def test_the_held_out_seeds_are_used_nowhere_else_and_skip_no_training_seed(design_path: Path) -> None:
    design = run.load_design(design_path)
    from ctma.games.crossing.strategist.training import HELD_OUT_SEED

    seeds = design.held_out.seeds
    assert len(set(seeds)) == len(seeds) >= 5
    assert not {design.training.drawn_seed, HELD_OUT_SEED, design.seed} & set(seeds)
    others = [run.load_design(p) for p in DESIGNS if p != design_path]
    assert not any(set(other.held_out.seeds) & set(seeds) for other in others)  # a revision draws new families
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    elsewhere = []
    for path in tracked.splitlines():
        if path.startswith("examples/strategist_held_out/") or path.startswith("docs/results/strategist_held_out"):
            continue
        if not path.endswith((".py", ".yaml", ".yml", ".md", ".json", ".toml")):
            continue
        text = _without_own_report((ROOT / path).read_text(errors="replace"))
        elsewhere += [f"{path}: {s}" for s in seeds if re.search(rf"(?<![\d.]){s}(?![\d.])", text)]
    assert not elsewhere, elsewhere


def _tiny_design(tmp_path: Path, source: Path = run.DESIGN) -> Path:
    data = yaml.safe_load(source.read_text())
    data["candidates"]["feedback_cem"] = {
        "generations": 1,
        "population": 2,
        "episodes_per_candidate": 1,
        "final_episodes": 1,
        "seed": 0,
        "steps": 40,
    }
    data["training"] = {"named": False, "drawn": 3, "drawn_seed": 1}
    data["evaluation"].update(episodes=1, steps=40)
    data["held_out"] = {"draw": 2, "seeds": [6101, 6102]}
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("source", DESIGNS, ids=lambda p: p.name)
def test_the_driver_runs_every_stage_and_resumes_to_the_same_results(tmp_path: Path, source: Path) -> None:
    design, work, out = _tiny_design(tmp_path, source), tmp_path / "work", tmp_path / "out.json"
    assert run.main(["--design", str(design), "--work", str(work), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["design"]["master_policy"] == run.load_design(source).master_policy.model_dump(mode="json")
    assert sorted(p.name for p in work.iterdir()) == [
        "feedback_leader.json",
        "replicate_6101.json",
        "replicate_6102.json",
        "train_table.json",
    ]
    assert len(data["training_variants"]) == 3 and len(data["pairs"]) == 6
    for replicate in data["replicates"]:
        assert len(replicate["variants"]) == 2
        assert not set(replicate["variants"]) & set(data["training_variants"])
        for chooser in ("rehearsal", "master policy"):
            figures = replicate["choosers"][chooser]
            for outcome in figures["outcomes"]:
                assert outcome["chosen_score"] <= outcome["best_score"]  # the best is the best
            assert 0.0 <= figures["ratio"] <= 1.0 or replicate["oracle_score"] == 0.0
    # A rerun reuses every stage file (none is rewritten) and writes the same results.
    stamps = {p.name: p.stat().st_mtime_ns for p in work.iterdir()}
    again = tmp_path / "again.json"
    assert run.main(["--design", str(design), "--work", str(work), "--out", str(again)]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in work.iterdir()} == stamps
    assert json.loads(again.read_text()) == data


def test_a_bad_design_is_refused_in_one_line_before_anything_is_written(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    data = yaml.safe_load(run.DESIGN.read_text())
    data["held_out"]["draws"] = 3
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(SystemExit) as exit_info:
        run.main(["--design", str(bad), "--work", str(tmp_path / "work"), "--out", str(tmp_path / "out.json")])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "bad.yaml" in error and "draws" in error
    assert not (tmp_path / "work").exists() and not (tmp_path / "out.json").exists()


def _crafted(shares: dict[str, list[float]]) -> dict:
    """Results of len(shares[...]) replicates of one variant each, best score 1, chosen score = the share."""
    replicates = []
    for i in range(len(shares["rehearsal"])):
        choosers = {
            c: {
                "ratio": s[i],
                "score": s[i],
                "accuracy": 1.0,
                "outcomes": [{"variant": f"v{i}", "chosen": "a", "chosen_score": s[i], "best": "a", "best_score": 1.0}],
            }
            for c, s in shares.items()
        }
        replicates.append(
            {
                "seed": 9000 + i,
                "variants": [f"v{i}"],
                "oracle_score": 1.0,
                "best_fixed": "a",
                "best_fixed_ratio": 0.9,
                "fixed_scores": {"a": 0.9},
                "choosers": choosers,
            }
        )
    design = run.load_design().model_dump(mode="json")
    design["held_out"]["draw"] = 1
    return {
        "command": "python examples/strategist_held_out/run.py",
        "design": design,
        "pairs": ["a", "b"],
        "training_variants": ["t"],
        "replicates": replicates,
    }


def test_the_verdicts_follow_the_pooled_share_and_the_interval() -> None:
    data = _crafted({"rehearsal": [0.97, 0.98, 0.99, 0.96, 1.0], "master policy": [0.99, 0.70, 1.0, 0.95, 0.96]})
    figures = results.summary(data)
    assert figures["rehearsal"]["pooled"] == pytest.approx(0.98) and figures["rehearsal"]["confident"]
    assert figures["master policy"]["pooled"] == pytest.approx(0.92) and not figures["master policy"]["met"]
    text = results.table(data)
    assert "| rehearsal | 98.0% [" in text and "| 98.0% | met, the interval above it |" in text
    assert "| 92.0% | not met |" in text
    words = results.findings(data)
    assert "The rehearsal meets the 95% goal with its interval above it (98.0% pooled)." in words
    assert "The master policy falls short of the 95% goal (92.0% pooled)." in words
    # A pooled share at the goal whose interval reaches below it is met, not met with confidence.
    borderline = copy.deepcopy(data)
    for r, s in zip(borderline["replicates"], [0.90, 1.0, 0.95, 0.99, 0.91], strict=True):
        r["choosers"]["master policy"]["ratio"] = s
        r["choosers"]["master policy"]["outcomes"][0]["chosen_score"] = s
    assert "meets the 95% goal in the pooled share, its interval reaching below it" in results.findings(borderline)


def _study_table(rule_follows_features: bool) -> Any:
    """A payoff table of 13 named and 60 drawn variants whose best pair is pair 0 where feature 0 > 0, else pair 1;
    with ``rule_follows_features`` false, feature 0 is noise unrelated to which pair is best."""
    from ctma.games.crossing.strategist.payoffs import PayoffTable
    from ctma.games.crossing.variants import NAMED_VARIANTS
    from ctma.roles.strategist.perception import FEATURE_NAMES

    rng = np.random.default_rng(0)
    names = list(NAMED_VARIANTS) + [f"drawn-{i}" for i in range(60)]
    features = rng.normal(size=(len(names), len(FEATURE_NAMES)))
    features[:, 0] += np.sign(features[:, 0])  # a margin around the rule's boundary
    first_best = features[:, 0] > 0 if rule_follows_features else rng.random(len(names)) < 0.5
    crossed = np.where(first_best[:, None], [8.0, 2.0], [2.0, 8.0])
    return PayoffTable(
        variants=names,
        pairs=["a", "b"],
        scores=crossed.tolist(),
        crossed=crossed.tolist(),
        apples_per_agent=np.zeros_like(crossed).tolist(),
        features=features.tolist(),
    )


@pytest.mark.parametrize("targets", ["rank", "score"])
def test_the_design_studys_cross_validation_scores_what_the_features_can_tell(targets: str) -> None:
    design = run.load_design()
    config = study.MasterPolicyConfig()
    telling = study.cross_validated_share(_study_table(True), design, targets, config, 50, folds=5, seed=0)
    noise = study.cross_validated_share(_study_table(False), design, targets, config, 50, folds=5, seed=0)
    assert telling > 0.95  # a linear rule of the features: learned from the other folds
    assert noise < 0.8  # best pairs the features cannot tell: about half the choices right, 0.5 * 1 + 0.5 * 0.25
