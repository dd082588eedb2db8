"""Random quadrotors that are not presets, through the package's rules: healthy flights on
five paths (does the MSSC of docs/gains.md fly them?) and every motor lost at 22 s on the
paper's path 1 m up and in a hover 10 m up (does the spinning recovery keep them, RMSE after
the loss <= 0.1 m?), by thrust-to-weight ratio.

Vehicles: mass log-uniform 30 g - 5 kg, arm ~ mass^(1/3), X, '+' and stretched frames,
thrust-to-weight 1.8-5.5, motor time constants 10-80 ms, yaw drag and rotor inertia scaled
with size; a draw the vehicle checks refuse (inertia) is skipped. Noise 0.002 rad / 0.01
rad/s, gyro clipping, Luenberger observer, rate detector, instant switch (or DELAY_MS from
the isolation to the switch).

Run: python benchmarks/bench_random_vehicles.py [SEED] [N] [DELAY_MS]. Prints its figures;
not a test.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from quadftc import (
    Fault,
    HoverPath,
    Rotor,
    Scenario,
    Vehicle,
    load_path,
    simulate_batch,
)
from quadftc.studies.envelope import envelope_setting

HEALTHY_PATHS = ("paper", "circle", "figure8", "line", "waypoints")


def random_vehicle(rng: np.random.Generator, i: int) -> Vehicle:
    def u(a: float, b: float) -> float:
        return float(rng.uniform(a, b))

    m = float(np.exp(rng.uniform(np.log(0.03), np.log(5.0))))
    arm = 0.2 * (m / 1.5) ** (1 / 3) * u(0.8, 1.25)
    ixy = m * arm * arm * u(0.25, 0.6)
    inertia = (ixy * u(0.9, 1.1), ixy * u(0.9, 1.2), 2 * ixy * u(0.8, 1.1))
    tw = u(1.8, 5.5)
    wmax = u(800, 4000) * (0.5 / max(m, 0.05)) ** 0.15
    kf = tw * m * 9.81 / 4 / wmax ** 2
    km = kf * 0.06 * arm * u(0.5, 1.5)
    jr = u(0.2, 2.0) * 1e-5 * m ** (5 / 3)
    tau = u(0.01, 0.08)
    stretch = u(1.0, 1.3) if i % 4 == 1 else 1.0
    if i % 3 == 0:  # '+'
        pos = [(arm * stretch, 0.0), (0.0, arm), (-arm, 0.0), (0.0, -arm)]
        dirs = ["cw", "ccw", "cw", "ccw"]
    else:  # X, PX4 order
        a = arm / np.sqrt(2)
        pos = [(a * stretch, -a), (-a, a), (a * stretch, a), (-a, -a)]
        dirs = ["ccw", "ccw", "cw", "cw"]
    rotors = tuple(Rotor(position_m=p, direction=d) for p, d in zip(pos, dirs, strict=True))
    return Vehicle(name=f"random{i}", mass_kg=m, inertia_kg_m2=inertia, thrust_coefficient=kf,
                   drag_torque_coefficient=km, rotor_inertia_kg_m2=jr, motor_time_constant_s=tau,
                   speed_max_rad_s=wmax, rotors=rotors,  # type: ignore[arg-type]
                   translational_drag_n_s_m=(0.1 * m, 0.1 * m, 0.15 * m),
                   rotational_drag_n_m_s=(1e-3 * m,) * 3, rotor_reaction_torque=True)


def setting(v: Vehicle, path: str) -> Scenario:
    return envelope_setting(v, load_path(path))


def main(seed: int, n: int, delay_ms: int = 0) -> None:
    rng = np.random.default_rng(seed)
    vehicles = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # inertia within 5 % of the triangle bound
        for i in range(n):
            try:
                vehicles.append(random_vehicle(rng, i))
            except ValueError:
                pass
    print(f"seed {seed}: {len(vehicles)} vehicles of {n} draws")
    healthy = [setting(v, p).with_(duration=25.0) for v in vehicles for p in HEALTHY_PATHS]
    bad = []
    for s, r in zip(healthy, simulate_batch(healthy), strict=True):
        m = r.metrics
        if m["crashed"] or m["rmse_pre_fault_m"] > 0.05:
            bad.append(f"{s.plant.name}: {m['crash_reason'] or 'rmse'}")
    print(f"healthy, five paths: {len(bad)} of {len(healthy)} flights flip or RMSE > 0.05 m",
          bad)
    for where, path in (("paper's path, 1 m", None), ("hover 10 m up", HoverPath(height_m=10.0))):
        faulty = [(setting(v, "paper") if path is None else setting(v, "paper").with_(path=path))
                  .with_(faults=(Fault(k, 22.0),), duration=32.0, switch_delay=delay_ms / 1e3)
                  for v in vehicles for k in (1, 2, 3, 4)]
        lost = met = 0
        per: dict[str, list[int]] = {}
        offset = [0, 0, 0]  # flights whose spin-up tilt passes tilt_max_deg: all, lost, met
        for s, r in zip(faulty, simulate_batch(faulty), strict=True):
            m = r.metrics
            row = per.setdefault(s.plant.name, [0, 0])
            forced = s.plant.spin_up_tilt(s.faults[0].motor) > s.plant.tilt_max_deg
            offset[0] += forced
            if m["crashed"]:
                lost += 1
                row[0] += 1
                offset[1] += forced
            elif m["rmse_post_fault_m"] <= 0.1:
                met += 1
                row[1] += 1
                offset[2] += forced
        print(f"every motor lost at 22 s, switch {delay_ms} ms later, {where}: {lost} of "
              f"{len(faulty)} lost, "
              f"{len(faulty) - lost - met} survive with RMSE after > 0.1 m, {met} meet 0.1 m; "
              f"vehicles meeting it on all four motors {sum(r[1] == 4 for r in per.values())}, "
              f"losing all four {sum(r[0] == 4 for r in per.values())}")
        for lo, hi in ((0.0, 2.5), (2.5, 3.6), (3.6, np.inf)):
            names = [v.name for v in vehicles if lo <= thrust_to_weight(v) < hi]
            print(f"  T/W {lo:.1f}-{hi:.1f}: {len(names)} vehicles, "
                  f"{sum(per[n][0] == 4 for n in names)} lose all four motors, "
                  f"{sum(per[n][0] for n in names)} of {4 * len(names)} flights lost")
        print(f"  centre of mass outside the rotors left, spin-up tilt above tilt_max_deg "
              f"(Vehicle.spin_up_tilt): {offset[0]} flights, {offset[1]} lost, {offset[2]} meet "
              "0.1 m")


def thrust_to_weight(v: Vehicle) -> float:
    return v.max_thrust_n / (v.mass_kg * v.gravity_m_s2)


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:4]]
    main(args[0] if args else 1, args[1] if len(args) > 1 else 30,
         args[2] if len(args) > 2 else 0)
