"""Independent PPO with TorchRL: a CNN actor and critic shared by all agents, each acting on its own view."""

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import PettingZooWrapper
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from ctma.games.crossing import parallel_env


class CrossingNet(nn.Module):
    """(..., 7, 10, 20) uint8 observations -> (..., outputs), any leading (batch, agent) dims."""

    def __init__(self, outputs: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(7, 16, 3, padding=1), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten(), nn.Linear(32 * 5 * 10, 64), nn.ReLU(), nn.Linear(64, outputs),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        lead = obs.shape[:-3]
        return self.body(obs.reshape(-1, *obs.shape[-3:]).float()).reshape(*lead, -1)


def main(total_frames: int = 200_000, frames_per_batch: int = 2_000, max_cycles: int = 500) -> dict:
    torch.manual_seed(0)
    env = PettingZooWrapper(env=parallel_env(max_cycles=max_cycles), categorical_actions=True, seed=0)
    obs_key, action_key = ("agent", "observation"), env.action_key  # all agents in one group, "agent"
    actor = ProbabilisticActor(
        TensorDictModule(CrossingNet(8), in_keys=[obs_key], out_keys=[("agent", "logits")]),
        in_keys=[("agent", "logits")], out_keys=[action_key],
        distribution_class=torch.distributions.Categorical, return_log_prob=True,
    )
    critic = TensorDictModule(CrossingNet(1), in_keys=[obs_key], out_keys=[("agent", "state_value")])
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01, normalize_advantage=False)
    loss.set_keys(reward=env.reward_key, action=action_key, value=("agent", "state_value"),
                  done=("agent", "done"), terminated=("agent", "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)
    collector = Collector(env, actor, frames_per_batch=frames_per_batch, total_frames=total_frames)

    frames = 0
    for batch in collector:
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)
        for _ in range(4):  # epochs over the batch, in 4 minibatches
            for minibatch in batch.reshape(-1)[torch.randperm(batch.numel())].split(batch.numel() // 4):
                terms = loss(minibatch)
                total = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
                optimizer.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optimizer.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        apples = int(batch["next", "agent", "info", "ate"].sum())
        print(f"frames {frames:>7}  apples eaten in the batch {apples}")
    collector.shutdown()
    return {"frames": frames, "last_batch_apples": apples}


if __name__ == "__main__":
    main()
