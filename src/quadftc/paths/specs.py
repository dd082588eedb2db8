"""Path families as validated values, each built into a packed table for the compiled core.

Every path starts with a climb from the ground below its first point (the paper's path
climbs linearly as the paper writes it; every other family climbs with a septic smoothstep,
at rest at both ends) and is smooth from rest: velocity, acceleration and jerk are
continuous. Defaults and keys: docs/paths.md.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Annotated, Literal

import numpy as np

from .._schema import MAX_DURATION_S, bounds, frozen, warn
from .evaluate import KIND_PAPER, N_CH, N_COEF, P_HEAD, P_KIND, P_T_END, PAPER_CLIMB_S
from .minsnap import timed_min_snap
from .pieces import SEPTIC_SMOOTHSTEP, chain, pack_pieces, ramp_phase, sampled_family

Height = Annotated[float, bounds(0.2, 500.0)]
Climb = Annotated[float, bounds(1.0, 600.0)]
Ramp = Annotated[float, bounds(0.5, 600.0)]
Speed = Annotated[float, bounds(0.01, 50.0)]
Coord = Annotated[float, bounds(-1e4, 1e4)]
Point = tuple[Coord, Coord, Annotated[float, bounds(0.0, 500.0)]]
MARGIN_S = 1.0  # periodic families are tabulated this long beyond the flight


@frozen
class PaperPath:
    """The paper's path (Sec. IV): climb to 1 m in 10 s, then a 1 m circle in 40 s."""

    type: Literal["paper"] = "paper"

    @property
    def label(self) -> str:
        return "paper"

    def table(self, duration: float) -> np.ndarray:
        out = np.zeros(P_HEAD)
        out[P_KIND] = KIND_PAPER
        out[P_T_END] = np.inf
        out.flags.writeable = False
        return out


@frozen
class HoverPath:
    """Climb to height_m [m] in climb_s [s] above the take-off point, then hold."""

    type: Literal["hover"] = "hover"
    height_m: Height = 1.0
    climb_s: Climb = PAPER_CLIMB_S

    @property
    def label(self) -> str:
        return f"hover {self.height_m:g} m"

    def table(self, duration: float) -> np.ndarray:
        climb = np.zeros((1, N_CH, N_COEF))
        climb[0, 2] = self.height_m * SEPTIC_SMOOTHSTEP / self.climb_s ** np.arange(N_COEF)
        hold = np.zeros((1, N_CH, N_COEF))
        hold[0, 2, 0] = self.height_m
        breaks = np.array([0.0, self.climb_s, self.climb_s + max(duration, 1.0)])
        return pack_pieces(breaks, np.concatenate([climb, hold]), (0.0, 0.0))


def _constant(t: np.ndarray, value: float):
    z = np.zeros_like(t)
    return (np.full_like(t, value), z, z, z)


@frozen
class CirclePath:
    """A circle of radius_m [m] at height_m through the take-off point (centre at
    (radius, 0)), flown anticlockwise at speed_m_s [m/s], reached smoothly over ramp_s [s]."""

    type: Literal["circle"] = "circle"
    radius_m: Annotated[float, bounds(0.1, 1e3)] = 2.0
    speed_m_s: Speed = 2.0
    height_m: Height = 1.0
    climb_s: Climb = PAPER_CLIMB_S
    ramp_s: Ramp = 3.0

    @property
    def label(self) -> str:
        return f"circle r {self.radius_m:g} m at {self.speed_m_s:g} m/s"

    def kinematics(self, t: np.ndarray):
        R = self.radius_m
        ph = ramp_phase(t, self.speed_m_s / R, self.ramp_s)
        c, s = np.cos(ph[0]), np.sin(ph[0])
        x = chain((R * (1 - c), R * s, R * c, -R * s), ph)
        y = chain((R * s, R * c, -R * s, -R * c), ph)
        return x, y, _constant(t, self.height_m)

    def table(self, duration: float) -> np.ndarray:
        return sampled_family((0.0, 0.0, self.height_m), self.climb_s,
                              max(duration - self.climb_s, 0.0) + MARGIN_S, self.kinematics)


@frozen
class Figure8Path:
    """A figure-eight x = a sin(phi), y = (a / 2) sin(2 phi) of half-width a = size_m [m]
    at height_m, one loop every period_s [s] (peak speed sqrt(2) a 2 pi / period), the
    phase rate reached smoothly over ramp_s [s]."""

    type: Literal["figure8"] = "figure8"
    size_m: Annotated[float, bounds(0.1, 1e3)] = 2.0
    period_s: Annotated[float, bounds(1.0, MAX_DURATION_S)] = 8.0
    height_m: Height = 1.0
    climb_s: Climb = PAPER_CLIMB_S
    ramp_s: Ramp = 3.0

    @property
    def label(self) -> str:
        return f"figure-eight {self.size_m:g} m, {self.period_s:g} s"

    @property
    def peak_speed_m_s(self) -> float:
        return float(np.sqrt(2.0) * self.size_m * 2 * np.pi / self.period_s)

    def kinematics(self, t: np.ndarray):
        a = self.size_m
        ph = ramp_phase(t, 2 * np.pi / self.period_s, self.ramp_s)
        c, s = np.cos(ph[0]), np.sin(ph[0])
        c2, s2 = np.cos(2 * ph[0]), np.sin(2 * ph[0])
        x = chain((a * s, a * c, -a * s, -a * c), ph)
        y = chain((0.5 * a * s2, a * c2, -2 * a * s2, -4 * a * c2), ph)
        return x, y, _constant(t, self.height_m)

    def table(self, duration: float) -> np.ndarray:
        return sampled_family((0.0, 0.0, self.height_m), self.climb_s,
                              max(duration - self.climb_s, 0.0) + MARGIN_S, self.kinematics)


def _line_profile(length: float, speed: float, ramp_s: float):
    """Distance along a line of `length` [m]: from rest to `speed` over ramp_s, cruise, and
    back to rest over ramp_s (a lower top speed when the line is short). Returns the
    profile function of t and its total duration [s]."""
    v = min(speed, length / ramp_s)
    cruise = (length - v * ramp_s) / v
    t_stop = ramp_s + cruise

    def profile(t: np.ndarray):
        up = ramp_phase(np.minimum(t, t_stop), v, ramp_s)  # from rest to cruise, then cruise
        tau = np.clip(t - t_stop, 0.0, ramp_s)
        down = ramp_phase(tau, v, ramp_s)
        after = t > t_stop  # slowing down: speed v - v S(tau / ramp_s)
        return (up[0] + np.where(after, v * tau - down[0], 0.0),
                np.where(after, v - down[1], up[1]),
                np.where(after, -down[2], up[2]),
                np.where(after, -down[3], up[3]))

    return profile, t_stop + ramp_s


@frozen
class LinePath:
    """A straight line from start_m to end_m ([x, y, z], m) at speed_m_s [m/s], from rest
    and back to rest over ramp_s [s] each, after a climb to start_m; then hold."""

    type: Literal["line"] = "line"
    start_m: Point = (0.0, 0.0, 1.0)
    end_m: Point = (30.0, 0.0, 1.0)
    speed_m_s: Speed = 3.0
    climb_s: Climb = PAPER_CLIMB_S
    ramp_s: Ramp = 3.0

    def __post_init__(self) -> None:
        if self.start_m[2] < 0.2:
            raise ValueError(f"line start_m height {self.start_m[2]!r} m must be >= 0.2 m")
        if np.linalg.norm(np.subtract(self.end_m, self.start_m)) < 1e-3:
            raise ValueError("line end_m must differ from start_m")

    @property
    def label(self) -> str:
        return f"line at {self.speed_m_s:g} m/s"

    def table(self, duration: float) -> np.ndarray:
        a, b = np.array(self.start_m), np.array(self.end_m)
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        profile, t_path = _line_profile(length, self.speed_m_s, self.ramp_s)

        def kin(t: np.ndarray):
            s = profile(t)
            return tuple((a[i] + u[i] * s[0], u[i] * s[1], u[i] * s[2], u[i] * s[3])
                         for i in range(3))

        return sampled_family(self.start_m, self.climb_s, t_path, kin,
                              hold_s=max(duration, 1.0))


@frozen
class WaypointsPath:
    """Minimum-snap pieces through points_m ([[x, y, z], ...], m) with a peak speed of
    speed_m_s [m/s], at rest at the first and last point, after a climb to the first."""

    type: Literal["waypoints"] = "waypoints"
    points_m: tuple[Point, ...] = ((0.0, 0.0, 1.0), (2.0, 0.0, 1.5), (2.0, 2.0, 1.0),
                                   (0.0, 2.0, 1.5), (0.0, 0.0, 1.0))
    speed_m_s: Speed = 1.5
    climb_s: Climb = PAPER_CLIMB_S

    def __post_init__(self) -> None:
        if not 2 <= len(self.points_m) <= 200:
            raise ValueError(f"points_m needs 2 to 200 points, got {len(self.points_m)}")
        if self.points_m[0][2] < 0.2:
            raise ValueError(f"points_m[0] height {self.points_m[0][2]!r} m must be >= 0.2 m")
        for i in range(1, len(self.points_m)):
            if np.linalg.norm(np.subtract(self.points_m[i], self.points_m[i - 1])) < 1e-3:
                raise ValueError(f"points_m[{i}] repeats points_m[{i - 1}]")

    @property
    def label(self) -> str:
        return f"{len(self.points_m)} waypoints at {self.speed_m_s:g} m/s"

    def table(self, duration: float) -> np.ndarray:
        pts = np.array(self.points_m, dtype=float)
        pieces, durations = timed_min_snap(pts, self.speed_m_s)
        start = self.points_m[0]
        climb = np.zeros((1, N_CH, N_COEF))
        climb[0, 0, 0], climb[0, 1, 0] = start[0], start[1]
        climb[0, 2] = start[2] * SEPTIC_SMOOTHSTEP / self.climb_s ** np.arange(N_COEF)
        body = np.zeros((len(durations), N_CH, N_COEF))
        body[:, :3] = pieces
        hold = np.zeros((1, N_CH, N_COEF))
        hold[0, :3, 0] = pts[-1]
        t_end = self.climb_s + float(durations.sum())
        breaks = np.concatenate([[0.0], self.climb_s + np.concatenate([[0.0],
                                                                        np.cumsum(durations)]),
                                 [t_end + max(duration, 1.0)]])
        return pack_pieces(breaks, np.concatenate([climb, body, hold]), (start[0], start[1]))


MAX_CSV_ROWS = 200_000


ON_GROUND_M = 0.05  # a CSV path whose first sample is at most this high starts there
Noise = Annotated[float, bounds(0.0, 1.0)]  # a recorded path's noise [m]: below a metre
YawNoise = Annotated[float, bounds(0.0, np.pi)]  # [rad]: at most half a turn


@frozen
class CsvPath:
    """A path from a CSV file (header t,x,y,z and optionally yaw; times increasing), through
    the samples by a quintic spline at rest at both ends. A climb of climb_s [s] from the
    ground is put before the first sample unless that sample is on the ground (z <= ON_GROUND_M);
    the file's times then count from the end of the climb.

    noise_m [m] and yaw_noise_rad [rad] are the standard deviations of a recorded file's noise
    on x, y, z and on yaw: where not 0, the samples are first smoothed (`smoothed_samples`)."""

    type: Literal["csv"] = "csv"
    name: str = "csv"
    samples: tuple[tuple[float, ...], ...] = ()
    climb_s: Climb = PAPER_CLIMB_S
    noise_m: Noise = 0.0
    yaw_noise_rad: YawNoise = 0.0

    def __post_init__(self) -> None:
        if not 4 <= len(self.samples) <= MAX_CSV_ROWS:
            raise ValueError(f"a CSV path needs 4 to {MAX_CSV_ROWS} rows, got "
                             f"{len(self.samples)}")
        arr = np.array(self.samples, dtype=float)
        if arr.ndim != 2 or arr.shape[1] not in (4, 5):
            raise ValueError("CSV path rows need t, x, y, z (and optionally yaw)")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ValueError(f"CSV path row {bad + 2} holds a value that is not finite")
        dt = np.diff(arr[:, 0])
        if np.any(dt <= 0):
            bad = int(np.argmax(dt <= 0))
            raise ValueError(f"CSV path times must increase: row {bad + 3} has t = "
                             f"{float(arr[bad + 1, 0])!r} after {float(arr[bad, 0])!r}")
        if np.any(arr[:, 3] < 0):
            bad = int(np.argmax(arr[:, 3] < 0))
            raise ValueError(f"CSV path row {bad + 2} is below the ground "
                             f"(z = {float(arr[bad, 3])!r})")
        if arr[-1, 0] - arr[0, 0] > MAX_DURATION_S:
            raise ValueError(f"CSV path spans {arr[-1, 0] - arr[0, 0]:g} s, more than "
                             f"{MAX_DURATION_S:g} s")

    @property
    def label(self) -> str:
        smooth = f", smoothed for {self.noise_m:g} m" if self.noise_m > 0 else ""
        return f"csv {self.name}{smooth}"

    @property
    def on_ground(self) -> bool:
        """The file's first sample is on the ground (no climb before it)."""
        return self.samples[0][3] <= ON_GROUND_M

    @property
    def start_s(self) -> float:
        """Flight time [s] of the file's first sample: 0 on the ground, else after the climb."""
        return 0.0 if self.on_ground else self.climb_s

    @property
    def rest_pieces_s(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Flight times [s] of the file's first and last sample intervals, where the spline
        comes from rest and goes to rest."""
        t = [self.start_s + row[0] - self.samples[0][0] for row in self.samples]
        return (t[0], t[1]), (t[-2], t[-1])

    @property
    def noise_estimate_m(self) -> float:
        """The samples' noise [m] as their third differences show it: for evenly spaced
        samples of a smooth path with white noise sigma, the third difference is the noise's
        (variance 20 sigma^2) and a robust spread gives sigma (1.4826 MAD / sqrt(20)); the
        largest of x, y, z. A path that is not smooth at its sampling rate reads high."""
        d = np.diff(np.array(self.samples, dtype=float)[:, 1:4], 3, axis=0)
        mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
        return float(np.max(1.4826 * mad / np.sqrt(20.0)))

    def smoothed_samples(self) -> np.ndarray:
        """The samples (n, 5: t, x, y, z, yaw unwrapped; yaw 0 if the file has none), each
        channel with a noise level sigma > 0 replaced by its values on `smooth_at_rest`.
        z stays at or above the ground."""
        arr = np.array(self.samples, dtype=float)
        if arr.shape[1] == 5:
            arr[:, 4] = np.unwrap(arr[:, 4])
        else:
            arr = np.column_stack([arr, np.zeros(len(arr))])
        for ch, sigma in ((1, self.noise_m), (2, self.noise_m), (3, self.noise_m),
                          (4, self.yaw_noise_rad)):
            if sigma > 0:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    arr[:, ch] = smooth_at_rest(arr[:, 0], arr[:, ch], sigma)
                short = [w for w in caught if "s too small" in str(w.message)]
                for w in caught:  # anything but FITPACK's "s too small" goes on as it was
                    if w not in short:
                        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                if short:  # FITPACK's knot search stopped short of n sigma^2
                    name, key = (("x", "y", "z")[ch - 1], "noise_m") if ch < 4 else \
                        ("yaw", "yaw_noise_rad")
                    estimate = (f"; the samples' third differences suggest about "
                                f"{1e3 * self.noise_estimate_m:.3g} mm of noise" if ch < 4 else "")
                    warn(f"path {self.label!r}: its {name} samples vary more than {key} = "
                         f"{sigma:g} allows (FITPACK found no spline within n sigma^2 of them; "
                         f"its last knots are used){estimate} (docs/paths.md)")
        arr[:, 3] = np.maximum(arr[:, 3], 0.0)
        return arr

    def table(self, duration: float) -> np.ndarray:
        return _csv_table(self, duration)


def smooth_at_rest(t: np.ndarray, y: np.ndarray, sigma: float) -> np.ndarray:
    """y's values at t [s] on a quintic least-squares spline at rest at both ends (velocity
    and acceleration zero), for white noise of standard deviation sigma on y.

    The knots are FITPACK's for sum((y - s(t))^2) <= n sigma^2 (its rule for a known noise
    level; Dierckx 1993, scipy's UnivariateSpline). On those knots, the fit at rest: a
    clamped B-spline's velocity and acceleration at an end are zero exactly when its first
    (last) three coefficients are equal, so those are one unknown. (FITPACK's own fit is
    free at the ends and follows the last few samples' noise there.)"""
    from scipy import sparse
    from scipy.interpolate import BSpline, UnivariateSpline
    from scipy.sparse.linalg import spsolve

    inner = np.zeros(0)  # 4 or 5 samples: one quintic from rest to rest
    if len(t) > 5:
        knots = UnivariateSpline(t, y, k=5, s=len(t) * sigma ** 2).get_knots()
        inner = knots[(knots > t[0]) & (knots < t[-1])]
    tv = np.concatenate([np.full(6, t[0]), inner, np.full(6, t[-1])])
    basis = BSpline.design_matrix(t, tv, 5).tocsc()
    m = basis.shape[1]
    col = np.concatenate([[0, 0, 0], np.arange(1, m - 5), [m - 5] * 3])  # ends joined
    join = sparse.csc_matrix((np.ones(m), (np.arange(m), col)), shape=(m, m - 4))
    a = basis @ join
    c = spsolve((a.T @ a).tocsc(), a.T @ y)
    return np.asarray(a @ c)


def _csv_table(path: CsvPath, duration: float) -> np.ndarray:
    from scipy.interpolate import PPoly, make_interp_spline

    arr = path.smoothed_samples()
    t = arr[:, 0] - arr[0, 0]
    ys = arr[:, 1:]
    rest = [(1, np.zeros(ys.shape[1])), (2, np.zeros(ys.shape[1]))]
    spl = make_interp_spline(t, ys, k=5, bc_type=(rest, rest))
    per_channel = [PPoly.from_spline((spl.t, spl.c[:, ch], spl.k)) for ch in range(N_CH)]
    x = per_channel[0].x  # the same breaks for every channel
    keep = np.diff(x) > 1e-12
    brk = np.concatenate([x[:-1][keep], [x[-1]]])
    asc = np.zeros((int(keep.sum()), N_CH, N_COEF))
    for ch, pp in enumerate(per_channel):  # pp.c: (6, n), descending powers
        asc[:, ch, :6] = pp.c[::-1][:, keep].T
    start = arr[0, 1:4]
    blocks, breaks = [], []
    t0 = path.start_s
    if not path.on_ground:
        climb = np.zeros((1, N_CH, N_COEF))
        climb[0, 0, 0], climb[0, 1, 0] = start[0], start[1]
        climb[0, 2] = start[2] * SEPTIC_SMOOTHSTEP / path.climb_s ** np.arange(N_COEF)
        climb[0, 3, 0] = asc[0, 3, 0]
        blocks.append(climb)
        breaks.append(0.0)
    blocks.append(asc)
    breaks.extend((t0 + brk).tolist())
    hold = np.zeros((1, N_CH, N_COEF))
    hold[0, :, 0] = [pp(x[-1]) for pp in per_channel]
    blocks.append(hold)
    breaks.append(t0 + float(x[-1]) + max(duration, 1.0))
    return pack_pieces(np.array(breaks), np.concatenate(blocks), (start[0], start[1]))


PathSpec = PaperPath | HoverPath | CirclePath | Figure8Path | LinePath | WaypointsPath | CsvPath


@lru_cache(maxsize=128)
def _path_table(path: PathSpec, duration: float) -> np.ndarray:
    return path.table(duration)  # read-only: shared by every caller


def path_table(path: PathSpec, duration: float) -> np.ndarray:
    """The packed table of a path for a flight of `duration` [s]: a writable copy of the
    cached one, as Vehicle.pack and pack_spin give (the compiled core then sees one array
    type, and compiles once)."""
    return _path_table(path, duration).copy()
