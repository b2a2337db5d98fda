"""Leaders: who moves a team's target zone, and how a leader learns to (CTMA step 3).

In the Crossing the leader is a drone hovering over the team's 5x5 target zone: it decides where the zone is
before every step, and its followers (any :data:`~ctma.roles.base.Actor`) were trained to gather inside it.
One room per concern:

* :mod:`~ctma.roles.leaders.base` — :class:`LeaderBase`, the grid leader every built-in one derives from
  (it implements the :class:`~ctma.roles.base.Leader` interface's ``prepare`` hook: the goal and the map),
  :class:`LeaderConfig`, the map a leader knows (:class:`LeaderMap`), and :class:`NoLeader` (``"none"``, the
  baseline).
* :mod:`~ctma.roles.leaders.trajectory` — :class:`TrajectoryLeader` (``"trajectory"``, ``"paper-T1"``
  .. ``"paper-T8"``, ``"goal-straight"``, ``"goal-east-then-south"``, ``"goal-south-then-east"``): a segment
  zone schedule (:mod:`ctma.sims.zones`: where, how long, whom it waits for), open loop unless a segment waits.
* :mod:`~ctma.roles.leaders.feedback` — :class:`FeedbackLeader` (``"feedback"``): closed loop, the learned
  leader, and :func:`train_feedback_leader` (the cross-entropy method); its parameters in
  :mod:`~ctma.roles.leaders.feedback_config`, its search's settings in :mod:`~ctma.roles.leaders.cem_settings`.
* :mod:`~ctma.roles.leaders.drone` — :class:`DroneLeader` (``"drone"``): an MLP picks N/E/S/W/stay, and
  :func:`train_drone_leader` (REINFORCE).
* :mod:`~ctma.roles.leaders.training` — the learners gathered (each in a leader sim with the followers frozen,
  :func:`~ctma.roles.leaders.leader_sim.leader_sim`).

Route planning lives in :mod:`ctma.sims.paths` and leader evaluation in :mod:`ctma.eval.leader`; both are
re-exported here. The leader's dilemma is the paper's open problem: reach the rich pile fast, yet keep the
majority of the team with the zone so that it crosses over. :class:`LeaderScore` turns an episode into one
number that weighs both (agents crossed, apples per agent, how early the majority crossed).
"""

from __future__ import annotations

from ctma.eval.leader import (
    FollowerFactory,
    FollowerSource,
    LeaderRollout,
    LeaderScore,
    evaluate_leader,
    follower_for,
    followers_with_zone,
    rollout_leader,
)
from ctma.roles.base import Leader
from ctma.roles.leaders.base import (
    STATE_FORMAT,
    LeaderBase,
    LeaderConfig,
    LeaderMap,
    NoLeader,
)
from ctma.roles.leaders.drone import DRONE_ACTION_NAMES, DroneLeader, DroneLeaderConfig, DroneNet
from ctma.roles.leaders.feedback import FeedbackLeader, FeedbackLeaderConfig
from ctma.roles.leaders.training import (
    CEMConfig,
    CEMResult,
    DroneTrainConfig,
    DroneTrainResult,
    train_drone_leader,
    train_feedback_leader,
)
from ctma.roles.leaders.trajectory import TrajectoryLeader, TrajectoryLeaderConfig, legacy_segments, segment_params
from ctma.sims.paths import (
    PATH_SHAPES,
    PathShape,
    Route,
    line_cells,
    plan_path,
    plan_route,
    shape_via,
    waypoints_every,
)

__all__ = [
    "CEMConfig",
    "CEMResult",
    "DRONE_ACTION_NAMES",
    "DroneLeader",
    "DroneLeaderConfig",
    "DroneNet",
    "DroneTrainConfig",
    "DroneTrainResult",
    "FeedbackLeader",
    "FeedbackLeaderConfig",
    "FollowerFactory",
    "FollowerSource",
    "Leader",
    "LeaderBase",
    "LeaderConfig",
    "LeaderMap",
    "LeaderRollout",
    "LeaderScore",
    "NoLeader",
    "PATH_SHAPES",
    "PathShape",
    "Route",
    "STATE_FORMAT",
    "TrajectoryLeader",
    "TrajectoryLeaderConfig",
    "evaluate_leader",
    "follower_for",
    "followers_with_zone",
    "legacy_segments",
    "line_cells",
    "plan_path",
    "plan_route",
    "rollout_leader",
    "segment_params",
    "shape_via",
    "train_drone_leader",
    "train_feedback_leader",
    "waypoints_every",
]
from ctma.roles.leaders import segment_policy as _segment_policy  # noqa: E402,F401  (registers 'segment-policy')
