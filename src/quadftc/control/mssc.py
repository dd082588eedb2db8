"""The multiple-sliding-surface controller (MSSC) of Sec. 3.2, Eq. (23)-(29).

It reads the sensed Euler state y (Eq. 16 order), the reference (position and yaw) and the
observer's rotor-speed estimate, and returns the inputs u = (u1..u4) [N, N m, N m, N m]
that the allocator turns into rotor commands for the vehicle's geometry.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Literal

import numpy as np

from .._jit import jit_inline
from .._schema import bounds, frozen
from ..fdi.observer import TABLE2
from ..paths.evaluate import REF_ACC, REF_JERK, REF_POS, REF_VEL, REF_YAW, REF_YAW_RATE
from ..plant.model import (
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
    body_velocity_model,
    matrices_of,
    net_rotor_speed,
    rate_model,
    to_body,
    to_earth,
)
from ..plant.sensors import wrap_angle
from ..plant.vehicle import V_G, V_I, V_M

# Packed MSSC config.
(C_K1, C_K2, C_K3, C_K4, C_RHO1, C_RHO2, C_RHO3, C_RHO4, C_BOUNDARY, C_TAU, C_FORM,
 C_ACC_MAX) = range(12)  # C_ACC_MAX: 3 slots (p, q, r)
C_INC_TAU = 14  # incremental form's low-pass [s], 0 = off
N_MSSC = 15
FORMS = {"paper": 0.0, "tracking": 1.0}

# Controller state slots.
CS_INIT = 0
CS_PD = 1  # previous desired position (3)
CS_XI2D = 4  # desired body velocity of Eq. (26)-(27), filtered (3)
CS_X1D = 7  # desired x1 of Eq. (24) (6)
CS_X2D = 13  # desired x2 of Eq. (25) (6)
CS_UFB = 19  # feedback part of Eq. (28)'s virtual inputs, filtered (tracking form) (2)
CS_DIST = 21  # the rate rows' disturbance, low-passed (incremental form) (2: p, q)
N_MSSC_STATE = 23

# Scratch slots in wk (no array views in the hot loop: each costs refcounting).
W_PD_DOT = 0
W_VE = 3
W_XI2D = 6
W_XI2D_DOT = 9
W_X1D = 12
W_X1D_DOT = 18
W_A = 24
W_X2D_RAW = 30
W_X2D = 36
W_X2D_DOT = 42
W_V2 = 48
W_VE_DOT = 54  # earth-frame derivative of the desired velocity (3), tracking form
N_WORK = 64
I_YAW = 5  # the yaw slot of x1 = (x, y, z, phi, theta, psi)
I_ANGLES = 3  # x1[3:] are angles (filtered derivatives there)


@lru_cache(maxsize=16)
def max_b1_norm(phi_max: float = TABLE2.phi, theta_max: float = TABLE2.theta, n: int = 61) -> float:
    """max ||B1(x1)||_2 over |phi| <= phi_max, |theta| <= theta_max (B1 = diag(R, W))."""
    best = 1.0  # ||R|| = 1
    for phi in np.linspace(-phi_max, phi_max, n):
        for th in np.linspace(-theta_max, theta_max, n):
            W = np.array(
                [[1, np.sin(phi) * np.tan(th), np.cos(phi) * np.tan(th)],
                 [0, np.cos(phi), -np.sin(phi)],
                 [0, np.sin(phi) / np.cos(th), np.cos(phi) / np.cos(th)]]
            )
            best = max(best, float(np.linalg.norm(W, 2)))
    return best


Gain = Annotated[float, bounds(gt=0.0, le=1e3)]
Small = Annotated[float, bounds(0.0, 1e3)]
Accel = Annotated[float, bounds(0.0, 1e6)]  # rad/s^2, 0 = no limit


@frozen
class MSSCConfig:
    """Gains of the multiple-sliding-surface controller.

    k1, k2 [1/s]: surfaces s1, s2 of Eq. (24)-(25); k3, k4 [1/s]: translational surfaces of
    Eq. (26)-(28); rho1..rho4: sign-term gains (units of the surface's derivative).
    boundary: 0 = the paper's sgn(s), > 0 = sat(s/boundary). deriv_tau [s]: 0 = the paper's
    raw backward differences of desired signals, > 0 = first-order filtered (dynamic-surface)
    derivatives. form: 'paper' (Eq. 23-29 as written: backward differences of the desired
    signals, the drag-free Eq. 8) or 'tracking' (quadftc's tracking form, docs/gains.md: the
    desired body velocity of Eq. 26-27 and the desired angles of Eq. 29 differentiated with
    the path's own velocity, acceleration and jerk instead of by differences, and the
    vehicle's translational drag in the model it inverts). accel_limit [rad/s^2] (p, q, r):
    bound on the derivative of Eq. (25)'s filtered desired rates x2d (a command filter's
    rate limit; 0 = none, the paper). quadftc.control.gains gives all of them from a
    vehicle's parameters.
    """

    k1: Gain = 8.0
    k2: Gain = 30.0
    k3: Gain = 1.5
    k4: Gain = 4.0
    rho1: Small = 1e-3
    rho2: Small = 1e-3
    rho3: Small = 1e-6
    rho4: Small = 1e-6
    boundary: Annotated[float, bounds(0.0, 100.0)] = 0.0
    deriv_tau: Annotated[float, bounds(0.0, 10.0)] = 0.0
    form: Literal["paper", "tracking"] = "paper"
    accel_limit: tuple[Accel, Accel, Accel] = (0.0, 0.0, 0.0)
    incremental_tau: Annotated[float, bounds(0.0, 1.0)] = 0.0

    def __post_init__(self) -> None:
        # Theorem 2, Eq. (30)-(32): V2' < 0 needs k1 k2 >= ||B1||^2 / 4 over the
        # flight envelope (k >= ||B1|| / 2 when k1 = k2 = k, as the paper writes).
        nb = max_b1_norm()
        if self.k1 * self.k2 < nb * nb / 4.0:
            raise ValueError(
                f"MSSC gains k1={self.k1}, k2={self.k2} violate Theorem 2: "
                f"k1*k2 must be >= ||B1||^2/4 = {nb * nb / 4.0:.4f}"
            )

    def pack(self) -> np.ndarray:
        return np.array([self.k1, self.k2, self.k3, self.k4, self.rho1, self.rho2, self.rho3,
                         self.rho4, self.boundary, self.deriv_tau,
                         FORMS[self.form], *self.accel_limit, self.incremental_tau],
                        dtype=np.float64)


@jit_inline
def switching(s, boundary):
    """sgn(s) of Eq. (25), or sat(s / boundary) for a boundary layer."""
    if boundary > 0.0:
        return min(1.0, max(-1.0, s / boundary))
    if s > 0.0:
        return 1.0
    if s < 0.0:
        return -1.0
    return 0.0


@jit_inline
def switching_slope(s, boundary):
    """d/ds of `switching`: 1/boundary inside the boundary layer, else 0 (sgn: 0 a.e.)."""
    if boundary > 0.0 and abs(s) < boundary:
        return 1.0 / boundary
    return 0.0


@jit_inline
def desired_rate(cs, k, value, tau, dt, first):
    """Desired signal and its derivative (Sec. 3.2 backward difference).

    tau = 0: z(n) = value, z_dot = (z(n) - z(n-1)) / dt (the paper).
    tau > 0: z is value through a first-order filter, z_dot its backward
    difference (dynamic-surface form). cs[k] holds z(n-1).
    """
    if first:
        cs[k] = value
        return value, 0.0
    prev = cs[k]
    if tau > 0.0:
        z = prev + dt / (tau + dt) * (value - prev)
    else:
        z = value
    cs[k] = z
    return z, (z - prev) / dt


@jit_inline
def _rate_limited(cs, k, z, z_dot, limit, dt):
    """The filtered desired rate z of `desired_rate` with its derivative bounded by limit
    [rad/s^2] (a command filter's rate limit): cs[k] - z_dot dt is z(n-1)."""
    if abs(z_dot) <= limit:
        return z, z_dot
    zd = limit if z_dot > 0.0 else -limit
    z = z - (z_dot - zd) * dt
    cs[k] = z
    return z, zd


@jit_inline
def _desired_angle_rates(y, ref, R, wk, cs, ux, uy, theta_d, tau, dt, first, g):
    """Write the derivatives of Eq. (29)'s desired angles (phi_d', theta_d') into
    wk[W_X1D_DOT + 3 : + 5] (tracking form). Eq. (28)'s virtual inputs split into the path's
    feed-forward -(R^T a_d) / g, differentiated exactly with the path's jerk and the sensed
    rates (d/dt R^T a = R^T j - w x R^T a), and the feedback remainder, differentiated by the
    filter of deriv_tau. No model acceleration enters (an unmodelled force would)."""
    pr, qr, rr = y[E_P], y[E_Q], y[E_R]
    b = to_body(R, ref[REF_ACC], ref[REF_ACC + 1], ref[REF_ACC + 2])
    j = to_body(R, ref[REF_JERK], ref[REF_JERK + 1], ref[REF_JERK + 2])
    bdx = j[0] - (qr * b[2] - rr * b[1])
    bdy = j[1] - (rr * b[0] - pr * b[2])
    _, fbx = desired_rate(cs, CS_UFB, ux + b[0] / g, tau, dt, first)
    _, fby = desired_rate(cs, CS_UFB + 1, uy + b[1] / g, tau, dt, first)
    uxd = -bdx / g + fbx
    uyd = -bdy / g + fby
    th_dot = -uxd / np.sqrt(1.0 - ux * ux) if abs(ux) < 1.0 else 0.0
    c = np.cos(theta_d)
    w = uy / c
    w_dot = uyd / c + uy * np.sin(theta_d) * th_dot / (c * c)
    wk[W_X1D_DOT + 3] = w_dot / np.sqrt(1.0 - w * w) if abs(w) < 1.0 else 0.0
    wk[W_X1D_DOT + 4] = th_dot


@jit_inline
def mssc_control(y, att, ref, rotor, innov, incremental, vp, cc, cs, dt, R, W, wk, u):
    """MSSC of Eq. (23)-(29); inputs written into u (4). att: y's attitude trig
    (quadftc.plant.model.euler_trig); ref: the reference (quadftc.paths);
    rotor: the observer's rotor-speed estimate [rad/s]; innov: the observer's rate-row
    innovation [rad/s^2], read by the incremental form where `incremental` (the loop's
    nominal mode: once the supervisor accounts for a fault, the model's mismatch is known and
    compensating it again would count it twice); wk: (N_WORK) scratch."""
    m, g = vp[V_M], vp[V_G]
    k1, k2, k3, k4 = cc[C_K1], cc[C_K2], cc[C_K3], cc[C_K4]
    bl, tau = cc[C_BOUNDARY], cc[C_TAU]
    first = cs[CS_INIT] < 0.5
    cs[CS_INIT] = 1.0
    phi, theta, psi = y[E_PHI], y[E_THETA], y[E_PSI]
    uu, vv, ww = y[E_U], y[E_V], y[E_W]
    pr, qr, rr = y[E_P], y[E_Q], y[E_R]
    om = net_rotor_speed(vp, rotor[0], rotor[1], rotor[2], rotor[3])  # Eq. (9)
    sf, cf, st, ct = matrices_of(att, R, W)  # Eq. (12)-(13)
    pos = (y[E_X], y[E_Y], y[E_Z])
    pd = (ref[REF_POS], ref[REF_POS + 1], ref[REF_POS + 2])

    chain = cc[C_FORM] > 0.5
    drag = 1.0 if chain else 0.0  # the tracking form inverts the vehicle's drag too
    # Reference derivative by backward difference (raw: the path is noise-free), or the
    # path's own velocity.
    for i in range(3):
        _, wk[W_PD_DOT + i] = desired_rate(cs, CS_PD + i, pd[i], 0.0, dt, first)
        if chain:
            wk[W_PD_DOT + i] = ref[REF_VEL + i]

    # Eq. (26)-(27): translational surfaces, desired body velocity xi2d = R^-1 (...)
    for i in range(3):
        s = pos[i] - pd[i]
        wk[W_VE + i] = wk[W_PD_DOT + i] - k3 * s - cc[C_RHO3] * switching(s, bl)
    raw = to_body(R, wk[W_VE], wk[W_VE + 1], wk[W_VE + 2])  # R^-1 = R^T
    for i in range(3):
        wk[W_XI2D + i], wk[W_XI2D_DOT + i] = desired_rate(cs, CS_XI2D + i, raw[i], tau, dt,
                                                          first)
    if chain:
        # d/dt R^T v = -w x (R^T v) + R^T v', v' = a_d - (k3 + rho3 sat'(s)) (vel - v_d).
        vel = to_earth(R, uu, vv, ww)
        for i in range(3):
            s = pos[i] - pd[i]
            gain = k3 + cc[C_RHO3] * switching_slope(s, bl)
            wk[W_VE_DOT + i] = ref[REF_ACC + i] - gain * (vel[i] - ref[REF_VEL + i])
        ax, ay, az = to_body(R, wk[W_VE_DOT], wk[W_VE_DOT + 1], wk[W_VE_DOT + 2])
        wk[W_XI2D], wk[W_XI2D + 1], wk[W_XI2D + 2] = raw[0], raw[1], raw[2]
        wk[W_XI2D_DOT] = ax - (qr * raw[2] - rr * raw[1])
        wk[W_XI2D_DOT + 1] = ay - (rr * raw[0] - pr * raw[2])
        wk[W_XI2D_DOT + 2] = az - (pr * raw[1] - qr * raw[0])
    sx = uu - wk[W_XI2D + 0]
    sy = vv - wk[W_XI2D + 1]
    # Eq. (28): virtual inputs making s_xi2 converge; Eq. (27): ux = -S_theta, uy = C_theta S_phi.
    # f_u, f_v: Eq. (8)'s u', v' without the gravity the tilt is chosen to give.
    fu, fv, _ = body_velocity_model(uu, vv, ww, pr, qr, rr, 0.0, 1.0, 0.0, 0.0, 0.0, drag, vp)
    ux = (fu - wk[W_XI2D_DOT + 0] + k4 * sx + cc[C_RHO4] * switching(sx, bl)) / g
    uy = (fv - wk[W_XI2D_DOT + 1] + k4 * sy + cc[C_RHO4] * switching(sy, bl)) / g
    # Eq. (29): desired angles through asin (argument kept in asin's domain).
    theta_d = np.arcsin(min(1.0, max(-1.0, -ux)))
    phi_d = np.arcsin(min(1.0, max(-1.0, uy / np.cos(theta_d))))

    # Eq. (24)-(25): x1 = (x, y, z, phi, theta, psi), x1d, x2d = B1^+ (x1d' - k1 s1 - rho1 sgn s1)
    x1 = (pos[0], pos[1], pos[2], phi, theta, psi)
    x1d_raw = (pd[0], pd[1], pd[2], phi_d, theta_d, ref[REF_YAW])
    for i in range(6):
        ti = tau if i >= I_ANGLES else 0.0
        wk[W_X1D + i], wk[W_X1D_DOT + i] = desired_rate(cs, CS_X1D + i, x1d_raw[i], ti, dt, first)
    if chain:
        # The desired angles' derivative: exact for the path's feed-forward, filtered for the
        # feedback remainder.
        _desired_angle_rates(y, ref, R, wk, cs, ux, uy, theta_d, tau, dt, first, g)
        for i in range(6):
            wk[W_X1D + i] = x1d_raw[i]
        for i in range(3):
            wk[W_X1D_DOT + i] = ref[REF_VEL + i]
        wk[W_X1D_DOT + I_YAW] = ref[REF_YAW_RATE]
    for i in range(6):
        s1 = x1[i] - wk[W_X1D + i]
        if i == I_YAW:
            s1 = wrap_angle(s1)
        wk[W_A + i] = wk[W_X1D_DOT + i] - k1 * s1 - cc[C_RHO1] * switching(s1, bl)
    # B1 = diag(R, W): R^-1 = R^T, W^-1 from Eq. (13)
    wk[W_X2D_RAW], wk[W_X2D_RAW + 1], wk[W_X2D_RAW + 2] = to_body(R, wk[W_A], wk[W_A + 1],
                                                                   wk[W_A + 2])
    wk[W_X2D_RAW + 3] = wk[W_A + 3] - st * wk[W_A + 5]
    wk[W_X2D_RAW + 4] = cf * wk[W_A + 4] + sf * ct * wk[W_A + 5]
    wk[W_X2D_RAW + 5] = -sf * wk[W_A + 4] + cf * ct * wk[W_A + 5]
    for i in range(6):
        wk[W_X2D + i], wk[W_X2D_DOT + i] = desired_rate(cs, CS_X2D + i, wk[W_X2D_RAW + i], tau,
                                                        dt, first)
        if i >= 3 and cc[C_ACC_MAX + i - 3] > 0.0:  # Eq. (25)'s rates, command-filtered
            wk[W_X2D + i], wk[W_X2D_DOT + i] = _rate_limited(
                cs, CS_X2D + i, wk[W_X2D + i], wk[W_X2D_DOT + i], cc[C_ACC_MAX + i - 3], dt)

    # Eq. (23): f2 of the body-frame model (Eq. 8) without inputs.
    _, _, f2w = body_velocity_model(uu, vv, ww, pr, qr, rr, sf, cf, st, ct, 0.0, drag, vp)
    f2p, f2q, f2r = rate_model(pr, qr, rr, 0.0, 0.0, 0.0, om, vp)
    x2 = (uu, vv, ww, pr, qr, rr)
    for i in range(2, 6):
        s2 = x2[i] - wk[W_X2D + i]
        wk[W_V2 + i] = wk[W_X2D_DOT + i] - k2 * s2 - cc[C_RHO2] * switching(s2, bl)
    # Eq. (25): u = B2^+ (x2d' - f2 - k s2 - rho2 sgn s2); B2^+ picks rows w, p, q, r,
    # the rate rows scaled by the inertia matrix.
    ap, aq, ar = wk[W_V2 + 3] - f2p, wk[W_V2 + 4] - f2q, wk[W_V2 + 5] - f2r
    inc = cc[C_INC_TAU]
    if inc > 0.0 and incremental:
        # Incremental form (INDI, Sun et al. 2018): the innovation of Eq. (8)'s rate rows
        # (measured minus modelled angular acceleration), low-passed by the filter of the
        # desired signals, taken off the roll and pitch rows' command.
        dp, _ = desired_rate(cs, CS_DIST, innov[0], inc, dt, first)
        dq, _ = desired_rate(cs, CS_DIST + 1, innov[1], inc, dt, first)
        ap -= dp
        aq -= dq
    i = V_I
    u[0] = m * (wk[W_V2 + 2] - f2w)
    u[1] = vp[i] * ap + vp[i + 1] * aq + vp[i + 2] * ar
    u[2] = vp[i + 3] * ap + vp[i + 4] * aq + vp[i + 5] * ar
    u[3] = vp[i + 6] * ap + vp[i + 7] * aq + vp[i + 8] * ar
