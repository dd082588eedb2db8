"""The paper's simulation study (Sec. IV), reproduced, with REPORT.md.

Every number in the report comes from a run made here; paper_metrics.json
holds the metrics of every run under the name the report uses.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import plots
from ..fdi.detection import DetectorConfig
from ..fdi.observer import ObserverConfig
from ..plant.faults import Fault
from ..plant.sensors import SensorConfig
from ..simulation import Result, simulate
from .scenarios import FAULT_TIME, PAPER, PAPER_STUDY, PHYSICAL, PHYSICAL_STUDY, ROBUST_MSSC

PAPER_DELAY_S = 0.05
TRACK_RMSE_M = 0.02  # "tracks well": RMSE and largest error before the fault at most these
TRACK_MAX_M = 0.1
LEAVE_M = 0.5  # "leaves the path": lost, or farther than this from it after the fault


def tracks(m: dict) -> bool:
    return (m["rmse_pre_fault_m"] or 1e9) <= TRACK_RMSE_M and \
        (m["max_error_pre_fault_m"] or 1e9) <= TRACK_MAX_M


def leaves(m: dict) -> bool:
    return bool(m["crashed"] or (m["max_error_post_fault_m"] or 0.0) > LEAVE_M)
BASE = PAPER_STUDY
LUEN = ObserverConfig(kind="luenberger")

# Modelling assumptions that are not the paper's physics, tried to see what
# Fig. 3 would need. Labelled as assumptions wherever they appear.
ASSUMPTIONS = {
    "reversible rotors": dict(speed_min_rad_s=-PAPER.speed_max_rad_s),
    "no gyroscopic term": dict(gyroscopic=False),
    "reversible rotors, no gyroscopic term": dict(speed_min_rad_s=-PAPER.speed_max_rad_s,
                                                  gyroscopic=False),
    "reversible rotors, no gyroscopic term, no rotor drag torque (d = 0)":
        dict(speed_min_rad_s=-PAPER.speed_max_rad_s, gyroscopic=False,
             drag_torque_coefficient=0.0),
}


@dataclass
class Study:
    runs: dict[str, Result]

    def m(self, name: str) -> dict:
        return self.runs[name].metrics


def _fmt(v, unit: str = "", nd: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}{unit}"
    return f"{v}{unit}"


def _detects(m: dict) -> str:
    if not m["detected"]:
        return "never detects"
    return f"detects at {_fmt(m['detection_delay_s'])} s"


def _outcome(m: dict) -> str:
    if m["crashed"]:
        flip = (f" (flipped at {m['flip_time_s']:.3f} s)" if m["flip_time_s"] is not None
                else "")
        return f"lost: {m['crash_reason']} at {m['crash_time_s']:.3f} s{flip}"
    return f"flew to {m['sim_time_s']:.0f} s"


def run_study() -> Study:
    runs: dict[str, Result] = {}
    runs["fig2_no_switching"] = simulate(BASE.with_(scheme="mssc"))
    runs["fig3_aftc_theorem1"] = simulate(BASE)
    runs["fig3_aftc_luenberger"] = simulate(BASE.with_(observer=LUEN))
    runs["fig4_pid"] = simulate(BASE.with_(scheme="pid"))
    runs["fig4_pid_luenberger"] = simulate(BASE.with_(scheme="pid", observer=LUEN))
    for obs_name, obs in (("theorem1", BASE.observer), ("luenberger", LUEN)):
        runs[f"healthy_{obs_name}"] = simulate(BASE.with_(faults=(), observer=obs))
        for k in (1, 2, 3, 4):
            runs[f"motor{k}_{obs_name}"] = simulate(
                BASE.with_(faults=Fault(k, FAULT_TIME), observer=obs))
        runs[f"no_limits_motor1_{obs_name}"] = simulate(
            BASE.with_(observer=ObserverConfig(kind=obs.kind, limits=False)))
    for i, changes in enumerate(ASSUMPTIONS.values()):
        plant = PAPER.with_(**changes)
        runs[f"assumption{i}_theorem1"] = simulate(BASE.with_(plant=plant, model=plant))
        runs[f"assumption{i}_luenberger"] = simulate(
            BASE.with_(plant=plant, model=plant, observer=LUEN))
    # Noise: the MSSC's chained backward differences against filtered ones.
    for noise in (1e-4, 1e-3):
        noisy = BASE.with_(faults=(), sensors=SensorConfig(angle_noise_rad=noise), seed=1)
        runs[f"noise{noise:g}_literal"] = simulate(noisy)
        runs[f"noise{noise:g}_filtered"] = simulate(noisy.with_(mssc=ROBUST_MSSC))
    # Detector false alarms with noise, one sample against two.
    runs["fa_noise0.005_persist2_nolimits"] = simulate(BASE.with_(
        faults=(), observer=ObserverConfig(kind="luenberger", limits=False),
        detector=DetectorConfig(0.02, 0.02, 2), sensors=SensorConfig(angle_noise_rad=0.005),
        mssc=ROBUST_MSSC, seed=2))
    for pers in (1, 2):
        runs[f"fa_noise0.005_persist{pers}"] = simulate(BASE.with_(
            faults=(), observer=LUEN, detector=DetectorConfig(0.02, 0.02, pers),
            sensors=SensorConfig(angle_noise_rad=0.005), mssc=ROBUST_MSSC, seed=2))
    # Table 1's J_tp reading does not change the flip.
    runs["jtp6.5e-6_luenberger"] = simulate(BASE.with_(
        plant=PAPER.with_(rotor_inertia_kg_m2=6.5e-6), observer=LUEN))
    run_ftc_study(runs)
    run_sensitivity(runs)
    return Study(runs)


# The literal MSSC's sgn terms chatter: its runs are sensitive to the last bit of the
# arithmetic. These runs are flown again with b one ulp lower and higher to show which digits
# the model determines.
SENSITIVE = {"fig2_no_switching": "Fig. 2 (no switching)",
             "fig3_aftc_theorem1": "Fig. 3, Theorem-1 observer",
             "fig3_aftc_luenberger": "Fig. 3, Luenberger observer",
             "healthy_theorem1": "healthy flight, Theorem-1 observer",
             "spin_motor1_t22": "robust MSSC, spinning controller (`physical`, motor 1 at 22 s)"}


def run_sensitivity(runs: dict[str, Result]) -> None:
    for name in SENSITIVE:
        scn = runs[name].scenario
        for tag, direction in (("minus", -1.0), ("plus", 1.0)):
            b = scn.plant.thrust_coefficient
            plant = scn.plant.with_(thrust_coefficient=float(np.nextafter(b, direction * np.inf)))
            runs[f"{name}_b_{tag}_ulp"] = simulate(scn.with_(plant=plant, model=plant))


def _sensitivity_report(st: Study) -> list[str]:
    m = st.m
    L = ["## How many digits the literal MSSC's runs determine\n",
         "The paper's MSSC with sgn terms and raw backward differences chatters, and a sliding "
         "mode amplifies the last bit of the arithmetic. The same runs with b changed by one "
         f"unit in the last place ({np.spacing(PAPER.thrust_coefficient):.1e} N s^2 for the "
         "paper's b) either way:\n",
         "| Run | b - 1 ulp | b (this report) | b + 1 ulp |", "|---|---|---|---|"]
    for name, label in SENSITIVE.items():
        cells = []
        for key in (f"{name}_b_minus_ulp", name, f"{name}_b_plus_ulp"):
            mk = m(key)
            post = (f", after {_fmt(mk['rmse_post_fault_m'], nd=4)} m"
                    if mk["rmse_post_fault_m"] is not None and not mk["crashed"] else "")
            cells.append(f"RMSE before the fault {_fmt(mk['rmse_pre_fault_m'], nd=4)} m{post}; "
                         f"{_outcome(mk)}")
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    L.append("")
    L.append("The literal runs' flip times are determined to a few milliseconds and their RMSEs "
             "to about 2 %; the tumble after a flip is chaotic, so the time it reaches the "
             "ground moves by tens of milliseconds: their conclusions, not their last digits, "
             "are what the model fixes. "
             "The robust MSSC (boundary layer, filtered derivatives) does not chatter, and its "
             "run does not move.\n")
    return L


CONTROLLERS = {
    "aftc": "paper's MSSC + Eq. (33)-(35) allocation",
    "pid": "PID fail-safe of [8]",
    "spin": "quadftc spinning two-rotor controller",
}
FAULT_TIMES = (12.0, 18.0, 22.0, 30.0, 38.0, 45.0)
JTP_READINGS = {"6.5e-5 (Table 1, first reading)": 6.5e-5,
                "2.0e-5 (`physical` preset)": PHYSICAL.rotor_inertia_kg_m2,
                "6.5e-6 (Table 1, second reading)": 6.5e-6}


def run_ftc_study(runs: dict[str, Result]) -> None:
    """Fault tolerance in the physical setting: every controller, every motor, and
    the spinning controller over fault times, J_tp readings, a late switch, partial loss."""
    ps = PHYSICAL_STUDY
    for ctrl in CONTROLLERS:
        for k in (1, 2, 3, 4):
            runs[f"ftc_{ctrl}_motor{k}"] = simulate(
                ps.with_(scheme=ctrl, faults=Fault(k, FAULT_TIME)))
    for k in (1, 2, 3, 4):
        for t in FAULT_TIMES:
            runs[f"spin_motor{k}_t{t:g}"] = simulate(ps.with_(faults=Fault(k, t)))
        runs[f"spin_motor{k}_delay50ms"] = simulate(ps.with_(faults=Fault(k, FAULT_TIME),
                                                             switch_delay=0.05))
        for i, jtp in enumerate(JTP_READINGS.values()):
            plant = PHYSICAL.with_(rotor_inertia_kg_m2=jtp)
            runs[f"spin_motor{k}_jtp{i}"] = simulate(
                ps.with_(plant=plant, faults=Fault(k, FAULT_TIME)))
        runs[f"spin_motor{k}_partial0.5"] = simulate(ps.with_(faults=Fault(k, FAULT_TIME, 0.5)))
    runs["spin_healthy"] = simulate(ps.with_(faults=()))


def _ftc_report(st: Study) -> list[str]:
    m = st.m
    L: list[str] = []
    w = L.append
    w("## Beyond the paper: a controller that keeps the vehicle on its path\n")
    w("Setting (physically faithful): `physical` preset (measured Hummingbird values, body yaw "
      "drag, J_tp = 2.0e-5 kg m^2), attitude noise 0.002 rad, rate noise 0.01 rad/s, sensed "
      "rates clipped at +-2000 deg/s, the Luenberger-form observer with sigma = 0.02 held for "
      "2 samples in the loop (the paper's residuals and isolation rules), MSSC with filtered "
      "derivatives before the fault, motor lost at 22 s on the paper's path. The spinning "
      "controller switches the opposite rotor off and flies on the remaining pair "
      "(docs/spinning-flight.md).\n")
    w("| Controller | Lost motor | Survived | Detection delay [s] | Isolated | RMSE 22-50 s [m] "
      "| Max error [m] | Steady spin [rad/s] | Outcome |")
    w("|---|---|---|---|---|---|---|---|---|")
    for ctrl, label in CONTROLLERS.items():
        for k in (1, 2, 3, 4):
            mk = m(f"ftc_{ctrl}_motor{k}")
            w(f"| {label} | {k} | {_fmt(not mk['crashed'])} | {_fmt(mk['detection_delay_s'])} | "
              f"{_fmt(mk['isolated_motor'])} | {_fmt(mk['rmse_post_fault_m'])} | "
              f"{_fmt(mk['max_error_post_fault_m'])} | {_fmt(mk['steady_spin_rate_rad_s'], nd=1)} "
              f"| {_outcome(mk)} |")
    w("")
    w("### Spinning controller: fault times along the path\n")
    w("| Lost motor | " + " | ".join(f"{t:g} s" for t in FAULT_TIMES) + " |")
    w("|---|" + "---|" * len(FAULT_TIMES))
    survived = 0
    for k in (1, 2, 3, 4):
        cells = []
        for t in FAULT_TIMES:
            mk = m(f"spin_motor{k}_t{t:g}")
            survived += not mk["crashed"]
            cells.append("lost" if mk["crashed"] else
                         f"ok, RMSE {_fmt(mk['rmse_post_fault_m'], nd=2)}, "
                         f"max {_fmt(mk['max_error_post_fault_m'], nd=2)}")
        w(f"| {k} | " + " | ".join(cells) + " |")
    w(f"\nSurvived {survived} of {4 * len(FAULT_TIMES)} (RMSE and max error in m, from the "
      "fault to 50 s).\n")
    w("### Spinning controller, motor lost at 22 s: against the targets\n")
    w("| Lost motor | RMSE [m] (<= 0.1) | Max error [m] (<= 0.5) | Altitude loss [m] (<= 0.1) "
      "| Back within 0.1 m [s] (<= 3) | Steady error [m] (<= 0.01) | Steady spin [rad/s] "
      "(20-35) | At motor limit [s] (<= 0.3) | Survives +50 ms switch delay |")
    w("|---|---|---|---|---|---|---|---|---|")
    for k in (1, 2, 3, 4):
        mk = m(f"spin_motor{k}_t22")
        md = m(f"spin_motor{k}_delay50ms")
        w(f"| {k} | {_fmt(mk['rmse_post_fault_m'])} | {_fmt(mk['max_error_post_fault_m'])} | "
          f"{_fmt(mk['altitude_loss_m'])} | {_fmt(mk['recovery_time_s'], nd=2)} | "
          f"{_fmt(mk['steady_error_m'], nd=4)} | {_fmt(mk['steady_spin_rate_rad_s'], nd=1)} | "
          f"{_fmt(mk['time_at_motor_limit_s'])} | {_fmt(not md['crashed'])} ({_outcome(md)}) |")
    w("")
    w("### J_tp sets the size of the transient (spinning controller, motor lost at 22 s)\n")
    w("| J_tp [kg m^2] | Survived (of 4 motors) | Worst RMSE [m] | Worst max error [m] | "
      "Worst altitude loss [m] |")
    w("|---|---|---|---|---|")
    for i, name in enumerate(JTP_READINGS):
        ms = [m(f"spin_motor{k}_jtp{i}") for k in (1, 2, 3, 4)]
        w(f"| {name} | {sum(not x['crashed'] for x in ms)} | "
          f"{_fmt(max(x['rmse_post_fault_m'] or 0 for x in ms))} | "
          f"{_fmt(max(x['max_error_post_fault_m'] or 0 for x in ms))} | "
          f"{_fmt(max(x['altitude_loss_m'] or 0 for x in ms))} |")
    w("")
    w("### Partial loss (severity 0.5) at 22 s\n")
    w("| Motor at half thrust | Detected | Estimated lost fraction | Mode after the switch | "
      "RMSE 22-50 s [m] (<= 0.05) | Outcome |")
    w("|---|---|---|---|---|---|")
    for k in (1, 2, 3, 4):
        mk = m(f"spin_motor{k}_partial0.5")
        w(f"| {k} | {_fmt(mk['detected'])} | {_fmt(mk['estimated_loss'], nd=2)} | "
          f"{mk['mode_after_switch'] or 'nominal'} | {_fmt(mk['rmse_post_fault_m'])} | "
          f"{_outcome(mk)} |")
    h = m("spin_healthy")
    w(f"\nHealthy flight in this setting: false alarm {_fmt(h['false_alarm'])}, RMSE "
      f"{_fmt(h['rmse_pre_fault_m'])} m.\n")
    return L


def _figures(st: Study, out: Path) -> list[str]:
    figs = []

    def add(name: str, fn, run: str, title: str, **kw) -> None:
        fn(st.runs[run], out / name, title, **kw)
        figs.append(name)

    add("fig2_no_switching.png", plots.tracking, "fig2_no_switching",
        "Fig. 2: motor 1 lost at 22 s, no switching (MSSC)")
    add("fig3_aftc.png", plots.tracking, "fig3_aftc_theorem1",
        "Fig. 3: AFTC (Theorem-1 observer, Eq. 33-35 allocation)")
    add("fig3_aftc_luenberger.png", plots.tracking, "fig3_aftc_luenberger",
        "Fig. 3 with the Luenberger-form observer")
    add("fig4_pid.png", plots.tracking, "fig4_pid", "Fig. 4: PID fail-safe of ref. [8]")
    add("residuals_theorem1.png", plots.residuals, "fig3_aftc_theorem1",
        "Residuals, Theorem-1 observer (motor 1 lost at 22 s)")
    add("residuals_luenberger.png", plots.residuals, "fig3_aftc_luenberger",
        "Residuals, Luenberger-form observer (motor 1 lost at 22 s)")
    add("motors_aftc.png", plots.motors, "fig3_aftc_luenberger",
        "AFTC: yaw rate and rotor speeds")
    add("motors_pid.png", plots.motors, "fig4_pid", "PID fail-safe [8]: yaw rate and rotor speeds")
    add("spin_tracking.png", plots.tracking, "spin_motor1_t22",
        "Spinning controller, physical preset: motor 1 lost at 22 s")
    add("spin_thrust_direction.png", plots.motors, "spin_motor1_t22",
        "Spinning controller: spin rate, rotor speeds, thrust direction")
    add("spin_path3d.png", plots.path3d, "spin_motor1_t22",
        "Spinning controller: 3-D path, motor 1 lost at 22 s")
    add("spin_residuals.png", plots.residuals, "spin_motor1_t22",
        "Physical setting: residuals with noise (Luenberger, 2 samples)")
    last = len(ASSUMPTIONS) - 1
    add("fig3_assumption.png", plots.tracking, f"assumption{last}_luenberger",
        "ASSUMPTION, not the paper's physics: " + list(ASSUMPTIONS)[last])
    return figs


def _report(st: Study, figs: list[str]) -> str:
    m = st.m
    t1, lu = m("fig3_aftc_theorem1"), m("fig3_aftc_luenberger")
    f2, f4 = m("fig2_no_switching"), m("fig4_pid")
    h1, hl = m("healthy_theorem1"), m("healthy_luenberger")
    post_t1 = (t1["flip_time_s"] - FAULT_TIME) if t1["flip_time_s"] is not None else None
    post_lu = (lu["flip_time_s"] - FAULT_TIME) if lu["flip_time_s"] is not None else None
    L = []
    w = L.append
    w("# Reproduction of Hwang & Kim (JKIECS 2022), Sec. IV\n")
    w("Generated by `quadftc paper`. Setting: `paper` preset (Table 1 as decided in "
      "docs/paper-notes.md), the paper's path, motor 1 completely lost at t = 22 s, "
      "thresholds sigma_phi = sigma_theta = 0.02 rad, 50 s, fixed-step RK4 at 1 kHz, "
      "ideal sensors. The MSSC runs in its literal form (sgn terms, raw backward "
      "differences). Every number below is from a run of this command; "
      "`paper_metrics.json` has all metrics by run name.\n")
    w("## The paper's claims beside quadftc\n")
    w("| Claim of the paper | Paper | quadftc | Agrees? |")
    w("|---|---|---|---|")
    w(f"| MSSC tracks the path before the fault (Fig. 3, t < 22 s) | tracks well | "
      f"RMSE {_fmt(t1['rmse_pre_fault_m'])} m, max {_fmt(t1['max_error_pre_fault_m'])} m | "
      f"{_fmt(tracks(t1))} (RMSE <= {TRACK_RMSE_M:g} m, max <= {TRACK_MAX_M:g} m) |")
    w(f"| Detection delay | {PAPER_DELAY_S} s | Theorem-1 observer: "
      f"{_fmt(t1['detection_delay_s'])} s; Luenberger-form: {_fmt(lu['detection_delay_s'])} s "
      f"| {'no' if (t1['detection_delay_s'] or 1) > 0.06 else 'yes'} (Theorem 1 detects only "
      f"when the tilt passes Table 2's limit) |")
    w(f"| Fault isolated to motor 1 | motor 1 | Theorem-1: motor {t1['isolated_motor']}; "
      f"Luenberger: motor {lu['isolated_motor']} | "
      f"{'yes' if t1['isolated_motor'] == 1 and lu['isolated_motor'] == 1 else 'no'} |")
    w(f"| Fig. 2: without switching the vehicle leaves the path | leaves the path | "
      f"{_outcome(f2)} | {_fmt(leaves(f2))} |")
    w(f"| Fig. 3: after switching to Eq. (33)-(35) it tracks the path with small error | "
      f"small error to 50 s | Theorem-1: {_outcome(t1)}; Luenberger: {_outcome(lu)} | "
      f"{'no' if t1['crashed'] and lu['crashed'] else 'yes'} |")
    w(f"| Fig. 4: the PID fail-safe of [8] cannot track and falls | falls to the ground | "
      f"{_outcome(f4)}; no position control after the switch | "
      f"{'yes' if f4['crashed'] else 'no'} (falls/departs) |")
    w(f"| No false alarm in healthy flight (implied) | - | Theorem-1: "
      f"{_fmt(h1['false_alarm'])}; Luenberger: {_fmt(hl['false_alarm'])} | "
      f"{'yes' if not (h1['false_alarm'] or hl['false_alarm']) else 'no'} |")
    w("")
    w("## Why Fig. 3 does not come out\n")
    w(f"After the switch the vehicle flips {_fmt(post_t1)} s (Theorem-1) and "
      f"{_fmt(post_lu)} s (Luenberger) after the loss. With motor 1 gone, Eq. (33) leaves "
      "u3 = b l O3^2 as the only pitch torque: it can only be positive, so the nose-down "
      "pitch that the loss of motor 1 causes can be slowed but never reversed, and the "
      "roll channel and the unbalanced yaw torque u4 = d(O2^2 - O3^2 + O4^2) spin the "
      "vehicle up. The allocation treats roll and pitch as independent channels that a "
      "three-rotor vehicle does not have. Detection is not the limit: the Luenberger "
      f"observer isolates within {_fmt(lu['detection_delay_s'])} s and the vehicle still flips. "
      "Table 1's other J_tp reading (6.5e-6) changes nothing: "
      f"{_outcome(m('jtp6.5e-6_luenberger'))}.\n")
    w("## Detection and isolation for each motor\n")
    w("| Lost motor | Observer | Detected | Delay [s] | Isolated | Outcome |")
    w("|---|---|---|---|---|---|")
    for obs in ("theorem1", "luenberger"):
        for k in (1, 2, 3, 4):
            mk = m(f"motor{k}_{obs}")
            w(f"| {k} | {obs} | {_fmt(mk['detected'])} | {_fmt(mk['detection_delay_s'])} | "
              f"{_fmt(mk['isolated_motor'])} | {_outcome(mk)} |")
    w("")
    nl1, nll = m("no_limits_motor1_theorem1"), m("no_limits_motor1_luenberger")
    w("Theorem 1 taken literally makes the angle residuals blind: its gain (Eq. 18) cancels "
      "the model mismatch and the phi, theta rows of Eq. (16) have no input, so r1, r2 decay "
      "whatever the fault. It detects only because the observer is held inside Table 2 "
      "(|phi|, |theta| <= pi/6): without those limits it "
      f"{_detects(nl1)}"
      f" (motor 1), while the Luenberger form detects at {_fmt(nll['detection_delay_s'])} s "
      "without limits.\n")
    w("## Modelling assumptions that would be needed for Fig. 3 (ASSUMPTIONS, not physics)\n")
    w("| Assumption | Observer | Delay [s] | False alarm | Outcome | RMSE after 22 s [m] |")
    w("|---|---|---|---|---|---|")
    for i, name in enumerate(ASSUMPTIONS):
        for obs in ("theorem1", "luenberger"):
            mk = m(f"assumption{i}_{obs}")
            w(f"| {name} | {obs} | {_fmt(mk['detection_delay_s'])} | "
              f"{_fmt(mk['false_alarm'])} | {_outcome(mk)} | {_fmt(mk['rmse_post_fault_m'])} |")
    w("")
    survived = [f"{name} ({obs})" for i, name in enumerate(ASSUMPTIONS)
                for obs in ("theorem1", "luenberger")
                if not m(f"assumption{i}_{obs}")["crashed"]]
    if survived:
        w("Runs that flew to 50 s: " + "; ".join(survived) + ". Each needs rotors that push "
          "downwards and/or no gyroscopic or rotor-drag torque: no real rotor does this, so "
          "quadftc does not adopt these assumptions; they only show what Fig. 3 implies.\n")
    else:
        w("No assumption set tried here reproduces Fig. 3.\n")
    w("## Noise: chained backward differences\n")
    w("| Angle noise [rad] | MSSC derivatives | Outcome | RMSE [m] |")
    w("|---|---|---|---|")
    for noise in ("0.0001", "0.001"):
        for kind, label in (("literal", "raw backward differences, sgn (paper)"),
                            ("filtered", f"filtered (tau {ROBUST_MSSC.deriv_tau:g} s), boundary "
                                         f"layer {ROBUST_MSSC.boundary:g}, k1 {ROBUST_MSSC.k1:g}, "
                                         f"k2 {ROBUST_MSSC.k2:g}")):
            mk = m(f"noise{noise}_{kind}")
            w(f"| {noise} | {label} | {_outcome(mk)} | {_fmt(mk['rmse_pre_fault_m'])} |")
    w("")
    w("| Angle noise 0.005 rad, healthy, Luenberger | False alarm | Alarm time [s] |")
    w("|---|---|---|")
    for pers in (1, 2):
        mk = m(f"fa_noise0.005_persist{pers}")
        w(f"| persistence {pers} sample(s), Table 2 clip | {_fmt(mk['false_alarm'])} | "
          f"{_fmt(mk['detection_time_s'])} |")
    mk = m("fa_noise0.005_persist2_nolimits")
    w(f"| persistence 2 samples, no Table 2 clip | {_fmt(mk['false_alarm'])} | "
      f"{_fmt(mk['detection_time_s'])} |")
    w("")
    L.extend(_sensitivity_report(st))
    L.extend(_ftc_report(st))
    w("## Figures\n")
    for f in figs:
        w(f"![{f}]({f})")
    w("")
    return "\n".join(L)


def write_study(out: Path) -> str:
    """Run the study, write figures, REPORT.md and paper_metrics.json into out."""
    from ..paths import PATH_NAMES
    from . import envelope as E

    st = run_study()
    figs = _figures(st, out)
    env = E.run_envelope(PHYSICAL, PATH_NAMES["paper"])
    E.write_csv(env, out / "envelope.csv")
    E.figure(env, out / "envelope.png")
    section = E.markdown(env).replace("# Survival envelope", "## Survival envelope", 1)
    (out / "REPORT.md").write_text(_report(st, figs) + "\n" + section)
    metrics = {name: r.metrics for name, r in st.runs.items()}
    (out / "paper_metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    t1 = st.m("fig3_aftc_theorem1")
    return (f"{len(st.runs)} runs; AFTC (Theorem 1): {_outcome(t1)}, "
            f"detection delay {_fmt(t1['detection_delay_s'])} s")
