"""examples/moonshot/moonshot.yaml: the moonshot's pipeline config (docs/moonshot.md), checked at a tiny budget."""

from __future__ import annotations

from pathlib import Path

import yaml

from ctma.config import load_config
from ctma.pipeline import Pipeline, PipelineConfig

HERE = Path(__file__).resolve().parent


def test_the_moonshot_config_trains_its_followers_in_the_harvest_sim(tmp_path: Path) -> None:
    """moonshot.yaml: the drone's harvest sim (zone parked on the goal at the paper's pace) and the
    harvest_follower culture reach the followers' training config; a tiny budget runs through step 2."""
    tiny = [f"followers.{i}.params.{key}" for i in (0, 1) for key in ("episodes=1", "steps=30", "checkpoint_every=1")]
    config = load_config(PipelineConfig, HERE / "moonshot.yaml", tiny)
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
    from ctma.roles.strategist.training import MasterPolicyTrainConfig

    settings = MasterPolicyTrainConfig.model_validate(config.strategist.train)
    for split in settings.split_followers:
        assert sorted(a for agents in split.parts.values() for a in agents) == list(range(10))
        assert set(split.parts) == {"eater", "harvester"}
    # The handoff team follows with the harvesters and eats with the eaters; a rehearsal strategist chooses.
    assert [(h.first, h.then, h.then_sees_zone, h.follow_from) for h in settings.handoff_followers] == [
        ("harvester", "eater", False, 0), ("harvester", "eater", False, 300), ("harvester", "eater", False, 150),
        ("harvester", "eater", False, 150),
    ]
    # The keepers' late calls play each phase with its best members' clones, the keepers following at 350 or
    # 400, called by leaders that lead a second time then.
    keepers = {h.name: h for h in settings.handoff_followers if h.clone_best}
    assert {name: h.keepers_until for name, h in keepers.items()} == {"keepers_clones350": 350,
                                                                      "keepers_clones400": 400}
    for step in (350, 400):
        recall = next(leader for leader in config.leaders if leader.name == f"goal_keepers{step}")
        assert (recall.params["hold_goal_until"], recall.params["recall_at"]) == (150, step)
        assert (f"goal_keepers{step}", f"keepers_clones{step}") in settings.pairs
    assert config.strategist.id == "rehearsal"
    # The late call's leader waits on the goal until the late handoff's agents are called.
    call = next(leader for leader in config.leaders if leader.name == "goal_call")
    assert call.params["hold_goal_until"] == 300
    assert ("goal_call", "late_handoff") in settings.pairs
    # The eaters train the temperature baseline's full budget (an extendable run: t0 = 1).
    full = load_config(PipelineConfig, HERE / "moonshot.yaml")
    assert next(f for f in full.followers if f.name == "eater").params["episodes"] == 3000


def test_the_library_names_none_of_the_moonshots_own_candidates() -> None:
    """The moonshot's code lives here, not in ctma/: no source of the package names a candidate this config
    defines for itself (the names it coins, like `goal_call` or `mixed2`; plain words such as `eater`, the
    paper's `T8` and the built-in role ids are others' too). The shipped team `pretrained:moonshot` is data."""
    import re

    config = yaml.safe_load((HERE / "moonshot.yaml").read_text())
    train = config["strategist"]["train"]
    named = [entry.get("name") for entry in [*config["leaders"], *config["followers"]]]
    named += [c["name"] for key in ("split_followers", "handoff_followers", "clone_followers") for c in train[key]]
    coined = sorted({name for name in named if name and name != "T8" and re.search(r"[_0-9]", name)})
    assert {"goal_call", "late_handoff", "mixed2", "eater_clones"} <= set(coined)
    package = HERE.parents[1] / "ctma"
    found = [f"{path.relative_to(package.parent)}: {name}"
             for path in sorted([*package.rglob("*.py"), *package.rglob("*.yaml")])
             for name in coined if re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", path.read_text())]
    assert not found, found
