"""Nonlinear observer of Sec. 3.1, Eq. (17)-(18), and a Luenberger-form variant.

Both observe the 12-state Euler model (Eq. 16). The input u is rebuilt from
the rotor speed commands through the motor model of Eq. (15) and the input
map of Eq. (14) with all rotors assumed healthy: the observer knows only what
the controller commanded.

Theorem 1 (literal): the diagonal gain of Eq. (18),
    L_ii = ([f(x) + G(x)u - f(x_ob) - G(x_ob)u]_i / e_i) + eta,
turns Eq. (17) into x_ob' = f(x) + G(x)u + eta (x - x_ob), which is what is
integrated (same thing, without the 0/0 at e_i = 0).
Luenberger: x_ob' = f(x_ob) + G(x_ob)u + L (x - x_ob) with constant L.
With limits on, the observed state is kept inside Table 2 ("observes the
states within the limitation as listed in Table 2").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, jit_inline
from .model import E_P, E_PSI, E_Q, E_R, NE, euler_f_plus_gu, inputs_of, rate_model
from .params import P_KM, P_KM_DOWN, TABLE2, StateLimits
from .sensors import wrap_angle

O_KIND, O_ETA, O_GAIN, O_LIMITS = range(4)
O_LIM0 = 4  # 12 Table 2 limits follow, Eq. (16) order
N_OBSERVER = O_LIM0 + NE
KINDS = {"theorem1": 0, "luenberger": 1}

# Observer state slots: x_ob (12), modelled rotor speeds (4), last measurement (12),
# motor-model decay factors over one tick (speeding up, slowing down), and the
# innovation of the body-rate model (measured minus modelled p', q', r' [rad/s^2]).
OS_X, OS_ROTOR, OS_Y, OS_DECAY, OS_INNOV = 0, 12, 16, 28, 30
N_OBS_STATE = 33


@dataclass(frozen=True)
class ObserverConfig:
    """kind: 'theorem1' (Eq. 17-18) or 'luenberger'; eta [1/s] of Eq. (18);
    gain [1/s] of the Luenberger form; limits: keep x_ob inside Table 2."""

    kind: str = "theorem1"
    eta: float = 10.0
    gain: float = 10.0
    limits: bool = True
    table2: StateLimits = TABLE2

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"observer must be one of {sorted(KINDS)}, got {self.kind!r}")
        if not self.eta > 0:
            raise ValueError(f"observer eta must be > 0, got {self.eta!r}")
        if not self.gain > 0:
            raise ValueError(f"observer gain must be > 0, got {self.gain!r}")

    def pack(self) -> np.ndarray:
        head = np.array([KINDS[self.kind], self.eta, self.gain, float(self.limits)])
        return np.concatenate([head, self.table2.as_state_vector()])


@jit
def observer_init(y, omega0, mp, dt, ost):
    """Start the observer at the first measurement y with rotors at omega0 [rad/s]."""
    ost[OS_DECAY] = np.exp(-mp[P_KM] * dt)
    ost[OS_DECAY + 1] = np.exp(-mp[P_KM_DOWN] * dt)
    for i in range(NE):
        ost[OS_X + i] = y[i]
        ost[OS_Y + i] = y[i]
    for i in range(4):
        ost[OS_ROTOR + i] = omega0[i]


@jit_inline
def observer_step(ost, y_new, omega_cmd, mp, oc, dt):
    """Advance x_ob over one tick with the previous measurement and command.

    ost: observer state (N_OBS_STATE); y_new: measurement at the end of the
    tick; omega_cmd: clipped rotor speed commands of the tick [rad/s]; mp:
    model parameters; oc: packed ObserverConfig; dt [s].
    """
    k = OS_ROTOR
    u1, u2, u3, u4, om = inputs_of(ost[k], ost[k + 1], ost[k + 2], ost[k + 3], mp)  # Eq. (14), (9)
    if int(oc[O_KIND]) == 0:
        # Eq. (17) with the gain of Eq. (18): f and G at the measured state.
        fa = euler_f_plus_gu(ost, OS_Y, u1, u2, u3, u4, om, mp)
        gain = oc[O_ETA]
    else:
        fa = euler_f_plus_gu(ost, OS_X, u1, u2, u3, u4, om, mp)
        gain = oc[O_GAIN]
    # Innovation of the rate rows of Eq. (8) at the measured state: what the
    # commanded inputs do not explain (a rotor's lost torque shows here).
    fp, fq, fr = rate_model(ost, OS_Y, u2, u3, u4, om, mp)
    ost[OS_INNOV] = (y_new[E_P] - ost[OS_Y + E_P]) / dt - fp
    ost[OS_INNOV + 1] = (y_new[E_Q] - ost[OS_Y + E_Q]) / dt - fq
    ost[OS_INNOV + 2] = (y_new[E_R] - ost[OS_Y + E_R]) / dt - fr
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
    # Motor model, Eq. (15), integrated exactly over the tick.
    for i in range(4):
        k = OS_ROTOR + i
        decay = ost[OS_DECAY] if omega_cmd[i] >= ost[k] else ost[OS_DECAY + 1]
        ost[k] = omega_cmd[i] + (ost[k] - omega_cmd[i]) * decay
