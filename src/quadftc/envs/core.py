"""Episodes of the gymnasium environments: what an episode flies (EnvConfig), how one is drawn
from a seed, and the stepping of one or many flights through the simulation's own compiled
functions (core_init, core_advance, core_finish of quadftc.simulation).

Observation (float32): position error p - p_ref (3) [m] in the earth frame, body velocity
(3) [m/s], roll, pitch, yaw (3) [rad], body rates (3) [rad/s], all as sensed; with
observe_detector also: detected (1), isolated motor one-hot (4), estimated lost fractions (4).
Action in [-1, 1]: mode 'rotors', four rotor speed commands, omega = (a + 1) / 2 omega_max;
mode 'rates', collective thrust T = (a0 + 1) / 2 T_max and body rates a_1..3 RATE_MAX_RAD_S
through quadftc's rate loop (simulation.rate_loop, gain = the MSSC's k2).
Reward per control step: exp(-|p - p_ref| / REWARD_SCALE_M), in (0, 1]; an episode
terminates when the flight is lost (ground contact, divergence, NaN) and is truncated at
its duration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from numba import prange
from pydantic import field_validator

from .._jit import jit, jit_parallel
from .._schema import Flag, bounds, check_range, frozen, warn
from ..control.gains import detector_for, mssc_for, observer_for
from ..fdi.detection import DS_DETECTED, DS_EST, DS_MOTOR, DS_TIME, N_DET_STATE, DetectorConfig
from ..fdi.observer import OS_INNOV, OS_ROTOR, ObserverConfig
from ..metrics import M_CRASH, N_METRICS
from ..paths import check_feasible, load_path, reference
from ..paths.evaluate import N_REF, REF_POS
from ..plant.disturbances import Turbulence, WindConfig
from ..plant.faults import Fault, FaultType
from ..plant.model import E_P, E_PHI, E_PSI, E_Q, E_R, E_THETA, E_U, E_V, E_W, E_X, E_Y, E_Z, NE
from ..plant.sensors import SensorConfig
from ..plant.vehicle import N_ROTORS, Vehicle, load_vehicle
from ..simulation import (
    C_DS,
    C_OST,
    C_Y,
    LS_DONE,
    LS_LOSS_AVG,
    LS_MODE,
    LS_N,
    N_CORE,
    N_LOG,
    SOURCE_RATES,
    SOURCE_ROTORS,
    Scenario,
    core_advance,
    core_finish,
    core_init,
)

RATE_MAX_RAD_S = 10.0  # body-rate action at |a| = 1
THRUST_MAX_OVER_WEIGHT = 2.0  # collective-thrust action at a = 1, over m g (capped by rotors)
REWARD_SCALE_M = 1.0
PHYSICS_HZ = 1000.0
OBS_BASE = 12
OBS_DETECTOR = 1 + 2 * N_ROTORS


@frozen
class FaultDistribution:
    """Each episode: no fault with probability none_probability, else one fault of a motor
    drawn from motors, a type from types, onset uniform in onset_s [s], severity uniform in
    severity (for 'loss', 'intermittent'), stuck speed 0 (for 'stuck'); ranges are (min, max)."""

    motors: tuple[Annotated[int, bounds(1, N_ROTORS)], ...] = (1, 2, 3, 4)
    types: tuple[FaultType, ...] = ("off",)
    onset_s: tuple[Annotated[float, bounds(0.0, 1e5)], Annotated[float, bounds(0.0, 1e5)]] = (
        5.0, 15.0)
    severity: tuple[Annotated[float, bounds(0.0, 1.0)], Annotated[float, bounds(0.0, 1.0)]] = (
        1.0, 1.0)
    none_probability: Annotated[float, bounds(0.0, 1.0)] = 0.0

    @field_validator("motors", "types")
    @classmethod
    def _not_empty(cls, v: tuple) -> tuple:
        if not v:
            raise ValueError("must not be empty")
        return v

    def __post_init__(self) -> None:
        check_range("faults.onset_s", self.onset_s)
        check_range("faults.severity", self.severity)

    def draw(self, rng: np.random.Generator) -> tuple[Fault, ...]:
        if rng.random() < self.none_probability:
            return ()
        motor = int(self.motors[rng.integers(len(self.motors))])
        ftype = self.types[rng.integers(len(self.types))]
        at = float(rng.uniform(*self.onset_s))
        sev = float(rng.uniform(*self.severity))
        if ftype == "stuck":
            return (Fault(motor, at, type="stuck", speed=0.0),)
        if ftype in ("loss", "intermittent"):
            return (Fault(motor, at, sev, type=ftype),)
        return (Fault(motor, at, type=ftype),)


@frozen
class EnvConfig:
    """What the episodes fly: vehicle (preset name or file), path (name or file), faults,
    sensor noise, wind (mean speed drawn uniformly in wind_speed_m_s [m/s], (min, max);
    direction uniform), control_hz (the 1 kHz physics runs 1000 / control_hz ticks per step),
    action_mode, observe_detector, duration_s; scheme: the detector and supervisor's
    scheme (what quadftc's own controllers would do: 'spin' or 'aftc')."""

    vehicle: str = "physical"
    path: str = "hover"
    faults: FaultDistribution = FaultDistribution()
    angle_noise_rad: Annotated[float, bounds(0.0, 1.0)] = 0.002
    rate_noise_rad_s: Annotated[float, bounds(0.0, 10.0)] = 0.01
    wind_speed_m_s: tuple[Annotated[float, bounds(0.0, 30.0)],
                          Annotated[float, bounds(0.0, 30.0)]] = (0.0, 0.0)
    turbulence: Turbulence = "none"
    control_hz: Annotated[float, bounds(1.0, PHYSICS_HZ)] = 100.0
    action_mode: Literal["rotors", "rates"] = "rotors"
    observe_detector: Flag = False
    duration_s: Annotated[float, bounds(0.01, 3600.0)] = 20.0
    scheme: Literal["spin", "aftc"] = "spin"

    @field_validator("control_hz")
    @classmethod
    def _divides(cls, v: float) -> float:
        ticks = PHYSICS_HZ / v
        if abs(ticks - round(ticks)) > 1e-9:
            raise ValueError(f"control_hz = {v!r} must divide the {PHYSICS_HZ:g} Hz physics")
        return v

    def __post_init__(self) -> None:
        check_range("wind_speed_m_s", self.wind_speed_m_s)
        lo, hi = self.faults.onset_s
        if self.faults.none_probability == 1.0:
            return
        if lo >= self.duration_s or hi > self.duration_s:  # a short episode is not refused
            late = 1.0 if lo >= self.duration_s else (hi - self.duration_s) / (hi - lo)
            warn(f"faults.onset_s {self.faults.onset_s} s reaches past duration_s = "
                 f"{self.duration_s:g} s: {100 * late:.0f} % of the drawn onsets fall after "
                 "the episode, which then flies without a fault")

    @property
    def ticks_per_step(self) -> int:
        return int(round(PHYSICS_HZ / self.control_hz))


def vehicle_of(cfg: EnvConfig) -> Vehicle:
    """The configuration's vehicle, with its path checked against it over an episode (an
    InputError naming the demand, as `quadftc run` gives, before any episode is drawn)."""
    v = load_vehicle(cfg.vehicle)
    check_feasible(load_path(cfg.path), v, cfg.duration_s)
    return v


def draw_scenario(cfg: EnvConfig, v: Vehicle, rng: np.random.Generator) -> Scenario:
    """The scenario of one episode, from the episode's generator."""
    faults = cfg.faults.draw(rng)
    lo, hi = cfg.wind_speed_m_s
    wind = WindConfig(mean_speed_m_s=float(rng.uniform(lo, hi)),
                      mean_direction_rad=float(rng.uniform(0.0, 2 * np.pi)),
                      turbulence=cfg.turbulence)
    seed = int(rng.integers(0, 2**31 - 1))
    sensors = SensorConfig(angle_noise_rad=cfg.angle_noise_rad,
                           rate_noise_rad_s=cfg.rate_noise_rad_s, gyro_range_deg_s=2000.0)
    kind: Literal["paper", "rate"] = "rate" if cfg.scheme == "spin" else "paper"
    faults = tuple(f for f in faults if f.at < cfg.duration_s)
    return Scenario(
        plant=v, faults=faults, sensors=sensors, wind=wind, scheme=cfg.scheme,
        observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
        detector=detector_for(v, kind, cfg.rate_noise_rad_s, 1.0 / PHYSICS_HZ,
                              DetectorConfig()),
        mssc=mssc_for(v, robust=cfg.scheme == "spin"), path=load_path(cfg.path),
        duration=cfg.duration_s, log_every=0, seed=seed)


@dataclass
class Flight:
    """One flight being stepped: its scenario, packed arrays, loop state and metrics."""

    scn: Scenario
    packed: tuple
    rng: np.random.Generator
    st: np.ndarray
    mt: np.ndarray
    finished: bool = False
    fault_info: dict | None = None
    _advance: Any = None

    @classmethod
    def start(cls, scn: Scenario) -> Flight:
        packed = tuple(scn.pack())
        rng = scn.rng()
        st = np.zeros(N_CORE)
        mt = np.zeros(N_METRICS)
        (plant, model, fault, sens, obs, _det, _m, _p, _s, wind, _sup, run, _path) = packed
        core_init(plant, model, fault, sens, obs, run, wind, rng, st, mt)
        return cls(scn, packed, rng, st, mt,
                   fault_info=scn.faults[0].as_dict() if scn.faults else None)

    @property
    def t(self) -> float:
        return self.st[LS_N] * self.scn.dt

    @property
    def lost(self) -> bool:
        return bool(self.mt[M_CRASH] > 0)

    @property
    def done(self) -> bool:
        return bool(self.st[LS_DONE] > 0.5)

    def advance(self, ticks: int, source: int, action: np.ndarray) -> None:
        if self._advance is None:
            args = (*self.packed, self.rng, self.st, ticks, source, action, NO_LOG, self.mt)
            self._advance = _entry(core_advance, args)
        self._advance(*self.packed, self.rng, self.st, ticks, source, action, NO_LOG, self.mt)

    def metrics(self) -> dict:
        """The flight's metrics as simulate() reports them (closes the flight once)."""
        from ..simulation import _metrics

        if not self.finished:
            core_finish(self.packed[12], self.packed[11], self.st, NO_LOG, self.mt)
            self.finished = True
        return _metrics(self.scn, self.mt, 0.0)


NO_LOG = np.zeros((1, N_LOG))
_ENTRIES: dict = {}


def _entry(dispatcher, args):
    """The compiled entry point for these argument types: skips the dispatcher's type
    resolution on every call (16 -> 6 us per env step; the compiled code is the same)."""
    key = (dispatcher, tuple(type(a) for a in args),
           tuple(getattr(a, "ndim", -1) for a in args))
    fn = _ENTRIES.get(key)
    if fn is None:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        fn = _ENTRIES[key] = dispatcher.compile(sig)
    return fn


def to_command(cfg: EnvConfig, v: Vehicle, action: np.ndarray) -> tuple[int, np.ndarray]:
    """(source, action in the loop's units) of normalised actions (..., 4), clipped to
    [-1, 1]."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"an action has 4 values, got shape {a.shape}")
    lo, hi = a.min(), a.max()
    if not (lo >= -1.0 and hi <= 1.0):  # also False for NaN
        if not np.isfinite(a).all():
            raise ValueError(f"action {a.tolist()} is not finite")
        a = np.minimum(1.0, np.maximum(-1.0, a))
    if cfg.action_mode == "rotors":
        return SOURCE_ROTORS, (a + 1.0) * (0.5 * v.speed_max_rad_s)
    t_max = min(THRUST_MAX_OVER_WEIGHT * v.mass_kg * v.gravity_m_s2,
                float(np.sum(v.thrust_coefficients)) * v.speed_max_rad_s**2)
    out = np.empty(a.shape)
    out[..., 0] = (a[..., 0] + 1.0) * 0.5 * t_max
    out[..., 1:] = a[..., 1:] * RATE_MAX_RAD_S
    return SOURCE_RATES, out


def from_rotor_speeds(v: Vehicle, omega: np.ndarray) -> np.ndarray:
    """The 'rotors' action that commands rotor speeds omega [rad/s] (inverse of to_command)."""
    return np.clip(2.0 * np.asarray(omega) / v.speed_max_rad_s - 1.0, -1.0, 1.0)


@jit
def observe(st, path, t, with_detector, out):
    """Fill the observation out (see the module docstring); returns the step's reward."""
    y = st[C_Y:C_Y + NE]
    ref = np.zeros(N_REF)
    reference(path, t, ref)
    out[0] = y[E_X] - ref[REF_POS]
    out[1] = y[E_Y] - ref[REF_POS + 1]
    out[2] = y[E_Z] - ref[REF_POS + 2]
    out[3], out[4], out[5] = y[E_U], y[E_V], y[E_W]
    out[6], out[7], out[8] = y[E_PHI], y[E_THETA], y[E_PSI]
    out[9], out[10], out[11] = y[E_P], y[E_Q], y[E_R]
    if with_detector:
        ds = st[C_DS:C_DS + N_DET_STATE]
        out[12] = ds[DS_DETECTED]
        k = int(ds[DS_MOTOR])
        for i in range(N_ROTORS):
            out[13 + i] = 1.0 if k == i + 1 else 0.0
            out[13 + N_ROTORS + i] = ds[DS_EST + i]
    e = np.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    return np.exp(-e / REWARD_SCALE_M) if np.isfinite(e) else 0.0


def observation(cfg: EnvConfig, fl: Flight, out: np.ndarray) -> float:
    """Fill out with fl's observation; returns the reward of the state it shows."""
    global _OBSERVE  # noqa: PLW0603 - the compiled entry point, resolved once
    args = (fl.st, fl.packed[12], fl.st[LS_N] * fl.scn.dt, cfg.observe_detector, out)
    if _OBSERVE is None:
        _OBSERVE = _entry(observe, args)
    return float(_OBSERVE(*args))


_OBSERVE = None


MODE_NAMES = ["nominal"] + [f"motor {k} lost" for k in range(1, N_ROTORS + 1)] + [
    f"motor {k} partly lost" for k in range(1, N_ROTORS + 1)]


def info(fl: Flight) -> dict:
    """Ground truth of the fault, and the detector's and supervisor's state."""
    st = fl.st
    ds = st[C_DS:C_DS + N_DET_STATE]
    f = fl.fault_info
    t = fl.t
    detected = bool(ds[DS_DETECTED] > 0.5)
    return {
        "t_s": t,
        "fault": None if f is None else dict(f),
        "fault_active": f is not None and t >= f["at_s"],
        "detected": detected,
        "detection_time_s": float(ds[DS_TIME]) if detected else None,
        "isolated_motor": int(ds[DS_MOTOR]) if ds[DS_MOTOR] > 0.5 else None,
        "mode": MODE_NAMES[int(st[LS_MODE])],
    }


def controller_inputs(fl: Flight) -> tuple:
    """What the built-in controllers read at the next tick: sensed state, reference, mode,
    rotor-speed estimate, rate-row innovation, partial-loss average (quadftc.envs.policies)."""
    st = fl.st
    ref = np.zeros(N_REF)
    reference(fl.packed[12], fl.t, ref)
    return (st[C_Y:C_Y + NE], ref, int(st[LS_MODE]),
            st[C_OST + OS_ROTOR:C_OST + OS_ROTOR + N_ROTORS].copy(),
            st[C_OST + OS_INNOV:C_OST + OS_INNOV + 3].copy(), float(st[LS_LOSS_AVG]))


@jit_parallel
def observe_batch(sts, path, dt, with_detector, out, rewards):
    """observe for every flight (row i of sts, path; out (n, obs))."""
    for j in prange(sts.shape[0]):
        i = np.int64(j)
        rewards[i] = observe(sts[i], path[i], sts[i, LS_N] * dt, with_detector, out[i])


@jit_parallel
def advance_batch(plant, model, fault, sens, obs, det, mssc_c, pid_c, spin_c, wind_cfg, sup,
                  run, path, rngs, sts, ticks, source, actions, log, mts, active):
    """core_advance for every flight i with active[i], in parallel over cores."""
    for j in prange(plant.shape[0]):
        i = np.int64(j)
        if active[i]:
            core_advance(plant[i], model[i], fault[i], sens[i], obs[i], det[i], mssc_c[i],
                         pid_c[i], spin_c[i], wind_cfg[i], sup[i], run[i], path[i], rngs[i],
                         sts[i], ticks, source, actions[i], log[i], mts[i])

