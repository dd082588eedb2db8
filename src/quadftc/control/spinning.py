"""Flight with a rotor lost: spin about a body-fixed axis, control where it points.

After Mueller & D'Andrea (ICRA 2014; IJRR 2016, "relaxed hover"): once a rotor is lost, the
vehicle flies on the rotors left while spinning. Two rotors (the lost one's opposite off)
or three (the opposite kept at a fraction rho of the pair's mean thrust): in either case the
rotors' drag torques no longer cancel and the body spins; at the relaxed hover the body
rate is constant in the body, (p, q, r), and its direction n (the primary axis, fixed in the
body) stays vertical while the thrust along body z, averaged over a turn, carries the weight.
The opposite rotor's thrust lowers the spin (its drag torque has the other sign) at the cost
of a tilted primary axis; rho is chosen per vehicle by the rule of `recovery_plan`
(docs/spinning-flight.md).

Control: yaw is given up; the primary axis is pointed along the thrust direction the
earth-frame position loop asks for (reduced attitude), by an LQR designed about the
relaxed hover frozen at the sensed spin rate r, gains scheduled on r, motor lag in the design
model. The inputs are thrust differences that leave the collective unchanged (one for two
rotors, two for three).

Python (numpy/scipy) here derives the equilibria and the gain tables; the compiled step
`spin_control` runs in the loop.
"""

from __future__ import annotations

import dataclasses
import warnings
from functools import lru_cache
from typing import Annotated

import numpy as np
from scipy.linalg import solve_continuous_are
from scipy.optimize import minimize

from .._cache import cached_array, path_of
from .._jit import jit_inline
from .._schema import Flag, InputError, PhysicsWarning, bounds, frozen
from ..paths.evaluate import REF_ACC, REF_JERK, REF_POS, REF_VEL
from ..plant.model import (
    E_P,
    E_Q,
    E_R,
    E_U,
    E_V,
    E_W,
    E_X,
    E_Y,
    E_Z,
    matrices_of,
    net_rotor_speed,
    rate_model,
    to_body,
    to_earth,
)
from ..plant.vehicle import N_ROTORS, TIP_LATENCY_S, V_B, V_DRAG_T, V_G, V_M, V_OMAX, Vehicle

N_GRID = 41  # spin-rate grid points of the gain table
INT_BAND_M = 0.3  # the position integrator runs only within this error [m] (spinning-flight.md 3)
# The most the integrator may add to the commanded acceleration [m/s^2], whatever ki: its
# state is clamped at INT_AUTHORITY / ki [m s]. It covers a 10 % thrust shortfall (0.98 m/s^2)
# and is the authority the default gain had with the earlier 1 m s clamp (2.5 x 1).
INT_AUTHORITY = 2.5
N_IN = 2  # inputs of the table: thrust differences (the second unused with two rotors)
N_Z = 4 + N_IN  # z = (p - p_eq, q - q_eq, e1, e2, du1, du2)
MIN_THRUST_FRACTION = 0.2  # the commanded vertical thrust never falls below 0.2 m g
GAIN_CAP = 10.0  # gains above GAIN_CAP x their median (near r*) are replaced
TILT_SLACK_DEG = 10.0  # a design point's axis leans at most this much more than the steady
# hover's from body z (or the spin-up's forced tilt); by measurement (docs/spinning-flight.md)
MIN_VERTICAL = 0.5  # thrust tilt compensation stops at 60 deg
JACOBIAN_STEP = 1e-4  # central differences of the rate model (rad/s; normalised inputs)
RHO_STEPS = 21  # steady spins tried by recovery_plan for three rotors
SPIN_ON_OVER_STAR = 1.3  # the opposite rotor comes in past 1.3 times the uncontrollable spin
GRID_LOW, GRID_HIGH = -0.2, 1.3  # grid over this range of the largest steady spin


# ---------------------------------------------------------------------- equilibria
@dataclasses.dataclass(frozen=True)
class RelaxedHover:
    """A relaxed hover on the rotors left after losing rotor `lost` (1-based).

    rotors: the working rotors (1-based: the pair, then the opposite if rho > 0); rho: the
    opposite rotor's thrust over the pair's mean; rates (p, q, r) [rad/s], constant in the
    body; thrusts [N] and speeds [rad/s] of all four rotors (0 for those off);
    net_rotor_speed [rad/s] (Eq. 9); axis: the primary axis (p, q, r) / |(p, q, r)|;
    thrust_margin = speed_max / the fastest rotor's speed (< 1: it cannot hover);
    residual: largest unmet balance (normalised; ~0 when solved; the vertical one with the
    axis's true vertical share, although the search floors it at MIN_VERTICAL).
    """

    lost: int
    rotors: tuple[int, ...]
    rho: float
    rates: tuple[float, float, float]
    thrusts: tuple[float, float, float, float]
    speeds: tuple[float, float, float, float]
    net_rotor_speed: float
    yaw_torque: float
    thrust_margin: float
    residual: float

    @property
    def spin(self) -> float:
        """Body yaw rate r [rad/s]."""
        return self.rates[2]

    @property
    def body_rate(self) -> float:
        """|(p, q, r)| [rad/s]: what a gyro must measure."""
        return float(np.linalg.norm(self.rates))

    @property
    def pair(self) -> tuple[int, int]:
        return self.rotors[0], self.rotors[1]

    @property
    def rotor_speeds(self) -> tuple[float, float]:
        """Speeds [rad/s] of the pair."""
        return self.speeds[self.rotors[0] - 1], self.speeds[self.rotors[1] - 1]

    @property
    def rotor_speed(self) -> float:
        return max(self.speeds)

    @property
    def axis(self) -> np.ndarray:
        w = np.array(self.rates)
        n = np.linalg.norm(w)
        return np.array([0.0, 0.0, 1.0]) if n == 0 else w / n * np.sign(w[2] or 1.0)

    @property
    def tilt_deg(self) -> float:
        """Angle between the primary axis and body z [deg]."""
        return float(np.degrees(np.arccos(min(1.0, abs(self.axis[2])))))


def _working(v: Vehicle, lost: int, rho: float) -> tuple[int, ...]:
    pair = v.remaining_pair(lost)
    return pair if rho <= 0.0 else (*pair, v.opposite(lost))


def _thrusts(v: Vehicle, lost: int, rho: float, fa: float, fc: float) -> np.ndarray:
    a, c = v.remaining_pair(lost)
    f = np.zeros(N_ROTORS)
    f[a - 1], f[c - 1] = fa, fc
    f[v.opposite(lost) - 1] = rho * 0.5 * (fa + fc)
    return f


def _net(v: Vehicle, f: np.ndarray) -> float:
    return float(np.sum(v.senses * np.sqrt(np.maximum(f, 0.0) / v.thrust_coefficients)))


def _rates_dot(v: Vehicle, vp: np.ndarray, w, f: np.ndarray) -> tuple[float, float, float]:
    """(p', q', r') of the rate rows of Eq. (8) at body rate w with rotor thrusts f."""
    tau = v.torque_per_thrust().T @ f
    return rate_model(w[0], w[1], w[2], tau[0], tau[1], tau[2], _net(v, f), vp)  # type: ignore[call-arg]


FD_STEP = float(np.sqrt(np.finfo(float).eps))  # [-] SLSQP's default finite-difference step


def forward_jacobian(fun, x: np.ndarray) -> np.ndarray:
    """d fun / d x (a row per output of fun) by forward differences with SLSQP's default
    absolute step FD_STEP (relative where x is too large for it to move x): the differences
    scipy takes when SLSQP is given no Jacobian, without their per-call overhead (most of a
    hard relaxed hover's time; its tables came out bit for bit the same)."""
    x = np.asarray(x, dtype=float)
    f0 = np.atleast_1d(fun(x))
    h = np.where((x + FD_STEP) - x == 0.0,
                 FD_STEP * np.where(x >= 0.0, 1.0, -1.0) * np.maximum(1.0, np.abs(x)), FD_STEP)
    jac = np.empty((f0.size, x.size))
    for i in range(x.size):
        xi = x.copy()
        xi[i] = x[i] + h[i]
        jac[:, i] = (np.atleast_1d(fun(xi)) - f0) / ((x[i] + h[i]) - x[i])
    return jac


TILT_TOL = 1e-9  # balance a tilted relaxed hover is solved to (normalised, as `residual`)


def relaxed_hover(v: Vehicle, lost: int, rho: float | None = 0.0, spin: float | None = None,
                  guess: RelaxedHover | None = None,
                  tilt_rate: float | None = None) -> RelaxedHover:
    """A relaxed hover after losing rotor `lost`, the one with the least (p, q) (none for two
    rotors whose line passes through the centre of mass), or with tilt_rate given [rad/s,
    rho given, spin None] the one whose |(p, q)| is tilt_rate: the full equilibria form a
    one-parameter family (Mueller & D'Andrea 2016), the axis tilted further from body z the
    larger |(p, q)|, with more thrust (m g over the axis's vertical share) and so more yaw
    torque (with I_x != I_y also (I_x - I_y) p q, either sign); below the least |(p, q)|
    there is none, and `residual` says so:

    - rho given, spin None: the full equilibrium with the opposite rotor at rho times the
      pair's mean thrust (rho = 0: two rotors), yaw balanced by the body's yaw drag;
    - rho given, spin given: the quasi-equilibrium with r frozen at spin (roll, pitch and the
      vertical force balanced; the yaw torque still changes the spin), what the gain
      schedule is designed about;
    - rho None, spin given: the full equilibrium spinning at spin, the opposite rotor's
      thrust whatever balances yaw (three rotors).
    """
    if lost not in range(1, N_ROTORS + 1):
        raise ValueError(f"lost motor must be 1-4, got {lost!r}")
    if rho is None and spin is None:
        raise ValueError("give rho, spin or both")
    if tilt_rate is not None and (spin is not None or not 0.0 <= tilt_rate < np.inf):
        raise ValueError(f"tilt_rate needs rho, no spin and a finite value >= 0, got "
                         f"{tilt_rate!r}")
    vp = v.pack()
    mg = v.mass_kg * v.gravity_m_s2
    free_r = spin is None
    free_o = rho is None
    a, c = v.remaining_pair(lost)
    o = v.opposite(lost) - 1
    ct = v.torque_per_thrust().T.copy()
    senses, b = v.senses, v.thrust_coefficients
    share = 0.0 if rho is None else 0.5 * rho

    def unpack(x):
        p, q = x[0], x[1]
        r = x[2] if free_r else spin
        f = np.zeros(N_ROTORS)
        f[a - 1], f[c - 1] = x[-2] * mg, x[-1] * mg
        f[o] = x[2] * mg if free_o else share * (f[a - 1] + f[c - 1])
        return p, q, r, f

    def balance(x, floor=MIN_VERTICAL):
        p, q, r, f = unpack(x)
        tau = ct @ f
        net = float(senses @ np.sqrt(np.maximum(f, 0.0) / b))
        acc = rate_model(p, q, r, tau[0], tau[1], tau[2], net, vp)
        w = np.sqrt(p * p + q * q + r * r)
        nz = abs(r) / w if w > 0 else 1.0
        # The solver sees the axis's vertical share floored (a smooth search); the residual
        # reported is the true one, so an axis tilted past 60 degrees is not a hover.
        vert = f.sum() * max(nz, floor) / mg - 1.0
        if free_r or free_o:
            return np.array([acc[0], acc[1], vert, acc[2]])
        return np.array([acc[0], acc[1], vert])

    if guess is not None:
        p0, q0, r0 = guess.rates
        fa0, fc0, fo0 = (guess.thrusts[k] / mg for k in (a - 1, c - 1, o))
    else:
        ta, tc, r0 = _two_rotor_guess(v, lost)
        split = 1.0 + 0.5 * (rho if rho is not None else 1.0)
        p0, q0, fa0, fc0 = 0.0, 0.0, ta / split, tc / split
        fo0 = 0.5 * (fa0 + fc0)
        r0 = r0 if np.isfinite(r0) else (spin or 0.0)
    if free_r:
        x0 = [p0, q0, r0, fa0, fc0]
    elif free_o:
        x0 = [p0, q0, fo0, fa0, fc0]
    else:
        x0 = [p0, q0, fa0, fc0]
    nonneg = (lambda x: x[2:]) if free_o else (lambda x: x[-2:])

    def least_rates(x):
        return x[0] ** 2 + x[1] ** 2

    constraints = [{"type": "eq", "fun": balance,
                    "jac": lambda x: forward_jacobian(balance, x)},
                   {"type": "ineq", "fun": nonneg,
                    "jac": lambda x: forward_jacobian(nonneg, x)}]
    if tilt_rate is not None:
        def on_circle(x):
            return np.array([(x[0] ** 2 + x[1] ** 2 - tilt_rate ** 2) / max(tilt_rate, 1.0)])

        constraints.append({"type": "eq", "fun": on_circle,
                            "jac": lambda x: forward_jacobian(on_circle, x)})
    # With tilt_rate, (p, q) starts on its circle in eight directions: the family crosses it
    # twice, the pair's thrusts told apart the other way round. Kept: the balanced one (to
    # TILT_TOL) with the lighter fastest rotor, else the best balanced.
    starts = [x0] if tilt_rate is None else [
        [tilt_rate * np.cos(t), tilt_rate * np.sin(t), *x0[2:]]
        for t in np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)]
    best, best_key, residual = None, None, np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for start in starts:
            res = minimize(least_rates, start, method="SLSQP",
                           jac=lambda x: forward_jacobian(least_rates, x)[0],
                           constraints=constraints, options={"maxiter": 200, "ftol": 1e-13})
            miss = float(np.abs(balance(res.x, 0.0)).max())
            key = (miss > TILT_TOL, miss if miss > TILT_TOL else float(unpack(res.x)[3].max()))
            if best_key is None or key < best_key:
                best, best_key, residual = res, key, miss
    assert best is not None  # one start at least
    p, q, r, f = unpack(best.x)
    pair_mean = 0.5 * (f[a - 1] + f[c - 1])
    rho_out = float(f[o] / pair_mean) if free_o and pair_mean > 0 else float(rho or 0.0)
    speeds = np.sqrt(np.maximum(f, 0.0) / v.thrust_coefficients)
    tau_z = float(v.torque_per_thrust()[:, 2] @ f)
    return RelaxedHover(lost, _working(v, lost, rho_out), rho_out,
                        (float(p), float(q), float(r)),
                        tuple(float(x) for x in f), tuple(float(x) for x in speeds),  # type: ignore[arg-type]
                        _net(v, f), tau_z, v.speed_max_rad_s / float(speeds.max()), residual)


def _two_rotor_guess(v: Vehicle, lost: int) -> tuple[float, float, float]:
    """(T_a / m g, T_c / m g, r) of the two-rotor hover with no torque about the pair's axis
    and the yaw drag balancing the pair's drag torque (exact for a pair through the centre
    of mass)."""
    a, c = v.remaining_pair(lost)
    cpt = v.torque_per_thrust()
    d = cpt[c - 1, :2] - cpt[a - 1, :2]
    e = d / np.linalg.norm(d)
    la, lc = cpt[a - 1, :2] @ e, cpt[c - 1, :2] @ e
    ta, tc = np.linalg.solve(np.array([[1.0, 1.0], [la, lc]]), np.array([1.0, 0.0]))
    mg = v.mass_kg * v.gravity_m_s2
    tau = (cpt[a - 1, 2] * ta + cpt[c - 1, 2] * tc) * mg
    kl, kq = v.rotational_drag_n_m_s[2], v.rotational_drag_quadratic_n_m_s2[2]
    if kq > 0:
        r = (-kl + np.sqrt(kl**2 + 4 * kq * abs(tau))) / (2 * kq)
    elif kl > 0:
        r = abs(tau) / kl
    else:
        r = np.inf  # no yaw drag: the spin grows without bound
    return float(ta), float(tc), float(np.sign(tau) * r)


def spinning_equilibrium(v: Vehicle, lost: int) -> RelaxedHover:
    """The two-rotor relaxed hover (the lost rotor's opposite off). With no yaw drag there is
    none: spin is +-inf."""
    ta, tc, r = _two_rotor_guess(v, lost)
    if not np.isfinite(r):
        mg = v.mass_kg * v.gravity_m_s2
        f = _thrusts(v, lost, 0.0, ta * mg, tc * mg)
        speeds = np.sqrt(f / v.thrust_coefficients)
        return RelaxedHover(lost, v.remaining_pair(lost), 0.0, (0.0, 0.0, r),
                            tuple(float(x) for x in f), tuple(float(x) for x in speeds),  # type: ignore[arg-type]
                            _net(v, f), float(v.torque_per_thrust()[:, 2] @ f),
                            v.speed_max_rad_s / float(speeds.max()), 0.0)
    return relaxed_hover(v, lost, 0.0)


def _pair_axes(v: Vehicle, lost: int) -> tuple[np.ndarray, np.ndarray]:
    """(e, across) in the body's xy plane: e the pair's torque axis, across the pair's own
    line, about which the pair has no torque."""
    a, c = v.remaining_pair(lost)
    cpt = v.torque_per_thrust()
    d = cpt[c - 1, :2] - cpt[a - 1, :2]
    e = d / np.linalg.norm(d)
    return e, np.array([-e[1], e[0]])


def _couplings(v: Vehicle, lost: int, om: float | None = None) -> np.ndarray:
    """The two cross couplings of _coupling_zeros as (value at r = 0, slope in r) rows, at
    net rotor speed om [rad/s] (default: the two-rotor hover's)."""
    e, across = _pair_axes(v, lost)
    om = spinning_equilibrium(v, lost).net_rotor_speed if om is None else om
    vp = v.pack()
    J0, J1 = (rate_jacobian(v, r, om, vp) for r in (0.0, 1.0))
    return np.array([(float(to @ J0 @ frm), float(to @ (J1 - J0) @ frm))
                     for to, frm in ((across, e), (e, across))])


def _coupling_zeros(v: Vehicle, lost: int, om: float | None = None) -> tuple[float, float]:
    """Spins [rad/s] at which d(rate across)'/d(rate about e) and d(rate about e)'/d(rate
    across) of the rate rows of Eq. (8) vanish (e the pair's torque axis, across its line),
    at the two-rotor hover's net rotor speed: each coupling is affine in r."""
    c = _couplings(v, lost, om)
    zeros = [-c0 / c1 if c1 != 0.0 else np.inf for c0, c1 in c]
    return zeros[0], zeros[1]


INERTIA_STEP = 0.01  # relative change of I_z for the couplings' slope in I_z
MARGIN_FRACTION = 0.9  # the share of the steady spin the inertia margin is counted to


def inertia_margin(v: Vehicle, lost: int, spin: float,
                   fraction: float = MARGIN_FRACTION) -> float:
    """How much smaller I_z may be [fraction of I_z] before the wider edge of the coupling
    window (coupling_window) reaches `fraction` of the spin |spin| [rad/s]: each coupling's
    value at r = 0 is the rotors' momentum term, which I_z leaves alone, and its slope in r is
    affine in I_z, so each zero moves as 1 / slope. 0 if the window already reaches it; inf
    if no smaller I_z brings it there (docs/spinning-flight.md, section 3, "Four seeds")."""
    target = fraction * abs(spin)
    if not np.isfinite(target) or target <= 0.0:
        return np.inf
    return _margin_of(v, lost, target, spinning_equilibrium(v, lost).net_rotor_speed)


def _margin_of(v: Vehicle, lost: int, target: float, om: float) -> float:
    """inertia_margin for a window edge target [rad/s] > 0, at net rotor speed om [rad/s]."""
    ix, iy, iz = v.inertia_kg_m2
    c = _couplings(v, lost, om)
    dc = (_couplings(v.with_(inertia_kg_m2=(ix, iy, iz * (1.0 - INERTIA_STEP))), lost, om)
          - c) / INERTIA_STEP  # d/dx of the couplings at I_z (1 - x), x = 0
    best = np.inf
    for (c0, s0), (_, ds) in zip(c, dc, strict=True):
        if s0 == 0.0 or abs(c0 / s0) >= target:
            return 0.0
        # |c0 / (s0 + x ds)| = target on the side of s0: s0 + x ds = sign(s0) |c0| / target
        if ds != 0.0:
            x = (np.sign(s0) * abs(c0) / target - s0) / ds
            if x > 0.0:
                best = min(best, x)
    return float(best)


def uncontrollable_spin(v: Vehicle, lost: int) -> float:
    """Spin rate [rad/s] at which the pair's one torque axis loses the other axis: the rate
    about the axis across the pair no longer couples to the rate about the pair's own axis,
    the body's and the rotors' gyroscopic effects cancelling."""
    return _coupling_zeros(v, lost)[0]


def coupling_window(v: Vehicle, lost: int) -> tuple[float, float]:
    """The spins [rad/s] (smaller |r| first) at which each of the two cross couplings
    between the rates about the pair's torque axis and about its line vanishes. They meet
    (at r*) where the body's moments about those two axes are equal; between them the free
    transverse motion is a saddle instead of a precession (docs/spinning-flight.md, section
    2, "The asymmetric window")."""
    zs = sorted(_coupling_zeros(v, lost), key=abs)
    return zs[0], zs[1]


def pair_asymmetry(v: Vehicle, lost: int, error: float) -> float:
    """|I_e - I_u| [kg m^2]: the difference of the body's moments about the pair's torque
    axis and its line, plus what the moments' errors (each up to the fraction `error` of its
    own, independently) can add to it: error sqrt(I_x^2 + I_y^2) |cos 2 phi|, phi the pair's
    angle to body x (0 on a diagonal pair of an X frame, whose two moments stay equal)."""
    e, across = _pair_axes(v, lost)
    inertia = v.inertia_matrix[:2, :2]
    ix, iy = inertia[0, 0], inertia[1, 1]
    own = abs(float(e @ inertia @ e - across @ inertia @ across))
    return own + error * float(np.hypot(ix, iy)) * abs(e[0] ** 2 - e[1] ** 2)


@lru_cache(maxsize=256)
def trap_rate(v: Vehicle, lost: int, cfg: SpinConfig) -> float:
    """The transverse rate [rad/s] at which a pair asymmetry dI (`pair_asymmetry` with
    cfg.asymmetry_error) brakes the spin-up at r* as hard as the rotors drive it:
    sqrt(tau_net / dI), tau_net the rotors' yaw torque at the quasi-equilibrium frozen at r*
    less the body's yaw drag there. inf where nothing is trapped (no asymmetry, or a steady
    spin that stops short of r*)."""
    plan = recovery_plan(v, lost, cfg)
    star = uncontrollable_spin(v, lost)
    d_i = pair_asymmetry(v, lost, cfg.asymmetry_error)
    if not np.isfinite(star) or abs(plan.steady.spin) <= abs(star) or d_i <= 0.0:
        return np.inf
    r = float(np.sign(plan.steady.spin) * abs(star))
    eq = relaxed_hover(v, lost, _rho_at(plan, r), spin=r)
    kl, kq = v.rotational_drag_n_m_s[2], v.rotational_drag_quadratic_n_m_s2[2]
    net = abs(eq.yaw_torque) - (kl * abs(r) + kq * r * r)
    return float(np.sqrt(net / d_i)) if net > 0.0 else np.inf


def rate_weight(v: Vehicle, lost: int, cfg: SpinConfig) -> float:
    """The LQR weight on the body-rate deviation after losing rotor `lost`, where the
    asymmetric window can trap the spin-up: a transverse rate of `trap_rate` costs as much
    as a radian of axis error, max(q_rate, q_axis / w_trap^2); cfg.q_rate where nothing is
    trapped."""
    w = trap_rate(v, lost, cfg)
    return max(cfg.q_rate, cfg.q_axis / (w * w)) if np.isfinite(w) else cfg.q_rate


def trap_window(v: Vehicle, lost: int, cfg: SpinConfig) -> tuple[float, float]:
    """The |spins| [rad/s] over which `rate_weight` applies: the span of the coupling windows
    of v with the moments about the pair's torque axis and about its line each moved by the
    moments' error part of `pair_asymmetry`, opposite ways (both signs), BAND_WIDEN wider
    each side; (0, 0) where nothing is trapped (`trap_rate` inf)."""
    if not np.isfinite(trap_rate(v, lost, cfg)):
        return 0.0, 0.0
    e, across = _pair_axes(v, lost)
    err = pair_asymmetry(v, lost, cfg.asymmetry_error) - pair_asymmetry(v, lost, 0.0)
    inertia = v.inertia_matrix
    spins = [abs(uncontrollable_spin(v, lost))]
    for sign in (1.0, -1.0):
        shifted = inertia.copy()
        shifted[:2, :2] += sign * err * (np.outer(e, e) - np.outer(across, across))
        with warnings.catch_warnings():  # a hypothesis, never flown: a moment moved by the
            warnings.simplefilter("ignore", PhysicsWarning)  # allowance may pass the others' sum
            w = v.with_(inertia_kg_m2=(shifted[0, 0], shifted[1, 1], shifted[2, 2]),
                        products_of_inertia_kg_m2=(shifted[0, 1], shifted[0, 2], shifted[1, 2]))
        spins += [abs(r) for r in coupling_window(w, lost) if np.isfinite(r)]
    return min(spins) / BAND_WIDEN, max(spins) * BAND_WIDEN


Raise = tuple[float, float, float]  # (rate_weight, and the |spins| of trap_window it flies in)


def _raise(v: Vehicle, lost: int, cfg: SpinConfig) -> Raise:
    lo, hi = trap_window(v, lost, cfg)
    return rate_weight(v, lost, cfg), lo, hi


def _at(raised: Raise | None, r: float) -> float | None:
    """The raised rate weight of the design at spin r, or None (the model's)."""
    if raised is None:
        return None
    q, lo, hi = raised
    return q if lo <= abs(r) <= hi else None


def rate_jacobian(v: Vehicle, r: float, om: float, vp: np.ndarray | None = None,
                  p: float = 0.0, q: float = 0.0) -> np.ndarray:
    """d(p', q')/d(p, q) of the rate rows of Eq. (8) at (p, q, r) with net rotor speed om,
    by central differences of the compiled `rate_model` (exact for its quadratic terms)."""
    vp = v.pack() if vp is None else vp
    J = np.zeros((2, 2))
    h = JACOBIAN_STEP
    for j in range(2):
        w_hi = [p, q, r]
        w_lo = [p, q, r]
        w_hi[j] += h
        w_lo[j] -= h
        hi = rate_model(*w_hi, 0.0, 0.0, 0.0, om, vp)  # type: ignore[call-arg]
        lo = rate_model(*w_lo, 0.0, 0.0, 0.0, om, vp)  # type: ignore[call-arg]
        J[:, j] = [(hi[0] - lo[0]) / (2 * h), (hi[1] - lo[1]) / (2 * h)]
    return J


# ---------------------------------------------------------------------- configuration
Weight = Annotated[float, bounds(0.0, 1e8)]


POS_KP, POS_KD = 6.0, 4.5  # the position PID's default kp [1/s^2] and kd [1/s]
# The vertical loop's roots over the horizontal's: PX4's vertical over horizontal velocity
# gain, MPC_Z_VEL_P / MPC_XY_VEL_P = 0.2 / 0.09 = 2.2, rounded down (docs/spinning-flight.md 3)
VERTICAL_SCALE = 2.0


def double_root_ki(kp: float, kd: float) -> float:
    """The integral gain [1/s^3] that gives the position loop's characteristic polynomial
    s^3 + kd s^2 + kp s + ki a double root: of the real-rooted choices, the one whose slowest
    root is fastest (an integrator removes a constant force's offset at that rate). kp
    [1/s^2], kd [1/s], kd^2 >= 3 kp (else no ki puts all three roots on the real axis)."""
    disc = kd * kd - 3.0 * kp
    if disc < 0.0:
        raise ValueError(f"kd^2 = {kd * kd:g} < 3 kp = {3.0 * kp:g}: no real double root")
    a = (kd - np.sqrt(disc)) / 3.0  # (s + a)^2 (s + b): kd = 2a + b, kp = a^2 + 2ab
    return float(a * a * (kd - 2.0 * a))


def default_ki(kp: float, kd: float) -> float:
    """The integral gain [1/s^3] whose position loop s^3 + kd s^2 + kp s + ki decays fastest
    (its slowest root fastest) for kp [1/s^2], kd [1/s]: `double_root_ki` where kd^2 >= 3 kp;
    below, the three roots share the real part -kd / 3 (their sum is -kd, so no ki does
    better): (s + kd/3)((s + kd/3)^2 + w^2) with w^2 = kp - kd^2/3, ki = kd/3 (kp - 2 kd^2/9),
    equal to double_root_ki's kd^3/27 at kd^2 = 3 kp."""
    if kd * kd >= 3.0 * kp:
        return double_root_ki(kp, kd)
    return float(kd / 3.0 * (kp - 2.0 * kd * kd / 9.0))


@frozen
class SpinConfig:
    """Gains of the spinning controller.

    q_rate [1/(rad/s)^2], q_axis, q_input, r_input: LQR weights on the body-rate deviation
    (p, q), the primary axis error, the thrust differences and their commands (in units of
    m g). kp [1/s^2], kd [1/s], ki [1/s^3]: earth-frame position PID; ki None (the default)
    is `default_ki` of kp and kd, the integrator as fast as the loop allows (for the default
    kp and kd 2.5, roots at -1, -1, -2.5 1/s), and follows a user's kp and kd; a number is
    used as given (`integral_gain` is the one flown, and the one a run's scenario.json
    writes). tilt_max [rad] of the
    commanded thrust direction. spin_limit [rad/s]: the largest body rate the steady spin
    may have (a gyro's range; the opposite rotor is kept to stay within it where physics
    allows). boost: while the body rate |(p, q)| exceeds boost_rate [rad/s] within
    boost_time [s] of the switch (the recovery), the rotors left run at least at this
    fraction of their maximum thrust: faster rotors carry more momentum, and the gyroscopic
    coupling through which the one torque axis damps the other grows with it; but at most
    boost_max_g times m g (on `physical` 0.8 of the pair's top thrust is 1.47 m g; on a
    vehicle with thrust-to-weight 5 it would be 2 m g, and the vehicle climbs metres).
    thrust_use: the position loop's thrust vector asks for at most this share of the
    largest collective the rotors left can give in the present spin's distribution, the
    vertical force first and the horizontal what is left (as PX4's position control does
    with its MPC_THR_MAX, but without its horizontal margin MPC_THR_XY_MARG, which lost
    more flights: docs/spinning-flight.md, section 3); 1 asks for no more than the rotors
    have. inertia_error: near the uncontrollable spin r* the two-rotor gains are chosen in
    flight among designs for I_z - (I_x + I_y) / 2 off the model's by up to this fraction
    (N_HYP = 13 hypotheses), by the coupling measured from the gyro since the switch (0: the
    model's design only; default 0.6: about 2.2 sigma of that difference for inertia known
    to 10 % per moment, 4.4 sigma for 5 %; docs/spinning-flight.md, section 2).
    asymmetry_error: each principal moment may be off by this fraction (independently) when
    the weight on the rates is raised against the asymmetric window (`rate_weight`; 0:
    q_rate as given). pair_only (off by default): where the two-input law would ask the
    opposite rotor for less than no thrust, the pair's own one-input design takes over, in
    full only past the adaptive band's largest r* (inertia_error; `pair_only_spin`). It
    tracks better on most vehicles and loses a few more (docs/spinning-flight.md, 3).
    vertical_scale: the vertical position loop's roots are this many times the horizontal
    loop's (kp, kd, ki times its square, itself and its cube), where the rotors have room
    for the extra vertical force after the horizontal demand and the thrust axis is within
    half the vehicle's tilt_max_deg of the vertical; fading to 1 at tilt_max_deg (the
    force a tilted axis adds leaks sideways). 1: one loop for all three axes.
    feedforward: the position loop adds the model's body drag at the path's velocity and
    asks for the path's acceleration the thrust axis's lag ahead (`direction_lag`, a + tau
    j); off: the path's acceleration alone, as before 2026-12-24 (docs/spinning-flight.md,
    section 5).
    """

    q_rate: Weight = 1.1
    q_axis: Weight = 700.0
    q_input: Weight = 0.0556
    r_input: Annotated[float, bounds(gt=0.0, le=1e8)] = 139.0
    kp: Annotated[float, bounds(0.0, 1e3)] = POS_KP
    kd: Annotated[float, bounds(0.0, 1e3)] = POS_KD
    ki: Annotated[float, bounds(0.0, 1e3)] | None = None  # None: default_ki(kp, kd)
    tilt_max: Annotated[float, bounds(0.0, 1.5)] = 0.8
    spin_limit: Annotated[float, bounds(gt=0.0, le=1e4)] = 0.9 * np.radians(2000.0)
    boost: Annotated[float, bounds(0.0, 1.0)] = 0.8
    boost_rate: Annotated[float, bounds(0.0, 1e3)] = 5.0
    boost_time: Annotated[float, bounds(0.0, 60.0)] = 1.0
    boost_max_g: Annotated[float, bounds(0.0, 100.0)] = 1.5
    thrust_use: Annotated[float, bounds(gt=0.0, le=1.0)] = 1.0
    inertia_error: Annotated[float, bounds(0.0, 0.6)] = 0.6
    asymmetry_error: Annotated[float, bounds(0.0, 0.6)] = 0.3
    pair_only: Flag = False
    vertical_scale: Annotated[float, bounds(1.0, 10.0)] = VERTICAL_SCALE
    feedforward: Flag = True

    def __post_init__(self) -> None:
        # Routh: s^3 + kd s^2 + kp s + ki has every root in the left half-plane iff kp, kd,
        # ki > 0 and ki < kp kd (ki = 0: no integrator, the PD part alone, which needs kp,
        # kd > 0: kd = 0 leaves an undamped oscillation, kp = 0 no hold on the position).
        for name in ("kp", "kd"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"SpinConfig {name}={getattr(self, name):g} must be above 0: "
                                 "the position loop would not return to the path")
        ki = self.integral_gain
        if ki > 0.0 and not ki < self.kp * self.kd:
            raise InputError(f"SpinConfig ki={ki:g} must be below kp*kd="
                             f"{self.kp * self.kd:g}: the position loop would be unstable")

    @property
    def integral_gain(self) -> float:
        """The position loop's ki [1/s^3] as flown: ki, or default_ki(kp, kd) if None."""
        return default_ki(self.kp, self.kd) if self.ki is None else self.ki


def vertical_scale_cosines(v: Vehicle) -> tuple[float, float]:
    """cos of the thrust axis's tilt below which SpinConfig.vertical_scale is full (half the
    vehicle's tilt_max_deg) and of the tilt from which it is 1 (tilt_max_deg)."""
    full, none = np.radians(0.5 * v.tilt_max_deg), np.radians(v.tilt_max_deg)
    return float(np.cos(full)), float(np.cos(none))


@jit_inline
def vertical_scale_at(sc, n_up):
    """The vertical loop's root scale for the thrust axis's vertical component n_up: full
    within half tilt_max_deg, 1 from tilt_max_deg, linear in the cosine between."""
    c_full, c_none = sc[S_VCOS], sc[S_VCOS + 1]
    w = min(1.0, max(0.0, (n_up - c_none) / (c_full - c_none)))
    return 1.0 + (sc[S_VSCALE] - 1.0) * w


@jit_inline
def vertical_force(fz, dfz, t_use, horiz):
    """The vertical force [N] with the stiffer vertical loop's extra dfz [N] on the common
    loop's fz [N]: a decrease in full, an increase only within the room sqrt(t_use^2 -
    horiz^2) that the horizontal demand horiz [N] leaves of the usable thrust t_use [N]
    (never below fz)."""
    if dfz > 0.0:
        return max(fz, min(fz + dfz, np.sqrt(max(t_use * t_use - horiz * horiz, 0.0))))
    return fz + dfz


@jit_inline
def stiff_integral(extra, common):
    """The stiffer vertical loop's extra integral acceleration extra [m/s^2], kept so that
    with the common loop's integral acceleration common [m/s^2] the sum stays within
    +-INT_AUTHORITY."""
    return min(INT_AUTHORITY - common, max(-INT_AUTHORITY - common, extra))


def loop_rate(kp: float, kd: float, ki: float) -> float:
    """The slowest decay rate [1/s] of the position loop s^3 + kd s^2 + kp s + ki (its
    roots' largest real part, negated; 0 if the loop does not decay)."""
    return max(0.0, -float(np.max(np.roots([1.0, kd, kp, ki]).real)))


def vertical_integrator_start(cfg: SpinConfig) -> float:
    """Time after the switch [s] from which the vertical position integrator runs: the boost
    window plus one time constant of the vertical loop's slowest root, vertical_scale times
    the common loop's (the climb the boost causes is not a force to learn; integrated, the
    study's height lost went 0.051-0.053 -> 0.069-0.082 m)."""
    rate = cfg.vertical_scale * loop_rate(cfg.kp, cfg.kd, cfg.integral_gain)
    return cfg.boost_time + (1.0 / rate if rate > 0.0 else np.inf)


HEADROOM = 0.9  # a rotor of the steady spin may run up to this fraction of its maximum


@dataclasses.dataclass(frozen=True)
class RecoveryPlan:
    """What the rotors left do after losing rotor `lost`: the steady relaxed hover (rho = 0:
    two rotors), the spin r_on [rad/s] past which the opposite rotor comes in, and whether
    the steady spin meets the spin limit and the speed headroom (feasible)."""

    lost: int
    steady: RelaxedHover
    r_on: float
    feasible: bool

    @property
    def rho(self) -> float:
        return self.steady.rho


def _limit_ratios(eq: RelaxedHover, cfg: SpinConfig) -> tuple[float, float]:
    """(body rate / spin limit, fastest rotor's share of its top speed / HEADROOM): > 1
    misses that limit."""
    return eq.body_rate / cfg.spin_limit, (1.0 / eq.thrust_margin) / HEADROOM


def _miss(eq: RelaxedHover, cfg: SpinConfig) -> float:
    """How far a steady spin is from the limits: > 1 misses the spin limit or the headroom;
    a rotor beyond its maximum speed (no hover at all) counts beyond any spin (1e6 +)."""
    if not np.isfinite(eq.spin) or eq.residual > 1e-6 or eq.rho < 0:
        return np.inf
    if eq.thrust_margin < 1.0:
        return 1e6 / eq.thrust_margin
    return max(_limit_ratios(eq, cfg))


@lru_cache(maxsize=256)
def recovery_plan(v: Vehicle, lost: int, cfg: SpinConfig) -> RecoveryPlan:
    """Two rotors if their steady spin is within cfg.spin_limit (body rate) with every rotor
    within HEADROOM of its maximum speed; else three: the fastest steady spin between
    r_on and the limit (RHO_STEPS tried, the opposite rotor's thrust balancing yaw) that
    meets both, or if none does, the one that misses least (the larger of the two ratios
    to their limits). r_on = SPIN_ON_OVER_STAR times the uncontrollable spin."""
    two = spinning_equilibrium(v, lost)
    star = abs(uncontrollable_spin(v, lost))
    sign = np.sign(two.spin) or 1.0
    r_on = SPIN_ON_OVER_STAR * star
    best = (_miss(two, cfg), two)
    if best[0] > 1.0:
        top = min(abs(two.spin), cfg.spin_limit)
        spins = list(np.linspace(top, r_on, RHO_STEPS)[:-1])
        if np.isfinite(two.spin) and abs(two.spin) > top:  # beyond the limit, if need be
            spins += list(np.geomspace(top, abs(two.spin), RHO_STEPS)[1:-1])
        guess = None
        for r in spins:
            if r < top and best[0] <= 1.0:
                break
            eq = relaxed_hover(v, lost, rho=None, spin=float(sign * r), guess=guess)
            guess = eq if eq.residual < 1e-6 else None
            miss = _miss(eq, cfg)
            if miss < best[0] - 1e-12:
                best = (miss, eq)
    miss, eq = best
    if not np.isfinite(miss):
        raise InputError(f"vehicle {v.name!r}: the spinning controller finds no relaxed hover "
                         f"after losing rotor {lost}")
    r_on = min(r_on, 0.8 * abs(eq.spin))
    return RecoveryPlan(lost, eq, float(r_on), bool(miss <= 1.0))


RHO_OVER = 1.5  # past the steady spin the opposite rotor's ratio keeps growing, to this x rho


def _rho_at(plan: RecoveryPlan, r: float) -> float:
    """The opposite rotor's ratio scheduled on the spin r: 0 below r_on, x^2 of the way
    x = (r - r_on) / (r_steady - r_on) to the plan's rho, then growing on (2 x - 1) up to
    RHO_OVER rho, so that a faster spin meets a braking yaw torque even without yaw drag."""
    if plan.rho == 0.0:
        return 0.0
    full = abs(plan.steady.spin)
    x = (r * np.sign(plan.steady.spin) - plan.r_on) / max(full - plan.r_on, 1e-9)
    if x <= 0.0:
        return 0.0
    s = x * x if x <= 1.0 else 2.0 * x - 1.0
    return plan.rho * min(s, RHO_OVER)


def input_basis(v: Vehicle, lost: int) -> np.ndarray:
    """(4, N_IN): thrust-difference directions that leave the collective unchanged: column
    0 the pair's difference, column 1 the pair against the opposite rotor."""
    a, c = v.remaining_pair(lost)
    o = v.opposite(lost)
    N = np.zeros((N_ROTORS, N_IN))
    N[a - 1, 0], N[c - 1, 0] = 1 / np.sqrt(2), -1 / np.sqrt(2)
    N[a - 1, 1] = N[c - 1, 1] = 1 / np.sqrt(6)
    N[o - 1, 1] = -2 / np.sqrt(6)
    return N


@dataclasses.dataclass(frozen=True)
class DesignPoint:
    """The quasi-equilibrium at spin r and its linear model: z' = A z + B du_cmd, z = (dp,
    dq, e1, e2, du (m)); axis n and basis (t1, t2) of the plane across it, in the body; the
    thrust distribution d (sums to 1); m inputs (1: two rotors, 2: three)."""

    r: float
    hover: RelaxedHover
    axis: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    dist: np.ndarray
    A: np.ndarray
    B: np.ndarray
    m: int


@lru_cache(maxsize=4096)  # the plain and the raised tables share their design points
def design_point(v: Vehicle, lost: int, r: float, plan: RecoveryPlan,
                 guess: RelaxedHover | None = None) -> DesignPoint:
    """Linearisation about the relaxed hover frozen at spin r (see the module docstring):

    (p', q') = J_w (dp, dq) + J_u du          (rate rows of Eq. 8, by central differences)
    e' = t_i . (de x w_eq + n x dw)            (h' = h x w, h = R^T n_des, e = (t1, t2) . h)
    du' = K_m (du_cmd - du)                    (first-order motors, Eq. 15)
    """
    rho = _rho_at(plan, r)
    eq = relaxed_hover(v, lost, rho, spin=r, guess=guess)
    m = 1 if rho == 0.0 else 2
    N = input_basis(v, lost)[:, :m]
    f0 = np.array(eq.thrusts)
    w0 = np.array(eq.rates)
    n = 4 + m
    A = np.zeros((n, n))
    A[:2, :2], A[:2, 4:] = _rate_rows(v, w0, f0, N)
    axis = eq.axis
    t1 = np.array([1.0, 0.0, 0.0]) - axis[0] * axis
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    basis = (t1, t2)
    for i in range(2):
        for j in range(2):
            A[2 + i, 2 + j] = basis[i] @ np.cross(basis[j], w0)
        A[2 + i, 0] = basis[i] @ np.cross(axis, [1.0, 0.0, 0.0])
        A[2 + i, 1] = basis[i] @ np.cross(axis, [0.0, 1.0, 0.0])
    km = v.km_up
    B = np.zeros((n, m))
    for j in range(m):
        A[4 + j, 4 + j] = -km
        B[4 + j, j] = km
    dist = f0 / f0.sum()
    return DesignPoint(float(r), eq, axis, t1, t2, dist, A, B, m)


def _rate_rows(v: Vehicle, w0: np.ndarray, f0: np.ndarray,
               N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d(p', q')/d(p, q) and d(p', q')/d(du) (du along the columns of N, in units of m g) of
    the rate rows of Eq. (8) at body rate w0 and thrusts f0, by central differences."""
    vp = v.pack()
    mg = v.mass_kg * v.gravity_m_s2
    h = JACOBIAN_STEP
    Jw, Ju = np.zeros((2, 2)), np.zeros((2, N.shape[1]))
    for j in range(2):
        dw = np.zeros(3)
        dw[j] = h
        hi = _rates_dot(v, vp, w0 + dw, f0)
        lo = _rates_dot(v, vp, w0 - dw, f0)
        Jw[:, j] = (hi[0] - lo[0]) / (2 * h), (hi[1] - lo[1]) / (2 * h)
    for j in range(N.shape[1]):
        hi = _rates_dot(v, vp, w0, f0 + N[:, j] * h * mg)
        lo = _rates_dot(v, vp, w0, f0 - N[:, j] * h * mg)
        Ju[:, j] = (hi[0] - lo[0]) / (2 * h), (hi[1] - lo[1]) / (2 * h)
    return Jw, Ju


def reduced_model(v: Vehicle, lost: int, r: float,
                  cfg: SpinConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of `design_point` at spin r under the plan of cfg (default SpinConfig())."""
    plan = recovery_plan(v, lost, cfg or SpinConfig())
    d = design_point(v, lost, r, plan)
    return d.A, d.B


def _lqr(d: DesignPoint, cfg: SpinConfig, q_rate: float | None = None) -> np.ndarray:
    """LQR gains of design d with cfg's weights (q_rate in place of cfg.q_rate if given)."""
    q = cfg.q_rate if q_rate is None else q_rate
    Q = np.diag([q, q, cfg.q_axis, cfg.q_axis] + [cfg.q_input] * d.m)
    Rw = cfg.r_input * np.eye(d.m)
    P = solve_continuous_are(d.A, d.B, Q, Rw)
    return np.linalg.solve(Rw, d.B.T @ P)


def spin_grid(plan: RecoveryPlan) -> np.ndarray:
    """The spin rates [rad/s] of the gain table, in the spin's direction: N_GRID points from
    GRID_LOW to GRID_HIGH times the planned steady spin, the steady spin one of them (where
    the tables settle: `flown_spin`). On three rotors r_on is one too, exactly (the share of
    the opposite rotor is 0 there and the design has one input: `design_point`), the step
    stretched so that a whole number of steps spans r_on to the steady spin and the grid
    shifted by less than half a step. The tick interpolates the table, so without a point at
    r_on the opposite rotor came in a step below it (docs/spinning-flight.md, section 1)."""
    top = abs(plan.steady.spin)
    step = (GRID_HIGH - GRID_LOW) * top / (N_GRID - 1)
    if plan.rho == 0.0:
        return np.sign(plan.steady.spin) * (GRID_LOW * top + step * np.arange(N_GRID))
    n = max(1, round((top - plan.r_on) / step))
    step = (top - plan.r_on) / n
    on = round((plan.r_on - GRID_LOW * top) / step)
    rs = plan.r_on + step * (np.arange(N_GRID) - on)
    rs[on], rs[on + n] = plan.r_on, top
    return np.sign(plan.steady.spin) * rs


def gain_table(v: Vehicle, lost: int, cfg: SpinConfig) -> tuple[np.ndarray, list[DesignPoint],
                                                                  np.ndarray]:
    """The design points and LQR gains K (N_GRID, N_IN, N_Z) on the spin grid (rs, ascending
    in |r| along the spin's direction) for the loss of rotor `lost`. The nearest good point's
    design is held where no gain exists (near the uncontrollable spin); where it explodes
    next to it (the gain matrix's norm, or on two rotors the gain on the unactuated rate,
    above GAIN_CAP times its median over the table's points of that kind); where the
    quasi-equilibrium has no solution (residual above 1e-6, e.g. an axis tilted past 60
    degrees); where its axis leans more than the steady hover's by TILT_SLACK_DEG (or by the
    spin-up's forced tilt, Vehicle.spin_up_tilt) while other points do not; and where it
    needs a rotor beyond its top speed while other points do not. Below r* the two-rotor
    gains are capped (`_cap_unactuated`)."""
    rs, points, K, _ = _gain_tables(v, lost, cfg)
    return rs, points, K


def _gain_tables(v: Vehicle, lost: int, cfg: SpinConfig) -> tuple[
        np.ndarray, list[DesignPoint], np.ndarray, np.ndarray]:
    """gain_table's (rs, points, K) and what the cap removed, K_lqr - K (same shape)."""
    return _tables(v, lost, cfg)[:4]


def _tables(v: Vehicle, lost: int, cfg: SpinConfig, raised: Raise | None = None) -> tuple[
        np.ndarray, list[DesignPoint], np.ndarray, np.ndarray, list[DesignPoint | None]]:
    """_gain_tables' four and each grid spin's own design (None where its quasi-equilibrium
    has no solution), for `hypotheses`; raised: the rate weight of `rate_weight` over the
    trap window (`_raise`), or None."""
    plan = recovery_plan(v, lost, cfg)
    rs = spin_grid(plan)
    points: list[DesignPoint | None] = []
    own: list[DesignPoint | None] = [None] * N_GRID
    K = np.full((N_GRID, N_IN, N_Z), np.nan)
    guess = None
    order = np.argsort(np.abs(rs))  # continuation outwards from r = 0
    chosen: dict[int, DesignPoint] = {}
    for i in order:
        d = design_point(v, lost, float(rs[i]), plan, guess)
        if d.hover.residual > 1e-6:
            continue
        guess = d.hover
        own[int(i)] = d
        try:
            k = _lqr(d, cfg, _at(raised, float(rs[i])))
        except (np.linalg.LinAlgError, ValueError):
            continue  # not stabilisable at this spin rate (see uncontrollable_spin)
        chosen[int(i)] = d
        K[i] = 0.0
        K[i, :d.m, :4] = k[:, :4]
        K[i, :d.m, 4:4 + d.m] = k[:, 4:]
    norms = np.linalg.norm(K.reshape(N_GRID, -1), axis=1)
    ok = np.isfinite(norms)
    if not ok.any():
        raise InputError(f"vehicle {v.name!r}: no spin rate admits an LQR gain after losing "
                         f"rotor {lost}")
    ok &= norms <= GAIN_CAP * np.median(norms[ok])
    # Near r* the frozen LQR answers the vanishing coupling with a gain on the unactuated rate
    # ~ 1 / coupling: at one grid point it can explode while the norm hardly moves.
    two = ok & np.array([i in chosen and chosen[i].m == 1 for i in range(N_GRID)])
    if two.sum() >= 3:
        k_u = np.array([abs(K[i, 0, :2] @ _unactuated(chosen[i])[0]) if two[i] else 0.0
                        for i in range(N_GRID)])
        ok &= ~(two & (k_u > GAIN_CAP * np.median(k_u[two])))
    # Near r* a frame whose pair is not symmetric about the centre of mass balances its
    # roll and pitch only with large transverse rates: the quasi-equilibrium's axis leans far
    # from body z (49 degrees at 0.6 rad/s on a stretched X whose steady hover leans 2), and
    # flying to it commands the pair's whole difference at the switch. No design point leans
    # more than the steady hover by TILT_SLACK_DEG, or by the tilt the spin-up forces anyway
    # where the centre of mass is outside the rotors left (Vehicle.spin_up_tilt).
    # (As with the rotors' reach below: only while some design qualifies.)
    lean = plan.steady.tilt_deg + max(TILT_SLACK_DEG, v.spin_up_tilt(lost))
    upright = ok & np.array([i in chosen and chosen[i].hover.tilt_deg <= lean
                             for i in range(N_GRID)])
    if upright.any():
        ok = upright
    # A hover the rotors cannot carry is no design point while there is one they can.
    carried = ok & np.array([i in chosen and chosen[i].hover.thrust_margin >= 1.0
                             for i in range(N_GRID)])
    if carried.any():
        ok = carried
    good = np.flatnonzero(ok)
    for i in range(N_GRID):
        j = i if ok[i] else int(good[np.argmin(np.abs(good - i))])
        K[i] = K[j]
        points.append(chosen[j])
    lqr = K.copy()
    _cap_unactuated(v, lost, plan, rs, points, K)
    return rs, points, K, lqr - K, own  # type: ignore[return-value]


def flown_spin(v: Vehicle, lost: int, cfg: SpinConfig) -> tuple[float, float, float]:
    """Where the spin flown on the gain tables settles after losing rotor `lost`: (|r|, the
    body rate |(p, q, r)| and the largest rate on one gyro axis, max |p|, |q|, |r|) [rad/s]
    at the first spin, up from r = 0, past which the yaw acceleration of the tables'
    quasi-equilibria (each grid spin's own `design_point`) brakes instead of speeding the
    spin up; linear between grid spins; nan where that is not within the grid.

    On two rotors and where I_x = I_y it is the plan's steady spin. Elsewhere it need not
    be: the quasi-equilibrium at the plan's ratio and spin is the least (p, q) that balances
    roll, pitch and the weight, the plan's the least that balances yaw too, and where
    I_x != I_y the yaw term (I_x - I_y) p q differs between them (docs/spinning-flight.md,
    section 5; a 0.65 kg racer: planned 28.6, this 34.9, flown 33.8 rad/s in a hover)."""
    rs, _, _, _, own = _tables(v, lost, cfg)
    sign = np.sign(recovery_plan(v, lost, cfg).steady.spin) or 1.0
    vp = v.pack()
    prev: tuple[np.ndarray, float] | None = None
    for i in np.argsort(np.abs(rs)):
        d = own[int(i)]
        if d is None or sign * rs[i] <= 0.0:
            continue
        w = np.array(d.hover.rates)
        acc = sign * float(_rates_dot(v, vp, w, np.array(d.hover.thrusts))[2])
        if prev is not None and prev[1] > 0.0 >= acc:
            x = prev[1] / (prev[1] - acc)
            w = (1.0 - x) * prev[0] + x * w
            return float(abs(w[2])), float(np.linalg.norm(w)), float(np.abs(w).max())
        prev = (w, acc)
    return np.nan, np.nan, np.nan


def direction_lag(d: DesignPoint, k: np.ndarray) -> float:
    """How late [s] the primary axis follows a desired direction that turns at a constant
    rate in the earth frame, under gains k (N_IN x N_Z, `_tables`) at design d: tau with
    n = n_des - tau n_des' in the steady state (the isotropic part of the 2 x 2 response;
    inf if the closed loop is not stable).

    In the body, h = R^T n_des obeys h' = h x w + R^T n_des', so a constant earth-frame
    n_des' enters e' (`design_point`) as an input turning at the spin w_n = w . n; with
    J the quarter turn about n, that input is Re{(I + jJ) c e^(j w_n t)} and the error
    Re{C (j w_n - A_cl)^-1 E (I + jJ)} c (E the e rows, A_cl = A - B k)."""
    n = 4 + d.m
    a_cl = d.A - d.B @ k[:d.m, :n]  # K's rows: (dp, dq, e1, e2) then the d.m inputs' own
    if np.linalg.eigvals(a_cl).real.max() >= 0.0:
        return np.inf
    w_n = float(np.asarray(d.hover.rates) @ d.axis)
    e_rows = np.zeros((n, 2))
    e_rows[2, 0] = e_rows[3, 1] = 1.0
    quarter = np.array([[0.0, -1.0], [1.0, 0.0]])
    resp = np.real(e_rows.T @ np.linalg.solve(1j * w_n * np.eye(n) - a_cl,
                                              e_rows @ (np.eye(2) + 1j * quarter)))
    return float(0.5 * (resp[0, 0] + resp[1, 1]))


def lag_limit(cfg: SpinConfig) -> float:
    """The largest axis lag [s] fed forward: one time constant of the position loop's
    slowest root (of its PD part where ki = 0). The attitude loop serves the position loop;
    lagging more than the latter's own time constant, it is no small correction, and
    a + tau j (a first-order prediction) is not fed forward. 1 s for the defaults."""
    ki = cfg.integral_gain
    rate = (loop_rate(cfg.kp, cfg.kd, ki) if ki > 0.0
            else -float(np.max(np.roots([1.0, cfg.kd, cfg.kp]).real)))
    return 1.0 / rate if rate > 0.0 else np.inf


def steady_lag(r: float, rs: np.ndarray, points: list, K: np.ndarray, limit: float) -> float:
    """`direction_lag` [s] of the table (rs, points, K of `_tables`) at its grid spin
    nearest r, the |spin| [rad/s] it settles at (`flown_spin`); 0 where it does not settle
    (r nan), or where the loop there is not stable or the lag is past limit [s]
    (`lag_limit`)."""
    if not np.isfinite(r):
        return 0.0
    i = int(np.argmin(np.abs(np.abs(rs) - r)))
    tau = direction_lag(points[i], K[i])
    return tau if 0.0 <= tau <= limit else 0.0


def differential_authority(v: Vehicle, lost: int, d: DesignPoint) -> float:
    """The largest pair difference |du| [m g] (input 0) that keeps every working rotor of
    design d (rotor `lost` gone) inside [0, its top thrust] at the collective m g: how far
    the linear design holds before an input saturates."""
    mg = v.mass_kg * v.gravity_m_s2
    basis = input_basis(v, lost)
    top = v.thrust_coefficients * v.speed_max_rad_s ** 2
    lim = np.inf
    for i in range(N_ROTORS):
        if d.dist[i] > 1e-9 and abs(basis[i, 0]) > 0.0:
            f0 = d.dist[i] * mg
            lim = min(lim, min(f0, top[i] - f0) / (mg * abs(basis[i, 0])))
    return float(lim)


def _unactuated(d: DesignPoint) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of the rate (p, q) the pair's input does not drive and of the tilt error
    (e1, e2) that rate drives (two rotors: one input)."""
    a = d.A[:2, 4] / np.linalg.norm(d.A[:2, 4])
    u = np.array([-a[1], a[0]])
    eu = d.A[2:4, :2] @ u
    return u, eu / np.linalg.norm(eu)


def _cap_unactuated(v: Vehicle, lost: int, plan: RecoveryPlan, rs: np.ndarray,
                    points: list, K: np.ndarray) -> None:
    """Cap the feedback of the unactuated rate, and of the tilt it drives, below the
    uncontrollable spin r* at its size in the design at the steady spin (two rotors).

    Spinning up from r = 0, the rate across the pair's torque axis couples to the actuated
    one only through (I_z - I_x) r + J_tp Omega: weak, and of the sign it loses at r*. The
    LQR frozen there answers that rate with a gain ~ 1 / coupling (50 times the steady
    design's on `physical`, 23 times with J_tp = 6.5e-6); a rate left by a late switch then
    commands an actuated rate that tips the vehicle over (docs/spinning-flight.md,
    section 2)."""
    r_star = uncontrollable_spin(v, lost)
    levels = _cap_levels(rs, points, K, plan)
    if r_star == 0.0 or levels is None:
        return
    for i, d in enumerate(points):
        if not 0.0 <= rs[i] / r_star < 1.0 or d.m != 1:
            continue
        _cap_row(K[i, 0], d, *levels)


def _cap_levels(rs: np.ndarray, points: list, K: np.ndarray,
                plan: RecoveryPlan) -> tuple[float, float] | None:
    """The cap's levels: the steady design's gains on the unactuated rate and on the tilt it
    drives (None where the steady design has three rotors)."""
    i_eq = int(np.argmin(np.abs(rs - plan.steady.spin)))
    if points[i_eq].m != 1:
        return None
    u, eu = _unactuated(points[i_eq])
    return abs(K[i_eq, 0, :2] @ u), abs(K[i_eq, 0, 2:4] @ eu)


def _cap_row(k: np.ndarray, d: DesignPoint, k_rate: float, k_tilt: float) -> None:
    """Cap the one input's gains k on (dp, dq, e1, e2) at the levels (in place)."""
    u, eu = _unactuated(d)
    kr, ke = k[:2] @ u, k[2:4] @ eu
    if abs(kr) > k_rate:
        k[:2] -= (kr - np.sign(kr) * k_rate) * u
    if abs(ke) > k_tilt:
        k[2:4] -= (ke - np.sign(ke) * k_tilt) * eu


N_HYP = 13  # inertia hypotheses of the adaptive band, evenly over +-inertia_error (0.1 apart
# at the default 0.6, as 7 were at 0.3: docs/spinning-flight.md, section 3, "The band
# widened")
N_HK = 5  # their gains on (dp, dq, e1, e2, du1) of the one input
BAND_WIDEN = 1.1  # the band spans the hypotheses' r*, this factor wider on each side
TRAP_LATCH = 0.4  # the raised tables fly past this fraction of trap_rate at the switch: the
# recovery's first swing is 2.5-6 times the transverse rate the switch finds (measured)


def hypothesis_vehicle(v: Vehicle, g: float) -> Vehicle:
    """v with I_z - (I_x + I_y) / 2 times (1 + g) (I_z held inside the triangle
    inequality)."""
    from ..plant.disturbances import scaled_inertia

    ix, iy, iz = v.inertia_kg_m2
    im = 0.5 * (ix + iy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scaled_inertia(v, (1.0, 1.0, (im + (iz - im) * (1.0 + g)) / iz))


@dataclasses.dataclass(frozen=True)
class Hypotheses:
    """Per grid point of a two-rotor table: the unit directions a (the pair's input drives
    it) and u (across it) in the (p, q) plane, the unactuated coupling c = u . J_w a [1/s] of
    the model and its slope dc/dg in the hypothesis g, the collective's effect on (u . w)'
    [rad/s^2 per m g], the coupling of (u . w)' to u . w itself [1/s], the slope of c in the
    net rotor speed (Eq. 9: the rotors' momentum) [1/s per rad/s], that speed [rad/s] and
    the collective [m g] at the design, whether the point is in the band, and the LQR gains
    (N_HYP, N_HK) designed for each hypothesis."""

    u: np.ndarray
    a: np.ndarray
    c0: np.ndarray
    dc: np.ndarray
    ct: np.ndarray
    cuu: np.ndarray
    dct: np.ndarray
    om0: np.ndarray
    t0: np.ndarray
    band: np.ndarray
    K: np.ndarray


DC_STEP = 0.02  # [-] step in g for the coupling's slope dc/dg at the model
OM_STEP = 0.05  # relative change of the design's thrusts for c's slope in the rotor speed


def hypotheses(v: Vehicle, lost: int, cfg: SpinConfig, rs: np.ndarray,
               points: list[DesignPoint], K_model: np.ndarray,
               own: list[DesignPoint | None], raised: Raise | None = None) -> Hypotheses:
    """The adaptive band's tables (see SpinConfig.inertia_error): at each two-rotor point of
    the grid, its own design (`_tables`) for each of N_HYP inertia hypotheses, linearised at
    the model's quasi-equilibrium (the hypothesis changes the rate rows of Eq. 8 only). The
    band: the spins between the smallest and largest r* of the hypotheses (where c changes
    sign), BAND_WIDEN wider each side, and only where every hypothesis has a gain."""
    u, a = np.zeros((N_GRID, 2)), np.zeros((N_GRID, 2))
    c0, dc, ct, cuu, dct, om0, t0 = (np.zeros(N_GRID) for _ in range(7))
    band = np.zeros(N_GRID, dtype=bool)
    K = np.zeros((N_GRID, N_HYP, N_HK))
    G = cfg.inertia_error
    if G <= 0.0:
        return Hypotheses(u, a, c0, dc, ct, cuu, dct, om0, t0, band, K)
    gs = np.linspace(-G, G, N_HYP)
    vhs = [hypothesis_vehicle(v, float(g)) for g in gs]
    plan = recovery_plan(v, lost, cfg)
    N = input_basis(v, lost)[:, :1]
    mg = v.mass_kg * v.gravity_m_s2
    cs = np.full((N_GRID, N_HYP), np.nan)
    rows: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}  # each hypothesis's rate rows
    designs = [d if d is not None and d.m == 1 and p.m == 1 else None
               for d, p in zip(own, points, strict=True)]
    for i, d in enumerate(designs):
        if d is None:
            continue
        w0, f0 = np.array(d.hover.rates), np.array(d.hover.thrusts)
        jw, ju = _rate_rows(v, w0, f0, N)
        a[i] = ju[:, 0] / np.linalg.norm(ju[:, 0])
        u[i] = (-a[i, 1], a[i, 0])
        for h, vh in enumerate(vhs):
            rows[i, h] = _rate_rows(vh, w0, f0, N)
            cs[i, h] = u[i] @ rows[i, h][0] @ a[i]
        c0[i], cuu[i] = u[i] @ jw @ a[i], u[i] @ jw @ u[i]
        # c's slope in g at the model, from g = -DC_STEP: the secant over +-G is shorter
        # where the triangle inequality holds I_z of the largest hypotheses down (`physical`
        # from g = 0.38), and an estimate scaled by it is biased outwards.
        c_lo = u[i] @ _rate_rows(hypothesis_vehicle(v, -DC_STEP), w0, f0, N)[0] @ a[i]
        dc[i] = (u[i] @ jw @ a[i] - c_lo) / DC_STEP
        ct[i] = u[i] @ _rate_rows(v, w0, f0, (f0 / f0.sum())[:, None])[1][:, 0]
        up, dn = (u[i] @ _rate_rows(v, w0, f0 * (1.0 + s), N)[0] @ a[i]
                  for s in (OM_STEP, -OM_STEP))
        dct[i] = (up - dn) / (_net(v, f0 * (1.0 + OM_STEP)) - _net(v, f0 * (1.0 - OM_STEP)))
        om0[i], t0[i] = _net(v, f0), f0.sum() / mg
    # r* of each hypothesis: where its coupling changes sign along the grid; below it the
    # coupling has the sign it has at r = 0.
    ok = np.isfinite(cs[:, 0])
    i0 = int(np.argmin(np.where(ok, np.abs(rs), np.inf)))
    c_start = cs[i0]
    stars = []
    for h in range(N_HYP):
        c = cs[:, h]
        for i in range(N_GRID - 1):
            if ok[i] and ok[i + 1] and c[i] * c[i + 1] <= 0.0 and c[i] != c[i + 1]:
                stars.append(abs(rs[i] + (rs[i + 1] - rs[i]) * c[i] / (c[i] - c[i + 1])))
    if not stars:
        return Hypotheses(u, a, c0, dc, ct, cuu, dct, om0, t0, band, K)
    lo, hi = min(stars) / BAND_WIDEN, max(stars) * BAND_WIDEN
    # Below its own r* a hypothesis's gains are capped as the model's are (_cap_unactuated).
    levels = _cap_levels(rs, points, K_model, plan)
    # A gain that explodes next to a hypothesis's r* is held at its nearest good neighbour's,
    # by the model table's rule (GAIN_CAP times the table's medians, _gain_tables).
    two = [i for i in range(N_GRID) if points[i].m == 1]
    norm_cap = GAIN_CAP * np.median(np.linalg.norm(K_model.reshape(N_GRID, -1), axis=1))
    ku_cap = GAIN_CAP * np.median([abs(K_model[i, 0, :2] @ _unactuated(points[i])[0])
                                   for i in two])
    good = np.zeros((N_GRID, N_HYP), dtype=bool)
    spin_sign = np.sign(plan.steady.spin)
    for i in range(N_GRID):
        d = designs[i]
        if d is None or rs[i] * spin_sign <= 0.0 or not lo <= abs(rs[i]) <= hi:
            continue
        band[i] = True
        w0, f0 = np.array(d.hover.rates), np.array(d.hover.thrusts)
        for h in range(N_HYP):
            A = d.A.copy()
            A[:2, :2], A[:2, 4:] = rows[i, h]
            dh = dataclasses.replace(d, A=A)
            try:
                k = _lqr(dh, cfg, _at(raised, float(rs[i])))[0]
            except (np.linalg.LinAlgError, ValueError):
                continue  # not stabilisable: this hypothesis's r*
            if levels is not None and cs[i, h] * c_start[h] > 0.0:
                _cap_row(k, dh, *levels)
            K[i, h] = k[:N_HK]
            good[i, h] = (np.linalg.norm(k) <= norm_cap
                          and abs(k[:2] @ _unactuated(dh)[0]) <= ku_cap)
    for h in range(N_HYP):
        ok = np.flatnonzero(good[:, h])
        for j in np.flatnonzero(band & ~good[:, h]):
            if ok.size == 0:
                band[j] = False
            else:
                K[j, h] = K[ok[np.argmin(np.abs(ok - j))], h]
    # The model's own hypothesis (g = 0) flies the model's table.
    K[band, N_HYP // 2] = K_model[band, 0, :N_HK]
    K[~band] = 0.0
    return Hypotheses(u, a, c0, dc, ct, cuu, dct, om0, t0, band, K)


L_FEASIBLE, L_SPIN, L_SPEED = 0, 1, 2  # columns of recovery_limits
# and of the plan table behind it: the rotors left (1-based, the pair then the opposite; 0
# none), the steady spin [rad/s], its body rate [rad/s] and the thrust margin.
L_ROTORS, L_STEADY, L_BODY, L_MARGIN = 3, 6, 7, 8
L_LIFT, L_R_ON, L_FALL = 9, 10, 11  # pair_fall's three figures
L_FLOWN = 12  # flown_spin's spin and body rate
L_WINDOW = 14  # the coupling window's wider edge [rad/s] and the inertia margin
N_PLAN = 16
FLOWN_APART = 0.01  # a flown spin this share off the planned one is reported beside it


def _key(v: Vehicle, cfg: SpinConfig) -> tuple[str, str]:
    """What a design depends on besides the build, for the design cache: the vehicle and the
    configuration, every field (frozen dataclasses; floats repr exactly)."""
    return repr(v), repr(cfg)


@lru_cache(maxsize=64)
def _plan_table(v: Vehicle, cfg: SpinConfig) -> np.ndarray:
    """(N_ROTORS, N_PLAN): per lost motor (row k - 1) what recovery_plan gives, in the
    columns above; a motor with no relaxed hover reads feasible 0, ratios inf, no rotors.
    Kept in the design cache beside the tables (read-only)."""
    return cached_array("plan", _key(v, cfg), (N_ROTORS, N_PLAN), lambda: _plans(v, cfg))


def _plans(v: Vehicle, cfg: SpinConfig) -> np.ndarray:
    out = np.zeros((N_ROTORS, N_PLAN))
    out[:, L_SPIN:L_SPEED + 1] = np.inf
    out[:, L_LIFT:L_R_ON + 1] = np.inf
    out[:, L_WINDOW:] = np.nan
    for k in range(1, N_ROTORS + 1):
        try:
            plan = recovery_plan(v, k, cfg)
        except ValueError:
            continue
        eq = plan.steady
        out[k - 1, :L_ROTORS] = (float(plan.feasible), *_limit_ratios(eq, cfg))
        out[k - 1, L_ROTORS:L_ROTORS + len(eq.rotors)] = eq.rotors
        out[k - 1, L_STEADY:L_LIFT] = (abs(eq.spin), eq.body_rate, eq.thrust_margin)
        out[k - 1, L_LIFT:L_FLOWN] = pair_fall(v, k, plan)
        try:
            out[k - 1, L_FLOWN:L_WINDOW] = flown_spin(v, k, cfg)[:2]
        except ValueError:  # no spin admits a gain: nothing is flown
            out[k - 1, L_FLOWN:L_WINDOW] = np.nan
        out[k - 1, L_WINDOW:] = _window_margin(v, k, abs(eq.spin))
    return out


def pair_fall(v: Vehicle, lost: int, plan: RecoveryPlan) -> tuple[float, float, float]:
    """(lift, r_on, fall): the pair's top thrust over the weight; the spin [rad/s] from which
    the plan's opposite rotor comes in (inf for a two-rotor plan); and a lower bound on how
    far [m] the vehicle falls from a hover, switched at the loss, before that spin is
    reached, when the pair cannot carry it (lift < 1; else 0). The bound can be 0 (the
    rotors' reaction alone could give r_on, or the rotors spinning down hold it up long
    enough); the pair still cannot carry the weight.

    Until r_on only the pair is driven: at most lift m g. The lost and the opposite rotors
    spin down from their hover speeds with K_m of spin-down, so their thrust is at most
    beta m e^(-lambda t), lambda = 2 K_m,down (T ~ O^2). Drag is at most c v, c the largest
    of the three drag coefficients (the body may be tilted):
        v' = a0 - beta e^(-lambda t) - k v,   a0 = g (1 - lift), k = c / m,   v(0) = 0,
        z(t) = a0 / k (t - (1 - e^(-k t)) / k) + beta / (lambda - k) ((1 - e^(-lambda t)) / lambda
               - (1 - e^(-k t)) / k)   (the limit k -> 0 without drag).
    The spin grows at most as fast as the pair's drag torque at top speed turns the body,
    plus the spin the rotors' reaction can give (the pair from hover to top speed, the other
    two from hover to rest), yaw drag left out: t_on >= (r_on - J_r sum |dO| / I_zz) /
    (sum kappa_i T_max,i / I_zz). fall = max(0, z(t_on)).
    """
    a, c = v.remaining_pair(lost)
    pair = [a - 1, c - 1]
    others = [lost - 1, v.opposite(lost) - 1]
    t_max = v.thrust_coefficients[pair] * v.speed_max_rad_s**2
    weight = v.mass_kg * v.gravity_m_s2
    lift = float(t_max.sum() / weight)
    if plan.rho == 0.0:
        return lift, np.inf, 0.0
    r_on = float(plan.r_on)
    if lift >= 1.0:
        return lift, r_on, 0.0
    izz = v.inertia_matrix[2, 2]
    accel = abs(float(v.torque_per_thrust()[pair, 2] @ t_max)) / izz
    hover = v.hover_speeds
    kick = 0.0
    if v.rotor_reaction_torque:
        kick = v.rotor_inertia_kg_m2 * float(
            np.sum(v.speed_max_rad_s - hover[pair]) + np.sum(hover[others])) / izz
    t = max(0.0, r_on - kick) / accel
    a0 = v.gravity_m_s2 * (1.0 - lift)
    beta = float(np.sum(v.thrust_coefficients[others] * hover[others] ** 2)) / v.mass_kg
    lam = 2.0 * v.km_down
    k = max(v.translational_drag_n_s_m) / v.mass_kg
    if abs(lam - k) < 1e-9 * lam:
        k *= 1.0 + 1e-6  # the formula's removable singularity
    # (1 - e^(-k t)) / k, and its limit t at k = 0
    decay_k = -np.expm1(-k * t) / k if k > 0.0 else t
    drift = a0 / k * (t - decay_k) if k > 0.0 else 0.5 * a0 * t * t
    held = beta / (lam - k) * (-np.expm1(-lam * t) / lam - decay_k)
    return lift, r_on, float(max(0.0, drift + held))


def recovery_limits(v: Vehicle, cfg: SpinConfig) -> np.ndarray:
    """Per lost motor (row k - 1): whether recovery_plan's steady spin meets cfg's limits (1
    or 0), its body rate over cfg.spin_limit and its fastest rotor's share of the top speed
    over HEADROOM (> 1: that limit missed; inf: no relaxed hover at all), from the plan table
    (_plan_table), so that a warning costs no design once it is cached."""
    return _plan_table(v, cfg)[:, :L_ROTORS]


def beyond_limits(v: Vehicle, cfg: SpinConfig, motor: int) -> str | None:
    """Why the spinning controller is not expected to recover v after losing `motor`, or None
    when the steady spin it would fly meets cfg's limits (recovery_limits), its pair lifts
    the weight, and the spin-up's forced tilt (Vehicle.spin_up_tilt) is within the vehicle's
    tilt_max_deg."""
    row = _plan_table(v, cfg)[motor - 1]
    feasible, spin, speed = row[:L_ROTORS]
    falls = _falls(row)
    tips = v.spin_up_tilt(motor) > v.tilt_max_deg  # 0 with the centre inside the rotors left
    if feasible and not falls and not tips:
        return None
    if not np.isfinite(spin):
        return f"{v.name}: after losing motor {motor} there is no relaxed hover at all"
    missed = ([f"body rate {spin * cfg.spin_limit:.1f} rad/s{_flown_text(row, ' as planned')}"
               f", above {cfg.spin_limit:.1f}"] if spin > 1.0 else []) + (
        [f"fastest rotor at {100 * speed * HEADROOM:.0f} % of its top speed, above "
         f"{100 * HEADROOM:.0f} %"] if speed > 1.0 else [])
    why = [] if feasible else [f"the steady spin is beyond the limits ({'; '.join(missed)})"]
    if falls:
        why.append(_fall_text(row))
    if tips:
        why.append(f"{_offset_text(v, motor)}, above its tilt_max_deg {v.tilt_max_deg:g}")
    verdict = "may not keep it flying" if feasible else "is not expected to keep it flying"
    return (f"{v.name}: after losing motor {motor} {' and '.join(why)}: the spinning "
            f"controller {verdict} (quadftc vehicle {v.name}; docs/spinning-flight.md)")


def _flown_text(row: np.ndarray, planned: str = "") -> str:
    """Where the gain tables' spin settles (flown_spin), if more than FLOWN_APART off the
    plan's steady spin."""
    flown, body = row[L_FLOWN], row[L_FLOWN + 1]
    if not np.isfinite(flown) or abs(flown - row[L_STEADY]) <= FLOWN_APART * row[L_STEADY]:
        return ""
    return (f"{planned}; the gain tables settle at {flown:.1f} rad/s, body rate "
            f"{body:.1f}")


def _falls(row: np.ndarray) -> bool:
    """A three-rotor plan whose pair cannot carry the weight until the opposite rotor is in."""
    return bool(row[L_LIFT] < 1.0 and np.isfinite(row[L_R_ON]))


def _fall_text(row: np.ndarray) -> str:
    bound = (f" (from a hover at least {row[L_FALL]:.2f} m, a bound that leaves out the tilt)"
             if row[L_FALL] >= 0.005 else "")
    return (f"the pair left lifts at most {100 * row[L_LIFT]:.0f} % of the weight until the "
            f"opposite rotor can come in at a spin of {row[L_R_ON]:.1f} rad/s, so it falls "
            f"until then{bound}")


def _offset_text(v: Vehicle, k: int) -> str:
    """The tilt the spin-up cannot avoid when the centre of mass is outside the rotors left
    (Vehicle.loss_offset, Vehicle.spin_up_tilt; docs/spinning-flight.md), else ''."""
    d, _ = v.loss_offset(k)
    if d == 0.0:
        return ""
    tilt = v.spin_up_tilt(k)
    return (f"the centre of mass is {d * 1e3:.1f} mm outside the rotors left: until the spin "
            f"turns the body nothing cancels {v.mass_kg * v.gravity_m_s2 * d:.3g} N m, "
            + (f"of order {tilt:.0f} deg of tilt" if np.isfinite(tilt) else
               "and the least-torque thrusts have no yaw torque to spin it up"))


def _window_margin(v: Vehicle, k: int, spin: float) -> tuple[float, float]:
    """(the coupling window's wider edge [rad/s], inertia_margin at the steady spin spin
    [rad/s]) from one two-rotor hover; nan for both where there is none or no spin."""
    if not (np.isfinite(spin) and spin > 0.0):
        return np.nan, np.nan
    try:
        om = spinning_equilibrium(v, k).net_rotor_speed
    except ValueError:  # no two-rotor hover to read the couplings at
        return np.nan, np.nan
    top = max(abs(z) for z in _coupling_zeros(v, k, om))
    return top, _margin_of(v, k, MARGIN_FRACTION * spin, om)


def _margin_text(row: np.ndarray) -> str:
    """The plan table's coupling window edge against the steady spin and its inertia
    margin (inertia_margin), or ''."""
    top, x, spin = row[L_WINDOW], row[L_WINDOW + 1], row[L_STEADY]
    if not (np.isfinite(top) and spin > 0.0):
        return ""
    share = f"{MARGIN_FRACTION:g} of it"
    tail = ("" if not np.isfinite(x) else f", already past {share}" if x == 0.0 else
            f", {share} if I_z were less than 1 % smaller" if x < 0.01 else
            f", {share} if I_z were {100 * x:.0f} % smaller")
    return f"; coupling zero {top:.1f} rad/s ({top / spin:.2f} of the spin{tail})"


def recovery_lines(v: Vehicle, cfg: SpinConfig | None = None) -> list[str]:
    """One line per motor: the steady relaxed hover the spinning controller would fly after
    that motor's complete loss (rotors left, spin [rad/s], the fastest rotor's share of its
    top speed), whether it is within cfg's limits, or why there is none; and how fast the
    loss tips the vehicle before a switch (Vehicle.loss_tilt_acceleration). Read from the
    plan table (_plan_table): planned once per build."""
    cfg = cfg or SpinConfig()
    table = _plan_table(v, cfg)
    out = []
    for k in range(1, N_ROTORS + 1):
        row = table[k - 1]
        if not row[L_ROTORS]:
            try:  # no relaxed hover: the plan says why
                recovery_plan(v, k, cfg)
            except ValueError as e:
                out.append(f"motor {k} lost: {e}")
                continue
        feasible, spin_ratio, speed_ratio = row[:L_ROTORS]
        rotors = ", ".join(str(int(r)) for r in row[L_ROTORS:L_STEADY] if r)
        missed = ([f"body rate above {cfg.spin_limit:.1f} rad/s"] if spin_ratio > 1.0 else []) + (
            [f"rotor above {100 * HEADROOM:.0f} % of top speed"] if speed_ratio > 1.0 else [])
        verdict = "" if feasible else f"; beyond the limits ({', '.join(missed)})"
        if _falls(row):
            verdict += f"; {_fall_text(row)}"
        acc, tilt, rate = v.loss_tip(k)
        out.append(f"motor {k} lost: rotors {rotors} left, steady spin {row[L_STEADY]:.1f} "
                   f"rad/s (body rate {row[L_BODY]:.1f}{_flown_text(row)}), fastest rotor at "
                   f"{100 / row[L_MARGIN]:.0f} % of its top speed{verdict}"
                   f"{_margin_text(row)}; tips at "
                   f"{acc:.0f} rad/s^2 until a switch ({tilt:.0f} "
                   f"deg and {rate:.1f} rad/s after {TIP_LATENCY_S * 1e3:.0f} ms)"
                   + (f"; {offset}" if (offset := _offset_text(v, k)) else ""))
    return out


# ---------------------------------------------------------------------- packed tables
# Header: gains; then one block per lost rotor: grid start and step, the input basis
# (4 x N_IN), and per grid point a row of G_* values.
(S_KP, S_KD, S_KI, S_TAN_TILT, S_BOOST, S_BOOST_RATE, S_BOOST_TIME, S_BOOST_MAX,
 S_THRUST_USE, S_INERTIA_ERR) = range(10)
S_INT_Z = 10  # time since the switch [s] from which the vertical integrator runs
S_INT_MAX = 11  # the integrator state's clamp [m s] (INT_AUTHORITY / ki)
S_TRAP = 12  # per lost rotor: the body rate [rad/s] at the switch past which the raised
# tables fly (TRAP_LATCH x trap_rate; 0: no raised tables)
S_VSCALE = S_TRAP + N_ROTORS  # vertical_scale
S_VCOS = S_VSCALE + 1  # cosines of the axis tilts where the vertical scale is full, and 1
S_FEEDFORWARD = S_VCOS + 2  # 1: the path's drag and the axis's lag fed forward
S_BLOCKS = S_FEEDFORWARD + 1
G_P, G_Q, G_AXIS, G_T1, G_T2, G_DIST, G_K = 0, 1, 2, 5, 8, 11, 15
G_DK = G_K + N_IN * N_Z  # what the cap removed from input 0's gains on (dp, dq, e1, e2)
G_DU_LIM = G_DK + 4  # differential_authority of the point [m g]
G_U = G_DU_LIM + 1  # the adaptive band (`hypotheses`): u, a, c0, dc/dg, band flag, gains
G_A = G_U + 2
G_C0 = G_A + 2
G_DC = G_C0 + 1
G_CT = G_DC + 1
G_T0 = G_CT + 1  # the design's collective [m g]
G_CUU = G_T0 + 1
G_DCT = G_CUU + 1
G_OM0 = G_DCT + 1
G_BAND = G_OM0 + 1
G_HK = G_BAND + 1
G_K1 = G_HK + N_HYP * N_HK  # the pair-only gains on (dp, dq, e1, e2, du1) (`pair_only_gains`)
G_K1_ON = G_K1 + N_HK  # their share of the command (`pair_share`) when the opposite rotor
N_ROW = G_K1_ON + 1  # cannot follow its own
B_R0, B_STEP, B_TOP, B_LAG, B_BASIS = 0, 1, 2, 3, 4  # B_TOP: the adaptive band's largest |r|
# (0: none); B_LAG: the thrust axis's lag at the steady spin [s] (`direction_lag`)
B_ROWS = B_BASIS + N_ROTORS * N_IN
N_BLOCK = B_ROWS + N_GRID * N_ROW
N_RAISED = N_ROTORS * N_BLOCK  # offset of the raised blocks (rate_weight) from the plain ones
N_SPIN = S_BLOCKS + 2 * N_RAISED


@lru_cache(maxsize=64)
def _packed(model: Vehicle, cfg: SpinConfig) -> np.ndarray:
    """The packed tables of (model, cfg): this process's copy, else the disk cache's
    (quadftc._cache: designed once per vehicle, configuration and build), else designed."""
    return cached_array("spin", _key(model, cfg), (N_SPIN,), lambda: _design(model, cfg))


def tables_kept(model: Vehicle, cfg: SpinConfig) -> bool:
    """Whether the disk cache holds the tables of (model, cfg) for this build, so that
    pack_spin reads them instead of designing them."""
    path = path_of("spin", _key(model, cfg))
    return path is not None and path.is_file()


def _design(model: Vehicle, cfg: SpinConfig) -> np.ndarray:
    out = np.zeros(N_SPIN)
    out[S_KP], out[S_KD], out[S_KI] = cfg.kp, cfg.kd, cfg.integral_gain
    out[S_TAN_TILT] = np.tan(cfg.tilt_max)  # the tick needs only the tangent
    out[S_BOOST], out[S_BOOST_RATE], out[S_BOOST_TIME] = cfg.boost, cfg.boost_rate, cfg.boost_time
    out[S_BOOST_MAX], out[S_THRUST_USE] = cfg.boost_max_g, cfg.thrust_use
    out[S_INERTIA_ERR] = cfg.inertia_error
    out[S_INT_Z] = vertical_integrator_start(cfg)
    out[S_VSCALE] = cfg.vertical_scale
    out[S_VCOS], out[S_VCOS + 1] = vertical_scale_cosines(model)
    out[S_FEEDFORWARD] = float(cfg.feedforward)
    ki = cfg.integral_gain
    out[S_INT_MAX] = INT_AUTHORITY / ki if ki > 0.0 else 0.0
    for lost in range(1, N_ROTORS + 1):
        w = trap_rate(model, lost, cfg)
        out[S_TRAP + lost - 1] = TRAP_LATCH * w if np.isfinite(w) else 0.0
        r = flown_spin(model, lost, cfg)[0]  # where the plain tables settle: both blocks' lag
        _pack_block(out, model, lost, cfg, S_BLOCKS + (lost - 1) * N_BLOCK, None, r)
        if np.isfinite(w):
            _pack_block(out, model, lost, cfg, S_BLOCKS + N_RAISED + (lost - 1) * N_BLOCK,
                        _raise(model, lost, cfg), r)
    return out


def _pack_block(out: np.ndarray, model: Vehicle, lost: int, cfg: SpinConfig, base: int,
                raised: Raise | None, r_flown: float) -> None:
    """One lost rotor's tables into out[base:base + N_BLOCK]: with the raised rate weight
    over the trap window (`rate_weight`, `trap_window`) or without; r_flown the |spin|
    [rad/s] the plain tables settle at (`flown_spin`), where the axis's lag is taken."""
    rs, points, K, dK, own = _tables(model, lost, cfg, raised)
    hy = hypotheses(model, lost, cfg, rs, points, K, own, raised)
    out[base + B_R0] = rs[0]
    out[base + B_STEP] = rs[1] - rs[0]
    out[base + B_TOP] = float(np.abs(rs[hy.band]).max()) if hy.band.any() else 0.0
    out[base + B_LAG] = steady_lag(r_flown, rs, points, K, lag_limit(cfg))
    out[base + B_BASIS:base + B_ROWS] = input_basis(model, lost).ravel()
    # pair_only's gains and share: designed only when it flies (both read only if beta > 0)
    r_pair = pair_only_spin(model, lost, cfg) if cfg.pair_only else 0.0
    plan = recovery_plan(model, lost, cfg)
    for i, d in enumerate(points):
        row = base + B_ROWS + i * N_ROW
        out[row + G_P], out[row + G_Q] = d.hover.rates[0], d.hover.rates[1]
        out[row + G_AXIS:row + G_AXIS + 3] = d.axis
        out[row + G_T1:row + G_T1 + 3] = d.t1
        out[row + G_T2:row + G_T2 + 3] = d.t2
        out[row + G_DIST:row + G_DIST + N_ROTORS] = d.dist
        out[row + G_K:row + G_DK] = K[i].ravel()
        out[row + G_DK:row + G_DU_LIM] = dK[i, 0, :4]
        out[row + G_DU_LIM] = differential_authority(model, lost, d)
        out[row + G_U:row + G_U + 2], out[row + G_A:row + G_A + 2] = hy.u[i], hy.a[i]
        out[row + G_C0], out[row + G_DC], out[row + G_CT] = hy.c0[i], hy.dc[i], hy.ct[i]
        out[row + G_T0] = hy.t0[i]
        out[row + G_CUU], out[row + G_DCT], out[row + G_OM0] = hy.cuu[i], hy.dct[i], hy.om0[i]
        out[row + G_BAND] = float(hy.band[i])
        out[row + G_HK:row + G_K1] = hy.K[i].ravel()
        if cfg.pair_only:
            out[row + G_K1:row + G_K1_ON] = pair_only_gains(d, cfg, K[i, 0, :N_HK],
                                                            _at(raised, float(rs[i])))
        out[row + G_K1_ON] = pair_share(dataclasses.replace(d, r=float(rs[i])), plan, r_pair,
                                       cfg)


def pair_only_spin(v: Vehicle, lost: int, cfg: SpinConfig) -> float:
    """|r| [rad/s] from which the pair-only design flies in full when the opposite rotor
    cannot follow its share: BAND_WIDEN times the largest uncontrollable spin of the
    adaptive band's inertia hypotheses (`hypothesis_vehicle`) at +-cfg.inertia_error (the
    model's own if 0). Nearer r* the pair's coupling may be near zero on the true vehicle;
    from r_on up to here the pair-only design's share of the command rises linearly from 0
    (`pair_share`)."""
    G = cfg.inertia_error
    return BAND_WIDEN * max(abs(uncontrollable_spin(hypothesis_vehicle(v, g), lost))
                            for g in (-G, 0.0, G))


def pair_share(d: DesignPoint, plan: RecoveryPlan, r_pair: float,
               cfg: SpinConfig) -> float:
    """The pair-only design's share beta [0, 1] of the command at design d when the
    opposite rotor cannot follow its share: 0 on two rotors or with cfg.pair_only off,
    (|r| - r_on) / (r_pair - r_on) clipped to [0, 1] on three (r_pair: `pair_only_spin`)."""
    if d.m == 1 or not cfg.pair_only:
        return 0.0
    return float(np.clip((abs(d.r) - plan.r_on) / max(r_pair - plan.r_on, 1e-9), 0.0, 1.0))


def pair_only_gains(d: DesignPoint, cfg: SpinConfig, k_table: np.ndarray,
                    q_rate: float | None = None) -> np.ndarray:
    """The gains on (dp, dq, e1, e2, du1) of the pair's one input when the opposite rotor
    cannot follow its share: the LQR of d's model without the second input (in flight the
    opposite rotor is then commanded to zero thrust, its share moved to the pair) on
    three-rotor points; k_table (the table's first-input row, the gains flown) on two-rotor
    points, and where the one-input LQR has no solution or a gain norm above GAIN_CAP times
    k_table's (near r*)."""
    if d.m == 1:
        return np.asarray(k_table, dtype=float)
    one = dataclasses.replace(d, A=d.A[:N_HK, :N_HK], B=d.B[:N_HK, :1], m=1)
    try:
        k = _lqr(one, cfg, q_rate)[0]
    except (np.linalg.LinAlgError, ValueError):
        return np.asarray(k_table, dtype=float)
    if not np.linalg.norm(k) <= GAIN_CAP * np.linalg.norm(k_table):
        return np.asarray(k_table, dtype=float)
    return k


def pack_spin(model: Vehicle, cfg: SpinConfig) -> np.ndarray:
    """Packed gains and tables (kept per model, config and build, in the process and on disk:
    designing them costs seconds, quadftc._cache)."""
    return _packed(model, cfg).copy()


# Controller state slots (its own array).
SS_INIT, SS_INT, SS_AGE = 0, 1, 4
SS_LQR = 5  # 1: the switch left so little rate that the uncapped LQR flies (latched)
# The coupling estimate: low-passed u . w and a . (w - w_eq); sums of phi^2, phi rho, rho^2, n.
SS_YF, SS_XF, SS_PP, SS_PR, SS_RR, SS_N, SS_TF = 6, 7, 8, 9, 10, 11, 12
SS_G, SS_G_SE = 13, 14  # the least-squares estimate of g and its standard error (diagnostic)
SS_OF = 15  # low-passed net rotor speed deviation [rad/s]
SS_TRAP = 16  # 1: the switch found the body rate past sc[S_TRAP]: the raised tables fly
SS_CALM = 17  # [s] since the rate's deviation last exceeded sc[S_TRAP] (raised tables only)
SS_INT_STIFF = 18  # the stiffer vertical loop's extra integral acceleration [m/s^2]
N_SPIN_STATE = 19
TRAP_CALM_S = 0.5  # the raised tables give way once the deviation has stayed below for this
EST_TAU_S = 0.02  # [s] low-pass of the rates before their derivative (gyro noise / tau)
EST_MIN_S = 0.05  # [s] of data before the estimate is used
EST_MEMORY_S = 0.5  # [s] time constant of the estimate's forgetting
EST_SE = 0.75  # used once its standard error is below this fraction of the hypotheses' spacing
# (0.075 at the default 0.1 apart, what 0.25 of inertia_error was at +-0.3 with seven)


@jit_inline
def _interp(sc, row0, row1, wgt, k):
    return (1.0 - wgt) * sc[row0 + k] + wgt * sc[row1 + k]


@jit_inline
def _estimate_g(y, sc, st, row0, row1, wgt, z0, z1, dT, dom, first, dt):
    """The inertia hypothesis g from the gyro since the switch, or -1e10 while there is not
    enough data. Across the pair's axis (u) the pair's difference does not act: with z = w -
    w_eq, (u . z)' = c (a . z) + c_uu (u . z) + c_T dT, c = c0 + c_Om dOm + g dc/dg, dT the
    collective's deviation, dOm the net rotor speed's (Eq. 9); all low-passed alike
    (EST_TAU_S), least squares in g with forgetting (EST_MEMORY_S)."""
    G = sc[S_INERTIA_ERR]
    if first:
        for k in range(SS_YF, SS_OF + 1):
            st[k] = 0.0
    dc = _interp(sc, row0, row1, wgt, G_DC)
    if G <= 0.0 or sc[row0 + G_DC] == 0.0 or sc[row1 + G_DC] == 0.0:
        return -1e10
    yu = _interp(sc, row0, row1, wgt, G_U) * z0 + _interp(sc, row0, row1, wgt, G_U + 1) * z1
    xa = _interp(sc, row0, row1, wgt, G_A) * z0 + _interp(sc, row0, row1, wgt, G_A + 1) * z1
    if st[SS_N] < 0.5 and st[SS_PP] == 0.0 and st[SS_YF] == 0.0:
        st[SS_YF], st[SS_XF], st[SS_TF], st[SS_OF] = yu, xa, dT, dom
        st[SS_N] = 0.5  # filters started
        return -1e10
    ydot = (yu - st[SS_YF]) / EST_TAU_S  # derivative of the low-passed u . (w - w_eq)
    phi = dc * st[SS_XF]
    c = _interp(sc, row0, row1, wgt, G_C0) + _interp(sc, row0, row1, wgt, G_DCT) * st[SS_OF]
    rho = (ydot - c * st[SS_XF] - _interp(sc, row0, row1, wgt, G_CT) * st[SS_TF]
           - _interp(sc, row0, row1, wgt, G_CUU) * st[SS_YF])
    k = dt / EST_TAU_S
    st[SS_YF] += k * (yu - st[SS_YF])
    st[SS_XF] += k * (xa - st[SS_XF])
    st[SS_TF] += k * (dT - st[SS_TF])
    st[SS_OF] += k * (dom - st[SS_OF])
    if z0 * z0 + z1 * z1 > y[E_R] * y[E_R]:  # the frozen spin's linear model needs |z| < |r|
        return -1e10 if st[SS_N] * dt < EST_MIN_S else _g_of(st, G)
    keep = 1.0 - dt / EST_MEMORY_S  # older data fades: the large first transient most
    st[SS_PP] = keep * st[SS_PP] + phi * phi
    st[SS_PR] = keep * st[SS_PR] + phi * rho
    st[SS_RR] = keep * st[SS_RR] + rho * rho
    st[SS_N] = keep * st[SS_N] + 1.0
    if st[SS_N] * dt < EST_MIN_S:
        return -1e10
    return _g_of(st, G)


@jit_inline
def _g_of(st, G):
    """The least-squares g of the sums in st (kept in SS_G, SS_G_SE), clipped to +-G, or
    -1e10 while its standard error is above EST_SE times the hypotheses' spacing 2 G /
    (N_HYP - 1)."""
    if st[SS_PP] <= 0.0:
        return -1e10
    g = st[SS_PR] / st[SS_PP]
    se = np.sqrt(max(st[SS_RR] - g * st[SS_PR], 0.0) / max(st[SS_N] - 1.0, 1.0) / st[SS_PP])
    st[SS_G], st[SS_G_SE] = g, se
    if se > EST_SE * 2.0 * G / (N_HYP - 1):
        return -1e10
    return min(G, max(-G, g))


@jit_inline
def _in_pair(sc, base, i):
    """Rotor i (0-based) is one of the pair: the pair's difference (basis column 0) moves it."""
    return sc[base + B_BASIS + N_IN * i] != 0.0


@jit_inline
def spin_control(y, att, ref, lost, rotor, vp, sc, st, dt, R, W, omega_out):
    """Rotor commands [rad/s] for flight on the rotors left after losing rotor `lost`.

    y: sensed Euler state, att its attitude trig (quadftc.plant.model.euler_trig); ref: the
    reference (quadftc.paths); rotor: rotor-speed estimate [rad/s]; sc: packed SpinConfig
    with its tables; st: controller state; R, W: 3x3 scratch.
    """
    m, g = vp[V_M], vp[V_G]
    mg = m * g
    first = st[SS_INIT] < 0.5
    st[SS_INIT] = 1.0
    st[SS_AGE] = 0.0 if first else st[SS_AGE] + dt  # time since the switch [s]
    matrices_of(att, R, W)  # Eq. (12)-(13)

    # The design frozen at the sensed spin rate (linear interpolation in the table); the
    # raised tables (rate_weight) if the switch found the body rate past their latch.
    if first:
        trap = sc[S_TRAP + lost - 1]
        st[SS_TRAP] = 1.0 if trap > 0.0 and y[E_P] * y[E_P] + y[E_Q] * y[E_Q] > trap * trap \
            else 0.0
    base = S_BLOCKS + (lost - 1) * N_BLOCK + (N_RAISED if st[SS_TRAP] > 0.5 else 0)
    fidx = min(max((y[E_R] - sc[base + B_R0]) / sc[base + B_STEP], 0.0), N_GRID - 1.000001)
    j = int(fidx)
    wgt = fidx - j
    row0 = base + B_ROWS + j * N_ROW
    row1 = row0 + N_ROW
    # The design's thrust distribution, interpolated once for its eight uses below.
    dist = (_interp(sc, row0, row1, wgt, G_DIST), _interp(sc, row0, row1, wgt, G_DIST + 1),
            _interp(sc, row0, row1, wgt, G_DIST + 2), _interp(sc, row0, row1, wgt, G_DIST + 3))

    nx = _interp(sc, row0, row1, wgt, G_AXIS)
    ny = _interp(sc, row0, row1, wgt, G_AXIS + 1)
    nz = _interp(sc, row0, row1, wgt, G_AXIS + 2)
    n_up = R[2, 0] * nx + R[2, 1] * ny + R[2, 2] * nz  # the primary axis's vertical part
    zs = vertical_scale_at(sc, n_up)

    # Earth-frame position PID -> desired thrust vector f = m (a_des + g e_z).
    kp, kd, ki = sc[S_KP], sc[S_KD], sc[S_KI]
    pos = (y[E_X], y[E_Y], y[E_Z])
    vel = to_earth(R, y[E_U], y[E_V], y[E_W])
    fx, fy, fz, dfz = 0.0, 0.0, 0.0, 0.0
    for i in range(3):
        # The path's own velocity and acceleration (quadftc.paths), as the MSSC takes them.
        pd, pd_dot, pd_ddot = ref[REF_POS + i], ref[REF_VEL + i], ref[REF_ACC + i]
        if i < 2 and sc[S_FEEDFORWARD] > 0.5:
            # The thrust axis follows its command tau late (`direction_lag`): ask for the
            # path's acceleration tau ahead, a + tau j.
            pd_ddot += sc[base + B_LAG] * ref[REF_JERK + i]
        e = pd - pos[i]
        # Conditional integration: not past the band (the transient), nor vertically while
        # the boost's climb (the controller's own doing) lasts.
        if abs(e) < INT_BAND_M and (i < 2 or st[SS_AGE] >= sc[S_INT_Z]):
            st[SS_INT + i] = min(sc[S_INT_MAX], max(-sc[S_INT_MAX], st[SS_INT + i] + dt * e))
            if i == 2 and sc[S_VSCALE] > 1.0:
                # The stiffer loop's extra integral, at this tick's gain (zs^3 - 1) ki: a
                # scale that moves with the tilt changes its rate, not its value.
                st[SS_INT_STIFF] = stiff_integral(
                    st[SS_INT_STIFF] + dt * (zs * zs * zs - 1.0) * ki * e, ki * st[SS_INT + i])
        a = pd_ddot + kp * e + kd * (pd_dot - vel[i]) + ki * st[SS_INT + i]
        if i == 0:
            fx = m * a
        elif i == 1:
            fy = m * a
        else:
            fz = m * (a + g)
            if sc[S_VSCALE] > 1.0:
                # The stiffer vertical loop's extra force (SpinConfig.vertical_scale: roots
                # zs times the horizontal's), within the room the horizontal demand leaves
                # (below); its integral part with the common one's within INT_AUTHORITY.
                dfz = m * ((zs * zs - 1.0) * kp * e + (zs - 1.0) * kd * (pd_dot - vel[i])
                           + stiff_integral(st[SS_INT_STIFF], ki * st[SS_INT + i]))
    if sc[S_FEEDFORWARD] > 0.5:
        # The body's translational drag at the path's velocity, fed forward: R D R^T v_d, D
        # the model's drag per body axis (still air). The measured velocity's drag is left
        # to act: it damps the error.
        bu, bv, bw = to_body(R, ref[REF_VEL], ref[REF_VEL + 1], ref[REF_VEL + 2])
        gx, gy, gz = to_earth(R, vp[V_DRAG_T] * bu, vp[V_DRAG_T + 1] * bv,
                              vp[V_DRAG_T + 2] * bw)
        fx += gx
        fy += gy
        fz += gz

    # Vertical first, as PX4's position control: the force may use thrust_use of the largest
    # collective the design's distribution allows (every working rotor within its top
    # thrust); the horizontal force gets what fz leaves, within tilt_max of the vertical.
    omax = vp[V_OMAX]
    t_top = np.inf
    for i in range(N_ROTORS):
        di = dist[i]
        if di > 1e-9:
            t_top = min(t_top, vp[V_B + i] * omax * omax / di)
    t_use = sc[S_THRUST_USE] * t_top
    horiz = np.sqrt(fx * fx + fy * fy)
    fz = max(vertical_force(fz, dfz, t_use, horiz), MIN_THRUST_FRACTION * mg)
    lim = min(sc[S_TAN_TILT] * fz, np.sqrt(max(t_use * t_use - fz * fz, 0.0)))
    if horiz > lim:
        scale = lim / horiz
        fx *= scale
        fy *= scale
    fn = np.sqrt(fx * fx + fy * fy + fz * fz)
    # The desired thrust direction seen in the body, h = R^T n_des.
    hx, hy, hz = to_body(R, fx / fn, fy / fn, fz / fn)
    # Reduced attitude error across the primary axis, scaled to the angle between h and n
    # (so that a vehicle upside down is far from its goal, not close to it).
    e1 = (hx * _interp(sc, row0, row1, wgt, G_T1) + hy * _interp(sc, row0, row1, wgt, G_T1 + 1)
          + hz * _interp(sc, row0, row1, wgt, G_T1 + 2))
    e2 = (hx * _interp(sc, row0, row1, wgt, G_T2) + hy * _interp(sc, row0, row1, wgt, G_T2 + 1)
          + hz * _interp(sc, row0, row1, wgt, G_T2 + 2))
    across = np.sqrt(e1 * e1 + e2 * e2)
    if across > 1e-9:
        angle = np.arctan2(across, hx * nx + hy * ny + hz * nz)
        e1 *= angle / across
        e2 *= angle / across
    # Collective thrust: keep the vertical component with the primary axis's present tilt.
    thrust = fz / max(n_up, MIN_VERTICAL)

    # Thrust differences now (from the rotor-speed estimate), in units of m g.
    fsum = 0.0
    for i in range(N_ROTORS):
        if dist[i] > 1e-9:
            fsum += vp[V_B + i] * rotor[i] * abs(rotor[i])
    du1, du2 = 0.0, 0.0
    for i in range(N_ROTORS):
        fi = vp[V_B + i] * rotor[i] * abs(rotor[i]) - dist[i] * fsum
        du1 += sc[base + B_BASIS + N_IN * i] * fi / mg
        du2 += sc[base + B_BASIS + N_IN * i + 1] * fi / mg
    z0 = y[E_P] - _interp(sc, row0, row1, wgt, G_P)
    z1 = y[E_Q] - _interp(sc, row0, row1, wgt, G_Q)
    if st[SS_TRAP] > 0.5:  # the recovery is over when the deviation stays small: plain tables
        trap = sc[S_TRAP + lost - 1]
        st[SS_CALM] = 0.0 if first or z0 * z0 + z1 * z1 > trap * trap else st[SS_CALM] + dt
        if st[SS_CALM] >= TRAP_CALM_S:
            st[SS_TRAP] = 0.0
    c1, c2 = 0.0, 0.0
    for k in range(N_Z):
        zk = z0 if k == 0 else z1 if k == 1 else e1 if k == 2 else e2 if k == 3 else \
            du1 if k == 4 else du2
        c1 -= _interp(sc, row0, row1, wgt, G_K + k) * zk
        c2 -= _interp(sc, row0, row1, wgt, G_K + N_Z + k) * zk
    # The cap below r* is for a switch after rate has built up. If at the switch what the cap
    # removed from the rate gains, times the sensed rates, would add no more than the pair's
    # differential authority to the command at any spin of the table (the spin-up crosses
    # them all), the uncapped LQR flies instead, to the end of the recovery.
    if first:
        st[SS_LQR] = 1.0
        for i in range(N_GRID):
            row = base + B_ROWS + i * N_ROW
            add = sc[row + G_DK] * z0 + sc[row + G_DK + 1] * z1
            if abs(add) > sc[row + G_DU_LIM]:
                st[SS_LQR] = 0.0
    if st[SS_LQR] > 0.5:
        c1 -= (_interp(sc, row0, row1, wgt, G_DK) * z0 + _interp(sc, row0, row1, wgt, G_DK + 1) * z1
               + _interp(sc, row0, row1, wgt, G_DK + 2) * e1
               + _interp(sc, row0, row1, wgt, G_DK + 3) * e2)
    dT = fsum / mg - _interp(sc, row0, row1, wgt, G_T0)  # the collective's deviation [m g]
    g_hat = -1e10
    if first or abs(y[E_R]) <= sc[base + B_TOP]:  # past the band the estimate is not needed
        dom = net_rotor_speed(vp, rotor[0], rotor[1], rotor[2], rotor[3]) - _interp(
            sc, row0, row1, wgt, G_OM0)
        g_hat = _estimate_g(y, sc, st, row0, row1, wgt, z0, z1, dT, dom, first, dt)
    # One-sided opposite rotor (SpinConfig.pair_only): its share starts from 0 at r_on, so
    # the two-input law may ask it for less than no thrust. Then the pair's own one-input
    # design flies instead, not the two-input law with half of it cut; near r* only in part
    # (beta, `pair_share`), since there the pair alone may not steer.
    beta = _interp(sc, row0, row1, wgt, G_K1_ON)
    for i in range(N_ROTORS if beta > 0.0 else 0):
        if dist[i] > 1e-9 and not _in_pair(sc, base, i):
            dfo = mg * (sc[base + B_BASIS + N_IN * i] * c1 + sc[base + B_BASIS + N_IN * i + 1] * c2)
            if dist[i] * thrust + dfo < 0.0:
                cp = 0.0
                for k in range(N_HK):
                    zk = z0 if k == 0 else z1 if k == 1 else e1 if k == 2 else e2 if k == 3 \
                        else du1
                    cp -= _interp(sc, row0, row1, wgt, G_K1 + k) * zk
                # the opposite rotor at zero thrust, as the cut law left it, its share moved
                # to the pair (the collective kept)
                c0 = -dist[i] * thrust / (mg * sc[base + B_BASIS + N_IN * i + 1])
                c1 = (1.0 - beta) * c1 + beta * cp
                c2 = (1.0 - beta) * c2 + beta * c0
    if g_hat > -1e9 and sc[row0 + G_BAND] > 0.5 and sc[row1 + G_BAND] > 0.5:
        # In the band the design of the estimated hypothesis flies (`hypotheses`).
        G = sc[S_INERTIA_ERR]
        hp = (g_hat + G) / (2.0 * G) * (N_HYP - 1)
        h0 = min(int(hp), N_HYP - 2)
        hw = hp - h0
        c1 = 0.0
        for k in range(N_HK):
            zk = z0 if k == 0 else z1 if k == 1 else e1 if k == 2 else e2 if k == 3 else du1
            off = G_HK + h0 * N_HK + k
            c1 -= ((1.0 - hw) * _interp(sc, row0, row1, wgt, off)
                   + hw * _interp(sc, row0, row1, wgt, off + N_HK)) * zk

    # Recovery boost: more rotor momentum, more gyroscopic authority (see SpinConfig).
    rate = np.sqrt(y[E_P] * y[E_P] + y[E_Q] * y[E_Q])
    if rate > sc[S_BOOST_RATE] and st[SS_AGE] < sc[S_BOOST_TIME]:
        cap = 0.0
        for i in range(N_ROTORS):
            if dist[i] > 0.0:
                cap += vp[V_B + i] * omax * omax
        thrust = max(thrust, min(sc[S_BOOST] * cap, sc[S_BOOST_MAX] * mg))
    # Thrust of each rotor: the distribution d times the collective T plus the differences
    # lam df; the differences (the attitude) come first: lam = 1 if some T keeps every working
    # rotor in [0, f_max], else the largest lam for which one does; T then moves as little
    # as it must. The floor binds the pair only: the opposite rotor's share starts from 0
    # (x^2 past r_on), and a floor -df/d on a share near 0 would drive T to the pair's top
    # thrust; its negative differences are clipped at 0 instead (one-sided authority).
    lam = 1.0
    for i in range(N_ROTORS):
        di = dist[i]
        if di <= 1e-9 or not _in_pair(sc, base, i):
            continue
        dfi = mg * (sc[base + B_BASIS + N_IN * i] * c1 + sc[base + B_BASIS + N_IN * i + 1] * c2)
        for k in range(N_ROTORS):
            dk = dist[k]
            if dk <= 1e-9:
                continue
            dfk = mg * (sc[base + B_BASIS + N_IN * k] * c1
                        + sc[base + B_BASIS + N_IN * k + 1] * c2)
            # rotor i's floor must stay below rotor k's ceiling: -lam dfi/di <= (fk - lam dfk)/dk
            coef = dfk / dk - dfi / di
            if coef > 0.0:
                lam = min(lam, vp[V_B + k] * omax * omax / dk / coef)
    t_lo, t_hi = 0.0, np.inf
    for i in range(N_ROTORS):
        d = dist[i]
        df = lam * mg * (sc[base + B_BASIS + N_IN * i] * c1
                         + sc[base + B_BASIS + N_IN * i + 1] * c2)
        if d > 1e-9:
            if _in_pair(sc, base, i):
                t_lo = max(t_lo, -df / d)
            t_hi = min(t_hi, (vp[V_B + i] * omax * omax - df) / d)
    thrust = min(t_hi, max(t_lo, thrust))
    for i in range(N_ROTORS):
        d = dist[i]
        df = lam * mg * (sc[base + B_BASIS + N_IN * i] * c1
                         + sc[base + B_BASIS + N_IN * i + 1] * c2)
        fi = d * thrust + df if d > 1e-9 else 0.0
        omega_out[i] = min(omax, np.sqrt(max(fi, 0.0) / vp[V_B + i]))
