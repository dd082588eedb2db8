"""What the observer and the controllers see: the Euler state of Eq. (16) with noise.

Angles get white noise (angle_noise [rad]), body rates white noise
(rate_noise [rad/s]) and then the gyro's range clip (gyro_range [rad/s]),
positions and body velocities white noise (pos_noise [m], vel_noise [m/s]).
Noise comes from the run's own numpy Generator (PCG64, seeded from the
scenario's seed), passed in explicitly: no global random state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, jit_inline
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
    quat_to_euler,
    rotation_matrix,
)

S_ANGLE, S_RATE, S_GYRO_RANGE, S_POS, S_VEL, S_GYRO_BIAS = range(6)
N_SENSOR = 6


@dataclass(frozen=True)
class SensorConfig:
    """Measurement noise std devs, gyro range and gyro bias.

    Units: rad, rad/s, deg/s, m, m/s; gyro_bias [rad/s] is the std of a constant
    bias per axis, drawn once per run.
    """

    angle_noise: float = 0.0
    rate_noise: float = 0.0
    gyro_range_deg_s: float = float("inf")
    pos_noise: float = 0.0
    vel_noise: float = 0.0
    gyro_bias: float = 0.0

    def __post_init__(self) -> None:
        for name in ("angle_noise", "rate_noise", "pos_noise", "vel_noise", "gyro_bias"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite value >= 0, got {v!r}")
        if not self.gyro_range_deg_s > 0:
            raise ValueError(f"gyro range must be > 0 deg/s, got {self.gyro_range_deg_s!r}")

    def pack(self) -> np.ndarray:
        return np.array(
            [self.angle_noise, self.rate_noise, np.deg2rad(self.gyro_range_deg_s),
             self.pos_noise, self.vel_noise, self.gyro_bias],
            dtype=np.float64,
        )


@jit
def wrap_angle(a):
    """Angle wrapped to (-pi, pi]."""
    return a - 2.0 * np.pi * np.floor((a + np.pi) / (2.0 * np.pi))


@jit_inline
def true_euler_state(x, R, out):
    """Noise-free Euler state (Eq. 16 order) of the plant state x."""
    rotation_matrix(x[6], x[7], x[8], x[9], R)
    vx, vy, vz = x[3], x[4], x[5]
    phi, theta, psi = quat_to_euler(x[6], x[7], x[8], x[9])
    out[E_X] = x[0]
    out[E_Y] = x[1]
    out[E_Z] = x[2]
    out[E_U] = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz  # V_B = R^T V_E, Eq. (10)
    out[E_V] = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
    out[E_W] = R[0, 2] * vx + R[1, 2] * vy + R[2, 2] * vz
    out[E_PHI] = phi
    out[E_THETA] = theta
    out[E_PSI] = psi
    out[E_P] = x[10]
    out[E_Q] = x[11]
    out[E_R] = x[12]


@jit
def sensor_init(sc, rng, bias):
    """Draw this run's constant gyro bias (3) [rad/s]."""
    for i in range(3):
        bias[i] = sc[S_GYRO_BIAS] * rng.standard_normal() if sc[S_GYRO_BIAS] > 0 else 0.0


@jit_inline
def measure(x, sc, R, out, rng, bias):
    """Sensed Euler state of plant state x with the noise of config sc, drawn from rng,
    and the gyro bias (3) [rad/s]."""
    true_euler_state(x, R, out)
    if sc[S_POS] > 0.0:
        for i in (E_X, E_Y, E_Z):
            out[i] += sc[S_POS] * rng.standard_normal()
    if sc[S_VEL] > 0.0:
        for i in (E_U, E_V, E_W):
            out[i] += sc[S_VEL] * rng.standard_normal()
    if sc[S_ANGLE] > 0.0:
        for i in (E_PHI, E_THETA, E_PSI):
            out[i] += sc[S_ANGLE] * rng.standard_normal()
        out[E_PSI] = wrap_angle(out[E_PSI])
    lim = sc[S_GYRO_RANGE]
    for j, i in enumerate((E_P, E_Q, E_R)):
        out[i] += bias[j]
        if sc[S_RATE] > 0.0:
            out[i] += sc[S_RATE] * rng.standard_normal()
        out[i] = min(lim, max(-lim, out[i]))
