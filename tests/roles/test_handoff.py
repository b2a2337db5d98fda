"""Handoff follower teams (``ctma.roles.handoff``): each agent acts with one trained team's network until it has
eaten inside the target zone, then with another's; as a strategist candidate built from a pipeline's trained
followers; driven through the one episode loop, which hands the actor every step's events."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_split import run_and_export, team_policy, tiny_two_follower_pipeline, train_tiny

from ctma.config import ConfigError
from ctma.eval.episodes import play_episodes
from ctma.games.crossing import CrossingConfig, CrossingVecEnv
from ctma.games.crossing.engine import TARGET
from ctma.games.crossing.strategist.training import HandoffCandidate, MasterPolicyTrainConfig
from ctma.learn.rollout import PolicyActor
from ctma.roles import HandoffActor, HandoffFollower, make_role
from ctma.roles.strategist import FollowerCandidate


@pytest.fixture(scope="module")
def two_teams(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    path = tmp_path_factory.mktemp("handoff")
    return train_tiny(path, 5), train_tiny(path, 9)


def handoff_params(first: Path, then: Path, **extra: object) -> dict:
    return {"first": {"run_dir": str(first)}, "then": {"run_dir": str(then)}, **extra}


def zone_game() -> CrossingConfig:
    # The zone covers the spawn row's west half, so agents 0-4 stand in it and agents 5-9 do not.
    return CrossingConfig(episode_length=40, target_zones=[((0, 0), (5, 3))])


def orchard() -> CrossingConfig:
    # Apples in every other cell around the spawn row and the zone over the west half: agents eat in the zone
    # (and out of it) within a few steps even when they act at random.
    rows = ["".join("O" if (x + y) % 2 else "." for x in range(16)) for y in range(6)]
    return CrossingConfig(map="\n".join(rows) + "\n", episode_length=60, target_zones=[((0, 0), (6, 6))])


def observations_after(env: CrossingVecEnv, steps: int) -> np.ndarray:
    obs = env.reset(packed=True)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs = env.step(rng.integers(0, 8, size=(env.num_envs, 10)), packed=True).observations
    return obs


def events(ate: np.ndarray, in_zone: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(ate=ate, in_target_zone=in_zone)


def test_an_agent_hands_off_only_after_eating_inside_the_zone(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    follower = make_role("follower", "handoff", handoff_params(first, then))
    assert isinstance(follower, HandoffFollower)
    actor = follower.actor(seed=3)
    assert isinstance(actor, HandoffActor)
    env = CrossingVecEnv(2, zone_game())
    obs = observations_after(env, 3)
    assert (obs & TARGET).any()  # the zone is in some views: clearing it changes what `then` sees
    probs_first = PolicyActor(team_policy(first), 1.0).probs(obs)
    probs_then_blind = PolicyActor(team_policy(then), 1.0).probs(obs & np.uint8(0xFF & ~TARGET))
    assert not np.allclose(probs_first, probs_then_blind)  # the two teams differ: the test can tell them apart
    np.testing.assert_allclose(actor.probs(obs), probs_first, rtol=1e-5, atol=1e-7)
    ate, in_zone = np.zeros((2, 10), bool), np.zeros((2, 10), bool)
    ate[0, 1] = in_zone[0, 1] = True  # ate inside the zone: hands off
    ate[0, 2] = True  # ate outside the zone: does not
    in_zone[1, 3] = True  # in the zone without eating: does not
    actor.after_step(events(ate, in_zone))
    handed = np.zeros((2, 10), bool)
    handed[0, 1] = True
    expected = np.where(handed[..., None], probs_then_blind, probs_first)
    np.testing.assert_allclose(actor.probs(obs), expected, rtol=1e-5, atol=1e-7)
    # The handoff is for the rest of the episode; reset() starts new episodes with the first team again.
    actor.after_step(events(np.zeros((2, 10), bool), np.zeros((2, 10), bool)))
    np.testing.assert_allclose(actor.probs(obs), expected, rtol=1e-5, atol=1e-7)
    actor.reset()
    np.testing.assert_allclose(actor.probs(obs), probs_first, rtol=1e-5, atol=1e-7)


def test_with_follow_from_every_agent_eats_first_and_those_not_yet_in_the_zone_follow_from_then_on(
    two_teams: tuple[Path, Path],
) -> None:
    first, then = two_teams
    actor = make_role("follower", "handoff", handoff_params(first, then, follow_from=2)).actor(seed=1)
    obs = observations_after(CrossingVecEnv(2, zone_game()), 3)
    probs_first = PolicyActor(team_policy(first), 1.0).probs(obs)
    probs_then_blind = PolicyActor(team_policy(then), 1.0).probs(obs & np.uint8(0xFF & ~TARGET))
    nothing = np.zeros((2, 10), bool)
    # Steps 0 and 1: everyone acts with `then`, and eating in the zone counts already.
    np.testing.assert_allclose(actor.probs(obs), probs_then_blind, rtol=1e-5, atol=1e-7)
    ate = nothing.copy()
    ate[1, 4] = True
    actor.after_step(events(ate, ate))  # agent 4 of env 1 eats in the zone at step 0
    np.testing.assert_allclose(actor.probs(obs), probs_then_blind, rtol=1e-5, atol=1e-7)
    actor.after_step(events(nothing, nothing))
    # Step 2: the call. Those that ate in the zone stay with `then`, the others follow with `first`.
    expected = np.where(ate[..., None], probs_then_blind, probs_first)
    np.testing.assert_allclose(actor.probs(obs), expected, rtol=1e-5, atol=1e-7)
    actor.reset()  # new episodes: the step count starts again
    np.testing.assert_allclose(actor.probs(obs), probs_then_blind, rtol=1e-5, atol=1e-7)
    with pytest.raises(ConfigError, match="follow_from"):
        make_role("follower", "handoff", handoff_params(first, then, follow_from=-1))


def test_keepers_of_a_home_pile_eat_on_until_keepers_until_while_the_idle_follow_at_the_call(
    two_teams: tuple[Path, Path],
) -> None:
    first, then = two_teams
    params = handoff_params(first, then, follow_from=2, keepers_until=5, keeper_window=2)
    actor = make_role("follower", "handoff", params).actor(seed=1)
    obs = observations_after(CrossingVecEnv(2, zone_game()), 3)
    probs_first = PolicyActor(team_policy(first), 1.0).probs(obs)
    probs_then_blind = PolicyActor(team_policy(then), 1.0).probs(obs & np.uint8(0xFF & ~TARGET))
    nothing = np.zeros((2, 10), bool)
    outside = nothing.copy()
    outside[0, 3] = True  # agent 3 of env 0 eats outside the zone at step 0: a keeper for 2 steps after it

    def expect(with_then: np.ndarray) -> None:
        np.testing.assert_allclose(actor.probs(obs), np.where(with_then[..., None], probs_then_blind, probs_first),
                                   rtol=1e-5, atol=1e-7)

    expect(~nothing)  # step 0: before the call everyone eats with `then`
    actor.after_step(events(outside, nothing))
    actor.after_step(events(nothing, nothing))
    expect(outside)  # step 2, the call: the keeper (last apple at step 0, 2 steps ago) stays, the idle follow
    actor.after_step(events(nothing, nothing))
    expect(nothing)  # step 3: 3 steps since its apple, no keeper any more: it follows too
    actor.after_step(events(outside, nothing))  # it eats outside the zone again at step 3 (e.g. passing home)
    expect(outside)  # step 4: a keeper again
    actor.after_step(events(nothing, nothing))
    expect(nothing)  # step 5 = keepers_until: every agent not yet in the zone follows, keepers too
    actor.reset()
    expect(~nothing)
    with pytest.raises(ConfigError, match="keepers_until"):
        make_role("follower", "handoff", handoff_params(first, then, follow_from=5, keepers_until=4))
    with pytest.raises(ConfigError, match="keeper_window"):
        make_role("follower", "handoff", handoff_params(first, then, follow_from=5, keeper_window=0))


def test_without_keepers_until_the_late_call_plays_as_before(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    env = CrossingVecEnv(3, orchard())

    def play(**keepers: int) -> np.ndarray:
        actor = make_role("follower", "handoff", handoff_params(first, then, follow_from=20, **keepers)).actor(seed=4)
        eaten = []
        play_episodes(env, actor, 60, seed=2, on_step=lambda step: eaten.append(step.result.events.ate.copy()))
        return np.stack(eaten)

    # keepers_until at follow_from keeps nobody: the same episodes as the plain late call, step by step.
    np.testing.assert_array_equal(play(), play(keepers_until=20))
    assert not np.array_equal(play(), play(keepers_until=60))  # keepers held to the end play otherwise


def test_then_sees_the_zone_when_asked(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    actor = make_role("follower", "handoff", handoff_params(first, then, then_sees_zone=True)).actor(seed=0)
    obs = observations_after(CrossingVecEnv(1, zone_game()), 3)
    actor.probs(obs)
    actor.after_step(events(np.ones((1, 10), bool), np.ones((1, 10), bool)))
    np.testing.assert_allclose(
        actor.probs(obs), PolicyActor(team_policy(then), 1.0).probs(obs), rtol=1e-5, atol=1e-7
    )


def test_the_episode_loop_hands_the_actor_every_steps_events(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    actor = make_role("follower", "handoff", handoff_params(first, then)).actor(seed=1)
    seen: list[np.ndarray] = []
    eaten_in_zone = np.zeros((8, 10), bool)
    original = actor.after_step

    def watch(step_events: object) -> None:
        nonlocal eaten_in_zone
        seen.append(np.asarray(step_events.ate))  # type: ignore[attr-defined]
        eaten_in_zone |= step_events.ate & step_events.in_target_zone  # type: ignore[attr-defined]
        original(step_events)

    actor.after_step = watch  # type: ignore[method-assign]
    play_episodes(CrossingVecEnv(8, orchard()), actor, 60)
    assert len(seen) == 60
    assert eaten_in_zone.any()  # some agent ate in the zone: the handoff happened in this run
    np.testing.assert_array_equal(actor.handed_off, eaten_in_zone)


def test_the_handoff_actor_is_reproducible(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    game = orchard()

    def play(seed: int) -> np.ndarray:
        actor = make_role("follower", "handoff", handoff_params(first, then)).actor(seed=seed)
        actions: list[np.ndarray] = []

        def record(obs: np.ndarray) -> np.ndarray:
            actions.append(actor(obs))
            return actions[-1]

        record.after_step = actor.after_step  # type: ignore[attr-defined]
        play_episodes(CrossingVecEnv(2, game), record, 60, seed=4)
        return np.stack(actions)

    np.testing.assert_array_equal(play(7), play(7))
    assert not np.array_equal(play(7), play(8))


def test_the_handoff_role_is_registered_with_a_strict_config(two_teams: tuple[Path, Path]) -> None:
    from ctma.testing import check_role_config

    check_role_config("follower", "handoff", params=handoff_params(*two_teams))
    with pytest.raises(ConfigError, match="then"):
        make_role("follower", "handoff", {"first": {"run_dir": "a"}})


def test_teams_of_different_sizes_are_refused(two_teams: tuple[Path, Path]) -> None:
    first, then = two_teams
    policy = team_policy(first)
    small = type(policy).from_network_states(
        [policy.member_state_dict(k) for k in range(3)],
        in_layers=policy.in_layers,
        num_actions=policy.num_actions,
        view_width=policy.view_width,
        view_depth=policy.view_depth,
        stable_norm=policy.stable_norm,
    )
    with pytest.raises(ConfigError, match="handoff teams must be of one size: first has 10 agents, then 3"):
        HandoffActor(policy, small)


def test_a_handoff_team_does_not_train(two_teams: tuple[Path, Path]) -> None:
    with pytest.raises(ConfigError, match="a handoff follower team does not train: train its two teams"):
        make_role("follower", "handoff", handoff_params(*two_teams)).train([])


def test_a_handoff_candidate_takes_its_teams_from_the_trained_followers(two_teams: tuple[Path, Path]) -> None:
    a, b = two_teams
    trained = [
        FollowerCandidate(name="eater", id="reinforce", params={"run_dir": str(a)}),
        FollowerCandidate(name="harvester", id="reinforce", params={"run_dir": str(b)}),
    ]
    made = HandoffCandidate(name="handoff", first="harvester", then="eater").follower_candidate(trained)
    assert made.id == "handoff" and made.name == "handoff"
    assert made.params == {"first": {"run_dir": str(b)}, "then": {"run_dir": str(a)}}
    with pytest.raises(ConfigError, match=r"\['cook'\] are not trained followers of this pipeline; trained: "):
        HandoffCandidate(name="h", first="harvester", then="cook").follower_candidate(trained)
    settings = MasterPolicyTrainConfig(handoff_followers=[{"name": "h", "first": "harvester", "then": "eater"}])
    assert settings.handoff_followers[0].then == "eater"


def test_a_pipeline_strategist_choosing_a_handoff_team_exports_it_and_it_evaluates_as_the_pipeline_did(
    tmp_path: Path,
) -> None:
    from test_teams import evaluate_json

    from ctma.teams import load_team

    config = tiny_two_follower_pipeline(
        "strategist.train.handoff_followers=[{name: handoff, first: zone_follower, then: eater}]",
        "strategist.train.pairs=[[straight, handoff]]",
    )
    row, team_dir = run_and_export(config, tmp_path, ("straight", "handoff"), "tiny-handoff")
    spec = json.loads((team_dir / "team.json").read_text())
    assert spec["culture"]["id"] == "pacifist_follower" and spec["handoff"]["culture"]["id"] == "pacifist"
    assert spec["handoff"]["networks"]["file"] == "then.safetensors" and not spec["handoff"]["then_sees_zone"]
    assert spec["leader"]["name"] == "straight" and spec["parts"] == []
    team = load_team(str(team_dir))
    assert isinstance(team.actor(0), HandoffActor)
    # One short line: the two trained teams by name in the order they act, and the leader.
    assert team.label == "handoff: followers/run0@2 (pacifist_follower) → followers/run0@2 (pacifist) led by straight"
    exported = evaluate_json(tmp_path, str(team_dir), name="exported.json")
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps"):
        assert exported[key] == row[key]
    # The second tensor file is checked like the first: a changed one is refused, not evaluated.
    then_file = team_dir / "then.safetensors"
    then_file.write_bytes(then_file.read_bytes()[:-8] + b"\0" * 8)
    with pytest.raises(ConfigError, match="then.safetensors does not match the SHA-256 in team.json"):
        load_team(str(team_dir))
