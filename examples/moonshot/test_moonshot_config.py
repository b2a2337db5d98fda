"""examples/moonshot/moonshot_handset.yaml: the hand-set form of the moonshot's pipeline config, behind the committed
results (docs/moonshot.md), checked at a tiny budget; its learned-leader form, moonshot.yaml, is checked in
test_learned_moonshot.py."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ctma.config import load_config
from ctma.pipeline import Pipeline, PipelineConfig

HERE = Path(__file__).resolve().parent


def test_the_moonshot_config_trains_its_followers_in_the_harvest_sim(tmp_path: Path) -> None:
    """moonshot_handset.yaml: the drone's harvest sim (zone parked on the goal at the paper's pace) and the
    harvest_follower culture reach the followers' training config; a tiny budget runs through step 2."""
    tiny = [f"followers.{i}.params.{key}" for i in (0, 1) for key in ("episodes=1", "steps=30", "checkpoint_every=1")]
    config = load_config(PipelineConfig, HERE / "moonshot_handset.yaml", tiny)
    results = Pipeline(config, tmp_path / "moon").run(stop_after="followers")
    assert [(s.name, s.episode_length) for s in results["scout"].sims if s.kind == "follower_harvest"] == [
        ("follower_harvest_3", 500)
    ]
    runs = tmp_path / "moon" / "steps" / "2_followers"
    train = yaml.safe_load((runs / "harvester" / "config.yaml").read_text())
    assert train["culture"]["id"] == "harvest_follower" and train["zones"][0]["name"] == "harvest_3"
    assert train["zones"][0]["durations"] == [100, 100, 300] and train["zones"][0]["waypoints"][-1] == [54, 4]
    assert train["learn"]["lr"] == 0.001 and train["learn"]["t0"] == 1.5
    # The eaters learn as the temperature baseline does: no zone, the pacifist culture, the perceived map.
    eater = yaml.safe_load((runs / "eater" / "config.yaml").read_text())
    assert eater["culture"]["id"] == "pacifist" and [z["kind"] for z in eater["zones"]] == ["none"]
    assert eater["learn"]["t0"] == 1.0 and eater["env"]["map"] == train["env"]["map"]
    # The split candidates take the trained followers' run directories; every agent is in one part.
    from ctma.games.crossing.strategist.training import MasterPolicyTrainConfig

    settings = MasterPolicyTrainConfig.model_validate(config.strategist.train)
    for split in settings.split_followers:
        assert sorted(a for agents in split.parts.values() for a in agents) == list(range(10))
        assert set(split.parts) == {"eater", "harvester"}
    # The handoff team follows with the harvesters and eats with the eaters; a rehearsal strategist chooses.
    assert [(h.first, h.then, h.then_sees_zone, h.follow_from) for h in settings.handoff_followers] == [
        ("harvester", "eater", False, 0),
        ("harvester", "eater", False, 300),
        ("harvester", "eater", False, 150),
        ("harvester", "eater", False, 150),
    ]
    # The keepers' late calls play each phase with its best members' clones, the keepers following at 350 or
    # 400, called by leaders that lead a second time then.
    keepers = {h.name: h for h in settings.handoff_followers if h.clone_best}
    assert {name: h.keepers_until for name, h in keepers.items()} == {
        "keepers_clones350": 350,
        "keepers_clones400": 400,
    }
    for step in (350, 400):
        recall = next(leader for leader in config.leaders if leader.name == f"goal_keepers{step}")
        first, _, wait, again, _ = recall.params["segments"]
        assert (first["at"], first["steps"], wait["at"], wait["until"]) == ("goal", 150, "goal", step)
        assert again["route"] == recall.params["segments"][1]["route"] and again["steps"] == 20
        assert (f"goal_keepers{step}", f"keepers_clones{step}") in settings.pairs
    assert config.strategist.id == "rehearsal"
    # The late call's leader waits on the goal until the late handoff's agents are called.
    call = next(leader for leader in config.leaders if leader.name == "goal_call")
    assert call.params["segments"][0] == {"at": "goal", "steps": 300}
    assert ("goal_call", "late_handoff") in settings.pairs
    # The eaters train the temperature baseline's full budget (an extendable run: t0 = 1).
    full = load_config(PipelineConfig, HERE / "moonshot_handset.yaml")
    assert next(f for f in full.followers if f.name == "eater").params["episodes"] == 3000


def test_the_library_names_none_of_the_moonshots_own_candidates() -> None:
    """The moonshot's code lives here, not in ctma/: no source of the package names a candidate this config
    defines for itself (the names it coins, like `goal_call` or `mixed2`; plain words such as `eater`, the
    paper's `T8` and the built-in role ids are others' too). The shipped team `pretrained:moonshot` is data."""
    import re

    named = []
    for form in ("moonshot_handset.yaml", "moonshot.yaml"):
        config = yaml.safe_load((HERE / form).read_text())
        train = config["strategist"]["train"]
        named += [entry.get("name") for entry in [*config["leaders"], *config["followers"]]]
        named += [c["name"] for key in ("split_followers", "handoff_followers", "clone_followers")
                  for c in train.get(key, [])]
    coined = sorted({name for name in named if name and name != "T8" and re.search(r"[_0-9]", name)})
    assert {"goal_call", "late_handoff", "mixed2", "eater_clones", "called_clones"} <= set(coined)
    package = HERE.parents[1] / "ctma"
    found = [
        f"{path.relative_to(package.parent)}: {name}"
        for path in sorted([*package.rglob("*.py"), *package.rglob("*.yaml")])
        for name in coined
        if re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", path.read_text())
    ]
    assert not found, found


# ------------------------------------------------------------------------------------ the leaders as segments

LEGACY_LEADERS = {
    "park": {"waypoints": [[15, 0], [34, 2], [54, 4]], "durations": [40, 40, 420], "rule": "exact"},
    "park_slow": {"waypoints": [[15, 0], [34, 2], [54, 4]], "durations": [100, 100, 300], "rule": "exact"},
    "goal_park": {"step_cells": 20, "dwell": 40, "final_dwell": 420, "rule": "exact"},
    "goal_call": {"step_cells": 20, "dwell": 40, "final_dwell": 420, "rule": "exact", "hold_goal_until": 300},
    "goal_keepers350": {
        "step_cells": 20,
        "dwell": 40,
        "final_dwell": 420,
        "rule": "exact",
        "hold_goal_until": 150,
        "recall_at": 350,
        "recall_dwell": 20,
    },
    "goal_keepers400": {
        "step_cells": 20,
        "dwell": 40,
        "final_dwell": 420,
        "rule": "exact",
        "hold_goal_until": 150,
        "recall_at": 400,
        "recall_dwell": 20,
    },
}
"""The moonshot's leaders as the config wrote them before segments (the fields the shipped team still holds)."""


def _zone_rows(leader, problem, game, steps: int):  # type: ignore[no-untyped-def]
    import numpy as np

    leader.reset(problem, num_envs=2, seed=0, env_config=game)
    return np.stack([leader.zone_array(frame) for frame in range(steps)])


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_every_leader_of_the_config_is_its_former_schedule_as_segments() -> None:
    """Each trajectory leader of moonshot_handset.yaml, in segments, sets the zones its former fields set at every
    step of a 500-step episode: on the paper's map (food_d37) toward its rich pile, and on the held-out variant
    whose rich pile sits in a walled enclosure (the route goes round the walls to its opening)."""
    import numpy as np

    from ctma.games.crossing.variants import make_variant
    from ctma.roles.base import make_role
    from ctma.roles.world import Problem

    config = load_config(PipelineConfig, HERE / "moonshot_handset.yaml")
    leaders = {spec.label: spec for spec in config.leaders if spec.id == "trajectory"}
    assert set(leaders) == set(LEGACY_LEADERS)
    assert not any(set(spec.params) - {"segments", "rule"} for spec in leaders.values())  # no former field left
    walled = make_variant("walled_east")
    cases = [
        (config.game, Problem(goal=(54, 4), goal_zone=((54, 4), (5, 5)), map_size=(60, 20))),
        (walled.config(), Problem(goal=walled.rich_region[0], map_size=(60, 20))),
    ]
    for game, problem in cases:
        for name, legacy in LEGACY_LEADERS.items():
            former = _zone_rows(make_role("leader", "trajectory", legacy), problem, game, 500)
            segments = _zone_rows(make_role("leader", "trajectory", leaders[name].params), problem, game, 500)
            assert np.array_equal(former, segments), name
            assert len({tuple(row) for row in segments[:, 0]}) > 1  # the zone moves (not a vacuous equality)


def _segment_led(team, config):  # type: ignore[no-untyped-def]
    from ctma.teams import lead_team

    spec = next(leader for leader in config.leaders if leader.label == team.spec.leader.name)
    assert "segments" in spec.params and "hold_goal_until" not in spec.params
    ref = {"id": spec.id, "name": spec.label, "params": spec.params}
    return lead_team(team, ref, episodes=team.spec.evaluation.protocol.episodes, problem=team.spec.problem), spec


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_the_shipped_team_led_by_its_leader_in_segments_plays_the_same_episodes() -> None:
    """pretrained:moonshot ships its leader (goal_keepers400) in the former fields; led by the segment form of
    it in moonshot_handset.yaml, the team sees the same zone rows at every step of its evaluation episodes and
    plays them to the same results, bit for bit (one evaluation episode here; the whole evaluation in the slow
    test below)."""
    import numpy as np

    from ctma.roles.base import make_role
    from ctma.roles.world import Problem
    from ctma.teams import load_team

    team = load_team("pretrained:moonshot")
    led, spec = _segment_led(team, load_config(PipelineConfig, HERE / "moonshot_handset.yaml"))
    problem = Problem.model_validate(team.spec.problem)
    steps = team.spec.evaluation.protocol.steps
    shipped = _zone_rows(team.make_leader(), problem, team.spec.game, steps)
    assert np.array_equal(
        shipped, _zone_rows(make_role("leader", spec.id, spec.params), problem, team.spec.game, steps)
    )
    assert np.array_equal(shipped, _zone_rows(led.make_leader(), problem, team.spec.game, steps))
    own, segments = team.evaluate(episodes=1), led.evaluate(episodes=1)
    assert segments.cases[0].crossed == own.cases[0].crossed and own.cases[0].crossed[0] > 5
    assert segments.cases[0].apples_per_agent == own.cases[0].apples_per_agent


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_the_shipped_team_led_by_its_leader_in_segments_reproduces_its_committed_row() -> None:
    """The whole evaluation (30 episodes x 500 steps) of pretrained:moonshot led by the segment form of its leader
    equals seed 0's committed row of docs/results/moonshot.json."""
    import json

    from ctma.teams import load_team

    committed = json.loads((HERE.parents[1] / "docs" / "results" / "moonshot.json").read_text())
    row = next(r for r in committed["teams"]["moonshot"]["runs"] if r["seed"] == 0)
    led, _ = _segment_led(load_team("pretrained:moonshot"), load_config(PipelineConfig, HERE / "moonshot_handset.yaml"))
    result = led.evaluate()
    assert result.episodes == row["episodes"] == 30
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci"):
        assert getattr(result, key) == row[key], key


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_strategists_held_out_variants_are_neither_the_actual_game_nor_trained_on(seed: int) -> None:
    """moonshot_handset.yaml names four of the shipped variants the committed results hold rows of (moonshot.py
    reuses those rows by name), without the paper's map: the actual game. moonshot.yaml keeps the default fresh
    draw. Both pass the pipeline's plan, and no held-out map is the game's or a training variant's."""
    import json

    from ctma.games.crossing.strategist import HELD_OUT_SEED, HeldOutDraw
    from ctma.games.crossing.strategist.training import held_out_variants
    from ctma.games.crossing.variants import variant_family
    from ctma.pipeline.plan import make_plan, planned_lesson

    recorded = json.loads((HERE.parents[1] / "docs" / "results" / "moonshot.json").read_text())["held_out"]
    names = {row["variant"] for entry in recorded for row in entry["variants"]}
    handset = load_config(PipelineConfig, HERE / "moonshot_handset.yaml", [f"seed={seed}"])
    learned = load_config(PipelineConfig, HERE / "moonshot.yaml", [f"seed={seed}"])
    assert handset.strategist.train["held_out"] == ["south_east", "north_east", "no_rich", "walled_east"]
    assert set(handset.strategist.train["held_out"]) < names and "food_d37" not in handset.strategist.train["held_out"]
    assert "held_out" not in learned.strategist.train
    for config in (handset, learned):
        settings = make_plan(config).strategist
        assert settings is not None
        held = held_out_variants(planned_lesson(config), settings)  # type: ignore[arg-type]
        training = {v.map_text for v in variant_family(settings.variants, seed=seed)}  # type: ignore[attr-defined]
        assert held and all(v.map_text != config.game.grid.to_text() and v.map_text not in training for v in held)
    assert make_plan(learned).strategist.held_out == HeldOutDraw(draw=5, seed=HELD_OUT_SEED)  # type: ignore[union-attr]
