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

from functools import lru_cache
from typing import Annotated, Literal

import numpy as np
from pydantic import ValidationError

from .._jit import jit_inline
from .._schema import bounds, explain, frozen
from .vehicle import Vehicle

FT = 0.3048
# Wind speed at 20 ft [m/s] for the MIL-F-8785C turbulence levels.
TURBULENCE_W20 = {"none": 0.0, "light": 15 * 0.5144, "moderate": 30 * 0.5144,
                  "severe": 45 * 0.5144}
Turbulence = Literal["none", "light", "moderate", "severe"]
WindSpeed = Annotated[float, bounds(0.0, 30.0)]  # [m/s] beyond a quadrotor's flight envelope
Altitude = Annotated[float, bounds(0.1, 1000.0)]  # [m] of the Dryden low-altitude model

(W_MEAN_X, W_MEAN_Y, W_MEAN_Z, W_SIG_U, W_SIG_V, W_SIG_W, W_L_U, W_L_V, W_L_W, W_V) = range(10)
N_WIND = 10


@frozen
class WindConfig:
    """Mean wind of mean_speed_m_s towards mean_direction_rad (from +x, counter-clockwise),
    turbulence level ('none', 'light', 'moderate', 'severe') at altitude_m."""

    mean_speed_m_s: WindSpeed = 0.0
    mean_direction_rad: Annotated[float, bounds(-2 * np.pi, 2 * np.pi)] = 0.0
    turbulence: Turbulence = "none"
    altitude_m: Altitude = 1.0

    def intensities(self) -> tuple[float, float, float]:
        """Gust standard deviations (u, v, w) [m/s]."""
        h = self.altitude_m / FT
        sw = 0.1 * TURBULENCE_W20[self.turbulence]
        su = sw / (0.177 + 0.000823 * h) ** 0.4
        return su, su, sw

    def scale_lengths(self) -> tuple[float, float, float]:
        """Gust scale lengths (u, v, w) [m]."""
        h = self.altitude_m / FT
        lu = h / (0.177 + 0.000823 * h) ** 1.2
        return lu * FT, lu * FT, h * FT

    def pack(self) -> np.ndarray:
        su, sv, sw = self.intensities()
        lu, lv, lw = self.scale_lengths()
        c, s = np.cos(self.mean_direction_rad), np.sin(self.mean_direction_rad)
        v = self.mean_speed_m_s
        return np.array([v * c, v * s, 0.0, su, sv, sw, lu, lv, lw, max(v, 1.0)])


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


CUT_SIGMA = 3.0  # each factor's standard normal draw is cut at +-3


def scaled_inertia(nominal: Vehicle, fi: tuple[float, float, float]) -> Vehicle:
    """nominal with its principal moments times fi (products of inertia times their geometric
    mean), each moment held inside the triangle inequality (a rigid body)."""
    ix, iy, iz = (n * f for n, f in zip(nominal.inertia_kg_m2, fi, strict=True))
    ix, iy, iz = (min(ix, 0.999 * (iy + iz)), min(iy, 0.999 * (ix + iz)),
                  min(iz, 0.999 * (ix + iy)))
    scale = (fi[0] * fi[1] * fi[2]) ** (1 / 3)
    return nominal.with_(inertia_kg_m2=(ix, iy, iz), products_of_inertia_kg_m2=tuple(
        p * scale for p in nominal.products_of_inertia_kg_m2))


@frozen
class Uncertainty:
    """Relative standard deviations of the true vehicle's parameters about the model's.

    Each factor is 1 + spread xi, xi standard normal cut at +-CUT_SIGMA. Before sampling,
    `check(nominal)` makes sure every vehicle the spreads can produce is a valid one (its
    corners: heaviest with the weakest rotors, the inertia that breaks the triangle
    inequality most), so a campaign never meets a vehicle the model refuses.
    """

    mass: Annotated[float, bounds(0.0, 0.3)] = 0.0
    inertia: Annotated[float, bounds(0.0, 0.3)] = 0.0
    thrust_factor: Annotated[float, bounds(0.0, 0.3)] = 0.0
    drag_factor: Annotated[float, bounds(0.0, 0.3)] = 0.0
    motor_time_constant: Annotated[float, bounds(0.0, 0.3)] = 0.0

    def _vehicle(self, nominal: Vehicle, fm: float, fi: tuple[float, float, float],
                 fb: float, fd: float, ft: float) -> Vehicle:
        inertia = scaled_inertia(nominal, fi)
        rotors = tuple(r if r.thrust_coefficient is None and r.drag_torque_coefficient is None
                       else r.__class__(r.position_m, r.direction,
                                        None if r.thrust_coefficient is None
                                        else r.thrust_coefficient * fb,
                                        None if r.drag_torque_coefficient is None
                                        else r.drag_torque_coefficient * fd)
                       for r in nominal.rotors)
        down = nominal.motor_time_constant_down_s
        return inertia.with_(
            mass_kg=nominal.mass_kg * fm, thrust_coefficient=nominal.thrust_coefficient * fb,
            drag_torque_coefficient=nominal.drag_torque_coefficient * fd, rotors=rotors,
            motor_time_constant_s=nominal.motor_time_constant_s * ft,
            motor_time_constant_down_s=None if down is None else down * ft)

    def check(self, nominal: Vehicle) -> None:
        """ValueError naming the spread if a vehicle it can produce is not a valid vehicle."""
        _check(self, nominal)

    def sample(self, nominal: Vehicle, rng: np.random.Generator) -> Vehicle:
        """A true vehicle drawn about `nominal` from rng."""
        self.check(nominal)

        def f(spread: float) -> float:
            return 1.0 + spread * float(np.clip(rng.standard_normal(), -CUT_SIGMA, CUT_SIGMA))

        fi = (f(self.inertia), f(self.inertia), f(self.inertia))  # draw order kept across versions
        ft = f(self.motor_time_constant)
        fm = f(self.mass)
        fb = f(self.thrust_factor)
        fd = f(self.drag_factor)
        return self._vehicle(nominal, fm, fi, fb, fd, ft)


@lru_cache(maxsize=256)
def _check(u: Uncertainty, nominal: Vehicle) -> None:
    hi, lo = 1.0 + CUT_SIGMA * u.mass, 1.0 - CUT_SIGMA * u.thrust_factor
    ti = 1.0 + CUT_SIGMA * u.motor_time_constant
    spread = CUT_SIGMA * u.inertia
    for fi in ((1.0, 1.0, 1.0), (1.0 - spread, 1.0 - spread, 1.0 + spread)):
        try:
            u._vehicle(nominal, hi, fi, lo, 1.0 + CUT_SIGMA * u.drag_factor, ti)
        except ValidationError as e:
            raise ValueError(
                f"uncertainty (mass {u.mass:g}, thrust_factor {u.thrust_factor:g}, inertia "
                f"{u.inertia:g}) can make vehicle {nominal.name!r} invalid at 3 sigma: "
                f"{explain(e)}") from None
