"""The PID fail-safe of ref. [8] (Gomes & The 2015), for any geometry.

Cascaded PID (position -> desired tilt -> attitude PD -> torques; yaw PD) in healthy flight.
After isolation of rotor k the fail-safe switches rotor k and its opposite off and, with the
pair left, holds altitude and the one attitude angle that pair can act on (about the pair's
torque axis: roll for pair 2-4 and pitch for pair 1-3 on '+'); position and yaw are given up.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from .._jit import jit
from .._schema import bounds, frozen
from ..paths.evaluate import REF_POS, REF_YAW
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
    matrices_of,
    to_earth,
)
from ..plant.sensors import wrap_angle
from ..plant.vehicle import V_G, V_I, V_M, V_OMAX
from .allocation import allocate_pair, pair_axis, remaining_pair
from .mssc import desired_rate

(C_KP_XY, C_KD_XY, C_KI_XY, C_KP_Z, C_KD_Z, C_KI_Z, C_KP_ATT, C_KD_ATT, C_KP_YAW, C_KD_YAW,
 C_TILT) = range(11)
N_PID = 11
PS_INIT, PS_PD, PS_INT = 0, 1, 4  # state: started, previous desired position (3), integrators (3)
N_PID_STATE = 7
INT_LIMIT = 2.0  # [m s] anti-windup clamp of the position integrators
MIN_TILT_COS = 0.5  # the collective thrust's tilt compensation stops at 60 deg

Gain = Annotated[float, bounds(0.0, 1e4)]


@frozen
class PIDConfig:
    """Cascaded PID of the fail-safe strategy of ref. [8] (Gomes & The 2015).

    Position PID gains per axis group [1/s^2, 1/s, 1/s^3]; attitude PD gains [1/s^2, 1/s];
    tilt [rad] limit of the desired angles.
    """

    kp_xy: Gain = 2.0
    kd_xy: Gain = 2.5
    ki_xy: Gain = 0.2
    kp_z: Gain = 4.0
    kd_z: Gain = 3.0
    ki_z: Gain = 1.0
    kp_att: Gain = 100.0
    kd_att: Gain = 20.0
    kp_yaw: Gain = 4.0
    kd_yaw: Gain = 4.0
    tilt: Annotated[float, bounds(0.0, np.pi / 2)] = np.pi / 6

    def pack(self) -> np.ndarray:
        return np.array([self.kp_xy, self.kd_xy, self.ki_xy, self.kp_z, self.kd_z, self.ki_z,
                         self.kp_att, self.kd_att, self.kp_yaw, self.kd_yaw, self.tilt],
                        dtype=np.float64)


@jit
def pid_control(y, att, ref, mode, vp, cc, cs, dt, R, W, omega_out, u):
    """PID of ref. [8]. Writes inputs u (mode 0) or, after isolation of rotor `mode`, the
    pair's rotor commands into omega_out. att: y's attitude trig
    (quadftc.plant.model.euler_trig)."""
    m, g = vp[V_M], vp[V_G]
    first = cs[PS_INIT] < 0.5
    cs[PS_INIT] = 1.0
    phi, theta, psi = y[E_PHI], y[E_THETA], y[E_PSI]
    sf, cf, st, ct = matrices_of(att, R, W)  # Eq. (12)-(13)
    vel = to_earth(R, y[E_U], y[E_V], y[E_W])
    pos = (y[E_X], y[E_Y], y[E_Z])
    a0, a1, a2 = 0.0, 0.0, 0.0
    for i in range(3):
        _, pdd = desired_rate(cs, PS_PD + i, ref[REF_POS + i], 0.0, dt, first)
        e = ref[REF_POS + i] - pos[i]
        ed = pdd - vel[i]
        if i < 2:
            kp, kd, ki = cc[C_KP_XY], cc[C_KD_XY], cc[C_KI_XY]
        else:
            kp, kd, ki = cc[C_KP_Z], cc[C_KD_Z], cc[C_KI_Z]
        cs[PS_INT + i] = min(INT_LIMIT, max(-INT_LIMIT, cs[PS_INT + i] + dt * e))
        a = kp * e + kd * ed + ki * cs[PS_INT + i]
        if i == 0:
            a0 = a
        elif i == 1:
            a1 = a
        else:
            a2 = a
    u1 = m * (g + a2) / max(MIN_TILT_COS, cf * ct)
    kpa, kda = cc[C_KP_ATT], cc[C_KD_ATT]
    j = V_I
    if mode == 0:
        lim = cc[C_TILT]
        cp, sp = np.cos(psi), np.sin(psi)
        theta_d = min(lim, max(-lim, (a0 * cp + a1 * sp) / g))
        phi_d = min(lim, max(-lim, (a0 * sp - a1 * cp) / g))
        ap = kpa * (phi_d - phi) - kda * y[E_P]
        aq = kpa * (theta_d - theta) - kda * y[E_Q]
        ar = cc[C_KP_YAW] * wrap_angle(ref[REF_YAW] - psi) - cc[C_KD_YAW] * y[E_R]
        u[0] = u1
        u[1] = vp[j] * ap + vp[j + 1] * aq + vp[j + 2] * ar
        u[2] = vp[j + 3] * ap + vp[j + 4] * aq + vp[j + 5] * ar
        u[3] = vp[j + 6] * ap + vp[j + 7] * aq + vp[j + 8] * ar
        return
    # The pair's one angle: about its torque axis e (small angles: e_x phi + e_y theta).
    a, b = remaining_pair(vp, mode)
    ex, ey = pair_axis(vp, a, b)
    inertia = (ex * (vp[j] * ex + vp[j + 1] * ey) + ey * (vp[j + 3] * ex + vp[j + 4] * ey))
    angle = ex * phi + ey * theta
    rate = ex * y[E_P] + ey * y[E_Q]
    u_axis = inertia * (kpa * (0.0 - angle) - kda * rate)
    allocate_pair(vp, mode, u1, u_axis, vp[V_OMAX], omega_out)
