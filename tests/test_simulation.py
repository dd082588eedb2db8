"""The loop: tracking on every vehicle and path, crash handling, seeds, batch = single,
symmetry, scenario bounds."""

import json

import numpy as np
import pytest

from quadftc import (
    PATH_NAMES,
    PRESET_NAMES,
    Fault,
    MSSCConfig,
    Scenario,
    SensorConfig,
    preset,
    simulate,
    simulate_batch,
)
from quadftc.control.gains import mssc_gains, observer_gains
from quadftc.metrics import CRASH_REASONS, M_CRASH, N_METRICS
from quadftc.simulation import N_LOG, Packed, run_core
from quadftc.studies.scenarios import PHYSICAL_STUDY

PAPER = preset("paper")


def test_healthy_tracking_on_every_preset_and_path():
    """Issue target: noise 0.002 rad / 0.01 rad/s, RMSE <= 5 cm, no false alarm, on hover, the
    paper's path, a 2 m circle at 2 m/s, a 2.2 m/s figure-eight, a 3 m/s line, 5 waypoints
    (measured: 0.03-1.9 cm)."""
    scns = []
    for name in PRESET_NAMES:
        v = preset(name)
        base = PHYSICAL_STUDY.with_(plant=v, faults=(), log_every=0, mssc=mssc_gains(v),
                                    observer=observer_gains(v, PHYSICAL_STUDY.observer))
        scns += [base.with_(path=PATH_NAMES[p]) for p in PATH_NAMES]
    for scn, res in zip(scns, simulate_batch(scns), strict=True):
        m = res.metrics
        label = (scn.plant.name, scn.path.type)
        assert not m["crashed"] and not m["false_alarm"], label
        assert m["rmse_pre_fault_m"] <= 0.05, (label, m["rmse_pre_fault_m"])


def test_paper_mssc_tracks_paper_path_noise_free():
    m = simulate(Scenario(scheme="mssc", log_every=0)).metrics
    assert m["rmse_pre_fault_m"] < 0.008  # 0.0069-0.0071 under last-bit rounding changes
    assert m["max_error_pre_fault_m"] < 0.05
    assert not m["crashed"] and m["sim_time_s"] == pytest.approx(50.0)


def test_theorem2_gain_condition_checked():
    with pytest.raises(ValueError, match="Theorem 2"):
        MSSCConfig(k1=0.5, k2=0.5)


def test_a_lost_rotor_without_switching_flips_then_hits_the_ground():
    res = simulate(Scenario(scheme="mssc", faults=Fault(1, 12.0), duration=20.0, log_every=1))
    m = res.metrics
    assert 12.0 < m["flip_time_s"] < 12.5  # measured 12.27: an event, not the end
    assert m["max_tilt_deg"] > 90.0
    assert m["crashed"] and m["crash_reason"] == "ground"
    assert m["flip_time_s"] < m["crash_time_s"] < 14.0
    assert np.isfinite(res.log).all()
    assert res.log[-1, 0] < m["crash_time_s"]


def test_nan_ends_run_with_reason_nan_and_json_stays_valid():
    scn = Scenario(duration=1.0, log_every=1)
    pk = scn.pack()
    mssc = pk.mssc.copy()
    mssc[0] = np.nan  # a NaN gain, past validation: the loop must still end cleanly
    pk = pk._replace(mssc=mssc)
    log = np.zeros((scn.n_log, N_LOG))
    mt = np.zeros(N_METRICS)
    n = run_core(*pk, scn.rng(), log, mt)
    assert CRASH_REASONS[int(mt[M_CRASH])] == "nan"
    assert np.isfinite(log[:n]).all()
    from quadftc.metrics import metrics_dict

    json.dumps(metrics_dict(mt, [], 0, 0.0, 1.0, 1e-3, 0.0), allow_nan=False)


def test_same_seed_same_result_other_seed_differs():
    scn = PHYSICAL_STUDY.with_(duration=5.0, faults=())
    a, b = simulate(scn), simulate(scn)
    c = simulate(scn.with_(seed=8))
    assert np.array_equal(a.log, b.log)
    assert not np.array_equal(a.log, c.log)


def test_batch_gives_the_same_numbers_as_single_runs():
    """Mixed vehicles, paths (tables of different lengths), faults and noise in one batch."""
    base = PHYSICAL_STUDY.with_(duration=24.0)
    scns = [base.with_(seed=1, faults=Fault(1, 22.0)),
            base.with_(seed=2, plant=preset("x500"), mssc=mssc_gains(preset("x500")),
                       path=PATH_NAMES["figure8"], faults=Fault(3, 21.0, type="stuck", speed=0.0)),
            base.with_(seed=3, faults=(), path=PATH_NAMES["waypoints"]),
            base.with_(seed=4, scheme="aftc", plant=preset("crazyflie"),
                       mssc=mssc_gains(preset("crazyflie")), faults=Fault(4, 20.0, 0.5))]
    batch = simulate_batch(scns, keep_logs=True)
    for scn, rb in zip(scns, batch, strict=True):
        rs = simulate(scn)
        assert np.array_equal(rs.log, rb.log)
        ms = {k: v for k, v in rs.metrics.items() if k != "wall_time_s"}
        mb = {k: v for k, v in rb.metrics.items() if k != "wall_time_s"}
        assert ms == mb


def test_mirror_symmetry_between_front_rotors_of_an_x():
    """Without rotor drag torque and momentum the x500 is mirror-symmetric in y: losing
    motor 1 (front-right) mirrors losing motor 3 (front-left)."""
    plant = preset("x500").with_(drag_torque_coefficient=0.0, rotor_inertia_kg_m2=0.0,
                                 rotational_drag_n_m_s=(0.0, 0.0, 0.0))
    base = Scenario(plant=plant, path=PATH_NAMES["hover"], scheme="mssc", duration=12.3,
                    log_every=1, mssc=MSSCConfig(boundary=0.05, deriv_tau=0.02))
    a = simulate(base.with_(faults=Fault(1, 12.0))).series
    b = simulate(base.with_(faults=Fault(3, 12.0))).series
    n = min(len(a["t_s"]), len(b["t_s"]))
    assert np.allclose(a["y_m"][:n], -b["y_m"][:n], atol=1e-9)
    assert np.allclose(a["phi_rad"][:n], -b["phi_rad"][:n], atol=1e-9)
    assert np.allclose(a["theta_rad"][:n], b["theta_rad"][:n], atol=1e-9)
    assert np.allclose(a["omega2_rad_s"][:n], b["omega4_rad_s"][:n], atol=1e-6)
    assert np.abs(a["phi_rad"][:n]).max() > 0.1


def test_take_off_below_the_paths_first_point():
    from quadftc import LinePath

    line = LinePath(start_m=(3.0, -2.0, 1.0), end_m=(10.0, -2.0, 1.0))
    s = simulate(Scenario(path=line, duration=2.0, faults=(), log_every=1)).series
    assert (s["x_m"][0], s["y_m"][0], s["z_m"][0]) == (3.0, -2.0, 0.0)


SCENARIO_BAD = [
    (dict(duration=0.0), "duration"),
    (dict(duration=5e-4), "shorter than one step"),
    (dict(duration=4000.0), "duration"),
    (dict(dt=0.05), "dt"),
    (dict(dt=0.01, plant=preset("x500")), "too long for vehicle 'x500'"),
    (dict(seed=-1), "seed"),
    (dict(seed=2**32), "seed"),
    (dict(seed=1.5), "seed"),
    (dict(log_every=-1), "log_every"),
    (dict(log_every=1, duration=3600.0, dt=1e-4), "raise log_every"),
    (dict(scheme="lqr"), "scheme"),
    (dict(switch_delay=-1.0), "switch_delay"),
    (dict(partial_threshold=2.0), "partial_threshold"),
]


@pytest.mark.parametrize("changes,needle", SCENARIO_BAD)
def test_bad_scenarios_refused(changes, needle):
    with pytest.raises(ValueError, match=needle):
        Scenario(faults=(), **changes)


def test_packed_arrays_have_their_documented_layout():
    from quadftc.control.mssc import N_MSSC
    from quadftc.control.pid import N_PID
    from quadftc.control.spinning import N_SPIN
    from quadftc.control.supervision import N_SUPERVISOR
    from quadftc.fdi.detection import N_DETECTOR
    from quadftc.fdi.observer import N_OBSERVER
    from quadftc.plant.disturbances import N_WIND
    from quadftc.plant.faults import N_FAULT
    from quadftc.plant.sensors import N_SENSOR
    from quadftc.plant.vehicle import N_VEHICLE
    from quadftc.simulation import N_RUN

    pk = Scenario(scheme="spin").pack()
    sizes = {"plant": N_VEHICLE, "model": N_VEHICLE, "faults": N_FAULT, "sensors": N_SENSOR,
             "observer": N_OBSERVER, "detector": N_DETECTOR, "mssc": N_MSSC, "pid": N_PID,
             "spin": N_SPIN, "wind": N_WIND, "supervisor": N_SUPERVISOR, "run": N_RUN}
    assert set(sizes) | {"path"} == set(Packed._fields)
    for name, n in sizes.items():
        assert getattr(pk, name).shape == (n,), name
    assert Scenario(scheme="aftc").pack().spin.shape == (N_SPIN,)


def test_log_columns_match_their_slots():
    from quadftc import simulation as S

    slots = {"t_s": S.L_T, "x_m": S.L_X, "z_ref_m": S.L_ZR, "theta_rad": S.L_THETA,
             "r_rad_s": S.L_R, "omega1_rad_s": S.L_OMEGA, "r1_rad": S.L_R1, "mode": S.L_MODE,
             "u1_N": S.L_U, "thrust_dir_x": S.L_NX, "eff1": S.L_EFF}
    for name, slot in slots.items():
        assert S.LOG_COLUMNS[slot] == name
    assert S.LOG_COLUMNS[S.L_NU] == "nu_p_rad_s2" and S.LOG_COLUMNS[S.L_LOSS] == "loss1"
    assert S.LOG_COLUMNS[S.L_CMD] == "cmd1_rad_s"
    assert S.N_LOG == len(S.LOG_COLUMNS) == S.L_CMD + 4


def test_effectiveness_is_logged_as_flown():
    s = simulate(Scenario(faults=Fault(2, 5.0, 0.4), duration=6.0, log_every=100)).series
    assert s["eff2"][s["t_s"] < 5.0].min() == 1.0
    assert s["eff2"][s["t_s"] >= 5.0].max() == pytest.approx(0.6)
    assert s["eff1"].min() == 1.0


def test_sensor_noise_reaches_the_residuals():
    """More attitude noise, larger residual spread (Luenberger, healthy hover)."""
    base = PHYSICAL_STUDY.with_(faults=(), path=PATH_NAMES["hover"], duration=20.0)
    spreads = []
    for noise in (0.0005, 0.002, 0.008):
        s = simulate(base.with_(sensors=SensorConfig(angle_noise_rad=noise))).series
        spreads.append(np.std(s["r1_rad"][s["t_s"] > 12.0]))
    assert spreads[0] < spreads[1] < spreads[2]
    assert spreads[2] / spreads[0] == pytest.approx(16.0, rel=0.25)  # linear in the noise


def test_logged_series_and_metrics_tell_the_same_flight():
    """Logged every tick, the series recomputes the metrics the loop accumulates: RMSE and
    peak error before and after the fault, altitude loss, largest tilt (from the logged
    thrust direction), yaw rate, and the time a healthy rotor is commanded at its limit
    (motor 2 lost at 22 s in the report's setting: about 0.4 s at the limit)."""
    from quadftc.simulation import LIMIT_TOL

    scn = PHYSICAL_STUDY.with_(faults=Fault(2, 22.0), duration=24.0, log_every=1)
    r = simulate(scn)
    s, m = r.series, r.metrics
    n = len(s["t_s"]) - 1  # the last row is the flight's end state, after the last tick
    t = s["t_s"][:n]
    err = np.sqrt(sum((s[f"{c}_m"][:n] - s[f"{c}_ref_m"][:n]) ** 2 for c in "xyz"))
    pre, post = t < 22.0, t >= 22.0
    assert m["rmse_pre_fault_m"] == pytest.approx(np.sqrt(np.mean(err[pre] ** 2)), rel=1e-9)
    assert m["rmse_post_fault_m"] == pytest.approx(np.sqrt(np.mean(err[post] ** 2)), rel=1e-9)
    assert m["max_error_pre_fault_m"] == pytest.approx(err[pre].max(), rel=1e-12)
    assert m["max_error_post_fault_m"] == pytest.approx(err[post].max(), rel=1e-12)
    deficit = s["z_ref_m"][:n] - s["z_m"][:n]
    assert m["altitude_loss_m"] == pytest.approx(max(0.0, deficit[post].max()), rel=1e-12)
    tilt = np.degrees(np.arccos(np.clip(s["thrust_dir_z"][:n].min(), -1.0, 1.0)))
    assert m["max_tilt_deg"] == pytest.approx(tilt, rel=1e-9)
    assert m["max_abs_yaw_rate_rad_s"] == pytest.approx(np.abs(s["r_rad_s"][:n]).max(),
                                                        rel=1e-12)
    omax = scn.plant.speed_max_rad_s
    cmd = np.stack([s[f"cmd{i}_rad_s"][:n] for i in range(1, 5)])
    eff = np.stack([s[f"eff{i}"][:n] for i in range(1, 5)])
    limit = np.any((eff > 0.0) & (cmd >= omax * (1.0 - LIMIT_TOL)), axis=0)
    assert 0.2 < m["time_at_motor_limit_s"] < 1.0
    assert m["time_at_motor_limit_s"] == pytest.approx(limit[post].sum() * scn.dt, rel=1e-9)


def test_a_flight_ends_at_each_bound_on_each_axis_alone():
    """Divergence is speed over MAX_SPEED, body rate over MAX_RATE or distance over MAX_DIST
    along any one axis; ground contact below GROUND_Z; any non-finite slot is NaN. Just
    inside every bound the flight goes on."""
    from quadftc.metrics import CRASH_DIVERGED, CRASH_GROUND, CRASH_NAN
    from quadftc.plant.model import NX, X_POS, X_QUAT, X_RATE, X_VEL
    from quadftc.simulation import GROUND_Z, MAX_DIST, MAX_RATE, MAX_SPEED, _crash_code

    def state(slot=None, value=0.0):
        x = np.zeros(NX)
        x[X_QUAT] = 1.0
        x[X_POS + 2] = 1.0
        if slot is not None:
            x[slot] = value
        return x

    assert _crash_code(state()) == 0
    for base, bound in ((X_VEL, MAX_SPEED), (X_RATE, MAX_RATE), (X_POS, MAX_DIST)):
        for axis in range(3):
            for sign in (1.0, -1.0) if base + axis != X_POS + 2 else (1.0,):  # -z: ground
                assert _crash_code(state(base + axis, sign * bound * 1.001)) == CRASH_DIVERGED
                assert _crash_code(state(base + axis, sign * bound * 0.999)) == 0
    assert _crash_code(state(X_POS + 2, GROUND_Z * 1.01)) == CRASH_GROUND
    assert _crash_code(state(X_POS + 2, GROUND_Z * 0.99)) == 0
    for slot in range(NX):
        assert _crash_code(state(slot, np.nan)) == CRASH_NAN
        assert _crash_code(state(slot, np.inf)) == CRASH_NAN


@pytest.mark.parametrize("scheme", ["aftc", "pid", "spin"])
def test_logged_inputs_are_the_mixer_of_the_logged_commands(scheme):
    """u1-u4 in the series are Eq. (14) applied to the rotor commands (both before and after
    the switch to the scheme's lost-rotor mode) on every tick where no command is clipped;
    after aftc's switch only u1-u3, the inputs its three rotors still serve."""
    base = PHYSICAL_STUDY if scheme == "spin" else Scenario(scheme=scheme)
    scn = base.with_(faults=Fault(3, 6.0), duration=8.0, log_every=1)
    s = simulate(scn).series
    v = scn.plant
    cmd = np.stack([s[f"cmd{i}_rad_s"] for i in range(1, 5)])
    u = np.stack([s["u1_N"], s["u2_Nm"], s["u3_Nm"], s["u4_Nm"]])
    lost = s["mode"] > 0
    assert set(s["mode"][lost]) == {3.0}
    off = np.zeros_like(cmd, dtype=bool)  # rotors the lost mode commands off by design
    off[2, lost] = True
    if scheme != "aftc":  # the two-rotor modes switch the opposite rotor off too
        off[v.opposite(3) - 1, lost] = True
    inside = (cmd > v.speed_min_rad_s) & (cmd < v.speed_max_rad_s)
    free = np.all(np.where(off, cmd == 0.0, inside), axis=0)
    assert free[~lost].sum() > 100
    # Both modes are checked, except aftc's: on the paper's vehicle its three-rotor allocation
    # holds a rotor at 0 on nearly every tick (6 of 1,970 unclipped, measured).
    assert free[lost].sum() > (0 if scheme == "aftc" else 100)
    want = v.mixer @ (cmd * np.abs(cmd))
    scale = np.abs(want).max(axis=1, keepdims=True)  # per input: N, then N m
    close = np.abs(u - want) <= 1e-9 * scale
    if scheme == "aftc":  # Eq. (33)-(35) give up yaw: u4 stays the MSSC's unmet demand
        close[3, lost] = True
    assert close[:, free].all()


@pytest.mark.parametrize("name", ["paper", "physical", "x450"])
def test_pid_of_ref8_tracks_the_paper_path_on_each_vehicle(name):
    """The PID baseline (Fig. 4's controller) flies the paper's path healthy: RMSE 0.014-0.024 m
    and peak error 0.064-0.067 m measured on these three vehicles (bounds: about 1.3x)."""
    m = simulate(Scenario(plant=preset(name), scheme="pid", log_every=0)).metrics
    assert not m["crashed"] and m["rmse_pre_fault_m"] < 0.032
    assert m["max_error_pre_fault_m"] < 0.09


@pytest.mark.parametrize("k", [1, 3])
def test_builtin_policy_in_a_partial_mode_gives_the_derated_rotor_its_nominal_thrust(k):
    """policy_control (the environments' BuiltinPolicy) in mode 'motor k partly lost' with a
    lost fraction s: rotor k's command is raised so that (1 - s) Omega_k^2 is the nominal
    Omega_k^2, the others keep theirs; s is taken within [0, 0.9] (MAX_REWEIGHT_LOSS)."""
    from quadftc.control.mssc import N_MSSC_STATE
    from quadftc.control.pid import N_PID_STATE
    from quadftc.control.spinning import N_SPIN_STATE
    from quadftc.control.supervision import MODE_NOMINAL, MODE_PARTIAL
    from quadftc.paths.evaluate import N_REF, REF_POS
    from quadftc.simulation import MAX_REWEIGHT_LOSS, policy_control

    scn = PHYSICAL_STUDY.with_(faults=())
    pk = scn.pack()
    y, ref = np.zeros(12), np.zeros(N_REF)
    y[4], ref[REF_POS + 2] = 0.98, 1.0  # E_Z: 2 cm low, so u1 is above hover
    rotor = scn.vehicle.hover_speeds

    def command(mode, s):
        out = np.zeros(4)
        policy_control(y, ref, mode, rotor, np.zeros(3), s, pk.model, pk.mssc, pk.pid, pk.spin, 0,
                       np.zeros(N_MSSC_STATE), np.zeros(N_PID_STATE), np.zeros(N_SPIN_STATE),
                       scn.dt, out)
        return out

    nominal = command(MODE_NOMINAL, 0.0)
    assert 0.0 < nominal.min() and nominal.max() < scn.vehicle.speed_max_rad_s
    others = np.arange(4) != k - 1
    for s, used in [(0.3, 0.3), (0.95, MAX_REWEIGHT_LOSS), (-0.1, 0.0)]:
        got = command(MODE_PARTIAL + k, s)
        assert got[others] == pytest.approx(nominal[others], rel=1e-12)
        assert (1.0 - used) * got[k - 1] ** 2 == pytest.approx(nominal[k - 1] ** 2, rel=1e-12)


def test_tracking_forms_desired_angle_rates_are_the_derivative_of_eq29_along_the_path():
    """MSSC tracking form: with the feedback part zero (first tick), the derivative it gives
    Eq. (29)'s desired angles is d/dt of asin(-ux), asin(uy / cos theta_d) with
    (ux, uy) = -(R^T a)_xy / g, the body turning at w (R' = R [w]x) and the path's
    acceleration a + j t; checked against central differences of that formula, with a yaw
    rate so that every term of w x R^T a counts."""
    from scipy.linalg import expm

    from quadftc.control.mssc import N_MSSC_STATE, N_WORK, W_X1D_DOT, _desired_angle_rates
    from quadftc.paths.evaluate import N_REF, REF_ACC, REF_JERK

    g = 9.81
    w, a, j = np.array([0.4, -0.3, 0.8]), np.array([1.2, -0.7, 0.3]), np.array([0.5, 0.9, -0.4])
    skew = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    R0 = expm(np.array([[0.0, -0.3, 0.2], [0.3, 0.0, -0.1], [-0.2, 0.1, 0.0]]))

    def angles(t):
        b = (R0 @ expm(skew * t)).T @ (a + j * t)
        ux, uy = -b[0] / g, -b[1] / g
        th = np.arcsin(-ux)
        return np.array([np.arcsin(uy / np.cos(th)), th]), ux, uy

    h = 1e-5
    want = (angles(h)[0] - angles(-h)[0]) / (2 * h)
    (_, th), ux, uy = angles(0.0)
    y, ref, wk = np.zeros(12), np.zeros(N_REF), np.zeros(N_WORK)
    y[7], y[9], y[11] = w  # E_P, E_Q, E_R
    ref[REF_ACC:REF_ACC + 3], ref[REF_JERK:REF_JERK + 3] = a, j
    _desired_angle_rates(y, ref, R0, wk, np.zeros(N_MSSC_STATE), ux, uy, th, 0.05, 1e-3,
                         True, g)
    assert wk[W_X1D_DOT + 3:W_X1D_DOT + 5] == pytest.approx(want, rel=1e-7)


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
def test_the_loops_attitude_trig_is_that_of_the_measurement_the_controller_reads(kind):
    """The loop computes the sensed attitude's sines and cosines once a tick for the controller
    and the observer (C_ATT, OS_ATT_Y). Stopped after any tick, both hold exactly euler_trig
    of the measurement in the loop's state: a stale copy would be the previous tick's, off
    by the attitude's motion over 1 ms (noise on, so it moves every tick)."""
    import quadftc.simulation as S
    from quadftc import ObserverConfig
    from quadftc.fdi.observer import OS_ATT_Y, OS_Y
    from quadftc.plant.model import E_PHI, E_PSI, E_THETA, N_ATT, euler_trig

    scn = PHYSICAL_STUDY.with_(observer=ObserverConfig(kind=kind), log_every=0)
    p, rng = scn.pack(), scn.rng()
    st, mt = np.zeros(S.N_CORE), np.zeros(N_METRICS)
    S.core_init(p.plant, p.model, p.faults, p.sensors, p.observer, p.run, p.wind, rng, st, mt)
    moved = 0.0
    for n in (1, 7, 500):
        before = st[S.C_ATT:S.C_ATT + N_ATT].copy()
        S.core_advance(p.plant, p.model, p.faults, p.sensors, p.observer, p.detector, p.mssc,
                       p.pid, p.spin, p.wind, p.supervisor, p.run, p.path, rng, st, np.int64(n),
                       np.int64(S.SOURCE_BUILTIN), np.zeros(4),
                       np.zeros((1, len(S.LOG_COLUMNS))), mt)
        y = st[S.C_Y:S.C_Y + 12]
        expect = np.zeros(N_ATT)
        euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], expect)
        np.testing.assert_array_equal(st[S.C_ATT:S.C_ATT + N_ATT], expect)
        ost = st[S.C_OST:S.C_DS]
        np.testing.assert_array_equal(ost[OS_Y:OS_Y + 12], y)
        np.testing.assert_array_equal(ost[OS_ATT_Y:OS_ATT_Y + N_ATT], expect)
        moved = max(moved, float(np.abs(expect - before).max()))
    assert moved > 1e-4  # the noise (0.002 rad) moves the trig between the checks
