"""Controllers: the MSSC of Sec. 3.2 (Eq. 23-29) and the PID fail-safe of ref. [8].

Both read the sensed Euler state y (Eq. 16 order), the desired position and
the observer's rotor-speed estimate, and return the inputs u = (u1..u4)
[N, N m, N m, N m]; the PID fail-safe returns rotor commands directly, since
it switches two rotors off.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._jit import jit, jit_inline
from .allocation import allocate_pair
from .model import (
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
    euler_matrices,
    rate_model,
)
from .params import (
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_M,
    TABLE2,
)
from .sensors import wrap_angle

# Controller config slots: MSSC block, then PID block.
(C_K1, C_K2, C_K3, C_K4, C_RHO1, C_RHO2, C_RHO3, C_RHO4, C_BOUNDARY, C_TAU) = range(10)
(C_PID_KP_XY, C_PID_KD_XY, C_PID_KI_XY, C_PID_KP_Z, C_PID_KD_Z, C_PID_KI_Z,
 C_PID_KP_ATT, C_PID_KD_ATT, C_PID_KP_YAW, C_PID_KD_YAW, C_PID_TILT) = range(10, 21)
N_CONTROL = 21

# Controller state slots.
CS_INIT = 0
CS_PD = 1  # previous desired position (3)
CS_XI2D = 4  # desired body velocity of Eq. (26)-(27), filtered (3)
CS_X1D = 7  # desired x1 of Eq. (24) (6)
CS_X2D = 13  # desired x2 of Eq. (25) (6)
CS_PID_I = 19  # PID integrators: x, y, z (3)
N_CTRL_STATE = 22

# MSSC scratch slots in wk (no array views in the hot loop: each costs refcounting).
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
N_WORK = 64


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


@dataclass(frozen=True)
class MSSCConfig:
    """Gains of the multiple-sliding-surface controller.

    k1, k2 [1/s]: surfaces s1, s2 of Eq. (24)-(25); k3, k4 [1/s]: translational
    surfaces of Eq. (26)-(28); rho1..rho4: sign-term gains (units of the
    surface's derivative). boundary: 0 = the paper's sgn(s), > 0 = sat(s/boundary).
    deriv_tau [s]: 0 = the paper's raw backward differences of desired signals,
    > 0 = first-order filtered (dynamic-surface) derivatives.
    """

    k1: float = 8.0
    k2: float = 30.0
    k3: float = 1.5
    k4: float = 4.0
    rho1: float = 1e-3
    rho2: float = 1e-3
    rho3: float = 1e-6
    rho4: float = 1e-6
    boundary: float = 0.0
    deriv_tau: float = 0.0

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"MSSC gain {name} must be > 0, got {v!r}")
        for name in ("rho1", "rho2", "rho3", "rho4", "boundary", "deriv_tau"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"MSSC {name} must be >= 0, got {v!r}")
        # Theorem 2, Eq. (30)-(32): V2' < 0 needs k1 k2 >= ||B1||^2 / 4 over the
        # flight envelope (k >= ||B1|| / 2 when k1 = k2 = k, as the paper writes).
        nb = max_b1_norm()
        if self.k1 * self.k2 < nb * nb / 4.0:
            raise ValueError(
                f"MSSC gains k1={self.k1}, k2={self.k2} violate Theorem 2: "
                f"k1*k2 must be >= ||B1||^2/4 = {nb * nb / 4.0:.4f}"
            )


@dataclass(frozen=True)
class PIDConfig:
    """Cascaded PID of the fail-safe strategy of ref. [8] (Gomes & The 2015).

    Position PID gains per axis group [1/s^2, 1/s, 1/s^3]; attitude PD gains
    [1/s^2, 1/s]; tilt [rad] limit of the desired angles.
    """

    kp_xy: float = 2.0
    kd_xy: float = 2.5
    ki_xy: float = 0.2
    kp_z: float = 4.0
    kd_z: float = 3.0
    ki_z: float = 1.0
    kp_att: float = 100.0
    kd_att: float = 20.0
    kp_yaw: float = 4.0
    kd_yaw: float = 4.0
    tilt: float = np.pi / 6

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"PID gain {k} must be >= 0, got {v!r}")


def pack_control(mssc: MSSCConfig, pid: PIDConfig) -> np.ndarray:
    return np.array(
        [mssc.k1, mssc.k2, mssc.k3, mssc.k4, mssc.rho1, mssc.rho2, mssc.rho3, mssc.rho4,
         mssc.boundary, mssc.deriv_tau,
         pid.kp_xy, pid.kd_xy, pid.ki_xy, pid.kp_z, pid.kd_z, pid.ki_z, pid.kp_att,
         pid.kd_att, pid.kp_yaw, pid.kd_yaw, pid.tilt],
        dtype=np.float64,
    )


@jit
def switching(s, boundary):
    """sgn(s) of Eq. (25), or sat(s / boundary) for a boundary layer."""
    if boundary > 0.0:
        return min(1.0, max(-1.0, s / boundary))
    if s > 0.0:
        return 1.0
    if s < 0.0:
        return -1.0
    return 0.0


@jit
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
def mssc_control(y, pd, rotor, mp, cc, cs, dt, R, W, wk, u):
    """MSSC of Eq. (23)-(29); inputs written into u (4). wk: (N_WORK) scratch."""
    m, g = mp[P_M], mp[P_G]
    Ix, Iy, Iz = mp[P_IX], mp[P_IY], mp[P_IZ]
    k1, k2, k3, k4 = cc[C_K1], cc[C_K2], cc[C_K3], cc[C_K4]
    bl, tau = cc[C_BOUNDARY], cc[C_TAU]
    first = cs[CS_INIT] < 0.5
    cs[CS_INIT] = 1.0
    phi, theta, psi = y[E_PHI], y[E_THETA], y[E_PSI]
    uu, vv, ww = y[E_U], y[E_V], y[E_W]
    pr, qr, rr = y[E_P], y[E_Q], y[E_R]
    om = rotor[0] - rotor[1] + rotor[2] - rotor[3]  # Eq. (9)
    sf, cf, st, ct = euler_matrices(phi, theta, psi, R, W)
    pos = (y[E_X], y[E_Y], y[E_Z])

    # Reference derivative by backward difference (raw: the path is noise-free).
    for i in range(3):
        _, wk[W_PD_DOT + i] = desired_rate(cs, CS_PD + i, pd[i], 0.0, dt, first)

    # Eq. (26)-(27): translational surfaces, desired body velocity xi2d = R^-1 (...)
    for i in range(3):
        s = pos[i] - pd[i]
        wk[W_VE + i] = wk[W_PD_DOT + i] - k3 * s - cc[C_RHO3] * switching(s, bl)
    for i in range(3):
        raw = R[0, i] * wk[W_VE + 0] + R[1, i] * wk[W_VE + 1] + R[2, i] * wk[W_VE + 2]  # R^-1 = R^T
        wk[W_XI2D + i], wk[W_XI2D_DOT + i] = desired_rate(cs, CS_XI2D + i, raw, tau, dt, first)
    sx = uu - wk[W_XI2D + 0]
    sy = vv - wk[W_XI2D + 1]
    # Eq. (28): virtual inputs making s_xi2 converge; Eq. (27): ux = -S_theta, uy = C_theta S_phi.
    ux = ((vv * rr - ww * qr) - wk[W_XI2D_DOT + 0] + k4 * sx + cc[C_RHO4] * switching(sx, bl)) / g
    uy = ((ww * pr - uu * rr) - wk[W_XI2D_DOT + 1] + k4 * sy + cc[C_RHO4] * switching(sy, bl)) / g
    # Eq. (29): desired angles through asin (argument kept in asin's domain).
    theta_d = np.arcsin(min(1.0, max(-1.0, -ux)))
    phi_d = np.arcsin(min(1.0, max(-1.0, uy / np.cos(theta_d))))

    # Eq. (24)-(25): x1 = (x, y, z, phi, theta, psi), x1d, x2d = B1^+ (x1d' - k1 s1 - rho1 sgn s1)
    x1 = (pos[0], pos[1], pos[2], phi, theta, psi)
    x1d_raw = (pd[0], pd[1], pd[2], phi_d, theta_d, 0.0)
    for i in range(6):
        ti = tau if i >= 3 else 0.0
        wk[W_X1D + i], wk[W_X1D_DOT + i] = desired_rate(cs, CS_X1D + i, x1d_raw[i], ti, dt, first)
    for i in range(6):
        s1 = x1[i] - wk[W_X1D + i]
        if i == 5:
            s1 = wrap_angle(s1)
        wk[W_A + i] = wk[W_X1D_DOT + i] - k1 * s1 - cc[C_RHO1] * switching(s1, bl)
    for i in range(3):  # B1 = diag(R, W): R^-1 = R^T, W^-1 from Eq. (13)
        wk[W_X2D_RAW + i] = R[0, i] * wk[W_A + 0] + R[1, i] * wk[W_A + 1] + R[2, i] * wk[W_A + 2]
    wk[W_X2D_RAW + 3] = wk[W_A + 3] - st * wk[W_A + 5]
    wk[W_X2D_RAW + 4] = cf * wk[W_A + 4] + sf * ct * wk[W_A + 5]
    wk[W_X2D_RAW + 5] = -sf * wk[W_A + 4] + cf * ct * wk[W_A + 5]
    for i in range(6):
        wk[W_X2D + i], wk[W_X2D_DOT + i] = desired_rate(cs, CS_X2D + i, wk[W_X2D_RAW + i], tau,
                                                        dt, first)

    # Eq. (23): f2 of the body-frame model (Eq. 8) without inputs.
    f2w = (uu * qr - vv * pr) - g * ct * cf
    f2p, f2q, f2r = rate_model(y, 0, 0.0, 0.0, 0.0, om, mp)
    x2 = (uu, vv, ww, pr, qr, rr)
    for i in range(2, 6):
        s2 = x2[i] - wk[W_X2D + i]
        wk[W_V2 + i] = wk[W_X2D_DOT + i] - k2 * s2 - cc[C_RHO2] * switching(s2, bl)
    # Eq. (25): u = B2^+ (x2d' - f2 - k s2 - rho2 sgn s2); B2^+ picks rows w, p, q, r.
    u[0] = m * (wk[W_V2 + 2] - f2w)
    u[1] = Ix * (wk[W_V2 + 3] - f2p)
    u[2] = Iy * (wk[W_V2 + 4] - f2q)
    u[3] = Iz * (wk[W_V2 + 5] - f2r)


@jit
def pid_control(y, pd, mode, mp, cc, cs, dt, R, W, wk, omega_out, u):
    """PID of ref. [8]: cascaded position/attitude PID; after isolation of motor
    `mode` the fail-safe switches that motor and its opposite off and holds
    altitude and the one attitude angle the remaining pair can act on; position
    and yaw are given up. Writes rotor commands (mode > 0) or inputs u (mode 0).
    """
    m, g = mp[P_M], mp[P_G]
    Ix, Iy, Iz = mp[P_IX], mp[P_IY], mp[P_IZ]
    first = cs[CS_INIT] < 0.5
    cs[CS_INIT] = 1.0
    phi, theta, psi = y[E_PHI], y[E_THETA], y[E_PSI]
    sf, cf, st, ct = euler_matrices(phi, theta, psi, R, W)
    for i in range(3):
        wk[W_VE + i] = R[i, 0] * y[E_U] + R[i, 1] * y[E_V] + R[i, 2] * y[E_W]
    pos = (y[E_X], y[E_Y], y[E_Z])
    for i in range(3):
        _, pdd = desired_rate(cs, CS_PD + i, pd[i], 0.0, dt, first)
        e = pd[i] - pos[i]
        ed = pdd - wk[W_VE + i]
        if i < 2:
            kp, kd, ki = cc[C_PID_KP_XY], cc[C_PID_KD_XY], cc[C_PID_KI_XY]
        else:
            kp, kd, ki = cc[C_PID_KP_Z], cc[C_PID_KD_Z], cc[C_PID_KI_Z]
        cs[CS_PID_I + i] = min(2.0, max(-2.0, cs[CS_PID_I + i] + dt * e))
        wk[W_A + i] = kp * e + kd * ed + ki * cs[CS_PID_I + i]
    tilt = max(0.5, cf * ct)
    u1 = m * (g + wk[W_A + 2]) / tilt
    kpa, kda = cc[C_PID_KP_ATT], cc[C_PID_KD_ATT]
    if mode == 0:
        lim = cc[C_PID_TILT]
        cp, sp = np.cos(psi), np.sin(psi)
        theta_d = min(lim, max(-lim, (wk[W_A + 0] * cp + wk[W_A + 1] * sp) / g))
        phi_d = min(lim, max(-lim, (wk[W_A + 0] * sp - wk[W_A + 1] * cp) / g))
        u[0] = u1
        u[1] = Ix * (kpa * (phi_d - phi) - kda * y[E_P])
        u[2] = Iy * (kpa * (theta_d - theta) - kda * y[E_Q])
        u[3] = Iz * (cc[C_PID_KP_YAW] * wrap_angle(0.0 - psi) - cc[C_PID_KD_YAW] * y[E_R])
        return
    if mode == 1 or mode == 3:  # motors 2 and 4 left: roll axis
        u_axis = Ix * (kpa * (0.0 - phi) - kda * y[E_P])
    else:  # motors 1 and 3 left: pitch axis
        u_axis = Iy * (kpa * (0.0 - theta) - kda * y[E_Q])
    allocate_pair(mode, u1, u_axis, mp, omega_out)
