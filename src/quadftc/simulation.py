"""The simulation loop: one compiled code path for a single run and for a batch.

Each tick, in this order: reference -> controller (picked by the supervisor
last tick) -> allocator -> motors (range clip) -> plant (RK4) -> sensors ->
observer -> detector -> supervisor. Only this loop wires the components;
the fault's ground truth reaches the plant and the metrics, nothing else.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numba import prange
from numba.typed import List

from ._jit import jit, jit_parallel
from .allocation import allocate, allocation_tables, reweight
from .control import (
    N_CTRL_STATE,
    N_WORK,
    MSSCConfig,
    PIDConfig,
    mssc_control,
    pack_control,
    pid_control,
)
from .detection import (
    DS_DETECTED,
    DS_EST,
    DS_MOTOR,
    DS_SEVERITY,
    DS_TIME,
    N_DET_STATE,
    DetectorConfig,
    detector_step,
    estimate_loss,
)
from .disturbances import NO_WIND, WindConfig, wind_init, wind_step
from .faults import F_MOTOR, F_TIME, NO_FAULT, Fault, effectiveness
from .metrics import (
    CRASH_DIVERGED,
    CRASH_FLIP,
    CRASH_GROUND,
    CRASH_NAN,
    M_CRASH,
    M_CRASH_T,
    M_DET,
    M_DET_T,
    M_ISO,
    M_MODE,
    M_SEVERITY,
    M_SWITCH_T,
    M_T_END,
    N_METRICS,
    metrics_dict,
    metrics_init,
    metrics_update,
)
from .model import (
    E_PHI,
    E_THETA,
    NE,
    NX,
    ground_support,
    inputs_from_speeds,
    quat_to_euler,
    rk4_step,
)
from .observer import (
    N_OBS_STATE,
    OS_INNOV,
    OS_ROTOR,
    OS_X,
    ObserverConfig,
    observer_init,
    observer_step,
)
from .params import P_OMEGA_MAX, P_OMEGA_MIN, PAPER, QuadParams
from .reference import PATHS, reference
from .sensors import SensorConfig, measure, sensor_init
from .spinning import N_SPIN, N_SPIN_STATE, SpinConfig, pack_spin, spin_control
from .supervision import MODE_PARTIAL, N_SUP_STATE, SCHEMES, SS_MODE, SS_SWITCH_T, supervisor_step

R_DT, R_DURATION, R_LOG_EVERY, R_PATH, R_HOVER = range(5)
N_RUN = 5

GROUND_Z = -0.05  # [m] below the take-off point, once airborne, counts as ground contact
MAX_SPEED = 100.0  # [m/s] beyond this the run has diverged
MAX_RATE = 1000.0  # [rad/s]
MAX_DIST = 1000.0  # [m]
PARTIAL_AVG_S = 0.5  # [s] averaging of the lost-thrust estimate in partial-loss mode

LOG_COLUMNS = (
    "t_s", "x_m", "y_m", "z_m", "x_ref_m", "y_ref_m", "z_ref_m",
    "phi_rad", "theta_rad", "psi_rad", "p_rad_s", "q_rad_s", "r_rad_s",
    "omega1_rad_s", "omega2_rad_s", "omega3_rad_s", "omega4_rad_s",
    "r1_rad", "r2_rad", "mode", "u1_N", "u2_Nm", "u3_Nm", "u4_Nm",
    "thrust_dir_x", "thrust_dir_y", "thrust_dir_z",
)
N_LOG = len(LOG_COLUMNS)


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs, as an immutable value.

    plant: the true vehicle; model: what observer and controllers believe
    (None = the plant). wind: mean wind and gusts. scheme: 'mssc', 'aftc', 'pid'
    or 'spin' (see supervision).
    switch_delay [s] after isolation. partial_threshold: with scheme 'spin', an
    estimated lost fraction below it is a partial loss (re-weighted allocation,
    no rotor switched off). duration, dt [s]; log_every: ticks
    between logged samples (0 = no time series). seed: noise seed.
    """

    plant: QuadParams = PAPER
    model: QuadParams | None = None
    fault: Fault = NO_FAULT
    sensors: SensorConfig = field(default_factory=SensorConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    mssc: MSSCConfig = field(default_factory=MSSCConfig)
    pid: PIDConfig = field(default_factory=PIDConfig)
    spin: SpinConfig = field(default_factory=SpinConfig)
    wind: WindConfig = NO_WIND
    scheme: str = "aftc"
    switch_delay: float = 0.0
    partial_threshold: float = 0.7
    path: str = "paper"
    duration: float = 50.0
    dt: float = 1e-3
    seed: int = 0
    log_every: int = 10

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"controller must be one of {sorted(SCHEMES)}, got {self.scheme!r}")
        if self.path not in PATHS:
            raise ValueError(f"path must be one of {sorted(PATHS)}, got {self.path!r}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        if not (np.isfinite(self.dt) and 0 < self.dt <= 0.01):
            raise ValueError(f"dt must be in (0, 0.01] s, got {self.dt!r}")
        if self.fault.motor and not self.fault.time < self.duration:
            raise ValueError(
                f"fault time {self.fault.time!r} s is outside the run (0 to {self.duration!r} s)"
            )
        if not 0.0 <= self.partial_threshold <= 1.0:
            raise ValueError(f"partial threshold must be in [0, 1], got {self.partial_threshold!r}")
        if not (np.isfinite(self.switch_delay) and self.switch_delay >= 0):
            raise ValueError(f"switch delay must be >= 0 s, got {self.switch_delay!r}")
        if not (0 <= int(self.seed) < 2**32) or int(self.seed) != self.seed:
            raise ValueError(f"seed must be an integer in [0, 2^32), got {self.seed!r}")
        if int(self.log_every) != self.log_every or self.log_every < 0:
            raise ValueError(f"log_every must be an integer >= 0, got {self.log_every!r}")

    def with_(self, **changes) -> Scenario:
        return replace(self, **changes)

    def rng(self) -> np.random.Generator:
        """A fresh generator for this run's noise, from its seed."""
        return np.random.default_rng(self.seed)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def n_log(self) -> int:
        return 0 if self.log_every == 0 else self.n_steps // self.log_every + 1

    def pack(self) -> Packed:
        model = self.model or self.plant
        sup = np.array([SCHEMES[self.scheme], self.switch_delay, self.partial_threshold],
                       dtype=np.float64)
        run = np.array(
            [self.dt, self.duration, self.log_every, PATHS[self.path], self.plant.hover_speed],
            dtype=np.float64,
        )
        return Packed(
            self.plant.pack(), model.pack(), self.fault.pack(), self.sensors.pack(),
            self.observer.pack(), self.detector.pack(), pack_control(self.mssc, self.pid),
            pack_spin(model, self.spin) if self.scheme == "spin" else np.zeros(N_SPIN),
            self.wind.pack(), sup, run,
        )


class Packed(NamedTuple):
    """Flat float64 arrays the compiled core reads (one per component)."""

    plant: np.ndarray
    model: np.ndarray
    fault: np.ndarray
    sensors: np.ndarray
    observer: np.ndarray
    detector: np.ndarray
    control: np.ndarray
    spin: np.ndarray
    wind: np.ndarray
    supervisor: np.ndarray
    run: np.ndarray


@jit
def _crash_code(x):
    for i in range(NX):
        if not np.isfinite(x[i]):
            return CRASH_NAN
    if 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8]) < 0.0:  # body z points down: R33 < 0
        return CRASH_FLIP
    if x[2] < GROUND_Z:
        return CRASH_GROUND
    v2 = x[3] * x[3] + x[4] * x[4] + x[5] * x[5]
    w2 = x[10] * x[10] + x[11] * x[11] + x[12] * x[12]
    d2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    if v2 > MAX_SPEED**2 or w2 > MAX_RATE**2 or d2 > MAX_DIST**2:
        return CRASH_DIVERGED
    return 0


@jit
def run_core(plant, model, fault, sens, obs, det, ctrl, spin, wind_cfg, sup, run, rng, log, mt):
    """One run; fills log (rows of LOG_COLUMNS) and mt (metrics); returns rows logged.

    rng: the run's numpy Generator (sensor noise).
    """
    dt, duration = run[R_DT], run[R_DURATION]
    n_steps = int(round(duration / dt))
    log_every = int(run[R_LOG_EVERY])
    path = int(run[R_PATH])

    x = np.zeros(NX)
    x[6] = 1.0
    for i in range(4):
        x[13 + i] = run[R_HOVER]
    y = np.zeros(NE)
    ost = np.zeros(N_OBS_STATE)
    ds = np.zeros(N_DET_STATE)
    ss = np.zeros(N_SUP_STATE)
    cs = np.zeros(N_CTRL_STATE)
    sst = np.zeros(N_SPIN_STATE)
    R = np.zeros((3, 3))
    W = np.zeros((3, 3))
    k1, k2, k3, k4, xt = np.zeros(NX), np.zeros(NX), np.zeros(NX), np.zeros(NX), np.zeros(NX)
    wk = np.zeros(N_WORK)
    u = np.zeros(4)
    rotor_est = np.zeros(4)
    innov = np.zeros(3)
    omega_raw = np.zeros(4)
    omega_cmd = np.zeros(4)
    eff = np.ones(4)
    A = allocation_tables(model)
    metrics_init(mt)

    has_fault = fault[F_MOTOR] > 0.5
    fault_t = fault[F_TIME]
    scheme = int(sup[0])
    bias = np.zeros(3)
    gust = np.zeros(3)
    wind = np.zeros(3)
    sensor_init(sens, rng, bias)
    wind_init(wind_cfg, gust, rng)
    measure(x, sens, R, y, rng, bias)
    observer_init(y, x[13:], model, dt, ost)
    mode = 0
    loss_avg = 0.0
    airborne = False
    r1 = 0.0
    r2 = 0.0
    n_logged = 0
    t_end = n_steps * dt
    omax = plant[P_OMEGA_MAX]

    for n in range(n_steps):
        t = n * dt
        xd, yd, zd = reference(path, t)
        ex, ey, ez = x[0] - xd, x[1] - yd, x[2] - zd
        err = np.sqrt(ex * ex + ey * ey + ez * ez)

        # Controller for this tick, allocator, motors' range clip.
        pd = (xd, yd, zd)
        for i in range(4):  # the observer's rotor-speed estimate, passed on by the loop
            rotor_est[i] = ost[OS_ROTOR + i]
        if scheme == 3 and 0 < mode <= 4:
            spin_control(y, pd, mode, rotor_est, model, spin, sst, dt, R, W, omega_raw)
            u1, u2, u3, u4, _ = inputs_from_speeds(omega_raw, model)
            u[0], u[1], u[2], u[3] = u1, u2, u3, u4
        elif scheme == 2:
            pid_control(y, pd, mode, model, ctrl, cs, dt, R, W, wk, omega_raw, u)
            if mode == 0:
                allocate(A, 0, u, model, omega_raw)
            else:
                u1, u2, u3, u4, _ = inputs_from_speeds(omega_raw, model)
                u[0], u[1], u[2], u[3] = u1, u2, u3, u4
        else:
            mssc_control(y, pd, rotor_est, model, ctrl, cs, dt, R, W, wk, u)
            allocate(A, 5 if mode > MODE_PARTIAL else mode, u, model, omega_raw)
        bad = False
        for i in range(4):
            bad = bad or not (np.isfinite(u[i]) and np.isfinite(omega_raw[i]))
        if bad:  # a controller that returns NaN ends the run; it is never clipped away
            mt[M_CRASH] = CRASH_NAN
            mt[M_CRASH_T] = t
            t_end = t
            break
        at_limit = False
        for i in range(4):
            omega_cmd[i] = min(plant[P_OMEGA_MAX], max(plant[P_OMEGA_MIN], omega_raw[i]))
        effectiveness(fault, t, eff)
        for i in range(4):
            if eff[i] > 0.0 and omega_cmd[i] >= omax * (1.0 - 1e-9):
                at_limit = True

        metrics_update(mt, t, dt, err, zd - x[2], x[12], fault_t, has_fault, at_limit, duration)
        if log_every > 0 and n % log_every == 0:
            row = log[n_logged]
            row[0] = t
            row[1], row[2], row[3] = x[0], x[1], x[2]
            row[4], row[5], row[6] = xd, yd, zd
            # true attitude as Euler angles, true body rates
            w_, x_, y_, z_ = x[6], x[7], x[8], x[9]
            row[7], row[8], row[9] = quat_to_euler(w_, x_, y_, z_)
            row[10], row[11], row[12] = x[10], x[11], x[12]
            for i in range(4):
                row[13 + i] = x[13 + i]
            row[17], row[18] = r1, r2
            row[19] = mode
            for i in range(4):
                row[20 + i] = u[i]
            row[24] = 2 * (x_ * z_ + w_ * y_)
            row[25] = 2 * (y_ * z_ - w_ * x_)
            row[26] = 1 - 2 * (x_ * x_ + y_ * y_)
            n_logged += 1

        wind_step(wind_cfg, gust, dt, rng, wind)
        rk4_step(x, omega_cmd, eff, wind, plant, dt, k1, k2, k3, k4, xt)
        airborne = ground_support(x, airborne)
        code = _crash_code(x)
        if code > 0:
            mt[M_CRASH] = code
            mt[M_CRASH_T] = t + dt
            t_end = t + dt
            break

        measure(x, sens, R, y, rng, bias)
        observer_step(ost, y, omega_cmd, model, obs, dt)
        r1 = y[E_PHI] - ost[OS_X + E_PHI]  # residuals of Sec. 3.1
        r2 = y[E_THETA] - ost[OS_X + E_THETA]
        for i in range(3):
            innov[i] = ost[OS_INNOV + i]
        estimate_loss(ds, innov, rotor_est, model, det, dt)
        detector_step(ds, r1, r2, t + dt, det)
        new_mode = supervisor_step(ss, int(ds[DS_MOTOR]), ds[DS_SEVERITY], t + dt, sup)
        if new_mode > MODE_PARTIAL:
            # Partial loss: re-weight with the lost-thrust estimate, averaged over
            # PARTIAL_AVG_S once the switch is made (it keeps refining).
            k = new_mode - MODE_PARTIAL
            if mode != new_mode:
                loss_avg = ds[DS_SEVERITY]
            loss_avg += dt / PARTIAL_AVG_S * (ds[DS_EST + k - 1] - loss_avg)
            reweight(A, k, 1.0 - min(0.9, max(0.0, loss_avg)))
        mode = new_mode

    mt[M_T_END] = t_end
    mt[M_DET] = ds[DS_DETECTED]
    mt[M_DET_T] = ds[DS_TIME] if ds[DS_DETECTED] > 0.5 else -1.0
    mt[M_ISO] = ds[DS_MOTOR]
    mt[M_SWITCH_T] = ss[SS_SWITCH_T] if mode > 0 else -1.0
    mt[M_MODE] = ss[SS_MODE]
    mt[M_SEVERITY] = ds[DS_SEVERITY] if ds[DS_MOTOR] > 0.5 else -1.0
    return n_logged


@jit_parallel
def run_batch(plant, model, fault, sens, obs, det, ctrl, spin, wind_cfg, sup, run, rngs, logs,
              mts, n_logged):
    """Many runs in parallel over cores; row i of every input is run i."""
    for j in prange(plant.shape[0]):
        i = np.int64(j)
        n_logged[i] = run_core(plant[i], model[i], fault[i], sens[i], obs[i], det[i], ctrl[i],
                               spin[i], wind_cfg[i], sup[i], run[i], rngs[i], logs[i], mts[i])


@dataclass(frozen=True)
class Result:
    """A finished run: its scenario, metrics (JSON-ready) and time series."""

    scenario: Scenario
    metrics: dict
    log: np.ndarray  # (rows, len(LOG_COLUMNS))

    @property
    def series(self) -> dict[str, np.ndarray]:
        return {name: self.log[:, i] for i, name in enumerate(LOG_COLUMNS)}

    def write_csv(self, path) -> None:
        np.savetxt(path, self.log, delimiter=",", header=",".join(LOG_COLUMNS), comments="",
                   fmt="%.9g")


_WARM = False


def warm_up() -> None:
    """Load (or compile) the core once, so that timed runs exclude it."""
    global _WARM  # noqa: PLW0603 - a load-once flag, not model state
    if _WARM:
        return
    scn = Scenario(duration=0.002, log_every=1)
    _call_single(scn)
    _WARM = True


def _call_single(scn: Scenario) -> tuple[np.ndarray, np.ndarray, float]:
    pk = scn.pack()
    log = np.zeros((max(scn.n_log, 1), N_LOG))
    mt = np.zeros(N_METRICS)
    t0 = time.perf_counter()
    n = run_core(*pk, scn.rng(), log, mt)
    wall = time.perf_counter() - t0
    return log[:n], mt, wall


def simulate(scn: Scenario) -> Result:
    """Run one scenario. Never raises on divergence: crash_reason says why it ended."""
    warm_up()
    log, mt, wall = _call_single(scn)
    met = metrics_dict(mt, scn.fault.motor, scn.fault.time, scn.duration, scn.dt, wall)
    return Result(scn, met, log)


def simulate_batch(scenarios: list[Scenario], keep_logs: bool = False) -> list[Result]:
    """Run many scenarios through the same compiled core, in parallel over cores.

    All scenarios must share dt, duration and log_every when keep_logs is True.
    """
    if not scenarios:
        return []
    warm_up()
    packs = [s.pack() for s in scenarios]
    stacked = [np.ascontiguousarray(np.stack(col)) for col in zip(*packs, strict=True)]
    n = len(scenarios)
    if keep_logs:
        rows = {s.n_log for s in scenarios}
        if len(rows) != 1:
            raise ValueError("keep_logs needs scenarios with the same duration, dt and log_every")
        nrow = max(rows.pop(), 1)
    else:
        nrow = 1
        stacked[-1] = stacked[-1].copy()
        stacked[-1][:, R_LOG_EVERY] = 0.0
    logs = np.zeros((n, nrow, N_LOG))
    mts = np.zeros((n, N_METRICS))
    n_logged = np.zeros(n, dtype=np.int64)
    t0 = time.perf_counter()
    rngs = List()
    for s in scenarios:
        rngs.append(s.rng())
    run_batch(*stacked, rngs, logs, mts, n_logged)  # type: ignore[call-arg]
    wall = (time.perf_counter() - t0) / n
    out = []
    for i, s in enumerate(scenarios):
        met = metrics_dict(mts[i], s.fault.motor, s.fault.time, s.duration, s.dt, wall)
        out.append(Result(s, met, logs[i, : n_logged[i]] if keep_logs else logs[i, :0]))
    return out
