"""`quadftc path`: a path printed as a path file reads back to the same path, and what it says
the path asks of a vehicle agrees with an independent computation and with the check before
flying."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadftc._schema import InputError, replace
from quadftc.cli import main
from quadftc.paths import (
    PATH_NAMES,
    THRUST_USE,
    CirclePath,
    CsvPath,
    Figure8Path,
    HoverPath,
    LinePath,
    WaypointsPath,
    check_feasible,
    load_path,
    parse_path_toml,
    sample_path,
)
from quadftc.paths.describe import describe_path, path_toml
from quadftc.paths.evaluate import REF_POS
from quadftc.plant.vehicle import preset

PAPER, X450 = preset("paper"), preset("x450")


def _lines(capsys, *argv):
    assert main(["path", *argv]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("name", list(PATH_NAMES))
def test_each_family_printed_reads_back_to_itself(name, capsys):
    out = _lines(capsys, name)
    assert parse_path_toml(out) == PATH_NAMES[name]
    assert out.splitlines()[:2] == [f"# quadftc path file: {PATH_NAMES[name].label}",
                                    "# Keys, units and defaults: docs/paths.md."]
    assert "# Derived (comments, not read back):" in out


@settings(max_examples=40, deadline=None)
@given(st.one_of(
    st.builds(CirclePath, radius_m=st.floats(0.1, 1e3), speed_m_s=st.floats(0.01, 50.0),
              height_m=st.floats(0.2, 500.0), climb_s=st.floats(1.0, 600.0),
              ramp_s=st.floats(0.5, 600.0)),
    st.builds(Figure8Path, size_m=st.floats(0.1, 1e3), period_s=st.floats(1.0, 3600.0)),
    st.builds(HoverPath, height_m=st.floats(0.2, 500.0)),
    st.builds(LinePath, end_m=st.tuples(st.floats(5.0, 1e4), st.floats(-1e4, 1e4),
                                        st.floats(0.0, 500.0)),
              speed_m_s=st.floats(0.01, 50.0)),
    st.builds(WaypointsPath, points_m=st.lists(
        st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(0.2, 500.0)),
        min_size=2, max_size=6, unique_by=lambda p: round(p[0], 1)).map(tuple))))
def test_any_family_value_round_trips_bit_for_bit(path):
    assert parse_path_toml(path_toml(path)) == path


@pytest.mark.parametrize("name", ['rec.csv', 'a "quoted" \\ name.csv', 'vol\x7f.csv',
                                  'flug ü 🛩.csv', 'tab\tand\nline.csv'])
def test_a_csv_path_prints_a_file_of_type_csv_naming_its_samples(name, tmp_path):
    rows = [(0.0, 0.0, 0.0, 1.0), (1.0, 0.1, 0.0, 1.0), (2.0, 0.3, 0.1, 1.1),
            (3.0, 0.4, 0.2, 1.0), (4.0, 0.4, 0.2, 1.0)]
    (tmp_path / name).write_text("t,x,y,z\n" + "\n".join(",".join(map(repr, r)) for r in rows),
                                 encoding="utf-8")
    path = load_path(tmp_path / name)
    assert isinstance(path, CsvPath) and path.name == name
    path = replace(path, noise_m=0.0015, yaw_noise_rad=0.25, climb_s=7.5)
    printed = tmp_path / "printed.toml"
    printed.write_text(path_toml(path), encoding="utf-8")
    assert load_path(printed) == path
    assert all(line.startswith("# ") for line in path_toml(path).splitlines()[:2])


def _fields(lines, key):
    """The numbers after `key` in describe_path's lines: value, then its time."""
    text = " ".join(lines)
    tail = text.split(key, 1)[1].split()
    return float(tail[0]), float(tail[4].rstrip(")")) if tail[2] == "(t" else math.nan


@pytest.mark.parametrize("vehicle", [PAPER, X450, preset("crazyflie")])
def test_circle_demands_agree_with_the_closed_form(vehicle):
    """At the steady speed (a long ramp: its tangential acceleration adds little), |f| =
    |m v^2/R, D v, m g| and the tilt its angle; printed to 4 digits, 0.1 deg."""
    path = CirclePath(radius_m=3.0, speed_m_s=2.5, ramp_s=20.0)
    lines = describe_path(path, vehicle, 80.0)
    v, r = path.speed_m_s, path.radius_m
    assert _fields(lines, "largest speed")[0] == pytest.approx(v, rel=6e-4)
    assert _fields(lines, "acceleration")[0] == pytest.approx(v * v / r, rel=6e-4)
    drag = max(vehicle.translational_drag_n_s_m)
    steady = math.hypot(vehicle.mass_kg * v * v / r, drag * v,
                        vehicle.mass_kg * vehicle.gravity_m_s2)
    assert _fields(lines, "largest thrust")[0] == pytest.approx(steady, rel=6e-4)
    tilt = math.degrees(math.atan2(math.hypot(vehicle.mass_kg * v * v / r, drag * v),
                                   vehicle.mass_kg * vehicle.gravity_m_s2))
    assert _fields(lines, "largest tilt")[0] == pytest.approx(tilt, abs=0.06)
    assert "still moving at the end of the flight (80 s)" in lines[1]
    assert lines[1].startswith("x 0 to 6 m, y -3 to 3 m, z 0 to 1 m")  # not -0 (rounding)
    assert lines[2].endswith(", yaw rate 0")


def test_hover_demands_are_the_septic_climbs_closed_form():
    """z = h S(t / T), S = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7: the largest of its first three
    derivatives (numpy's polynomial, finely sampled) times h / T^k, and m (g + a) of thrust."""
    h, T = 2.5, 8.0
    S = np.polynomial.Polynomial([0, 0, 0, 0, 35, -84, 70, -20])
    s = np.linspace(0.0, 1.0, 200_001)
    peak = [(float(np.abs(S.deriv(k)(s)).max()) * h / T ** k,
             float(s[np.argmax(np.abs(S.deriv(k)(s)))]) * T) for k in (1, 2, 3)]
    lines = describe_path(HoverPath(height_m=h, climb_s=T), PAPER, 20.0)
    assert lines[1] == ("x 0 to 0 m, y 0 to 0 m, z 0 to 2.5 m; 2.5 m flown; at rest from "
                        "t = 8.00 s")
    assert lines[2] == (f"largest speed {peak[0][0]:.4g} m/s (t = {peak[0][1]:.2f} s), "
                        f"acceleration {peak[1][0]:.4g} m/s^2 (t = {peak[1][1]:.2f} s), "
                        f"jerk {peak[2][0]:.4g} m/s^3 (t = {peak[2][1]:.2f} s), yaw rate 0")
    f = PAPER.mass_kg * (PAPER.gravity_m_s2 + peak[1][0])
    assert lines[3] == (f"on vehicle 'paper' (0.5 kg): largest tilt 0.0 deg (t = 0.00 s) of 30 "
                        f"allowed; largest thrust {f:.4g} N (t = {peak[1][1]:.2f} s) of "
                        f"{THRUST_USE * PAPER.max_thrust_n:.4g} N (90 % of the rotors' maximum)")
    assert lines[4] == ("within both: quadftc run accepts it on this vehicle (the check judges "
                        "tilt and thrust, not jerk)")
    assert describe_path(HoverPath(), PAPER, 0.001)[1].endswith(" m flown; at rest throughout")


def test_yaw_rate_and_jerk_are_their_own_channels(tmp_path):
    """A CSV path turning on the spot: yaw rate from the yaw column only, no jerk from it."""
    t = np.arange(0.0, 21.0)
    yaw = 3.0 * (1 - np.cos(np.pi * t / 20.0))
    body = "\n".join(f"{a:.17g},0.0,0.0,1.0,{b:.17g}" for a, b in zip(t, yaw, strict=True))
    (tmp_path / "turn.csv").write_text("t,x,y,z,yaw\n" + body)
    lines = describe_path(load_path(tmp_path / "turn.csv"), PAPER, 40.0)
    rate = _fields(lines, "yaw rate")[0]
    assert lines[2].endswith("rad/s (t = 20.00 s)")
    assert rate == pytest.approx(3.0 * np.pi / 20.0, rel=1e-3)  # the peak, t = 10 s into the file
    assert _fields(lines, "jerk")[0] == pytest.approx(52.5 / 1000.0, rel=1e-3)  # the climb's


def test_length_flown_is_the_sampled_positions_chord_sum():
    """The length (the speed integrated) against an independent sum of the positions' steps."""
    for path in (Figure8Path(), WaypointsPath(), LinePath(end_m=(12.0, 5.0, 3.0))):
        ts = np.linspace(0.0, 50.0, 5001)
        pos = sample_path(path, 50.0, ts)[:, REF_POS:REF_POS + 3]
        chords = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        text = describe_path(path, PAPER, 50.0)[1]
        flown = float(text.split("; ")[1].split(" m flown")[0])
        assert flown == pytest.approx(chords, rel=6e-4)  # printed to 4 digits


def test_a_line_comes_to_rest_where_its_profile_ends():
    """Default line: 30 m at 3 m/s with 3 s ramps: 3 + 7 + 3 s after a 10 s climb."""
    assert "at rest from t = 23.00 s" in describe_path(LinePath(), PAPER, 50.0)[1]
    assert describe_path(Figure8Path(size_m=2.5), PAPER, 50.0)[1].startswith(
        "x -2.5 to 2.5 m, y -1.25 to 1.25 m, z 0 to 1 m")
    assert "at rest from t = 10.00 s" in describe_path(HoverPath(), PAPER, 50.0)[1]
    assert "x 0 to 0 m, y 0 to 0 m, z 0 to 1 m; 1 m flown" in describe_path(
        HoverPath(), PAPER, 50.0)[1]


def test_verdict_is_the_check_before_flying():
    slow, fast = CirclePath(), CirclePath(speed_m_s=9.0)
    assert "quadftc run accepts it" in describe_path(slow, PAPER, 50.0)[-1]
    with pytest.raises(InputError) as e:
        check_feasible(fast, PAPER, 50.0)
    assert describe_path(fast, PAPER, 50.0)[-1] == f"quadftc run refuses it: {e.value}"
    limit = THRUST_USE * PAPER.max_thrust_n
    assert f"of {limit:.4g} N" in describe_path(fast, PAPER, 50.0)[3]


def test_a_csv_path_states_its_samples_and_noise(tmp_path):
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0 + 1e-9, 0.05)
    x = 0.5 * (1 - np.cos(np.pi * t / 20.0)) + rng.normal(0, 0.001, t.size)
    t = t + 5.0  # the file's own clock
    body = "\n".join(f"{a:.17g},{b:.17g},0.0,1.0" for a, b in zip(t, x, strict=True))
    (tmp_path / "r.csv").write_text("t,x,y,z\n" + body)
    path = load_path(tmp_path / "r.csv")
    lines = describe_path(path, PAPER, 40.0)
    assert lines[-2] == (f"{t.size} samples over 20 s (median interval 0.05 s, 20 Hz), flown "
                         f"from t = 10 to 30 s")
    assert f"{1e3 * path.noise_estimate_m:.3g} mm of noise" in lines[-1]
    assert 0.7 < path.noise_estimate_m / 0.001 < 1.4


def test_cli_prints_for_the_vehicle_and_duration_given(capsys):
    out = _lines(capsys, "figure8", "--vehicle", "x450", "--duration", "30")
    assert "on vehicle 'x450' (2.0843 kg)" in out and "over a 30 s flight" in out


@pytest.mark.parametrize("argv, needle", [
    (["path", "nope.csv"], "cannot read path file 'nope.csv'"),
    (["path", "circle", "--vehicle", "nope"], "vehicle must be a preset"),
    (["path", "circle", "--duration", "0"], "duration [s] must be > 0"),
    (["path", "circle", "--duration", "inf"], "must be finite"),
    (["path", "circle", "--duration", "3601"], "must be <= 3600"),
    (["path"], "required: NAME|FILE"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert needle in cap.err and cap.err.count("\n") == 1 and cap.out == ""


def test_the_recorded_example_asks_for_noise_jerk_raw_and_none_smoothed(capsys):
    """examples/recorded_loop.csv (2 mm of noise) raw and through recorded_loop.toml: the jerk
    and noise estimate its comments state; the TOML printed from it reads back to it."""
    examples = Path(__file__).parents[1] / "examples"
    raw = describe_path(load_path(examples / "recorded_loop.csv"), X450, 52.0)
    smooth = load_path(examples / "recorded_loop.toml")
    assert isinstance(smooth, CsvPath) and smooth.noise_m == 0.002
    assert _fields(raw, "jerk")[0] > 100.0  # 161 m/s^3
    assert "suggest about 2.27 mm of noise" in raw[-1]
    assert _fields(describe_path(smooth, X450, 52.0), "jerk")[0] < 0.06  # the climb's 0.0525
    out = _lines(capsys, str(examples / "recorded_loop.toml"), "--vehicle", "x450")
    assert parse_path_toml(out, base=examples) == smooth


def test_a_path_file_naming_samples_in_a_subfolder_prints_that_name(tmp_path):
    (tmp_path / "data").mkdir()
    rows = "\n".join(f"{i},{0.1 * i:.3f},0,1" for i in range(6))
    (tmp_path / "data" / "r.csv").write_text("t,x,y,z\n" + rows)
    (tmp_path / "a.toml").write_text('type = "csv"\nfile = "data/r.csv"\nnoise_m = 0.001\n')
    path = load_path(tmp_path / "a.toml")
    assert path.name == "data/r.csv" and path.label == "csv data/r.csv, smoothed for 0.001 m"
    (tmp_path / "b.toml").write_text(path_toml(path))
    assert load_path(tmp_path / "b.toml") == path


def test_a_csv_path_built_without_a_file_name_is_refused_by_name():
    path = CsvPath(name="csv", samples=((0.0, 0, 0, 1), (1.0, 1, 0, 1), (2.0, 2, 0, 1),
                                        (3.0, 2, 0, 1)))
    with pytest.raises(ValueError, match="CSV path 'csv' names no .csv file"):
        path_toml(path)
