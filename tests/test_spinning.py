"""The spinning two-rotor controller: equilibrium, linearisation, survival on every path."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst
from vehicles import FAST_MOTORS, LEAN, LOW_TW, PLUS, RACER, SLOW_SPIN, STRETCHED

from quadftc import (
    PATH_NAMES,
    Fault,
    SpinConfig,
    preset,
    simulate,
    simulate_batch,
    spinning_equilibrium,
)
from quadftc.control.gains import mssc_gains
from quadftc.control.spinning import (
    GAIN_CAP,
    MIN_VERTICAL,
    S_BLOCKS,
    S_VCOS,
    S_VSCALE,
    _coupling_zeros,
    _unactuated,
    gain_table,
    hypothesis_vehicle,
    recovery_lines,
    recovery_plan,
    reduced_model,
    relaxed_hover,
    stiff_integral,
    uncontrollable_spin,
    vertical_force,
    vertical_scale_at,
    vertical_scale_cosines,
)
from quadftc.plant.model import (
    NX,
    X_QUAT,
    X_RATE,
    X_ROTOR,
    attitude_trig,
    plant_deriv,
    rotation_matrix,
)
from quadftc.studies.envelope import envelope_scenarios
from quadftc.studies.scenarios import PHYSICAL_STUDY

PHYSICAL = preset("physical")
SHORT = PHYSICAL_STUDY.with_(path=PATH_NAMES["hover"], duration=25.0, log_every=0,
                             faults=Fault(1, 12.0))


def _state_at(eq) -> np.ndarray:
    """The plant state at a relaxed hover: at rest, the primary axis turned to earth z."""
    n = eq.axis
    x = np.zeros(NX)
    ax = np.cross(n, [0.0, 0.0, 1.0])
    s = np.linalg.norm(ax)
    ang = np.arctan2(s, n[2])
    x[X_QUAT] = np.cos(ang / 2)
    if s > 0:
        x[X_QUAT + 1:X_QUAT + 4] = ax / s * np.sin(ang / 2)
    x[X_RATE:X_RATE + 3] = eq.rates
    x[X_ROTOR:X_ROTOR + 4] = eq.speeds
    return x


@pytest.mark.parametrize("name,lost", [("physical", 1), ("physical", 2), ("physical", 3),
                                       ("physical", 4), ("x450", 1), ("x450", 3),
                                       ("x500", 2), ("crazyflie", 4)])
def test_relaxed_hover_is_an_equilibrium_of_the_plant(name, lost):
    """At the planned hover the full plant (not the design model) has constant body rates,
    no vertical acceleration, and the primary axis stays put in the earth frame."""
    v = preset(name)
    eq = recovery_plan(v, lost, SpinConfig()).steady
    assert eq.residual < 1e-6 and lost not in eq.rotors
    _assert_plant_stays(v, eq)


def _assert_plant_stays(v, eq):
    """The full plant put at the relaxed hover eq keeps its rates and height and its axis
    vertical."""
    lost = eq.lost
    assert eq.speeds[lost - 1] == 0.0
    x = _state_at(eq)
    eff = np.ones(4)
    eff[lost - 1] = 0.0
    dx = np.array(plant_deriv(x, x[X_ROTOR:].copy(), eff, np.zeros(3), v.pack()))
    scale = np.linalg.norm(eq.rates)
    assert np.abs(dx[10:13]).max() < 1e-5 * scale  # p', q', r' = 0 (solver tolerance 1e-6)
    assert abs(dx[5]) < 1e-5 * v.gravity_m_s2  # the vertical thrust carries the weight
    R = np.zeros((3, 3))
    rotation_matrix(*x[X_QUAT:X_QUAT + 4], R)
    assert R @ eq.axis == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)


def test_physical_spin_in_the_literatures_range():
    for lost in (1, 2, 3, 4):
        plan = recovery_plan(PHYSICAL, lost, SpinConfig())
        assert plan.rho == 0.0 and plan.feasible  # two rotors: the spin is in range
        eq = spinning_equilibrium(PHYSICAL, lost)
        assert abs(eq.spin) == pytest.approx(25.0, abs=0.05)
        assert eq.rates[:2] == pytest.approx((0.0, 0.0), abs=1e-6)  # '+': axis = body z
        assert eq.thrust_margin == pytest.approx(900 / 663.5, rel=1e-3)


def test_x450_third_rotor_brings_the_spin_within_the_gyro_range():
    """Two rotors: 51.6 rad/s, beyond a 2000 deg/s gyro (34.9 rad/s); with the opposite rotor
    at rho = 0.62 of the pair's thrust the body rate is 31.3 rad/s, under the 31.4 limit."""
    v = preset("x450")
    assert abs(spinning_equilibrium(v, 1).spin) == pytest.approx(51.6, abs=0.1)
    for lost in (1, 2, 3, 4):
        plan = recovery_plan(v, lost, SpinConfig())
        assert plan.feasible and plan.rho == pytest.approx(0.62, abs=0.01)
        assert plan.steady.body_rate <= SpinConfig().spin_limit + 1e-9
        assert plan.steady.body_rate == pytest.approx(31.3, abs=0.1)
        assert plan.steady.speeds[v.opposite(lost) - 1] > 0.0


def test_x500_and_crazyflie_are_out_of_reach_with_numbers():
    """x500 (thrust-to-weight 1.74): two rotors would need 1070.7 of 1000 rad/s; the best
    three-rotor hover runs its fastest rotor at 98.6 % of the maximum (margin 1.014), beyond
    the 90 % headroom. Crazyflie: two rotors spin at 512 rad/s; the best in-range try needs
    a 47 rad/s body rate, beyond the gyro."""
    two = spinning_equilibrium(preset("x500"), 1)
    assert two.rotor_speed == pytest.approx(1070.7, abs=0.1) and two.thrust_margin < 1.0
    plan = recovery_plan(preset("x500"), 1, SpinConfig())
    assert not plan.feasible and plan.steady.thrust_margin == pytest.approx(1.014, abs=0.001)
    cf = preset("crazyflie")
    assert abs(spinning_equilibrium(cf, 1).spin) == pytest.approx(512.1, abs=0.1)
    plan = recovery_plan(cf, 1, SpinConfig())
    assert not plan.feasible and plan.steady.body_rate > np.radians(2000.0)


def test_spin_direction_follows_the_remaining_pair():
    s1, s3 = (spinning_equilibrium(PHYSICAL, k).spin for k in (1, 3))
    s2, s4 = (spinning_equilibrium(PHYSICAL, k).spin for k in (2, 4))
    assert s1 == pytest.approx(s3, rel=1e-9) and s1 > 0
    assert s2 == pytest.approx(s4, rel=1e-9) and s2 < 0
    assert s1 == pytest.approx(-s2, rel=1e-9)


def test_steady_spin_formula_with_linear_drag():
    v = PHYSICAL.with_(rotational_drag_n_m_s=(0.0, 0.0, 4e-3),
                       rotational_drag_quadratic_n_m_s2=(0.0, 0.0, 0.0))
    eq = spinning_equilibrium(v, 1)
    d, b = v.drag_torque_coefficient, v.thrust_coefficient
    assert eq.spin == pytest.approx(d / b * v.mass_kg * v.gravity_m_s2 / 4e-3, rel=1e-6)


def test_reduced_model_on_plus_is_the_closed_form():
    """Pair 2-4 (torque about x): p' = ((Iy - Iz) r - Jtp Om) q / Ix + l sqrt(2) m g du / Ix,
    q' = ((Iz - Ix) r + Jtp Om) p / Iy; first-order motors on du."""
    Ix, Iy, Iz = PHYSICAL.inertia_kg_m2
    J = PHYSICAL.rotor_inertia_kg_m2
    om = spinning_equilibrium(PHYSICAL, 1).net_rotor_speed
    mg = PHYSICAL.mass_kg * PHYSICAL.gravity_m_s2
    arm = np.hypot(*PHYSICAL.rotors[1].position_m)
    for r in (-30.0, 0.0, 12.5, 25.0):
        A, B = reduced_model(PHYSICAL, 1, r)
        assert A.shape == (5, 5) and B.shape == (5, 1)  # two rotors: one input
        assert A[0, 1] == pytest.approx(((Iy - Iz) * r - J * om) / Ix, rel=1e-6, abs=1e-6)
        assert A[1, 0] == pytest.approx(((Iz - Ix) * r + J * om) / Iy, rel=1e-6, abs=1e-6)
        assert abs(A[0, 4]) == pytest.approx(np.sqrt(2) * arm * mg / Ix, rel=1e-6)
        assert A[1, 4] == pytest.approx(0.0, abs=1e-6)
        assert A[0, 0] == pytest.approx(0.0, abs=1e-6)
        assert A[4, 4] == -PHYSICAL.km_up and B[4, 0] == PHYSICAL.km_up


@pytest.mark.parametrize("name,lost", [("physical", 1), ("physical", 2), ("x450", 1)])
def test_closed_loop_linearisation_is_stable_at_the_spin(name, lost):
    v = preset(name)
    rs, points, K = gain_table(v, lost, SpinConfig())
    plan = recovery_plan(v, lost, SpinConfig())
    top = plan.steady.spin
    r_star = uncontrollable_spin(v, lost)
    for r in (top, 0.6 * top, 1.2 * top):
        i = int(np.argmin(np.abs(rs - r)))
        d = points[i]
        k = K[i][:d.m][:, list(range(4)) + list(range(4, 4 + d.m))]
        eig = np.linalg.eigvals(d.A - d.B @ k)
        capped = d.m == 1 and 0.0 <= rs[i] / r_star < 1.0  # see the test below
        assert eig.real.max() < (3.0 if capped else -0.1), (r, eig)


@pytest.mark.parametrize("jtp", [None, 6.5e-6])
def test_unactuated_feedback_below_r_star_is_capped_at_the_steady_designs(jtp):
    """Below r* (0 < r / r* < 1) the gains on the unactuated rate and on the tilt it drives
    are no larger than at the steady spin; the frozen designs there may have one slow
    unstable mode (measured at most +2.93 1/s on `physical`), crossed in about 0.4 s of
    spin-up; elsewhere the table is the LQR's."""
    v = PHYSICAL if jtp is None else PHYSICAL.with_(rotor_inertia_kg_m2=jtp)
    rs, points, K = gain_table(v, 1, SpinConfig())
    r_star = uncontrollable_spin(v, 1)
    i_eq = int(np.argmin(np.abs(rs - recovery_plan(v, 1, SpinConfig()).steady.spin)))
    u, eu = _unactuated(points[i_eq])
    # On '+' with rotor 1 lost the pair (2, 4) lies on body y and torques about x: the
    # unactuated rate is q, and q tilts the thrust axis across t1 (body x).
    assert abs(u[1]) == pytest.approx(1.0, abs=1e-6) and abs(eu[0]) > 0.99
    k_rate, k_tilt = abs(K[i_eq, 0, :2] @ u), abs(K[i_eq, 0, 2:4] @ eu)
    below = [i for i in range(len(rs)) if 0.0 <= rs[i] / r_star < 1.0]
    assert len(below) >= 3
    for i in below:
        u, eu = _unactuated(points[i])
        assert abs(K[i, 0, :2] @ u) <= k_rate * (1 + 1e-9)
        assert abs(K[i, 0, 2:4] @ eu) <= k_tilt * (1 + 1e-9)
        d = points[i]
        eig = np.linalg.eigvals(d.A - d.B @ K[i][:1][:, [0, 1, 2, 3, 4]])
        assert eig.real.max() < 3.0
    # Above r* nothing is capped: faster than the steady spin the LQR's tilt gain exceeds
    # the cap (measured 2.58 against 2.24 at 1.15 times the steady spin on `physical`).
    i = int(np.argmin(np.abs(rs - 1.15 * rs[i_eq])))
    assert abs(K[i, 0, 2:4] @ _unactuated(points[i])[1]) > 1.05 * k_tilt


def test_smaller_rotor_inertia_still_survives_every_motor():
    """Table 1's other reading, J_tp = 6.5e-6 kg m^2 (r* 5.1 rad/s instead of 15.8), in the
    report's fault-tolerance setting (the paper's detector, 22-25 ms): every motor survives
    (it flipped over within 0.16 s before the cap; RMSE after measured 0.060-0.062 m)."""
    v = PHYSICAL_STUDY.plant.with_(rotor_inertia_kg_m2=6.5e-6)
    res = simulate_batch([PHYSICAL_STUDY.with_(plant=v, faults=(Fault(k, 22.0),), log_every=0)
                          for k in (1, 2, 3, 4)])
    for r in res:
        assert not r.metrics["crashed"] and r.metrics["flip_time_s"] is None
        assert r.metrics["rmse_post_fault_m"] < 0.07


def test_uncontrollable_spin_rate_is_where_gyroscopic_terms_cancel():
    r_star = uncontrollable_spin(PHYSICAL, 1)
    om = spinning_equilibrium(PHYSICAL, 1).net_rotor_speed
    Ix, _, Iz = PHYSICAL.inertia_kg_m2
    assert r_star == pytest.approx(-PHYSICAL.rotor_inertia_kg_m2 * om / (Iz - Ix), rel=1e-6)
    A, B = reduced_model(PHYSICAL, 1, r_star)
    assert abs(A[1, 0]) < 1e-6  # q no longer couples to p
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(5)])
    assert np.linalg.matrix_rank(ctrb, tol=1e-6) < 5
    A, B = reduced_model(PHYSICAL, 1, 2 * r_star)
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(5)])
    assert np.linalg.matrix_rank(ctrb, tol=1e-6) == 5  # away from r*, controllable


@pytest.mark.parametrize("tilt_rate", [4.0, 8.0, 14.0])
def test_a_tilted_two_rotor_hover_spins_as_fast_as_its_thrust_asks(tilt_rate):
    """The relaxed hover with |(p, q)| = tilt_rate: an equilibrium of the full plant, and on
    '+' (I_x = I_y: no yaw term from the body; the pair's yaw torque (d / b) (f_a + f_c)) a
    spin that is the yaw drag's closed form at the thrust m g / n_z."""
    eq = relaxed_hover(PHYSICAL, 1, 0.0, tilt_rate=tilt_rate)
    assert eq.residual < 1e-9
    assert np.hypot(*eq.rates[:2]) == pytest.approx(tilt_rate, rel=1e-9)
    _assert_plant_stays(PHYSICAL, eq)
    mg = PHYSICAL.mass_kg * PHYSICAL.gravity_m_s2
    nz = abs(eq.spin) / eq.body_rate
    assert sum(eq.thrusts) == pytest.approx(mg / nz, rel=1e-9)
    tau = PHYSICAL.drag_torque_coefficient / PHYSICAL.thrust_coefficient * mg / nz
    kl = PHYSICAL.rotational_drag_n_m_s[2]
    kq = PHYSICAL.rotational_drag_quadratic_n_m_s2[2]
    assert abs(eq.spin) == pytest.approx((-kl + np.sqrt(kl * kl + 4 * kq * tau)) / (2 * kq),
                                         rel=1e-9)
    assert abs(eq.spin) > abs(spinning_equilibrium(PHYSICAL, 1).spin)


def test_tilting_the_two_rotor_hover_barely_moves_its_spin_away_from_r_star():
    """docs/spinning-flight.md, section 2 (the inertia tail): I_z - (I_x + I_y) / 2 36 %
    smaller puts r* at 0.989 of `physical`'s steady spin. Tilted 27 degrees (|(p, q)| = 14
    rad/s, the fastest rotor at 88 % of its top speed on the model, the plan's headroom 90
    %) the hover spins 8 % faster, but r* = J_tp Om / (I_x - I_z) grows with the rotor speed
    that thrust needs: 0.970 of the spin."""
    v = hypothesis_vehicle(PHYSICAL, -0.36)
    upright, tilted = (relaxed_hover(v, 1, 0.0, tilt_rate=t) for t in (0.0, 14.0))
    ratios = [max(map(abs, _coupling_zeros(v, 1, eq.net_rotor_speed))) / abs(eq.spin)
              for eq in (upright, tilted)]
    assert ratios == pytest.approx([0.9888, 0.9698], abs=1e-4)
    assert tilted.tilt_deg == pytest.approx(27.4, abs=0.05)
    assert abs(tilted.spin) / abs(upright.spin) == pytest.approx(1.082, abs=1e-3)
    nominal = relaxed_hover(PHYSICAL, 1, 0.0, tilt_rate=14.0)
    assert 1.0 / nominal.thrust_margin == pytest.approx(0.878, abs=1e-3)


def test_of_the_two_tilted_hovers_the_lighter_loaded_is_kept():
    """Each |(p, q)| above the least has two hovers, tilted either way; on STRETCHED (losing
    motor 1, |(p, q)| = 4 rad/s) their fastest rotors carry 0.823 and 0.842 m g (measured by
    the solver's eight starts): the 0.823 one is kept. Below the least |(p, q)| (0.109 rad/s
    there) the residual shows there is none."""
    eq = relaxed_hover(STRETCHED, 1, 0.0, tilt_rate=4.0)
    mg = STRETCHED.mass_kg * STRETCHED.gravity_m_s2
    assert eq.residual < 1e-9
    assert max(eq.thrusts) / mg == pytest.approx(0.82281, abs=1e-5)
    least = relaxed_hover(STRETCHED, 1, 0.0)
    assert np.hypot(*least.rates[:2]) == pytest.approx(0.109, abs=1e-3)
    assert relaxed_hover(STRETCHED, 1, 0.0, tilt_rate=0.05).residual > 1e-3


def test_tilt_rate_is_refused_where_it_has_no_meaning():
    for kwargs in ({"rho": None, "spin": 20.0}, {"spin": 20.0}, {"tilt_rate": -1.0},
                   {"tilt_rate": np.nan}, {"tilt_rate": np.inf}):
        args = {"rho": 0.0, "tilt_rate": 4.0} | kwargs
        with pytest.raises(ValueError, match="tilt_rate"):
            relaxed_hover(PHYSICAL, 1, **args)


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_survives_the_loss_of_each_motor(lost):
    m = simulate(SHORT.with_(faults=Fault(lost, 12.0))).metrics
    assert m["isolated_motor"] == lost and not m["false_alarm"]
    assert not m["crashed"]
    assert m["mode_after_switch"] == f"motor {lost} lost"
    assert m["max_error_post_fault_m"] < 0.6  # measured 0.44-0.48
    assert m["steady_error_m"] < 0.02


def test_survives_each_motor_on_every_path():
    """Issue target on `physical`: every motor, every named path, losses at 15 and 30 s."""
    v = PHYSICAL
    scns = [PHYSICAL_STUDY.with_(faults=Fault(k, t), log_every=0, path=PATH_NAMES[p],
                                 mssc=mssc_gains(v))
            for p in PATH_NAMES for k in (1, 2, 3, 4) for t in (15.0, 30.0)]
    for scn, res in zip(scns, simulate_batch(scns), strict=True):
        m = res.metrics
        assert not m["crashed"], (scn.path.type, scn.faults)
        assert m["rmse_post_fault_m"] < 0.1, (scn.path.type, scn.faults)  # measured <= 0.091


def test_symmetry_between_motors_of_the_same_pair():
    a = simulate(PHYSICAL_STUDY.with_(faults=Fault(1, 22.0), log_every=0)).metrics
    b = simulate(PHYSICAL_STUDY.with_(faults=Fault(3, 22.0), log_every=0)).metrics
    c = simulate(PHYSICAL_STUDY.with_(faults=Fault(2, 22.0), log_every=0)).metrics
    assert a["steady_spin_rate_rad_s"] == pytest.approx(b["steady_spin_rate_rad_s"], rel=0.01)
    assert a["steady_spin_rate_rad_s"] == pytest.approx(c["steady_spin_rate_rad_s"], rel=0.01)
    # RMSE after the loss: 0.058-0.065 m over the four motors (noise and the path's phase).
    assert a["rmse_post_fault_m"] == pytest.approx(b["rmse_post_fault_m"], rel=0.15)
    assert a["rmse_post_fault_m"] == pytest.approx(c["rmse_post_fault_m"], rel=0.15)


@pytest.mark.parametrize("lost", [1, 4])
def test_partial_loss_reweights_instead_of_switching_rotors_off(lost):
    m = simulate(SHORT.with_(faults=Fault(lost, 12.0, 0.5))).metrics
    assert m["detected"] and m["isolated_motor"] == lost
    assert m["estimated_loss"] == pytest.approx(0.48, abs=0.04)  # measured 0.46-0.49
    assert m["mode_after_switch"].startswith(f"motor {lost} partly lost")
    assert not m["crashed"] and m["max_error_post_fault_m"] < 0.3


@pytest.mark.parametrize("motor", [1, 2, 3, 4])
@pytest.mark.parametrize("detector", ["paper", "rate"])
def test_stiffer_vertical_loop_meets_the_height_and_peak_targets(motor, detector):
    """Issue 8's `physical` targets after a loss at 22 s: height lost <= 0.05 m, peak error
    <= 0.3 m. The report's setting (noise, the paper's detector at 23-25 ms) and the rate
    detector's (1 ms). Measured 2026-12-24: with vertical_scale 2 height 0.040-0.042 /
    0.027 m, peak 0.256-0.281 / 0.175-0.185 m; with 1 height 0.050-0.052 / 0.0505-0.0509 m
    (the drop of the first 0.15 s, 0.02 m, then a slow catch)."""
    from quadftc._schema import replace

    if detector == "paper":
        scn = PHYSICAL_STUDY
    else:
        scn = envelope_scenarios(PHYSICAL, PATH_NAMES["paper"], [0.0], [22.0], [motor])[0]
    scn = scn.with_(faults=Fault(motor, 22.0), duration=26.0, log_every=0)
    stiff = simulate(scn).metrics
    one = simulate(scn.with_(spin=replace(scn.spin, vertical_scale=1.0))).metrics
    assert not stiff["crashed"] and not one["crashed"]
    assert stiff["altitude_loss_m"] <= (0.045 if detector == "paper" else 0.03)
    assert stiff["max_error_post_fault_m"] <= 0.29
    assert one["altitude_loss_m"] - stiff["altitude_loss_m"] > 0.008


def test_vertical_scale_is_full_near_upright_and_fades_by_tilt_max():
    sc = np.zeros(S_BLOCKS)
    v = PHYSICAL.with_(tilt_max_deg=40.0)
    sc[S_VSCALE] = 2.0
    sc[S_VCOS], sc[S_VCOS + 1] = vertical_scale_cosines(v)
    assert sc[S_VCOS] == pytest.approx(np.cos(np.radians(20.0)))
    assert sc[S_VCOS + 1] == pytest.approx(np.cos(np.radians(40.0)))
    for deg, want in ((0.0, 2.0), (19.9, 2.0), (40.0, 1.0), (70.0, 1.0), (180.0, 1.0)):
        assert vertical_scale_at(sc, np.cos(np.radians(deg))) == pytest.approx(want), deg
    mid = 0.5 * (sc[S_VCOS] + sc[S_VCOS + 1])  # linear in the cosine between
    assert vertical_scale_at(sc, mid) == pytest.approx(1.5)
    sc[S_VSCALE] = 1.0
    assert vertical_scale_at(sc, 1.0) == 1.0


@settings(deadline=None)  # the first call compiles vertical_force
@given(fz=hst.floats(0.1, 50.0), dfz=hst.floats(-20.0, 20.0), t_use=hst.floats(0.1, 80.0),
       horiz=hst.floats(0.0, 80.0))
def test_vertical_force_takes_only_the_room_the_horizontal_leaves(fz, dfz, t_use, horiz):
    got = vertical_force(fz, dfz, t_use, horiz)
    room = np.sqrt(max(t_use * t_use - horiz * horiz, 0.0))
    assert dfz > 0.0 or got == fz + dfz  # less thrust is always given
    # An increase: never below the common loop's force, never past the stiff one, beyond fz
    # only within the room, and in full where the room holds it.
    assert dfz <= 0.0 or fz <= got <= fz + dfz
    assert dfz <= 0.0 or got == fz or got <= room * (1.0 + 1e-12)
    assert dfz <= 0.0 or room < fz + dfz or got == fz + dfz


def test_vertical_force_in_numbers():
    assert vertical_force(10.0, 5.0, 20.0, 0.0) == 15.0  # room 20: in full
    assert vertical_force(10.0, 5.0, 13.0, 5.0) == 12.0  # room sqrt(169 - 25) = 12
    assert vertical_force(10.0, 5.0, 10.0, 6.0) == 10.0  # room 8 < fz: the common loop's
    assert vertical_force(10.0, -3.0, 10.0, 9.0) == 7.0  # a decrease, whatever the room


def test_stiff_integral_in_numbers():
    from quadftc.control.spinning import INT_AUTHORITY as A

    assert stiff_integral(1.0, 0.5) == 1.0  # within the authority: as it is
    assert stiff_integral(3.0, 0.5) == A - 0.5  # the sum held at +A
    assert stiff_integral(-3.0, 0.5) == -A - 0.5  # and at -A
    assert stiff_integral(0.7, A) == 0.0  # the common integral has all of it


def test_the_stiff_vertical_integral_keeps_the_integrators_authority():
    """The vertical integral is INT_AUTHORITY at most with either scale: the common loop's
    state is clamped at INT_AUTHORITY / ki, and the stiff loop's extra integral is clipped
    so that the sum stays within it. At the common clamp any extra integral commands what
    vertical_scale 1 does; with the common integral at an eighth of it, the extra integral
    moves the command."""
    from quadftc.control.spinning import INT_AUTHORITY

    cfg = SpinConfig(tilt_max=0.03)
    one = dataclasses.replace(cfg, vertical_scale=1.0)
    at_clamp = INT_AUTHORITY / cfg.integral_gain
    np.testing.assert_allclose(
        _spin_command(PHYSICAL, cfg, 1, 0.0, int_z=at_clamp, int_stiff=0.5 * INT_AUTHORITY),
        _spin_command(PHYSICAL, one, 1, 0.0, int_z=at_clamp), rtol=1e-12)
    part = at_clamp / 8.0
    stiff = _spin_command(PHYSICAL, cfg, 1, 0.0, int_z=part, int_stiff=0.5 * INT_AUTHORITY)
    assert np.abs(stiff - _spin_command(PHYSICAL, one, 1, 0.0, int_z=part)).max() > 1.0


def test_the_stiff_vertical_integral_integrates_at_its_scaled_gain():
    """Upright (zs = vertical_scale = 2) one tick with a vertical error ez adds
    dt (zs^3 - 1) ki ez to the extra integral, and dt ez to the common state; with
    vertical_scale 1 the extra integral stays 0. A command made from the state alone (the
    scale changing with the tilt) does not change the state: the integral force is carried
    in the state, not recomputed from the common one."""
    from quadftc.control.spinning import INT_AUTHORITY, N_SPIN_STATE, SS_INT, SS_INT_STIFF

    cfg = SpinConfig(tilt_max=0.03)
    ez, dt, ki = 0.1, 1e-3, cfg.integral_gain
    st = np.zeros(N_SPIN_STATE)
    _spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, integrate_z=True, state=st)
    assert st[SS_INT + 2] == pytest.approx(dt * ez, rel=1e-12)
    assert st[SS_INT_STIFF] == pytest.approx(dt * 7.0 * ki * ez, rel=1e-12)
    _spin_command(PHYSICAL, dataclasses.replace(cfg, vertical_scale=1.0), 1, 0.0, ez=ez,
                  integrate_z=True, state=st)
    assert st[SS_INT_STIFF] == 0.0
    _spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, int_stiff=0.3, state=st)  # not integrating
    assert st[SS_INT_STIFF] == 0.3
    _spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, int_stiff=0.3, integrate_z=True, faded=True,
                  state=st)  # the scale at 1: the extra integral holds
    assert st[SS_INT_STIFF] == 0.3
    # ... but the sum stays within the authority there too: with the common integral at its
    # clamp the extra one is taken back to 0.
    _spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, int_z=INT_AUTHORITY / ki, int_stiff=0.3,
                  integrate_z=True, faded=True, state=st)
    assert st[SS_INT_STIFF] == pytest.approx(0.0, abs=1e-12)


def test_a_faded_vertical_scale_keeps_the_integral_it_carries():
    """Where the tilt fades the scale to 1 the stiffer loop's proportional and derivative
    parts vanish, so with no extra integral it commands what vertical_scale 1 does; the extra
    integral it carries still acts (it changes only at the rate the scale gives)."""
    cfg = SpinConfig(tilt_max=0.03)
    one = dataclasses.replace(cfg, vertical_scale=1.0)
    ez = 0.1
    base = _spin_command(PHYSICAL, one, 1, 0.0, ez=ez)
    np.testing.assert_allclose(_spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, faded=True), base,
                               rtol=1e-12)
    carried = _spin_command(PHYSICAL, cfg, 1, 0.0, ez=ez, faded=True, int_stiff=0.5)
    assert np.abs(carried - base).max() > 1.0


def test_gyro_range_clips_sensed_rates():
    from quadftc.plant.model import E_R
    from quadftc.plant.sensors import SensorConfig, measure

    x = np.zeros(NX)
    x[X_QUAT] = 1.0
    x[X_RATE + 2] = 50.0
    y = np.zeros(12)
    measure(x, SensorConfig(gyro_range_deg_s=2000.0).pack(), np.zeros((3, 3)), y,
            np.random.default_rng(0), np.zeros(3))
    assert y[E_R] == pytest.approx(np.deg2rad(2000.0))


@pytest.mark.parametrize("motor", [1, 2, 3, 4])
def test_recovery_boost_trades_peak_error_for_height(motor):
    """The spin-up thrust boost (SpinConfig.boost: at least that fraction of the rotors' top
    thrust while |(p, q)| > boost_rate in the first boost_time) after a loss at 22 s in the
    report's setting, with one loop for all three axes (vertical_scale 1): height lost
    0.051-0.053 m with it, 0.082-0.088 m without; peak error 0.295-0.315 m with it,
    0.263-0.279 m without (all four motors, measured 2026-12-15, ninth session; 0.30-0.32 m
    with it before the adaptive band of section 2)."""
    from quadftc._schema import replace

    scn = PHYSICAL_STUDY.with_(faults=Fault(motor, 22.0), duration=26.0, log_every=0)
    scn = scn.with_(spin=replace(scn.spin, vertical_scale=1.0))
    on = simulate(scn).metrics
    off = simulate(scn.with_(spin=replace(scn.spin, boost=0.0))).metrics
    assert not on["crashed"] and not off["crashed"]
    assert on["altitude_loss_m"] < 0.06
    assert off["altitude_loss_m"] > 0.075
    assert off["max_error_post_fault_m"] < on["max_error_post_fault_m"]


def _spin_command(v, cfg, lost, e, ez=0.0, vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0),
                  int_z=0.0, int_stiff=0.0, integrate_z=False, state=None, faded=False,
                  jerk=(0.0, 0.0, 0.0)):
    """Rotor commands [rad/s] on the first tick of spin_control at the relaxed hover (its
    attitude and rates), with a position error e [m] along (0.8, 0.6, 0) in the earth frame
    and ez [m] along z; the vehicle and the path both at velocity vel [m/s], the path's
    acceleration acc [m/s^2] and jerk [m/s^3] (earth frame); the vertical integrator's
    state int_z [m s] and the stiffer loop's extra integral int_stiff [m/s^2] (the first
    tick integrates vertically only with integrate_z). The state after the tick is copied
    into state. faded: the stiffer loop's scale at 1 on this attitude, as past
    tilt_max_deg."""
    from quadftc.control.spinning import (
        N_SPIN_STATE,
        S_INT_Z,
        SS_INT,
        SS_INT_STIFF,
        pack_spin,
        spin_control,
    )
    from quadftc.paths.evaluate import N_REF, REF_ACC, REF_JERK, REF_POS, REF_VEL
    from quadftc.plant.model import X_VEL
    from quadftc.plant.sensors import true_euler_state

    eq = recovery_plan(v, lost, cfg).steady
    y = np.zeros(12)
    x = _state_at(eq)
    x[X_VEL:X_VEL + 3] = vel
    true_euler_state(x, np.zeros((3, 3)), y)
    ref = np.zeros(N_REF)
    ref[REF_POS], ref[REF_POS + 1], ref[REF_POS + 2] = 0.8 * e, 0.6 * e, ez
    ref[REF_VEL:REF_VEL + 3] = vel
    ref[REF_ACC:REF_ACC + 3] = acc
    ref[REF_JERK:REF_JERK + 3] = jerk
    out = np.zeros(4)
    st = np.zeros(N_SPIN_STATE)
    st[SS_INT + 2], st[SS_INT_STIFF] = int_z, int_stiff
    sc = pack_spin(v, cfg)
    if integrate_z:
        sc[S_INT_Z] = 0.0
    if faded:  # cosines above any n_up: vertical_scale_at gives 1
        sc[S_VCOS], sc[S_VCOS + 1] = 3.0, 2.0
    spin_control(y, attitude_trig(y), ref, lost, np.array(eq.speeds), v.pack(), sc,
                 st, 1e-3, np.zeros((3, 3)), np.zeros((3, 3)), out)
    if state is not None:
        state[:] = st
    return out


def test_position_loop_takes_the_paths_own_velocity_and_acceleration():
    """The feed-forward is the reference's own derivatives (quadftc.paths, which the MSSC takes
    too). On the first tick, a vehicle on the path and moving with it at 2 m/s gets the
    command of one at rest on a path at rest; a path accelerating at a along (0.8, 0.6, 0)
    commands what a position error a / (kp + ki dt) does (the integrator's first step is
    inside its band). (Until 2026-12-24 they were backward
    differences of the position: zero on the first tick, so that vehicle was braked by
    kd v, and on the second a velocity step over one tick, clipped at 5 m/s^2.) The drag's
    feed-forward is off here (next test)."""
    cfg = SpinConfig(tilt_max=0.03, feedforward=False)
    rest = _spin_command(PHYSICAL, cfg, 1, 0.0)
    moving = _spin_command(PHYSICAL, cfg, 1, 0.0, vel=(1.6, 1.2, 0.0))
    np.testing.assert_allclose(moving, rest, rtol=1e-9, atol=1e-9)
    a = 0.05  # [m/s^2], small enough to stay inside the tilt limit and the rotors' range
    ahead = _spin_command(PHYSICAL, cfg, 1, a / (cfg.kp + cfg.integral_gain * 1e-3))
    pushed = _spin_command(PHYSICAL, cfg, 1, 0.0, acc=(0.8 * a, 0.6 * a, 0.0))
    assert np.abs(ahead - rest).max() > 1.0  # the error moves the command
    np.testing.assert_allclose(pushed, ahead, rtol=1e-9, atol=1e-6)


def test_drag_feedforward_is_the_drag_at_the_paths_velocity():
    """With SpinConfig.feedforward, a vehicle on the path and moving with it at v gets the
    command of one at rest on a path accelerating at D v / m (`physical`'s drag is the same
    0.1 N s/m on every body axis, so R D R^T v = D v); without it, that of one at rest."""
    cfg = SpinConfig(tilt_max=0.03)
    vel = np.array([0.08, 0.06, 0.05])  # [m/s]: |D v / m| = 0.022 m/s^2, inside the tilt limit
    moving = _spin_command(PHYSICAL, cfg, 1, 0.0, vel=tuple(vel))
    drag = PHYSICAL.translational_drag_n_s_m[0] * vel / PHYSICAL.mass_kg
    pushed = _spin_command(PHYSICAL, cfg, 1, 0.0, acc=tuple(drag))
    rest = _spin_command(PHYSICAL, cfg, 1, 0.0)
    assert np.abs(moving - rest).max() > 0.3  # the drag moves the command
    np.testing.assert_allclose(moving, pushed, rtol=1e-9, atol=1e-6)


def test_lag_feedforward_is_the_horizontal_jerk_times_the_packed_lag():
    """A path with horizontal jerk j commands what a path accelerating at tau j does (tau the
    lost rotor's packed lag, `direction_lag`); its vertical jerk commands nothing (the
    collective does not follow through the attitude loop); without feedforward neither."""
    from quadftc.control.spinning import B_LAG, N_BLOCK, pack_spin

    cfg = SpinConfig(tilt_max=0.03)
    j = np.array([0.08, 0.06, 0.0])  # [m/s^3]: tau j = 0.016 m/s^2
    rest = _spin_command(PHYSICAL, cfg, 2, 0.0)
    for lost in (1, 2):
        tau = pack_spin(PHYSICAL, cfg)[S_BLOCKS + (lost - 1) * N_BLOCK + B_LAG]
        jerked = _spin_command(PHYSICAL, cfg, lost, 0.0, jerk=tuple(j))
        pushed = _spin_command(PHYSICAL, cfg, lost, 0.0, acc=tuple(tau * j))
        np.testing.assert_allclose(jerked, pushed, rtol=1e-9, atol=1e-6)
    assert np.abs(jerked - rest).max() > 0.1  # measured 0.36 rad/s
    up = _spin_command(PHYSICAL, cfg, 2, 0.0, jerk=(0.0, 0.0, 0.5))
    np.testing.assert_allclose(up, rest, rtol=1e-12, atol=1e-9)
    off = SpinConfig(tilt_max=0.03, feedforward=False)
    np.testing.assert_allclose(_spin_command(PHYSICAL, off, 2, 0.0, jerk=tuple(j)),
                               _spin_command(PHYSICAL, off, 2, 0.0), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("tilt", [0.01, 0.03])
def test_commanded_thrust_tilt_is_limited_at_tilt_max(tilt):
    """The position loop asks for f = m (kp e + g e_z) (at rest, first tick: no path
    derivatives, the integrator outside its band); past tan(tilt_max) m g of horizontal force
    the direction is held at tilt_max. So a 10 m error commands what the error
    e* = g tan(tilt_max) / kp (exactly at the limit) commands, and e*/2 commands less.
    (Small limits: the attitude loop is stiff, and with tilt errors of a few degrees on the
    first tick the rotor commands stay inside their range, which the check needs.)"""
    cfg = SpinConfig(tilt_max=tilt)
    e_star = PHYSICAL.gravity_m_s2 * np.tan(tilt) / cfg.kp
    far = _spin_command(PHYSICAL, cfg, 1, 10.0)
    at = _spin_command(PHYSICAL, cfg, 1, e_star)
    half = _spin_command(PHYSICAL, cfg, 1, e_star / 2)
    working = [r - 1 for r in recovery_plan(PHYSICAL, 1, cfg).steady.rotors]
    assert 0.0 < at[working].min() and at.max() < PHYSICAL.speed_max_rad_s  # not clipped
    assert far == pytest.approx(at, rel=1e-9)
    assert np.abs(half - at).max() > 1.0  # rad/s: below the limit the error still counts
    # The limit is a share of the vertical force: with more climb asked (fz up 10 %), the
    # same 10 m error tilts as far and thrusts 10 % more (one loop for all three axes, so
    # that ez asks kp ez).
    cfg = dataclasses.replace(cfg, vertical_scale=1.0)
    up = _spin_command(PHYSICAL, cfg, 1, 10.0, ez=0.1 * PHYSICAL.gravity_m_s2 / cfg.kp)
    at_up = _spin_command(PHYSICAL, cfg, 1, 1.1 * e_star, ez=0.1 * PHYSICAL.gravity_m_s2 / cfg.kp)
    assert up == pytest.approx(at_up, rel=1e-9)


def test_horizontal_force_gets_only_what_the_vertical_leaves():
    """Vertical first: the position loop's force may use thrust_use of the largest collective
    the rotors left can give (on `physical`'s two-rotor spin both at their top thrust: 1.85
    m g), the vertical force m g first. With thrust_use set so that what is left is the
    horizontal force of a 0.02 rad tilt, a 10 m error commands what the error e* =
    g tan(0.02) / kp commands, e* / 2 less; and with nothing left (thrust_use below the
    weight) a 10 m error commands the same as no error, straight up. tilt_max (1.5 rad) is
    far from binding in all three."""
    v, mg = PHYSICAL, PHYSICAL.mass_kg * PHYSICAL.gravity_m_s2
    eq = recovery_plan(v, 1, SpinConfig()).steady
    assert len(eq.rotors) == 2
    top = 2.0 * v.thrust_coefficient * v.speed_max_rad_s ** 2
    share = mg * np.hypot(1.0, np.tan(0.02)) / top
    cfg = SpinConfig(tilt_max=1.5, thrust_use=share)
    e_star = v.gravity_m_s2 * np.tan(0.02) / cfg.kp
    far, at = _spin_command(v, cfg, 1, 10.0), _spin_command(v, cfg, 1, e_star)
    working = [r - 1 for r in eq.rotors]
    assert 0.0 < at[working].min() and at.max() < v.speed_max_rad_s  # not clipped
    assert far == pytest.approx(at, rel=1e-9)
    assert np.abs(_spin_command(v, cfg, 1, e_star / 2) - at).max() > 1.0
    starved = SpinConfig(tilt_max=1.5, thrust_use=0.9 * mg / top)
    assert _spin_command(v, starved, 1, 10.0) == pytest.approx(
        _spin_command(v, starved, 1, 0.0), rel=1e-9)
    # the default asks for no more than the rotors have: 1.85 m g leaves 1.56 m g across,
    # more than tan(0.8) m g, so tilt_max binds first on `physical`
    assert SpinConfig().thrust_use == 1.0 and np.sqrt((top / mg) ** 2 - 1) > np.tan(0.8)


def test_a_vehicle_with_little_thrust_to_spare_survives_the_loss():
    """LOW_TW (1.33 kg X, thrust-to-weight 2.38: the pair left carries the weight at 84 % of
    its top thrust) on the paper's path, noise, rate detector, instant switch, every motor
    lost at 22 s. Asking for a tilted thrust the rotors could not give, it lost the
    vertical force and reached the ground on every motor (1.05 m down, tilts 66 degrees);
    vertical first, it flies on, 0.39-0.42 m lower at worst (it falls behind the path
    meanwhile, RMSE after 2.4-2.6 m; on the figure-eight 3 of 4 survive: neither asserted)."""
    scenarios = envelope_scenarios(LOW_TW, PATH_NAMES["paper"], [0.0], [22.0])
    assert [scn.faults[0].motor for scn in scenarios] == [1, 2, 3, 4]
    for scn in scenarios:
        m = simulate(scn).metrics
        assert not m["crashed"], scn.faults[0].motor
        assert m["altitude_loss_m"] < 0.8, (scn.faults[0].motor, m["altitude_loss_m"])


def test_what_the_cap_removed_is_packed_with_the_pairs_authority():
    """_gain_tables' dK is the LQR minus the capped table: nonzero only below r* (two
    rotors, input 0's gains on the rates and tilts); the differential authority of a pair
    at m g / 2 each is min(m g / 2, top - m g / 2) / (m g / sqrt 2): 0.594 on `physical`."""
    from quadftc.control.spinning import _gain_tables, differential_authority

    rs, points, K, dK = _gain_tables(PHYSICAL, 1, SpinConfig())
    assert np.array_equal(K, gain_table(PHYSICAL, 1, SpinConfig())[2])
    below = np.array([0.0 <= r / uncontrollable_spin(PHYSICAL, 1) < 1.0 for r in rs])
    assert np.abs(dK[~below]).max() == 0.0 and np.abs(dK[below, 0, :4]).max() > 0.1
    assert np.abs(dK[:, 1]).max() == 0.0 and np.abs(dK[:, :, 4:]).max() == 0.0
    mg = PHYSICAL.mass_kg * PHYSICAL.gravity_m_s2
    top = PHYSICAL.thrust_coefficient * PHYSICAL.speed_max_rad_s ** 2
    lim = min(mg / 2, top - mg / 2) / (mg / np.sqrt(2))
    assert lim == pytest.approx(0.594, abs=1e-3)
    for d in points:
        if d.m == 1:
            assert differential_authority(PHYSICAL, 1, d) == pytest.approx(lim, rel=1e-12)
    assert not _gain_tables(preset("x450"), 1, SpinConfig())[3].any()  # no cap: three rotors


@pytest.mark.parametrize("scale, lqr", [(0.5, 1.0), (2.0, 0.0)])
def test_switch_with_little_rate_lifts_the_cap(scale, lqr):
    """The latch of spin_control's first tick: the uncapped LQR flies if what the cap
    removed, times the unactuated rate at the switch, stays within the pair's differential
    authority at every spin of the table; `scale` times that rate limit (from the Python
    tables) on q at the relaxed hover, the unactuated rate with rotor 1 lost on '+'."""
    from quadftc.control.spinning import (
        N_SPIN_STATE,
        SS_LQR,
        _gain_tables,
        differential_authority,
        pack_spin,
        spin_control,
    )
    from quadftc.paths.evaluate import N_REF
    from quadftc.plant.model import E_Q
    from quadftc.plant.sensors import true_euler_state

    cfg = SpinConfig()
    rs, points, K, dK = _gain_tables(PHYSICAL, 1, cfg)
    limit = min(differential_authority(PHYSICAL, 1, d) / abs(dK[i, 0, 1])
                for i, d in enumerate(points) if dK[i, 0, 1] != 0.0)
    eq = recovery_plan(PHYSICAL, 1, cfg).steady
    y = np.zeros(12)
    true_euler_state(_state_at(eq), np.zeros((3, 3)), y)
    y[E_Q] += scale * limit
    st = np.zeros(N_SPIN_STATE)
    spin_control(y, attitude_trig(y), np.zeros(N_REF), 1, np.array(eq.speeds), PHYSICAL.pack(),
                 pack_spin(PHYSICAL, cfg), st, 1e-3, np.zeros((3, 3)), np.zeros((3, 3)),
                 np.zeros(4))
    assert 0.2 < limit < 2.0  # rad/s: between an instant switch's and a 25 ms one's
    assert st[SS_LQR] == lqr


def test_instant_switch_flies_the_uncapped_lqr_and_a_late_one_the_cap():
    """The envelope's setting on `physical` (rate detector), motor 1 lost at 22 s, 10 s flown
    after: switched at once, the uncapped design's post-fault RMSE (0.047 m; the capped table
    gave 0.10-0.12 m to every flight of this setting, measured 2026-12-15); 50 ms late, the
    capped flight (0.119 m, 0.27 m of height lost). Both without the raised rate weight
    (asymmetry_error 0), which a 50 ms switch would latch (tests/test_trap.py)."""
    import quadftc.simulation as S
    from quadftc._schema import replace
    from quadftc.control.spinning import SS_LQR
    from quadftc.metrics import N_METRICS
    from quadftc.paths import PaperPath

    scns = [s.with_(spin=replace(s.spin, asymmetry_error=0.0))
            for s in envelope_scenarios(PHYSICAL, PaperPath(), [0.0, 0.05], [22.0], [1])]
    now, late = simulate_batch(scns)
    assert now.metrics["rmse_post_fault_m"] < 0.06
    assert not late.metrics["crashed"] and late.metrics["rmse_post_fault_m"] > 0.08
    latched = []
    for scn in scns:  # the latch itself, read from the loop's state after the same flight
        p, rng = scn.pack(), scn.rng()
        st, mt = np.zeros(S.N_CORE), np.zeros(N_METRICS)
        S.core_init(p.plant, p.model, p.faults, p.sensors, p.observer, p.run, p.wind, rng, st,
                    mt)
        S.core_advance(p.plant, p.model, p.faults, p.sensors, p.observer, p.detector, p.mssc,
                       p.pid, p.spin, p.wind, p.supervisor, p.run, p.path, rng, st,
                       scn.n_steps, S.SOURCE_BUILTIN, np.zeros(4),
                       np.zeros((1, len(S.LOG_COLUMNS))), mt)
        latched.append(st[S.C_SST + SS_LQR])
    assert latched == [1.0, 0.0]


def test_physical_survives_an_80_ms_switch_on_the_paper_path():
    """The envelope's setting on `physical`, every motor lost at 22 s and the switch 80 ms
    later: the loss has tipped it to about 17 degrees and 7 rad/s by then. Flying the tilted
    force at tilt_max with the collective clamped at the pair's top, every flight reached
    the ground (0 of 16 envelope flights from 75 ms); vertical first, each flies on, 0.84-0.89
    m lower at worst (the path is 1 m up; tilts 83-85 degrees)."""
    from quadftc.paths import PaperPath

    scns = envelope_scenarios(PHYSICAL, PaperPath(), [0.08], [22.0])
    assert [s.faults[0].motor for s in scns] == [1, 2, 3, 4]
    for scn, r in zip(scns, simulate_batch(scns), strict=True):
        assert not r.metrics["crashed"], scn.faults[0].motor
        assert r.metrics["altitude_loss_m"] < 0.95, scn.faults[0].motor


def test_the_opposite_rotors_entry_does_not_drive_the_pair_to_top_thrust():
    """Past r_on the opposite rotor's share starts from 0 (x^2); a floor -df/d on that share
    drove the collective, and the pair, to top thrust for a tick whenever its difference was
    negative (x450, measured: both pair rotors commanded 1436 rad/s at 3.94 s after the loss,
    a 0.4 m climb). The floor now binds the pair only. x450, every motor, instant switch,
    rate detector with noise: after the first second the pair stays below 75 % of top speed
    (measured at most 890 of 1436 rad/s) and the height error below 0.05 m (measured 0.010)."""
    from quadftc import load_path

    v = preset("x450")  # the envelope's setting: rate detector, noise, the rules' gains
    scenarios = envelope_scenarios(v, load_path("paper"), [0.0], [15.0])
    assert [scn.faults[0].motor for scn in scenarios] == [1, 2, 3, 4]
    for scn in scenarios:
        k = scn.faults[0].motor
        r = simulate(scn.with_(log_every=1))
        s = r.series
        after = s["t_s"] >= 16.0
        pair = [j for j in range(1, 5) if j not in (k, v.opposite(k))]
        top = max(s[f"cmd{j}_rad_s"][after].max() for j in pair)
        assert not r.metrics["crashed"]
        assert top < 0.75 * v.speed_max_rad_s, (k, top)
        assert np.abs(s["z_m"] - s["z_ref_m"])[after].max() < 0.05, k


def test_recovery_boost_is_bounded_by_the_weight():
    """A switch 40 ms after the loss leaves the racer above the boost's 5 rad/s. Its pair
    (the opposite rotor is off below r_on) at 0.8 of its top thrust is 2.0 m g: unbounded, the
    vehicle climbs (5.3-5.4 m off the path, the premise here); held to boost_max_g = 1.5 m g
    it stays within a metre and comes back."""
    v = RACER
    (base,) = envelope_scenarios(v, PATH_NAMES["hover"], [0.04], [12.0], (1,))
    assert 0.8 * 2 * v.thrust_coefficient * v.speed_max_rad_s ** 2 > 1.95 * v.mass_kg * 9.806
    free, held = (simulate(base.with_(spin=SpinConfig(boost_max_g=g))).metrics
                  for g in (100.0, 1.5))
    assert not free["crashed"] and free["max_error_post_fault_m"] > 3.0
    assert not held["crashed"] and held["max_error_post_fault_m"] < 1.0
    assert held["rmse_post_fault_m"] < 0.35 and held["altitude_loss_m"] < 0.1


def test_a_hover_tilted_past_60_degrees_reports_its_vertical_shortfall():
    """The solver floors the axis's vertical share at MIN_VERTICAL (a smooth search); on a
    pair whose line misses the centre of mass, at low frozen spin it settles on an axis
    nearly in the rotor plane (measured n_z 0.04-0.06 at 1-2 rad/s), which carries a
    fraction of the weight. Such a point must not read as solved: its residual is the true
    vertical shortfall 1 - T n_z / (m g)."""
    tilted = 0
    for r in np.linspace(0.25, 3.0, 12):
        eq = relaxed_hover(STRETCHED, 1, 0.0, spin=float(r))
        nz = eq.axis[2]
        tilted += nz < MIN_VERTICAL
        shortfall = 1.0 - sum(eq.thrusts) * nz / (STRETCHED.mass_kg * STRETCHED.gravity_m_s2)
        assert eq.residual >= shortfall - 1e-9, (r, nz, eq.residual)
    assert tilted >= 3  # the premise: the solver does find such axes


@pytest.mark.parametrize("name,lost", [("stretched", 1), ("stretched", 2), ("stretched", 3),
                                       ("stretched", 4), ("x500", 1)])
def test_the_gain_table_holds_only_hovers_its_rotors_carry(name, lost):
    """Every design point of the schedule is a hover: its axis within 60 degrees of body z
    and, where the rotors can carry some point, no rotor above its top speed (where a point
    fails, the nearest carried design is held). On the stretched frame the table held axes
    88 degrees off body z before (n_z 0.036-0.043; measured now >= 0.82); the x500, which on
    three rotors runs its fastest rotor at 98.6 % of top speed at the steady spin, had points
    beyond its top speed at other spins (31 of the 41 are held now)."""
    v = STRETCHED if name == "stretched" else preset(name)
    _, points, _ = gain_table(v, lost, SpinConfig())
    assert min(d.axis[2] for d in points) >= MIN_VERTICAL
    assert min(d.hover.thrust_margin for d in points) >= 1.0


def test_a_pair_off_the_centre_of_mass_survives_the_loss():
    """The stretched frame (front rotors 9 % further out: every pair's line misses the centre
    of mass), the paper's path, noise, rate detector, instant switch, a front rotor lost at
    22 s. With the tilted design points it tipped through 159 degrees and reached the
    ground (and so did the rear rotors' losses, at 124 degrees); now both front losses fly on
    with at most 49 degrees of tilt and 0.050 m of height lost (measured 2026-12-21; the
    0.02 m written here before was no longer true) (the rear ones survive too but
    lose 0.83-0.85 m of the 1 m: not asserted)."""
    for scn in envelope_scenarios(STRETCHED, PATH_NAMES["paper"], [0.0], [22.0], (1, 3)):
        k = scn.faults[0].motor
        m = simulate(scn).metrics
        assert not m["crashed"], k
        assert m["max_tilt_deg"] < 60.0 and m["altitude_loss_m"] < 0.1, (k, m["max_tilt_deg"])


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_no_two_rotor_design_answers_the_unactuated_rate_with_an_exploding_gain(lost):
    """Near r* the frozen LQR's gain on the unactuated rate grows ~ 1 / coupling. On the '+'
    frame (r* = 1.6-2.0 rad/s) one grid point had 3.52 (motors 1, 3) and 3.10 (2, 4) against a
    median of 0.22-0.23 over the two-rotor points, 14-16 times, while the gain matrix's norm
    rose 1.4 times only; such a point is held now (measured: the largest 0.45 on motors 1, 3
    and 1.97 on 2, 4, against medians of 0.21-0.22: at most 8.8 times)."""
    rs, points, K = gain_table(PLUS, lost, SpinConfig())
    k_u = np.array([abs(K[i, 0, :2] @ _unactuated(d)[0]) for i, d in enumerate(points)
                    if d.m == 1])
    assert len(k_u) >= 3
    assert k_u.max() <= GAIN_CAP * np.median(k_u)


def test_a_plus_frame_crossing_r_star_early_survives_the_loss():
    """The '+' frame, the paper's path, noise, rate detector, instant switch, every motor lost
    at 22 s. With the exploding gain the pair ran bang-bang through r* and every flight
    reached the ground (tilts 89-114 degrees); now every one flies on, losing 0.06-0.22 m of
    height (tilt 53-66 degrees)."""
    scenarios = envelope_scenarios(PLUS, PATH_NAMES["paper"], [0.0], [22.0])
    assert [scn.faults[0].motor for scn in scenarios] == [1, 2, 3, 4]
    for scn in scenarios:
        k = scn.faults[0].motor
        m = simulate(scn).metrics
        assert not m["crashed"], k
        assert m["altitude_loss_m"] < 0.3, (k, m["altitude_loss_m"])


# ---------------------------------------------------------------- the adaptive band (section 2)
def _estimate_after(v, g, motor, t_after):
    """The spinning controller's least-squares g [-] t_after [s] after losing `motor` at 22 s
    on the paper's path, the plant's I_z - (I_x + I_y) / 2 off the model's by g."""
    from quadftc.control import spinning as S
    from quadftc.envs.core import Flight
    from quadftc.paths import load_path
    from quadftc.simulation import C_SST, SOURCE_BUILTIN
    from quadftc.studies.envelope import envelope_setting

    scn = envelope_setting(v, load_path("paper")).with_(
        plant=S.hypothesis_vehicle(v, g), model=v, faults=(Fault(motor, 22.0),),
        duration=22.0 + t_after + 0.01, log_every=0)
    fl = Flight.start(scn)
    fl.advance(int(round((22.0 + t_after) / scn.dt)), SOURCE_BUILTIN, np.zeros(4))
    assert not fl.lost
    return fl.st[C_SST + S.SS_G]


@pytest.mark.parametrize("name", ["physical", "x450"])
@pytest.mark.parametrize("g", [-0.2, 0.0, 0.2])
def test_the_spin_up_measures_the_plants_inertia_difference(name, g):
    """From the gyro across the pair's axis during the spin-up, the controller estimates by how
    much the true I_z - (I_x + I_y) / 2 differs from the model's. Measured 1.5 s after the
    loss (noise 0.002 rad / 0.01 rad/s): physical -0.205 / -0.013 / 0.183, x450 -0.198 /
    -0.009 / 0.178 for -0.2 / 0 / 0.2 (docs/spinning-flight.md, section 2)."""
    assert _estimate_after(preset(name), g, 1, 1.5) == pytest.approx(g, abs=0.05)


def test_the_band_holds_every_hypothesis_r_star_and_the_model_flies_its_own_table():
    """The band's designs (`hypotheses`) span the uncontrollable spin of the extreme
    hypotheses, as `uncontrollable_spin` finds it on their vehicles (an independent path
    through the rate Jacobian and the two-rotor equilibrium); the model's own hypothesis is
    the model's gain table, so a flight whose estimate is 0 flies the table. The band ends
    where the two-rotor spins end; it holds rows of the spin's own direction only."""
    from pathlib import Path

    from quadftc.control.spinning import (
        N_HK,
        N_HYP,
        SpinConfig,
        _tables,
        hypotheses,
        hypothesis_vehicle,
        uncontrollable_spin,
    )
    from quadftc.plant.vehicle import load_vehicle

    cfg = SpinConfig()
    # small X: r* 0.27 of its steady spin, so the band's |r| reaches the grid's other
    # direction; motor 2 (motor 1's designs there lean 13-53 degrees and are held, so it has
    # no band; motor 2's loss has a spin-up tilt that keeps them: the lean bound of `_tables`)
    small = load_vehicle(str(Path(__file__).parent / "data" / "small_x_low_r_star.toml"))
    for v, lost in ((PHYSICAL, 1), (preset("x450"), 1), (LOW_TW, 1), (small, 2)):
        rs, points, K, _, own = _tables(v, lost, cfg)
        hy = hypotheses(v, lost, cfg, rs, points, K, own)
        assert (rs[hy.band] * np.sign(rs[-1]) > 0).all()  # only the spin's own direction
        if v is LOW_TW:  # its hypotheses' r* fall between two grid points: no band
            assert not hy.band.any()
            continue
        band = np.abs(rs[hy.band])
        two = np.abs(rs[[d.m == 1 for d in points]])
        for g in (-cfg.inertia_error, cfg.inertia_error):
            r_star = abs(uncontrollable_spin(hypothesis_vehicle(v, g), lost))
            # On the x450 the opposite rotor comes in at 1.3 r* (22.6 rad/s): a hypothesis's r*
            # beyond the two-rotor spins (24.9 rad/s for g = -0.3) is left to the three.
            step = abs(rs[1] - rs[0])  # to the grid's resolution
            assert band.min() - step <= r_star <= band.max() + step or r_star > two.max()
        assert np.array_equal(hy.K[hy.band, N_HYP // 2], K[hy.band, 0, :N_HK])
        assert not hy.K[~hy.band].any()


@pytest.mark.parametrize("flight", [179, 173])
def test_an_x450_campaign_flight_lost_to_its_inertia_error_survives_with_the_band(flight):
    """Flights 179 and 173 of examples/mixed_latency.toml's x450 on the paper's path (switch
    after 18 and 40 ms, gusts, parameter uncertainty): lost with the model's gains only
    (inertia_error 0), flown with the adaptive band (measured: the campaign's x450 96.5 /
    95.0 -> 99.0 / 99.5 % survival). Since the gain table has a point at r_on (2026-12-25),
    173 without the band flips (tilt 95 degrees at 25.5 s) and flies on, RMSE after 0.30 m;
    with it, measured: no flip, tilts 19-26 degrees, RMSE after 0.062-0.077 m."""
    from pathlib import Path

    from quadftc._schema import replace
    from quadftc.studies.campaign import flight as campaign_flight
    from quadftc.studies.campaign import load_spec

    spec = load_spec(Path(__file__).parents[1] / "examples" / "mixed_latency.toml")
    group = next(g for g in spec.groups if g.vehicle == "x450" and g.path == "paper")
    scn, _ = campaign_flight(spec, group, flight)
    off = simulate(scn.with_(spin=replace(scn.spin, inertia_error=0.0))).metrics
    on = simulate(scn).metrics
    assert off["crashed"] or off["flip_time_s"] is not None
    assert not on["crashed"] and on["flip_time_s"] is None and on["max_tilt_deg"] < 40.0
    assert on["rmse_post_fault_m"] < 0.1


def test_a_campaign_flight_whose_estimate_passed_the_old_band_edge_survives_the_wider_one():
    """Flight 29 of examples/mixed_latency.toml's `physical` on the figure-eight (motor 3, switch
    after 74 ms, I_x / I_y = 1.22): its estimate fits g = -0.29 to -0.31 a second after the
    switch (measured), the edge of the band's old +-0.3, and it is lost there; with the
    default +-0.6 it flies (docs/spinning-flight.md, section 3, "The band widened")."""
    from pathlib import Path

    from quadftc._schema import replace
    from quadftc.studies.campaign import flight as campaign_flight
    from quadftc.studies.campaign import load_spec

    spec = load_spec(Path(__file__).parents[1] / "examples" / "mixed_latency.toml")
    group = next(g for g in spec.groups if g.vehicle == "physical" and g.path == "figure8")
    scn, _ = campaign_flight(spec, group, 29)
    assert SpinConfig().inertia_error == 0.6
    old = simulate(scn.with_(spin=replace(scn.spin, inertia_error=0.3))).metrics
    new = simulate(scn).metrics
    assert old["crashed"] and not new["crashed"]


def test_the_couplings_slope_in_g_is_the_closed_forms_on_plus():
    """On '+' with rotor 1 lost the unactuated row is q' = ((I_z - I_x) r + J_tp Om) p / I_y
    (test_reduced_model_on_plus_is_the_closed_form), and g moves I_z by g (I_z - (I_x + I_y)
    / 2), so dc/dg = r (I_z - (I_x + I_y) / 2) / I_y at every band row, whatever the band's
    width. The secant over +-0.6 was 0.82 of it on `physical`: the triangle inequality holds
    the hypotheses' I_z from g = 0.38, and every estimate came out 1.22 times too far."""
    from quadftc.control.spinning import _tables, hypotheses

    ix, iy, iz = PHYSICAL.inertia_kg_m2
    for width in (0.3, 0.6):
        cfg = SpinConfig(inertia_error=width)
        rs, points, K, _, own = _tables(PHYSICAL, 1, cfg)
        hy = hypotheses(PHYSICAL, 1, cfg, rs, points, K, own)
        assert hy.band.sum() >= 5
        for i in np.flatnonzero(hy.band):
            want = abs(rs[i]) * (iz - 0.5 * (ix + iy)) / iy
            assert abs(hy.dc[i]) == pytest.approx(want, rel=1e-3), (width, rs[i])


@pytest.mark.parametrize("se,used", [(0.07, True), (0.08, False)])
def test_the_estimate_is_used_once_its_standard_error_is_under_the_hypotheses_spacing(se, used):
    """The gate is 0.75 of the spacing 2 G / (N_HYP - 1): 0.075 at the default +-0.6 and 13
    hypotheses, as a quarter of +-0.3 was with seven. Sums made for g = 0.2 with standard
    error se (n samples, phi^2 sum P: se^2 = residual / (n - 1) / P)."""
    from quadftc.control import spinning as S

    spacing = 2.0 * SpinConfig().inertia_error / (S.N_HYP - 1)
    assert S.N_HYP == 13 and S.EST_SE * spacing == pytest.approx(0.075)
    st = np.zeros(S.N_SPIN_STATE)
    n, P, g = 101.0, 1.0, 0.2
    st[S.SS_PP], st[S.SS_PR], st[S.SS_N] = P, g * P, n
    st[S.SS_RR] = g * g * P + se * se * (n - 1.0) * P  # residual sum se^2 (n - 1) P
    out = S._g_of(st, 0.6)
    assert st[S.SS_G_SE] == pytest.approx(se, rel=1e-9)
    expected = g if used else -1e10  # -1e10: not yet used
    assert out == pytest.approx(expected)


@pytest.mark.parametrize("g", [-0.2, 0.0, 0.2])
def test_the_x450_estimate_is_ready_before_it_reaches_the_band(g):
    """The x450 crosses its band (12.4-21.7 rad/s) about 0.5-1 s after the loss; 0.5 s after
    it the estimate is within one spacing of the hypotheses (2 G / (N_HYP - 1) = 0.1) of
    the truth: -0.123 / 0.054 / 0.235 (measured). Without the coupling's dependence on the
    net rotor speed (Eq. 9) it was 0.026 / 0.203 / 0.384 at 0.3 s. Before the early
    escalation (docs/detection.md), which switches 2-6 ticks sooner on the x450, it was
    -0.189 / -0.004 / 0.185 at 0.3 s, and was tested there to 0.05; now -0.108 / 0.072 /
    0.257 (less excitation: its regressor's energy at 0.3 s is about 58 % of before, and a
    bias from a term the regression lacks weighs more; flights with the plant's inertia off
    fly as well or better: docs/spinning-flight.md, section 2)."""
    from quadftc.control.spinning import N_HYP

    spacing = 2.0 * SpinConfig().inertia_error / (N_HYP - 1)
    assert _estimate_after(preset("x450"), g, 1, 0.5) == pytest.approx(g, abs=spacing)


def test_the_estimate_takes_no_data_outside_the_frozen_spins_linear_range():
    """Ticks whose rate deviation |z| exceeds the spin |r| leave the sums untouched (a 117 g X
    frame crossed its band with a wrong estimate from such data: section 2); the same data
    at a faster spin is taken and gives the g it was made with."""
    from quadftc.control import spinning as S
    from quadftc.plant.model import E_R

    sc = S.pack_spin(PHYSICAL, SpinConfig())
    base = S.S_BLOCKS
    j = int(np.flatnonzero([sc[base + S.B_ROWS + i * S.N_ROW + S.G_BAND] > 0.5
                            for i in range(S.N_GRID)])[3])
    row0 = base + S.B_ROWS + j * S.N_ROW
    u, a = sc[row0 + S.G_U:row0 + S.G_U + 2], sc[row0 + S.G_A:row0 + S.G_A + 2]
    c = sc[row0 + S.G_C0] + 0.2 * sc[row0 + S.G_DC]
    for spin, taken in ((0.5, False), (50.0, True)):
        st = np.zeros(S.N_SPIN_STATE)
        y = np.zeros(12)
        y[E_R] = spin
        yu = 0.0
        for n in range(1500):
            xa = 3.0 + np.sin(7e-3 * n) + 0.5 * np.cos(23e-3 * n)  # |z| >= 1.5
            yu += 1e-3 * c * xa
            z = yu * u + xa * a
            S._estimate_g(y, sc, st, row0, row0 + S.N_ROW, 0.0, z[0], z[1], 0.0, 0.0,
                          n == 0, 1e-3)
        assert bool(st[S.SS_PP] > 0.0) == taken
        if taken:
            assert st[S.SS_G] == pytest.approx(0.2, abs=0.01)


def test_the_relaxed_hovers_jacobian_is_scipys_forward_difference_and_the_derivative():
    """forward_jacobian (what SLSQP gets instead of its own differences): scipy's 2-point
    differences at the same absolute step, bit for bit, and within the step's truncation and
    rounding error of the exact Jacobian of a smooth function (also at |x| = 1e9, where the
    step falls back to a relative one)."""
    from scipy.optimize._numdiff import approx_derivative  # what SLSQP differences with

    from quadftc.control.spinning import FD_STEP, forward_jacobian

    def f(x):
        return np.array([x[0] ** 2 * x[1], np.sin(x[1]) + x[2], x[0] * x[2] ** 3])

    def exact(x):
        return np.array([[2 * x[0] * x[1], x[0] ** 2, 0.0],
                         [0.0, np.cos(x[1]), 1.0],
                         [x[2] ** 3, 0.0, 3 * x[0] * x[2] ** 2]])

    rng = np.random.default_rng(3)
    below_two = np.nextafter(2.0, 0.0)  # x + step crosses into the next binade: it rounds
    for x in [*rng.uniform(-2, 2, (20, 3)), np.array([0.0, -0.0, 1e-300]),
              np.array([below_two, -below_two, np.nextafter(1.0, 0.0)])]:
        ours = forward_jacobian(f, x)
        assert ours.tobytes() == approx_derivative(f, x, method="2-point",
                                                   abs_step=FD_STEP).tobytes()
        assert ours == pytest.approx(exact(x), abs=1e-6 * (1 + np.abs(x).max() ** 3))
    big = np.array([1e9, -1e9, 1.0])
    assert forward_jacobian(f, big).tobytes() == approx_derivative(
        f, big, method="2-point", abs_step=FD_STEP).tobytes()
    assert forward_jacobian(lambda x: x ** 2 / 2, big) == pytest.approx(np.diag(big), rel=1e-6)


def test_recovery_lines_are_read_back_from_the_design_cache_as_planned(tmp_path,
                                                                      monkeypatch):
    """quadftc vehicle's recovery lines: the same text from the cached plan table as from the
    plans themselves (a vehicle with three rotors left, one with two), with no plan made on
    the second read; a motor with no relaxed hover still gets the plan's own reason."""
    import quadftc.control.spinning as S

    monkeypatch.setenv("QUADFTC_CACHE_DIR", str(tmp_path))
    S._plan_table.cache_clear()
    cfg = SpinConfig()
    first = {n: S.recovery_lines(preset(n), cfg) for n in ("x450", "physical")}
    assert "rotors 3, 4, 2 left" in first["x450"][0] and "rotors 2, 4 left" in first["physical"][0]
    for n, lines in first.items():  # the table's figures are the plans' own
        for k, line in enumerate(lines, start=1):
            eq = recovery_plan(preset(n), k, cfg).steady
            assert (f"rotors {', '.join(map(str, eq.rotors))} left, steady spin "
                    f"{abs(eq.spin):.1f} rad/s (body rate {eq.body_rate:.1f}") in line
            assert f"), fastest rotor at {100 / eq.thrust_margin:.0f} % of its top speed" in line
            flown = S.flown_spin(preset(n), k, cfg)
            assert (f"settle at {flown[0]:.1f} rad/s, body rate {flown[1]:.1f})" in line) == (
                abs(flown[0] - abs(eq.spin)) > S.FLOWN_APART * abs(eq.spin))
    S._plan_table.cache_clear()

    def no_plan(*_):
        raise AssertionError("planned again")

    monkeypatch.setattr(S, "recovery_plan", no_plan)
    for n, lines in first.items():
        assert S.recovery_lines(preset(n), cfg) == lines
    S._plan_table.cache_clear()

    def no_hover(v, lost, cfg):
        raise ValueError(f"vehicle {v.name!r}: no relaxed hover after losing rotor {lost}")

    monkeypatch.setattr(S, "recovery_plan", no_hover)
    odd = preset("physical").with_(mass_kg=0.52)
    assert S.recovery_lines(odd, cfg)[1] == ("motor 2 lost: vehicle 'physical': no relaxed "
                                             "hover after losing rotor 2")
    S._plan_table.cache_clear()


def test_recovery_limits_are_the_plans_and_are_read_back_without_a_plan(tmp_path,
                                                                        monkeypatch):
    """recovery_limits: per lost motor the plan's feasibility and its two ratios to the limits
    (crazyflie: both missed; physical: both met); a second process reads them from the design
    cache without planning; a motor with no relaxed hover reads inf and says so."""
    import quadftc.control.spinning as S

    monkeypatch.setenv("QUADFTC_CACHE_DIR", str(tmp_path))
    S._plan_table.cache_clear()
    cfg = SpinConfig()
    for name in ("crazyflie", "physical"):
        v = preset(name)
        lim = S.recovery_limits(v, cfg)
        for k in range(1, 5):
            plan = recovery_plan(v, k, cfg)
            spin, speed = S._limit_ratios(plan.steady, cfg)
            assert tuple(lim[k - 1]) == (float(plan.feasible), spin, speed)
            assert (S.beyond_limits(v, cfg, k) is None) == plan.feasible
    assert S.beyond_limits(preset("crazyflie"), cfg, 1).startswith(
        "crazyflie: after losing motor 1 the steady spin is beyond the limits (body rate 47.3")
    S._plan_table.cache_clear()

    def no_plan(*_):
        raise AssertionError("planned again")

    monkeypatch.setattr(S, "recovery_plan", no_plan)
    assert S.beyond_limits(preset("physical"), cfg, 3) is None
    S._plan_table.cache_clear()

    def no_hover(v, lost, cfg):
        raise ValueError("no relaxed hover")

    monkeypatch.setattr(S, "recovery_plan", no_hover)
    odd = preset("physical").with_(mass_kg=0.51)
    assert S.recovery_limits(odd, cfg)[0].tolist() == [0.0, np.inf, np.inf]
    assert S.beyond_limits(odd, cfg, 2) == ("physical: after losing motor 2 there is no "
                                            "relaxed hover at all")
    S._plan_table.cache_clear()


def test_pair_fall_is_a_lower_bound_on_the_fall_before_the_opposite_rotor_comes_in():
    """x500: its pair lifts 87 % of the weight, so until the spin reaches the plan's r_on the
    vehicle must fall. The closed form agrees with the 1-D fall integrated numerically, and a
    flight from a 20 m hover falls at least that far. A two-rotor plan (physical) has no r_on;
    a pair that carries the weight (x450) gives no fall."""
    from scipy.integrate import solve_ivp

    from quadftc.control.spinning import pair_fall
    from quadftc.paths.specs import HoverPath
    from quadftc.studies.envelope import envelope_setting

    cfg = SpinConfig()
    v = preset("x500")
    plan = recovery_plan(v, 1, cfg)
    lift, r_on, fall = pair_fall(v, 1, plan)
    a, c = v.remaining_pair(1)
    weight = v.mass_kg * v.gravity_m_s2
    t_max = v.thrust_coefficients[[a - 1, c - 1]] * v.speed_max_rad_s**2
    assert lift == pytest.approx(t_max.sum() / weight, rel=1e-12) and 0.85 < lift < 0.9
    assert r_on == plan.r_on > 0.0 and plan.rho > 0.0
    # The spin-up at the pair's top drag torque, less what the rotors' reaction can give.
    izz = v.inertia_matrix[2, 2]
    kappa = v.drag_coefficients / v.thrust_coefficients
    accel = float(kappa[[a - 1, c - 1]] @ t_max) / izz
    hover = v.hover_speeds
    o = v.opposite(1)
    kick = v.rotor_inertia_kg_m2 * (np.sum(v.speed_max_rad_s - hover[[a - 1, c - 1]])
                                    + hover[0] + hover[o - 1]) / izz
    t_on = (r_on - kick) / accel
    # The 1-D fall integrated numerically: the pair at top thrust, the lost and the opposite
    # rotors' thrust decaying from their hover share with the spin-down, the largest drag.
    drag = max(v.translational_drag_n_s_m) / v.mass_kg
    beta = (v.thrust_coefficients[0] * hover[0] ** 2
            + v.thrust_coefficients[o - 1] * hover[o - 1] ** 2) / v.mass_kg
    g = v.gravity_m_s2

    def rhs(t, y):
        return [y[1], g * (1 - lift) - beta * np.exp(-2 * v.km_down * t) - drag * y[1]]

    ode = solve_ivp(rhs, (0.0, t_on), [0.0, 0.0], rtol=1e-10, atol=1e-12)
    assert fall == pytest.approx(ode.y[0, -1], rel=1e-6) and fall > 0.05
    s = envelope_setting(v, HoverPath(height_m=20.0)).with_(faults=(Fault(1, 5.0),),
                                                             duration=9.0)
    assert simulate(s).metrics["altitude_loss_m"] >= fall
    assert pair_fall(preset("physical"), 1, recovery_plan(preset("physical"), 1, cfg))[1:] == (
        np.inf, 0.0)
    x450 = preset("x450")
    lift, r_on, fall = pair_fall(x450, 1, recovery_plan(x450, 1, cfg))
    assert lift > 3 and np.isfinite(r_on) and fall == 0.0


def test_a_plan_within_the_limits_whose_pair_cannot_carry_the_weight_is_warned_about():
    """SHORT_PAIR's steady three-rotor spin meets the limits, but its pair lifts 90 % of the
    weight until r_on: the warning says so, as "may not" (some such vehicles survive from
    high enough), and quadftc vehicle's lines carry the same clause."""
    from vehicles import SHORT_PAIR

    from quadftc.control.spinning import beyond_limits, recovery_lines

    cfg = SpinConfig()
    assert all(recovery_plan(SHORT_PAIR, k, cfg).feasible for k in range(1, 5))
    why = beyond_limits(SHORT_PAIR, cfg, 1)
    assert why is not None and "beyond the limits" not in why
    assert why.startswith("short_pair: after losing motor 1 the pair left lifts at most 90 % "
                          "of the weight until the opposite rotor can come in at a spin of ")
    assert "from a hover at least 0." in why and why.endswith(
        "the spinning controller may not keep it flying (quadftc vehicle short_pair; "
        "docs/spinning-flight.md)")
    lines = recovery_lines(SHORT_PAIR, cfg)
    assert all("the pair left lifts at most 90 % of the weight" in ln for ln in lines)
    assert not any("beyond the limits" in ln for ln in lines)


def test_a_centre_of_mass_outside_the_rotors_left_is_reported_and_warned():
    """STRETCHED's rear losses leave the centre of mass 2.9 mm beyond the pair's line, the
    front rotor on the line's far side: quadftc vehicle's lines give the distance, the torque
    m g d and Vehicle.spin_up_tilt (42 deg, above its tilt_max_deg 30, so beyond_limits
    warns); its front losses (centre inside) say nothing of it."""
    from quadftc.control.spinning import beyond_limits, recovery_lines

    cfg = SpinConfig()
    lines = recovery_lines(STRETCHED, cfg)
    for k in (2, 4):
        d, _ = STRETCHED.loss_offset(k)
        tilt = STRETCHED.spin_up_tilt(k)
        assert d * 1e3 == pytest.approx(2.86, abs=0.01) and tilt == pytest.approx(42.3, abs=0.1)
        clause = (f"the centre of mass is {d * 1e3:.1f} mm outside the rotors left: until the "
                  f"spin turns the body nothing cancels "
                  f"{STRETCHED.mass_kg * STRETCHED.gravity_m_s2 * d:.3g} N m, of order "
                  f"{tilt:.0f} deg of tilt")
        assert lines[k - 1].endswith("; " + clause)
        assert beyond_limits(STRETCHED, cfg, k) == (
            f"stretched: after losing motor {k} {clause}, above its tilt_max_deg 30: the "
            "spinning controller may not keep it flying (quadftc vehicle stretched; "
            "docs/spinning-flight.md)")
    for k in (1, 3):
        assert "outside the rotors left" not in lines[k - 1]
        assert beyond_limits(STRETCHED, cfg, k) is None
    wide = dataclasses.replace(STRETCHED, tilt_max_deg=45.0)  # the forced tilt is within it
    assert beyond_limits(wide, cfg, 2) is None


@pytest.mark.parametrize(("name", "plan_off"), [("racer_xy", True), ("x450", False)])
def test_flown_spin_is_where_the_spin_settles_in_flight(name, plan_off):
    """flown_spin predicts the steady spin flown after a loss (hover, no noise, motor 1 lost
    at 5 s, the last 5 of 25 s) within 4 % (measured 3.1 % on racer_xy, 1.2 % on the x450).
    On racer_xy (I_x != I_y, three rotors) the plan's steady spin is more than 15 % off it
    (28.6 planned against 33.8 rad/s flown); on the x450 it is not (30.97 against 31.25)."""
    from vehicles import RACER_XY

    from quadftc import Scenario
    from quadftc.control.gains import mssc_for
    from quadftc.control.spinning import flown_spin
    from quadftc.paths.specs import HoverPath

    v = RACER_XY if name == "racer_xy" else preset(name)
    cfg = SpinConfig()
    scn = Scenario(plant=v, path=HoverPath(), faults=(Fault(1, 5.0),), scheme="spin",
                   mssc=mssc_for(v, True), duration=25.0, log_every=0)
    m = simulate(scn).metrics
    assert not m["crashed"]
    measured = m["steady_spin_rate_rad_s"]
    flown, body, axis = flown_spin(v, 1, cfg)
    assert flown == pytest.approx(measured, rel=0.04)
    assert body >= axis >= flown  # |(p, q, r)| >= max |component| >= |r|
    plan = abs(recovery_plan(v, 1, cfg).steady.spin)
    assert (abs(plan - measured) > 0.15 * measured) == plan_off


@pytest.mark.parametrize("name", ["physical", "paper"])
def test_flown_spin_is_the_plan_where_the_tables_pass_through_it(name):
    """Two rotors (`physical`) or I_x = I_y (`paper`, three rotors): the tables' quasi-
    equilibrium at the plan's spin is the plan's hover, so the spin settles at the plan's
    steady spin, with its body rate, on every motor."""
    from quadftc.control.spinning import flown_spin

    v, cfg = preset(name), SpinConfig()
    for k in range(1, 5):
        eq = recovery_plan(v, k, cfg).steady
        flown, body, axis = flown_spin(v, k, cfg)
        assert flown == pytest.approx(abs(eq.spin), rel=1e-4)
        assert body == pytest.approx(eq.body_rate, rel=1e-4)
        assert axis == pytest.approx(np.abs(eq.rates).max(), rel=1e-4)


def test_the_warning_gives_the_spin_the_tables_settle_at_where_it_is_not_the_plans():
    """RACER_XY's plan misses the body-rate limit (35.5 rad/s planned); the warning also says
    where the tables' spin settles (34.9 rad/s, body rate 37.8), which is what is flown."""
    from vehicles import RACER_XY

    from quadftc.control.spinning import beyond_limits, flown_spin

    cfg = SpinConfig()
    flown, body, _ = flown_spin(RACER_XY, 1, cfg)
    why = beyond_limits(RACER_XY, cfg, 1)
    assert why is not None and "body rate 35.5 rad/s as planned" in why
    assert f"the gain tables settle at {flown:.1f} rad/s, body rate {body:.1f}" in why
    assert "is not expected to keep it flying" in why


def test_pair_only_gains_are_the_lqr_of_the_model_without_the_opposite_rotor():
    """On the x450's three-rotor grid points the pair-only gains are the LQR (scipy, the
    configuration's weights) of the design's model with the second input and its state
    removed, and hold it stable; on its two-rotor points they are the table's own first row;
    and they are what the packed tables carry."""
    from scipy.linalg import solve_continuous_are

    from quadftc.control.spinning import (
        B_ROWS,
        G_K1,
        N_BLOCK,
        N_HK,
        N_ROW,
        S_BLOCKS,
        pack_spin,
        pair_only_gains,
    )

    v, cfg = preset("x450"), SpinConfig(pair_only=True)
    rs, points, K = gain_table(v, 1, cfg)
    packed = pack_spin(v, cfg)
    three = [i for i, d in enumerate(points) if d.m == 2]
    two = [i for i, d in enumerate(points) if d.m == 1]
    assert len(three) >= 5 and len(two) >= 5
    Q = np.diag([cfg.q_rate, cfg.q_rate, cfg.q_axis, cfg.q_axis, cfg.q_input])
    for i in three:
        d = points[i]
        A, B = d.A[:5, :5], d.B[:5, :1]
        P = solve_continuous_are(A, B, Q, np.array([[cfg.r_input]]))
        k = (B.T @ P / cfg.r_input)[0]
        got = pair_only_gains(d, cfg, K[i, 0, :N_HK])
        np.testing.assert_allclose(got, k, rtol=1e-9)
        assert np.linalg.eigvals(A - B @ got[None, :]).real.max() < 0.0
        assert np.linalg.norm(got - K[i, 0, :N_HK]) > 0.01 * np.linalg.norm(got)
    for i in two:
        np.testing.assert_array_equal(pair_only_gains(points[i], cfg, K[i, 0, :N_HK]),
                                      K[i, 0, :N_HK])
    for i in three + two:
        row = S_BLOCKS + B_ROWS + i * N_ROW
        assert row + N_ROW <= S_BLOCKS + N_BLOCK
        np.testing.assert_allclose(packed[row + G_K1:row + G_K1 + N_HK],
                                   pair_only_gains(points[i], cfg, K[i, 0, :N_HK]), rtol=1e-12)


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_an_opposite_rotor_that_cannot_follow_its_share_hands_over_to_the_pair(lost):
    """FAST_MOTORS (r* 0.66 rad/s: the opposite rotor is scheduled in from 0.86 rad/s, its
    share near 0), a hover 10 m up, noise, rate detector, instant switch, each motor lost at
    22 s. The two-input law (the default) asks the opposite rotor for less than no thrust
    on most ticks of the first second, and with that input cut at 0 the tilt grows to 48
    degrees and the RMSE after the loss is 0.47-0.52 m. With the pair-only design flying
    on those ticks (pair_only): 20-22 degrees and 0.071-0.078 m (measured 2026-12-24)."""
    from quadftc import HoverPath
    from quadftc.studies.envelope import envelope_setting

    scn = envelope_setting(FAST_MOTORS, HoverPath(height_m=10.0)).with_(
        faults=(Fault(lost, 22.0),), duration=32.0, spin=SpinConfig(pair_only=True))
    off = simulate(scn.with_(spin=SpinConfig())).metrics
    assert off["max_tilt_deg"] > 40.0 and off["rmse_post_fault_m"] > 0.3  # the default law
    m = simulate(scn).metrics
    assert not m["crashed"]
    assert m["max_tilt_deg"] < 30.0, m["max_tilt_deg"]
    assert m["rmse_post_fault_m"] < 0.1, m["rmse_post_fault_m"]


def test_the_pair_only_share_rises_from_r_on_to_past_the_hypotheses_r_star():
    """With pair_only on, pair_only_spin is BAND_WIDEN times the r* of the adaptive band's
    largest hypothesis (I_z - (I_x + I_y) / 2 inertia_error under the model's), the
    model's own with inertia_error 0; the packed share is 0 on two-rotor rows, 0 at r_on,
    1 from pair_only_spin, linear between (FAST_MOTORS: r_on 0.86, pair_only_spin 1.85
    rad/s); with pair_only off (the default) it is 0 everywhere."""
    from quadftc.control.spinning import (
        B_ROWS,
        BAND_WIDEN,
        G_K1_ON,
        N_ROW,
        S_BLOCKS,
        hypothesis_vehicle,
        pack_spin,
        pair_only_spin,
        pair_share,
    )

    v, cfg = FAST_MOTORS, SpinConfig(pair_only=True)
    plan = recovery_plan(v, 1, cfg)
    r_pair = pair_only_spin(v, 1, cfg)
    assert r_pair == pytest.approx(
        BAND_WIDEN * abs(uncontrollable_spin(hypothesis_vehicle(v, -0.6), 1)), rel=1e-12)
    assert pair_only_spin(v, 1, SpinConfig(inertia_error=0.0)) == pytest.approx(
        BAND_WIDEN * abs(uncontrollable_spin(v, 1)), rel=1e-12)
    assert plan.r_on < r_pair < abs(plan.steady.spin)
    rs, points, _ = gain_table(v, 1, cfg)
    packed = pack_spin(v, cfg)
    shares = np.array([packed[S_BLOCKS + B_ROWS + i * N_ROW + G_K1_ON] for i in range(len(rs))])
    r = np.abs(rs)
    three = np.array([d.m == 2 for d in points])
    assert three.any() and (~three).any()
    np.testing.assert_array_equal(shares[~three], 0.0)
    expect = np.clip((r - plan.r_on) / (r_pair - plan.r_on), 0.0, 1.0)
    np.testing.assert_allclose(shares[three], expect[three], atol=1e-12)
    assert (shares[three & (r >= r_pair)] == 1.0).all()
    j = int(np.flatnonzero(three)[0])
    mid = 0.5 * (plan.r_on + r_pair) * np.sign(rs[j])
    assert pair_share(dataclasses.replace(points[j], r=mid), plan, r_pair, cfg) == \
        pytest.approx(0.5, abs=1e-12)
    off = pack_spin(v, SpinConfig())  # the default: the two-input law everywhere
    np.testing.assert_array_equal(
        [off[S_BLOCKS + B_ROWS + i * N_ROW + G_K1_ON] for i in range(len(rs))], 0.0)


def test_the_pair_only_design_sets_the_opposite_rotor_to_zero_not_to_its_share():
    """Flight 118 of examples/mixed_latency.toml's x450 on the paper's path (motor 4, switch
    after 38 ms; its plant's I_z - (I_x + I_y) / 2 is 20.5 % under the model's), flown with
    pair_only and inertia_error 0, so that the pair-only design takes the whole command from
    r_on on (22.6 rad/s, near the plant's own r*). With the opposite rotor commanded to zero
    and its share moved to the pair it survives (RMSE after 0.083 m), as the default law does;
    with the opposite rotor held at its share it reached the ground (measured 2026-12-24)."""
    from pathlib import Path

    from quadftc._schema import replace
    from quadftc.studies.campaign import flight as campaign_flight
    from quadftc.studies.campaign import load_spec

    spec = load_spec(Path(__file__).parents[1] / "examples" / "mixed_latency.toml")
    group = next(g for g in spec.groups if g.vehicle == "x450" and g.path == "paper")
    scn, _ = campaign_flight(spec, group, 118)
    m = simulate(scn.with_(spin=replace(scn.spin, pair_only=True, inertia_error=0.0))).metrics
    assert not m["crashed"]
    assert m["rmse_post_fault_m"] < 0.1, m["rmse_post_fault_m"]


@pytest.mark.parametrize("inertia", [None, (0.0020, 0.0026, 0.004)])
def test_inertia_margin_brings_the_coupling_window_to_the_fraction_of_the_spin(inertia):
    """inertia_margin's x: with I_z (1 - x) the plant's coupling window reaches 0.9 of the
    spin, checked by nothing but coupling_window on that vehicle: on `physical` (I_x = I_y,
    the window one point) and with I_x != I_y (two edges, the wider one reaching it first).
    A window already past the fraction gives 0; no spin, inf."""
    from quadftc.control.spinning import coupling_window, inertia_margin

    v = PHYSICAL if inertia is None else PHYSICAL.with_(inertia_kg_m2=inertia)
    spin = recovery_plan(v, 1, SpinConfig()).steady.spin
    x = inertia_margin(v, 1, spin)
    ix, iy, iz = v.inertia_kg_m2
    moved = v.with_(inertia_kg_m2=(ix, iy, iz * (1.0 - x)))
    assert 0.0 < x < 0.5
    assert max(abs(z) for z in coupling_window(moved, 1)) == pytest.approx(0.9 * abs(spin),
                                                                          rel=1e-6)
    assert inertia_margin(v, 1, spin, fraction=0.1) == 0.0  # the window already past it
    assert inertia_margin(v, 1, 0.0) == np.inf


def test_inertia_margin_of_physical_in_closed_form():
    """I_x = I_y: r* = 15.8 rad/s scales as 1 / (I_z - I_x), so 0.9 of the spin is reached
    at 1 - x I_z / (I_z - I_x) = 15.8 / (0.9 |spin|)."""
    from quadftc.control.spinning import inertia_margin

    spin = recovery_plan(PHYSICAL, 1, SpinConfig()).steady.spin
    ix, _, iz = PHYSICAL.inertia_kg_m2
    assert inertia_margin(PHYSICAL, 1, spin) == pytest.approx(
        (1.0 - 15.7957 / (0.9 * abs(spin))) * (iz - ix) / iz, rel=1e-3)


def test_recovery_lines_state_the_inertia_margin():
    line = recovery_lines(PHYSICAL)[0]
    assert ("; coupling zero 15.8 rad/s (0.63 of the spin, 0.9 of it if I_z were 12 % smaller); "
            "tips at") in line


@pytest.mark.parametrize("v", [preset("x450"), SLOW_SPIN, FAST_MOTORS, PHYSICAL],
                         ids=lambda v: v.name)
def test_the_opposite_rotor_has_no_share_of_the_table_below_r_on(v):
    """The tick interpolates the gain table on the spin, so the opposite rotor's share (and
    its differential command) is nonzero from the last grid point below r_on. The grid of a
    three-rotor plan has r_on and the steady spin as points, exactly (the step stretched to
    a whole number of steps between them), so the share is 0 up to r_on and rises past it,
    and the design at r_on has one input. Before, on SLOW_SPIN (step 1.13 rad/s) the
    opposite rotor came in at 3.00 rad/s, inside its coupling window (3.07), not at r_on =
    3.99. A two-rotor plan keeps the plain grid, bit for bit."""
    from quadftc.control.spinning import GRID_HIGH, GRID_LOW, N_GRID, _rho_at, spin_grid

    cfg = SpinConfig()
    for lost in (1, 2, 3, 4):
        plan = recovery_plan(v, lost, cfg)
        rs = spin_grid(plan)
        top = abs(plan.steady.spin)
        nominal = (GRID_HIGH - GRID_LOW) * top / (N_GRID - 1)
        steps = np.diff(rs) * np.sign(plan.steady.spin)
        np.testing.assert_allclose(steps, steps.mean(), rtol=1e-12)
        assert list(np.abs(rs)).count(top) == 1  # where the tables settle (flown_spin)
        if plan.rho == 0.0:
            plain = np.sign(plan.steady.spin) * np.linspace(GRID_LOW * top, GRID_HIGH * top,
                                                            N_GRID)
            np.testing.assert_array_equal(rs, plain)
            continue
        assert abs(steps.mean() / nominal - 1.0) < 0.1
        assert abs(abs(rs[0]) * np.sign(rs[0] * plan.steady.spin) - GRID_LOW * top) \
            <= 0.5 * steps.mean() + 1e-12
        shares = np.array([_rho_at(plan, float(r)) for r in rs])
        on = list(np.abs(rs)).index(plan.r_on)  # exactly: the design there has one input
        assert np.all(shares[:on + 1] == 0.0) and np.all(shares[on + 1:] > 1e-6)


def test_a_heavy_slow_spinning_x_flies_on_with_the_opposite_rotor_off_to_r_on():
    """SLOW_SPIN (3.9 kg, steady spin 30 rad/s on three rotors, spin-up about 2.5 rad/s^2),
    the envelope's setting, each motor lost at 22 s on the paper's path and the figure-eight,
    instant switch. With the opposite rotor in a grid step below r_on (before the grid had a
    point at r_on) it tilted to 69-70 degrees on the paper's path (RMSE after 0.36-0.45 m)
    and was lost on motors 2 and 3 of the figure-eight (tilts 130-133). Now, measured over
    seeds 1-5: tilts 28-49 degrees, RMSE after 0.20-0.29 m, height lost at most 0.075 m."""
    from quadftc import load_path
    from quadftc.studies.envelope import envelope_setting

    scns = [envelope_setting(SLOW_SPIN, load_path(p)).with_(faults=(Fault(k, 22.0),),
                                                           duration=32.0)
            for p in ("paper", "figure8") for k in (1, 2, 3, 4)]
    for scn, r in zip(scns, simulate_batch(scns), strict=True):
        m, k = r.metrics, (type(scn.path).__name__, scn.faults[0].motor)
        assert not m["crashed"], k
        assert m["max_tilt_deg"] < 55.0, k
        assert m["rmse_post_fault_m"] < 0.33 and m["altitude_loss_m"] < 0.15, k


@pytest.mark.parametrize("v", [LEAN, STRETCHED], ids=lambda v: v.name)
def test_no_design_point_leans_far_past_the_steady_hover(v):
    """Near r* an asymmetric frame balances roll and pitch only with large transverse rates:
    its quasi-equilibria lean far from body z (LEAN 48, STRETCHED 55 degrees; their steady
    hovers 2-4), and the table flew to them at the switch. Those spins take the nearest design
    leaning at most TILT_SLACK_DEG past the steady hover's, or the tilt the spin-up forces
    anyway (STRETCHED's rear losses, motor 2 here: 42 degrees)."""
    from quadftc.control.spinning import TILT_SLACK_DEG, _tables

    for lost in (1, 2):
        plan = recovery_plan(v, lost, SpinConfig())
        _, points, _, _, own = _tables(v, lost, SpinConfig())
        bound = plan.steady.tilt_deg + max(TILT_SLACK_DEG, v.spin_up_tilt(lost))
        leans = [d.hover.tilt_deg for d in own if d is not None]
        assert max(leans) > bound + 5.0  # the rule has work to do
        assert max(p.hover.tilt_deg for p in points) <= bound


def test_the_tilt_a_spin_up_forces_keeps_the_designs_leaning_that_far():
    """STRETCHED's rear loss (motor 2) leaves the centre of mass 2.9 mm outside the rotors
    left, and the spin-up tilts the body about 42 degrees whatever flies
    (Vehicle.spin_up_tilt): designs leaning up to that past the steady hover stay (46.3
    degrees kept, 4.2 steady), those past it go (55)."""
    from quadftc.control.spinning import TILT_SLACK_DEG, _tables

    cfg = SpinConfig()
    plan = recovery_plan(STRETCHED, 2, cfg)
    _, points, _, _, own = _tables(STRETCHED, 2, cfg)
    kept = max(p.hover.tilt_deg for p in points)
    forced = plan.steady.tilt_deg + STRETCHED.spin_up_tilt(2)
    assert plan.steady.tilt_deg + TILT_SLACK_DEG + 20.0 < kept <= forced
    assert max(d.hover.tilt_deg for d in own if d is not None) > forced + 5.0


def test_a_slightly_stretched_x_keeps_level_enough_to_fly_every_loss():
    """LEAN, the envelope's setting, each motor lost at 22 s on the paper's path, instant
    switch. Flying to the leaning designs, the switch commanded one rotor of the pair to its
    top speed and the other to 0 for 0.17 s and every loss was lost (tilts 116-155 degrees),
    10 m up motors 2 and 4. Now (seeds 1-2): tilts 52-83 degrees, height lost at most 0.19 m,
    RMSE after 0.49-0.98 m (the body drifts while it spins up)."""
    from quadftc import load_path
    from quadftc.studies.envelope import envelope_setting

    scns = [envelope_setting(LEAN, load_path("paper")).with_(faults=(Fault(k, 22.0),),
                                                            duration=32.0)
            for k in (1, 2, 3, 4)]
    for scn, r in zip(scns, simulate_batch(scns), strict=True):
        m, k = r.metrics, scn.faults[0].motor
        assert not m["crashed"], k
        assert m["max_tilt_deg"] < 90.0 and m["altitude_loss_m"] < 0.3, k
        assert m["rmse_post_fault_m"] < 1.2, k


@settings(max_examples=300, deadline=None)
@given(top=hst.floats(0.5, 200.0), on=hst.floats(0.01, 0.8), sign=hst.sampled_from([-1.0, 1.0]))
def test_the_spin_grid_has_r_on_and_the_steady_spin_a_stretched_step_apart(top, on, sign):
    """Any three-rotor plan (r_on at most 0.8 of the steady spin, as recovery_plan keeps it):
    both are grid points, exactly; the step is within 10 % of the plain grid's and the grid
    starts within half a step of GRID_LOW times the spin."""
    from types import SimpleNamespace

    from quadftc.control.spinning import GRID_HIGH, GRID_LOW, N_GRID, spin_grid

    plan = SimpleNamespace(steady=SimpleNamespace(spin=sign * top), rho=0.5, r_on=on * top)
    rs = spin_grid(plan) * sign
    nominal = (GRID_HIGH - GRID_LOW) * top / (N_GRID - 1)
    step = (rs[-1] - rs[0]) / (N_GRID - 1)
    assert list(rs).count(plan.r_on) == 1 and list(rs).count(top) == 1
    np.testing.assert_allclose(np.diff(rs), step, rtol=1e-9)
    assert abs(step / nominal - 1.0) <= 0.1 + 1e-12
    assert abs(rs[0] - GRID_LOW * top) <= 0.5 * step * (1 + 1e-9)
