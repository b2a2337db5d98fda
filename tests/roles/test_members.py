"""Choosing a trained team's members (``ctma.roles.members``): clone teams, the trials that score each member in
a game, a handoff team acting with chosen members once handed off, and the pipeline candidate that clones its
best members (``HandoffCandidate.clone_best``, its trials played by ``member_trials`` in the strategist's training
step, never by a config method), exported and evaluated as the pipeline played it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from test_split import run_and_export, team_policy, tiny_two_follower_pipeline, train_tiny

from ctma.config import ConfigError
from ctma.games.crossing import CrossingConfig, CrossingVecEnv
from ctma.games.crossing.config import NOOP, STEP_RIGHT
from ctma.games.crossing.engine import TARGET
from ctma.games.crossing.strategist.training import (
    CloneCandidate,
    CloneTrials,
    HandoffCandidate,
    HandoffTrials,
    MasterPolicyTrainConfig,
    member_trials,
)
from ctma.learn.networks import BatchedTeamPolicy
from ctma.learn.rollout import PolicyActor
from ctma.roles import HandoffActor, make_role
from ctma.roles.assembled import TrainedRun, trained_policy, with_members
from ctma.roles.members import (
    TrialGame,
    best_member,
    clone_scores,
    clone_scores_of,
    clones,
    follow_scores,
    follow_scores_of,
    harvest_scores_of,
    training_game,
)
from ctma.roles.strategist import FollowerCandidate
from ctma.roles.trainable import StrategistLesson
from ctma.seeding import derive_seed
from ctma.sims.zones import StaticZone


@pytest.fixture(scope="module")
def two_teams(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    path = tmp_path_factory.mktemp("members")
    return train_tiny(path, 5), train_tiny(path, 9)


def fixed_action(policy: BatchedTeamPolicy, member: int, action: int) -> None:
    """Make ``member``'s network choose ``action`` whatever it sees (its head ignores its input)."""
    with torch.no_grad():
        policy.stacked("head.weight")[member].zero_()
        policy.stacked("head.bias")[member].fill_(-30.0)
        policy.stacked("head.bias")[member, action] = 30.0


def east_orchard() -> TrialGame:
    """Apples on every other cell of the spawn row and the row below, the crossed region east of x = 12, the
    zone over the spawn row's east end: an agent stepping right eats across within a few steps."""
    rows = ["".join("O" if (x + y) % 2 else "." for x in range(24)) for y in range(2)] + ["." * 24] * 2
    game = CrossingConfig(map="\n".join(rows) + "\n", episode_length=30)
    return TrialGame(game, StaticZone(((12, 0), (12, 2))), ((12, 0), (12, 4)), 30)


def observations(steps: int = 5) -> np.ndarray:
    env = CrossingVecEnv(2, CrossingConfig(episode_length=40))
    obs = env.reset(packed=True)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs = env.step(rng.integers(0, 8, size=(2, 10)), packed=True).observations
    return obs


def test_a_clone_team_acts_with_one_members_network_for_every_agent(two_teams: tuple[Path, Path]) -> None:
    policy = team_policy(two_teams[0])
    obs = observations()
    own = PolicyActor(policy, 1.0).probs(obs)
    cloned = PolicyActor(clones(policy, 3), 1.0).probs(obs)
    # Agent j of the clone team acts as agent 3's network would on agent j's view: feed every agent's view to
    # member 3 by making the team see agent j's view in agent 3's slot.
    for agent in range(10):
        views = obs.copy()
        views[:, 3] = obs[:, agent]
        np.testing.assert_allclose(cloned[:, agent], PolicyActor(policy, 1.0).probs(views)[:, 3], rtol=1e-5,
                                   atol=1e-7)
    assert not np.allclose(own, cloned)  # the members differ, so the test can tell a clone from the original
    chosen = with_members(policy, [9, 8, 7, 6, 5, 4, 3, 2, 1, 0])
    for agent in range(10):
        mine, theirs = chosen.member_state_dict(agent), policy.member_state_dict(9 - agent)
        assert all(torch.equal(mine[k], theirs[k]) for k in theirs)


def test_members_are_chosen_through_the_run_and_bad_choices_are_refused(two_teams: tuple[Path, Path]) -> None:
    run = two_teams[0]
    policy = trained_policy(TrainedRun(run_dir=str(run), members=[4] * 10))
    reference = team_policy(run)
    assert all(torch.equal(policy.member_state_dict(a)[k], reference.member_state_dict(4)[k])
               for a in range(10) for k in reference.member_state_dict(4))
    with pytest.raises(ConfigError, match=r"networks 0..9 for each of its 10 agents, got \[1, 2\]"):
        trained_policy(TrainedRun(run_dir=str(run), members=[1, 2]))
    with pytest.raises(ConfigError, match="networks 0..9"):
        trained_policy(TrainedRun(run_dir=str(run), members=[10] * 10))


def test_the_follow_trial_finds_the_member_whose_clones_cross(two_teams: tuple[Path, Path]) -> None:
    policy = team_policy(two_teams[0])
    for member in range(10):
        fixed_action(policy, member, NOOP)  # nobody moves: nobody crosses
    fixed_action(policy, 6, STEP_RIGHT)  # member 6 walks east along the spawn row, eating across
    scores = follow_scores_of(policy, east_orchard(), episodes=2, seed=1)
    assert scores[6] >= 3 and all(score == 0 for k, score in enumerate(scores) if k != 6)
    assert best_member(scores) == 6
    assert follow_scores_of(policy, east_orchard(), episodes=2, seed=1) == scores  # seeded: reproducible


def test_a_clone_trial_scores_the_metric_it_is_asked_for(two_teams: tuple[Path, Path]) -> None:
    policy = team_policy(two_teams[0])
    for member in range(10):
        fixed_action(policy, member, NOOP)
    fixed_action(policy, 3, STEP_RIGHT)  # member 3's clones walk east over the apples of both halves
    apples = clone_scores_of(policy, east_orchard(), "apples_per_agent", episodes=2, seed=1)
    standing = {a for k, a in enumerate(apples) if k != 3}  # they eat what they spawn on, no more
    assert best_member(apples) == 3 and len(standing) == 1 and apples[3] > standing.pop()
    crossed = clone_scores_of(policy, east_orchard(), "crossed", episodes=2, seed=1)
    assert crossed == follow_scores_of(policy, east_orchard(), episodes=2, seed=1) and crossed[3] >= 3
    with pytest.raises(ValueError, match="unknown clone metric 'speed'; known: crossed, apples_per_agent"):
        clone_scores_of(policy, east_orchard(), "speed")  # type: ignore[arg-type]


def test_the_harvest_trial_scores_the_members_acting_after_the_handoff(two_teams: tuple[Path, Path]) -> None:
    # Everyone follows east (the zone's side) and eats in the zone there; then each member's clones eat on.
    following = team_policy(two_teams[0])
    for member in range(10):
        fixed_action(following, member, STEP_RIGHT)
    eating = team_policy(two_teams[1])
    for member in range(10):
        fixed_action(eating, member, NOOP)  # stands where it was handed off: eats nothing more
    fixed_action(eating, 2, STEP_RIGHT)  # walks on east, over more apples
    scores = harvest_scores_of(following, eating, eating, east_orchard(), episodes=2, seed=1)
    assert best_member(scores) == 2 and scores[2] > max(s for k, s in enumerate(scores) if k != 2)
    assert len(set(s for k, s in enumerate(scores) if k != 2)) == 1  # the standing members all score alike


def test_best_member_takes_the_lowest_of_tied_members_and_refuses_no_scores() -> None:
    assert best_member([1.0, 3.0, 3.0, 2.0]) == 1
    with pytest.raises(ValueError, match="at least one score"):
        best_member([])


def test_the_trials_play_the_teams_own_training_game(two_teams: tuple[Path, Path]) -> None:
    game = training_game(TrainedRun(run_dir=str(two_teams[0])))
    assert game.steps == 20 and game.schedule.zone_at(0) is None  # the tiny run: 20 steps, no zone
    scores = follow_scores(TrainedRun(run_dir=str(two_teams[0])), episodes=2, seed=3)
    assert scores == follow_scores_of(team_policy(two_teams[0]), game, episodes=2, seed=3)


def test_handed_off_agents_act_with_the_after_networks(two_teams: tuple[Path, Path]) -> None:
    from test_handoff import events

    first, then = (team_policy(run) for run in two_teams)
    after = clones(then, 0)
    actor = HandoffActor(first, then, 1.0, 3, follow_from=2, after=after)
    obs = observations()
    blind = obs & np.uint8(0xFF & ~TARGET)  # then and after see no zone
    home, handed = PolicyActor(then, 1.0).probs(blind), PolicyActor(after, 1.0).probs(blind)
    np.testing.assert_allclose(actor.probs(obs), home, rtol=1e-5, atol=1e-7)  # before follow_from: home
    ate, in_zone = np.zeros((2, 10), bool), np.zeros((2, 10), bool)
    ate[1, 4] = in_zone[1, 4] = True
    actor.after_step(events(ate, in_zone))
    mask = np.zeros((2, 10), bool)
    mask[1, 4] = True
    expected = np.where(mask[..., None], handed, home)
    np.testing.assert_allclose(actor.probs(obs), expected, rtol=1e-5, atol=1e-7)
    actor.after_step(events(np.zeros((2, 10), bool), np.zeros((2, 10), bool)))  # step 2: the others follow
    following = PolicyActor(first, 1.0).probs(obs)
    np.testing.assert_allclose(actor.probs(obs), np.where(mask[..., None], handed, following), rtol=1e-5, atol=1e-7)
    with pytest.raises(ConfigError, match="first has 10 agents, after 3"):
        HandoffActor(first, then, after=then.select_networks([0, 1, 2]))


def test_a_clone_best_candidate_chooses_its_members_by_trials(two_teams: tuple[Path, Path]) -> None:
    a, b = two_teams
    trained = [
        FollowerCandidate(name="eater", id="reinforce", params={"run_dir": str(a)}),
        FollowerCandidate(name="harvester", id="reinforce", params={"run_dir": str(b)}),
    ]
    told: list[str] = []
    candidate = HandoffCandidate(name="k", first="harvester", then="eater", follow_from=5, clone_best=True,
                                 member_trials=2)
    lesson = StrategistLesson(leaders=[], followers=trained, seed=7, root_seed=0, game=CrossingConfig())
    settings = MasterPolicyTrainConfig(handoff_followers=[candidate])
    # Building the candidate plays nothing: without trials every agent acts as itself.
    assert "members" not in candidate.follower_candidate(trained).params["first"]
    cache: dict = {}
    trials = member_trials(settings, lesson, cache)
    assert isinstance(trials["k"], HandoffTrials) and len(cache) == 1
    assert member_trials(settings, lesson, cache) == trials  # a caller's cache plays each trial once
    made = candidate.follower_candidate(trained, trials["k"], message=told.append)
    follow = made.params["first"]["members"]
    harvest = made.params["after_handoff"]["members"]
    assert len(set(follow)) == len(set(harvest)) == 1 and len(follow) == len(harvest) == 10
    assert made.params["then"] == {"run_dir": str(a)}  # the agents not handed off act as themselves
    assert made.params["after_handoff"]["run_dir"] == str(a)
    assert len(told) == 1 and f"harvester member {follow[0]}" in told[0] and f"eater member {harvest[0]}" in told[0]
    assert candidate.follower_candidate(trained, member_trials(settings, lesson)["k"]).params == made.params
    # The follower it describes is a handoff team acting with those members.
    role = make_role("follower", "handoff", made.params)
    assert role.after_policy() is not None
    # A planned lesson (no networks yet) has no trials to play.
    planned = [FollowerCandidate(name=f.name, id="reinforce", params={}) for f in trained]
    planned_lesson = StrategistLesson(leaders=[], followers=planned, seed=7, root_seed=0, game=CrossingConfig())
    assert member_trials(settings, planned_lesson) == {}
    assert "members" not in candidate.follower_candidate(planned).params["first"]


def test_a_clone_candidate_is_a_team_of_the_best_members_clones(two_teams: tuple[Path, Path]) -> None:
    a, b = two_teams
    trained = [
        FollowerCandidate(name="eater", id="reinforce", params={"run_dir": str(a)}),
        FollowerCandidate(name="harvester", id="reinforce", params={"run_dir": str(b)}),
    ]
    told: list[str] = []
    candidate = CloneCandidate(name="eater_clones", of="eater", trials=2)
    lesson = StrategistLesson(leaders=[], followers=trained, seed=7, root_seed=0, game=CrossingConfig())
    trials = member_trials(MasterPolicyTrainConfig(clone_followers=[candidate]), lesson)
    assert isinstance(trials["eater_clones"], CloneTrials)
    made = candidate.follower_candidate(trained, trials=trials["eater_clones"], message=told.append)
    scores = clone_scores(TrainedRun(run_dir=str(a)), "apples_per_agent", 2, derive_seed(7, "clones", "eater"))
    best = best_member(scores)
    assert made.id == "split"
    assert made.params["parts"] == [{"run_dir": str(a), "agents": list(range(10)), "members": [best] * 10}]
    assert told == [f"eater_clones: every agent acts as eater member {best} ({scores[best]:.2f} apples per agent "
                    "in its clones' trial)"]
    assert candidate.follower_candidate(trained, trials=CloneTrials(scores)).params == made.params
    # The follower it describes acts, agent for agent, as the chosen member's clones.
    role = make_role("follower", "split", made.params)
    obs = observations()
    np.testing.assert_array_equal(PolicyActor(role.policy(), 1.0).probs(obs),
                                  PolicyActor(clones(team_policy(a), best), 1.0).probs(obs))
    # A planned lesson (no networks yet) plans a team of the game's size without trials; bad names are refused.
    planned = [FollowerCandidate(name=f.name, id="reinforce", params={}) for f in trained]
    assert candidate.follower_candidate(planned, num_agents=4).params["parts"] == [
        {"run_dir": "(the run of eater)", "agents": [0, 1, 2, 3]}]
    with pytest.raises(ConfigError, match=r"clone follower 'x': 'cook' is not a trained follower of this pipeline; "
                                          r"trained: \['eater', 'harvester'\]"):
        CloneCandidate(name="x", of="cook").follower_candidate(trained)


def test_a_pipeline_choosing_a_team_of_clones_exports_it_and_it_evaluates_as_the_pipeline_did(
        tmp_path: Path) -> None:
    from test_teams import evaluate_json

    from ctma.teams import load_team

    config = tiny_two_follower_pipeline(
        "strategist.train.clone_followers=[{name: eaters, of: eater, trials: 2}]",
        "strategist.train.pairs=[[straight, eaters]]",
    )
    row, team_dir = run_and_export(config, tmp_path, ("straight", "eaters"), "tiny-eater-clones")
    spec = json.loads((team_dir / "team.json").read_text())
    assert ", acting as member " in spec["description"]
    member = int(spec["description"].split(", acting as member ")[1].split()[0])
    team = load_team(str(team_dir))
    exported = team.policy  # type: ignore[attr-defined]
    reference = exported.member_state_dict(0)
    assert all(torch.equal(exported.member_state_dict(a)[k], reference[k]) for a in range(10) for k in reference)
    eater = team_policy(tmp_path / "pipeline" / "steps" / "2_followers" / "eater")
    assert all(torch.equal(reference[k], eater.member_state_dict(member)[k]) for k in reference)
    evaluated = evaluate_json(tmp_path, str(team_dir), name="exported.json")
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps"):
        assert evaluated[key] == row[key]


def test_a_pipeline_choosing_a_clone_team_exports_it_and_it_evaluates_as_the_pipeline_did(tmp_path: Path) -> None:
    from test_teams import evaluate_json

    from ctma.teams import load_team

    config = tiny_two_follower_pipeline(
        "strategist.train.handoff_followers=[{name: clones, first: zone_follower, then: eater, follow_from: 5, "
        "clone_best: true, member_trials: 2}]",
        "strategist.train.pairs=[[straight, clones]]",
    )
    row, team_dir = run_and_export(config, tmp_path, ("straight", "clones"), "tiny-clones")
    spec = json.loads((team_dir / "team.json").read_text())
    assert spec["handoff"]["after_networks"]["file"] == "after.safetensors"
    assert "every agent follows as member" in spec["description"]
    team = load_team(str(team_dir))
    assert team.after_policy is not None  # type: ignore[attr-defined]
    exported = evaluate_json(tmp_path, str(team_dir), name="exported.json")
    for key in ("crossed_mean", "crossed_ci", "apples_per_agent_mean", "apples_per_agent_ci", "steps"):
        assert exported[key] == row[key]
    after_file = team_dir / "after.safetensors"
    after_file.write_bytes(after_file.read_bytes()[:-8] + b"\0" * 8)
    with pytest.raises(ConfigError, match="after.safetensors does not match the SHA-256 in team.json"):
        load_team(str(team_dir))
