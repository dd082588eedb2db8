"""Residual-based fault detection (FDD) and isolation (FDI) of Sec. 3.1.

r1 = phi - phi_ob, r2 = theta - theta_ob. Fault when either leaves
[-sigma, sigma] for `persistence` consecutive samples (1 = the paper's
rule). Isolation (Sec. 3.1):
    motor 1: r2 >  sigma_theta and |r1| < |r2|
    motor 2: r1 >  sigma_phi   and |r2| < |r1|
    motor 3: r2 < -sigma_theta and |r1| < |r2|
    motor 4: r1 < -sigma_phi   and |r2| < |r1|
Detection and isolation latch.

Beyond the paper (fault estimation): the lost fraction of each rotor's thrust is
estimated all the time from the innovation of the body-rate model (what the
commanded inputs do not explain), low-pass filtered over est_tau; at isolation
the estimate of the isolated rotor tells a partial loss from a complete one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, jit_inline
from .params import P_B, P_IX, P_IY, P_L

D_SIGMA_PHI, D_SIGMA_THETA, D_PERSIST, D_ENABLED, D_EST_TAU, D_CONFIRM = range(6)
N_DETECTOR = 6
# Detector state: consecutive count, detected (0/1), detection time, isolated motor
# (0 none), lost-thrust estimates of rotors 1-4, estimate of the isolated rotor at
# isolation.
DS_COUNT, DS_DETECTED, DS_TIME, DS_MOTOR, DS_EST, DS_SEVERITY = 0, 1, 2, 3, 4, 8
N_DET_STATE = 9


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds [rad] on r1 and r2, persistence [samples], the time constant
    est_tau [s] of the lost-thrust estimate, and confirm: 0 = the paper's rule;
    > 0 = a fault is declared only when the candidate rotor's estimated lost
    fraction is at least this (rejects residuals from model mismatch in hard
    manoeuvres)."""

    sigma_phi: float = 0.02
    sigma_theta: float = 0.02
    persistence: int = 1
    enabled: bool = True
    est_tau: float = 0.01
    confirm: float = 0.0

    def __post_init__(self) -> None:
        for name in ("sigma_phi", "sigma_theta"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"threshold {name} must be > 0 rad, got {v!r}")
        if int(self.persistence) != self.persistence or self.persistence < 1:
            raise ValueError(f"persistence must be an integer >= 1, got {self.persistence!r}")
        if not (np.isfinite(self.est_tau) and self.est_tau > 0):
            raise ValueError(f"est_tau must be > 0 s, got {self.est_tau!r}")
        if not 0.0 <= self.confirm <= 1.0:
            raise ValueError(f"confirm must be in [0, 1], got {self.confirm!r}")

    def pack(self) -> np.ndarray:
        return np.array(
            [self.sigma_phi, self.sigma_theta, float(self.persistence), float(self.enabled),
             self.est_tau, self.confirm]
        )


@jit
def isolate(r1, r2, sp, st):
    """Isolation rules of Sec. 3.1: motor 1-4, or 0 if no rule holds."""
    if r2 > st and abs(r1) < abs(r2):
        return 1
    if r1 > sp and abs(r2) < abs(r1):
        return 2
    if r2 < -st and abs(r1) < abs(r2):
        return 3
    if r1 < -sp and abs(r2) < abs(r1):
        return 4
    return 0


@jit
def estimate_loss(ds, innov, rotor, mp, dc, dt):
    """Update the lost-thrust fractions of rotors 1-4 from the rate innovation.

    innov: measured minus modelled (p', q', r') [rad/s^2]; rotor: modelled rotor
    speeds [rad/s]. Losing a fraction s of rotor k's thrust T_k adds to Eq. (14):
    motor 1: +l s T1 to u3, motor 2: +l s T2 to u2, motor 3: -l s T3 to u3,
    motor 4: -l s T4 to u2.
    """
    l, b = mp[P_L], mp[P_B]
    a = dt / (dc[D_EST_TAU] + dt)
    for k in range(4):
        thrust = b * rotor[k] * abs(rotor[k])
        if thrust <= 1e-9:
            continue
        if k == 0:
            s = mp[P_IY] * innov[1] / (l * thrust)
        elif k == 1:
            s = mp[P_IX] * innov[0] / (l * thrust)
        elif k == 2:
            s = -mp[P_IY] * innov[1] / (l * thrust)
        else:
            s = -mp[P_IX] * innov[0] / (l * thrust)
        ds[DS_EST + k] += a * (s - ds[DS_EST + k])


@jit_inline
def detector_step(ds, r1, r2, t, dc):
    """Update detector state ds with residuals r1, r2 [rad] at time t [s]."""
    if dc[D_ENABLED] < 0.5:
        return
    sp, st = dc[D_SIGMA_PHI], dc[D_SIGMA_THETA]
    outside = not (-sp <= r1 <= sp and -st <= r2 <= st)
    if ds[DS_DETECTED] < 0.5:
        if outside:
            ds[DS_COUNT] += 1.0
            if ds[DS_COUNT] >= dc[D_PERSIST]:
                k = isolate(r1, r2, sp, st)
                confirmed = dc[D_CONFIRM] <= 0.0 or (k > 0 and ds[DS_EST + k - 1] >= dc[D_CONFIRM])
                if confirmed:
                    ds[DS_DETECTED] = 1.0
                    ds[DS_TIME] = t
        else:
            ds[DS_COUNT] = 0.0
    if ds[DS_DETECTED] > 0.5 and ds[DS_MOTOR] < 0.5 and outside:
        k = isolate(r1, r2, sp, st)
        ds[DS_MOTOR] = float(k)
        if k > 0:
            ds[DS_SEVERITY] = min(1.0, max(0.0, ds[DS_EST + k - 1]))
