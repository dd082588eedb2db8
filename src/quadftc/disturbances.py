"""Wind with gusts and per-run parameter uncertainty.

Wind (earth frame) = a mean wind plus gusts. Gusts follow the Dryden
form of MIL-F-8785C's low-altitude model, one first-order shaping filter per
axis (the longitudinal transfer function, sigma sqrt(2L/(pi V)) / (1 + (L/V) s),
applied to each axis with its own scale length and intensity), discretised
exactly: g(n+1) = a g(n) + sigma sqrt(1 - a^2) xi, a = exp(-V dt / L). Taylor's
frozen-turbulence speed V is the mean wind speed, at least 1 m/s (a hovering
vehicle has no airspeed of its own). Intensities and scale lengths at altitude h:
sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in ft), with W20 the wind
speed at 20 ft of the turbulence level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit_inline
from .params import QuadParams

FT = 0.3048
# Wind speed at 20 ft [m/s] for the MIL-F-8785C turbulence levels.
TURBULENCE_W20 = {"none": 0.0, "light": 15 * 0.5144, "moderate": 30 * 0.5144,
                  "severe": 45 * 0.5144}

(W_MEAN_X, W_MEAN_Y, W_MEAN_Z, W_SIG_U, W_SIG_V, W_SIG_W, W_L_U, W_L_V, W_L_W, W_V) = range(10)
N_WIND = 10


@dataclass(frozen=True)
class WindConfig:
    """mean_speed [m/s] towards mean_direction [rad] (from +x, counter-clockwise),
    turbulence level ('none', 'light', 'moderate', 'severe') at altitude [m]."""

    mean_speed: float = 0.0
    mean_direction: float = 0.0
    turbulence: str = "none"
    altitude: float = 1.0

    def __post_init__(self) -> None:
        if self.turbulence not in TURBULENCE_W20:
            raise ValueError(f"turbulence must be one of {list(TURBULENCE_W20)}, "
                             f"got {self.turbulence!r}")
        if not (np.isfinite(self.mean_speed) and self.mean_speed >= 0):
            raise ValueError(f"mean wind speed must be >= 0 m/s, got {self.mean_speed!r}")
        if not (np.isfinite(self.altitude) and self.altitude > 0):
            raise ValueError(f"altitude must be > 0 m, got {self.altitude!r}")

    def intensities(self) -> tuple[float, float, float]:
        """Gust standard deviations (u, v, w) [m/s]."""
        h = self.altitude / FT
        sw = 0.1 * TURBULENCE_W20[self.turbulence]
        su = sw / (0.177 + 0.000823 * h) ** 0.4
        return su, su, sw

    def scale_lengths(self) -> tuple[float, float, float]:
        """Gust scale lengths (u, v, w) [m]."""
        h = self.altitude / FT
        lu = h / (0.177 + 0.000823 * h) ** 1.2
        return lu * FT, lu * FT, h * FT

    def pack(self) -> np.ndarray:
        su, sv, sw = self.intensities()
        lu, lv, lw = self.scale_lengths()
        c, s = np.cos(self.mean_direction), np.sin(self.mean_direction)
        return np.array([self.mean_speed * c, self.mean_speed * s, 0.0, su, sv, sw, lu, lv, lw,
                         max(self.mean_speed, 1.0)])


NO_WIND = WindConfig()


@jit_inline
def wind_init(wc, gust, rng):
    """Gusts start from their stationary distribution."""
    for i in range(3):
        gust[i] = wc[W_SIG_U + i] * rng.standard_normal() if wc[W_SIG_U + i] > 0 else 0.0


@jit_inline
def wind_step(wc, gust, dt, rng, wind):
    """Advance the gusts over dt [s]; wind (earth frame) = mean + gusts, written into wind."""
    for i in range(3):
        sig = wc[W_SIG_U + i]
        if sig > 0.0:
            a = np.exp(-wc[W_V] * dt / wc[W_L_U + i])
            gust[i] = a * gust[i] + sig * np.sqrt(1.0 - a * a) * rng.standard_normal()
        wind[i] = wc[W_MEAN_X + i] + gust[i]


@dataclass(frozen=True)
class Uncertainty:
    """Relative standard deviations of the true vehicle's parameters about the model's."""

    mass: float = 0.0
    inertia: float = 0.0
    thrust_factor: float = 0.0
    drag_factor: float = 0.0
    motor_time_constant: float = 0.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (np.isfinite(v) and 0 <= v < 0.3):
                raise ValueError(f"uncertainty {k} must be in [0, 0.3), got {v!r}")

    def sample(self, nominal: QuadParams, rng: np.random.Generator) -> QuadParams:
        """A true vehicle: each factor times (1 + spread xi), xi standard normal cut at +-3."""

        def f(spread: float) -> float:
            return 1.0 + spread * float(np.clip(rng.standard_normal(), -3.0, 3.0))

        fi = [f(self.inertia) for _ in range(3)]
        ix, iy, iz = nominal.Ix * fi[0], nominal.Iy * fi[1], nominal.Iz * fi[2]
        iz = min(iz, 0.999 * (ix + iy))
        tau = f(self.motor_time_constant)
        return nominal.with_(m=nominal.m * f(self.mass), Ix=ix, Iy=iy, Iz=iz,
                             b=nominal.b * f(self.thrust_factor),
                             d=nominal.d * f(self.drag_factor),
                             Km=nominal.Km / tau, Km_down=nominal.Km_down / tau)
