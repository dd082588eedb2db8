"""Replay a flight log through the simulation's own observer, residuals, lost-thrust
estimator and detector (the same compiled functions, called in the same order as the loop
of quadftc.simulation.run_core).

Frames: PX4's body is FRD and its earth NED; quadftc's body is x forward, y left, z up and
its earth z up, so both are turned by pi about x: rates (p, -q, -r), positions (x, -y, -z),
the quaternion (w, x, -y, -z).
Resampling onto a uniform grid at the gyro's median interval: body rates linearly
interpolated at their timestamp_sample (they are differenced: a hold would make steps),
motor outputs, attitude, position and the land detector held (zero-order hold, as the
ESCs and PX4's consumers see them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import jit
from .._schema import InputError, replace, warn
from ..control.gains import rate_detector
from ..fdi.detection import (
    DS_DETECTED,
    DS_EST,
    DS_MOTOR,
    DS_RATE,
    DS_TIME,
    N_DET_STATE,
    DetectorConfig,
    detector_step,
    estimate_loss,
    filter_innovation,
)
from ..fdi.observer import (
    N_OBS_STATE,
    OS_INNOV,
    OS_MODEL_ACC,
    OS_ROTOR,
    OS_X,
    ObserverConfig,
    observer_init,
    observer_step,
)
from ..plant.model import (
    E_P,
    E_PHI,
    E_PSI,
    E_Q,
    E_R,
    E_THETA,
    E_U,
    E_V,
    E_W,
    E_X,
    E_Y,
    E_Z,
    N_ATT,
    NE,
    euler_trig,
    quat_to_euler,
    rotation_matrix,
    to_body,
)
from ..plant.vehicle import N_ROTORS, ThrottleMap, Vehicle
from .channels import Channels
from .logs import COMMANDS, Log

MIN_DT_S, MAX_DT_S = 1e-4, 0.05  # the grid: 10 kHz to 20 Hz
MAX_SAMPLES = 20_000_000
SETTLE_S = 1.0  # the detector starts this long after the land detector says airborne
NOISE_WINDOW_S = 5.0  # the gyro noise is measured over the first airborne seconds
EFF_WINDOW_S = (0.05, 0.15)  # estimated effectiveness: mean over this window after the alarm
LIFT_BAND = 1.25  # commands lifting more than this, or less than 1 / this, of the weight: warn
N_OUT = 1 + 3 + N_ROTORS + 2  # t, filtered innovation, lost fractions, r1, r2


@dataclass(frozen=True)
class Prepared:
    """The log on the replay grid: t [s], measurement y (NE, Eq. 16 order), rotor speed
    commands [rad/s], airborne mask, detector-enabled mask, gyro noise estimate [rad/s]."""

    t: np.ndarray
    y: np.ndarray
    cmd: np.ndarray
    airborne: np.ndarray
    active: np.ndarray
    dt: float
    gyro_noise_rad_s: float
    command_topic: str  # where cmd came from: actuator_outputs or actuator_motors
    command_instance: int = 0  # the topic's instance (logs.MULTI: the one that moves)
    channels: Channels | None = None  # actuator_outputs' map of motors 1-4 (None: motors)
    log_damaged: bool = False  # the log reader skipped data it could not read

    @property
    def motor_channels(self) -> tuple[int, ...] | None:
        """The channels of motors 1-4, 1-based as PX4 numbers its outputs."""
        return None if self.channels is None else tuple(c + 1 for c in self.channels.channels)

    @property
    def motor_channels_from(self) -> str | None:
        return None if self.channels is None else self.channels.source


def _hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of values (n, ...) sampled at t_src onto t (the first sample before)."""
    order = np.argsort(t_src, kind="stable")
    idx = np.searchsorted(t_src[order], t, side="right") - 1
    return values[order][np.clip(idx, 0, len(order) - 1)]


def _airborne_window(log: Log, t: np.ndarray) -> np.ndarray:
    landed = log.field("vehicle_land_detected", "landed") > 0.5
    return ~_hold(log.times("vehicle_land_detected"), landed, t)


def prepare(log: Log, v: Vehicle) -> Prepared:
    if v.throttle_map is None:
        raise InputError(f"vehicle {v.name!r} has no [throttle_map]: replay needs one to turn "
                         "motor outputs into rotor speeds")
    tg = log.times("vehicle_angular_velocity", "timestamp_sample")
    ok = np.isfinite(tg)
    tg = tg[ok]
    if len(tg) < 10:
        raise InputError(f"log {log.name!r}: vehicle_angular_velocity has {len(tg)} samples")
    steps = np.diff(np.sort(tg))
    dt = float(np.median(steps[steps > 0])) if (steps > 0).any() else 0.0
    if not MIN_DT_S <= dt <= MAX_DT_S:
        raise InputError(f"log {log.name!r}: gyro interval {dt:g} s is outside "
                         f"[{MIN_DT_S:g}, {MAX_DT_S:g}] s")
    t0, t1 = float(tg.min()), float(tg.max())
    n = int((t1 - t0) / dt) + 1
    if n > MAX_SAMPLES:
        raise InputError(f"log {log.name!r}: {n} grid samples (at most {MAX_SAMPLES})")
    t = t0 + dt * np.arange(n)
    y = np.zeros((n, NE))
    order = np.argsort(tg)
    rates = [log.field("vehicle_angular_velocity", f"xyz[{i}]")[ok][order] for i in range(3)]
    sign = (1.0, -1.0, -1.0)  # FRD -> quadftc body
    for slot, r, s in zip((E_P, E_Q, E_R), rates, sign, strict=True):
        y[:, slot] = s * np.interp(t, tg[order], r)
    q = np.stack([log.field("vehicle_attitude", f"q[{i}]") for i in range(4)], axis=1)
    q = _hold(log.times("vehicle_attitude", "timestamp_sample"), q, t)
    vel = np.zeros((n, 3))
    if "vehicle_local_position" in log.topics:
        lp = "vehicle_local_position"
        pos = np.stack([log.field(lp, "x"), -log.field(lp, "y"), -log.field(lp, "z"),
                        log.field(lp, "vx"), -log.field(lp, "vy"), -log.field(lp, "vz")], axis=1)
        pos = _hold(log.times(lp, "timestamp_sample"), pos, t)
        y[:, E_X], y[:, E_Y], y[:, E_Z] = pos[:, 0], pos[:, 1], pos[:, 2]
        vel = np.ascontiguousarray(pos[:, 3:])
    attitude_states(np.ascontiguousarray(q), vel, y)
    if not np.isfinite(y).all():
        raise InputError(f"log {log.name!r}: a gyro, attitude or position value is not finite")
    topic = command_topic(log)
    cmd = _hold(log.times(topic), _command_speeds(log, v.throttle_map, topic), t)
    cmd = np.clip(cmd, 0.0, v.speed_max_rad_s)
    air = _airborne_window(log, t)
    if not air.any():
        raise InputError(f"log {log.name!r}: the land detector never reports the vehicle "
                         "airborne")
    # The detector runs from SETTLE_S after each take-off until the land detector says landed.
    start = np.flatnonzero(air & ~np.r_[False, air[:-1]])
    active = air.copy()
    for k in start:
        active[k:k + int(SETTLE_S / dt)] = False
    return Prepared(t, y, cmd, air, active, dt, _gyro_noise(y, air, dt), topic,
                    log.instances.get(topic, 0),
                    log.channels if topic == "actuator_outputs" else None, log.damaged)


def command_topic(log: Log) -> str:
    """The motor-command topic replayed: the one with the shorter median sample interval;
    within 10 % of each other (logging jitter), actuator_outputs, the ESCs' own signal. PX4's
    default logging profile takes both at 10 Hz; its high-rate profile, actuator_motors at
    full rate and actuator_outputs not at all."""
    present = [c for c in COMMANDS if c in log.topics]
    if len(present) == 1:
        return present[0]

    def interval(topic: str) -> float:
        steps = np.diff(np.sort(log.times(topic)))
        return float(np.median(steps[steps > 0])) if (steps > 0).any() else np.inf

    return ("actuator_motors" if interval("actuator_motors") < 0.9 * interval("actuator_outputs")
            else "actuator_outputs")


def _command_speeds(log: Log, tm: ThrottleMap, topic: str) -> np.ndarray:
    """Commanded rotor speeds [rad/s] from the topic's samples: PWM through the throttle map,
    or PX4's normalised commands through its thrust model (the log's THR_MDL_FAC where it
    holds one, else the vehicle file's) and then the map."""
    if topic == "actuator_outputs":
        pwm = np.stack([log.field(topic, f"output[{c}]") for c in log.channels.channels],
                       axis=1)
        if not np.isfinite(pwm).all():
            raise InputError(f"log {log.name!r}: an actuator output is not finite")
        return tm.speed(pwm)
    ctl = np.stack([log.field(topic, f"control[{i}]") for i in range(N_ROTORS)], axis=1)
    if np.isinf(ctl).any():
        raise InputError(f"log {log.name!r}: an actuator_motors control is infinite")
    k = log.params.get("THR_MDL_FAC")
    if k is not None and 0.0 <= k <= 1.0:
        tm = replace(tm, thrust_model_factor=k)
    return tm.speed_of_control(ctl)


@jit
def attitude_states(q, vel, y):
    """Euler angles and body velocities of y from PX4 quaternions q (FRD -> NED; turned by pi
    about x: (w, x, -y, -z)) and earth velocities vel (z up), one sample per row."""
    R = np.zeros((3, 3))
    for i in range(q.shape[0]):
        w, x, yy, z = q[i, 0], q[i, 1], -q[i, 2], -q[i, 3]
        nq = np.sqrt(w * w + x * x + yy * yy + z * z)
        if nq > 0.0:
            w, x, yy, z = w / nq, x / nq, yy / nq, z / nq
        y[i, E_PHI], y[i, E_THETA], y[i, E_PSI] = quat_to_euler(w, x, yy, z)
        rotation_matrix(w, x, yy, z, R)
        y[i, E_U], y[i, E_V], y[i, E_W] = to_body(R, vel[i, 0], vel[i, 1], vel[i, 2])


def _gyro_noise(y: np.ndarray, air: np.ndarray, dt: float) -> float:
    """White gyro noise [rad/s] from the second difference of the rates over the first
    NOISE_WINDOW_S airborne seconds: robust std (1.4826 MAD) over sqrt(6)."""
    idx = np.flatnonzero(air)[: int(NOISE_WINDOW_S / dt)]
    if len(idx) < 10:
        return 0.0
    d2 = np.diff(y[idx][:, [E_P, E_Q, E_R]], n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return float(np.max(1.4826 * mad / np.sqrt(6.0)))


@jit
def replay_core(y, cmd, active, t, model, obs, det, dt, out, ds):
    """The observer and detector of run_core over a measured series; out (n, N_OUT)."""
    ost = np.zeros(N_OBS_STATE)
    innov = np.zeros(3)
    model_acc = np.zeros(3)
    rotor_est = np.zeros(N_ROTORS)
    att = np.zeros(N_ATT)
    observer_init(y[0], cmd[0], model, dt, ost)
    n = y.shape[0]
    for i in range(1, n):
        for k in range(N_ROTORS):  # as in run_core: the estimate at the start of the tick
            rotor_est[k] = ost[OS_ROTOR + k]
        euler_trig(y[i, E_PHI], y[i, E_THETA], y[i, E_PSI], att)
        observer_step(ost, y[i], att, cmd[i - 1], model, obs, dt)
        r1 = y[i, E_PHI] - ost[OS_X + E_PHI]
        r2 = y[i, E_THETA] - ost[OS_X + E_THETA]
        for k in range(3):
            innov[k] = ost[OS_INNOV + k]
            model_acc[k] = ost[OS_MODEL_ACC + k]
        estimate_loss(ds, innov, rotor_est, model, det, dt)
        filter_innovation(ds, innov, model_acc, det, dt)
        if active[i]:
            detector_step(ds, r1, r2, rotor_est, t[i], det, model)
        out[i, 0] = t[i]
        for k in range(3):
            out[i, 1 + k] = ds[DS_RATE + k]
        for k in range(N_ROTORS):
            out[i, 4 + k] = ds[DS_EST + k]
        out[i, 8], out[i, 9] = r1, r2
    out[0, 0] = t[0]


@dataclass(frozen=True)
class Replay:
    prepared: Prepared
    detector: DetectorConfig
    series: np.ndarray  # (n, N_OUT)
    detected: bool
    detection_time_s: float | None
    isolated_motor: int | None
    estimated_effectiveness: list[float]
    lift_over_weight: float | None = None  # `lift_over_weight` of the replay


def lift_over_weight(p: Prepared, v: Vehicle, t_end: float | None) -> float | None:
    """The thrust the commanded rotor speeds give on vehicle v (its thrust coefficients),
    averaged over the airborne samples before t_end [s] (the alarm), over v's weight; None
    without such samples. Near 1 when v is the vehicle flown: a flight starts and ends at
    rest, so its mean vertical acceleration is about 0."""
    w = p.airborne & (p.t < (np.inf if t_end is None else t_end))
    if not w.any():
        return None
    lift = (p.cmd[w] ** 2) @ v.mixer[0]
    return float(lift.mean() / (v.mass_kg * v.gravity_m_s2))


def replay(log: Log, v: Vehicle, kind: str = "rate", loss_threshold: float | None = None,
           observer: ObserverConfig | None = None) -> Replay:
    """Replay log on vehicle v with the rate detector (threshold by its rule from the log's
    gyro noise unless loss_threshold is given) or the paper's (kind 'paper')."""
    from ..control.gains import observer_for

    p = prepare(log, v)
    if kind == "rate":
        det = rate_detector(v, p.gyro_noise_rad_s, p.dt)
        if loss_threshold is not None:
            det = replace(det, loss_threshold=loss_threshold)
    else:
        det = DetectorConfig()
    obs = observer or observer_for(v, ObserverConfig(kind="luenberger", limits=False))
    out = np.zeros((len(p.t), N_OUT))
    ds = np.zeros(N_DET_STATE)
    replay_core(p.y, p.cmd, p.active, p.t, v.pack(), obs.pack(), det.pack(), p.dt, out, ds)
    detected = ds[DS_DETECTED] > 0.5
    t_det = float(ds[DS_TIME]) if detected else None
    est = out[:, 4:4 + N_ROTORS]
    if t_det is not None:
        win = (p.t >= t_det + EFF_WINDOW_S[0]) & (p.t <= t_det + EFF_WINDOW_S[1])
        if not win.any():
            win = p.t >= t_det
    else:
        win = np.zeros(len(p.t), bool)
        win[np.flatnonzero(p.airborne)[-1]] = True
    eff = np.clip(1.0 - est[win].mean(axis=0), 0.0, 1.0)
    ratio = lift_over_weight(p, v, t_det)
    if ratio is not None and not 1.0 / LIFT_BAND <= ratio <= LIFT_BAND:
        warn(f"log {log.name!r}: its commands lift {ratio:.2f} times the weight of vehicle "
             f"{v.name!r} while airborne: is it the vehicle flown, with its throttle map? "
             "(the vehicle argument, --vehicle of quadftc replay; lift_over_weight)")
    return Replay(p, det, out, bool(detected), t_det,
                  int(ds[DS_MOTOR]) if detected else None, [float(e) for e in eff], ratio)
