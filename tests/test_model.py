"""Physics of the plant and the paper's Euler form (Sec. II)."""

from dataclasses import fields

import numpy as np
import pytest

from quadftc import PAPER, PHYSICAL, QuadParams
from quadftc import params as P
from quadftc.model import (
    NX,
    euler_f_plus_gu,
    euler_matrices,
    inputs_from_speeds,
    plant_deriv,
    quat_to_euler,
    rk4_step,
    rotation_matrix,
)
from quadftc.sensors import true_euler_state


def step(x, cmd, p, dt, eff=None):
    eff = np.ones(4) if eff is None else eff
    scratch = [np.zeros(NX) for _ in range(5)]
    rk4_step(x, cmd, eff, np.zeros(3), p, dt, *scratch)


def hover_x(speed):
    x = np.zeros(NX)
    x[6] = 1.0
    x[13:] = speed
    return x


def test_param_slots_follow_field_order():
    names = [f.name for f in fields(QuadParams)]
    slots = {n: getattr(P, "P_" + n.upper()) for n in names}
    assert list(slots.values()) == list(range(len(names)))
    assert len(PAPER.pack()) == P.N_PARAMS


def test_hover_equilibrium_at_sqrt_mg_over_4b():
    for prm in (PAPER, PHYSICAL):
        w = np.sqrt(prm.m * prm.g / (4 * prm.b))
        assert prm.hover_speed == pytest.approx(w)
        x = hover_x(w)
        dx = np.zeros(NX)
        plant_deriv(x, np.full(4, w), np.ones(4), np.zeros(3), prm.pack(), dx)
        assert np.max(np.abs(dx)) < 1e-12


def test_free_fall_is_a_parabola():
    p = PAPER.pack()
    x = hover_x(0.0)
    x[2] = 100.0
    x[3] = 1.0
    for _ in range(1000):
        step(x, np.zeros(4), p, 1e-3)
    assert x[2] == pytest.approx(100.0 - 0.5 * PAPER.g, abs=1e-9)
    assert x[5] == pytest.approx(-PAPER.g, abs=1e-9)
    assert x[0] == pytest.approx(1.0, abs=1e-12)


def test_rotation_matrix_orthonormal_and_matches_eq12():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = np.zeros((3, 3))
        rotation_matrix(q[0], q[1], q[2], q[3], R)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        phi, theta, psi = quat_to_euler(*q)
        Re, W = np.zeros((3, 3)), np.zeros((3, 3))
        euler_matrices(phi, theta, psi, Re, W)
        assert np.allclose(R, Re, atol=1e-12)


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_euler_rates_eq13_against_numerical_derivative():
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(20):
        eul = rng.uniform([-0.8, -0.8, -2.5], [0.8, 0.8, 2.5])
        w = rng.normal(size=3)
        R, W = np.zeros((3, 3)), np.zeros((3, 3))
        euler_matrices(*eul, R, W)
        # quaternion of these Euler angles (ZYX)
        cf, sf = np.cos(eul[0] / 2), np.sin(eul[0] / 2)
        ct, st = np.cos(eul[1] / 2), np.sin(eul[1] / 2)
        cp, sp = np.cos(eul[2] / 2), np.sin(eul[2] / 2)
        q = np.array([cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp,
                      cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp])

        def euler_after(dt, q=q, w=w):
            ang = np.linalg.norm(w) * dt
            axis = w / np.linalg.norm(w)
            dq = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])
            return np.array(quat_to_euler(*quat_mul(q, dq)))

        num = (euler_after(h) - euler_after(-h)) / (2 * h)
        assert np.allclose(num, W @ w, atol=1e-6)


def torque_free(dt, t_end=2.0):
    prm = QuadParams(Ix=2e-3, Iy=3e-3, Iz=4e-3, gyro=0.0)
    p = prm.pack()
    x = hover_x(0.0)
    x[10:13] = (3.0, -2.0, 5.0)
    for _ in range(int(round(t_end / dt))):
        step(x, np.zeros(4), p, dt)
    return x, prm


def test_torque_free_rotation_conserves_energy_and_momentum():
    x0 = hover_x(0.0)
    x0[10:13] = (3.0, -2.0, 5.0)
    x, prm = torque_free(1e-3)
    inertia = np.diag([prm.Ix, prm.Iy, prm.Iz])
    R0, R1 = np.eye(3), np.zeros((3, 3))
    rotation_matrix(*x[6:10], R1)
    w0, w1 = x0[10:13], x[10:13]
    e0, e1 = 0.5 * w0 @ inertia @ w0, 0.5 * w1 @ inertia @ w1
    h0, h1 = R0 @ inertia @ w0, R1 @ inertia @ w1
    assert abs(e1 - e0) / e0 < 1e-9
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-9
    assert not np.allclose(w0, w1)  # it did tumble


def test_rk4_error_shrinks_16x_when_step_halves():
    a, _ = torque_free(0.02)
    b, _ = torque_free(0.01)
    c, _ = torque_free(0.005)
    ratio = np.linalg.norm(a[6:13] - b[6:13]) / np.linalg.norm(b[6:13] - c[6:13])
    assert 13.0 < ratio < 19.0


def rk4_euler(xe, u, om, p, dt):
    def f(z):
        return np.array(euler_f_plus_gu(z, 0, *u, om, p))

    k1 = f(xe)
    k2 = f(xe + 0.5 * dt * k1)
    k3 = f(xe + 0.5 * dt * k2)
    k4 = f(xe + dt * k3)
    return xe + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_quaternion_plant_and_euler_form_eq16_agree():
    """Same rotor speeds (held constant, unbalanced): both forms give the same flight."""
    p = PAPER.pack()
    w = PAPER.hover_speed
    speeds = np.array([w * 1.002, w * 0.999, w * 0.9995, w * 1.0015])
    x = hover_x(0.0)
    x[13:] = speeds
    x[3:6] = (0.3, -0.2, 0.1)
    R = np.zeros((3, 3))
    xe = np.zeros(12)
    true_euler_state(x, R, xe)
    u1, u2, u3, u4, om = inputs_from_speeds(speeds, p)
    dt = 1e-3
    ye = np.zeros(12)
    for _ in range(1500):
        step(x, speeds, p, dt)
        xe = rk4_euler(xe, (u1, u2, u3, u4), om, p, dt)
    true_euler_state(x, R, ye)
    assert abs(ye[6]) > 0.05 or abs(ye[8]) > 0.05  # the flight really tilted
    assert np.allclose(ye, xe, atol=1e-7)


def test_complete_loss_removes_thrust_drag_and_momentum():
    p = PAPER.pack()
    w = PAPER.hover_speed
    x = hover_x(w)
    x[10:13] = (0.5, 0.3, 0.0)
    eff = np.array([0.0, 1.0, 1.0, 1.0])
    dx = np.zeros(NX)
    plant_deriv(x, np.full(4, w), eff, np.zeros(3), p, dx)
    b, d, l, Jtp = PAPER.b, PAPER.d, PAPER.l, PAPER.Jtp
    assert dx[5] == pytest.approx(3 * b * w * w / PAPER.m - PAPER.g)
    assert dx[11] == pytest.approx((l * b * w * w + Jtp * 0.5 * (-w)) / PAPER.Iy
                                   + (PAPER.Iz - PAPER.Ix) / PAPER.Iy * 0.0)
    assert dx[12] == pytest.approx(d * w * w / PAPER.Iz)


def test_invalid_parameters_are_refused():
    with pytest.raises(ValueError, match="Iz"):
        QuadParams(Iz=5.0e-3)
    with pytest.raises(ValueError, match="m must be > 0"):
        QuadParams(m=0.0)
