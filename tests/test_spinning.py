"""The spinning two-rotor controller: equilibrium, linear stability, survival, symmetry."""

import numpy as np
import pytest

from quadftc import PHYSICAL, Fault, SpinConfig, simulate, spinning_equilibrium
from quadftc.model import NX, plant_deriv
from quadftc.scenarios import PHYSICAL_STUDY
from quadftc.spinning import gain_table, reduced_model, remaining_pair, uncontrollable_spin

SHORT = PHYSICAL_STUDY.with_(path="hover", duration=25.0, log_every=0, fault=Fault(1, 12.0))


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_spinning_equilibrium_has_zero_reduced_derivative(lost):
    eq = spinning_equilibrium(PHYSICAL, lost)
    assert eq.pair == remaining_pair(lost) and lost not in eq.pair
    x = np.zeros(NX)
    x[6] = 1.0  # level: body z = earth z, the thrust direction
    x[12] = eq.spin
    for k in eq.pair:
        x[12 + k] = eq.rotor_speed
    eff = np.ones(4)
    eff[lost - 1] = 0.0
    dx = np.zeros(NX)
    plant_deriv(x, x[13:].copy(), eff, np.zeros(3), PHYSICAL.pack(), dx)
    assert np.abs(dx[3:6]).max() < 1e-12  # no acceleration
    assert np.abs(dx[10:13]).max() < 1e-9  # p', q', r' = 0: steady spin
    assert dx[7] == 0 and dx[8] == 0  # quaternion turns about z only: n_b fixed
    assert 20.0 < abs(eq.spin) < 30.0  # the literature's range for this class
    assert eq.thrust_margin > 1.2


def test_spin_direction_follows_the_remaining_pair():
    s1, s3 = (spinning_equilibrium(PHYSICAL, k).spin for k in (1, 3))
    s2, s4 = (spinning_equilibrium(PHYSICAL, k).spin for k in (2, 4))
    assert s1 == s3 > 0 and s2 == s4 < 0 and s1 == -s2


def test_steady_spin_formula_with_linear_drag():
    prm = PHYSICAL.with_(kr_lin=4e-3, kr_quad=0.0)
    eq = spinning_equilibrium(prm, 1)
    assert eq.spin == pytest.approx(prm.d / prm.b * prm.m * prm.g / 4e-3)


@pytest.mark.parametrize("lost", [1, 2])
def test_closed_loop_linearisation_is_stable_at_the_spin(lost):
    cfg = SpinConfig()
    rs, K = gain_table(PHYSICAL, lost, cfg)
    eq = spinning_equilibrium(PHYSICAL, lost)
    for r in (eq.spin, 0.6 * eq.spin, 1.2 * eq.spin):
        A, B = reduced_model(PHYSICAL, lost, r)
        i = int(np.argmin(np.abs(rs - r)))
        eig = np.linalg.eigvals(A - B @ K[i][None, :])
        assert eig.real.max() < -0.1


def test_uncontrollable_spin_rate_is_where_gyroscopic_terms_cancel():
    r_star = uncontrollable_spin(PHYSICAL, 1)
    A, B = reduced_model(PHYSICAL, 1, r_star)
    assert abs(A[1, 0]) < 1e-9  # q no longer couples to p
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(5)])
    assert np.linalg.matrix_rank(ctrb, tol=1e-9) < 5


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_survives_the_loss_of_each_motor(lost):
    m = simulate(SHORT.with_(fault=Fault(lost, 12.0))).metrics
    assert m["isolated_motor"] == lost and not m["false_alarm"]
    assert not m["crashed"]
    assert m["mode_after_switch"] == f"motor {lost} lost"
    assert m["max_error_post_fault_m"] < 1.0
    assert m["steady_error_m"] < 0.02


def test_symmetry_between_motors_of_the_same_pair():
    a = simulate(PHYSICAL_STUDY.with_(fault=Fault(1, 22.0), log_every=0)).metrics
    b = simulate(PHYSICAL_STUDY.with_(fault=Fault(3, 22.0), log_every=0)).metrics
    c = simulate(PHYSICAL_STUDY.with_(fault=Fault(2, 22.0), log_every=0)).metrics
    assert a["steady_spin_rate_rad_s"] == pytest.approx(b["steady_spin_rate_rad_s"], rel=0.02)
    assert a["steady_spin_rate_rad_s"] == pytest.approx(c["steady_spin_rate_rad_s"], rel=0.02)
    assert a["rmse_post_fault_m"] == pytest.approx(b["rmse_post_fault_m"], rel=0.3)
    assert a["rmse_post_fault_m"] == pytest.approx(c["rmse_post_fault_m"], rel=0.3)


@pytest.mark.parametrize("lost", [1, 4])
def test_partial_loss_reweights_instead_of_switching_rotors_off(lost):
    m = simulate(SHORT.with_(fault=Fault(lost, 12.0, 0.5))).metrics
    assert m["detected"] and m["isolated_motor"] == lost
    assert 0.3 < m["estimated_loss"] < 0.7
    assert m["mode_after_switch"].startswith(f"motor {lost} partly lost")
    assert not m["crashed"] and m["max_error_post_fault_m"] < 0.3


def test_gyro_range_clips_sensed_rates():
    from quadftc.model import E_R
    from quadftc.sensors import SensorConfig, measure

    x = np.zeros(NX)
    x[6] = 1.0
    x[12] = 50.0
    y = np.zeros(12)
    measure(x, SensorConfig(gyro_range_deg_s=2000.0).pack(), np.zeros((3, 3)), y,
            np.random.default_rng(0), np.zeros(3))
    assert y[E_R] == pytest.approx(np.deg2rad(2000.0))
