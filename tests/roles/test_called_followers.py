"""Followers called by their leader, with no step of the call set in them (issue 28, point 2): the Crossing's
``sees-zone`` rule, a handoff team that follows only while a rule holds (``follow_when``), and the composed team of
trained candidates a ``segment-policy`` leader learns to lead (``train.team``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml

from ctma.config import ConfigError
from ctma.games.crossing import CrossingConfig
from ctma.games.crossing.engine import CrossingVecEnv
from ctma.roles import ComposedActor
from ctma.roles.composed import make_rule
from ctma.roles.handoff import HandoffFollowerConfig, handoff_composition
from ctma.roles.leaders.segment_policy import LessonTeam, SegmentPolicyTrainConfig, lesson_team

ZONE = (5, 5)
TINY = {
    "seed": 4,
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "evaluation": {"kind": "baseline", "steps": 30},
}
"""A tiny training config (2 episodes of 20 steps)."""


class Events:
    """What the agents perceived of a step: the protocol's ``ate`` and the Crossing's ``in_target_zone``."""

    def __init__(self, ate: list[list[bool]], in_zone: list[list[bool]]) -> None:
        self.ate = np.asarray(ate)
        self.in_target_zone = np.asarray(in_zone)


def observations(corner: tuple[int, int], packed: bool = True) -> np.ndarray:
    """The paper's game at its start (ten agents at x = 0..9, y = 0, facing up: each sees x - 5 .. x + 4 and 20 rows
    ahead) with the target zone at ``corner``."""
    env = CrossingVecEnv(1, CrossingConfig())
    env.set_target_zone((corner, ZONE))
    return env.reset(packed=packed)


def test_sees_zone_holds_for_the_agents_whose_view_holds_a_zone_cell() -> None:
    rule = make_rule("sees-zone")
    rule.reset(1, 10)
    # The zone on the spawn: everyone sees it; on the rich pile in the far east: nobody does.
    assert rule.holds(0, observations((0, 0))).all()
    assert not rule.holds(0, observations((54, 4))).any()
    # At x = 12..16 it lies in the views of the agents at x = 8 and 9 only (each sees up to x + 4 laterally).
    assert rule.holds(0, observations((12, 0))).tolist() == [[False] * 8 + [True, True]]
    # The unpacked layers give the same answer.
    assert rule.holds(0, observations((12, 0), packed=False)).tolist() == rule.holds(0, observations((12, 0))).tolist()
    with pytest.raises(ValueError, match=r"sees-zone: observations must be \(E, N, W, D\) packed"):
        rule.holds(0, np.zeros((2, 3), np.uint8))


def test_a_handoff_that_follows_while_it_sees_the_zone_switches_by_what_each_agent_perceives() -> None:
    config = handoff_composition(
        HandoffFollowerConfig(first={"run_dir": "first"}, then={"run_dir": "then"}, follow_when="sees-zone")
    )
    assert config.table[0].switch[1].when.model_dump() == {
        "id": "not",
        "params": {"rule": {"id": "sees-zone", "params": {}}},
    }
    from ctma.roles.composed import TableRow
    from ctma.roles.handoff import handoff_table

    assert [TableRow.model_validate(row) for row in handoff_table(follow_when="sees-zone")] == config.table
    from ctma.teams import load_team

    moonshot, baseline = load_team("pretrained:moonshot"), load_team("pretrained:baseline")
    actor = ComposedActor(config, {"first": moonshot.policy, "then": baseline.policy})
    first, then = config.table[0].use, "then"
    names = actor.names
    # Zone at x = 12: agents 8 and 9 see it and follow with `first`; the others eat with `then`.
    chosen = actor.choice(observations((12, 0)))
    assert [names[k] for k in chosen[0]] == [then] * 8 + [first] * 2
    # Agent 9 eats in the zone: it acts with `then` from the next step on, though it still sees the zone.
    ate, inside = [[False] * 9 + [True]], [[False] * 9 + [True]]
    actor.after_step(Events(ate, inside))
    chosen = actor.choice(observations((12, 0)))
    assert [names[k] for k in chosen[0]] == [then] * 8 + [first, then]
    # The zone brought onto the spawn calls every agent that has not eaten in it.
    chosen = actor.choice(observations((0, 0)))
    assert [names[k] for k in chosen[0]] == [first] * 9 + [then]


def test_a_handoff_s_follow_rule_is_checked_when_it_is_configured() -> None:
    with pytest.raises(ValueError, match="unknown follower-rule 'sees-the-moon'; registered follower-rules: "):
        handoff_composition(
            HandoffFollowerConfig(first={"run_dir": "a"}, then={"run_dir": "b"}, follow_when="sees-the-moon")
        )
    from ctma.games.crossing.strategist.training import HandoffCandidate

    candidate = HandoffCandidate(name="called", first="h", then="e", follow_when="sees-zone")
    from ctma.roles.strategist.candidates import FollowerCandidate

    trained = [FollowerCandidate(name=n, id="reinforce", params={"run_dir": f"runs/{n}"}) for n in ("h", "e")]
    built = candidate.follower_candidate(trained)
    from ctma.roles import make_role

    switch = make_role("follower", built.id, built.params).composition().table[0].switch  # type: ignore[attr-defined]
    assert [case.when.id for case in switch] == ["ate-in-zone", "not"]
    assert switch[1].when.params == {"rule": {"id": "sees-zone", "params": {}}}


TEAM = {
    "policies": {"harvester": {"candidate": "harvester"}, "eater": {"candidate": "eater", "view": "hide-zone"}},
    "table": [
        {
            "agents": "all",
            "use": "harvester",
            "switch": [
                {"when": "ate-in-zone", "use": "eater"},
                {"when": {"id": "not", "params": {"rule": "sees-zone"}}, "use": "eater"},
            ],
        }
    ],
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Two tiny trained follower runs (2 episodes of 20 steps), by candidate name."""
    from ctma.cli import main

    path = tmp_path_factory.mktemp("called")
    out = {}
    for name in ("harvester", "eater"):
        (path / f"{name}.yaml").write_text(yaml.safe_dump({**TINY, "name": name}, sort_keys=False))
        assert main(["train", str(path / f"{name}.yaml"), "--out", str(path / name), "--no-progress"]) == 0
        out[name] = str(path / name)
    return out


def test_the_lesson_team_is_the_composed_team_of_the_trained_candidates(runs: dict[str, str]) -> None:
    team = LessonTeam.model_validate(TEAM)
    composition = team.composition(runs)
    assert composition.policies["eater"].run_dir == runs["eater"]
    assert composition.policies["eater"].view is not None and composition.policies["eater"].view.id == "hide-zone"
    factory = lesson_team(team, runs)
    one, two = factory(2, 0), factory(2, 0)
    assert isinstance(one, ComposedActor) and one is not two  # a fresh actor, its rules' state its own
    names = one.names
    chosen = one.choice(np.concatenate([observations((12, 0)), observations((54, 4))]))
    assert [names[k] for k in chosen[0]] == ["eater"] * 8 + ["harvester"] * 2
    assert [names[k] for k in chosen[1]] == ["eater"] * 10  # nobody sees the zone on the far pile: all eat


def test_a_lesson_team_of_an_unknown_candidate_or_table_is_refused_in_one_line(runs: dict[str, str]) -> None:
    team = LessonTeam.model_validate(TEAM)
    with pytest.raises(ConfigError) as error:
        team.composition({"harvester": runs["harvester"]})
    assert "\n" not in str(error.value)
    assert "names ['eater'], which are not trained follower candidates; trained: harvester" in str(error.value)
    bad: dict[str, Any] = {**TEAM, "table": [{"agents": "all", "use": "nobody"}]}
    with pytest.raises(ValueError, match="uses policy 'nobody', which is not among the policies"):
        LessonTeam.model_validate(bad)
    with pytest.raises(ValueError, match="as `follower` or as `team`, not both"):
        SegmentPolicyTrainConfig(
            episodes=24, population=2, episodes_per_candidate=2, final_episodes=4, follower="harvester", team=TEAM
        )
