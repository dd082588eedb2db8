"""A simulated flight written as a PX4 log would hold it, in ulog2csv form
(`<name>_<topic>_0.csv`), so that a replay can be checked against the in-loop detector
without any third-party file. Timestamps are microseconds since the flight's start."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np

from ..plant.vehicle import N_ROTORS, Vehicle
from ..simulation import L_CMD, L_P, L_PHI, L_T, L_X, Result

GYRO_HZ = 250.0  # vehicle_angular_velocity, vehicle_attitude, actuator_outputs
POSITION_HZ = 50.0  # vehicle_local_position
TAKEOFF_M = 0.1  # the land detector says airborne above this height [m]


def _euler_to_quat(phi, theta, psi):
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _write(file: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    fmt = ["%d" if n.startswith("timestamp") or n in ("landed", "noutputs") else "%.9g"
           for n in names]
    np.savetxt(file, data, delimiter=",", header=",".join(names), comments="", fmt=fmt)


def write_px4_csv(res: Result, v: Vehicle, folder: Path, name: str = "sim",
                  commands: Literal["outputs", "motors", "both"] = "outputs") -> None:
    """Write res (logged every tick) as ulog2csv files of the topics replay reads; the motor
    commands as actuator_outputs (PWM), actuator_motors (PX4's normalised commands, through
    the throttle map's thrust_model_factor) or both."""
    if v.throttle_map is None:
        raise ValueError(f"vehicle {v.name!r} has no throttle_map")
    log = res.log
    t = log[:, L_T]
    dt = res.scenario.dt
    step = max(1, int(round(1.0 / (GYRO_HZ * dt))))
    pos_step = max(1, int(round(1.0 / (POSITION_HZ * dt))))
    fast, slow = np.arange(0, len(t), step), np.arange(0, len(t), pos_step)
    us = np.round(t * 1e6).astype(np.int64)
    folder.mkdir(parents=True, exist_ok=True)
    tm = v.throttle_map
    cmd = log[:, L_CMD:L_CMD + N_ROTORS]
    sigma = np.where(cmd > 0.0, (cmd - tm.offset_rad_s) / tm.slope_rad_s, 0.0)
    pwm = tm.pwm_min + np.clip(sigma, 0.0, 1.0) * (tm.pwm_max - tm.pwm_min)
    if commands in ("outputs", "both"):
        ao = {"timestamp": us[fast], "noutputs": np.full(len(fast), 4)}
        for k in range(N_ROTORS):
            ao[f"output[{k}]"] = pwm[fast, k]
        _write(folder / f"{name}_actuator_outputs_0.csv", ao)
    if commands in ("motors", "both"):
        s = np.clip(sigma, 0.0, 1.0)
        kf = tm.thrust_model_factor
        am = {"timestamp": us[fast], "timestamp_sample": us[fast]}
        for k in range(N_ROTORS):
            am[f"control[{k}]"] = (kf * s[fast, k] ** 2 + (1.0 - kf) * s[fast, k])
        _write(folder / f"{name}_actuator_motors_0.csv", am)
    p, q, r = (log[fast, L_P + i] for i in range(3))
    _write(folder / f"{name}_vehicle_angular_velocity_0.csv",
           {"timestamp": us[fast], "timestamp_sample": us[fast],
            "xyz[0]": p, "xyz[1]": -q, "xyz[2]": -r})
    w, x, y, z = _euler_to_quat(*(log[fast, L_PHI + i] for i in range(3)))
    _write(folder / f"{name}_vehicle_attitude_0.csv",
           {"timestamp": us[fast], "timestamp_sample": us[fast],
            "q[0]": w, "q[1]": x, "q[2]": -y, "q[3]": -z})
    xyz = log[:, L_X:L_X + 3]
    vel = np.gradient(xyz, t, axis=0) if len(t) > 1 else np.zeros_like(xyz)
    _write(folder / f"{name}_vehicle_local_position_0.csv",
           {"timestamp": us[slow], "timestamp_sample": us[slow],
            "x": xyz[slow, 0], "y": -xyz[slow, 1], "z": -xyz[slow, 2],
            "vx": vel[slow, 0], "vy": -vel[slow, 1], "vz": -vel[slow, 2]})
    up = np.flatnonzero(xyz[:, 2] >= TAKEOFF_M)
    t_off = us[up[0]] if len(up) else us[-1] + 1
    ticks = np.unique(np.r_[us[::max(1, int(round(1.0 / dt)))], t_off if len(up) else []])
    ticks = ticks.astype(np.int64)
    _write(folder / f"{name}_vehicle_land_detected_0.csv",
           {"timestamp": ticks, "landed": (ticks < t_off).astype(int)})
