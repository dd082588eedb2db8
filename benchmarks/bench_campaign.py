"""Campaign throughput: 1,000 flights of 50 s on this machine's cores and on a local
Dask cluster (2 workers x 1 thread, loopback). Prints its figures; not a test.

Run: python benchmarks/bench_campaign.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import pandas as pd
from distributed import LocalCluster

from quadftc.studies.campaign import parse_spec, run_campaign

SPEC = """
[campaign]
name = "throughput"
seed = 5
duration_s = 50.0
healthy_runs = 500
faulty_runs = 500
chunk_size = 100

[uncertainty]
mass = 0.02
inertia = 0.05

[sensors]
angle_noise_rad = 0.002
rate_noise_rad_s = 0.01

[wind]
mean_speed_m_s = [0.0, 3.0]
turbulence = "light"

[[pairs]]
name = "luenberger / spin"
controller = "spin"
observer = "luenberger"
observer_limits = false
persistence = 2
confirm_loss = 0.3
robust_mssc = true
"""


def timed(fn) -> tuple[float, pd.DataFrame]:
    t0 = time.perf_counter()
    df = fn()
    return time.perf_counter() - t0, df


def main() -> None:
    spec = parse_spec(SPEC)
    with tempfile.TemporaryDirectory() as tmp:
        warm = parse_spec(SPEC.replace("healthy_runs = 500", "healthy_runs = 2")
                          .replace("faulty_runs = 500", "faulty_runs = 2"))
        run_campaign(warm, Path(tmp) / "warm")  # load the compiled core once
        t_local, local = timed(lambda: run_campaign(spec, Path(tmp) / "local"))
        print(f"local cores : 1000 flights x 50 s in {t_local:6.1f} s "
              f"({1000 / t_local:5.1f} flights/s)")
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            addr = cluster.scheduler_address
            run_campaign(warm, Path(tmp) / "warm-dask", scheduler=addr)  # workers load the core
            t_dask, remote = timed(lambda: run_campaign(spec, Path(tmp) / "dask", scheduler=addr))
        print(f"Dask (local): 1000 flights x 50 s in {t_dask:6.1f} s "
              f"({1000 / t_dask:5.1f} flights/s), overhead {100 * (t_dask / t_local - 1):+.0f} %")
        same = local.drop(columns=["spec_digest"]).equals(remote.drop(columns=["spec_digest"]))
        print(f"identical result tables: {same}")


if __name__ == "__main__":
    main()
