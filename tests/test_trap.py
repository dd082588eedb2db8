"""The asymmetric window: where the pair's two cross couplings vanish at different spins, the
free transverse motion is a saddle that brakes the spin-up; the raised rate weight that
answers it after a late switch (docs/spinning-flight.md, section 2, "The asymmetric window")."""

from pathlib import Path

import numpy as np
import pytest

from quadftc import SpinConfig, preset, simulate
from quadftc._schema import replace
from quadftc.control.spinning import (
    N_RAISED,
    N_SPIN_STATE,
    S_BLOCKS,
    S_TRAP,
    SS_TRAP,
    TRAP_LATCH,
    _pair_axes,
    coupling_window,
    pack_spin,
    pair_asymmetry,
    rate_jacobian,
    rate_weight,
    recovery_plan,
    relaxed_hover,
    spin_control,
    spinning_equilibrium,
    trap_rate,
    trap_window,
    uncontrollable_spin,
)
from quadftc.plant.model import attitude_trig, rate_model

PHYSICAL = preset("physical")
X450 = preset("x450")
CFG = SpinConfig()


def _asymmetric(v, fx: float, fy: float):
    ix, iy, iz = v.inertia_kg_m2
    return v.with_(inertia_kg_m2=(ix * fx, iy * fy, iz))


def _pair_jacobian(v, lost: int, r: float) -> np.ndarray:
    """d(w_e, w_u)'/d(w_e, w_u) at spin r, in the pair's frame (e torque axis, u its line)."""
    e, u = _pair_axes(v, lost)
    T = np.array([e, u])
    eq = spinning_equilibrium(v, lost)
    return T @ rate_jacobian(v, r, eq.net_rotor_speed) @ T.T


def test_the_window_closes_on_r_star_when_the_two_moments_are_equal():
    """`physical` ('+', I_x = I_y) and the x450 (X, I_x != I_y but its diagonal pairs see
    equal moments): both couplings vanish at r*, within 0.1 % of it (measured: to 1e-12 on
    `physical`, 0.05 % on the x450)."""
    for v in (PHYSICAL, X450):
        for lost in (1, 2):
            lo, hi = coupling_window(v, lost)
            star = uncontrollable_spin(v, lost)
            assert lo == pytest.approx(star, rel=1e-3) and hi == pytest.approx(star, rel=1e-3)


@pytest.mark.parametrize("fx, fy", [(0.9, 1.05), (1.08, 0.95)])
def test_the_window_of_a_plus_frame_follows_its_two_moments(fx, fy):
    """'+' pairs lie on the body axes: each coupling's zero r satisfies (I_z - I) r + h = 0
    with I the moment about one of the two axes, so the two zeros stand in the ratio of
    I_z - I_x to I_z - I_y (an independent closed form); inside the window the free motion
    is a saddle (real eigenvalues of both signs), outside it a precession (imaginary)."""
    v = _asymmetric(PHYSICAL, fx, fy)
    ix, iy, iz = v.inertia_kg_m2
    lo, hi = coupling_window(v, 1)
    assert abs(hi) / abs(lo) == pytest.approx(max(iz - ix, iz - iy) / min(iz - ix, iz - iy),
                                              rel=1e-6)
    inside = np.linalg.eigvals(_pair_jacobian(v, 1, 0.5 * (lo + hi)))
    assert np.all(np.abs(inside.imag) < 1e-9) and inside.real.min() < 0 < inside.real.max()
    for r in (0.5 * lo, 1.3 * hi):
        outside = np.linalg.eigvals(_pair_jacobian(v, 1, r))
        assert np.all(np.abs(outside.real) < 1e-9) and np.all(np.abs(outside.imag) > 0.1)


def _free_spin(v, lost: int, r0: float, w0: float, seconds: float) -> np.ndarray:
    """Body rates of the rate rows of Eq. (8) (RK4, 1 ms) with the two-rotor hover's rotor
    speeds and yaw torque held, from spin r0 and a transverse rate w0 about the pair's line,
    no roll or pitch torque: the body alone, as it spins up."""
    eq = spinning_equilibrium(v, lost)
    vp = v.pack()
    _, u = _pair_axes(v, lost)
    w = np.array([w0 * u[0], w0 * u[1], r0])
    tz = eq.yaw_torque

    def f(w):
        return np.array(rate_model(w[0], w[1], w[2], 0.0, 0.0, tz, eq.net_rotor_speed, vp))

    out = [w.copy()]
    dt = 1e-3
    for _ in range(int(seconds / dt)):
        k1 = f(w)
        k2 = f(w + 0.5 * dt * k1)
        k3 = f(w + 0.5 * dt * k2)
        k4 = f(w + dt * k3)
        w = w + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(w.copy())
    return np.array(out)


def test_in_the_window_a_transverse_rate_past_the_trap_rate_brakes_the_spin_up():
    """A '+' frame whose moments differ by 14 % (trap rate 13.3 rad/s by `trap_rate`, its own
    asymmetry only), from the middle of its window with the pair's yaw torque held: 16 rad/s
    about the pair's line and the spin falls back (measured |r| 15.9 -> 13.9 rad/s after 1.5
    s, the transverse rate 40); 8 rad/s and it spins up through the window (24.3), as the
    same body with I_x = I_y does from 16 rad/s, its transverse rate a precession's."""
    asym = _asymmetric(PHYSICAL, 0.93, 1.07)
    sym = _asymmetric(PHYSICAL, 1.0, 1.0)
    w_trap = trap_rate(asym, 2, replace(CFG, asymmetry_error=0.0))
    assert 8.0 < w_trap < 16.0
    lo, hi = coupling_window(asym, 2)
    r0 = 0.5 * (lo + hi)
    trapped = _free_spin(asym, 2, r0, 16.0, 1.5)
    through = _free_spin(asym, 2, r0, 8.0, 1.5)
    sym_16 = _free_spin(sym, 2, r0, 16.0, 1.5)
    assert abs(trapped[-1, 2]) < abs(r0) and np.hypot(*trapped[-1, :2]) > 30.0
    assert abs(through[-1, 2]) > 1.2 * abs(hi)
    assert abs(sym_16[-1, 2]) > 1.2 * abs(hi)
    assert np.hypot(sym_16[:, 0], sym_16[:, 1]).max() < 17.0


def test_the_pair_asymmetry_counts_the_moments_errors_on_plus_pairs_only():
    """error sqrt(I_x^2 + I_y^2) |cos 2 phi|: all of it on `physical`'s pairs (on the body
    axes), none on the x450's diagonal pairs, whose own asymmetry is 0 too."""
    ix, iy, _ = PHYSICAL.inertia_kg_m2
    assert pair_asymmetry(PHYSICAL, 1, 0.3) == pytest.approx(0.3 * np.hypot(ix, iy), rel=1e-12)
    assert pair_asymmetry(PHYSICAL, 1, 0.0) == 0.0
    assert pair_asymmetry(X450, 1, 0.3) == pytest.approx(0.0, abs=1e-12)
    v = _asymmetric(PHYSICAL, 0.9, 1.0)
    assert pair_asymmetry(v, 1, 0.0) == pytest.approx(0.1 * ix, rel=1e-9)


def test_the_rate_weight_prices_the_trap_rate_like_a_radian_of_axis_error():
    """q = max(q_rate, q_axis / w^2), w^2 = (yaw torque at r* - yaw drag there) / dI: on
    `physical` w 7.7 rad/s, q 11.9 (from 1.1); on the x450 and with asymmetry_error 0 on
    `physical`, nothing to trap, q_rate as given."""
    star = abs(uncontrollable_spin(PHYSICAL, 1))
    plan = recovery_plan(PHYSICAL, 1, CFG)
    eq = relaxed_hover(PHYSICAL, 1, 0.0, spin=float(np.sign(plan.steady.spin) * star))
    kl, kq = PHYSICAL.rotational_drag_n_m_s[2], PHYSICAL.rotational_drag_quadratic_n_m_s2[2]
    net = abs(eq.yaw_torque) - kl * star - kq * star ** 2
    w = trap_rate(PHYSICAL, 1, CFG)
    assert w ** 2 == pytest.approx(net / pair_asymmetry(PHYSICAL, 1, 0.3), rel=1e-9)
    assert 7.0 < w < 8.5
    assert rate_weight(PHYSICAL, 1, CFG) == pytest.approx(CFG.q_axis / w ** 2, rel=1e-12)
    assert rate_weight(X450, 1, CFG) == CFG.q_rate
    off = replace(CFG, asymmetry_error=0.0)
    assert trap_rate(PHYSICAL, 1, off) == np.inf and rate_weight(PHYSICAL, 1, off) == CFG.q_rate
    lo, hi = trap_window(PHYSICAL, 1, CFG)
    assert lo < star < hi and trap_window(X450, 1, CFG) == (0.0, 0.0)


def test_without_an_asymmetry_allowance_no_raised_tables_are_packed():
    """asymmetry_error 0 on `physical`: no latch level and the raised blocks left empty (the
    plain blocks are the tables of before the rule); with it, raised blocks and a level at
    TRAP_LATCH times the trap rate."""
    off = pack_spin(PHYSICAL, replace(CFG, asymmetry_error=0.0))
    on = pack_spin(PHYSICAL, CFG)
    assert not off[S_TRAP:S_TRAP + 4].any() and not off[S_BLOCKS + N_RAISED:].any()
    assert np.array_equal(off[S_BLOCKS:S_BLOCKS + N_RAISED], on[S_BLOCKS:S_BLOCKS + N_RAISED])
    assert on[S_TRAP] == pytest.approx(TRAP_LATCH * trap_rate(PHYSICAL, 1, CFG), rel=1e-12)
    assert on[S_BLOCKS + N_RAISED:].any()


@pytest.mark.parametrize("rate, latched", [(0.3, 0.0), (5.0, 1.0)])
def test_the_switch_latches_the_raised_tables_only_past_the_level(rate, latched):
    """spin_control's first tick: a body rate below TRAP_LATCH x trap rate (3.1 rad/s on
    `physical`; an instant switch leaves 0.1-0.5) flies the plain tables, above it the raised
    ones; the x450, with nothing to trap, never latches."""
    from quadftc.paths.evaluate import N_REF
    from quadftc.plant.model import E_P

    for v, expect in ((PHYSICAL, latched), (X450, 0.0)):
        y = np.zeros(12)
        y[E_P] = rate
        st = np.zeros(N_SPIN_STATE)
        eq = recovery_plan(v, 1, CFG).steady
        att = attitude_trig(y)
        spin_control(y, att, np.zeros(N_REF), 1, np.array(eq.speeds), v.pack(), pack_spin(v, CFG),
                     st, 1e-3, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(4))
        assert st[SS_TRAP] == expect


@pytest.mark.parametrize("group, flight", [(0, 54), (1, 130)])
def test_a_campaign_flight_trapped_in_the_window_flies_with_the_raised_weight(group, flight):
    """Flights of examples/mixed_latency.toml's `physical` (paper's path, motor 4 after 54 ms;
    figure-eight, motor 4 after 41 ms; I_x and I_y drawn 16 and 11 points apart): lost with
    asymmetry_error 0, the spin stalled in the plant's window (|r| 16.7 against 14.2-17.7
    rad/s; measured), flown with the rule."""
    from quadftc.studies.campaign import flight as campaign_flight
    from quadftc.studies.campaign import load_spec

    spec = load_spec(Path(__file__).parents[1] / "examples" / "mixed_latency.toml")
    scn, _ = campaign_flight(spec, spec.groups[group], flight)
    off = simulate(scn.with_(spin=replace(scn.spin, asymmetry_error=0.0))).metrics
    on = simulate(scn).metrics
    assert off["crashed"] and not on["crashed"]


def test_the_raised_tables_give_way_once_the_recovery_is_over():
    """Latched at the switch (5 rad/s), the raised tables fly while the rates' deviation from
    the design's stays above the latch level, and give way to the model's once it has stayed
    below for TRAP_CALM_S (0.5 s), not a tick earlier."""
    from quadftc.control.spinning import TRAP_CALM_S
    from quadftc.paths.evaluate import N_REF
    from quadftc.plant.model import E_P

    eq = recovery_plan(PHYSICAL, 1, CFG).steady
    sc, dt = pack_spin(PHYSICAL, CFG), 1e-3
    st = np.zeros(N_SPIN_STATE)

    def tick(p):
        y = np.zeros(12)
        y[E_P] = p
        att = attitude_trig(y)
        spin_control(y, att, np.zeros(N_REF), 1, np.array(eq.speeds), PHYSICAL.pack(), sc, st, dt,
                     np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(4))

    tick(5.0)
    assert st[SS_TRAP] == 1.0
    for _ in range(2000):  # still recovering: the deviation stays past the level
        tick(5.0)
    assert st[SS_TRAP] == 1.0
    calm = int(round(TRAP_CALM_S / dt))
    for _ in range(calm - 2):
        tick(0.0)
    assert st[SS_TRAP] == 1.0
    for _ in range(3):
        tick(0.0)
    assert st[SS_TRAP] == 0.0
    tick(5.0)  # the latch is the switch's: it does not come back
    assert st[SS_TRAP] == 0.0
