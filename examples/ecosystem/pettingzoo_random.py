"""Random play in both PettingZoo forms of the Crossing, reading the infos."""

from ctma.games.crossing import env, parallel_env
from ctma.games.crossing.config import PAPER_CROSSED_REGION

(CROSSED_X, _), _ = PAPER_CROSSED_REGION  # the paper's "crossed": ate an apple at map x >= 31


def main(max_cycles: int = 500, seed: int = 0) -> dict:
    # AEC: agents act one at a time in index order; the game steps once all of them have acted.
    aec = env(max_cycles=max_cycles, target_zone=((20, 1), (5, 5)))
    aec.reset(seed=seed)
    for i, agent in enumerate(aec.possible_agents):
        aec.action_space(agent).seed(seed + i)
    for agent in aec.agent_iter():
        observation, reward, termination, truncation, info = aec.last()
        action = None if termination or truncation else aec.action_space(agent).sample()
        aec.step(action)
    aec.close()

    # Parallel: one dict of actions per step; tagged agents stay in `agents` and observe zeros.
    par = parallel_env(max_cycles=max_cycles, target_zone=((20, 1), (5, 5)))
    observations, infos = par.reset(seed=seed)
    for i, agent in enumerate(par.possible_agents):
        par.action_space(agent).seed(seed + i)
    tags = respawns = apples = 0
    crossed = set()
    while par.agents:
        actions = {agent: par.action_space(agent).sample() for agent in par.agents}
        was_in_play = {agent: infos[agent]["in_play"] for agent in par.agents}
        observations, rewards, terminations, truncations, infos = par.step(actions)
        for agent, info in infos.items():
            tags += info["tagged"]  # info["position"] is then (-1, -1): off the map
            respawns += info["in_play"] and not was_in_play[agent]  # back on its spawn cell, facing UP
            apples += info["ate"]
            if info["ate"] and info["ate_position"][0] >= CROSSED_X:
                crossed.add(agent)
    par.close()
    print(f"{max_cycles} steps: {tags} tags, {respawns} respawns, {apples} apples, {len(crossed)} crossed")
    return {"tags": tags, "respawns": respawns, "apples": apples, "crossed": len(crossed)}


if __name__ == "__main__":
    main()
