"""A random policy and the cooperative baseline, a few episodes each, through the
PettingZoo environment of the paper's scenario; prints each episode's return (the team's
sum of the "paper" reward) and what it found.

    python docs/examples/env_baselines.py
"""

from __future__ import annotations

import numpy as np

from sim_bridge import env as search_env

EPISODES = 3


def random_policy(rng: np.random.Generator):
    """A uniformly random viable move for every live agent, from its action mask."""
    def act(par: search_env.SearchParallelEnv, obs: dict) -> dict[str, int]:
        return {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in par.agents}
    return act


def cooperative_policy():
    """The paper's cooperative planner, acting through the environment."""
    baseline = search_env.Baseline("cooperative")
    return lambda par, obs: baseline(par)


def play(name: str, policy, seed: int = 0) -> None:
    par = search_env.parallel_env()  # preset "paper": 5 UAVs, 20x20 cells, T_f = 250
    for episode in range(EPISODES):
        obs, _ = par.reset(seed=seed) if episode == 0 else par.reset()  # runs 0, 1, 2
        total = 0.0
        while par.agents:
            obs, rewards, terminations, truncations, infos = par.step(policy(par, obs))
            total += sum(rewards.values())
        m = par.metrics()  # true/false use the truth: for evaluation, never observed
        print(f"{name:>11}  episode {par.episode}: return {total:7.2f}  found {m['found']:2d} "
              f"(true {m['true']:2d})  U {m['uncertainty']:.3f}  alive {m['alive']}")


if __name__ == "__main__":
    play("random", random_policy(np.random.default_rng(0)))
    play("cooperative", cooperative_policy())
