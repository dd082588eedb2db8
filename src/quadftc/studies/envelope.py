"""The survival envelope: fault-to-switch latency against the fault time, per motor.

Every flight is the fault-tolerance study's setting on the chosen vehicle (noise 0.002 rad
and 0.01 rad/s, gyro clipped at +-2000 deg/s, the rate detector, the spinning controller,
gains by the vehicle's rules) with a complete loss of one motor at one time along the path;
the switch to the spinning controller is held back by `switch_delay`, so the latency from
the fault to the switch is the detection delay (1-3 ms) plus it. A flight survives if it
does not reach the ground, diverge or turn NaN before its end, FLY_ON_S after the fault.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._schema import InputError, finite_or_none
from ..control.gains import detector_for, mssc_for, observer_for
from ..fdi.detection import DetectorConfig
from ..fdi.observer import ObserverConfig
from ..paths import PathSpec as RefPath
from ..plant.faults import Fault
from ..plant.sensors import SensorConfig
from ..plant.vehicle import N_ROTORS, TIP_LATENCY_S, Vehicle
from ..simulation import Scenario, simulate_batch

FLY_ON_S = 10.0  # each flight ends this long after the fault [s]
DEFAULT_LATENCIES_S = tuple(round(0.025 * i, 3) for i in range(13))  # 0-300 ms
DEFAULT_FAULT_TIMES_S = (12.0, 22.0, 32.0, 42.0)  # along the path (the paper's at 22 s)
MAX_FLIGHTS = 20_000
SENSORS = SensorConfig(angle_noise_rad=0.002, rate_noise_rad_s=0.01, gyro_range_deg_s=2000.0)
COLUMNS = ("motor", "fault_time_s", "switch_delay_s", "latency_s", "survived", "crash_reason",
           "flip_time_s", "max_tilt_deg", "altitude_loss_m", "rmse_post_fault_m",
           "detection_delay_s", "isolated_motor")


@dataclass(frozen=True)
class Envelope:
    vehicle: Vehicle
    path: RefPath
    rows: list[dict]

    def largest_survived(self, motor: int) -> tuple[float | None, float | None]:
        """largest_survived(self.rows, motor)."""
        return largest_survived(self.rows, motor)

    @property
    def motors(self) -> list[int]:
        """The motors (1-4) the rows cover, ascending."""
        return sorted({r["motor"] for r in self.rows})


def largest_survived(rows: list[dict], motor: int) -> tuple[float | None, float | None]:
    """(L_all, L_any) [s]: the largest switch delay up to which every flight of `motor`
    survived at every fault time, and the largest any flight survived (None: none)."""
    mine = [r for r in rows if r["motor"] == motor]
    delays = sorted({r["switch_delay_s"] for r in mine})
    l_all = None
    for d in delays:
        if all(r["survived"] for r in mine if r["switch_delay_s"] == d):
            l_all = d
        else:
            break
    ok = [r["switch_delay_s"] for r in mine if r["survived"]]
    return l_all, (max(ok) if ok else None)


def envelope_setting(v: Vehicle, path: RefPath, seed: int = 1) -> Scenario:
    """The envelope's flight without its fault: the spinning scheme, SENSORS, the Luenberger
    observer and rate detector of the vehicle's rules, the rules' robust MSSC, no log."""
    return Scenario(
        plant=v, sensors=SENSORS, scheme="spin", path=path, log_every=0, seed=seed,
        observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
        detector=detector_for(v, "rate", SENSORS.rate_noise_rad_s, Scenario().dt,
                              DetectorConfig()),
        mssc=mssc_for(v, robust=True))


def envelope_scenarios(v: Vehicle, path: RefPath, latencies: Sequence[float],
                       times: Sequence[float], motors: Sequence[int] = (1, 2, 3, 4),
                       seed: int = 1) -> list[Scenario]:
    n = len(latencies) * len(times) * len(motors)
    if n == 0 or n > MAX_FLIGHTS:
        raise InputError(f"envelope: {n} flights (1 to {MAX_FLIGHTS})")
    base = envelope_setting(v, path, seed)
    return [base.with_(faults=(Fault(k, t),), switch_delay=d, duration=t + FLY_ON_S)
            for k in motors for t in times for d in latencies]


def run_envelope(v: Vehicle, path: RefPath, latencies: Sequence[float] = DEFAULT_LATENCIES_S,
                 times: Sequence[float] | None = None, motors: Sequence[int] = (1, 2, 3, 4),
                 progress: Callable[[int], None] | None = None, chunk: int = 64) -> Envelope:
    """Fly the envelope (in batches of `chunk`; progress(n) after each)."""
    if times is None:
        times = DEFAULT_FAULT_TIMES_S
    if any(not 1 <= k <= N_ROTORS for k in motors):
        raise InputError(f"envelope: motors must be 1-{N_ROTORS}, got {list(motors)}")
    scns = envelope_scenarios(v, path, latencies, times, motors)
    rows = []
    for i in range(0, len(scns), chunk):
        part = scns[i:i + chunk]
        for scn, res in zip(part, simulate_batch(part), strict=True):
            m = res.metrics
            f = scn.faults[0]
            switch = m["switch_time_s"]
            rows.append({
                "motor": f.motor, "fault_time_s": f.at, "switch_delay_s": scn.switch_delay,
                "latency_s": finite_or_none(switch - f.at) if switch is not None else None,
                "survived": not m["crashed"], "crash_reason": m["crash_reason"],
                "flip_time_s": m["flip_time_s"], "max_tilt_deg": finite_or_none(m["max_tilt_deg"]),
                "altitude_loss_m": finite_or_none(m["altitude_loss_m"]),
                "rmse_post_fault_m": finite_or_none(m["rmse_post_fault_m"]),
                "detection_delay_s": m["detection_delay_s"],
                "isolated_motor": m["isolated_motor"]})
        if progress is not None:
            progress(len(part))
    return Envelope(v, path, rows)


def write_csv(env: Envelope, file: Path) -> None:
    with open(file, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in env.rows:
            w.writerow({k: r[k] for k in COLUMNS})  # csv writes None as ""


def ms_text(x: float | None) -> str:
    """A delay [s] as whole milliseconds, or "none"."""
    return "none" if x is None else f"{1e3 * x:.0f} ms"


def _nominal_text(env: Envelope) -> str:
    tau = envelope_setting(env.vehicle, env.path).mssc.incremental_tau
    if tau > 0.0:
        return (f"Until the switch the MSSC flies in its incremental form (low-pass "
                f"{1e3 * tau:.1f} ms) with the yaw input given up first "
                "(docs/spinning-flight.md, section 3).")
    return "Until the switch the MSSC flies as written."


def markdown(env: Envelope, figure: str | None = "envelope.png") -> str:
    """ENVELOPE.md: the setting, the largest latency survived per motor, the grid."""
    rows = env.rows
    times = sorted({r["fault_time_s"] for r in rows})
    delays = sorted({r["switch_delay_s"] for r in rows})
    det = [r["detection_delay_s"] for r in rows if r["detection_delay_s"] is not None]
    L = [f"# Survival envelope: `{env.vehicle.name}` on path `{env.path.label}`\n",
         "Complete loss of one motor; the spinning controller takes over `switch delay` after "
         "the rate detector isolates it (detection "
         + ((f"{1e3 * min(det):.1f}-{1e3 * max(det):.1f} ms after the fault"
             if max(det) > min(det) else f"{1e3 * min(det):.1f} ms after the fault")
            if det else "never")
         + f"). Noise 0.002 rad / 0.01 rad/s, gyro clipped at +-2000 deg/s; each flight runs "
         f"{FLY_ON_S:g} s past the fault; lost = ground contact, divergence or NaN "
         f"(a flip alone is not). {len(rows)} flights. " + _nominal_text(env) + "\n",
         "| Motor | Largest switch delay survived at every fault time | Largest survived at "
         "any | Survived (of flights) | Tip before the switch |", "|---|---|---|---|---|"]
    for k in env.motors:
        l_all, l_any = env.largest_survived(k)
        mine = [r for r in rows if r["motor"] == k]
        a, tilt, rate = env.vehicle.loss_tip(k)
        L.append(f"| {k} | {ms_text(l_all)} | {ms_text(l_any)} | "
                 f"{sum(r['survived'] for r in mine)} of {len(mine)} | {a:.0f} rad/s^2 "
                 f"({tilt:.0f} deg, {rate:.1f} rad/s at {1e3 * TIP_LATENCY_S:.0f} ms) |")
    L.append("")
    L.append("Tip before the switch: how fast the loss tips the vehicle while nothing answers it "
             "(`Vehicle.loss_tilt_acceleration`), and the tilt and rate that leaves.")
    L.append("")
    for k in env.motors:
        d, _ = env.vehicle.loss_offset(k)
        if d > 0.0:
            L.append(f"Motor {k}: the centre of mass is {1e3 * d:.1f} mm outside the rotors "
                     f"left, a torque no thrust cancels until the spin turns the body: a tilt "
                     f"of order {env.vehicle.spin_up_tilt(k):.0f} deg during the spin-up "
                     "whatever the latency (`Vehicle.spin_up_tilt`; docs/spinning-flight.md, "
                     "section 5).\n")
    L.append("Survivors per switch delay (all motors and fault times):\n")
    L.append("| Switch delay | " + " | ".join(f"{1e3 * d:.0f} ms" for d in delays) + " |")
    L.append("|---|" + "---|" * len(delays))
    n_per = len(rows) // max(1, len(delays))
    L.append("| Survived | " + " | ".join(
        f"{sum(r['survived'] for r in rows if r['switch_delay_s'] == d)}/{n_per}"
        for d in delays) + " |")
    L.append("")
    blind = sum(1 for r in rows if not r["survived"] and r["detection_delay_s"] is None)
    if blind:
        L.append(f"**{blind} of {len(rows)} flights were lost with their fault never "
                 "detected**, most likely before it (the healthy vehicle cannot fly this path "
                 "in this setting): their cells say nothing about latency.\n")
    L.append("Fault times [s]: " + ", ".join(f"{t:g}" for t in times) + ". The table of "
             "every flight is envelope.csv.\n")
    if figure:
        L.append(f"![envelope]({figure})\n")
    return "\n".join(L)


def survival_grid(env: Envelope, motor: int) -> np.ndarray:
    """(fault times x switch delays), both ascending: 1 survived, 0 lost, NaN not flown."""
    times = sorted({r["fault_time_s"] for r in env.rows})
    delays = sorted({r["switch_delay_s"] for r in env.rows})
    grid = np.full((len(times), len(delays)), np.nan)
    for r in env.rows:
        if r["motor"] == motor:
            grid[times.index(r["fault_time_s"]), delays.index(r["switch_delay_s"])] = (
                1.0 if r["survived"] else 0.0)
    return grid


def envelope_figure(env: Envelope):
    """One heat map per motor: fault time against switch delay [ms], green survived."""
    from .._figures import plt, styled

    motors = env.motors
    times = sorted({r["fault_time_s"] for r in env.rows})
    delays = sorted({r["switch_delay_s"] for r in env.rows})
    half = 500.0 * (delays[1] - delays[0]) if len(delays) > 1 else 12.5  # half a cell [ms]
    with styled():
        fig, axes = plt.subplots(1, len(motors), figsize=(3.2 * len(motors), 3.2),
                                 sharey=True, squeeze=False)
        for ax, k in zip(axes[0], motors, strict=True):
            ax.imshow(survival_grid(env, k), origin="lower", aspect="auto", cmap="RdYlGn",
                      vmin=0, vmax=1, extent=(1e3 * delays[0] - half, 1e3 * delays[-1] + half,
                                              -0.5, len(times) - 0.5))
            ax.set_title(f"motor {k}")
            ax.set_xlabel("switch delay [ms]")
            ax.set_yticks(range(len(times)), [f"{t:g}" for t in times])
        axes[0][0].set_ylabel("fault time [s]")
        fig.suptitle(f"{env.vehicle.name}, path {env.path.label}: survived (green) or lost "
                     "(red)")
    return fig


def figure(env: Envelope, file: Path) -> None:
    """envelope_figure as a PNG."""
    from .._figures import save

    save(envelope_figure(env), file)
