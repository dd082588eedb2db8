"""Residual-based fault detection (FDD) and isolation (FDI) of Sec. 3.1.

r1 = phi - phi_ob, r2 = theta - theta_ob. Fault when either leaves
[-sigma, sigma] for `persistence` consecutive samples (1 = the paper's
rule). Isolation (Sec. 3.1):
    motor 1: r2 >  sigma_theta and |r1| < |r2|
    motor 2: r1 >  sigma_phi   and |r2| < |r1|
    motor 3: r2 < -sigma_theta and |r1| < |r2|
    motor 4: r1 < -sigma_phi   and |r2| < |r1|
Detection and isolation latch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, jit_inline

D_SIGMA_PHI, D_SIGMA_THETA, D_PERSIST, D_ENABLED = range(4)
N_DETECTOR = 4
# Detector state: consecutive count, detected (0/1), detection time, isolated motor (0 none).
DS_COUNT, DS_DETECTED, DS_TIME, DS_MOTOR = range(4)
N_DET_STATE = 4


@dataclass(frozen=True)
class DetectorConfig:
    """Thresholds [rad] on r1 and r2, and persistence [samples]."""

    sigma_phi: float = 0.02
    sigma_theta: float = 0.02
    persistence: int = 1
    enabled: bool = True

    def __post_init__(self) -> None:
        for name in ("sigma_phi", "sigma_theta"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"threshold {name} must be > 0 rad, got {v!r}")
        if int(self.persistence) != self.persistence or self.persistence < 1:
            raise ValueError(f"persistence must be an integer >= 1, got {self.persistence!r}")

    def pack(self) -> np.ndarray:
        return np.array(
            [self.sigma_phi, self.sigma_theta, float(self.persistence), float(self.enabled)]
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
                ds[DS_DETECTED] = 1.0
                ds[DS_TIME] = t
        else:
            ds[DS_COUNT] = 0.0
    if ds[DS_DETECTED] > 0.5 and ds[DS_MOTOR] < 0.5 and outside:
        ds[DS_MOTOR] = float(isolate(r1, r2, sp, st))
