"""A path as a complete path file (TOML) with what it asks of a vehicle (`quadftc path`)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from .._schema import InputError
from ..plant.vehicle import Vehicle
from . import (
    CHECK_HZ,
    PIECE_SAMPLES,
    THRUST_USE,
    check_feasible,
    check_grid,
    noise_hint,
    path_demands,
)
from .evaluate import REF_ACC, REF_JERK, REF_POS, REF_VEL, REF_YAW_RATE
from .specs import CsvPath, PathSpec

AT_REST_M_S = 1e-9  # speed at or below which a sample is at rest (the last moving one ends it)


def _value(v: object) -> str:
    """A TOML value: floats shortest round-trip, tuples as arrays, strings as basic strings."""
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    # JSON's escapes are TOML's; TOML also wants DEL escaped.
    return json.dumps(str(v), ensure_ascii=False).replace("\x7f", "\\u007f")


def comment(text: str) -> str:
    """text as one TOML comment line: control characters (a file name may hold them), which a
    comment may not, written as escapes."""
    return "# " + "".join(c if ord(c) >= 32 and ord(c) != 127 else f"\\x{ord(c):02x}"
                          for c in text)


def path_toml(path: PathSpec) -> str:
    """The path as a path file that load_path reads back to the same path: its family's
    every key, or for a CSV path a file of type "csv" naming the samples' file with the CSV
    keys. That file is path.name: as the path file it came from named it (relative to that
    file's folder), or a CSV file's own name (so the printed file goes beside it).
    ValueError for a CSV path whose name is not a .csv file (one built in Python)."""
    lines = [comment(f"quadftc path file: {path.label}"),
             "# Keys, units and defaults: docs/paths.md."]
    if isinstance(path, CsvPath):
        if not path.name.lower().endswith(".csv"):
            raise ValueError(f"CSV path {path.name!r} names no .csv file: write its samples "
                             f"to one and load that")
        lines += [f"type = {_value('csv')}",
                  f"file = {_value(path.name)}  # the samples, relative to this file",
                  f"climb_s = {_value(path.climb_s)}",
                  f"noise_m = {_value(path.noise_m)}",
                  f"yaw_noise_rad = {_value(path.yaw_noise_rad)}"]
    else:
        lines += [f"{f.name} = {_value(getattr(path, f.name))}"
                  for f in dataclasses.fields(path)]
    return "\n".join(lines) + "\n"


def _peak(ts: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """(largest value, its time [s]) of values (len(ts),)."""
    i = int(np.argmax(values))
    return float(values[i]), float(ts[i])


def describe_path(path: PathSpec, vehicle: Vehicle, duration: float) -> list[str]:
    """What the path asks of vehicle over a flight of duration [s], sampled at CHECK_HZ as
    the check before flying samples it: extent, length, peak speed, acceleration, jerk and
    yaw rate, the tilt and thrust it needs against the vehicle's limits, and the check's
    verdict; for a CSV path its samples' rate and noise estimate (lines without '#')."""
    ts, ref, thrust, tilt = path_demands(path, vehicle, duration)
    pos = ref[:, REF_POS:REF_POS + 3]
    speed = np.linalg.norm(ref[:, REF_VEL:REF_VEL + 3], axis=1)
    acc = np.linalg.norm(ref[:, REF_ACC:REF_ACC + 3], axis=1)
    jerk = np.linalg.norm(ref[:, REF_JERK:REF_JERK + 3], axis=1)
    yaw_rate = np.abs(ref[:, REF_YAW_RATE])
    length = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(ts)))
    lo, hi = np.round(pos.min(axis=0), 9) + 0.0, np.round(pos.max(axis=0), 9) + 0.0  # no -0
    extent = ", ".join(f"{a} {lo[k]:.3g} to {hi[k]:.3g} m" for k, a in enumerate("xyz"))
    moving = np.flatnonzero(speed > AT_REST_M_S)
    if moving.size == 0:
        motion = "at rest throughout"
    elif moving[-1] == len(ts) - 1:
        motion = f"still moving at the end of the flight ({duration:g} s)"
    else:
        motion = f"at rest from t = {ts[moving[-1] + 1]:.2f} s"
    finer = (f" and at least {PIECE_SAMPLES} times on each piece shorter than "
             f"{PIECE_SAMPLES / CHECK_HZ:g} s" if len(ts) > len(check_grid(duration)) else "")
    lines = [f"path {path.label!r} over a {duration:g} s flight, sampled at {CHECK_HZ:g} Hz"
             f"{finer}:",
             f"{extent}; {length:.4g} m flown; {motion}"]
    parts = [("speed", speed, "m/s"), ("acceleration", acc, "m/s^2"),
             ("jerk", jerk, "m/s^3"), ("yaw rate", yaw_rate, "rad/s")]
    lines.append("largest " + ", ".join(
        f"{name} {v:.4g} {unit} (t = {t:.2f} s)" if v > 0 else f"{name} 0"
        for name, series, unit in parts for v, t in [_peak(ts, series)]))
    t_max, at_t = _peak(ts, tilt)
    f_max, at_f = _peak(ts, thrust)
    limit = THRUST_USE * vehicle.max_thrust_n
    lines.append(f"on vehicle {vehicle.name!r} ({vehicle.mass_kg:g} kg): largest tilt "
                 f"{t_max:.1f} deg (t = {at_t:.2f} s) of {vehicle.tilt_max_deg:g} allowed; "
                 f"largest thrust {f_max:.4g} N (t = {at_f:.2f} s) of {limit:.4g} N "
                 f"({100 * THRUST_USE:g} % of the rotors' maximum)")
    try:
        check_feasible(path, vehicle, duration)
        lines.append("within both: quadftc run accepts it on this vehicle (the check judges "
                     "tilt and thrust, not jerk)")
    except InputError as e:
        lines.append(f"quadftc run refuses it: {e}")
    if isinstance(path, CsvPath):
        t = np.array([row[0] for row in path.samples])
        span = float(t[-1] - t[0])
        step = float(np.median(np.diff(t)))
        first, last = path.rest_pieces_s
        lines.append(f"{len(t)} samples over {span:g} s (median interval {step:g} s, "
                     f"{1.0 / step:.3g} Hz), flown from t = {first[0]:g} to {last[1]:g} s")
        lines.append(noise_hint(path))
    return lines
