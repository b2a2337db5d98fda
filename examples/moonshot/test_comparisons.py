"""examples/moonshot/comparisons.py: the env-steps a pipeline spends on its team, and the matched and paired tables
rendered from a results dict alone."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from comparisons import (
    NOT_YET_MEASURED,
    matched_table,
    meets_goal_against_baseline,
    paired_table,
    pipeline_env_steps,
    shipped_table,
    team_env_steps,
)

from ctma.config import ConfigError

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def test_the_moonshot_config_spends_its_training_trials_leader_scores_and_rehearsal() -> None:
    config = yaml.safe_load((HERE / "moonshot_handset.yaml").read_text())
    parts = pipeline_env_steps(config)
    # harvester 1000 x 500 + eater 3000 x 300; the two keepers' calls share one set of member trials (10 members x
    # 8 episodes, following and harvesting, 500-step harvest sim) and the eater clones have theirs (10 x 8 x 300);
    # 8 leaders x 4 episodes x 500 steps; 17 pairs x 8 episodes x 500 steps rehearsed; 16 variants' tables.
    assert parts == {"followers": 500_000 + 900_000, "member trials": 2 * 10 * 8 * 500 + 10 * 8 * 300,
                     "leaders": 8 * 4 * 500, "rehearsal": 17 * 8 * 500, "master policy": 16 * 17 * 8 * 500}
    assert team_env_steps(parts) == 1_588_000  # a rehearsal's choice does not use the master policy's tables
    no_rehearsal = {**config, "strategist": {**config["strategist"], "id": "master-policy"}}
    assert team_env_steps(pipeline_env_steps(no_rehearsal)) == 1_400_000 + 104_000 + 16_000 + 1_088_000


def test_what_cannot_be_counted_is_refused_by_name() -> None:
    from ctma.commands.demo import demo_config_path

    demo = yaml.safe_load(demo_config_path().read_text())
    with pytest.raises(ConfigError, match=r"leaders \['learned'\] learn in the leader sim"):
        pipeline_env_steps(demo)
    config = yaml.safe_load((HERE / "moonshot_handset.yaml").read_text())
    del config["strategist"]["train"]["pairs"]
    with pytest.raises(ConfigError, match="name the pairs"):
        pipeline_env_steps(config)


def _results() -> dict:
    def rows(team: str, values: list[tuple[float, float]], steps: int) -> list[dict]:
        return [{"team": team, "seed": s, "crossed_mean": c, "apples_per_agent_mean": a, "env_steps": steps}
                for s, (c, a) in enumerate(values)]

    return {"per_seed": [*rows("moonshot", [(9.6, 37.0), (9.9, 37.4), (9.8, 36.8)], 1_588_000),
                         *rows("baseline", [(4.2, 38.9), (2.5, 33.6), (3.6, 35.6)], 900_000),
                         *rows("trajectory_followers", [(8.5, 13.8), (8.6, 11.9), (8.5, 13.6)], 1_500_000)]}


def _cloned() -> dict:
    def runs(crossed: float, apples: float) -> list[dict]:
        return [{"seed": seed, "crossed": [crossed] * 3, "apples_per_agent": [apples - 1, apples, apples + 1]}
                for seed in (0, 777)]

    return {"evaluation": {"map": "food_d37", "rules": "paper", "episodes": 3, "steps": 500, "seeds": [0, 777]},
            "cloned_baseline": {"member_scores": [1.0, 5.0] + [0.0] * 8, "best_member": 1, "trials": 8,
                                "trial_steps": 300},
            "teams": {"moonshot": {"runs": runs(9.6, 37.0)}, "baseline": {"runs": runs(4.2, 39.0)},
                      "cloned_baseline": {"runs": runs(10.0, 33.0)}}}


def test_the_matched_table_gives_every_baseline_a_row_and_says_what_is_not_measured() -> None:
    table = matched_table(_results(), _cloned())
    assert "| **moonshot**: each run's strategist's team | 1,588,000 | 3 | 9.77 [9.60, 9.90] | 9.77 |" in table
    assert "| 924,000 | 0 | only seed 0's networks are shipped" in table  # 900,000 + 10 members x 8 x 300
    assert f"| compute-matched baseline: the baseline trained for the team's env-steps | 1,588,000 | 0 | " \
           f"{NOT_YET_MEASURED} |" in table


def test_the_paired_table_words_each_claim_from_its_interval() -> None:
    table = paired_table(_results())
    (baseline,) = [line for line in table.splitlines() if line.startswith("| temperature baseline")]
    # Apples -1.9, +3.8, +1.2: not resolved; crossing +5.4, +7.4, +6.2: more.
    assert baseline.endswith("| crosses more; apples: difference not resolved |")
    (followers,) = [line for line in table.splitlines() if line.startswith("| the paper's T8")]
    assert followers.endswith("| crosses more; apples: more |")
    assert f"| {NOT_YET_MEASURED} |" in table


def test_the_shipped_pair_is_compared_episode_by_episode() -> None:
    table = shipped_table(_results(), _cloned())
    assert "| `pretrained:moonshot` | 1,588,000 | 6 | 9.60 [9.60, 9.60] |" in table
    (cloned,) = [line for line in table.splitlines() if line.startswith("| cloned baseline") and "claim" not in line
                 and "+4.00" in line]
    assert cloned.endswith("| crosses fewer; apples: more |")
    assert "The cloned baseline's member: 1, whose clones ate most (5.00 apples per agent)" in table


def test_the_goal_needs_the_crossing_and_the_paired_apples() -> None:
    baseline = [{"seed": s, "apples_per_agent_mean": a} for s, a in enumerate((38.9, 33.6, 35.6))]

    def rows(crossed: float, apples: tuple[float, ...]) -> list[dict]:
        return [{"seed": s, "crossed_mean": crossed, "apples_per_agent_mean": a} for s, a in enumerate(apples)]

    assert meets_goal_against_baseline(rows(9.6, (39.5, 34.0, 36.0)), baseline)
    assert not meets_goal_against_baseline(rows(9.4, (39.5, 34.0, 36.0)), baseline)  # too few crossed
    assert not meets_goal_against_baseline(rows(9.6, (38.0, 40.0, 40.0)), baseline)  # seed 0 eats less
    assert not meets_goal_against_baseline(rows(9.6, (39.5, 34.0, 36.0)), [])  # nothing to pair with
