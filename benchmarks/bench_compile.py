"""Compile time from a cold numba cache: the first single run, batch, environment and vector
environment step, each timed, in a fresh cache directory (nothing of the project's cache is
used or changed).

Run: python benchmarks/bench_compile.py (about 1.5 min on two cores). Prints seconds per
first call; the loop is compiled once for all four (test_envs checks the one
specialisation), so the first line carries most of the total.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

if "numba" in sys.modules:
    raise SystemExit("run as a script: numba must not be imported before the cache is set")
_CACHE = tempfile.TemporaryDirectory(prefix="quadftc-cold-")
os.environ["NUMBA_CACHE_DIR"] = _CACHE.name


def _timed(label: str, fn) -> float:
    t = time.perf_counter()
    fn()
    dt = time.perf_counter() - t
    print(f"{label:<28s} {dt:6.1f} s")
    return dt


def main() -> None:
    from quadftc import simulate, simulate_batch
    from quadftc.studies.scenarios import PHYSICAL_STUDY

    scn = PHYSICAL_STUDY.with_(duration=0.5, faults=())
    total = _timed("single run (simulate)", lambda: simulate(scn))
    total += _timed("batch (simulate_batch)",
                    lambda: simulate_batch([scn.with_(seed=s) for s in range(2)]))
    try:
        import gymnasium as gym

        import quadftc.envs
    except ImportError:
        print("gymnasium not installed: environments skipped")
    else:
        def env_steps():
            env = gym.make("quadftc/HoverFault-v0")
            env.reset(seed=1)
            for _ in range(3):
                env.step(env.action_space.sample())

        def vector_steps():
            venv = quadftc.envs.FaultVectorEnv(num_envs=2)
            venv.reset(seed=1)
            for _ in range(3):
                venv.step(venv.action_space.sample())

        total += _timed("environment (3 steps)", env_steps)
        total += _timed("vector environment (3 steps)", vector_steps)
    print(f"{'total':<28s} {total:6.1f} s")


if __name__ == "__main__":
    main()
