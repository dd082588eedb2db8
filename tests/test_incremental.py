"""The MSSC's incremental form and the yaw-last allocation: the nominal loop that holds the
vehicle between a rotor's loss and the switch (docs/spinning-flight.md, section 3)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vehicles import x_vehicle

from quadftc import preset
from quadftc.control.allocation import allocate, allocate_yaw_last, allocation_tables
from quadftc.control.gains import incremental_tau, mssc_for
from quadftc.control.supervision import MODE_NOMINAL
from quadftc.paths import PATH_NAMES
from quadftc.plant.faults import Fault
from quadftc.simulation import LOG_COLUMNS, Scenario, simulate
from quadftc.studies.envelope import DEFAULT_FAULT_TIMES_S, envelope_scenarios

PHYSICAL = preset("physical")
COL = {n: i for i, n in enumerate(LOG_COLUMNS)}
SMALL_X = x_vehicle("small_x", 0.8, (0.005, 0.006, 0.01), 0.18, 8e-6, 1.2e-7, 2.5e-5, 0.03,
                    800.0)


def _squares(A, u):
    return A[0] @ u


@pytest.mark.parametrize("v", [PHYSICAL, preset("x450"), SMALL_X], ids=lambda v: v.name)
def test_yaw_last_allocation_gives_up_yaw_only_and_only_as_far_as_a_rotor_needs(v):
    vp = v.pack()
    A = allocation_tables(vp)
    smax = v.speed_max_rad_s ** 2
    hover = np.array([v.mass_kg * v.gravity_m_s2, 0.0, 0.0, 0.0])
    # Within the rotors' range: the same commands as the plain allocation.
    u = hover + np.array([0.0, 0.01, -0.02, 0.003])
    a, b = np.zeros(4), np.zeros(4)
    allocate(A, 0, u.copy(), vp, a)
    w = u.copy()
    allocate_yaw_last(A, 0, w, vp, b)
    assert np.array_equal(a, b) and np.array_equal(w, u)
    # A yaw demand past the range: scaled until one rotor is exactly at 0, the other inputs kept.
    big = hover.copy()
    big[3] = 100.0
    w = big.copy()
    allocate_yaw_last(A, 0, w, vp, b)
    s = _squares(A, w)
    assert 0.0 < w[3] < big[3] and w[:3].tolist() == big[:3].tolist()
    assert s.min() == pytest.approx(0.0, abs=1e-9 * smax) and s.max() <= smax * (1 + 1e-12)
    assert b == pytest.approx(np.sqrt(np.maximum(s, 0.0)), rel=1e-12)
    # Roll and pitch already past the range: yaw given up entirely.
    over = hover.copy()
    over[1] = 50.0 * v.mass_kg * v.gravity_m_s2
    over[3] = 1.0
    w = over.copy()
    allocate_yaw_last(A, 0, w, vp, b)
    assert w[3] == 0.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_yaw_last_keeps_every_rotor_in_range_where_yaw_alone_left_it(x):
    v = PHYSICAL
    vp = v.pack()
    A = allocation_tables(vp)
    smax = v.speed_max_rad_s ** 2
    mg = v.mass_kg * v.gravity_m_s2
    # Collective 0.5-1.5 m g, roll and pitch within what leaves every rotor in range without
    # yaw (0.1 N m moves a rotor by 0.48 of its squared speed at 0.5 m g), yaw up to 0.1 N m
    # (past the range for much of the draw).
    u = np.array([mg * (1.0 + 0.5 * x[0]), 0.1 * x[1], 0.1 * x[2], 0.1 * x[3]])
    base = _squares(A, np.array([u[0], u[1], u[2], 0.0]))
    assert base.min() >= 0.0 and base.max() <= smax  # the premise: room without yaw
    w = u.copy()
    allocate_yaw_last(A, 0, w, vp, np.zeros(4))
    s = _squares(A, w)
    assert abs(w[3]) <= abs(u[3]) and np.sign(w[3]) * np.sign(u[3]) >= 0.0
    assert s.min() >= -1e-9 * smax and s.max() <= smax * (1 + 1e-9)
    at_bound = min(abs(s.min()), abs(s.max() - smax)) <= 1e-9 * smax
    assert w[3] == u[3] or at_bound  # scaled only as far as a rotor needs


def _flight(plant, path, tau, **kw):
    s = Scenario(plant=plant, model=PHYSICAL, scheme="mssc", path=PATH_NAMES[path],
                 duration=30.0, faults=(), log_every=1,
                 mssc=replace(mssc_for(PHYSICAL, True), incremental_tau=tau), **kw)
    L = simulate(s).log
    e = np.linalg.norm(L[:, [COL["x_m"], COL["y_m"], COL["z_m"]]]
                       - L[:, [COL["x_ref_m"], COL["y_ref_m"], COL["z_ref_m"]]], axis=1)
    return float(np.sqrt(np.mean(e[L[:, 0] > 5.0] ** 2)))


@pytest.mark.parametrize("path", ["paper", "figure8"])
def test_incremental_form_leaves_a_flight_the_model_describes_as_it_was(path):
    """No mismatch, no noise: the innovation is the integration's only (RK4 against the
    observer's trapezoid), and the tracking error is the plain MSSC's (measured equal to
    1e-5 m: 0.00478 m on the paper's path, 0.04434 m on the figure-eight)."""
    assert _flight(PHYSICAL, path, 0.01) == pytest.approx(_flight(PHYSICAL, path, 0.0), abs=1e-4)


@pytest.mark.parametrize("path", ["paper", "figure8"])
def test_incremental_form_takes_out_a_weak_rotors_steady_error(path):
    """Rotor 1 with 10 % less thrust than the model (below any detector's threshold here: the
    scheme 'mssc' never switches): the plain MSSC answers the torque it did not model with a
    steady tilt and flies 0.13-0.14 m off the path; the incremental form measures it as the
    rate rows' innovation and cancels it (measured 0.129 -> 0.005 m on the paper's path,
    0.137 -> 0.044 m on the figure-eight, whose own error is 0.044 m)."""
    rot = list(PHYSICAL.rotors)
    rot[0] = replace(rot[0], thrust_coefficient=PHYSICAL.thrust_coefficient * 0.9)
    weak = replace(PHYSICAL, rotors=tuple(rot))
    healthy = _flight(PHYSICAL, path, 0.0)
    plain, inc = _flight(weak, path, 0.0), _flight(weak, path, 0.01)
    assert plain > healthy + 0.08
    assert inc < healthy + 0.002


@pytest.mark.parametrize("severity", [0.3, 0.5])
def test_a_partial_loss_is_estimated_and_flown_as_without_the_incremental_form(severity):
    """Once the supervisor re-weights for a partial loss, compensating the innovation again
    would count the loss twice (measured: with it on in that mode, a 0.3 loss estimated 0.14
    and a 0.5 loss lost the vehicle): the form is on in the nominal mode only."""
    from quadftc.studies.envelope import envelope_setting

    base = envelope_setting(PHYSICAL, PATH_NAMES["paper"])
    out = []
    for tau in (0.0, 0.01):
        s = base.with_(faults=(Fault(3, 15.0, severity=severity),), duration=17.0,
                       mssc=replace(base.mssc, incremental_tau=tau))
        out.append(simulate(s).metrics)
    off, on = out
    assert "partly lost" in on["mode_after_switch"] and not on["crashed"]
    assert on["estimated_loss"] == pytest.approx(severity, abs=0.01)
    assert on["estimated_loss"] == pytest.approx(off["estimated_loss"], abs=1e-3)
    assert on["rmse_post_fault_m"] == pytest.approx(off["rmse_post_fault_m"], abs=1e-3)


def _state_at_switch(tau, k, delay=0.1):
    s = envelope_scenarios(PHYSICAL, PATH_NAMES["paper"], [delay], [22.0], [k])[0]
    s = s.with_(mssc=replace(s.mssc, incremental_tau=tau), log_every=1, duration=22.0 + delay)
    L = simulate(s).log
    row = L[np.searchsorted(L[:, 0], 22.0 + delay - 0.001)]
    assert row[COL["mode"]] == MODE_NOMINAL
    tilt = np.degrees(np.arccos(min(1.0, row[COL["thrust_dir_z"]])))
    return tilt, float(np.hypot(row[COL["p_rad_s"]], row[COL["q_rad_s"]]))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_incremental_form_holds_the_tip_until_a_late_switch(k):
    """A rotor lost in the hover tips `physical` at 90 rad/s^2 about the line through the pair.
    The plain MSSC answers in proportion to the rate it has let build (8.0 rad/s and 25
    degrees at 100 ms, motor 1); the incremental form cuts the opposite rotor as the
    innovation shows the torque missing, and the yaw-last allocation lets it go to 0 (measured
    5.6 rad/s and 20 degrees). The floor is the opposite rotor's spin-down: cut at once, its
    torque decays as exp(-2 t / 50 ms), 90 x 0.025 = 2.3 rad/s."""
    tilt0, rate0 = _state_at_switch(0.0, k)
    tilt1, rate1 = _state_at_switch(incremental_tau(PHYSICAL), k)
    assert rate1 < 0.8 * rate0 and tilt1 < tilt0
    assert rate1 > 2.2  # not below the floor of the spin-down


def test_physical_survives_150_ms_before_the_switch_on_the_papers_path():
    """The issue's 100 ms for every motor, at every fault time of the envelope, on the path 1
    m above the ground (measured: 16 of 16 at 100, 120 and 150 ms, none at 175 ms; 90 ms was
    the edge without the incremental form)."""
    scns = envelope_scenarios(PHYSICAL, PATH_NAMES["paper"], [0.1, 0.15], DEFAULT_FAULT_TIMES_S)
    from quadftc.simulation import simulate_batch

    res = simulate_batch(scns)
    assert [r.metrics["crash_reason"] for r in res] == [None] * len(scns)
