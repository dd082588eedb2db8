"""The simulation loop: one compiled code path for a single run and for a batch.

Each tick, in this order: reference -> controller (picked by the supervisor last tick) ->
allocator -> motors (range clip, then the faults of the plant) -> plant (RK4) -> sensors ->
observer -> detector -> supervisor. Only this loop wires the components; the faults' ground
truth reaches the plant and the metrics, nothing else.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Annotated, Any, Literal, NamedTuple

import numpy as np
from numba import prange
from numba.typed import List
from pydantic import Field, field_validator

from ._jit import borrowed, jit, jit_inline, jit_parallel, keep_alive
from ._schema import MAX_DT_S, MAX_DURATION_S, MAX_SEED, MIN_DT_S, bounds, frozen, replace
from .control.allocation import (
    TABLE_NOMINAL,
    TABLE_REWEIGHTED,
    allocate,
    allocate_yaw_last,
    allocation_tables,
    reweight,
)
from .control.mssc import C_INC_TAU, C_K2, N_MSSC_STATE, N_WORK, MSSCConfig, mssc_control
from .control.pid import N_PID_STATE, PIDConfig, pid_control
from .control.spinning import N_SPIN, N_SPIN_STATE, SpinConfig, pack_spin, spin_control
from .control.supervision import (
    MODE_NOMINAL,
    MODE_PARTIAL,
    N_SUP_STATE,
    SCHEME_PID,
    SCHEME_SPIN,
    SCHEMES,
    SS_MODE,
    SS_SWITCH_T,
    U_SCHEME,
    is_lost_mode,
    supervisor_step,
)
from .fdi.detection import (
    DS_DETECTED,
    DS_EST,
    DS_MOTOR,
    DS_RATE,
    DS_SEVERITY,
    DS_TIME,
    N_DET_STATE,
    DetectorConfig,
    detector_step,
    estimate_loss,
    filter_innovation,
    loss_estimate,
    loss_evidence,
    onset_ready,
    switch_estimate,
)
from .fdi.observer import (
    N_OBS_STATE,
    OS_INNOV,
    OS_MODEL_ACC,
    OS_ROTOR,
    OS_X,
    ObserverConfig,
    observer_init,
    observer_step,
)
from .metrics import (
    CRASH_DIVERGED,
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
from .paths import check_feasible, path_table, reference, takeoff_point
from .paths.evaluate import N_REF, REF_POS
from .paths.specs import (
    CirclePath,
    CsvPath,
    Figure8Path,
    HoverPath,
    LinePath,
    PaperPath,
    WaypointsPath,
)
from .plant.disturbances import (
    NO_WIND,
    W_MEAN_X,
    W_MEAN_Y,
    W_MEAN_Z,
    W_SIG_U,
    W_SIG_V,
    W_SIG_W,
    WindConfig,
    wind_init,
    wind_step,
)
from .plant.faults import N_FAULT_STATE, Fault, fault_step, first_fault, pack_faults
from .plant.model import (
    E_P,
    E_PHI,
    E_PSI,
    E_Q,
    E_R,
    E_THETA,
    N_ATT,
    NE,
    NX,
    X_POS,
    X_QUAT,
    X_RATE,
    X_ROTOR,
    X_VEL,
    body_z,
    euler_trig,
    ground_support,
    inputs_of,
    quat_to_euler,
    rk4_step,
)
from .plant.sensors import SensorConfig, measure, sensor_init
from .plant.vehicle import N_ROTORS, V_HOVER, V_I, V_OMAX, V_OMIN, Vehicle, preset

R_DT, R_DURATION, R_LOG_EVERY, R_X0, R_Y0, R_FAULT_T = range(6)
N_RUN = 6

GROUND_Z = -0.05  # [m] below the take-off point, once airborne, counts as ground contact
MAX_SPEED = 100.0  # [m/s] beyond this the run has diverged
MAX_RATE = 1000.0  # [rad/s]
MAX_DIST = 1000.0  # [m]
PARTIAL_AVG_S = 0.5  # [s] averaging of the lost-thrust estimate in partial-loss mode
MAX_REWEIGHT_LOSS = 0.9  # a re-weighted rotor is taken to keep at least 10 % of its thrust
LIMIT_TOL = 1e-9  # a command within this fraction of the maximum is at the limit
MAX_LOG_BYTES = 1 << 30  # a time series may take at most 1 GiB
MOTOR_STEP_FRACTION = 0.5  # dt may be at most half the fastest motor time constant (RK4)
FAULT_EPS_S = 1e-9  # the fault table starts acting this early (as fault_step's onset test)

LOG_COLUMNS = (
    "t_s", "x_m", "y_m", "z_m", "x_ref_m", "y_ref_m", "z_ref_m",
    "phi_rad", "theta_rad", "psi_rad", "p_rad_s", "q_rad_s", "r_rad_s",
    "omega1_rad_s", "omega2_rad_s", "omega3_rad_s", "omega4_rad_s",
    "r1_rad", "r2_rad", "mode", "u1_N", "u2_Nm", "u3_Nm", "u4_Nm",
    "thrust_dir_x", "thrust_dir_y", "thrust_dir_z",
    "eff1", "eff2", "eff3", "eff4",
    "nu_p_rad_s2", "nu_q_rad_s2", "nu_r_rad_s2", "loss1", "loss2", "loss3", "loss4",
    "cmd1_rad_s", "cmd2_rad_s", "cmd3_rad_s", "cmd4_rad_s",
)
N_LOG = len(LOG_COLUMNS)
(L_T, L_X, L_Y, L_Z, L_XR, L_YR, L_ZR, L_PHI, L_THETA, L_PSI, L_P, L_Q, L_R, L_OMEGA) = range(14)
L_R1, L_R2, L_MODE, L_U, L_NX = 17, 18, 19, 20, 24
L_EFF = 27
L_NU, L_LOSS = 31, 34  # filtered rate innovation (3), estimated lost fractions (4)
L_CMD = 38  # rotor speed commands of the tick (clipped to the motors' range) [rad/s]

PAPER = preset("paper")
PathField = Annotated[PaperPath | HoverPath | CirclePath | Figure8Path | LinePath
                      | WaypointsPath | CsvPath, Field(discriminator="type")]


@frozen
class Scenario:
    """Everything one run needs, as an immutable value.

    plant: the true vehicle; model: what observer and controllers believe (None = the
    plant). faults: the rotor faults of the flight (a Fault or a tuple; scored against the
    first). wind: mean wind and gusts. scheme: 'mssc', 'aftc', 'pid' or 'spin' (see
    quadftc.control.supervision). switch_delay [s] after isolation. partial_threshold: with
    scheme 'spin', an estimated lost fraction below it is a partial loss (re-weighted
    allocation, no rotor switched off); None = the rule of control.gains.partial_loss_limit.
    path: the reference (quadftc.paths). duration, dt [s]; log_every: ticks between logged
    samples (0 = no time series). seed: noise seed.
    """

    plant: Vehicle = PAPER
    model: Vehicle | None = None
    faults: tuple[Fault, ...] = ()
    sensors: SensorConfig = SensorConfig()
    observer: ObserverConfig = ObserverConfig()
    detector: DetectorConfig = DetectorConfig()
    mssc: MSSCConfig = MSSCConfig()
    pid: PIDConfig = PIDConfig()
    spin: SpinConfig = SpinConfig()
    wind: WindConfig = NO_WIND
    scheme: Literal["mssc", "aftc", "pid", "spin"] = "aftc"
    switch_delay: Annotated[float, bounds(0.0, 60.0)] = 0.0
    partial_threshold: Annotated[float, bounds(0.0, 1.0)] | None = None
    path: PathField = PaperPath()
    duration: Annotated[float, bounds(gt=0.0, le=MAX_DURATION_S)] = 50.0
    dt: Annotated[float, bounds(MIN_DT_S, MAX_DT_S)] = 1e-3
    seed: Annotated[int, bounds(0, MAX_SEED)] = 0
    log_every: Annotated[int, bounds(0, 1_000_000)] = 10

    @field_validator("faults", mode="before")
    @classmethod
    def _one_fault(cls, v: Any) -> Any:
        return (v,) if isinstance(v, Fault) else v

    def __post_init__(self) -> None:
        if self.n_steps < 1:
            raise ValueError(f"duration {self.duration!r} s is shorter than one step "
                             f"(dt = {self.dt!r} s)")
        for veh in (self.plant, self.vehicle):
            fastest = min(veh.motor_time_constant_s,
                          veh.motor_time_constant_down_s or veh.motor_time_constant_s)
            if self.dt > MOTOR_STEP_FRACTION * fastest:
                raise ValueError(f"dt = {self.dt!r} s is too long for vehicle {veh.name!r}'s "
                                 f"motor time constant {fastest!r} s (at most half of it)")
        for i, f in enumerate(self.faults):
            if not f.at < self.duration:
                raise ValueError(f"fault time {f.at!r} s is outside the run (0 to "
                                 f"{self.duration!r} s)")
            if f.speed is not None and f.speed > self.plant.speed_max_rad_s:
                raise ValueError(f"faults[{i}].speed = {f.speed!r} rad/s exceeds the "
                                 f"vehicle's speed_max_rad_s = {self.plant.speed_max_rad_s!r}")
            if f.type == "intermittent" and f.period is not None and f.duty is not None and \
                    f.period * min(f.duty, 1.0 - f.duty) < self.dt:
                # shorter phases fall between the ticks: the rotor would come and go at the
                # sampling's whim (a 1 ms period at dt = 1 ms is on or off by rounding)
                raise ValueError(f"faults[{i}]: period {f.period!r} s with duty {f.duty!r} "
                                 f"has a phase of {f.period * min(f.duty, 1.0 - f.duty):.3g} s, "
                                 f"shorter than one step (dt = {self.dt!r} s)")
        if len(self.faults) > N_FAULT_STATE:
            raise ValueError(f"at most {N_FAULT_STATE} faults in one flight, got "
                             f"{len(self.faults)}")
        if self.n_log * N_LOG * 8 > MAX_LOG_BYTES:
            raise ValueError(f"the time series would hold {self.n_log} rows "
                             f"({self.n_log * N_LOG * 8 / 2**30:.1f} GiB); raise log_every "
                             f"(now {self.log_every})")
        check_feasible(self.path, self.vehicle, self.duration)

    def with_(self, **changes) -> Scenario:
        return replace(self, **changes)

    def rng(self) -> np.random.Generator:
        """A fresh generator for this run's noise, from its seed."""
        return np.random.default_rng(self.seed)

    @property
    def vehicle(self) -> Vehicle:
        """What observer and controllers believe the vehicle is."""
        return self.model or self.plant

    @property
    def partial_limit(self) -> float:
        """partial_threshold, or by default the rule of quadftc.control.gains
        (partial_loss_limit of the model vehicle)."""
        if self.partial_threshold is not None:
            return self.partial_threshold
        from .control.gains import partial_loss_limit

        return partial_loss_limit(self.vehicle)

    @property
    def first_fault(self) -> Fault | None:
        return first_fault(self.faults)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def n_log(self) -> int:
        """Rows of the time series: every log_every-th tick, and the flight's last state."""
        return 0 if self.log_every == 0 else -(-self.n_steps // self.log_every) + 1

    def pack(self) -> Packed:
        model = self.vehicle
        sup = np.array([SCHEMES[self.scheme], self.switch_delay, self.partial_limit],
                       dtype=np.float64)
        x0, y0 = takeoff_point(self.path, self.duration)
        first = self.first_fault
        run = np.array([self.dt, self.duration, self.log_every, x0, y0,
                        -1.0 if first is None else first.at], dtype=np.float64)
        return Packed(
            self.plant.pack(), model.pack(), pack_faults(self.faults), self.sensors.pack(),
            self.observer.pack(), self.detector.pack(), self.mssc.pack(), self.pid.pack(),
            pack_spin(model, self.spin) if self.scheme == "spin" else np.zeros(N_SPIN),
            self.wind.pack(), sup, run, path_table(self.path, self.duration),
        )


class Packed(NamedTuple):
    """Flat float64 arrays the compiled core reads (one per component)."""

    plant: np.ndarray
    model: np.ndarray
    faults: np.ndarray
    sensors: np.ndarray
    observer: np.ndarray
    detector: np.ndarray
    mssc: np.ndarray
    pid: np.ndarray
    spin: np.ndarray
    wind: np.ndarray
    supervisor: np.ndarray
    run: np.ndarray
    path: np.ndarray


@jit_inline
def _crash_code(x):
    for i in range(NX):
        if not np.isfinite(x[i]):
            return CRASH_NAN
    if x[X_POS + 2] < GROUND_Z:
        return CRASH_GROUND
    v2 = x[X_VEL] ** 2 + x[X_VEL + 1] ** 2 + x[X_VEL + 2] ** 2
    w2 = x[X_RATE] ** 2 + x[X_RATE + 1] ** 2 + x[X_RATE + 2] ** 2
    d2 = x[X_POS] ** 2 + x[X_POS + 1] ** 2 + x[X_POS + 2] ** 2
    if v2 > MAX_SPEED**2 or w2 > MAX_RATE**2 or d2 > MAX_DIST**2:
        return CRASH_DIVERGED
    return 0


@jit_inline
def log_row(row, t, x, ref, r1, r2, mode, u, eff, ds, omega_cmd):
    """One row of LOG_COLUMNS: true state, reference, residuals, mode, inputs, effectiveness,
    from the detector's state ds its rate residual and lost-fraction estimates, and the rotor
    speed commands."""
    row[L_T] = t
    row[L_X], row[L_Y], row[L_Z] = x[X_POS], x[X_POS + 1], x[X_POS + 2]
    row[L_XR], row[L_YR], row[L_ZR] = ref[REF_POS], ref[REF_POS + 1], ref[REF_POS + 2]
    q = X_QUAT
    row[L_PHI], row[L_THETA], row[L_PSI] = quat_to_euler(x[q], x[q + 1], x[q + 2], x[q + 3])
    row[L_P], row[L_Q], row[L_R] = x[X_RATE], x[X_RATE + 1], x[X_RATE + 2]
    for i in range(N_ROTORS):
        row[L_OMEGA + i] = x[X_ROTOR + i]
        row[L_EFF + i] = eff[i]
    row[L_R1], row[L_R2] = r1, r2
    row[L_MODE] = mode
    for i in range(4):
        row[L_U + i] = u[i]
    row[L_NX], row[L_NX + 1], row[L_NX + 2] = body_z(x[q], x[q + 1], x[q + 2], x[q + 3])
    for i in range(3):
        row[L_NU + i] = ds[DS_RATE + i]
    for i in range(N_ROTORS):
        row[L_LOSS + i] = ds[DS_EST + i]
        row[L_CMD + i] = omega_cmd[i]


# The loop's state: one flat array (scalars, then each component's state), so that a run
# can stop after any tick and go on (quadftc.envs steps it; run_core flies it to the end).
(LS_N, LS_MODE, LS_LOSS_AVG, LS_AIRBORNE, LS_R1, LS_R2, LS_LOGGED, LS_T_END, LS_DONE,
 LS_WINDY) = range(10)
C_X = 10
C_Y = C_X + NX
C_OST = C_Y + NE
C_DS = C_OST + N_OBS_STATE
C_SS = C_DS + N_DET_STATE
C_CS = C_SS + N_SUP_STATE
C_PS = C_CS + N_MSSC_STATE
C_SST = C_PS + N_PID_STATE
C_FS = C_SST + N_SPIN_STATE
C_BIAS = C_FS + N_FAULT_STATE
C_GUST = C_BIAS + 3
C_WIND = C_GUST + 3
C_CMD = C_WIND + 3
C_EFF = C_CMD + N_ROTORS
C_U = C_EFF + N_ROTORS
C_ATT = C_U + 4  # the measurement's attitude trig (euler_trig), for controller and observer
N_CORE = C_ATT + N_ATT
# Where the rotor speed commands of a tick come from (core_advance's source).
SOURCE_BUILTIN, SOURCE_ROTORS, SOURCE_RATES = 0, 1, 2


@jit
def core_init(plant, model, fault, sens, obs, run, wind_cfg, rng, st, mt):
    """Start a run: the vehicle at rest at the path's start, sensors, wind, observer."""
    st[:] = 0.0
    x = st[C_X:C_X + NX]
    y = st[C_Y:C_Y + NE]
    x[X_POS], x[X_POS + 1] = run[R_X0], run[R_Y0]
    x[X_QUAT] = 1.0
    for i in range(N_ROTORS):
        x[X_ROTOR + i] = plant[V_HOVER + i]
    st[C_FS:C_FS + N_FAULT_STATE] = np.nan
    st[C_EFF:C_EFF + N_ROTORS] = 1.0
    metrics_init(mt)
    sensor_init(sens, rng, st[C_BIAS:C_BIAS + 3])
    wind_init(wind_cfg, st[C_GUST:C_GUST + 3], rng)
    # No mean wind and no gusts: the air stays still and its update is skipped.
    windy = (wind_cfg[W_MEAN_X] != 0.0 or wind_cfg[W_MEAN_Y] != 0.0 or wind_cfg[W_MEAN_Z] != 0.0
             or wind_cfg[W_SIG_U] > 0.0 or wind_cfg[W_SIG_V] > 0.0 or wind_cfg[W_SIG_W] > 0.0)
    st[LS_WINDY] = 1.0 if windy else 0.0
    R = np.zeros((3, 3))
    measure(x, sens, R, y, rng, st[C_BIAS:C_BIAS + 3])
    euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], st[C_ATT:C_ATT + N_ATT])
    cmd = st[C_CMD:C_CMD + N_ROTORS]
    for i in range(N_ROTORS):
        cmd[i] = x[X_ROTOR + i]
    observer_init(y, cmd, model, run[R_DT], st[C_OST:C_OST + N_OBS_STATE])
    st[LS_MODE] = MODE_NOMINAL
    st[LS_T_END] = int(round(run[R_DURATION] / run[R_DT])) * run[R_DT]


@jit_inline
def rate_loop(y, action, model, gain, A, mode, u, out):
    """Collective thrust action[0] [N] and body rates action[1:4] [rad/s] to rotor speeds:
    torque = I gain (w_d - w) + w x I w (Eq. 8's rate rows inverted), allocated as the MSSC's
    torques are (the mode's table)."""
    w = (y[E_P], y[E_Q], y[E_R])
    e = (gain * (action[1] - w[0]), gain * (action[2] - w[1]), gain * (action[3] - w[2]))
    iw0, iw1, iw2, ie0, ie1, ie2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for c in range(3):
        iw0 += model[V_I + c] * w[c]
        iw1 += model[V_I + 3 + c] * w[c]
        iw2 += model[V_I + 6 + c] * w[c]
        ie0 += model[V_I + c] * e[c]
        ie1 += model[V_I + 3 + c] * e[c]
        ie2 += model[V_I + 6 + c] * e[c]
    u[0] = action[0]
    u[1] = ie0 + w[1] * iw2 - w[2] * iw1
    u[2] = ie1 + w[2] * iw0 - w[0] * iw2
    u[3] = ie2 + w[0] * iw1 - w[1] * iw0
    allocate(A, TABLE_REWEIGHTED if mode > MODE_PARTIAL else mode, u, model, out)


@jit_inline
def control_tick(source, action, y, att, ref, mode, rotor_est, innov, model, mssc_c, pid_c,
                 spin_c, scheme, cs, ps, sst, A, dt, R, W, wk, u, omega_raw):
    """The rotor speed commands omega_raw [rad/s] and inputs u of one tick: from the action
    (source SOURCE_ROTORS, SOURCE_RATES) or the scenario's controller for the mode; att: y's
    attitude trig (euler_trig)."""
    if source == SOURCE_ROTORS:
        for i in range(N_ROTORS):
            omega_raw[i] = action[i]
        u[0], u[1], u[2], u[3], _ = inputs_of(omega_raw[0], omega_raw[1], omega_raw[2],
                                              omega_raw[3], model)
    elif source == SOURCE_RATES:
        rate_loop(y, action, model, mssc_c[C_K2], A, mode, u, omega_raw)
    elif scheme == SCHEME_SPIN and is_lost_mode(mode):
        spin_control(y, att, ref, mode, rotor_est, model, spin_c, sst, dt, R, W, omega_raw)
        u[0], u[1], u[2], u[3], _ = inputs_of(omega_raw[0], omega_raw[1], omega_raw[2],
                                              omega_raw[3], model)
    elif scheme == SCHEME_PID:
        pid_control(y, att, ref, mode, model, pid_c, ps, dt, R, W, omega_raw, u)
        if mode == MODE_NOMINAL:
            allocate(A, TABLE_NOMINAL, u, model, omega_raw)
        else:
            u[0], u[1], u[2], u[3], _ = inputs_of(omega_raw[0], omega_raw[1],
                                                  omega_raw[2], omega_raw[3], model)
    else:
        nominal = mode == MODE_NOMINAL
        mssc_control(y, att, ref, rotor_est, innov, nominal, model, mssc_c, cs, dt, R, W, wk,
                     u)
        table = TABLE_REWEIGHTED if mode > MODE_PARTIAL else mode
        if mssc_c[C_INC_TAU] > 0.0:  # yaw last in every mode (the lost ones have no yaw)
            allocate_yaw_last(A, table, u, model, omega_raw)
        else:
            allocate(A, table, u, model, omega_raw)


@jit
def policy_control(y, ref, mode, rotor_est, innov, loss_avg, model, mssc_c, pid_c, spin_c, scheme,
                   cs, ps, sst, dt, omega_raw):
    """The built-in controllers as a policy (quadftc.envs.policies): control_tick with the
    loop's allocation for the mode (re-weighted by loss_avg in a partial mode); innov: the
    observer's last rate-row innovation [rad/s^2]."""
    A = allocation_tables(model)
    if mode > MODE_PARTIAL:
        reweight(A, mode - MODE_PARTIAL, 1.0 - min(MAX_REWEIGHT_LOSS, max(0.0, loss_avg)))
    R = np.zeros((3, 3))
    W = np.zeros((3, 3))
    u = np.zeros(4)
    att = np.zeros(N_ATT)
    euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], att)
    control_tick(SOURCE_BUILTIN, np.zeros(4), y, att, ref, mode, rotor_est, innov, model, mssc_c,
                 pid_c, spin_c, scheme, cs, ps, sst, A, dt, R, W, np.zeros(N_WORK), u, omega_raw)


@jit
def core_advance(plant, model, fault, sens, obs, det, mssc_c, pid_c, spin_c, wind_cfg, sup,
                 run, path, rng, st, n_ticks, source, action, log, mt):
    """Fly up to n_ticks ticks of the run in st (or to its end); returns the ticks flown.

    source: SOURCE_BUILTIN (the scenario's controllers and supervisor), SOURCE_ROTORS
    (action = four rotor speed commands [rad/s]) or SOURCE_RATES (action = collective
    thrust [N] and body rates [rad/s] through rate_loop). Everything after the command -
    motors, faults, plant, sensors, observer, detector, supervisor, metrics - is the same.
    """
    # Borrowed views (quadftc._jit): the caller owns the arguments and `owned` the tick's work
    # arrays, kept alive to the end; no reference is counted inside the loop.
    plant, model, fault, sens, obs, det = (borrowed(plant), borrowed(model), borrowed(fault),
                                           borrowed(sens), borrowed(obs), borrowed(det))
    mssc_c, pid_c, spin_c, wind_cfg, sup = (borrowed(mssc_c), borrowed(pid_c), borrowed(spin_c),
                                            borrowed(wind_cfg), borrowed(sup))
    run, path, st, action, log, mt = (borrowed(run), borrowed(path), borrowed(st),
                                      borrowed(action), borrowed(log), borrowed(mt))
    owned = (np.zeros(N_REF), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(N_WORK),
             np.zeros(N_ROTORS), np.zeros(3), np.zeros(3), np.zeros(N_ROTORS),
             np.zeros(N_ROTORS), allocation_tables(model))
    ref, R, W, wk = borrowed(owned[0]), borrowed(owned[1]), borrowed(owned[2]), borrowed(owned[3])
    rotor_est, innov, model_acc = borrowed(owned[4]), borrowed(owned[5]), borrowed(owned[6])
    omega_raw, omega_motor, A = borrowed(owned[7]), borrowed(owned[8]), borrowed(owned[9])
    dt, duration = run[R_DT], run[R_DURATION]
    n_steps = int(round(duration / dt))
    log_every = int(run[R_LOG_EVERY])
    x = st[C_X:C_X + NX]
    y = st[C_Y:C_Y + NE]
    ost = st[C_OST:C_OST + N_OBS_STATE]
    ds = st[C_DS:C_DS + N_DET_STATE]
    ss = st[C_SS:C_SS + N_SUP_STATE]
    cs = st[C_CS:C_CS + N_MSSC_STATE]
    ps = st[C_PS:C_PS + N_PID_STATE]
    sst = st[C_SST:C_SST + N_SPIN_STATE]
    fs = st[C_FS:C_FS + N_FAULT_STATE]
    bias = st[C_BIAS:C_BIAS + 3]
    gust = st[C_GUST:C_GUST + 3]
    wind = st[C_WIND:C_WIND + 3]
    omega_cmd = st[C_CMD:C_CMD + N_ROTORS]
    eff = st[C_EFF:C_EFF + N_ROTORS]
    u = st[C_U:C_U + 4]
    att = st[C_ATT:C_ATT + N_ATT]
    fault_t = run[R_FAULT_T]
    has_fault = fault_t >= 0.0
    scheme = int(sup[U_SCHEME])
    windy = st[LS_WINDY] > 0.5
    mode = int(st[LS_MODE])
    loss_avg = st[LS_LOSS_AVG]
    airborne = st[LS_AIRBORNE] > 0.5
    r1, r2 = st[LS_R1], st[LS_R2]
    n_logged = int(st[LS_LOGGED])
    omax, omin = plant[V_OMAX], plant[V_OMIN]
    if mode > MODE_PARTIAL:
        reweight(A, mode - MODE_PARTIAL, 1.0 - min(MAX_REWEIGHT_LOSS, max(0.0, loss_avg)))
    for i in range(3):  # the observer's last rate-row innovation; each tick renews it below
        innov[i] = ost[OS_INNOV + i]
    flown = 0

    while flown < n_ticks and st[LS_DONE] < 0.5:
        n = int(st[LS_N])
        if n >= n_steps:
            st[LS_DONE] = 1.0
            break
        t = n * dt
        reference(path, t, ref)
        ex, ey, ez = x[X_POS] - ref[REF_POS], x[X_POS + 1] - ref[REF_POS + 1], x[X_POS + 2] - ref[
            REF_POS + 2]
        err = np.sqrt(ex * ex + ey * ey + ez * ez)

        # Controller for this tick, allocator, motors' range clip.
        for i in range(N_ROTORS):  # the observer's rotor-speed estimate, passed on by the loop
            rotor_est[i] = ost[OS_ROTOR + i]
        control_tick(source, action, y, att, ref, mode, rotor_est, innov, model, mssc_c, pid_c,
                     spin_c, scheme, cs, ps, sst, A, dt, R, W, wk, u, omega_raw)
        bad = False
        for i in range(4):
            bad = bad or not (np.isfinite(u[i]) and np.isfinite(omega_raw[i]))
        if bad:  # a controller that returns NaN ends the run; it is never clipped away
            mt[M_CRASH] = CRASH_NAN
            mt[M_CRASH_T] = t
            st[LS_T_END] = t
            st[LS_DONE] = 1.0
            break
        for i in range(N_ROTORS):
            omega_cmd[i] = min(omax, max(omin, omega_raw[i]))
            omega_motor[i] = omega_cmd[i]
        if has_fault and t >= fault_t - FAULT_EPS_S:  # ground truth: the plant only
            fault_step(fault, t, x, fs, eff, omega_motor)
        at_limit = False
        for i in range(N_ROTORS):
            if eff[i] > 0.0 and omega_cmd[i] >= omax * (1.0 - LIMIT_TOL):
                at_limit = True

        q = X_QUAT
        cos_tilt = body_z(x[q], x[q + 1], x[q + 2], x[q + 3])[2]  # R33
        metrics_update(mt, t, dt, err, ref[REF_POS + 2] - x[X_POS + 2], x[X_RATE + 2], cos_tilt,
                       fault_t, has_fault, at_limit, duration)
        if log_every > 0 and n % log_every == 0 and n_logged < log.shape[0]:
            log_row(log[n_logged], t, x, ref, r1, r2, mode, u, eff, ds, omega_cmd)
            n_logged += 1

        if windy:
            wind_step(wind_cfg, gust, dt, rng, wind)
        rk4_step(x, omega_motor, eff, wind, plant, dt)
        airborne = ground_support(x, airborne)
        st[LS_N] = n + 1
        flown += 1
        code = _crash_code(x)
        if code > 0:
            mt[M_CRASH] = code
            mt[M_CRASH_T] = t + dt
            st[LS_T_END] = t + dt
            st[LS_DONE] = 1.0
            break

        # Sensors, observer, detector, supervisor: the mode for the next tick.
        measure(x, sens, R, y, rng, bias)
        euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], att)  # once, for observer and controller
        observer_step(ost, y, att, omega_cmd, model, obs, dt)
        r1 = y[E_PHI] - ost[OS_X + E_PHI]  # residuals of Sec. 3.1
        r2 = y[E_THETA] - ost[OS_X + E_THETA]
        for i in range(3):
            innov[i] = ost[OS_INNOV + i]
            model_acc[i] = ost[OS_MODEL_ACC + i]
        estimate_loss(ds, innov, rotor_est, model, det, dt)
        filter_innovation(ds, innov, model_acc, det, dt)
        detector_step(ds, r1, r2, rotor_est, t + dt, det, model)
        iso = int(ds[DS_MOTOR])
        est = loss_evidence(ds, iso, det) if iso > 0 else 0.0
        new_mode = supervisor_step(ss, iso, ds[DS_SEVERITY], est, t + dt, sup)
        if new_mode > MODE_PARTIAL:
            # Partial loss: re-weight with the lost-thrust estimate, averaged over
            # PARTIAL_AVG_S once the switch is made (it keeps refining).
            # It starts, and restarts once when the step is known, from the supervisor's
            # estimate (loss_estimate).
            k = new_mode - MODE_PARTIAL
            if mode != new_mode or onset_ready(ds, det):
                loss_avg = loss_estimate(ds, k, det)
            loss_avg += dt / PARTIAL_AVG_S * (ds[DS_EST + k - 1] - loss_avg)
            reweight(A, k, 1.0 - min(MAX_REWEIGHT_LOSS, max(0.0, loss_avg)))
        elif new_mode != mode and is_lost_mode(new_mode):
            # The rotor is commanded off from here: its loss is no longer observable, and the
            # estimator would read the spin-down. Keep the estimate the switch was made on.
            loss_avg = switch_estimate(ds, new_mode, det)
        mode = new_mode
        if int(st[LS_N]) >= n_steps:
            st[LS_DONE] = 1.0

    st[LS_MODE] = mode
    st[LS_LOSS_AVG] = loss_avg
    st[LS_AIRBORNE] = 1.0 if airborne else 0.0
    st[LS_R1], st[LS_R2] = r1, r2
    st[LS_LOGGED] = n_logged
    keep_alive(owned)  # the arrays behind the borrowed work views live to here
    return flown


@jit
def core_finish(path, run, st, log, mt):
    """Close a run: the state at its end in the log, the detection and mode metrics;
    returns rows logged."""
    x = st[C_X:C_X + NX]
    ds = st[C_DS:C_DS + N_DET_STATE]
    ss = st[C_SS:C_SS + N_SUP_STATE]
    mode = int(st[LS_MODE])
    n_logged = int(st[LS_LOGGED])
    t_end = st[LS_T_END] if st[LS_DONE] > 0.5 else st[LS_N] * run[R_DT]
    ref = np.zeros(N_REF)
    if int(run[R_LOG_EVERY]) > 0 and mt[M_CRASH] == 0 and n_logged < log.shape[0]:
        reference(path, t_end, ref)  # the state at the end of the flight
        log_row(log[n_logged], t_end, x, ref, st[LS_R1], st[LS_R2], mode, st[C_U:C_U + 4],
                st[C_EFF:C_EFF + N_ROTORS], ds, st[C_CMD:C_CMD + N_ROTORS])
        n_logged += 1
    mt[M_T_END] = t_end
    mt[M_DET] = ds[DS_DETECTED]
    mt[M_DET_T] = ds[DS_TIME] if ds[DS_DETECTED] > 0.5 else -1.0
    mt[M_ISO] = ds[DS_MOTOR]
    mt[M_SWITCH_T] = ss[SS_SWITCH_T] if mode > MODE_NOMINAL else -1.0
    mt[M_MODE] = ss[SS_MODE]
    # The isolated rotor's lost fraction as last estimated: the re-weighting's average in a
    # partial mode, the estimate at the switch in a lost mode, else the estimator's value.
    k = int(ds[DS_MOTOR])
    if k > 0:
        est = st[LS_LOSS_AVG] if mode > MODE_NOMINAL else ds[DS_EST + k - 1]
        mt[M_SEVERITY] = min(1.0, max(0.0, est))
    else:
        mt[M_SEVERITY] = -1.0
    return n_logged


@jit
def run_core(plant, model, fault, sens, obs, det, mssc_c, pid_c, spin_c, wind_cfg, sup, run,
             path, rng, log, mt):
    """One run to its end; fills log (rows of LOG_COLUMNS) and mt (metrics); returns rows
    logged. rng: the run's numpy Generator (sensor noise, gusts)."""
    st = np.zeros(N_CORE)
    core_init(plant, model, fault, sens, obs, run, wind_cfg, rng, st, mt)
    n_steps = int(round(run[R_DURATION] / run[R_DT]))
    # np.int64: a bare constant would be typed Literal[int](0), a second compile of
    # core_advance beside the envs' int64 source
    core_advance(plant, model, fault, sens, obs, det, mssc_c, pid_c, spin_c, wind_cfg, sup,
                 run, path, rng, st, n_steps, np.int64(SOURCE_BUILTIN), np.zeros(4), log, mt)
    return core_finish(path, run, st, log, mt)


@jit_parallel
def run_batch(plant, model, fault, sens, obs, det, mssc_c, pid_c, spin_c, wind_cfg, sup, run,
              path, rngs, logs, mts, n_logged):
    """Many runs in parallel over cores; row i of every input is run i."""
    for j in prange(plant.shape[0]):
        i = np.int64(j)
        n_logged[i] = run_core(plant[i], model[i], fault[i], sens[i], obs[i], det[i],
                               mssc_c[i], pid_c[i], spin_c[i], wind_cfg[i], sup[i], run[i],
                               path[i], rngs[i], logs[i], mts[i])


@dataclasses.dataclass(frozen=True)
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


def _metrics(scn: Scenario, mt: np.ndarray, wall: float) -> dict:
    first = scn.first_fault
    return metrics_dict(mt, [f.as_dict() for f in scn.faults], 0 if first is None else first.motor,
                        0.0 if first is None else first.at, scn.duration, scn.dt, wall)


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
    return Result(scn, _metrics(scn, mt, wall), log)


def _stack(column: tuple[np.ndarray, ...]) -> np.ndarray:
    """Rows of one packed component, zero-padded to the longest (paths differ in length)."""
    n = max(len(a) for a in column)
    out = np.zeros((len(column), n))
    for i, a in enumerate(column):
        out[i, :len(a)] = a
    return out


def simulate_batch(scenarios: list[Scenario], keep_logs: bool = False) -> list[Result]:
    """Run many scenarios through the same compiled core, in parallel over cores.

    With keep_logs each run keeps its time series (rows up to the longest run's); without,
    none is kept.
    """
    if not scenarios:
        return []
    warm_up()
    packs = [s.pack() for s in scenarios]
    stacked = [_stack(col) for col in zip(*packs, strict=True)]
    n = len(scenarios)
    nrow = max(1, *(s.n_log for s in scenarios)) if keep_logs else 1
    if not keep_logs:
        stacked[Packed._fields.index("run")][:, R_LOG_EVERY] = 0.0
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
        out.append(Result(s, _metrics(s, mts[i], wall),
                          logs[i, : n_logged[i]] if keep_logs else logs[i, :0]))
    return out
