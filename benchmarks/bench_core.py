"""Speed of the compiled core: ms per 50 s run (single) and runs/s (batch of 200).

Run: make bench (or python benchmarks/bench_core.py). Prints its figures;
nothing here is a test. Times exclude compilation (a warm-up run first).
"""

from __future__ import annotations

import os
import statistics
import time

from quadftc import Fault, ObserverConfig, Scenario, simulate, simulate_batch


def single(scn: Scenario, repeats: int = 15) -> tuple[float, float]:
    simulate(scn)
    walls = [simulate(scn).metrics["wall_time_s"] for _ in range(repeats)]
    return statistics.median(walls) * 1e3, min(walls) * 1e3


def main() -> None:
    print(f"quadftc core benchmark  (cores: {os.cpu_count()}, 1 kHz RK4, 50 s flights)")
    cases = {
        "AFTC, healthy 50 s flight (observer+detector+MSSC every tick)":
            Scenario(scheme="aftc", log_every=0),
        "AFTC, healthy, Luenberger observer": Scenario(
            scheme="aftc", observer=ObserverConfig(kind="luenberger"), log_every=0),
        "PID, healthy 50 s": Scenario(scheme="pid", log_every=0),
    }
    for name, scn in cases.items():
        med, best = single(scn)
        print(f"  single  {name:62s} {med:7.2f} ms median, {best:7.2f} ms best")
    base = Scenario(scheme="aftc", log_every=0)
    scns = [base.with_(seed=i, fault=Fault(0 if i % 2 else 1 + i % 4, 12.0 + (i % 30)))
            for i in range(200)]
    simulate_batch(scns[:4])
    t0 = time.perf_counter()
    res = simulate_batch(scns)
    dt = time.perf_counter() - t0
    sim_s = sum(r.metrics["sim_time_s"] for r in res)
    print(f"  batch   200 AFTC runs (half with a motor lost; lost runs end at the crash): "
          f"{len(res) / dt:7.1f} runs/s, {sim_s / dt:8.0f} simulated s per s, {dt:.2f} s wall")


if __name__ == "__main__":
    main()
