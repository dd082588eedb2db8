"""Speed of the compiled core: ms per 50 s run (single) and runs/s (batch of 200).

Run: make bench (or python benchmarks/bench_core.py). Prints its figures;
nothing here is a test. Times exclude compilation (a warm-up run first).
"""

from __future__ import annotations

import os
import statistics
import time

from quadftc import Fault, ObserverConfig, Scenario, simulate, simulate_batch
from quadftc.studies.scenarios import PHYSICAL_STUDY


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
        "spin, physical, noise, motor 1 lost at 22 s (flies 50 s)":
            PHYSICAL_STUDY.with_(log_every=0),
    }
    for name, scn in cases.items():
        med, best = single(scn)
        print(f"  single  {name:62s} {med:7.2f} ms median, {best:7.2f} ms best")
    batches = {
        "200 healthy AFTC 50 s runs": [Scenario(scheme="aftc", log_every=0, seed=i)
                                       for i in range(200)],
        "200 spin runs, physical, noise, random motor lost at 12-45 s":
            [PHYSICAL_STUDY.with_(seed=i, log_every=0, faults=Fault(1 + i % 4, 12.0 + (i % 34)))
             for i in range(200)],
    }
    for name, scns in batches.items():
        simulate_batch(scns[:2])
        t0 = time.perf_counter()
        res = simulate_batch(scns)
        dt = time.perf_counter() - t0
        sim_s = sum(r.metrics["sim_time_s"] for r in res)
        lost = sum(r.metrics["crashed"] for r in res)
        print(f"  batch   {name:62s} {len(res) / dt:7.1f} runs/s ({sim_s / dt:6.0f} sim-s/s, "
              f"{dt:.2f} s wall, {lost} crashed)")


if __name__ == "__main__":
    main()
