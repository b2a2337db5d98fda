"""The composed follower (ctma.roles.composed): today's split, handoff, late-call, keepers' and clone teams are
configurations of it, choosing the actions their legacy classes chose step by step (recorded with those classes:
tests/roles/data/record_legacy_followers.py); the shipped teams evaluate as they did; rules and views are
registered by the core, the game or a plugin; bad configs are refused in one line; a composed team exports,
ships and restores itself through its own export_team_part / restore_team_part."""

from __future__ import annotations

import functools
import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ctma import registry
from ctma.config import ConfigError, StrictModel, build
from ctma.roles import ComposedActor, ComposedFollower, ComposedFollowerConfig, make_role, register_rule
from ctma.roles.composed import RULE_KIND, VIEW_KIND, Rule, make_rule
from ctma.roles.handoff import HandoffFollowerConfig, handoff_composition
from ctma.roles.split import SplitFollowerConfig, split_composition

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def recorder() -> Any:
    """The recording script's module (its constants, the shipped networks and its episode player)."""
    spec = importlib.util.spec_from_file_location("record_legacy_followers", DATA / "record_legacy_followers.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def nets() -> dict[str, Any]:
    return recorder().shipped_networks()


def run(name: str, members: list[int] | None = None) -> dict[str, Any]:
    """A trained-run reference (the networks are handed to the actor by name: no run directory is read)."""
    return {"run_dir": name, "members": members}


def composed_forms() -> dict[str, tuple[ComposedFollowerConfig, dict[str, str]]]:
    """Each legacy team's composed form, converted from its legacy config, and which shipped networks each of
    its policies acts with."""
    clones = [2] * 10
    split = SplitFollowerConfig(
        parts=[{**run("first"), "agents": [0, 1, 2, 3, 4]}, {**run("baseline"), "agents": [5, 6, 7, 8, 9]}]
    )
    clone = SplitFollowerConfig(parts=[{**run("baseline", clones), "agents": list(range(10))}])

    def handoff(then: str = "baseline", **fields: Any) -> ComposedFollowerConfig:
        return handoff_composition(HandoffFollowerConfig(first=run("first"), then=run(then), **fields))

    return {
        "split": (split_composition(split), {"part0": "first", "part1": "baseline"}),
        "clone": (split_composition(clone), {"part0": "baseline"}),
        "handoff": (handoff(), {"first": "first", "then": "baseline"}),
        "handoff_sees_zone": (
            handoff(then_sees_zone=True, temperature=0.8, after_handoff=run("baseline", clones)),
            {"first": "first", "then": "baseline", "after": "baseline"},
        ),
        "late_call": (handoff(follow_from=100), {"first": "first", "then": "baseline"}),
        "keepers": (
            handoff("then", follow_from=150, keepers_until=250, keeper_window=32, after_handoff=run("after")),
            {"first": "first", "then": "then", "after": "after"},
        ),
    }


@pytest.mark.parametrize("team", ["split", "clone", "handoff", "handoff_sees_zone", "late_call", "keepers"])
def test_each_legacy_team_and_its_composed_form_choose_identical_actions_step_by_step(
    team: str, nets: dict[str, Any]
) -> None:
    recorded = np.load(DATA / "legacy_followers.npz")[team]
    config, sources = composed_forms()[team]
    actors: list[ComposedActor] = []

    def factory(seed: int) -> ComposedActor:
        actors.append(ComposedActor(config, {policy: nets[source] for policy, source in sources.items()}, seed))
        return actors[-1]

    played = recorder().play(factory)
    assert played.shape == recorded.shape == (recorder().STEPS, recorder().EPISODES, 10)
    steps_equal = (played == recorded).all(axis=(1, 2))
    assert steps_equal.all(), f"{team}: first differing step {int(np.argmin(steps_equal))}"
    if config.table[0].switch:  # the switch was exercised: some agent ate in the zone and changed policy
        assert actors[0].rules[0].seen.any()  # type: ignore[attr-defined]


def test_the_handoff_switch_reaches_every_policy_in_the_recorded_episodes(nets: dict[str, Any]) -> None:
    """The keepers' team uses each of its policies at some step (the comparison above is not vacuous)."""
    config, sources = composed_forms()["keepers"]
    actor = ComposedActor(config, {policy: nets[source] for policy, source in sources.items()}, 0)
    used: set[int] = set()
    original = actor.choice

    def watch(obs: np.ndarray) -> np.ndarray:
        chosen = original(obs)
        used.update(int(k) for k in np.unique(chosen))
        return chosen

    actor.choice = watch  # type: ignore[method-assign]
    recorder().play(lambda seed: actor)
    assert {actor.names[k] for k in used} == {"first", "then", "after"}


def test_the_shipped_teams_evaluate_to_the_rows_they_did(tmp_path: Path) -> None:
    """pretrained:baseline and pretrained:moonshot (a keepers' late call, restored as the composed follower) at a
    small budget: the rows the legacy followers gave (tests/roles/data/legacy_rows.json)."""
    from ctma.teams import load_team

    recorded = json.loads((DATA / "legacy_rows.json").read_text())
    for name in ("baseline", "moonshot"):
        team = load_team(f"pretrained:{name}")
        if name == "moonshot":
            assert isinstance(team.actor(0), ComposedActor)
        result = team.evaluate(episodes=recorder().ROW_EPISODES)
        rows = [
            {
                "crossed": [float(c) for c in case.crossed],
                "apples_per_agent": case.apples_per_agent,
                "crossed_mean": case.crossed_mean,
                "apples_per_agent_mean": case.apples_per_agent_mean,
            }
            for case in result.cases
        ]
        assert rows == recorded[name]


# ------------------------------------------------------------------ rules, views and one-line errors


def test_rules_and_views_come_from_the_core_and_the_game() -> None:
    rules, views = registry.ids(RULE_KIND), registry.ids(VIEW_KIND)
    assert {"always", "step-from", "step-before", "has-eaten", "ate-lately", "all", "any", "not"} <= set(rules)
    assert {"in-zone", "ate-in-zone", "ate-outside-zone-lately"} <= set(rules)  # the Crossing's
    assert {"hide-layers", "hide-zone"} <= set(views)
    assert registry.spec(RULE_KIND, "ate-in-zone").entry_point.__module__ == "ctma.games.crossing.rules"
    assert registry.spec(RULE_KIND, "step-from").entry_point.__module__ == "ctma.roles.composed"


class Events:
    def __init__(self, ate: list[list[bool]], in_zone: list[list[bool]] | None = None) -> None:
        self.ate = np.asarray(ate)
        self.in_target_zone = np.asarray(in_zone if in_zone is not None else np.zeros_like(self.ate))


def test_the_built_in_rules_hold_as_documented() -> None:
    obs = np.zeros((1, 2, 3, 3), np.uint8)
    eaten, window = make_rule("has-eaten"), make_rule({"id": "ate-lately", "params": {"window": 2}})
    late = make_rule(
        {
            "id": "all",
            "params": {
                "rules": [{"id": "step-from", "params": {"step": 1}}, {"id": "not", "params": {"rule": "ate-in-zone"}}]
            },
        }
    )
    for rule in (eaten, window, late):
        rule.reset(1, 2)
    held = []
    for step, (ate, zone) in enumerate([([1, 0], [1, 0]), ([0, 0], [0, 0]), ([0, 1], [0, 0]), ([0, 0], [0, 0])]):
        held.append([np.broadcast_to(r.holds(step, obs), (1, 2)).tolist()[0] for r in (eaten, window, late)])
        for rule in (eaten, window, late):
            rule.after_step(step, Events([[bool(a) for a in ate]], [[bool(z) for z in zone]]))
    assert held == [
        [[False, False], [False, False], [False, False]],  # step 0: nothing perceived, before step 1
        [[True, False], [True, False], [False, True]],  # agent 0 ate in the zone at step 0
        [[True, False], [True, False], [False, True]],
        [[True, True], [False, True], [False, True]],  # agent 0's apple is 3 steps back: out of the window of 2
    ]


def test_the_zone_view_clears_the_games_zone_layer_only() -> None:
    from ctma.games.crossing.engine import TARGET
    from ctma.roles.composed import make_view

    packed = np.full((1, 2, 3, 3), 0xFF, np.uint8)
    np.testing.assert_array_equal(make_view("hide-zone")(packed), packed & np.uint8(0xFF & ~TARGET))
    unpacked = np.ones((1, 2, 7, 3, 3), np.uint8)
    hidden = make_view({"id": "hide-layers", "params": {"layers": [6]}})(unpacked)
    assert hidden[:, :, 6].sum() == 0 and hidden[:, :, :6].all()
    np.testing.assert_array_equal(
        make_view({"id": "hide-layers", "params": {"layers": [6]}})(packed), make_view("hide-zone")(packed)
    )


def config_with(**changes: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "policies": {"eater": {"run_dir": "runs/eater"}, "harvester": {"run_dir": "runs/h"}},
        "num_agents": 4,
        "table": [
            {"agents": [0, 1], "use": "eater"},
            {"agents": [2, 3], "use": "harvester", "switch": [{"when": "ate-in-zone", "use": "eater"}]},
        ],
    }
    return {**base, **changes}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"table": [{"agents": "all", "use": "harvester", "switch": [{"when": "ate-in-zoen", "use": "eater"}]}]},
            r"unknown follower-rule 'ate-in-zoen'; registered follower-rules: all, always, .*ate-in-zone",
        ),
        (
            {"table": [{"agents": [0, 1, 2, 7], "use": "eater"}]},
            r"table row 0 names agent 7, which does not exist: the team has 4 agents \(0\.\.3\)",
        ),
        (
            {"table": [{"agents": "all", "use": "eatr"}]},
            r"table row 0 uses policy 'eatr', which is not among the policies: eater, harvester",
        ),
        (
            {"table": [{"agents": "all", "use": "eater", "switch": [{"when": "has-eaten", "use": "cook"}]}]},
            r"table row 0 uses policy 'cook'",
        ),
        ({"table": [{"agents": [0, 1], "use": "eater"}]}, r"missing: \[2, 3\]"),
        (
            {
                "policies": {"eater": {"run_dir": "runs/eater", "view": "hide-zoen"}},
                "table": [{"agents": "all", "use": "eater"}],
            },
            r"unknown follower-view 'hide-zoen'; registered follower-views: hide-layers, hide-zone",
        ),
        (
            {
                "table": [
                    {
                        "agents": "all",
                        "use": "eater",
                        "switch": [{"when": {"id": "step-from", "params": {"stp": 3}}, "use": "eater"}],
                    }
                ]
            },
            r"follower-rule 'step-from': step: Field required; stp: unknown field; allowed fields: step",
        ),
    ],
)
def test_a_bad_composition_is_refused_naming_what_is_wrong(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        make_role("follower", "composed", config_with(**changes))
    problems = str(caught.value).splitlines()[1:]
    assert len(problems) == 1  # one line for the one problem


def test_an_unresolved_policy_or_a_team_of_another_size_is_refused(nets: dict[str, Any]) -> None:
    config = build(
        ComposedFollowerConfig,
        {"policies": {"a": {"file": "a"}, "b": {"file": "b"}}, "table": [{"agents": "all", "use": "a"}]},
    )
    with pytest.raises(ConfigError, match=r"no networks for policy 'b' \(given: a\)"):
        ComposedActor(config, {"a": nets["first"]})
    small = nets["first"].select_networks([0, 1, 2], members_per_network=1)
    with pytest.raises(ConfigError, match=r"policies must be teams of one size, got \{'a': 10, 'b': 3\}"):
        ComposedActor(config, {"a": nets["first"], "b": small})
    with pytest.raises(ConfigError, match=r"names the team file 'a'; a follower built from a config names"):
        make_role("follower", "composed", config.model_dump()).actor()


def test_the_requirements_are_its_rules_and_views() -> None:
    follower = make_role("follower", "composed", config_with())
    assert follower.requirements() == {"crossing-observations": "its rule 'ate-in-zone'"}
    plain = make_role(
        "follower",
        "composed",
        config_with(
            table=[
                {
                    "agents": "all",
                    "use": "eater",
                    "switch": [{"when": {"id": "step-before", "params": {"step": 5}}, "use": "harvester"}],
                }
            ]
        ),
    )
    assert plain.requirements() == {}


# ------------------------------------------------------------------ a plugin's rule, exported and restored

TINY = {
    "name": "composedgrid",
    "seed": 4,
    "episodes": 2,
    "steps": 20,
    "checkpoint_every": 1,
    "culture": {"id": "pacifist"},
    "zones": {"kind": "none"},
    "evaluation": {"kind": "baseline", "steps": 30},
}


class EveryOtherConfig(StrictModel):
    phase: int = 0


@register_rule("every-other-step-test")
class EveryOtherStep(Rule):
    """Holds at every other step (a test's rule: no game feature, no state beyond the step)."""

    Config = EveryOtherConfig

    def holds(self, step: int, observations: np.ndarray) -> np.ndarray:
        return np.bool_(step % 2 == self.config.phase)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ctma.cli import main

    path = tmp_path_factory.mktemp("composed")
    (path / "run.yaml").write_text(yaml.safe_dump(TINY, sort_keys=False))
    assert main(["train", str(path / "run.yaml"), "--out", str(path / "run"), "--no-progress"]) == 0
    return path / "run"


def test_a_composed_team_with_a_plugin_rule_exports_ships_and_restores_itself(tiny_run: Path, tmp_path: Path) -> None:
    from ctma.eval.episodes import play_episodes
    from ctma.games.crossing import CrossingConfig
    from ctma.sims.protocol import make_vec_sim
    from ctma.teams import load_team, team_from_follower, write_team_dir

    params = {
        "temperature": 0.9,
        "policies": {
            "early": {"run_dir": str(tiny_run), "checkpoint": 1},
            "late": {
                "run_dir": str(tiny_run),
                "members": [1] * 10,
                "view": {"id": "hide-layers", "params": {"layers": [0]}},
            },
        },
        "table": [
            {"agents": [0, 1, 2, 3, 4], "use": "early"},
            {
                "agents": [5, 6, 7, 8, 9],
                "use": "early",
                "switch": [{"when": {"id": "every-other-step-test", "params": {"phase": 1}}, "use": "late"}],
            },
        ],
    }
    follower = make_role("follower", "composed", params)
    assert isinstance(follower, ComposedFollower)
    team = team_from_follower(follower, name="relay")
    written = write_team_dir(team, tmp_path / "teams")
    spec = json.loads((written / "team.json").read_text())
    assert spec["follower"]["id"] == "composed" and spec["name"] == "relay"
    composition = spec["follower"]["params"]["composition"]
    assert composition["policies"]["early"]["file"] == "networks.safetensors"
    assert composition["policies"]["late"] == {
        "run_dir": None,
        "checkpoint": None,
        "members": None,
        "file": "policy_late.safetensors",
        "view": {"id": "hide-layers", "params": {"layers": [0]}},
    }
    assert [n["file"] for n in spec["follower"]["networks"]] == ["policy_late.safetensors"]
    assert str(tiny_run) not in (written / "team.json").read_text()  # no machine paths in the team
    restored = load_team(str(written))
    assert restored.label == "composedgrid/run0@1 + policy_late.safetensors"  # the early run, then the other policy

    def actions(actor: Any) -> np.ndarray:
        chosen: list[np.ndarray] = []

        def record(obs: np.ndarray) -> np.ndarray:
            chosen.append(actor(obs))
            return chosen[-1]

        record.after_step = actor.after_step  # type: ignore[attr-defined]
        play_episodes(make_vec_sim(CrossingConfig().model_copy(update={"episode_length": 30}), 2), record, 30, seed=3)
        return np.stack(chosen)

    direct, shipped = actions(follower.actor(seed=5)), actions(restored.actor(5))
    np.testing.assert_array_equal(direct, shipped)  # the shipped team acts as the follower it was exported from
    always_early = make_role("follower", "composed", {**params, "table": [{"agents": "all", "use": "early"}]})
    assert not np.array_equal(direct, actions(always_early.actor(seed=5)))  # the rule's switch changed the play
    with pytest.raises(ConfigError, match=r"unknown follower-rule 'every-other-step-tset'; .*every-other-step-test"):
        make_rule("every-other-step-tset")


def test_the_deprecated_ids_build_the_composed_follower_of_their_config() -> None:
    handoff = {"first": run("runs/h"), "then": run("runs/e"), "follow_from": 150, "keepers_until": 400}
    split = {"parts": [{**run("runs/e"), "agents": [0, 1]}, {**run("runs/h"), "agents": list(range(2, 10))}]}
    for role_id, params, convert, model in (
        ("handoff", handoff, handoff_composition, HandoffFollowerConfig),
        ("split", split, split_composition, SplitFollowerConfig),
    ):
        follower = make_role("follower", role_id, params)
        assert isinstance(follower, ComposedFollower)
        assert follower.composition() == convert(model.model_validate(params))  # type: ignore[attr-defined]
    late = make_role("follower", "handoff", handoff).composition()  # type: ignore[attr-defined]
    assert [case.when.id for case in late.table[0].switch] == ["ate-in-zone", "step-before", "all"]
    assert late.policies["then"].view.id == "hide-zone" and late.policies["first"].view is None
    assert make_role("follower", "handoff", handoff).requirements() == {
        "crossing-observations": "the view 'hide-zone' of its policy 'then'"
    }
