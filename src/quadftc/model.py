"""Quadrotor model of Sec. II: the true plant and the paper's Euler-angle form.

True plant state (17): position (3, earth, z up) [m], velocity (3, earth)
[m/s], unit quaternion body->earth (w, x, y, z), body rates p, q, r [rad/s],
rotor speeds Omega_1..4 [rad/s]. Attitude is a quaternion, so the plant has
no Euler singularity; the Euler form Eq. (16) is what observer and controller
use.

Euler state (12) in the order of Eq. (16): (x, u, y, v, z, w, phi, p, theta,
q, psi, r) with (u, v, w) body velocities [m/s].
"""

from __future__ import annotations

import numpy as np

from ._jit import jit, jit_inline
from .params import (
    P_B,
    P_D,
    P_G,
    P_GYRO,
    P_IX,
    P_IY,
    P_IZ,
    P_JTP,
    P_KD_TRANS,
    P_KM,
    P_KM_DOWN,
    P_KR_LIN,
    P_KR_QUAD,
    P_L,
    P_M,
)

NX = 17
X_POS, X_VEL, X_QUAT, X_RATE, X_ROTOR = 0, 3, 6, 10, 13
NE = 12
E_X, E_U, E_Y, E_V, E_Z, E_W, E_PHI, E_P, E_THETA, E_Q, E_PSI, E_R = range(12)

LIFTOFF_Z = 0.05  # [m] above the take-off point the vehicle is airborne


@jit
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
def ground_support(x, airborne):
    """The vehicle starts at rest on the ground (z = 0): until it has climbed
    LIFTOFF_Z the ground holds it (z >= 0, no downward speed). Returns airborne."""
    if airborne:
        return True
    if x[2] > LIFTOFF_Z:
        return True
    if x[2] < 0.0:
        x[2] = 0.0
        x[5] = max(x[5], 0.0)
    return False


@jit
def euler_matrices(phi, theta, psi, R, W):
    """Eq. (12) R(phi, theta, psi) (ZYX, body->earth) and Eq. (13) W(phi, theta),
    with (phi_dot, theta_dot, psi_dot) = W (p, q, r). Returns (sf, cf, st, ct)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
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


@jit
def quat_to_euler(w, x, y, z):
    """ZYX Euler angles (phi, theta, psi) [rad] of the unit quaternion (w, x, y, z)."""
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    theta = np.arcsin(s)
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


@jit
def inputs_from_thrusts(T, Q, l):
    """Eq. (14) written with rotor thrusts T_i = b O_i^2 and drag torques Q_i = d O_i^2."""
    u1 = T[0] + T[1] + T[2] + T[3]
    u2 = l * (T[3] - T[1])
    u3 = l * (T[2] - T[0])
    u4 = -Q[0] + Q[1] - Q[2] + Q[3]
    return u1, u2, u3, u4


@jit
def inputs_from_speeds(omega, p):
    """Eq. (14), Eq. (9): (u1, u2, u3, u4, Omega_net) of four healthy rotors."""
    return inputs_of(omega[0], omega[1], omega[2], omega[3], p)


@jit
def inputs_of(o1, o2, o3, o4, p):
    """Eq. (14), Eq. (9) for rotor speeds o1..o4 [rad/s]."""
    b, d, l = p[P_B], p[P_D], p[P_L]
    s1, s2, s3, s4 = o1 * abs(o1), o2 * abs(o2), o3 * abs(o3), o4 * abs(o4)
    u1 = b * (s1 + s2 + s3 + s4)
    u2 = b * l * (s4 - s2)
    u3 = b * l * (s3 - s1)
    u4 = d * (-s1 + s2 - s3 + s4)
    return u1, u2, u3, u4, o1 - o2 + o3 - o4


@jit
def motor_rate(omega_i, omega_cmd_i, p):
    """Eq. (15): dO_i/dt = K_m (O_i* - O_i); K_m_down when slowing down."""
    e = omega_cmd_i - omega_i
    if e < 0.0:
        return p[P_KM_DOWN] * e
    return p[P_KM] * e


@jit_inline
def plant_deriv(x, omega_cmd, eff, wind, p, dx):
    """Time derivative of the true plant state, written into dx.

    omega_cmd: rotor speed commands [rad/s] (already clipped); eff: rotor
    effectiveness in [0, 1] (0 = rotor lost: no thrust, no drag torque, no
    rotor momentum); wind: air velocity (earth frame) [m/s].
    """
    m, g, l = p[P_M], p[P_G], p[P_L]
    Ix, Iy, Iz = p[P_IX], p[P_IY], p[P_IZ]
    b, d, Jtp = p[P_B], p[P_D], p[P_JTP]
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    pr, qr, rr = x[10], x[11], x[12]
    # Third column of R (body z in earth axes): all the thrust needs.
    r02 = 2 * (q1 * q3 + q0 * q2)
    r12 = 2 * (q2 * q3 - q0 * q1)
    r22 = 1 - 2 * (q1 * q1 + q2 * q2)
    iIx, iIy, iIz, im = 1.0 / Ix, 1.0 / Iy, 1.0 / Iz, 1.0 / m

    # Rotor thrust and drag, sign-preserving so that reversed rotors push back.
    T0 = eff[0] * b * x[13] * abs(x[13])
    T1 = eff[1] * b * x[14] * abs(x[14])
    T2 = eff[2] * b * x[15] * abs(x[15])
    T3 = eff[3] * b * x[16] * abs(x[16])
    u1 = T0 + T1 + T2 + T3  # Eq. (14)
    u2 = l * (T3 - T1)
    u3 = l * (T2 - T0)
    u4 = (d / b) * (-T0 + T1 - T2 + T3)  # Q_i = (d/b) T_i
    # Eq. (9), each rotor's momentum weighted by what is left of it.
    om = p[P_GYRO] * (eff[0] * x[13] - eff[1] * x[14] + eff[2] * x[15] - eff[3] * x[16])

    dx[0] = x[3]
    dx[1] = x[4]
    dx[2] = x[5]
    kd = p[P_KD_TRANS]  # drag on the velocity relative to the air (zero in `paper`)
    dx[3] = (r02 * u1 + kd * (wind[0] - x[3])) * im  # Eq. (10) applied to Eq. (8), earth frame
    dx[4] = (r12 * u1 + kd * (wind[1] - x[4])) * im
    dx[5] = (r22 * u1 + kd * (wind[2] - x[5])) * im - g
    # Quaternion kinematics: q_dot = 0.5 q (x) (0, w).
    dx[6] = 0.5 * (-q1 * pr - q2 * qr - q3 * rr)
    dx[7] = 0.5 * (q0 * pr + q2 * rr - q3 * qr)
    dx[8] = 0.5 * (q0 * qr + q3 * pr - q1 * rr)
    dx[9] = 0.5 * (q0 * rr + q1 * qr - q2 * pr)
    # Eq. (8), rotational part, plus body yaw drag (zero in the paper preset).
    dx[10] = ((Iy - Iz) * qr * rr - Jtp * qr * om + u2) * iIx
    dx[11] = ((Iz - Ix) * pr * rr + Jtp * pr * om + u3) * iIy
    yaw_drag = p[P_KR_LIN] * rr + p[P_KR_QUAD] * rr * abs(rr)
    dx[12] = ((Ix - Iy) * pr * qr + u4 - yaw_drag) * iIz
    for i in range(4):
        dx[13 + i] = motor_rate(x[13 + i], omega_cmd[i], p)  # Eq. (15)


@jit_inline
def rk4_step(x, omega_cmd, eff, wind, p, dt, k1, k2, k3, k4, xt):
    """One classical Runge-Kutta step of the plant in place (inputs and wind held over
    the step); k1..k4, xt: (17) scratch."""
    n = NX
    plant_deriv(x, omega_cmd, eff, wind, p, k1)
    for i in range(n):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    plant_deriv(xt, omega_cmd, eff, wind, p, k2)
    for i in range(n):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    plant_deriv(xt, omega_cmd, eff, wind, p, k3)
    for i in range(n):
        xt[i] = x[i] + dt * k3[i]
    plant_deriv(xt, omega_cmd, eff, wind, p, k4)
    for i in range(n):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    nq = np.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    for i in range(6, 10):
        x[i] /= nq


@jit_inline
def rate_model(xe, k0, u2, u3, u4, om, p):
    """Rate rows of Eq. (8) (with body yaw drag): (p', q', r') [rad/s^2] at xe[k0:]."""
    Ix, Iy, Iz, Jtp = p[P_IX], p[P_IY], p[P_IZ], p[P_JTP] * p[P_GYRO]
    pr, qr, rr = xe[k0 + E_P], xe[k0 + E_Q], xe[k0 + E_R]
    yaw_drag = p[P_KR_LIN] * rr + p[P_KR_QUAD] * rr * abs(rr)
    return (((Iy - Iz) * qr * rr - Jtp * qr * om + u2) / Ix,
            ((Iz - Ix) * pr * rr + Jtp * pr * om + u3) / Iy,
            ((Ix - Iy) * pr * qr + u4 - yaw_drag) / Iz)


@jit
def euler_f_plus_gu(xe, k0, u1, u2, u3, u4, om, p):
    """Eq. (16): f(x) + G(x) u of the Euler-angle model, as a 12-tuple.

    xe[k0:k0+12] in the order (x,u,y,v,z,w,phi,p,theta,q,psi,r); om is the net rotor
    speed of Eq. (9) [rad/s]. Body yaw drag of the plant is included with the
    model parameters (zero in the paper preset, so Eq. (16) is exact there).
    """
    m, g = p[P_M], p[P_G]
    u, v, w = xe[k0 + E_U], xe[k0 + E_V], xe[k0 + E_W]
    phi, pr, theta = xe[k0 + E_PHI], xe[k0 + E_P], xe[k0 + E_THETA]
    qr, psi, rr = xe[k0 + E_Q], xe[k0 + E_PSI], xe[k0 + E_R]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    tt = st / ct
    # Eq. (10) with R of Eq. (12): position rates from body velocities.
    xdot = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    ydot = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    zdot = -st * u + sf * ct * v + cf * ct * w
    # Eq. (8), translational.
    udot = (v * rr - w * qr) + g * st
    vdot = (w * pr - u * rr) - g * ct * sf
    wdot = (u * qr - v * pr) - g * ct * cf + u1 / m
    # Eq. (11) with W of Eq. (13).
    phidot = pr + sf * tt * qr + cf * tt * rr
    thetadot = cf * qr - sf * rr
    psidot = (sf * qr + cf * rr) / ct
    # Eq. (8), rotational, plus body yaw drag.
    pdot, qdot, rdot = rate_model(xe, k0, u2, u3, u4, om, p)
    return (xdot, udot, ydot, vdot, zdot, wdot, phidot, pdot, thetadot, qdot, psidot, rdot)
