"""A random policy and the built-in spinning controller over 100 episodes each of
quadftc/TrackFault-v0 (the policy sees what the loop's controller sees; control at 1 kHz so
that it flies exactly as simulate() does). Prints mean return, how many episodes were lost
(terminated: ground contact after take-off, divergence, NaN) and how many took off at all
(a random policy mostly stays on the ground, which is not a loss).

Run: python examples/gym_episode.py   (needs the `gym` extra: pip install 'quadftc[gym]')
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import quadftc.envs  # noqa: F401 - registers the ids
from quadftc.envs import BuiltinPolicy
from quadftc.simulation import C_X

EPISODES = 100


def run(policy_name: str) -> tuple[float, float, float]:
    hz = 1000.0 if policy_name == "spin" else 100.0
    env = gym.make("quadftc/TrackFault-v0", control_hz=hz, duration_s=30.0)
    policy = BuiltinPolicy(env) if policy_name == "spin" else None
    returns, survived, flew = [], 0, 0
    for ep in range(EPISODES):
        obs, info = env.reset(seed=ep)
        if policy is not None:
            policy.reset()
        total, done, lost, top = 0.0, False, False, 0.0
        while not done:
            action = policy(obs, info) if policy is not None else env.action_space.sample()
            obs, r, lost, trunc, info = env.step(action)
            total += r
            top = max(top, float(env.unwrapped.flight.st[C_X + 2]))  # true height [m]
            done = lost or trunc
        returns.append(total)
        survived += not lost
        flew += top > 0.5
    env.close()
    return float(np.mean(returns)), survived / EPISODES, flew / EPISODES


if __name__ == "__main__":
    for name in ("random", "spin"):
        mean, surv, flew = run(name)
        print(f"{name:7s} policy: mean return {mean:9.1f}, not lost {100 * surv:5.1f} %, "
              f"rose above 0.5 m {100 * flew:5.1f} % of {EPISODES} episodes")
