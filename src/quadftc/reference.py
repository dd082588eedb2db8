"""Reference paths: the desired position (x_d, y_d, z_d) [m] at time t [s]."""

from __future__ import annotations

import numpy as np

from ._jit import jit

PATHS = {"paper": 0, "hover": 1}


@jit
def reference(kind, t):
    """Desired position at t.

    kind 0, the paper's path (Sec. IV): climb z_d = t/10 for t < 10, then
    z_d = 1 and the circle x_d = 1 - cos(2 pi (t-10)/40), y_d = sin(2 pi (t-10)/40).
    kind 1, hover: the same climb, then hold (0, 0, 1).
    """
    if t < 10.0:
        return 0.0, 0.0, t / 10.0
    if kind == 1:
        return 0.0, 0.0, 1.0
    a = 2.0 * np.pi * (t - 10.0) / 40.0
    return 1.0 - np.cos(a), np.sin(a), 1.0
