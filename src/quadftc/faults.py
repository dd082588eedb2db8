"""Actuator faults: complete or partial loss of one rotor at a given time.

Ground truth of the fault goes only to the plant and the log; detector and
controllers never receive it (the simulation loop enforces this).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit_inline

F_MOTOR, F_TIME, F_SEVERITY = range(3)
N_FAULT = 3


@dataclass(frozen=True)
class Fault:
    """Loss of effectiveness of rotor ``motor`` (1-4; 0 = healthy flight).

    time [s] at which it starts; severity in [0, 1]: 1 = complete loss
    (thrust, drag torque and rotor momentum gone), 0.5 = half of each left.
    """

    motor: int = 0
    time: float = 22.0
    severity: float = 1.0

    def __post_init__(self) -> None:
        if self.motor not in (0, 1, 2, 3, 4):
            raise ValueError(f"fault motor must be 0 (none) or 1-4, got {self.motor!r}")
        if not (np.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"fault time must be >= 0 s, got {self.time!r}")
        if not (0.0 <= self.severity <= 1.0):
            raise ValueError(f"fault severity must be in [0, 1], got {self.severity!r}")

    def pack(self) -> np.ndarray:
        return np.array([self.motor, self.time, self.severity], dtype=np.float64)


NO_FAULT = Fault(motor=0)


@jit_inline
def effectiveness(fault, t, eff):
    """Rotor effectiveness at time t [s], written into eff (4)."""
    for i in range(4):
        eff[i] = 1.0
    k = int(fault[F_MOTOR])
    if k > 0 and t >= fault[F_TIME] - 1e-9:
        eff[k - 1] = 1.0 - fault[F_SEVERITY]
