"""Step 4 judged on variants nobody designed on (PROTOCOL.md): the master policy and the rehearsing strategist
against the best per-variant choice on five held-out families drawn from seeds used nowhere else.

    python examples/strategist_held_out/run.py --work runs/strategist_held_out \
        --out docs/results/strategist_held_out.json

Stages, each written to ``--work`` when done and reused by a rerun (the run resumes where it stopped): the
feedback leader's CEM, the training payoff table, then one file per held-out replicate. The results file is
written once every replicate is done (atomically, so a fault never leaves half a file).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import Field, model_validator

from ctma.config import ConfigError, StrictModel, build
from ctma.games.crossing.config import PAPER_CROSSED_REGION, CrossingConfig
from ctma.games.crossing.scripted import ZoneSeekingActor
from ctma.games.crossing.strategist.features import perceive
from ctma.games.crossing.strategist.payoffs import EvaluationSettings, PayoffTable, payoff_table
from ctma.games.crossing.strategist.rehearsal import RehearsalStrategist
from ctma.games.crossing.strategist.training import HeldOutDraw, draw_held_out, report_choices
from ctma.games.crossing.variants import NAMED_VARIANTS, make_variant, variant_family
from ctma.io.files import atomic_write_text
from ctma.roles import make_role
from ctma.roles.leaders import CEMConfig, train_feedback_leader
from ctma.roles.strategist.candidates import CandidateSetConfig, default_candidates, pair_name
from ctma.roles.strategist.master_policy import MasterPolicyConfig
from ctma.seeding import derive_seed

HERE = Path(__file__).resolve().parent
DESIGN = HERE / "design.yaml"


class TrainingFamily(StrictModel):
    """The training variants: the named ones (if ``named``) and ``drawn`` drawn from ``drawn_seed``."""

    named: bool = True
    drawn: int = 16
    drawn_seed: int = 1


class HeldOutReplicates(StrictModel):
    """``draw`` held-out variants per replicate, one replicate per seed."""

    draw: int
    seeds: list[int]


class MasterPolicyFit(StrictModel):
    """How the master policy is fitted to the training table (the defaults: design.yaml's fit)."""

    targets: Literal["rank", "score"] = Field(
        "rank",
        description="rank: each variant's rank scores in the objective's order; score: the cells' scores (the "
        "objective's first criterion, capped)",
    )
    config: MasterPolicyConfig = Field(default_factory=MasterPolicyConfig)

    @model_validator(mode="before")
    @classmethod
    def _one_targets(cls, data: Any) -> Any:
        """The config's ``targets`` is this section's (one place says it)."""
        if not isinstance(data, dict):
            return data
        targets = data.get("targets", "rank")
        config = dict(data.get("config") or {})
        if config.setdefault("targets", targets) != targets:
            raise ValueError(f"master_policy: targets {targets!r} and config.targets {config['targets']!r} differ")
        return {**data, "config": config}


class Design(StrictModel):
    """design.yaml (PROTOCOL.md)."""

    candidates: dict[str, dict[str, Any]]
    training: TrainingFamily
    evaluation: EvaluationSettings
    seed: int
    held_out: HeldOutReplicates
    goal: float
    master_policy: MasterPolicyFit = Field(default_factory=MasterPolicyFit)


def load_design(path: Path = DESIGN) -> Design:
    """The frozen design."""
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ConfigError("the design must be a mapping of the fields of design.yaml")
    return build(Design, data)


def _cached(path: Path, make: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``path``'s JSON if a stage wrote it, else ``make()`` written there (atomically) first."""
    if path.exists():
        return dict(json.loads(path.read_text()))
    data = make()
    atomic_write_text(path, json.dumps(data, indent=1))
    return data


def candidate_set(design: Design, work: Path) -> CandidateSetConfig:
    """The candidates, the feedback leader's parameters learned by CEM on food_d37 (cached in ``work``)."""

    def learn() -> dict[str, Any]:
        settings = CEMConfig(**design.candidates["feedback_cem"])
        cem = train_feedback_leader(
            CrossingConfig(episode_length=settings.steps or 600),
            lambda n, s: ZoneSeekingActor(seed=s),
            settings,
            goal=(54, 4),
            crossed_region=PAPER_CROSSED_REGION,
        )
        return {"feedback_params": cem.config.model_dump(mode="json")}

    return default_candidates(_cached(work / "feedback_leader.json", learn)["feedback_params"])


def training_variants(design: Design) -> list:  # noqa: ANN201 - Variants
    """The training family of the design."""
    family = design.training
    named = variant_family(list(NAMED_VARIANTS)) if family.named else []
    return named + variant_family(family.drawn, seed=family.drawn_seed)


def replicate(
    design: Design, candidates: CandidateSetConfig, train: PayoffTable, strategist: Any, seed: int
) -> dict[str, Any]:
    """One held-out replicate: ``draw`` variants from ``seed`` (the actual game's and the training maps skipped),
    every pair played on each; the master policy's and the rehearsal's choices against the best per variant."""
    excluded = [make_variant("food_d37").map_text, *(v.map_text for v in training_variants(design))]
    variants = draw_held_out(HeldOutDraw(draw=design.held_out.draw, seed=seed), excluded)
    test = payoff_table(variants, candidates, design.evaluation, derive_seed(seed, "test"))
    objective = design.evaluation.objective()
    names = [pair_name(pair) for pair in strategist.pairs()]
    rehearsing = RehearsalStrategist(
        {**strategist.config.model_dump(), "rehearsal": design.evaluation.model_dump(), "rehearsal_seed": seed}
    )
    master, rehearsed = [], []
    for variant in variants:
        problem = perceive(variant, rehearsing.config.window, rehearsing.config.near_spawn)
        master.append(names.index(pair_name(strategist.choose(problem))))
        rehearsed.append(names.index(pair_name(rehearsing.choose(problem))))
    reports = {
        chooser: report_choices(np.asarray(chosen), train, test, {}, seed, chooser=chooser, objective=objective)
        for chooser, chosen in (("master policy", master), ("rehearsal", rehearsed))
    }
    first = reports["master policy"]
    return {
        "seed": seed,
        "variants": list(test.variants),
        "oracle_score": first.oracle_score,
        "best_fixed": first.best_fixed,
        "best_fixed_ratio": first.best_fixed_ratio,
        "fixed_scores": first.fixed_scores,
        "choosers": {
            chooser: {
                "ratio": report.ratio,
                "score": report.strategist_score,
                "accuracy": report.test_accuracy,
                "outcomes": [o.model_dump() for o in report.outcomes],
            }
            for chooser, report in reports.items()
        },
    }


def command(design_path: Path) -> str:
    """The command line that runs ``design_path`` (``--design`` named unless it is design.yaml)."""
    base, path, root = "python examples/strategist_held_out/run.py", design_path.resolve(), HERE.parents[1]
    if path == DESIGN:
        return base
    return f"{base} --design {path.relative_to(root) if path.is_relative_to(root) else path.name}"


def run(design: Design, work: Path, command_line: str = command(DESIGN)) -> dict[str, Any]:
    """Every stage of the design (each reused from ``work`` where a run already wrote it); the results."""
    work.mkdir(parents=True, exist_ok=True)
    candidates = candidate_set(design, work)
    train_table = _cached(
        work / "train_table.json",
        lambda: payoff_table(
            training_variants(design), candidates, design.evaluation, derive_seed(design.seed, "train")
        ).model_dump(mode="json"),
    )
    train = PayoffTable.model_validate(train_table)
    strategist: Any = make_role(
        "strategist",
        "master-policy",
        candidates=candidates,
        window=design.evaluation.window,
        near_spawn=design.evaluation.near_spawn,
    )
    fitting = design.master_policy
    fit = strategist.fit(train, fitting.config, design.evaluation.objective())
    replicates = [
        _cached(
            work / f"replicate_{seed}.json", lambda seed=seed: replicate(design, candidates, train, strategist, seed)
        )
        for seed in design.held_out.seeds
    ]
    return {
        "command": command_line,
        "design": design.model_dump(mode="json"),
        "pairs": list(train.pairs),
        "training_variants": list(train.variants),
        "train_fit": fit,
        "replicates": replicates,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--design", type=Path, default=DESIGN, help="the design (default: design.yaml)")
    parser.add_argument("--work", type=Path, default=Path("runs/strategist_held_out"), help="stage files")
    parser.add_argument("--out", type=Path, default=Path("docs/results/strategist_held_out.json"))
    args = parser.parse_args(argv)
    try:
        design = load_design(args.design)
    except (ConfigError, OSError, yaml.YAMLError) as error:
        parser.error(f"{args.design}: {' '.join(str(error).split())}")
    results = run(design, args.work, command(args.design))
    atomic_write_text(args.out, json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
