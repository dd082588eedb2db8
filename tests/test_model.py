"""Physics of the plant and the paper's Euler form (Sec. II), for any geometry."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quadftc import PRESET_NAMES, Rotor, Vehicle, preset
from quadftc.plant.model import (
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
    NX,
    X_QUAT,
    X_RATE,
    X_ROTOR,
    euler_f_plus_gu,
    euler_matrices,
    euler_trig,
    inputs_of,
    plant_deriv,
    quat_to_euler,
    rate_model,
    rk4_step,
    rotation_matrix,
)
from quadftc.plant.sensors import SensorConfig, measure, sensor_init, true_euler_state
from quadftc.plant.vehicle import V_MIX

PAPER = preset("paper")


def asymmetric(**changes) -> Vehicle:
    """Rotors off a square, per-rotor coefficients, products of inertia, anisotropic drag."""
    rotors = (Rotor((0.21, -0.14), "ccw", thrust_coefficient=6.3e-6),
              Rotor((-0.12, 0.16), "ccw"),
              Rotor((0.19, 0.15), "cw", drag_torque_coefficient=1.2e-7),
              Rotor((-0.13, -0.17), "cw"))
    base = dict(name="asym", rotors=rotors, mass_kg=1.3, inertia_kg_m2=(0.012, 0.015, 0.024),
                products_of_inertia_kg_m2=(4e-4, -2e-4, 3e-4), thrust_coefficient=6e-6,
                drag_torque_coefficient=1e-7, rotor_inertia_kg_m2=4e-5,
                motor_time_constant_s=0.03, motor_time_constant_down_s=0.05,
                speed_max_rad_s=1500.0, translational_drag_n_s_m=(0.2, 0.3, 0.5),
                rotational_drag_n_m_s=(1e-3, 2e-3, 3e-3),
                rotational_drag_quadratic_n_m_s2=(1e-4, 2e-4, 4e-4), rotor_reaction_torque=True)
    base.update(changes)
    return Vehicle(**base)


def newton_euler(x, cmd, eff, wind, v: Vehicle):
    """An independent rigid-body model (scipy rotations, numpy cross products): state in the
    plant's layout, derivative out."""
    vel, q, w, om = x[3:6], x[6:10], x[10:13], x[13:17]
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # scalar-last in scipy
    b, d, s = v.thrust_coefficients, v.drag_coefficients, v.senses
    P = np.column_stack([v.positions, np.zeros(4)])
    sq = om * np.abs(om)
    thrust = eff * b * sq
    km = np.where(cmd - om < 0, v.km_down, v.km_up)
    om_dot = km * (cmd - om)
    # forces
    D = np.diag(v.translational_drag_n_s_m)
    F = R @ np.array([0, 0, thrust.sum()]) - R @ D @ R.T @ (vel - wind)
    acc = F / v.mass_kg - np.array([0, 0, v.gravity_m_s2])
    # torques: thrust moments, rotor drag reaction, body drag
    tau = sum(np.cross(P[i], [0, 0, thrust[i]]) for i in range(4))
    tau = tau + np.array([0, 0, -np.sum(s * eff * d * sq)])
    cl, cq = np.array(v.rotational_drag_n_m_s), np.array(v.rotational_drag_quadratic_n_m_s2)
    tau = tau - cl * w - cq * w * np.abs(w)
    J = v.inertia_matrix
    h_rot = np.array([0, 0, v.rotor_inertia_kg_m2 * np.sum(s * eff * om)]) * v.gyroscopic
    react = np.array([0, 0, v.rotor_inertia_kg_m2 * np.sum(s * eff * om_dot)])
    react = react * v.rotor_reaction_torque
    w_dot = np.linalg.solve(J, tau - np.cross(w, J @ w + h_rot) - react)
    qw = np.array([0.0, *w])
    a0, a1, a2, a3 = q
    b0, b1, b2, b3 = qw
    q_dot = 0.5 * np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])
    return np.concatenate([vel, acc, q_dot, w_dot, om_dot])


def random_state(rng, v):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x = np.concatenate([rng.normal(size=3), rng.normal(size=3) * 2, q, rng.normal(size=3) * 3,
                        v.hover_speeds * rng.uniform(0.6, 1.4, size=4)])
    return x


@pytest.mark.parametrize("vehicle", [preset("x500"), preset("crazyflie"), asymmetric()],
                         ids=["x500", "crazyflie", "asymmetric"])
def test_plant_equals_an_independent_newton_euler_model(vehicle):
    rng = np.random.default_rng(7)
    vp = vehicle.pack()
    for _ in range(50):
        x = random_state(rng, vehicle)
        cmd = vehicle.hover_speeds * rng.uniform(0.5, 1.5, size=4)
        eff = rng.uniform(0.0, 1.0, size=4)
        wind = rng.normal(size=3) * 3
        dx = np.array(plant_deriv(x, cmd, eff, wind, vp))
        ref = newton_euler(x, cmd, eff, wind, vehicle)
        np.testing.assert_allclose(dx, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_reaction_torque_conserves_body_plus_rotor_momentum():
    """No external torque (the mixer zeroed: no thrust or rotor drag torque; no body drag), rotors
    speeding up and down: body plus rotor angular momentum is constant in the earth frame."""
    v = asymmetric(translational_drag_n_s_m=(0, 0, 0), rotational_drag_n_m_s=(0, 0, 0),
                   rotational_drag_quadratic_n_m_s2=(0, 0, 0), speed_max_rad_s=2e4)
    vp = v.pack()
    vp[V_MIX:V_MIX + 16] = 0.0  # the rotors make no thrust and no drag torque
    x = np.zeros(NX)
    x[X_QUAT] = 1.0
    x[X_RATE:X_RATE + 3] = (0.4, -0.3, 0.8)
    x[X_ROTOR:] = (300.0, 500.0, 200.0, 800.0)
    cmd = np.array([900.0, 100.0, 700.0, 50.0])
    J = v.inertia_matrix

    def momentum(x):
        R = np.zeros((3, 3))
        rotation_matrix(*x[X_QUAT:X_QUAT + 4], R)
        h = J @ x[X_RATE:X_RATE + 3] + np.array([0, 0, v.rotor_inertia_kg_m2
                                                 * np.sum(v.senses * x[X_ROTOR:])])
        return R @ h

    h0 = momentum(x)
    for _ in range(2000):
        rk4_step(x, cmd, np.ones(4), np.zeros(3), vp, 1e-4)
    assert abs(x[X_ROTOR] - 300.0) > 100  # the rotors really changed speed
    np.testing.assert_allclose(momentum(x), h0, rtol=1e-8, atol=1e-10)
    # Without the reaction torque the same manoeuvre does not conserve it.
    vp_off = v.with_(rotor_reaction_torque=False).pack()
    vp_off[V_MIX:V_MIX + 16] = 0.0
    x2 = np.zeros(NX)
    x2[X_QUAT] = 1.0
    x2[X_RATE:X_RATE + 3] = (0.4, -0.3, 0.8)
    x2[X_ROTOR:] = (300.0, 500.0, 200.0, 800.0)
    for _ in range(2000):
        rk4_step(x2, cmd, np.ones(4), np.zeros(3), vp_off, 1e-4)
    assert np.linalg.norm(momentum(x2) - h0) > 1e-3 * np.linalg.norm(h0)


def test_rate_model_on_plus_is_the_papers_eq8():
    """p' = ((Iy - Iz) q r - Jtp q Om + u2) / Ix, q' = ((Iz - Ix) p r + Jtp p Om + u3) / Iy,
    r' = ((Ix - Iy) p q + u4) / Iz."""
    vp = PAPER.pack()
    Ix, Iy, Iz = PAPER.inertia_kg_m2
    J = PAPER.rotor_inertia_kg_m2
    rng = np.random.default_rng(3)
    for _ in range(20):
        p, q, r, u2, u3, u4, om = rng.normal(size=7) * [3, 3, 3, 0.1, 0.1, 0.01, 300]
        got = rate_model(p, q, r, u2, u3, u4, om, vp)
        want = (((Iy - Iz) * q * r - J * q * om + u2) / Ix,
                ((Iz - Ix) * p * r + J * p * om + u3) / Iy,
                ((Ix - Iy) * p * q + u4) / Iz)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_inputs_of_is_eq14_and_eq9_on_plus():
    vp = PAPER.pack()
    b, d, l = 1.83e-5, 5.2e-7, 0.17
    o = np.array([260.0, 255.0, 262.0, 250.0])
    u1, u2, u3, u4, om = inputs_of(*o, vp)
    s = o**2
    want = (b * s.sum(), b * l * (s[3] - s[1]), b * l * (s[2] - s[0]),
            d * (-s[0] + s[1] - s[2] + s[3]))
    assert (u1, u2, u3, u4) == pytest.approx(want, rel=1e-13)
    assert om == o[0] - o[1] + o[2] - o[3]


def hover_x(v: Vehicle):
    x = np.zeros(NX)
    x[X_QUAT] = 1.0
    x[X_ROTOR:] = v.hover_speeds
    return x


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_hover_equilibrium(name):
    v = preset(name)
    x = hover_x(v)
    dx = np.array(plant_deriv(x, v.hover_speeds.copy(), np.ones(4), np.zeros(3), v.pack()))
    assert np.max(np.abs(dx)) < 1e-12 * v.gravity_m_s2


def step(x, cmd, vp, dt, eff=None):
    eff = np.ones(4) if eff is None else eff
    rk4_step(x, cmd, eff, np.zeros(3), vp, dt)


def test_free_fall_is_a_parabola():
    vp = PAPER.pack()
    x = hover_x(PAPER)
    x[X_ROTOR:] = 0.0
    x[2] = 100.0
    x[3] = 1.0
    for _ in range(1000):
        step(x, np.zeros(4), vp, 1e-3)
    assert x[2] == pytest.approx(100.0 - 0.5 * PAPER.gravity_m_s2, abs=1e-9)
    assert x[5] == pytest.approx(-PAPER.gravity_m_s2, abs=1e-9)
    assert x[0] == pytest.approx(1.0, abs=1e-12)


def test_drag_decays_velocity_at_its_rate():
    """Isotropic drag k: v(t) = v0 exp(-k t / m) with thrust balancing gravity."""
    v = preset("physical")
    x = hover_x(v)
    x[3] = 2.0
    for _ in range(1000):
        step(x, v.hover_speeds.copy(), v.pack(), 1e-3)
    k = v.translational_drag_n_s_m[0]
    assert x[3] == pytest.approx(2.0 * np.exp(-k * 1.0 / v.mass_kg), rel=1e-9)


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
        q = Rotation.from_euler("ZYX", eul[::-1]).as_quat()
        q = np.array([q[3], q[0], q[1], q[2]])

        def euler_after(dt, q=q, w=w):
            ang = np.linalg.norm(w) * dt
            axis = w / np.linalg.norm(w)
            dq = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])
            return np.array(quat_to_euler(*quat_mul(q, dq)))

        num = (euler_after(h) - euler_after(-h)) / (2 * h)
        assert np.allclose(num, W @ w, atol=1e-6)


def torque_free(dt, t_end=2.0):
    v = preset("paper").with_(inertia_kg_m2=(2e-3, 3e-3, 4e-3), gyroscopic=False)
    vp = v.pack()
    x = hover_x(v)
    x[X_ROTOR:] = 0.0
    x[X_RATE:X_RATE + 3] = (3.0, -2.0, 5.0)
    for _ in range(int(round(t_end / dt))):
        step(x, np.zeros(4), vp, dt)
    return x, v


def test_torque_free_rotation_conserves_energy_and_momentum():
    w0 = np.array([3.0, -2.0, 5.0])
    x, v = torque_free(1e-3)
    inertia = v.inertia_matrix
    R1 = np.zeros((3, 3))
    rotation_matrix(*x[X_QUAT:X_QUAT + 4], R1)
    w1 = x[X_RATE:X_RATE + 3]
    e0, e1 = 0.5 * w0 @ inertia @ w0, 0.5 * w1 @ inertia @ w1
    h0, h1 = inertia @ w0, R1 @ inertia @ w1
    assert abs(e1 - e0) / e0 < 1e-9
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-9
    assert not np.allclose(w0, w1)  # it did tumble


def test_rk4_error_shrinks_16x_when_step_halves():
    a, _ = torque_free(0.02)
    b, _ = torque_free(0.01)
    c, _ = torque_free(0.005)
    ratio = np.linalg.norm(a[6:13] - b[6:13]) / np.linalg.norm(b[6:13] - c[6:13])
    assert 14.0 < ratio < 18.0  # 2^4 = 16 (measured 15.9)


def rk4_euler(xe, u, om, vp, dt):
    def f(z):
        att = np.zeros(N_ATT)
        euler_trig(z[E_PHI], z[E_THETA], z[E_PSI], att)
        return np.array(euler_f_plus_gu(z, 0, att, *u, om, vp))

    k1 = f(xe)
    k2 = f(xe + 0.5 * dt * k1)
    k3 = f(xe + 0.5 * dt * k2)
    k4 = f(xe + dt * k3)
    return xe + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_quaternion_plant_and_euler_form_eq16_agree():
    """Same rotor speeds (held constant, unbalanced): both forms give the same flight."""
    vp = PAPER.pack()
    w = PAPER.hover_speed
    speeds = np.array([w * 1.002, w * 0.999, w * 0.9995, w * 1.0015])
    x = hover_x(PAPER)
    x[X_ROTOR:] = speeds
    x[3:6] = (0.3, -0.2, 0.1)
    R = np.zeros((3, 3))
    xe = np.zeros(12)
    true_euler_state(x, R, xe)
    u1, u2, u3, u4, om = inputs_of(*speeds, vp)
    dt = 1e-3
    ye = np.zeros(12)
    for _ in range(1500):
        step(x, speeds, vp, dt)
        xe = rk4_euler(xe, (u1, u2, u3, u4), om, vp, dt)
    true_euler_state(x, R, ye)
    assert abs(ye[6]) > 0.05 or abs(ye[8]) > 0.05  # the flight really tilted
    assert np.allclose(ye, xe, atol=1e-7)


def test_complete_loss_removes_thrust_drag_and_momentum():
    vp = PAPER.pack()
    w = PAPER.hover_speed
    x = hover_x(PAPER)
    x[X_RATE:X_RATE + 3] = (0.5, 0.3, 0.0)
    eff = np.array([0.0, 1.0, 1.0, 1.0])
    dx = np.array(plant_deriv(x, np.full(4, w), eff, np.zeros(3), vp))
    b, d, l, Jtp = 1.83e-5, 5.2e-7, 0.17, 6.5e-5
    Ix, Iy, Iz = PAPER.inertia_kg_m2
    assert dx[5] == pytest.approx(3 * b * w * w / PAPER.mass_kg - PAPER.gravity_m_s2)
    # Rotor 1 gone: pitch torque b l O3^2 unbalanced, net rotor speed -O2 + O3 - O4 = -w.
    assert dx[11] == pytest.approx((l * b * w * w + Jtp * 0.5 * (-w)) / Iy
                                   + (Iz - Ix) / Iy * 0.5 * 0.0)
    assert dx[12] == pytest.approx(d * w * w / Iz)


def test_subnormal_rotor_speeds_are_flushed_to_rest():
    v = preset("x450")
    x = hover_x(v)
    for _ in range(20000):  # 20 s at 50 1/s: exp(-1000) would be subnormal
        step(x, np.zeros(4), v.pack(), 1e-3)
    assert np.all(x[X_ROTOR:] == 0.0)


def test_sensors_add_each_channels_noise_the_bias_and_clip_the_gyro():
    """measure: position, velocity, angle and rate noise, each with its own std about the
    true Euler state; one constant gyro bias per axis (sensor_init); rates clipped at the
    gyro range. 20,000 draws: the std of a std estimate is 0.5 %, so 3 % is six of it."""
    sc = SensorConfig(angle_noise_rad=0.01, rate_noise_rad_s=0.02, gyro_range_deg_s=100.0,
                      position_noise_m=0.3, velocity_noise_m_s=0.05, gyro_bias_rad_s=0.1)
    pk = sc.pack()
    x = np.zeros(NX)
    x[0:3] = (1.0, -2.0, 3.0)
    x[3:6] = (0.5, 0.2, -0.1)
    x[X_QUAT:X_QUAT + 4] = Rotation.from_euler("ZYX", [0.4, 0.1, -0.2]).as_quat(
        scalar_first=True)
    x[X_RATE:X_RATE + 3] = (0.3, 5.0, -0.2)  # q beyond the 100 deg/s range (1.745 rad/s)
    rng = np.random.default_rng(7)
    bias = np.zeros(3)
    sensor_init(pk, rng, bias)
    assert np.all(bias != 0.0) and np.all(np.abs(bias) < 0.5)
    truth, R = np.zeros(12), np.zeros((3, 3))
    true_euler_state(x, R, truth)
    n = 20_000
    out = np.zeros((n, 12))
    for i in range(n):
        measure(x, pk, R, out[i], rng, bias)
    err = out - truth
    lim = np.deg2rad(100.0)
    for slots, std in (((E_X, E_Y, E_Z), 0.3), ((E_U, E_V, E_W), 0.05),
                       ((E_PHI, E_THETA, E_PSI), 0.01), ((E_P, E_R), 0.02)):
        for i in slots:
            shift = bias[(E_P, E_Q, E_R).index(i)] if i in (E_P, E_R) else 0.0
            assert np.mean(err[:, i]) == pytest.approx(shift, abs=5 * std / np.sqrt(n)), i
            assert np.std(err[:, i]) == pytest.approx(std, rel=0.03), i
    assert np.all(out[:, E_Q] == lim)  # clipped
    assert abs(np.corrcoef(err[:, E_X], err[:, E_Y])[0, 1]) < 0.03  # independent draws
