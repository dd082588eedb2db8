"""Flight with a rotor lost: spin about body z, control the thrust direction.

After Mueller & D'Andrea (ICRA 2014; IJRR 2016, "relaxed hover"): once a rotor
is lost, the opposite rotor is switched off too and the two remaining rotors
(which turn the same way) carry the vehicle. Their drag torques add, so the
vehicle spins about its body z axis; body yaw drag sets the steady spin rate.
Yaw is given up; the reduced attitude n (the earth-fixed desired thrust
direction seen in the body, n_b = R^T n_des = (h1, h2, h3)) is regulated to
(0, 0, 1) with the one torque the pair can make, through an LQR designed about
the spinning solution, gains scheduled on the measured spin rate, motor lag
in the design model. An earth-frame PID position loop on top commands the
thrust vector. Derivation: docs/spinning-flight.md.

Python (numpy/scipy) here derives the equilibrium and the gain tables; the
compiled step `spin_control` runs in the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import solve_continuous_are

from ._jit import jit_inline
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
)
from .params import P_B, P_G, P_L, P_M, P_OMEGA_MAX, QuadParams

N_GRID = 81  # spin-rate grid points of the gain table
INT_BAND_M = 0.1  # the position integrator runs only within this error [m]
N_Z = 5  # reduced state: p, q, h1, h2, tau (torque of the remaining pair)


def remaining_pair(lost: int) -> tuple[int, int]:
    """Motors (1-based) left when `lost` and its opposite are off: (low, high) along the axis."""
    return (2, 4) if lost in (1, 3) else (1, 3)


@dataclass(frozen=True)
class SpinningEquilibrium:
    """The spinning hover of the two-rotor mode (Mueller & D'Andrea's relaxed hover).

    rotor_speed [rad/s] of each remaining rotor, spin [rad/s] body yaw rate,
    net_rotor_speed [rad/s] (Eq. 9), yaw_torque [N m] of the pair,
    thrust_margin = omega_max / rotor_speed.
    """

    lost: int
    pair: tuple[int, int]
    rotor_speed: float
    spin: float
    net_rotor_speed: float
    yaw_torque: float
    thrust_margin: float


def spinning_equilibrium(prm: QuadParams, lost: int) -> SpinningEquilibrium:
    """Each remaining rotor carries m g / 2; the pair's drag torque 2 d O^2 (sign of
    its turning direction) balances the body yaw drag kr_lin r + kr_quad r |r|."""
    if lost not in (1, 2, 3, 4):
        raise ValueError(f"lost motor must be 1-4, got {lost!r}")
    pair = remaining_pair(lost)
    w = float(np.sqrt(prm.m * prm.g / (2.0 * prm.b)))
    sign = 1.0 if pair == (2, 4) else -1.0  # rotors 2, 4 turn about -z: reaction +z
    tau = sign * 2.0 * prm.d * w * w
    if prm.kr_quad > 0:
        a = prm.kr_quad
        r = (-prm.kr_lin + np.sqrt(prm.kr_lin**2 + 4 * a * abs(tau))) / (2 * a)
    elif prm.kr_lin > 0:
        r = abs(tau) / prm.kr_lin
    else:
        r = np.inf  # no yaw drag: the spin grows without bound
    net = -2.0 * w if pair == (2, 4) else 2.0 * w  # Eq. (9)
    return SpinningEquilibrium(lost, pair, w, float(sign * r), net, tau, prm.omega_max / w)


def reduced_model(prm: QuadParams, lost: int, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation of z = (p, q, h1, h2, tau) about the spinning hover frozen at spin r.

    p' = ((Iy - Iz) r - Jtp Om) q / Ix (+ tau / Ix if the pair is 2, 4)
    q' = ((Iz - Ix) r + Jtp Om) p / Iy (+ tau / Iy if the pair is 1, 3)
    h1' = r h2 - q,  h2' = p - r h1   (n_b' = n_b x w, h3 = 1)
    tau' = K_m (tau_cmd - tau)        (first-order motors, Eq. 15)
    """
    eq = spinning_equilibrium(prm, lost)
    om = eq.net_rotor_speed * prm.gyro
    A = np.zeros((N_Z, N_Z))
    A[0, 1] = ((prm.Iy - prm.Iz) * r - prm.Jtp * om) / prm.Ix
    A[1, 0] = ((prm.Iz - prm.Ix) * r + prm.Jtp * om) / prm.Iy
    A[2, 3] = r
    A[2, 1] = -1.0
    A[3, 0] = 1.0
    A[3, 2] = -r
    A[4, 4] = -prm.Km
    if eq.pair == (2, 4):
        A[0, 4] = 1.0 / prm.Ix
    else:
        A[1, 4] = 1.0 / prm.Iy
    B = np.zeros((N_Z, 1))
    B[4, 0] = prm.Km
    return A, B


@dataclass(frozen=True)
class SpinConfig:
    """Gains of the spinning controller.

    q_rate [1/(rad/s)^2], q_axis, q_torque [1/(N m)^2], r_torque: LQR weights on
    (p, q), (h1, h2), tau and tau_cmd. kp [1/s^2], kd [1/s], ki [1/s^3]: earth-
    frame position PID. tilt_max [rad] of the commanded thrust direction.
    r_max [rad/s]: the gain table covers spin rates in [-r_max, r_max].
    boost: while the body rate |(p, q)| exceeds boost_rate [rad/s] within
    boost_time [s] of the switch (the recovery), the pair runs at least at this fraction of its
    maximum thrust: faster rotors carry more momentum, and the gyroscopic
    coupling through which the one torque axis damps the other grows with it.
    """

    q_rate: float = 1.1
    q_axis: float = 700.0
    q_torque: float = 0.04
    r_torque: float = 100.0
    kp: float = 6.0
    kd: float = 4.5
    ki: float = 0.8
    tilt_max: float = 0.8
    r_max: float = 60.0
    boost: float = 0.8
    boost_rate: float = 5.0
    boost_time: float = 1.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"spin controller {k} must be >= 0, got {v!r}")
        if self.r_torque <= 0 or self.r_max <= 0:
            raise ValueError("spin controller r_torque and r_max must be > 0")


def gain_table(prm: QuadParams, lost: int, cfg: SpinConfig) -> tuple[np.ndarray, np.ndarray]:
    """LQR gains K(r) (N_GRID, N_Z) on the spin-rate grid r (N_GRID,) for this pair."""
    rs = np.linspace(-cfg.r_max, cfg.r_max, N_GRID)
    Q = np.diag([cfg.q_rate, cfg.q_rate, cfg.q_axis, cfg.q_axis, cfg.q_torque])
    Rw = np.array([[cfg.r_torque]])
    K = np.full((N_GRID, N_Z), np.nan)
    for i, r in enumerate(rs):
        A, B = reduced_model(prm, lost, float(r))
        try:
            P = solve_continuous_are(A, B, Q, Rw)
        except (np.linalg.LinAlgError, ValueError):
            continue  # not stabilisable at this spin rate (see uncontrollable_spin)
        K[i] = (np.linalg.solve(Rw, B.T @ P)).ravel()
    # Where no gain exists, or it explodes next to the uncontrollable spin rate,
    # hold the gain of the nearest point with a moderate one.
    norms = np.linalg.norm(K, axis=1)
    ok = np.isfinite(norms)
    if not ok.any():
        raise ValueError("no spin rate in the table admits an LQR gain")
    cap = 10.0 * np.median(norms[ok])
    ok &= norms <= cap
    good = np.flatnonzero(ok)
    for bad in np.flatnonzero(~ok):
        K[bad] = K[good[np.argmin(np.abs(good - bad))]]
    return rs, K


def uncontrollable_spin(prm: QuadParams, lost: int) -> float:
    """Spin rate [rad/s] at which the pair's one torque axis loses the other axis:
    (Iz - I_other) r + Jtp Omega = 0, the body's and the rotors' gyroscopic
    effects cancelling."""
    eq = spinning_equilibrium(prm, lost)
    if eq.pair == (2, 4):  # torque about x; q couples through (Iz - Ix) r + Jtp Om
        return float(-prm.Jtp * prm.gyro * eq.net_rotor_speed / (prm.Iz - prm.Ix))
    return float(prm.Jtp * prm.gyro * eq.net_rotor_speed / (prm.Iy - prm.Iz))


# Packed layout: gains, then the two gain tables (pair 2-4, pair 1-3), then the grid.
(S_KP, S_KD, S_KI, S_TILT, S_BOOST, S_BOOST_RATE, S_BOOST_TIME) = range(7)
S_GRID = 7
S_TABLE_24 = S_GRID + N_GRID
S_TABLE_13 = S_TABLE_24 + N_GRID * N_Z
N_SPIN = S_TABLE_13 + N_GRID * N_Z


@lru_cache(maxsize=64)
def _packed(model: QuadParams, cfg: SpinConfig) -> np.ndarray:
    out = np.zeros(N_SPIN)
    out[S_KP], out[S_KD], out[S_KI], out[S_TILT] = cfg.kp, cfg.kd, cfg.ki, cfg.tilt_max
    out[S_BOOST], out[S_BOOST_RATE], out[S_BOOST_TIME] = cfg.boost, cfg.boost_rate, cfg.boost_time
    rs, k24 = gain_table(model, 1, cfg)
    _, k13 = gain_table(model, 2, cfg)
    out[S_GRID:S_GRID + N_GRID] = rs
    out[S_TABLE_24:S_TABLE_13] = k24.ravel()
    out[S_TABLE_13:] = k13.ravel()
    out.flags.writeable = False
    return out


def pack_spin(model: QuadParams, cfg: SpinConfig) -> np.ndarray:
    """Packed gains and LQR tables (cached per model and config: the tables cost ~0.1 s)."""
    return _packed(model, cfg).copy()


# Controller state slots (its own array).
SS_INIT, SS_PD, SS_INT, SS_PDD, SS_AGE = 0, 1, 4, 7, 10
N_SPIN_STATE = 11


@jit_inline
def spin_control(y, pd, lost, rotor, mp, sc, st, dt, R, W, omega_out):
    """Rotor commands [rad/s] for flight on the pair left after losing motor `lost`.

    y: sensed Euler state; pd: desired position; rotor: rotor-speed estimate
    [rad/s]; sc: packed SpinConfig with gain tables; st: controller state; R, W:
    3x3 scratch.
    """
    m, g, b, l = mp[P_M], mp[P_G], mp[P_B], mp[P_L]
    first = st[SS_INIT] < 0.5
    st[SS_INIT] = 1.0
    st[SS_AGE] = 0.0 if first else st[SS_AGE] + dt  # time since the switch [s]
    euler_matrices(y[E_PHI], y[E_THETA], y[E_PSI], R, W)  # Eq. (12)-(13)

    # Earth-frame position PID -> desired thrust vector f = m (a_des + g e_z).
    kp, kd, ki = sc[S_KP], sc[S_KD], sc[S_KI]
    pos = (y[E_X], y[E_Y], y[E_Z])
    fx, fy, fz = 0.0, 0.0, 0.0
    for i in range(3):
        vel = R[i, 0] * y[E_U] + R[i, 1] * y[E_V] + R[i, 2] * y[E_W]
        if first:
            st[SS_PD + i] = pd[i]
            st[SS_PDD + i] = 0.0
        # Path velocity and acceleration by backward differences (the path is noise-free).
        pd_dot = (pd[i] - st[SS_PD + i]) / dt
        pd_ddot = (pd_dot - st[SS_PDD + i]) / dt
        pd_ddot = min(5.0, max(-5.0, pd_ddot))  # the corner of the path is a velocity jump
        st[SS_PD + i] = pd[i]
        st[SS_PDD + i] = pd_dot
        e = pd[i] - pos[i]
        if abs(e) < INT_BAND_M:  # conditional integration: no wind-up in the transient
            st[SS_INT + i] = min(1.0, max(-1.0, st[SS_INT + i] + dt * e))
        a = pd_ddot + kp * e + kd * (pd_dot - vel) + ki * st[SS_INT + i]
        if i == 0:
            fx = m * a
        elif i == 1:
            fy = m * a
        else:
            fz = m * (a + g)
    fz = max(fz, 0.2 * m * g)
    horiz = np.sqrt(fx * fx + fy * fy)
    lim = np.tan(sc[S_TILT]) * fz
    if horiz > lim:
        fx *= lim / horiz
        fy *= lim / horiz
    fn = np.sqrt(fx * fx + fy * fy + fz * fz)
    nx, ny, nz = fx / fn, fy / fn, fz / fn
    # Reduced attitude: the desired thrust direction seen in the body, n_b = R^T n_des.
    h1 = R[0, 0] * nx + R[1, 0] * ny + R[2, 0] * nz
    h2 = R[0, 1] * nx + R[1, 1] * ny + R[2, 1] * nz
    # Collective thrust: keep the vertical component m (a_z + g) with the present tilt.
    thrust = fz / max(R[2, 2], 0.5)

    # Gains scheduled on the sensed spin rate (linear interpolation in the table).
    r = y[E_R]
    r0 = sc[S_GRID]
    step = sc[S_GRID + 1] - r0
    fidx = min(max((r - r0) / step, 0.0), N_GRID - 1.000001)
    j = int(fidx)
    wgt = fidx - j
    pair24 = lost == 1 or lost == 3
    base = S_TABLE_24 if pair24 else S_TABLE_13
    if pair24:
        lo, hi = 1, 3
        tau = l * b * (rotor[3] * abs(rotor[3]) - rotor[1] * abs(rotor[1]))  # u2, Eq. (14)
    else:
        lo, hi = 0, 2
        tau = l * b * (rotor[2] * abs(rotor[2]) - rotor[0] * abs(rotor[0]))  # u3, Eq. (14)
    z = (y[E_P], y[E_Q], h1, h2, tau)  # deviation from the spinning hover
    tau_cmd = 0.0
    for k in range(N_Z):
        gk = (1.0 - wgt) * sc[base + j * N_Z + k] + wgt * sc[base + (j + 1) * N_Z + k]
        tau_cmd -= gk * z[k]
    # Recovery boost: more rotor momentum, more gyroscopic authority (see SpinConfig).
    rate = np.sqrt(y[E_P] * y[E_P] + y[E_Q] * y[E_Q])
    if rate > sc[S_BOOST_RATE] and st[SS_AGE] < sc[S_BOOST_TIME]:
        thrust = max(thrust, sc[S_BOOST] * 2.0 * b * mp[P_OMEGA_MAX] ** 2)
    # Pair allocation: T_lo + T_hi = thrust, l (T_hi - T_lo) = tau_cmd.
    t_hi = 0.5 * (thrust + tau_cmd / l)
    t_lo = 0.5 * (thrust - tau_cmd / l)
    omax = mp[P_OMEGA_MAX]
    for i in range(4):
        omega_out[i] = 0.0
    omega_out[hi] = min(omax, np.sqrt(max(t_hi, 0.0) / b))
    omega_out[lo] = min(omax, np.sqrt(max(t_lo, 0.0) / b))
