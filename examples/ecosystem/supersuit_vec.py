"""The Crossing as a vector env with SuperSuit: frames stacked along the channels, float observations, one
slot per agent, several games side by side."""

import numpy as np
import supersuit as ss

from ctma.games.crossing import parallel_env


def make_vec_env(num_copies: int = 2, max_cycles: int = 500, stack: int = 2, base_class="stable_baselines3"):
    env = parallel_env(max_cycles=max_cycles)  # observations: uint8 (7, 10, 20), channels first
    env = ss.frame_stack_v2(env, stack_size=stack, stack_dim=0)  # along the channels: (7 * stack, 10, 20)
    env = ss.dtype_v0(env, np.float32)  # normalize_obs_v0 needs a float observation space
    env = ss.normalize_obs_v0(env, env_min=0.0, env_max=1.0)  # observations are 0/1 already: a no-op
    vec = ss.pettingzoo_env_to_vec_env_v1(env)  # one slot per agent, in possible_agents order
    return ss.concat_vec_envs_v1(vec, num_copies, num_cpus=0, base_class=base_class)  # copies side by side


def main(steps: int = 1_000, num_copies: int = 2, max_cycles: int = 500) -> dict:
    vec = make_vec_env(num_copies, max_cycles, base_class="gymnasium")
    observations, infos = vec.reset(seed=0)
    rng = np.random.default_rng(0)
    tags = 0
    for _ in range(steps):  # each game restarts by itself when its episode ends
        actions = rng.integers(0, 8, size=vec.num_envs)
        observations, rewards, terminations, truncations, infos = vec.step(actions)
        tags += sum(info["tagged"] for info in infos)
    vec.close()
    print(f"{vec.num_envs} slots, observations {observations.shape} {observations.dtype}, {tags} tags")
    return {"num_envs": vec.num_envs, "shape": observations.shape, "tags": tags}


if __name__ == "__main__":
    main()
