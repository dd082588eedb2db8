"""Gains from a vehicle's parameters, by the rules of docs/gains.md.

The loops are designed in normalised units: the MSSC and the observer invert the vehicle's
own model (mass, inertia, mixer), so what is left to choose is how fast each loop may be,
and every loop is set relative to the slowest thing it commands, the motors. With
K_m = 1 / (the slower of the spin-up and spin-down time constants):

- rate surface (k2 of Eq. 25) at 3 K_m / 4 (the rate loop closed over first-order motors has
  damping 0.5 sqrt(K_m / k2): 0.58 here; at k2 = K_m, 0.5, the x450 departs at the paper
  path's velocity step), attitude surface (k1) at 3 k2 / 10, velocity (k4) at 2 k1 / 3 and
  position (k3) at k1 / 4: each loop three to four times slower than the one inside it;
- the derivatives of computed desired signals filtered at the motor bandwidth
  (deriv_tau = 1 / K_m), the boundary layer 0.05 (in the units of each surface);
- the observer's gain (Luenberger L, Theorem 1's eta) at K_m / 2;
- the spinning controller's LQR weights as they are: its inputs are thrust differences in
  units of m g, its states rates and angles;
- the rate detector's threshold from the gyro noise (rate_detector) and the partial-loss
  limit from the motors' headroom (partial_loss_limit).
The ratios between the loops are those of the report's robust MSSC on `physical` (k1 6,
k2 20, k3 1.5, k4 4, tau 0.05 s), found there; `physical_robust_mssc()` is that setting
(the rules with k2 = K_m).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._schema import replace
from ..fdi.detection import MAX_ONSET_SAMPLES, ONSET_Z, DetectorConfig
from ..fdi.observer import ObserverConfig
from ..plant.vehicle import N_ROTORS, Vehicle, preset
from .mssc import MSSCConfig
from .spinning import SpinConfig

RATE_OVER_MOTOR = (3, 4)  # k2 = 3 K_m / 4
ATTITUDE_OVER_RATE = (3, 10)  # k1 = 3 k2 / 10
VELOCITY_OVER_ATTITUDE = (2, 3)  # k4 = 2 k1 / 3
POSITION_OVER_ATTITUDE = (1, 4)  # k3 = k1 / 4
MOTOR_OVER_INCREMENTAL = 5  # the incremental form's low-pass at 1 / (5 K_m)
BOUNDARY = 0.05
OBSERVER_OVER_MOTOR = 2  # L = K_m / 2
REFERENCE_VEHICLE = "physical"  # where the spinning controller's weights were found
DEFAULT_OBSERVER = ObserverConfig()
DEFAULT_SPIN = SpinConfig()
HEADROOM = 0.9  # a re-weighted rotor may run up to this fraction of its maximum speed


RATE_TAU_S = 0.003  # rate detector: low-pass time constant of the innovation [s]
RATE_Z = 6.0  # threshold at this many noise standard deviations of the lost fraction
LOSS_FLOOR = 0.1  # ... and never below this lost fraction (model mismatch, docs/detection.md)


def rate_detector(v: Vehicle, gyro_noise_rad_s: float, dt: float,
                  base: DetectorConfig | None = None) -> DetectorConfig:
    """The rate detector for vehicle v, white gyro noise gyro_noise_rad_s [rad/s] and tick
    dt [s]: rate_tau = RATE_TAU_S, loss_threshold = max(LOSS_FLOOR, RATE_Z sigma_s), and
    onset_samples and onset_margin by their rules (below).

    sigma_s is the standard deviation of the lost fraction the noise alone gives: the
    differenced gyro noise, low-pass filtered with a = dt / (tau + dt), has the standard
    deviation sigma_a = (sigma / dt) a sqrt(2 / (2 - a)) [rad/s^2] on each axis; projected
    on rotor k's signature g_k it is sigma_a / (T_hover |g_k|) (the largest over rotors).
    """
    base = base or DetectorConfig(kind="rate")
    tau = RATE_TAU_S
    a = dt / (tau + dt)
    sigma_a = gyro_noise_rad_s / dt * a * np.sqrt(2.0 / (2.0 - a))
    g = np.linalg.norm(v.torque_per_thrust() @ np.linalg.inv(v.inertia_matrix).T, axis=1)
    hover = v.thrust_coefficients * v.hover_speeds**2
    sigma_s = float(np.max(sigma_a / (hover * g)))
    return replace(base, kind="rate", rate_tau=tau,
                   loss_threshold=float(min(1.0, max(LOSS_FLOOR, RATE_Z * sigma_s))),
                   onset_samples=onset_samples(v, gyro_noise_rad_s, dt),
                   onset_margin=onset_margin(v))


def onset_margin(v: Vehicle) -> float:
    """m = min(L, 1 - L) / 2: half the distance from the partial-loss limit L to the nearer
    end. The step (quadftc.fdi.detection) is known to m / ONSET_Z (onset_samples); the
    low-pass estimate overrides it only beyond m."""
    limit = partial_loss_limit(v)
    return 0.5 * min(limit, 1.0 - limit)


def onset_samples(v: Vehicle, gyro_noise_rad_s: float, dt: float) -> int:
    """Samples the onset mean needs before it counts (quadftc.fdi.detection): the fewest n
    whose noise sigma_n is at most the margin m / ONSET_Z, m half the distance from the
    partial-loss limit L to the nearer end, m = min(L, 1 - L) / 2. A complete loss then
    passes L, and a partial one below L - m stays below it, with ONSET_Z standard
    deviations to spare.

    The mean of n per-tick lost fractions is the rate change over n ticks: its noise is
    sigma_n = sqrt(2) sigma / (n dt a_k), a_k = T_hover |g_k,xy| the roll-pitch acceleration
    of the loss (Vehicle.loss_tilt_acceleration; the estimate projects on roll and pitch
    only), the largest over rotors. At most MAX_ONSET_SAMPLES.
    """
    a = min(v.loss_tilt_acceleration(k) for k in range(1, N_ROTORS + 1))
    sigma_1 = float(np.sqrt(2.0) * gyro_noise_rad_s / (dt * a))
    margin = onset_margin(v)
    if margin <= 0.0:
        return 0  # no partial mode to escalate from, or none to stay in
    n = np.ceil(ONSET_Z * sigma_1 / margin)
    return int(min(MAX_ONSET_SAMPLES, max(1, n)))  # a noise that needs more: as good as off


def partial_loss_limit(v: Vehicle) -> float:
    """The largest lost fraction s of one rotor's thrust that the re-weighted four-rotor
    allocation can carry: the rotor must still make its hover share at no more than
    HEADROOM of its maximum speed, (1 - s) b (HEADROOM O_max)^2 >= b O_hover^2, so
    s <= 1 - (O_hover / (HEADROOM O_max))^2 (the worst rotor; 0.665 for `physical`)."""
    ratio = float(np.max(v.hover_speeds)) / (HEADROOM * v.speed_max_rad_s)
    return float(max(0.0, 1.0 - ratio**2))  # at most 1: ratio is real


def motor_bandwidth(v: Vehicle) -> float:
    """K_m [1/s] of the slower motor direction (spin-up or spin-down)."""
    return min(v.km_up, v.km_down)


def _mssc(k2: float, tau: float, form: Literal["paper", "tracking"],
          accel_limit: tuple[float, float, float] = (0.0, 0.0, 0.0),
          k1_max: float = np.inf) -> MSSCConfig:
    k1 = min(ATTITUDE_OVER_RATE[0] * k2 / ATTITUDE_OVER_RATE[1], k1_max)
    return MSSCConfig(k1=k1, k2=k2, k3=POSITION_OVER_ATTITUDE[0] * k1 / POSITION_OVER_ATTITUDE[1],
                      k4=VELOCITY_OVER_ATTITUDE[0] * k1 / VELOCITY_OVER_ATTITUDE[1],
                      boundary=BOUNDARY, deriv_tau=tau, form=form, accel_limit=accel_limit)


def mssc_gains(v: Vehicle, form: Literal["paper", "tracking"] = "tracking") -> MSSCConfig:
    """The robust MSSC for vehicle v (filtered derivatives, boundary layer), gains from its
    motor bandwidth K_m, k1 at most attitude_gain_limit, the desired rates' derivative
    bounded by the angular acceleration its rotors give from the hover
    (Vehicle.hover_angular_acceleration); form 'tracking' (default) or 'paper'."""
    km = motor_bandwidth(v)
    a = v.hover_angular_acceleration
    return _mssc(RATE_OVER_MOTOR[0] * km / RATE_OVER_MOTOR[1], 1.0 / km, form,
                 (float(a[0]), float(a[1]), float(a[2])), attitude_gain_limit(v))


def attitude_gain_limit(v: Vehicle) -> float:
    """The largest k1 [1/s] whose exponential answer to a tilt error of v.tilt_max_deg
    decelerates at most as fast as the rotors can turn the body from the hover: k1^2
    theta_max <= min(a_x, a_y), a = Vehicle.hover_angular_acceleration."""
    a = v.hover_angular_acceleration
    return float(np.sqrt(min(a[0], a[1]) / np.radians(v.tilt_max_deg)))


def physical_robust_mssc() -> MSSCConfig:
    """The report's robust MSSC on `physical`: the loop ratios above with k2 = K_m = 20 1/s."""
    km = motor_bandwidth(preset(REFERENCE_VEHICLE))
    return _mssc(km, 1.0 / km, "paper")


PAPER_VEHICLES = ("paper", "physical")  # where the report's settings were found


def _is_paper_vehicle(v: Vehicle) -> bool:
    return any(v == preset(name) for name in PAPER_VEHICLES)


def incremental_tau(v: Vehicle) -> float:
    """The incremental form's low-pass [s] on vehicle v: 1 / (5 K_m), a fifth of the slower
    motor time constant (the disturbance it rejects reaches the body through the motors)."""
    return 1.0 / (MOTOR_OVER_INCREMENTAL * motor_bandwidth(v))


def mssc_for(v: Vehicle, robust: bool) -> MSSCConfig:
    """The MSSC a run, a campaign or an environment flies on vehicle v: on `paper` Table 2's
    gains, or the robust MSSC of the fault-tolerance study when robust; on `physical` that
    robust MSSC always (Table 2's gains flip the healthy `physical` at the paper path's
    corner, 10.8 s); on any other vehicle the rule of mssc_gains (always robust). robust
    (the fault-tolerance study's nominal loop) adds the incremental form at incremental_tau
    (docs/gains.md)."""
    if v == preset("paper"):
        base = physical_robust_mssc() if robust else MSSCConfig()
    elif v == preset("physical"):
        base = physical_robust_mssc()
    else:
        base = mssc_gains(v)
    return replace(base, incremental_tau=incremental_tau(v)) if robust else base


def observer_for(v: Vehicle, base: ObserverConfig) -> ObserverConfig:
    """base on the paper's two vehicles (the report's gain 10 1/s); observer_gains elsewhere."""
    return base if _is_paper_vehicle(v) else observer_gains(v, base)


def detector_for(v: Vehicle, kind: Literal["paper", "rate"], gyro_noise_rad_s: float,
                 dt: float, base: DetectorConfig) -> DetectorConfig:
    """base for the paper's detector; the rule of rate_detector for the rate detector (base's
    persistence and est_tau kept)."""
    if kind == "paper":
        return base
    return rate_detector(v, gyro_noise_rad_s, dt, replace(base, kind="rate"))


def observer_gains(v: Vehicle, base: ObserverConfig = DEFAULT_OBSERVER) -> ObserverConfig:
    """base with its gain and eta at K_m / 2 of vehicle v."""
    g = motor_bandwidth(v) / OBSERVER_OVER_MOTOR
    return replace(base, gain=g, eta=g)


def spin_gains(v: Vehicle, base: SpinConfig = DEFAULT_SPIN) -> SpinConfig:
    """The spinning controller for vehicle v: its LQR inputs are thrust differences in units
    of m g and its states rates and angles, so base's weights carry over unchanged; the
    relaxed hover, the opposite rotor's share and the gain tables come from v's geometry
    (quadftc.control.spinning.recovery_plan)."""
    del v
    return base
