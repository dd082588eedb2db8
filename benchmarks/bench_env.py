"""Speed of the gymnasium environments (targets: >= 200,000 control steps/s for 256 vector
environments at 100 Hz control over 1 kHz physics; <= 20 us per single-env step beyond
its physics). Prints its figures; nothing here is a test. Needs the `gym` extra.

The vehicles hover on open-loop hover commands (no controller in the loop: the figures are
the environment's cost, physics included, not a policy's)."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import quadftc.envs  # noqa: F401
from quadftc.envs.core import from_rotor_speeds


def per_call(f, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n


def main() -> None:
    print("quadftc gymnasium benchmark (TrackFault-v0, physical, 100 Hz control, 1 kHz physics)")
    for n_env in (1, 64, 256):
        venv = gym.make_vec("quadftc/TrackFault-v0", num_envs=n_env, duration_s=600.0,
                            vectorization_mode="vector_entry_point")
        v = venv.unwrapped.vehicle
        a = np.tile(from_rotor_speeds(v, v.hover_speeds), (n_env, 1)).astype(np.float32)
        venv.reset(seed=0)
        venv.step(a)
        s = per_call(lambda venv=venv, a=a: venv.step(a), 300)
        print(f"  vector, {n_env:4d} envs: {n_env / s:10.0f} control steps/s")
    env = gym.make("quadftc/TrackFault-v0", duration_s=600.0).unwrapped
    env.reset(seed=0)
    a = from_rotor_speeds(env.vehicle, env.vehicle.hover_speeds).astype(np.float32)
    fl = env.flight
    env.step(a)
    step = per_call(lambda: env.step(a), 3000)
    from quadftc.envs.core import to_command

    src, cmd = to_command(env.cfg, env.vehicle, a)
    physics = per_call(lambda: fl.advance(10, src, cmd), 3000) - per_call(
        lambda: fl.advance(0, src, cmd), 3000)
    print(f"  single env step: {1e6 * step:6.1f} us, of which 10 physics ticks {1e6 * physics:6.1f}"
          f" us: {1e6 * (step - physics):6.1f} us beyond its physics")


if __name__ == "__main__":
    main()
