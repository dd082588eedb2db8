"""The rate detector on every preset: false alarms over healthy flights, delay and isolation
over flights with a motor off (noise 0.002 rad / 0.01 rad/s, gyro bias 0.001 rad/s, light
gusts 0-3 m/s, 2-5 % parameter uncertainty, 50 s on the paper's path, fault at 12-45 s).

Run: python benchmarks/bench_detection.py [N] [cut] (N flights per vehicle, half healthy;
default 2000; `cut`: the motor stuck at speed 0 instead, spinning down with its lag, as PX4's
`failure motor off` does). Prints its figures; nothing here is a test.
"""

from __future__ import annotations

import sys

import numpy as np

from quadftc import Fault, SensorConfig, Uncertainty, WindConfig, preset, simulate_batch
from quadftc.control.gains import mssc_gains, observer_gains, rate_detector
from quadftc.studies.scenarios import PHYSICAL_STUDY

SENSORS = SensorConfig(angle_noise_rad=0.002, rate_noise_rad_s=0.01, gyro_bias_rad_s=0.001,
                       gyro_range_deg_s=2000.0)
UNC = Uncertainty(mass=0.02, inertia=0.05, thrust_factor=0.03, drag_factor=0.05,
                  motor_time_constant=0.05)


def flights(name: str, n: int, cut: bool = False):
    v = preset(name)
    det = rate_detector(v, SENSORS.rate_noise_rad_s, 1e-3)
    out = []
    for i in range(n):
        rng = np.random.default_rng([7, i])
        wind = WindConfig(mean_speed_m_s=float(rng.uniform(0, 3)),
                          mean_direction_rad=float(rng.uniform(0, 2 * np.pi)),
                          turbulence="light")
        motor, at = int(rng.integers(1, 5)), float(rng.uniform(12, 45))
        fault = (Fault(motor, at, type="stuck", speed=0.0) if cut
                 else Fault(motor, at, type="off"),)
        out.append(PHYSICAL_STUDY.with_(
            plant=UNC.sample(v, rng), model=v, sensors=SENSORS, mssc=mssc_gains(v),
            observer=observer_gains(v, PHYSICAL_STUDY.observer), detector=det, wind=wind,
            seed=i, faults=() if i % 2 == 0 else fault, log_every=0))
    return det, out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    cut = len(sys.argv) > 2 and sys.argv[2] == "cut"
    print(f"rate detector, {n // 2} healthy and {n - n // 2} faulty flights per vehicle, "
          f"{'motor stuck at 0' if cut else 'motor off'}")
    for name in ("physical", "x450", "crazyflie", "x500"):
        det, scns = flights(name, n, cut)
        res = simulate_batch(scns)
        healthy = [r.metrics for r in res if not r.scenario.faults]
        faulty = [r.metrics for r in res if r.scenario.faults]
        d = np.array([m["detection_delay_s"] for m in faulty
                      if m["detection_delay_s"] is not None]) * 1e3
        iso = sum(bool(m["isolation_correct"]) for m in faulty)
        print(f"  {name:9s} threshold {det.loss_threshold:.3f}: false alarms "
              f"{sum(m['false_alarm'] for m in healthy)} of {len(healthy)}; detected "
              f"{len(d)} of {len(faulty)}, delay p50 {np.percentile(d, 50):.1f} p95 "
              f"{np.percentile(d, 95):.1f} max {d.max():.1f} ms; isolated {iso}")


if __name__ == "__main__":
    main()
