"""The three evaluation configs declare their episodes and steps once (ctma.eval.budget), each with its own
default and bounds."""

from __future__ import annotations

import pytest

from ctma.config import ConfigError, build
from ctma.eval.budget import EpisodeBudget, budget_field
from ctma.eval.protocol import EvalProtocolConfig
from ctma.games.crossing.strategist.payoffs import EvaluationSettings
from ctma.pipeline.config import PipelineEvaluationConfig

CONFIGS = [
    # model, default episodes, default steps, (fewest, most) episodes allowed
    (EvalProtocolConfig, 30, None, (1, 100_000)),
    (PipelineEvaluationConfig, 30, 500, (2, 10_000)),
    (EvaluationSettings, 8, 600, (1, 10_000)),
]


@pytest.mark.parametrize(("model", "episodes", "steps", "bounds"), CONFIGS)
def test_each_evaluation_config_keeps_its_defaults_and_bounds(
    model: type, episodes: int, steps: int | None, bounds: tuple[int, int]
) -> None:
    config = model()
    assert (config.episodes, config.steps) == (episodes, steps)
    fewest, most = bounds
    assert build(model, {"episodes": fewest, "steps": 1}).episodes == fewest
    assert build(model, {"episodes": most}).episodes == most
    with pytest.raises(ConfigError, match=rf"episodes: Input should be greater than or equal to {fewest}$"):
        build(model, {"episodes": fewest - 1})
    with pytest.raises(ConfigError, match=rf"episodes: Input should be less than or equal to {most}$"):
        build(model, {"episodes": most + 1})
    with pytest.raises(ConfigError, match=r"steps: Input should be greater than or equal to 1$"):
        build(model, {"steps": 0})
    with pytest.raises(ConfigError, match=r"episodes: expected an integer, got the boolean true$"):
        build(model, {"episodes": True})


def test_the_budget_is_where_the_fields_are_declared() -> None:
    for model, *_ in CONFIGS:
        for name in ("episodes", "steps"):
            assert model.model_fields[name].annotation in (int, int | None)
            budget = {type(m): m for m in EpisodeBudget.model_fields[name].metadata}
            assert all(m in model.model_fields[name].metadata for m in budget.values())
    field = budget_field("episodes", 3, at_least=2)
    assert field.default == 3 and field.description == EpisodeBudget.model_fields["episodes"].description
