"""A quadrotor described by its geometry: rotor positions, senses of rotation, coefficients.

Body frame: x forward, y left, z up along the thrust (the paper's frames, docs/vehicles.md).
Rotor i sits at (x_i, y_i) in the body x-y plane and turns counter-clockwise ("ccw",
angular velocity along +z, sense s_i = +1) or clockwise ("cw", s_i = -1) seen from above.
With S_i = O_i |O_i| (signed squared speed), rotor i gives thrust b_i S_i along +z and
the torque (y_i b_i S_i, -x_i b_i S_i, -s_i d_i S_i): Eq. (14) of the paper is the '+'
case (M1 +x ccw, M2 -y cw, M3 -x ccw, M4 +y cw). Everything the loop needs from the
geometry (mixer, its inverse, the fault-tolerant allocations of Eq. 33-35, hover speeds,
opposite rotors, torque signatures) is computed here once per vehicle and packed into
the flat array the compiled core reads (slots V_*).
"""

from __future__ import annotations

import math
import tomllib
import warnings
from functools import cache, lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np

from .._schema import (
    Flag,
    InputError,
    PhysicsWarning,
    bounds,
    frozen,
    near_hint,
    replace,
    validate,
)

N_ROTORS = 4
TRIANGLE_WARN = 0.05  # measured inertia may break the triangle inequality by this much
HOVER_MARGIN = 1.1  # the rotors must give at least 1.1 m g (thrust-to-weight)
TIP_LATENCY_S = 0.1  # the latency the reports give a loss's tip-over for [s]

Direction = Literal["ccw", "cw"]
SENSE = {"ccw": 1.0, "cw": -1.0}

Coordinate = Annotated[float, bounds(-10.0, 10.0)]
Moment = Annotated[float, bounds(gt=0.0, le=1e3)]
Drag = Annotated[float, bounds(0.0, 1e3)]
Product = Annotated[float, bounds(-1e3, 1e3)]
Positive3 = tuple[Moment, Moment, Moment]
Drag3 = tuple[Drag, Drag, Drag]
Product3 = tuple[Product, Product, Product]


@frozen
class Rotor:
    """One rotor: position (x, y) [m] in the body x-y plane (x forward, y left), sense of
    rotation seen from above, and optional coefficients of its own (else the vehicle's):
    thrust [N/(rad/s)^2], drag torque [N m/(rad/s)^2]."""

    position_m: tuple[Coordinate, Coordinate]
    direction: Direction
    thrust_coefficient: Annotated[float, bounds(gt=0.0, le=1.0)] | None = None
    drag_torque_coefficient: Annotated[float, bounds(0.0, 1.0)] | None = None

    @property
    def sense(self) -> float:
        return SENSE[self.direction]


@frozen
class ThrottleMap:
    """Throttle to rotor speed, for log replay: sigma = (pwm - pwm_min) / (pwm_max - pwm_min),
    omega = slope sigma + offset [rad/s] for sigma >= dead_zone, else 0 (motor stopped).
    thrust_model_factor: PX4's THR_MDL_FAC, how its normalised motor commands
    (actuator_motors) become the output signal sigma."""

    slope_rad_s: Annotated[float, bounds(gt=0.0, le=1e5)]
    offset_rad_s: Annotated[float, bounds(-1e4, 1e4)] = 0.0
    dead_zone: Annotated[float, bounds(0.0, 0.99)] = 0.0
    pwm_min: Annotated[float, bounds(0.0, 1e5)] = 1000.0
    pwm_max: Annotated[float, bounds(0.0, 1e5)] = 2000.0
    thrust_model_factor: Annotated[float, bounds(0.0, 1.0)] = 0.0

    def __post_init__(self) -> None:
        if not self.pwm_max > self.pwm_min:
            raise ValueError(f"throttle_map.pwm_max = {self.pwm_max!r} must exceed "
                             f"pwm_min = {self.pwm_min!r}")

    def speed(self, pwm: np.ndarray) -> np.ndarray:
        """Rotor speed [rad/s] for PWM values (array)."""
        sigma = (np.asarray(pwm, dtype=float) - self.pwm_min) / (self.pwm_max - self.pwm_min)
        return self._speed_of_signal(sigma)

    def _speed_of_signal(self, sigma: np.ndarray) -> np.ndarray:
        return np.where(sigma >= self.dead_zone, self.slope_rad_s * sigma + self.offset_rad_s,
                        0.0)

    def signal_of_control(self, control: np.ndarray) -> np.ndarray:
        """PX4's output signal sigma (0-1) for normalised motor commands c (actuator_motors,
        clipped to 0-1): the inverse of its thrust model c = k sigma^2 + (1 - k) sigma,
        k = thrust_model_factor, taken as 2 c / (1 - k + sqrt((1 - k)^2 + 4 k c))."""
        c = np.clip(np.asarray(control, dtype=float), 0.0, 1.0)
        b = 1.0 - self.thrust_model_factor
        den = b + np.sqrt(b * b + 4.0 * self.thrust_model_factor * c)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0.0, 2.0 * c / den, 0.0)  # den 0: k = 1 and c = 0

    def speed_of_control(self, control: np.ndarray) -> np.ndarray:
        """Rotor speed [rad/s] for normalised motor commands (actuator_motors); NaN, PX4's
        value for a motor stopped or disarmed, is 0."""
        c = np.asarray(control, dtype=float)
        speed = self._speed_of_signal(self.signal_of_control(np.nan_to_num(c, nan=0.0)))
        return np.where(np.isnan(c), 0.0, speed)


@frozen
class Vehicle:
    """A quadrotor: body, four rotors, motors. Units in the field names; see docs/vehicles.md.

    Drag: translational, per body axis, on the velocity relative to the air [N s/m];
    rotational, per body axis, linear [N m s] and quadratic [N m s^2] in the body rate.
    rotor_inertia_kg_m2 is J_tp of Eq. (8) (rotor and motor bell). gyroscopic: the rotor
    momentum term of Eq. (8); rotor_reaction_torque: the torque J_r dO/dt that speeding a
    rotor up puts on the body (the paper omits it). tilt_max_deg: the largest tilt a path
    may ask for (paths are checked before flying).
    """

    name: str
    mass_kg: Annotated[float, bounds(gt=0.0, le=200.0)]
    inertia_kg_m2: Positive3
    thrust_coefficient: Annotated[float, bounds(gt=0.0, le=1.0)]
    drag_torque_coefficient: Annotated[float, bounds(0.0, 1.0)]
    rotor_inertia_kg_m2: Annotated[float, bounds(0.0, 1.0)]
    motor_time_constant_s: Annotated[float, bounds(1e-3, 2.0)]
    speed_max_rad_s: Annotated[float, bounds(gt=0.0, le=2e4)]
    rotors: tuple[Rotor, Rotor, Rotor, Rotor]
    products_of_inertia_kg_m2: Product3 = (0.0, 0.0, 0.0)  # (Ixy, Ixz, Iyz)
    motor_time_constant_down_s: Annotated[float, bounds(1e-3, 2.0)] | None = None
    speed_min_rad_s: Annotated[float, bounds(-2e4, 2e4)] = 0.0
    translational_drag_n_s_m: Drag3 = (0.0, 0.0, 0.0)
    rotational_drag_n_m_s: Drag3 = (0.0, 0.0, 0.0)
    rotational_drag_quadratic_n_m_s2: Drag3 = (0.0, 0.0, 0.0)
    gravity_m_s2: Annotated[float, bounds(gt=0.0, le=30.0)] = 9.806
    gyroscopic: Flag = True
    rotor_reaction_torque: Flag = False
    tilt_max_deg: Annotated[float, bounds(5.0, 80.0)] = 30.0
    throttle_map: ThrottleMap | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not (0 < len(self.name) <= 64) or not self.name.isprintable():
            raise ValueError(f"name must be 1-64 printable characters, got {self.name!r}")
        if not self.speed_min_rad_s < self.speed_max_rad_s:
            raise ValueError(f"speed_min_rad_s = {self.speed_min_rad_s!r} must be below "
                             f"speed_max_rad_s = {self.speed_max_rad_s!r}")
        _check_inertia(self.inertia_matrix)
        pos = np.array([r.position_m for r in self.rotors])
        for i in range(N_ROTORS):
            if np.hypot(*pos[i]) < 1e-3:
                raise ValueError(f"rotors[{i}].position_m = {pos[i].tolist()} is at the centre "
                                 "of mass: a rotor there makes no torque")
            for j in range(i):
                if np.hypot(*(pos[i] - pos[j])) < 1e-3:
                    raise ValueError(f"rotors[{i}] and rotors[{j}] share position_m "
                                     f"{pos[i].tolist()}")
        if np.linalg.matrix_rank(self.mixer[:3]) < 3:
            raise ValueError("rotors: the positions make no torque about some axis "
                             "(all rotors on one line)")
        if np.any(self.mixer[3] != 0.0) and np.linalg.matrix_rank(self.mixer) < 4:
            # (d = 0 leaves yaw unactuated on purpose: the paper study's assumption)
            senses = ", ".join(r.direction for r in self.rotors)
            raise ValueError(f"rotors: turning {senses}, their drag torques make no yaw "
                             "torque of their own (a quadrotor's opposite rotors turn the same "
                             "way, its neighbours the other)")
        if _opposites(pos) is None:
            raise ValueError("rotors: each rotor needs one opposite rotor (across the centre "
                             "of mass); these positions do not pair up")
        s = self.hover_squared_speeds
        if s is None or np.any(s <= 0):  # (None: unreachable after the rank checks above)
            shown = None if s is None else np.round(s, 1).tolist()
            raise ValueError("the vehicle cannot hover: some rotor would need negative thrust "
                             f"(hover solution O^2 = {shown})")
        hover_max = float(np.sqrt(s.max()))
        if hover_max * math.sqrt(HOVER_MARGIN) > self.speed_max_rad_s:
            raise ValueError(
                f"speed_max_rad_s = {self.speed_max_rad_s:g} cannot lift mass_kg = "
                f"{self.mass_kg:g} with {HOVER_MARGIN:g} m g (hover needs {hover_max:.0f} "
                "rad/s on the busiest rotor)")
        hover_min = float(np.sqrt(s.min()))
        if self.speed_min_rad_s >= hover_min:
            raise ValueError(
                f"speed_min_rad_s = {self.speed_min_rad_s:g} is not below the slowest hover "
                f"speed, {hover_min:.0f} rad/s: the vehicle could not let itself down")

    # ------------------------------------------------------------------ derived values
    def with_(self, **changes) -> Vehicle:
        return replace(self, **changes)

    @property
    def inertia_matrix(self) -> np.ndarray:
        ix, iy, iz = self.inertia_kg_m2
        ixy, ixz, iyz = self.products_of_inertia_kg_m2
        return np.array([[ix, ixy, ixz], [ixy, iy, iyz], [ixz, iyz, iz]], dtype=float)

    @property
    def positions(self) -> np.ndarray:
        """(4, 2) rotor positions [m]."""
        return np.array([r.position_m for r in self.rotors], dtype=float)

    @property
    def senses(self) -> np.ndarray:
        """(4,) +1 ccw, -1 cw."""
        return np.array([r.sense for r in self.rotors])

    @property
    def thrust_coefficients(self) -> np.ndarray:
        return np.array([r.thrust_coefficient or self.thrust_coefficient for r in self.rotors])

    @property
    def drag_coefficients(self) -> np.ndarray:
        return np.array([self.drag_torque_coefficient if r.drag_torque_coefficient is None
                         else r.drag_torque_coefficient for r in self.rotors])

    @property
    def km_up(self) -> float:
        """Eq. (15)'s K_m [1/s] when speeding up."""
        return 1.0 / self.motor_time_constant_s

    @property
    def km_down(self) -> float:
        """K_m [1/s] when slowing down."""
        return 1.0 / (self.motor_time_constant_down_s or self.motor_time_constant_s)

    @property
    def mixer(self) -> np.ndarray:
        """Eq. (14) as a matrix M: (u1, u2, u3, u4) = M (S_1..S_4), S_i = O_i |O_i|."""
        return mixer_matrix(self.positions, self.senses, self.thrust_coefficients,
                            self.drag_coefficients)

    @property
    def hover_squared_speeds(self) -> np.ndarray | None:
        """O_i^2 with thrust m g and no torque (least squares where yaw is unactuated)."""
        w = np.array([self.mass_kg * self.gravity_m_s2, 0.0, 0.0, 0.0])
        s, *_ = np.linalg.lstsq(self.mixer, w, rcond=None)
        if not np.allclose(self.mixer @ s, w, rtol=1e-9, atol=1e-9 * w[0]):
            return None
        return s

    @property
    def hover_speeds(self) -> np.ndarray:
        """Rotor speeds [rad/s] of the healthy hover."""
        s = self.hover_squared_speeds
        assert s is not None  # checked at construction
        return np.sqrt(s)

    @property
    def hover_speed(self) -> float:
        """Mean hover rotor speed [rad/s]."""
        return float(self.hover_speeds.mean())

    @property
    def max_thrust_n(self) -> float:
        return float(self.thrust_coefficients.sum() * self.speed_max_rad_s**2)

    @property
    def arm_m(self) -> float:
        """Mean distance of the rotors from the centre of mass [m]."""
        return float(np.hypot(*self.positions.T).mean())

    def opposite(self, motor: int) -> int:
        """The rotor (1-based) across the centre of mass from `motor` (1-based)."""
        opp = _opposites(self.positions)
        assert opp is not None
        return int(opp[motor - 1]) + 1

    def remaining_pair(self, lost: int) -> tuple[int, int]:
        """Rotors (1-based, ascending) left when `lost` and its opposite are off."""
        gone = {lost, self.opposite(lost)}
        a, b = (k for k in range(1, N_ROTORS + 1) if k not in gone)
        return a, b

    def torque_per_thrust(self) -> np.ndarray:
        """(4, 3): body torque [N m] per newton of each rotor's thrust (its signature)."""
        pos, sense = self.positions, self.senses
        kappa = self.drag_coefficients / self.thrust_coefficients
        return np.column_stack([pos[:, 1], -pos[:, 0], -sense * kappa])

    @property
    def hover_angular_acceleration(self) -> np.ndarray:
        """(3,): the body angular acceleration [rad/s^2] the rotors can give about x, y, z
        from the hover, each rotor moved by at most its headroom min(T_hover - T_min, T_max -
        T_hover) in either direction: sum_i |torque per thrust| headroom_i / I_jj. Both
        headrooms are positive: construction checks speed_min below and speed_max (with
        HOVER_MARGIN) above every hover speed."""
        s = self.hover_squared_speeds
        assert s is not None  # checked at construction
        b = self.thrust_coefficients
        lo = self.speed_min_rad_s * abs(self.speed_min_rad_s)
        room = np.minimum(b * (s - lo), b * (self.speed_max_rad_s ** 2 - s))
        torque = np.abs(self.torque_per_thrust()).T @ room
        return torque / np.asarray(self.inertia_kg_m2)

    def loss_tilt_acceleration(self, k: int) -> float:
        """Roll-pitch angular acceleration [rad/s^2] when rotor k (1-4) stops in the hover,
        before anything reacts: |(I^-1 tau)_xy|, tau the torque its hover thrust balanced.
        Held for a latency L it leaves a rate of about a L and a tilt of a L^2 / 2."""
        s = self.hover_squared_speeds
        assert s is not None  # checked at construction
        thrust = self.thrust_coefficients[k - 1] * s[k - 1]
        acc = np.linalg.solve(self.inertia_matrix, thrust * self.torque_per_thrust()[k - 1])
        return float(np.hypot(acc[0], acc[1]))

    def loss_tip(self, k: int, latency_s: float = TIP_LATENCY_S) -> tuple[float, float, float]:
        """(a [rad/s^2], tilt [deg], rate [rad/s]) of loss_tilt_acceleration held for
        latency_s: a, a L^2 / 2, a L."""
        a = self.loss_tilt_acceleration(k)
        return a, float(np.degrees(a * latency_s ** 2 / 2)), a * latency_s

    def loss_offset(self, k: int) -> tuple[float, np.ndarray]:
        """(d [m], w): how far the centre of mass lies outside the convex hull of the rotors
        left after rotor k's (1-4) loss, 0 inside it, and the thrust fractions w ((4,), sum
        1, w_k = 0) whose thrust acts at the hull point nearest to it. With thrusts >= 0
        summing to T, the roll-pitch torque is at least T d, reached at T w."""
        left = [i for i in range(N_ROTORS) if i != k - 1]
        w = np.zeros(N_ROTORS)
        w[left], d = _nearest_hull_point(self.positions[left])
        return d, w

    def spin_up_tilt(self, k: int) -> float:
        """[deg] The order of the tilt rotor k's loss forces during the spin-up when the
        centre of mass is outside the rotors left (loss_offset d > 0). The least torque, m g d
        at the thrusts m g w, tilts the body at a_xy while their drag torque spins it up at
        a_z (both |I^-1 tau|, from rest); the torque stays fixed in space until the body has
        turned about 1 rad, at t^2 = 2 / a_z, and by then has tilted it a_xy t^2 / 2 =
        a_xy / a_z rad. 0 inside the hull; inf if those thrusts have no yaw torque (no
        spin-up ends it)."""
        d, w = self.loss_offset(k)
        if d == 0.0:
            return 0.0
        acc = np.linalg.solve(self.inertia_matrix,
                              self.mass_kg * self.gravity_m_s2 * (w @ self.torque_per_thrust()))
        a_xy, a_z = float(np.hypot(acc[0], acc[1])), abs(float(acc[2]))
        return float(np.degrees(a_xy / a_z)) if a_z > 0.0 else float("inf")

    def pack(self) -> np.ndarray:
        """The flat float64 array the compiled core reads (slots V_*); cached per vehicle."""
        return _packed(self).copy()

    # ------------------------------------------------------------------ files
    def to_toml(self) -> str:
        """This vehicle as a complete vehicle file (every key, units in comments)."""
        return _to_toml(self)


def mixer_matrix(pos: np.ndarray, sense: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Eq. (14) for any geometry: rows thrust, torque x, torque y, torque z; columns S_i."""
    M = np.zeros((4, N_ROTORS))
    M[0] = b
    M[1] = pos[:, 1] * b
    M[2] = -pos[:, 0] * b
    M[3] = -sense * d
    return M


def _nearest_hull_point(p: np.ndarray) -> tuple[np.ndarray, float]:
    """(w, d): convex weights w ((3,), sum 1) of the point of the triangle p ((3, 2)) nearest
    the origin and its distance d [m]: the origin's barycentric coordinates and 0 inside,
    else the nearest point of an edge."""
    c = np.array([p[(i + 1) % 3, 0] * p[(i + 2) % 3, 1] - p[(i + 1) % 3, 1] * p[(i + 2) % 3, 0]
                  for i in range(3)])  # twice the signed area each vertex's weight is of
    if abs(c.sum()) > 1e-12 * max(float(np.abs(p).max()), 1e-12) ** 2:
        w = c / c.sum()
        if np.all(w >= -1e-12):  # on an edge to rounding: on it
            return np.clip(w, 0.0, None) / np.clip(w, 0.0, None).sum(), 0.0
    best, out = np.inf, np.zeros(3)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e = p[j] - p[i]
        t = float(np.clip(-(p[i] @ e) / max(float(e @ e), 1e-300), 0.0, 1.0))
        dist = float(np.hypot(*(p[i] + t * e)))
        if dist < best:
            best, out = dist, np.zeros(3)
            out[i], out[j] = 1.0 - t, t
    return out, best


def _opposites(pos: np.ndarray) -> np.ndarray | None:
    """For each rotor (0-based) the one most nearly across the centre of mass, when that
    relation pairs the rotors up (an involution); else None."""
    unit = pos / np.hypot(*pos.T)[:, None]
    cos = unit @ unit.T
    np.fill_diagonal(cos, np.inf)
    opp = np.argmin(cos, axis=1)
    if np.any(opp[opp] != np.arange(len(pos))) or np.any(cos[np.arange(len(pos)), opp] > 0):
        return None
    return opp


def _check_inertia(inertia: np.ndarray) -> None:
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() <= 0:
        raise ValueError(f"inertia is not positive definite (principal moments "
                         f"{np.round(eig, 9).tolist()} kg m^2)")
    for i in range(3):
        others = eig.sum() - eig[i]
        excess = eig[i] / others - 1.0
        if excess > TRIANGLE_WARN:
            raise ValueError(
                f"inertia: principal moment {eig[i]:.6g} exceeds the sum of the other two "
                f"({others:.6g}) by {100 * excess:.1f} %: no rigid body has that (measured "
                f"values within {100 * TRIANGLE_WARN:g} % are accepted with a warning)")
        if excess > 0:
            warnings.warn(
                f"inertia: principal moment {eig[i]:.6g} exceeds the sum of the other two "
                f"({others:.6g}) by {100 * excess:.1f} % (no rigid body has that; accepted "
                "as measurement error)", PhysicsWarning, stacklevel=4)


# ---------------------------------------------------------------------- packed layout
(V_M, V_G, V_JR, V_KM_UP, V_KM_DOWN, V_OMIN, V_OMAX, V_GYRO, V_REACT) = range(9)
V_I = 9  # inertia matrix, row-major (9)
V_IINV = V_I + 9  # its inverse (9)
V_DRAG_T = V_IINV + 9  # translational drag per body axis (3)
V_DRAG_RL = V_DRAG_T + 3  # rotational drag, linear (3)
V_DRAG_RQ = V_DRAG_RL + 3  # rotational drag, quadratic (3)
V_RX = V_DRAG_RQ + 3  # rotor x positions (4)
V_RY = V_RX + N_ROTORS  # rotor y positions (4)
V_SENSE = V_RY + N_ROTORS  # +1 ccw, -1 cw (4)
V_B = V_SENSE + N_ROTORS  # thrust coefficients (4)
V_OPP = V_B + N_ROTORS  # opposite rotor, 0-based (4)
V_HOVER = V_OPP + N_ROTORS  # hover speeds [rad/s] (4)
V_MIX = V_HOVER + N_ROTORS  # Eq. (14) mixer M, row-major 4x4 (16)
V_TPT = V_MIX + 16  # torque per unit thrust, (4 rotors x 3), row-major (12)
V_ALLOC = V_TPT + 12  # allocation tables: nominal, then motor k lost (5 x 16)
N_ALLOC_TABLES = 1 + N_ROTORS
V_MASS_ARM = V_ALLOC + 16 * N_ALLOC_TABLES  # m g times the mean arm [N m]: torque scale
V_SIG = V_MASS_ARM + 1  # angular acceleration per unit thrust I^-1 c_k, (4 x 3) (12)
N_VEHICLE = V_SIG + 12


def allocation_tables(v: Vehicle) -> np.ndarray:
    """A[k] with S = A[k] u: k = 0 the inverse of Eq. (14); k = 1..4 rotor k lost, Eq. (34)-(35):
    rows u1, u2, u3 of Eq. (14) without column k, inverted; u4 (yaw) is given up."""
    M = v.mixer
    A = np.zeros((N_ALLOC_TABLES, N_ROTORS, 4))
    A[0] = np.linalg.pinv(M) if np.linalg.matrix_rank(M) < 4 else np.linalg.inv(M)
    for k in range(N_ROTORS):
        keep = [i for i in range(N_ROTORS) if i != k]
        F = M[:3][:, keep]  # Eq. (34)
        Finv = np.linalg.inv(F) if np.linalg.matrix_rank(F) == 3 else np.linalg.pinv(F)
        A[k + 1][np.ix_(keep, range(3))] = Finv  # Eq. (35)
    return A


@lru_cache(maxsize=256)
def _packed(v: Vehicle) -> np.ndarray:
    out = np.zeros(N_VEHICLE)
    out[V_M], out[V_G], out[V_JR] = v.mass_kg, v.gravity_m_s2, v.rotor_inertia_kg_m2
    out[V_KM_UP], out[V_KM_DOWN] = v.km_up, v.km_down
    out[V_OMIN], out[V_OMAX] = v.speed_min_rad_s, v.speed_max_rad_s
    out[V_GYRO], out[V_REACT] = float(v.gyroscopic), float(v.rotor_reaction_torque)
    inertia = v.inertia_matrix
    out[V_I:V_I + 9] = inertia.ravel()
    inv = np.linalg.inv(inertia)
    if not np.any(v.products_of_inertia_kg_m2):  # exact reciprocals for a diagonal inertia
        inv = np.diag(1.0 / np.diag(inertia))
    out[V_IINV:V_IINV + 9] = inv.ravel()
    out[V_DRAG_T:V_DRAG_T + 3] = v.translational_drag_n_s_m
    out[V_DRAG_RL:V_DRAG_RL + 3] = v.rotational_drag_n_m_s
    out[V_DRAG_RQ:V_DRAG_RQ + 3] = v.rotational_drag_quadratic_n_m_s2
    pos = v.positions
    out[V_RX:V_RX + N_ROTORS] = pos[:, 0]
    out[V_RY:V_RY + N_ROTORS] = pos[:, 1]
    out[V_SENSE:V_SENSE + N_ROTORS] = v.senses
    out[V_B:V_B + N_ROTORS] = v.thrust_coefficients
    out[V_OPP:V_OPP + N_ROTORS] = [v.opposite(k) - 1 for k in range(1, N_ROTORS + 1)]
    out[V_HOVER:V_HOVER + N_ROTORS] = v.hover_speeds
    out[V_MIX:V_MIX + 16] = v.mixer.ravel()
    out[V_TPT:V_TPT + 12] = v.torque_per_thrust().ravel()
    out[V_ALLOC:V_ALLOC + 16 * N_ALLOC_TABLES] = allocation_tables(v).ravel()
    out[V_MASS_ARM] = v.mass_kg * v.gravity_m_s2 * v.arm_m
    out[V_SIG:V_SIG + 12] = (v.torque_per_thrust() @ inv.T).ravel()
    out.flags.writeable = False
    return out


# ---------------------------------------------------------------------- files and presets
PRESET_NAMES = ("paper", "physical", "crazyflie", "x450", "x500")


def parse_vehicle(text: str, where: str = "vehicle: ") -> Vehicle:
    """A vehicle from the text of a vehicle file (TOML); InputError names key and value."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{where}not valid TOML: {e}") from None
    return validate(Vehicle, data, where)


def load_vehicle(name_or_file: str | Path) -> Vehicle:
    """A preset by name (see PRESET_NAMES) or a vehicle file (.toml)."""
    key = str(name_or_file)
    if key in PRESET_NAMES:
        return preset(key)
    p = Path(key)
    if p.suffix.lower() != ".toml":
        raise InputError(f"vehicle must be a preset ({', '.join(PRESET_NAMES)}) or a .toml "
                         f"file, got {key!r}{near_hint(key, list(PRESET_NAMES))}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"vehicle file {key!r} is not UTF-8 text") from None
    except OSError as e:
        raise InputError(f"cannot read vehicle file {key!r}: {e.strerror}") from None
    return parse_vehicle(text, f"vehicle file {key}: ")


@cache
def preset(name: str) -> Vehicle:
    """A preset vehicle (the TOML files under quadftc/plant/presets)."""
    if name not in PRESET_NAMES:
        raise InputError(f"unknown vehicle preset {name!r} (one of {', '.join(PRESET_NAMES)})"
                         f"{near_hint(name, list(PRESET_NAMES))}")
    text = resources.files("quadftc.plant").joinpath(f"presets/{name}.toml").read_text("utf-8")
    return parse_vehicle(text, f"preset {name}: ")


def _fmt(v: float) -> str:
    return repr(float(v))


def _vec(v) -> str:
    return "[" + ", ".join(_fmt(x) for x in v) + "]"


def _to_toml(v: Vehicle) -> str:
    q = '"'
    desc = v.description.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    L = [
        f"# quadftc vehicle file: {v.name}",
        "# Body frame x forward, y left, z up; rotor senses seen from above (docs/vehicles.md).",
        f"name = {q}{v.name}{q}",
        f"description = {q}{desc}{q}",
        f"mass_kg = {_fmt(v.mass_kg)}",
        f"inertia_kg_m2 = {_vec(v.inertia_kg_m2)}            # [Ixx, Iyy, Izz]",
        f"products_of_inertia_kg_m2 = {_vec(v.products_of_inertia_kg_m2)}  # [Ixy, Ixz, Iyz]",
        f"thrust_coefficient = {_fmt(v.thrust_coefficient)}       # N/(rad/s)^2",
        f"drag_torque_coefficient = {_fmt(v.drag_torque_coefficient)}  # N m/(rad/s)^2",
        f"rotor_inertia_kg_m2 = {_fmt(v.rotor_inertia_kg_m2)}      # rotor + motor bell (J_tp)",
        f"motor_time_constant_s = {_fmt(v.motor_time_constant_s)}     # spin-up (1/K_m of Eq. 15)",
        (f"motor_time_constant_down_s = {_fmt(v.motor_time_constant_down_s)}"
         if v.motor_time_constant_down_s is not None else
         "# motor_time_constant_down_s = ...  # spin-down; default: the spin-up value"),
        f"speed_min_rad_s = {_fmt(v.speed_min_rad_s)}",
        f"speed_max_rad_s = {_fmt(v.speed_max_rad_s)}",
        f"translational_drag_n_s_m = {_vec(v.translational_drag_n_s_m)}  # body x, y, z",
        f"rotational_drag_n_m_s = {_vec(v.rotational_drag_n_m_s)}  # linear, body p, q, r",
        f"rotational_drag_quadratic_n_m_s2 = {_vec(v.rotational_drag_quadratic_n_m_s2)}",
        f"gravity_m_s2 = {_fmt(v.gravity_m_s2)}",
        f"gyroscopic = {str(v.gyroscopic).lower()}            # rotor momentum term of Eq. (8)",
        f"rotor_reaction_torque = {str(v.rotor_reaction_torque).lower()}  # J_r dO/dt on the body",
        f"tilt_max_deg = {_fmt(v.tilt_max_deg)}         # largest tilt a path may ask for",
    ]
    for r in v.rotors:
        L += ["", "[[rotors]]", f"position_m = {_vec(r.position_m)}",
              f"direction = {q}{r.direction}{q}"]
        if r.thrust_coefficient is not None:
            L.append(f"thrust_coefficient = {_fmt(r.thrust_coefficient)}")
        if r.drag_torque_coefficient is not None:
            L.append(f"drag_torque_coefficient = {_fmt(r.drag_torque_coefficient)}")
    if v.throttle_map is not None:
        t = v.throttle_map
        L += ["", "[throttle_map]  # omega = slope sigma + offset for sigma >= dead_zone, else 0",
              f"slope_rad_s = {_fmt(t.slope_rad_s)}", f"offset_rad_s = {_fmt(t.offset_rad_s)}",
              f"dead_zone = {_fmt(t.dead_zone)}", f"pwm_min = {_fmt(t.pwm_min)}",
              f"pwm_max = {_fmt(t.pwm_max)}",
              f"thrust_model_factor = {_fmt(t.thrust_model_factor)}  # PX4's THR_MDL_FAC"]
    return "\n".join(L) + "\n"


__all__ = ["N_ROTORS", "PRESET_NAMES", "Rotor", "ThrottleMap", "Vehicle", "load_vehicle",
           "parse_vehicle", "preset"]
