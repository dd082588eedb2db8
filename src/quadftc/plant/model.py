"""Quadrotor model of Sec. II for any rotor geometry: the true plant and the paper's Euler form.

True plant state (17): position (3, earth, z up) [m], velocity (3, earth) [m/s], unit
quaternion body->earth (w, x, y, z), body rates p, q, r [rad/s], rotor speeds O_1..4
[rad/s] (slots X_*). Attitude is a quaternion, so the plant has no Euler singularity; the
Euler form Eq. (16) is what observer and controller use. Euler state (12) in the order of
Eq. (16): (x, u, y, v, z, w, phi, p, theta, q, psi, r), (u, v, w) body velocities [m/s]
(slots E_*).

One function per equation, each used by every component that needs it: `mix` (Eq. 14),
`net_rotor_speed` (Eq. 9), `rate_model` (the rate rows of Eq. 8), `motor_rate` (Eq. 15),
`euler_trig` / `matrices_of` (Eq. 12-13), `rotation_matrix` / `to_body` / `to_earth` (rotations).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit_inline
from .vehicle import (
    N_ROTORS,
    V_DRAG_RL,
    V_DRAG_RQ,
    V_DRAG_T,
    V_G,
    V_GYRO,
    V_I,
    V_IINV,
    V_JR,
    V_KM_DOWN,
    V_KM_UP,
    V_M,
    V_MIX,
    V_REACT,
    V_SENSE,
)

NX = 17
X_POS, X_VEL, X_QUAT, X_RATE, X_ROTOR = 0, 3, 6, 10, 13
NE = 12
E_X, E_U, E_Y, E_V, E_Z, E_W, E_PHI, E_P, E_THETA, E_Q, E_PSI, E_R = range(NE)

LIFTOFF_Z = 0.05  # [m] above the take-off point the vehicle is airborne
# A rotor spinning down to a zero command decays as exp(-K_m t); below this speed [rad/s]
# it is at rest (flushed to 0: decaying further it would reach subnormal numbers, where
# arithmetic is some 100 times slower; its thrust b O^2 is below 1e-28 N by then).
REST_SPEED = 1e-12
# |cos(theta)| is kept at least this in the Euler form: at theta = +-90 deg (a vehicle on its
# side, after a flip) W and Eq. (16) divide by it; the guard keeps them finite there.
MIN_COS_THETA = 1e-6


# ---------------------------------------------------------------------- rotations
@jit_inline
def rotation_matrix(w, x, y, z, R):
    """Body->earth rotation of the unit quaternion (w, x, y, z), written into R."""
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@jit_inline
def body_z(w, x, y, z):
    """Third column of R (the body z axis, the thrust direction, in earth axes)."""
    return 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)


@jit_inline
def to_body(R, a, b, c):
    """R^T (a, b, c): an earth-frame vector in body axes."""
    return (R[0, 0] * a + R[1, 0] * b + R[2, 0] * c,
            R[0, 1] * a + R[1, 1] * b + R[2, 1] * c,
            R[0, 2] * a + R[1, 2] * b + R[2, 2] * c)


@jit_inline
def to_earth(R, a, b, c):
    """R (a, b, c): a body-frame vector in earth axes."""
    return (R[0, 0] * a + R[0, 1] * b + R[0, 2] * c,
            R[1, 0] * a + R[1, 1] * b + R[1, 2] * c,
            R[2, 0] * a + R[2, 1] * b + R[2, 2] * c)


@jit_inline
def guarded_cos(c):
    """The cosine c of theta, kept at least MIN_COS_THETA in magnitude (sign kept). It takes
    c, not theta: np.sin and np.cos of one angle side by side compile to one sincos call, a
    branch between them to two calls (measured: a tenth of the 50 s flight's libm time)."""
    if abs(c) < MIN_COS_THETA:
        return MIN_COS_THETA if c >= 0.0 else -MIN_COS_THETA
    return c


# The sensed attitude's sines and cosines, computed once a tick by the loop for every
# component that needs them (controllers, observer): (sin phi, cos phi, sin theta, cos theta
# guarded, sin psi, cos psi).
A_SF, A_CF, A_ST, A_CT, A_SP, A_CP = range(6)
N_ATT = 6


@jit_inline
def euler_trig(phi, theta, psi, att):
    """att (N_ATT) = the sines and cosines of the Euler angles [rad] (cos theta through
    guarded_cos)."""
    att[A_SF], att[A_CF] = np.sin(phi), np.cos(phi)
    att[A_ST], att[A_CT] = np.sin(theta), guarded_cos(np.cos(theta))
    att[A_SP], att[A_CP] = np.sin(psi), np.cos(psi)


@jit_inline
def attitude_trig(y):
    """A new N_ATT array: euler_trig of the Euler state y's angles (for a controller called
    outside the loop, which passes its own)."""
    att = np.empty(N_ATT)
    euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], att)
    return att


@jit_inline
def matrices_of(att, R, W):
    """Eq. (12) R(phi, theta, psi) (ZYX, body->earth) and Eq. (13) W(phi, theta), with
    (phi_dot, theta_dot, psi_dot) = W (p, q, r), from the angles' trig att (euler_trig).
    Returns (sf, cf, st, ct)."""
    sf, cf, st, ct, sp, cp = att[A_SF], att[A_CF], att[A_ST], att[A_CT], att[A_SP], att[A_CP]
    R[0, 0] = ct * cp  # Eq. (12)
    R[0, 1] = sf * st * cp - cf * sp
    R[0, 2] = cf * st * cp + sf * sp
    R[1, 0] = ct * sp
    R[1, 1] = sf * st * sp + cf * cp
    R[1, 2] = cf * st * sp - sf * cp
    R[2, 0] = -st
    R[2, 1] = sf * ct
    R[2, 2] = cf * ct
    tt = st / ct
    W[0, 0] = 1.0  # Eq. (13)
    W[0, 1] = sf * tt
    W[0, 2] = cf * tt
    W[1, 0] = 0.0
    W[1, 1] = cf
    W[1, 2] = -sf
    W[2, 0] = 0.0
    W[2, 1] = sf / ct
    W[2, 2] = cf / ct
    return sf, cf, st, ct


@jit_inline
def euler_matrices(phi, theta, psi, R, W):
    """matrices_of the angles phi, theta, psi [rad]. Returns (sf, cf, st, ct). It allocates
    its trig array: the loop computes euler_trig once a tick and calls matrices_of."""
    att = np.empty(N_ATT)
    euler_trig(phi, theta, psi, att)
    return matrices_of(att, R, W)


@jit_inline
def quat_to_euler(w, x, y, z):
    """ZYX Euler angles (phi, theta, psi) [rad] of the unit quaternion (w, x, y, z)."""
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    theta = np.arcsin(s)
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


# ---------------------------------------------------------------------- rotors
@jit_inline
def mix(vp, s0, s1, s2, s3):
    """Eq. (14): (u1, u2, u3, u4) = M (S_1..S_4), S_i = O_i |O_i| [(rad/s)^2];
    u1 thrust [N], (u2, u3, u4) body torques [N m], M from the vehicle's geometry."""
    k = V_MIX
    u1 = vp[k] * s0 + vp[k + 1] * s1 + vp[k + 2] * s2 + vp[k + 3] * s3
    u2 = vp[k + 4] * s0 + vp[k + 5] * s1 + vp[k + 6] * s2 + vp[k + 7] * s3
    u3 = vp[k + 8] * s0 + vp[k + 9] * s1 + vp[k + 10] * s2 + vp[k + 11] * s3
    u4 = vp[k + 12] * s0 + vp[k + 13] * s1 + vp[k + 14] * s2 + vp[k + 15] * s3
    return u1, u2, u3, u4


@jit_inline
def net_rotor_speed(vp, o0, o1, o2, o3):
    """Eq. (9): Omega = sum of s_i O_i (s_i = +1 ccw, -1 cw) [rad/s]; the paper's
    O1 - O2 + O3 - O4 on '+'."""
    k = V_SENSE
    return vp[k] * o0 + vp[k + 1] * o1 + vp[k + 2] * o2 + vp[k + 3] * o3


@jit_inline
def inputs_of(o0, o1, o2, o3, vp):
    """Eq. (14) and Eq. (9) for healthy rotors at speeds o0..o3 [rad/s]:
    (u1, u2, u3, u4, Omega)."""
    u1, u2, u3, u4 = mix(vp, o0 * abs(o0), o1 * abs(o1), o2 * abs(o2), o3 * abs(o3))
    return u1, u2, u3, u4, net_rotor_speed(vp, o0, o1, o2, o3)


@jit_inline
def motor_rate(omega_i, omega_cmd_i, vp):
    """Eq. (15): dO_i/dt = K_m (O_i* - O_i); K_m of spin-down when slowing down."""
    e = omega_cmd_i - omega_i
    if e < 0.0:
        return vp[V_KM_DOWN] * e
    return vp[V_KM_UP] * e


@jit_inline
def reaction_torque(vp, a0, a1, a2, a3):
    """Yaw torque [N m] on the body from the rotors' accelerations a_i [rad/s^2]:
    -J_r sum s_i a_i (speeding a ccw rotor up turns the body cw); 0 when the vehicle's
    rotor_reaction_torque is off (the paper's Eq. 8 omits it)."""
    return -vp[V_REACT] * vp[V_JR] * net_rotor_speed(vp, a0, a1, a2, a3)


@jit_inline
def rate_model(pr, qr, rr, tx, ty, tz, om, vp):
    """Rate rows of Eq. (8) for a full inertia I: w' = I^-1 (tau - w x (I w + h e_z) - D(w)),
    h = J_tp Omega (the rotors' momentum, Eq. 9), D the body's rotational drag.
    With a diagonal I this is the paper's p' = ((Iy - Iz) q r - J_tp q Omega + u2) / Ix, ...
    Returns (p', q', r') [rad/s^2]."""
    h = vp[V_JR] * vp[V_GYRO] * om
    i = V_I
    lx = vp[i] * pr + vp[i + 1] * qr + vp[i + 2] * rr  # I w
    ly = vp[i + 3] * pr + vp[i + 4] * qr + vp[i + 5] * rr
    lz = vp[i + 6] * pr + vp[i + 7] * qr + vp[i + 8] * rr + h
    dl, dq = V_DRAG_RL, V_DRAG_RQ
    mx = tx - (qr * lz - rr * ly) - vp[dl] * pr - vp[dq] * pr * abs(pr)
    my = ty - (rr * lx - pr * lz) - vp[dl + 1] * qr - vp[dq + 1] * qr * abs(qr)
    mz = tz - (pr * ly - qr * lx) - vp[dl + 2] * rr - vp[dq + 2] * rr * abs(rr)
    j = V_IINV
    return (vp[j] * mx + vp[j + 1] * my + vp[j + 2] * mz,
            vp[j + 3] * mx + vp[j + 4] * my + vp[j + 5] * mz,
            vp[j + 6] * mx + vp[j + 7] * my + vp[j + 8] * mz)


@jit_inline
def body_velocity_model(uu, vv, ww, pr, qr, rr, sf, cf, st, ct, u1, drag, vp):
    """Translational rows of Eq. (8) in body axes: (u', v', w') [m/s^2] with thrust u1 [N]
    along body z; drag = 1 adds the vehicle's translational drag on the body velocity
    (still air), 0 is the paper's Eq. (8)."""
    g, m = vp[V_G], vp[V_M]
    k = V_DRAG_T
    return ((vv * rr - ww * qr) + g * st - drag * vp[k] * uu / m,
            (ww * pr - uu * rr) - g * ct * sf - drag * vp[k + 1] * vv / m,
            (uu * qr - vv * pr) - g * ct * cf + u1 / m - drag * vp[k + 2] * ww / m)


# ---------------------------------------------------------------------- the true plant
@jit_inline
def ground_support(x, airborne):
    """The vehicle starts at rest on the ground (z = 0): until it has climbed
    LIFTOFF_Z the ground holds it (z >= 0, no downward speed). Returns airborne."""
    if airborne:
        return True
    if x[X_POS + 2] > LIFTOFF_Z:
        return True
    if x[X_POS + 2] < 0.0:
        x[X_POS + 2] = 0.0
        x[X_VEL + 2] = max(x[X_VEL + 2], 0.0)
    return False


@jit_inline
def plant_deriv(x, omega_cmd, eff, wind, vp):
    """Time derivative of the true plant state x, as an NX-tuple in the slots of x.

    omega_cmd: speed commands reaching the motors [rad/s]; eff: rotor effectiveness in
    [0, 1] (0 = rotor lost: no thrust, no drag torque, no rotor momentum); wind: air
    velocity (earth frame) [m/s]. x may be an array or an NX-tuple; returning values, not
    writing an array, lets the compiler keep the integrator's stages in registers.
    """
    q0, q1, q2, q3 = x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3]
    pr, qr, rr = x[X_RATE], x[X_RATE + 1], x[X_RATE + 2]
    vx, vy, vz = x[X_VEL], x[X_VEL + 1], x[X_VEL + 2]
    o = X_ROTOR
    w0, w1, w2, w3 = x[o], x[o + 1], x[o + 2], x[o + 3]
    e0, e1, e2, e3 = eff[0], eff[1], eff[2], eff[3]
    # Rotor thrust and drag from the signed squared speeds, sign-preserving so that a
    # reversed rotor pushes back; each weighted by what is left of the rotor.
    u1, u2, u3, u4 = mix(vp, e0 * w0 * abs(w0), e1 * w1 * abs(w1), e2 * w2 * abs(w2),
                         e3 * w3 * abs(w3))
    om = net_rotor_speed(vp, e0 * w0, e1 * w1, e2 * w2, e3 * w3)  # Eq. (9), what is left
    d0 = motor_rate(w0, omega_cmd[0], vp)  # Eq. (15)
    d1 = motor_rate(w1, omega_cmd[1], vp)
    d2 = motor_rate(w2, omega_cmd[2], vp)
    d3 = motor_rate(w3, omega_cmd[3], vp)
    u4 += reaction_torque(vp, e0 * d0, e1 * d1, e2 * d2, e3 * d3)

    im = 1.0 / vp[V_M]
    # Drag per body axis on the velocity relative to the air, -R D R^T v_a, written with the
    # body axes e_y, e_z in earth axes: R D R^T = c_x I + (c_y - c_x) e_y e_y^T
    # + (c_z - c_x) e_z e_z^T (the columns of R are orthonormal).
    ax, ay, az = wind[0] - vx, wind[1] - vy, wind[2] - vz
    yx, yy, yz = 2 * (q1 * q2 - q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 + q0 * q1)
    zx, zy, zz = body_z(q0, q1, q2, q3)
    cx = vp[V_DRAG_T]
    dy = (vp[V_DRAG_T + 1] - cx) * (yx * ax + yy * ay + yz * az)
    dz = (vp[V_DRAG_T + 2] - cx) * (zx * ax + zy * ay + zz * az)
    fx = zx * u1 + cx * ax + dy * yx + dz * zx
    fy = zy * u1 + cx * ay + dy * yy + dz * zy
    fz = zz * u1 + cx * az + dy * yz + dz * zz
    pd, qd, rd = rate_model(pr, qr, rr, u2, u3, u4, om, vp)
    return (vx, vy, vz,
            fx * im, fy * im, fz * im - vp[V_G],  # Eq. (10) applied to Eq. (8), earth frame
            # Quaternion kinematics: q_dot = 0.5 q (x) (0, w).
            0.5 * (-q1 * pr - q2 * qr - q3 * rr), 0.5 * (q0 * pr + q2 * rr - q3 * qr),
            0.5 * (q0 * qr + q3 * pr - q1 * rr), 0.5 * (q0 * rr + q1 * qr - q2 * pr),
            pd, qd, rd,
            d0, d1, d2, d3)


@jit_inline
def _stage(x, h, k):
    """x + h k over the NX slots, as a tuple (an RK4 stage's state)."""
    return (x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3],
            x[4] + h * k[4], x[5] + h * k[5], x[6] + h * k[6], x[7] + h * k[7],
            x[8] + h * k[8], x[9] + h * k[9], x[10] + h * k[10], x[11] + h * k[11],
            x[12] + h * k[12], x[13] + h * k[13], x[14] + h * k[14], x[15] + h * k[15],
            x[16] + h * k[16])


@jit_inline
def rk4_step(x, omega_cmd, eff, wind, vp, dt):
    """One classical Runge-Kutta step of the plant state x (NX array) in place, inputs and
    wind held over the step."""
    k1 = plant_deriv(x, omega_cmd, eff, wind, vp)
    k2 = plant_deriv(_stage(x, 0.5 * dt, k1), omega_cmd, eff, wind, vp)
    k3 = plant_deriv(_stage(x, 0.5 * dt, k2), omega_cmd, eff, wind, vp)
    k4 = plant_deriv(_stage(x, dt, k3), omega_cmd, eff, wind, vp)
    h = dt / 6.0
    for i in range(NX):
        x[i] += h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(X_ROTOR, X_ROTOR + N_ROTORS):
        if abs(x[i]) < REST_SPEED:
            x[i] = 0.0
    q = X_QUAT
    nq = np.sqrt(x[q] ** 2 + x[q + 1] ** 2 + x[q + 2] ** 2 + x[q + 3] ** 2)
    for i in range(q, q + 4):
        x[i] /= nq


# ---------------------------------------------------------------------- Euler form, Eq. (16)
@jit_inline
def euler_f_plus_gu(xe, k0, att, u1, u2, u3, u4, om, vp):
    """Eq. (16): f(x) + G(x) u of the Euler-angle model, as a 12-tuple.

    xe[k0:k0+12] in the order (x,u,y,v,z,w,phi,p,theta,q,psi,r), att its angles' trig
    (euler_trig); om is the net rotor speed of Eq. (9) [rad/s]. The body's rotational drag is
    included with the model parameters (zero in the paper preset, so Eq. (16) is exact there).
    """
    u, v, w = xe[k0 + E_U], xe[k0 + E_V], xe[k0 + E_W]
    pr, qr, rr = xe[k0 + E_P], xe[k0 + E_Q], xe[k0 + E_R]
    sf, cf, st, ct, sp, cp = att[A_SF], att[A_CF], att[A_ST], att[A_CT], att[A_SP], att[A_CP]
    tt = st / ct
    # Eq. (10) with R of Eq. (12): position rates from body velocities.
    xdot = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    ydot = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    zdot = -st * u + sf * ct * v + cf * ct * w
    # Eq. (8), translational.
    udot, vdot, wdot = body_velocity_model(u, v, w, pr, qr, rr, sf, cf, st, ct, u1, 0.0, vp)
    # Eq. (11) with W of Eq. (13).
    phidot = pr + sf * tt * qr + cf * tt * rr
    thetadot = cf * qr - sf * rr
    psidot = (sf * qr + cf * rr) / ct
    # Eq. (8), rotational.
    pdot, qdot, rdot = rate_model(pr, qr, rr, u2, u3, u4, om, vp)
    return (xdot, udot, ydot, vdot, zdot, wdot, phidot, pdot, thetadot, qdot, psidot, rdot)
