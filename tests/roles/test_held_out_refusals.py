"""A master-policy (or rehearsal) strategist's held-out family is held out: by default a fresh draw that skips
the actual game's map and the training variants' maps; a named or counted family holding either is refused in
one line before anything runs (``ctma.games.crossing.strategist.training.check_held_out``, issue 28, point 5)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ctma.cli import main
from ctma.commands.demo import demo_config_path
from ctma.config import ConfigError, load_config
from ctma.games.crossing.config import CrossingConfig
from ctma.games.crossing.strategist import (
    HELD_OUT_SEED,
    HELD_OUT_VARIANTS,
    HeldOutDraw,
    MasterPolicyStrategist,
    MasterPolicyTrainConfig,
)
from ctma.games.crossing.strategist.training import check_held_out, held_out_variants
from ctma.games.crossing.variants import make_variant, variant_family
from ctma.pipeline import PipelineConfig
from ctma.pipeline.plan import make_plan
from ctma.roles.trainable import StrategistLesson, train_settings

ALLOWED = "name other variants, or draw fresh ones with {draw: N, seed: S}"
"""What every refusal of a named or counted family says is allowed."""


def lesson(game: CrossingConfig, root_seed: int = 0) -> StrategistLesson:
    """A planned strategist lesson on ``game`` (no candidates: the held-out check reads none)."""
    return StrategistLesson(leaders=[], followers=[], seed=1, root_seed=root_seed, game=game)


def refusal(game: CrossingConfig, root_seed: int = 0, **train: object) -> str:
    """The one line ``check_held_out`` refuses ``train`` with on ``game``."""
    settings = train_settings(MasterPolicyStrategist, train, "strategist.train")
    assert isinstance(settings, MasterPolicyTrainConfig)
    with pytest.raises(ConfigError) as error:
        check_held_out(lesson(game, root_seed), settings)
    message = str(error.value)
    assert "\n" not in message
    return message


def test_the_default_family_is_a_fresh_draw_without_the_evaluation_map_or_a_training_map() -> None:
    settings = train_settings(MasterPolicyStrategist, {"variants": 8}, "strategist.train")
    assert isinstance(settings, MasterPolicyTrainConfig)
    assert settings.held_out == HeldOutDraw(draw=5, seed=HELD_OUT_SEED)
    paper = CrossingConfig(map="food_d37")
    held = held_out_variants(lesson(paper), settings)
    training = {v.map_text for v in variant_family(8, seed=0)}
    assert len(held) == 5 and len({v.map_text for v in held}) == 5
    assert all(v.map_text != paper.grid.to_text() and v.map_text not in training for v in held)
    assert [v.map_text for v in held] == [v.map_text for v in variant_family(5, seed=HELD_OUT_SEED)]
    # Where the default draw's first map is a training variant's, or the actual game's, the next draw replaces it.
    first, *rest = variant_family(6, seed=HELD_OUT_SEED)
    trained_on_it = MasterPolicyTrainConfig(variants=[first.spec, "south_east"])
    assert [v.map_text for v in held_out_variants(lesson(paper), trained_on_it)] == [v.map_text for v in rest]
    played_on_it = CrossingConfig(map=first.map_text)
    assert [v.map_text for v in held_out_variants(lesson(played_on_it), settings)] == [v.map_text for v in rest]


def test_a_named_family_holding_the_evaluation_map_is_refused_in_one_line() -> None:
    paper = CrossingConfig(map="food_d37")
    message = refusal(paper, variants=8, held_out=["no_rich", "food_d37"])
    assert message.startswith("held_out: food_d37 is the actual game's map; a named held-out family may hold ")
    assert "no_rich" not in message and ALLOWED in message
    # The former default list held the paper's map: refused there, naming food_d37 alone.
    former = refusal(paper, variants=8, held_out=["food_d37", *HELD_OUT_VARIANTS])
    assert former.startswith("held_out: food_d37 is the actual game's map;")
    # The shipped list without it is held out on the paper's map; on one of its own maps it is refused.
    settings = MasterPolicyTrainConfig(variants=8, held_out=list(HELD_OUT_VARIANTS))
    assert [v.name for v in held_out_variants(lesson(paper), settings)] == list(HELD_OUT_VARIANTS)
    on_south_east = refusal(CrossingConfig(map=make_variant("south_east").map_text), held_out=list(HELD_OUT_VARIANTS))
    assert on_south_east.startswith("held_out: south_east is the actual game's map;")


def test_a_named_or_counted_family_overlapping_the_training_variants_is_refused() -> None:
    walled = CrossingConfig(map=(Path(__file__).parents[2] / "examples" / "maps" / "walled_crossing.txt").read_text())
    # examples/walled_crossing.yaml's former sections: barrier_east trained on and held out.
    message = refusal(
        walled, variants=["barrier_east", "walled_east", "food_d37", "south_east"], held_out=["barrier_east", "no_rich"]
    )
    assert message.startswith("held_out: barrier_east is a training variant; a named held-out family may hold ")
    assert "no_rich" not in message and ALLOWED in message
    # On the paper's map with food_d37 trained on too, both reasons are given; each offender is named.
    both = refusal(
        CrossingConfig(map="food_d37"), variants=["food_d37", "south_east"], held_out=["food_d37", "south_east"]
    )
    assert both.startswith("held_out: food_d37 is the actual game's map and a training variant; south_east is a ")
    # A count is drawn from the pipeline's held-out seed; one of its draws trained on under its spec is refused.
    first = held_out_variants(lesson(CrossingConfig(map="food_d37")), MasterPolicyTrainConfig(held_out=2))[0]
    counted = refusal(CrossingConfig(map="food_d37"), variants=[first.spec.model_dump(), "south_east"], held_out=2)
    assert counted.startswith(f"held_out: {first.name} is a training variant; a held-out family drawn by count ")


def test_the_default_draw_from_the_training_variants_seed_is_refused_naming_it_as_the_default() -> None:
    # tests/roles/test_objective.py refuses a stated draw; the default's line says the seed is the default's.
    message = refusal(CrossingConfig(map="food_d37"), root_seed=HELD_OUT_SEED, variants=8)
    assert message == (
        f"held_out.seed {HELD_OUT_SEED} (the default held-out draw's) is the seed the training variants are drawn "
        "from; draw the held-out ones from a seed used nowhere else (held_out: {draw: N, seed: S})"
    )
    # Named training variants are drawn from no seed: the default draw stands.
    named = MasterPolicyTrainConfig(variants=["south_east"])
    assert len(held_out_variants(lesson(CrossingConfig(map="food_d37"), HELD_OUT_SEED), named)) == 5


@pytest.mark.parametrize("strategist", ["master-policy", "rehearsal"])
def test_the_pipelines_plan_refuses_it_for_either_strategist(strategist: str) -> None:
    config = load_config(
        PipelineConfig, demo_config_path(), [f"strategist.id={strategist}", "strategist.train.held_out=[food_d37]"]
    )
    with pytest.raises(ConfigError, match=r"^strategist\.train: held_out: food_d37 is the actual game's map; "):
        make_plan(config)


@pytest.mark.parametrize(
    ("overrides", "named"),
    [
        (["strategist.train.held_out=[no_rich, food_d37]"], "food_d37 is the actual game's map"),
        (
            ["strategist.train.variants=[south_east, walled_east]", "strategist.train.held_out=[walled_east]"],
            "walled_east is a training variant",
        ),
    ],
)
def test_ctma_run_refuses_it_in_one_line_and_writes_nothing(
    overrides: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    args = ["run", str(demo_config_path()), "--out", str(out), "--no-progress"]
    assert main([*args, *(arg for item in overrides for arg in ("--set", item))]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert lines[0].startswith(f"ctma run: error: strategist.train: held_out: {named}; ") and ALLOWED in lines[0]
    assert not out.exists()


def test_the_run_report_names_the_default_held_out_draw_of_a_config_that_names_none() -> None:
    from ctma.config import load_config
    from ctma.games.crossing.strategist import DEFAULT_HELD_OUT
    from ctma.pipeline.config import PipelineConfig
    from ctma.report import held_out_words

    root = Path(__file__).resolve().parents[2]
    learned = load_config(PipelineConfig, root / "examples" / "moonshot" / "moonshot.yaml", [])
    assert "held_out" not in learned.strategist.train
    assert held_out_words(learned) == (
        f"{DEFAULT_HELD_OUT.draw} held-out variants drawn from the variant generator with seed {DEFAULT_HELD_OUT.seed} "
        "(none of them the actual game's map or a training variant's)"
    )
    named = load_config(PipelineConfig, root / "examples" / "moonshot" / "moonshot_handset.yaml", [])
    assert held_out_words(named) == "the held-out variants south_east, north_east, no_rich, walled_east"
