"""PPO from Stable-Baselines3: one policy for all agents, each agent a SuperSuit vector-env slot."""

import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecMonitor
from supersuit_vec import make_vec_env  # examples/ecosystem/supersuit_vec.py, beside this file
from torch import nn


class CrossingCNN(BaseFeaturesExtractor):
    """Two 3x3 convolutions for the (channels, 10, 20) view (NatureCNN's 8x8 stride-4 kernel does not fit)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 128) -> None:
        super().__init__(observation_space, features_dim)
        channels = observation_space.shape[0]
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 16, 3, padding=1), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, *observation_space.shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.head(self.cnn(observations))


def main(total_timesteps: int = 2_000_000, n_steps: int = 128, batch_size: int = 640,
         num_copies: int = 2, max_cycles: int = 500) -> PPO:
    set_random_seed(0)  # SuperSuit's vector env has no seed(): seed numpy and torch here instead
    vec = VecMonitor(make_vec_env(num_copies, max_cycles))  # VecMonitor: episode returns for SB3's logger
    cnn = dict(features_extractor_class=CrossingCNN, features_extractor_kwargs=dict(features_dim=128))
    model = PPO("CnnPolicy", vec, n_steps=n_steps, batch_size=batch_size, learning_rate=3e-4,
                policy_kwargs=cnn, device="cpu", verbose=1)
    model.learn(total_timesteps=total_timesteps)
    vec.close()
    return model


if __name__ == "__main__":
    main()
