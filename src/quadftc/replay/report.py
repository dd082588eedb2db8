"""Outputs of a replay: metrics.json, a time series CSV, figures; labels; folder summaries."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._schema import InputError, finite_or_none
from ..plant.vehicle import N_ROTORS
from .core import Replay

MAX_LABELS = 100_000
SERIES_COLUMNS = ("t_s", "nu_p_rad_s2", "nu_q_rad_s2", "nu_r_rad_s2",
                  *(f"loss{k}" for k in range(1, N_ROTORS + 1)), "r1_rad", "r2_rad",
                  *(f"cmd{k}_rad_s" for k in range(1, N_ROTORS + 1)), "airborne", "active")


@dataclass(frozen=True)
class Label:
    log: str
    fault_time_s: float
    motor: int
    type: str | None = None


def read_labels(file: Path) -> dict[str, Label]:
    """A labels CSV: header log,fault_time_s,motor[,type]; one row per log."""
    try:
        with open(file, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise InputError(f"labels file {str(file)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"labels file {str(file)!r} cannot be read "
                         f"({type(e).__name__})") from None
    if len(rows) > MAX_LABELS:
        raise InputError(f"labels file {str(file)!r}: {len(rows)} rows (at most {MAX_LABELS})")
    need = {"log", "fault_time_s", "motor"}
    if not rows or not need <= set(rows[0]):
        raise InputError(f"labels file {str(file)!r}: the header must be "
                         "log,fault_time_s,motor (and optionally type)")
    out: dict[str, Label] = {}
    for i, r in enumerate(rows, start=2):
        where = f"labels file {file.name!r} line {i}"
        try:
            t = float(r["fault_time_s"])
        except (TypeError, ValueError):
            raise InputError(f"{where}: fault_time_s {r['fault_time_s']!r} is not a number"
                             ) from None
        if not math.isfinite(t) or abs(t) > 1e7:
            raise InputError(f"{where}: fault_time_s {r['fault_time_s']!r} is out of range")
        if r["motor"] not in {str(k) for k in range(1, N_ROTORS + 1)}:
            raise InputError(f"{where}: motor {r['motor']!r} must be 1-{N_ROTORS}")
        name = (r["log"] or "").strip()
        if not name:
            raise InputError(f"{where}: log is empty")
        if name in out:
            raise InputError(f"{where}: log {name!r} is labelled twice")
        out[name] = Label(name, t, int(r["motor"]), (r.get("type") or None))
    return out


def metrics(rp: Replay, label: Label | None) -> dict:
    p = rp.prepared
    m: dict = {
        "detector": rp.detector.kind,
        "loss_threshold": rp.detector.loss_threshold if rp.detector.kind == "rate" else None,
        "grid_dt_s": p.dt, "gyro_noise_rad_s": finite_or_none(p.gyro_noise_rad_s),
        "command_topic": p.command_topic, "command_instance": p.command_instance,
        "motor_channels": list(p.motor_channels) if p.motor_channels else None,
        "motor_channels_from": p.motor_channels_from,
        "log_damaged": p.log_damaged,
        "lift_over_weight": finite_or_none(rp.lift_over_weight),
        "detected": rp.detected, "detection_time_s": finite_or_none(rp.detection_time_s),
        "isolated_motor": rp.isolated_motor,
        "estimated_effectiveness": [finite_or_none(e) for e in rp.estimated_effectiveness],
        "airborne_s": float(p.airborne.sum() * p.dt),
    }
    if label is not None:
        t_det = rp.detection_time_s
        m["fault_time_s"] = label.fault_time_s
        m["fault_motor"] = label.motor
        m["false_alarm"] = bool(t_det is not None and t_det < label.fault_time_s)
        m["detection_delay_s"] = (finite_or_none(t_det - label.fault_time_s)
                                  if t_det is not None and t_det >= label.fault_time_s else None)
        m["isolation_correct"] = (rp.isolated_motor == label.motor
                                  if t_det is not None and not m["false_alarm"] else None)
    else:
        m["false_alarm"] = None  # unknown without a label
    return m


def write_series(rp: Replay, file: Path) -> None:
    p = rp.prepared
    data = np.column_stack([rp.series, p.cmd, p.airborne.astype(float),
                            p.active.astype(float)])
    np.savetxt(file, data, delimiter=",", header=",".join(SERIES_COLUMNS), comments="",
               fmt="%.9g")


def residual_figure(rp: Replay, title: str, label: Label | None):
    """Top: each motor's estimated lost fraction (and the rate detector's threshold);
    bottom: the body-rate residuals [rad/s^2]. Shaded: airborne; red: the alarm; green
    dotted: the labelled fault."""
    from .._figures import plt, styled

    t = rp.series[:, 0]
    air = t[rp.prepared.airborne]
    with styled():
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for k in range(N_ROTORS):
            top.plot(t, rp.series[:, 4 + k], label=f"motor {k + 1}")
        if rp.detector.kind == "rate":
            top.axhline(rp.detector.loss_threshold, color="k", ls="--", label="threshold")
        top.set_ylabel("estimated lost fraction")
        top.set_ylim(-0.5, 1.5)
        top.legend(loc="upper left", ncol=5)
        for k, name in enumerate("pqr"):
            bottom.plot(t, rp.series[:, 1 + k], label=f"{name}' residual")
        bottom.set_ylabel("rate residual [rad/s^2]")
        bottom.set_xlabel("time since the log's start [s]")
        bottom.legend(loc="upper left")
        for ax in (top, bottom):
            if len(air):
                ax.axvspan(air[0], air[-1], color="0.92", zorder=0)
            if rp.detection_time_s is not None:
                ax.axvline(rp.detection_time_s, color="r")
            if label is not None:
                ax.axvline(label.fault_time_s, color="g", ls=":")
        fig.suptitle(title)
    return fig


def effectiveness_figure(rp: Replay):
    """Each motor's estimated effectiveness (1 - lost fraction, shown within -0.5..1.5)."""
    from .._figures import plt, styled

    t = rp.series[:, 0]
    with styled():
        fig, ax = plt.subplots(figsize=(8, 3))
        for k in range(N_ROTORS):
            ax.plot(t, np.clip(1.0 - rp.series[:, 4 + k], -0.5, 1.5), label=f"motor {k + 1}")
        ax.set_ylabel("estimated effectiveness")
        ax.set_xlabel("time since the log's start [s]")
        ax.legend(ncol=4)
    return fig


def figures(rp: Replay, out: Path, title: str, label: Label | None) -> None:
    """residuals.png and effectiveness.png in out."""
    from .._figures import save

    save(residual_figure(rp, title, label), out / "residuals.png")
    save(effectiveness_figure(rp), out / "effectiveness.png")


def summary(rows: list[dict], labelled: bool) -> dict:
    """Delays, isolation and false alarms per flight hour over a folder's replays; the scores
    over the labelled logs only (a labels file may name some of the folder's logs)."""
    hours = sum(r["airborne_s"] for r in rows) / 3600.0
    s: dict = {"logs": len(rows), "detected": sum(bool(r["detected"]) for r in rows),
               "airborne_h": hours}
    if labelled:
        scored = [r for r in rows if r.get("fault_time_s") is not None]
        hours = sum(r["airborne_s"] for r in scored) / 3600.0
        d = [r["detection_delay_s"] for r in scored if r["detection_delay_s"] is not None]
        fa = sum(bool(r["false_alarm"]) for r in scored)
        iso = [r["isolation_correct"] for r in scored if r["isolation_correct"] is not None]
        s.update({
            "labelled_logs": len(scored),
            "false_alarms": fa,
            "false_alarms_per_flight_hour": (fa / hours) if hours > 0 else None,
            "detection_delay_s": ({"p50": float(np.percentile(d, 50)),
                                   "p95": float(np.percentile(d, 95)), "max": float(max(d))}
                                  if d else None),
            "isolation_rate": (sum(iso) / len(iso)) if iso else None,
        })
    return s


def markdown(rows: list[dict], summ: dict | None, vehicle: str, detector: str) -> str:
    """REPLAY.md: one line per log (alarm, motor, effectiveness; the score with labels) and,
    for a folder, the summary's delays, isolation and false alarms per flight hour."""
    def num(x, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    labelled = any(r.get("fault_time_s") is not None for r in rows)
    out = [f"# Replay: {len(rows)} log(s), {detector} detector, vehicle `{vehicle}`", "",
           "The logs were run through the simulation's observer, residuals and detector "
           "(docs/replay.md). The alarm time is in seconds since the ULog header's "
           "start_timestamp. The effectiveness is 1 minus the estimated lost fraction, "
           "averaged 50-150 ms after the alarm (without an alarm: at the end of the airborne "
           "part). Commands: the topic and instance the motor commands were read from, and "
           "for actuator_outputs the channels (1-based) of motors 1-4. A log marked "
           "(damaged) was corrupt: pyulog skipped what it could not read, and its figures "
           "may be wrong.", ""]
    head = "| Log | Airborne [s] | Alarm [s] | Motor |"
    rule = "|---|---|---|---|"
    if labelled:
        head += " Fault [s], motor | Delay [ms] | Verdict |"
        rule += "---|---|---|"
    out += [head + " Effectiveness 1-4 | Commands |", rule + "---|---|"]
    for r in rows:
        damaged = " (damaged)" if r.get("log_damaged") else ""
        cells = [f"`{r['log']}`{damaged}", num(r["airborne_s"], ".1f"),
                 num(r["detection_time_s"], ".3f") if r["detected"] else "no alarm",
                 num(r["isolated_motor"], "d")]
        if labelled:
            if r.get("fault_time_s") is None:
                cells += ["-", "-", "no label"]
            else:
                delay = r["detection_delay_s"]
                verdict = ("false alarm" if r["false_alarm"] else "missed" if delay is None
                           else "isolated" if r["isolation_correct"] else "wrong motor")
                cells += [f"{r['fault_time_s']:.3f}, {r['fault_motor']}",
                          num(None if delay is None else 1e3 * delay, ".1f"), verdict]
        cells.append(" / ".join(num(e, ".2f") for e in r["estimated_effectiveness"]))
        cells.append(f"{r['command_topic']} {r['command_instance']}" + (
            f": {', '.join(str(c) for c in r['motor_channels'])}" if r.get("motor_channels")
            else ""))
        out.append("| " + " | ".join(cells) + " |")
    if summ is not None:
        out += ["", f"Detected in {summ['detected']} of {summ['logs']} logs, "
                f"{summ['airborne_h'] * 60:.1f} airborne minutes."]
        if "false_alarms" in summ:
            d = summ["detection_delay_s"]
            delays = ("no fault detected after its label" if d is None else
                      f"delay after the fault p50 / p95 / max {1e3 * d['p50']:.1f} / "
                      f"{1e3 * d['p95']:.1f} / {1e3 * d['max']:.1f} ms")
            iso = summ["isolation_rate"]
            iso_text = "-" if iso is None else f"{100 * iso:.0f} %"
            fa_h = summ["false_alarms_per_flight_hour"]
            out.append(f"Labelled {summ['labelled_logs']} of {summ['logs']}: {delays}; isolation "
                       f"{iso_text}; {summ['false_alarms']} false alarm(s) ({num(fa_h, '.2f')} "
                       "per labelled flight hour).")
    return "\n".join(out) + "\n"


def write_table(rows: list[dict], file: Path) -> None:
    keys = ["log", "detected", "detection_time_s", "isolated_motor", "false_alarm",
            "fault_time_s", "fault_motor", "detection_delay_s", "isolation_correct",
            "airborne_s", *(f"effectiveness{k}" for k in range(1, N_ROTORS + 1)),
            "log_damaged"]
    with open(file, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            flat = dict(r)
            for k, e in enumerate(r["estimated_effectiveness"], start=1):
                flat[f"effectiveness{k}"] = e
            w.writerow({k: flat.get(k) for k in keys})  # csv writes None as ""

