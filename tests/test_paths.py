"""Paths: families against their closed forms, smoothness, waypoints, CSV, files, feasibility."""

import re

import numpy as np
import pytest

from quadftc import (
    PATH_NAMES,
    CirclePath,
    Figure8Path,
    HoverPath,
    InputError,
    LinePath,
    WaypointsPath,
    load_path,
    preset,
)
from quadftc.paths import CsvPath, check_feasible, parse_path_csv, parse_path_toml, sample_path
from quadftc.paths.evaluate import REF_ACC, REF_JERK, REF_POS, REF_VEL, REF_YAW
from quadftc.paths.minsnap import min_snap

SMOOTH = [n for n in PATH_NAMES if n != "paper"]


def kin(path, ts, duration=60.0):
    r = sample_path(path, duration, np.asarray(ts, dtype=float))
    return (r[:, REF_POS:REF_POS + 3], r[:, REF_VEL:REF_VEL + 3], r[:, REF_ACC:REF_ACC + 3],
            r[:, REF_JERK:REF_JERK + 3])


@pytest.mark.parametrize("name", list(PATH_NAMES))
def test_every_path_starts_on_the_ground_at_rest(name):
    p, v, a, _ = kin(PATH_NAMES[name], [0.0])
    assert p[0, 2] == 0.0
    if name != "paper":  # the paper's climb starts at 0.1 m/s, as the paper writes it
        assert np.all(v[0] == 0.0) and np.all(a[0] == 0.0)


@pytest.mark.parametrize("name", SMOOTH)
def test_smooth_paths_are_continuous_in_velocity_acceleration_jerk(name):
    """Across every knot (sampled 1 us apart) the derivatives do not jump, and each
    derivative agrees with the numerical derivative of the one below it."""
    ts = np.arange(0.0, 55.0, 1e-3)
    p, v, a, j = kin(PATH_NAMES[name], ts)
    h = 1e-3
    for lo, hi, scale in ((p, v, 1.0), (v, a, 1.0), (a, j, 10.0)):
        num = (lo[2:] - lo[:-2]) / (2 * h)
        assert np.abs(num - hi[1:-1]).max() < 1e-3 * scale * max(1.0, np.abs(hi).max())
    step = np.abs(np.diff(np.column_stack([v, a, j]), axis=0)).max(axis=0)
    assert step.max() < 0.02  # no jump larger than what 1 ms of smooth change gives


def test_paper_path_is_the_papers_formula():
    ts = np.array([0.0, 5.0, 10.0, 20.0, 37.5, 50.0])
    p, v, _, _ = kin(PATH_NAMES["paper"], ts, 50.0)
    a = 2 * np.pi * (ts - 10) / 40
    want = np.where(ts[:, None] < 10, np.column_stack([0 * ts, 0 * ts, ts / 10]),
                    np.column_stack([1 - np.cos(a), np.sin(a), np.ones_like(ts)]))
    np.testing.assert_allclose(p, want, atol=1e-15)
    assert v[1, 2] == pytest.approx(0.1) and v[3, 1] == pytest.approx(2 * np.pi / 40 * np.cos(a[3]))


def test_each_paths_derivatives_are_the_derivatives_of_its_position():
    """Velocity, acceleration and jerk of every path (the paper's formula included) against
    central differences of position, velocity and acceleration (h = 1e-4 s; the difference's
    error is h^2/6 of the next derivative, below 1e-5 here), away from the pieces' joints."""
    h = 1e-4
    for path in PATH_NAMES.values():
        ts = np.linspace(12.3, 47.9, 37)  # off the paper's 10 s corner and the tables' knots
        p0, v0, a0, j0 = kin(path, ts, 50.0)
        pp, vp, ap, _ = kin(path, ts + h, 50.0)
        pm, vm, am, _ = kin(path, ts - h, 50.0)
        np.testing.assert_allclose(v0, (pp - pm) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(a0, (vp - vm) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(j0, (ap - am) / (2 * h), atol=1e-4)


def test_circle_equals_its_closed_form():
    c = CirclePath(radius_m=2.0, speed_m_s=2.0, height_m=1.5)
    ts = np.linspace(c.climb_s, 55.0, 4001)
    p, v, a, j = kin(c, ts)
    x, y, z = c.kinematics(ts - c.climb_s)
    for got, ch in zip((p, v, a, j), range(4), strict=True):
        np.testing.assert_allclose(got[:, 0], x[ch], atol=1e-6)
        np.testing.assert_allclose(got[:, 1], y[ch], atol=1e-6)
    cruise = ts > c.climb_s + c.ramp_s
    assert np.linalg.norm(v[cruise], axis=1) == pytest.approx(2.0, abs=1e-6)
    assert np.linalg.norm(a[cruise], axis=1) == pytest.approx(2.0**2 / 2.0, abs=1e-6)
    assert np.hypot(p[cruise, 0] - 2.0, p[cruise, 1]) == pytest.approx(2.0, abs=1e-6)
    assert np.all(p[:, 2] == pytest.approx(1.5))


def test_figure8_peak_speed_and_shape():
    f = Figure8Path(size_m=2.0, period_s=8.0)
    ts = np.linspace(20.0, 50.0, 30001)
    p, v, _, _ = kin(f, ts)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(f.peak_speed_m_s, rel=1e-4)
    assert f.peak_speed_m_s > 2.0
    assert np.abs(p[:, 0]).max() == pytest.approx(2.0, rel=1e-4)
    assert np.abs(p[:, 1]).max() == pytest.approx(1.0, rel=1e-4)


def test_line_accelerates_cruises_and_stops_at_the_end():
    line = LinePath(start_m=(1.0, 2.0, 1.0), end_m=(31.0, 2.0, 2.0), speed_m_s=3.0)
    ts = np.linspace(0.0, 60.0, 60001)
    p, v, _, _ = kin(line, ts)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() == pytest.approx(3.0, abs=1e-5)  # septic pieces: 1.1e-6 measured
    np.testing.assert_allclose(p[-1], (31.0, 2.0, 2.0), atol=1e-9)
    assert speed[-1] == 0.0
    np.testing.assert_allclose(p[0], (1.0, 2.0, 0.0))


def test_short_line_lowers_its_top_speed():
    line = LinePath(start_m=(0.0, 0.0, 1.0), end_m=(1.0, 0.0, 1.0), speed_m_s=5.0, ramp_s=2.0)
    _, v, _, _ = kin(line, np.linspace(0, 30, 30001))
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(0.5, abs=1e-6)  # L / ramp_s


def test_waypoints_pass_through_points_at_the_requested_peak_speed():
    w = WaypointsPath(points_m=((0, 0, 1), (3, 0, 1), (3, 3, 2), (0, 3, 1), (0, 0, 1)),
                      speed_m_s=2.0)
    ts = np.arange(0.0, 60.0, 1e-3)
    p, v, _, _ = kin(w, ts)
    for pt in w.points_m:
        assert np.min(np.linalg.norm(p - np.array(pt), axis=1)) < 2e-3
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(2.0, rel=1e-3)
    np.testing.assert_allclose(p[-1], (0, 0, 1), atol=1e-9)


def test_min_snap_is_continuous_to_the_sixth_derivative():
    pts = np.array([[0.0, 0, 1], [2, 1, 1], [3, -1, 2], [5, 0, 1]])
    T = np.array([2.0, 1.5, 2.5])
    c = min_snap(pts, T)
    k = np.arange(8)
    for i in range(2):
        for order in range(1, 7):
            fall_end = np.array([np.prod(np.arange(j - order + 1, j + 1)) if j >= order else 0
                                 for j in k], dtype=float)
            power = np.where(k >= order, T[i] ** np.maximum(k - order, 0), 0)
            end = (c[i] * fall_end * power).sum(1)
            start = c[i + 1][:, order] * np.prod(np.arange(1, order + 1))
            np.testing.assert_allclose(end, start, rtol=1e-8, atol=1e-8)


def snap_squared(pieces, T, n=4001):
    """Integral of the squared snap of septic pieces (M, dims, 8) with durations T."""
    tot = 0.0
    for c, dur in zip(pieces, T, strict=True):
        tau = np.linspace(0, dur, n)
        s = sum(c[:, j, None] * j * (j - 1) * (j - 2) * (j - 3) * tau[None, :] ** (j - 4)
                for j in range(4, 8))
        tot += np.trapezoid((s**2).sum(0), tau)
    return tot


def test_min_snap_beats_another_path_through_the_same_points():
    """Against septic Hermite pieces at rest at every waypoint (C3, same points, same times)."""
    from quadftc.paths.pieces import hermite_pieces

    pts = np.array([[0.0, 0, 1], [2, 1, 1], [3, -1, 2], [5, 0, 1]])
    T = np.array([2.0, 1.5, 2.5])
    best = snap_squared(min_snap(pts, T), T)
    t = np.concatenate([[0.0], np.cumsum(T)])
    z = np.zeros(len(t))
    other = np.stack([hermite_pieces(t, (pts[:, d], z, z, z)) for d in range(3)], axis=1)
    assert best < 0.9 * snap_squared(other, T)


def test_csv_path_through_its_samples(tmp_path):
    c = CirclePath(radius_m=1.0, speed_m_s=1.0)
    ts = np.linspace(10.0, 40.0, 301)
    pos = kin(c, ts)[0]
    rows = ["t,x,y,z"] + [f"{t - 10.0:.6f},{x:.9f},{y:.9f},{z:.9f}" for t, (x, y, z)
                          in zip(ts, pos, strict=True)]
    f = tmp_path / "circle.csv"
    f.write_text("\n".join(rows) + "\n")
    path = load_path(str(f))
    got = kin(path, ts)[0]  # the climb of 10 s comes first; the file's t = 0 is flight t = 10
    np.testing.assert_allclose(got, pos, atol=1e-6)
    p0, v0, _, _ = kin(path, [0.0])
    assert p0[0, 2] == 0.0 and np.all(v0 == 0.0)


def test_csv_yaw_column():
    text = "t,x,y,z,yaw\n" + "\n".join(f"{t},{t * 0.1},0,1,{0.5 * t}" for t in range(8))
    path = parse_path_csv(text)
    r = sample_path(path, 30.0, np.array([10.0 + 3.0]))
    assert r[0, REF_YAW] == pytest.approx(1.5, abs=1e-6)


CSV_BAD = [
    ("", "empty"),
    ("t,x,y\n0,0,0\n", "header"),
    ("t,x,y,z\n0,0,0,1\n1,0,0,1\n", "4 to"),
    ("t,x,y,z\n0,0,0,1\n1,0,0,1\n1,0,0,1\n2,0,0,1\n",
     r"times must increase: row 4 has t = 1\.0 after 1\.0$"),
    ("t,x,y,z\n0,0,0,1\n1,0,0,1\n2,0,0,nan\n3,0,0,1\n", "not finite"),
    ("t,x,y,z\n0,0,0,1\n1,0,0,1\n2,0,0,-1\n3,0,0,1\n", r"row 4 is below the ground \(z = -1\.0\)$"),
    ("t,x,y,z\n0,0,0,1\n1,0,0\n", "3 values"),
    ("t,x,y,z\n0,0,0,1\n1,a,0,1\n", "not a number"),
]


@pytest.mark.parametrize("text,needle", CSV_BAD)
def test_csv_errors_name_the_row_or_value(text, needle):
    with pytest.raises(InputError, match=needle):
        parse_path_csv(text)


def test_toml_path_files(tmp_path):
    p = parse_path_toml('type = "circle"\nradius_m = 3.0\nspeed_m_s = 1.5\n')
    assert p == CirclePath(radius_m=3.0, speed_m_s=1.5)
    assert parse_path_toml('type = "hover"\nheight_m = 2\n') == HoverPath(height_m=2.0)
    with pytest.raises(InputError, match="key 'radius_m'.*-1"):
        parse_path_toml('type = "circle"\nradius_m = -1\n')
    with pytest.raises(InputError, match=r"missing key 'type' \(one of paper, .*, csv\)"):
        parse_path_toml("radius_m = 1\n")
    with pytest.raises(InputError, match="unknown key 'radius'"):
        parse_path_toml('type = "circle"\nradius = 1\n')
    with pytest.raises(InputError, match="key 'type'.*'spiral'"):
        parse_path_toml('type = "spiral"\n')
    with pytest.raises(InputError, match=r"got 'circel' \(did you mean 'circle'\?\)"):
        parse_path_toml('type = "circel"\n')
    with pytest.raises(InputError, match="repeats"):
        parse_path_toml('type = "waypoints"\npoints_m = [[0, 0, 1], [0, 0, 1]]\n')
    with pytest.raises(InputError, match=r"\.json"):
        load_path(str(tmp_path / "p.json"))


def test_infeasible_paths_are_refused_naming_time_and_demand():
    fast = CirclePath(radius_m=2.0, speed_m_s=9.0)
    tilt = r"asks for 7[0-9]\.[0-9] deg of tilt at t = .* allows 30 deg"
    with pytest.raises(InputError, match=tilt):
        check_feasible(fast, preset("physical"), 50.0)
    # Allowed 80 deg, the x500 (thrust-to-weight 1.74) runs out of thrust first: 22.5 m/s^2
    # need 2 kg x sqrt(22.5^2 + 9.8^2) + drag = 50.5 N, 90 % of its rotors give 30.8 N.
    hard = LinePath(end_m=(40.0, 0.0, 1.0), speed_m_s=12.0, ramp_s=1.0)
    thrust = r"5[0-9]\.[0-9]+ N of thrust at t = .* gives 30\.[0-9]+ N"
    with pytest.raises(InputError, match=thrust):
        check_feasible(hard, preset("x500").with_(tilt_max_deg=80.0), 50.0)
    check_feasible(PATH_NAMES["circle"], preset("crazyflie"), 50.0)  # the default is flyable


def _blip_csv(step_s: float) -> CsvPath:
    """At rest at 1 m, then x out to 1 m and back in two samples step_s apart, then rest."""
    rows = [(0.0, 0.0), (step_s, 0.0), (2 * step_s, 1.0), (3 * step_s, 0.0), (4 * step_s, 0.0)]
    return parse_path_csv("t,x,y,z\n" + "\n".join(f"{t!r},{x},0,1" for t, x in rows))


@pytest.mark.parametrize("step_s", [1e-3, 2.5e-3, 4e-3])
def test_a_csv_blip_between_the_checks_samples_is_refused(step_s):
    """A file sampled faster than the check's 100 Hz: a 1 m excursion within 4-16 ms asks for
    thousands of m/s^2; the 100 Hz grid alone lands on none of its pieces (it flew and was
    lost, 2026-12-25)."""
    path = _blip_csv(step_s)
    with pytest.raises(InputError, match=r"asks for (8\d|90)\.\d deg of tilt at t = 10\.0"):
        check_feasible(path, preset("x450"), 20.0)


def test_check_times_add_samples_on_short_pieces_only():
    from quadftc.paths import CHECK_HZ, PIECE_SAMPLES, check_times, path_table
    from quadftc.paths.evaluate import P_HEAD, P_NSEG

    grid = np.linspace(0.0, 20.0, int(20.0 * CHECK_HZ) + 1)
    for path in (PATH_NAMES["figure8"], _moving_csv(0.0, 0.0)):  # 0.1 s pieces: the grid
        np.testing.assert_array_equal(check_times(path, 20.0), grid)
    for step_s in (1e-3, 0.02):  # four intervals shorter than the grid's, and 2 grid steps
        path = _blip_csv(step_s)
        ts = check_times(path, 20.0)
        table = path_table(path, 20.0)
        breaks = table[P_HEAD:P_HEAD + int(table[P_NSEG]) + 1]
        short = np.flatnonzero(np.diff(breaks) < PIECE_SAMPLES / CHECK_HZ)
        assert short.size >= 4
        for i in short:
            inside = ts[(ts >= breaks[i]) & (ts < breaks[i + 1] - 1e-12)]
            assert inside.size >= PIECE_SAMPLES
        assert np.all(np.diff(ts) > 0) and ts[0] == 0.0 and ts[-1] == 20.0
        assert set(grid) <= set(ts)


def _moving_csv(v_start: float, v_end: float) -> CsvPath:
    """1 m up, x from a start speed to an end speed over 20 s in 0.1 s samples."""
    t = np.linspace(0.0, 20.0, 201)
    x = v_start * t + (v_end - v_start) * t ** 2 / 40.0
    return parse_path_csv("t,x,y,z\n" + "\n".join(f"{a:.3f},{b:.6f},0,1" for a, b in
                                                    zip(t, x, strict=True)))


@pytest.mark.parametrize("v_start,v_end,row,when", [(0.5, 0.0, "first", 10.0),
                                                     (0.0, 0.5, "last", 30.0)])
def test_csv_that_starts_or_ends_moving_is_refused_with_the_reason(v_start, v_end, row, when):
    # 0.5 m/s stopped within one 0.1 s sample: about 20 m/s^2 (64 deg); the hint names the
    # interval. The climb of 10 s puts the file's t = 0 at flight t = 10.
    path = _moving_csv(v_start, v_end)
    np.testing.assert_allclose(path.rest_pieces_s, [[10.0, 10.1], [29.9, 30.0]], atol=1e-9)
    hint = rf"at t = (\d+\.\d+) s.*file's {row} sample interval"
    with pytest.raises(InputError, match=hint) as e:
        check_feasible(path, preset("physical"), 40.0)
    t_bad = float(re.search(r"at t = (\d+\.\d+) s", str(e.value)).group(1))
    assert abs(t_bad - when) <= 0.1


def test_csv_refused_inside_the_file_gets_no_rest_hint():
    t = np.linspace(0.0, 20.0, 201)
    x = np.where(t > 10.0, 0.3 * np.sin(8.0 * (t - 10.0)) * np.minimum(1.0, 20.0 - t), 0.0)
    path = parse_path_csv("t,x,y,z\n" + "\n".join(f"{a:.3f},{b:.6f},0,1" for a, b in
                                                    zip(t, x, strict=True)))
    with pytest.raises(InputError, match="deg of tilt") as e:  # 0.3 x 64 m/s^2 at 8 rad/s
        check_feasible(path, preset("physical"), 40.0)
    assert "sample interval" not in str(e.value)


@pytest.mark.parametrize("name", [n for n in PATH_NAMES if n != "paper"])  # paper: a formula
def test_after_its_end_a_path_holds_its_last_point_at_rest(name):
    """Past the table's last time the reference stays where the last piece ended (continuous
    in position and yaw), with zero velocity, acceleration, jerk and yaw rate."""
    from quadftc.paths import path_table
    from quadftc.paths.evaluate import P_HEAD, P_NSEG, REF_YAW_RATE

    path = load_path(name)
    pa = path_table(path, 20.0)
    t_end = pa[P_HEAD + int(pa[P_NSEG])]
    before, *after = sample_path(path, 20.0, np.array([t_end - 1e-9, t_end, t_end + 7.5]))
    for ref in after:
        np.testing.assert_allclose(ref[REF_POS:REF_POS + 3], before[REF_POS:REF_POS + 3],
                                   atol=1e-6)
        assert ref[REF_YAW] == pytest.approx(before[REF_YAW], abs=1e-6)
        assert not np.any(ref[REF_VEL:REF_JERK + 3]) and ref[REF_YAW_RATE] == 0.0
