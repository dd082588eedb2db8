"""Nonlinear observer of Sec. 3.1, Eq. (17)-(18), and a Luenberger-form variant.

Both observe the 12-state Euler model (Eq. 16). The input u is rebuilt from the rotor
speed commands through the motor model of Eq. (15) and the input map of Eq. (14) of the
vehicle's geometry with all rotors assumed healthy: the observer knows only what the
controller commanded.

Theorem 1 (literal): the diagonal gain of Eq. (18),
    L_ii = ([f(x) + G(x)u - f(x_ob) - G(x_ob)u]_i / e_i) + eta,
turns Eq. (17) into x_ob' = f(x) + G(x)u + eta (x - x_ob), which is what is integrated
(same thing, without the 0/0 at e_i = 0).
Luenberger: x_ob' = f(x_ob) + G(x_ob)u + L (x - x_ob) with constant L.
With limits on, the observed state is kept inside Table 2 ("observes the states within the
limitation as listed in Table 2").

Beside the state, the observer keeps the innovation of the body-rate model: the sensed
angular acceleration minus what the commanded inputs explain, from the rate rows of Eq. (8).
A lost rotor's torque shows there first; the detectors read it.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np

from .._jit import jit, jit_inline
from .._schema import Flag, bounds, frozen
from ..plant.model import (
    E_P,
    E_PHI,
    E_PSI,
    E_Q,
    E_R,
    E_THETA,
    N_ATT,
    NE,
    REST_SPEED,
    euler_f_plus_gu,
    euler_trig,
    inputs_of,
    motor_rate,
    rate_model,
    reaction_torque,
)
from ..plant.sensors import wrap_angle
from ..plant.vehicle import N_ROTORS, V_KM_DOWN, V_KM_UP

O_KIND, O_ETA, O_GAIN, O_LIMITS = range(4)
O_LIM0 = 4  # 12 Table 2 limits follow, Eq. (16) order
N_OBSERVER = O_LIM0 + NE
KINDS = {"theorem1": 0, "luenberger": 1}
KIND_THEOREM1 = KINDS["theorem1"]

# Observer state slots: x_ob (12), modelled rotor speeds (4), last measurement (12),
# motor-model decay factors over one tick (speeding up, slowing down), and the
# innovation of the body-rate model (measured minus modelled p', q', r' [rad/s^2]), rotor
# speeds at the end of the tick (4), the modelled angular acceleration of the tick (3), the
# last measurement's attitude trig (N_ATT, quadftc.plant.model.euler_trig) and x_ob's (N_ATT).
OS_X, OS_ROTOR, OS_Y, OS_DECAY, OS_INNOV, OS_ROTOR_END, OS_MODEL_ACC = 0, 12, 16, 28, 30, 33, 37
OS_ATT_Y = 40
OS_ATT_X = OS_ATT_Y + N_ATT
N_OBS_STATE = OS_ATT_X + N_ATT


@frozen
class StateLimits:
    """Table 2 limits of the observed state (non-faulty flight).

    Angles [rad], body velocities [m/s], body rates [rad/s].
    """

    phi: Annotated[float, bounds(gt=0.0, le=np.pi)] = np.pi / 6
    theta: Annotated[float, bounds(gt=0.0, le=np.pi / 2)] = np.pi / 6
    psi: Annotated[float, bounds(gt=0.0, le=np.pi)] = np.pi
    u: Annotated[float, bounds(gt=0.0, le=1e3)] = 16.0
    v: Annotated[float, bounds(gt=0.0, le=1e3)] = 16.0
    w: Annotated[float, bounds(gt=0.0, le=1e3)] = 8.0
    p: Annotated[float, bounds(gt=0.0, le=1e3)] = np.pi / 6
    q: Annotated[float, bounds(gt=0.0, le=1e3)] = np.pi / 6
    r: Annotated[float, bounds(gt=0.0, le=1e3)] = 5.0 * np.pi / 3

    def as_state_vector(self) -> np.ndarray:
        """Limits in the order of Eq. (16): (x,u,y,v,z,w,phi,p,theta,q,psi,r)."""
        inf = np.inf
        return np.array(
            [inf, self.u, inf, self.v, inf, self.w, self.phi, self.p, self.theta, self.q,
             self.psi, self.r],
            dtype=np.float64,
        )


TABLE2 = StateLimits()


@frozen
class ObserverConfig:
    """kind: 'theorem1' (Eq. 17-18) or 'luenberger'; eta [1/s] of Eq. (18); gain [1/s] of
    the Luenberger form; limits: keep x_ob inside Table 2. Gains are bounded by the 1 kHz
    step (forward Euler needs gain dt < 2)."""

    kind: Literal["theorem1", "luenberger"] = "theorem1"
    eta: Annotated[float, bounds(gt=0.0, le=1000.0)] = 10.0
    gain: Annotated[float, bounds(gt=0.0, le=1000.0)] = 10.0
    limits: Flag = True
    table2: StateLimits = TABLE2

    def pack(self) -> np.ndarray:
        head = np.array([KINDS[self.kind], self.eta, self.gain, float(self.limits)])
        return np.concatenate([head, self.table2.as_state_vector()])


@jit
def observer_init(y, omega0, vp, dt, ost):
    """Start the observer at the first measurement y with rotors at omega0 [rad/s]."""
    ost[OS_DECAY] = np.exp(-vp[V_KM_UP] * dt)
    ost[OS_DECAY + 1] = np.exp(-vp[V_KM_DOWN] * dt)
    for i in range(NE):
        ost[OS_X + i] = y[i]
        ost[OS_Y + i] = y[i]
    for i in range(N_ROTORS):
        ost[OS_ROTOR + i] = omega0[i]
    euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], ost[OS_ATT_Y:OS_ATT_Y + N_ATT])


@jit_inline
def _inputs(ost, k, omega_cmd, vp):
    """(u1..u4, Omega) of Eq. (14) and (9) at the modelled rotor speeds ost[k:k+4], with the
    reaction torque of their acceleration towards omega_cmd on u4."""
    u1, u2, u3, u4, om = inputs_of(ost[k], ost[k + 1], ost[k + 2], ost[k + 3], vp)
    u4 += reaction_torque(vp, motor_rate(ost[k], omega_cmd[0], vp),
                          motor_rate(ost[k + 1], omega_cmd[1], vp),
                          motor_rate(ost[k + 2], omega_cmd[2], vp),
                          motor_rate(ost[k + 3], omega_cmd[3], vp))
    return u1, u2, u3, u4, om


@jit_inline
def observer_step(ost, y_new, att_new, omega_cmd, vp, oc, dt):
    """Advance x_ob over one tick with the previous measurement and command.

    ost: observer state (N_OBS_STATE); y_new: measurement at the end of the tick, att_new
    its angles' trig (euler_trig; the loop computes it once for the controller as well);
    omega_cmd: clipped rotor speed commands of the tick [rad/s]; vp: model vehicle
    (packed); oc: packed ObserverConfig; dt [s].
    """
    k = OS_ROTOR
    u1, u2, u3, u4, om = _inputs(ost, k, omega_cmd, vp)  # Eq. (14), (9) with the reaction
    y = OS_Y
    if int(oc[O_KIND]) == KIND_THEOREM1:
        # Eq. (17) with the gain of Eq. (18): f and G at the measured state.
        fa = euler_f_plus_gu(ost, OS_Y, ost[OS_ATT_Y:OS_ATT_Y + N_ATT], u1, u2, u3, u4, om, vp)
        gain = oc[O_ETA]
    else:
        ax = ost[OS_ATT_X:OS_ATT_X + N_ATT]
        euler_trig(ost[OS_X + E_PHI], ost[OS_X + E_THETA], ost[OS_X + E_PSI], ax)
        fa = euler_f_plus_gu(ost, OS_X, ax, u1, u2, u3, u4, om, vp)
        gain = oc[O_GAIN]
    # Motor model, Eq. (15), integrated exactly over the tick (rotor speeds at its end).
    for i in range(N_ROTORS):
        j = OS_ROTOR_END + i
        decay = ost[OS_DECAY] if omega_cmd[i] >= ost[k + i] else ost[OS_DECAY + 1]
        ost[j] = omega_cmd[i] + (ost[k + i] - omega_cmd[i]) * decay
        if abs(ost[j]) < REST_SPEED:  # at rest (see quadftc.plant.model.REST_SPEED)
            ost[j] = 0.0
    # Innovation of the rate rows of Eq. (8) at the measured state, the inputs averaged over
    # the tick (trapezoid: the rotors change speed within it).
    v1, v2, v3, v4, om_end = _inputs(ost, OS_ROTOR_END, omega_cmd, vp)
    pr, qr, rr = ost[y + E_P], ost[y + E_Q], ost[y + E_R]
    fp, fq, fr = rate_model(pr, qr, rr, 0.5 * (u2 + v2), 0.5 * (u3 + v3), 0.5 * (u4 + v4),
                            0.5 * (om + om_end), vp)
    ost[OS_INNOV] = (y_new[E_P] - pr) / dt - fp
    ost[OS_INNOV + 1] = (y_new[E_Q] - qr) / dt - fq
    ost[OS_INNOV + 2] = (y_new[E_R] - rr) / dt - fr
    ost[OS_MODEL_ACC], ost[OS_MODEL_ACC + 1], ost[OS_MODEL_ACC + 2] = fp, fq, fr
    limits = oc[O_LIMITS] > 0.5
    for i in range(NE):
        e = ost[OS_Y + i] - ost[OS_X + i]
        if i == E_PSI:
            e = wrap_angle(e)
        xi = ost[OS_X + i] + dt * (fa[i] + gain * e)
        if i == E_PSI:
            xi = wrap_angle(xi)
        if limits:
            lim = oc[O_LIM0 + i]
            xi = min(lim, max(-lim, xi))
        ost[OS_X + i] = xi
        ost[OS_Y + i] = y_new[i]
    for i in range(N_ROTORS):
        ost[OS_ROTOR + i] = ost[OS_ROTOR_END + i]
    for i in range(N_ATT):
        ost[OS_ATT_Y + i] = att_new[i]
