"""Recorded CSV paths: the noise estimate, the smoothing spline (noise_m, yaw_noise_rad), the
'csv' path file, and flights through a noisy file with and without smoothing.

The clean path: a loop of 1.5 m in 40 s, sampled at 10 Hz, at rest at both ends (quintic
smoothstep). Tolerances come from seeds 0-9 at 0.5, 1 and 2 mm (docs/paths.md): the smoothed
path's RMS distance from the clean one was 0.25-0.67 sigma, the raw spline's 1.15-1.51 sigma;
the smoothed path's largest jerk 0.05 m/s^3 (the clean one's), the raw one's 21-266 m/s^3."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadftc import InputError, load_path
from quadftc._schema import PhysicsWarning, replace
from quadftc.cli import main
from quadftc.paths import CsvPath, parse_path_csv, parse_path_toml, sample_path
from quadftc.paths.evaluate import REF_JERK, REF_POS, REF_VEL, REF_YAW

T = np.arange(0.0, 40.0 + 1e-9, 0.1)
_PHI = 2.0 * np.pi * (10 * (T / 40) ** 3 - 15 * (T / 40) ** 4 + 6 * (T / 40) ** 5)
CLEAN_X, CLEAN_Y = 0.75 * np.sin(_PHI), 0.75 * (1.0 - np.cos(_PHI))
TS = np.linspace(0.0, 52.0, 26001)  # 10 s climb, 40 s of file, 2 s held


def _text(x, y, yaw=None) -> str:
    if yaw is None:
        return "t,x,y,z\n" + "\n".join(f"{a:.6f},{b:.9f},{c:.9f},1" for a, b, c in
                                       zip(T, x, y, strict=True))
    return "t,x,y,z,yaw\n" + "\n".join(f"{a:.6f},{b:.9f},{c:.9f},1,{d:.9f}" for a, b, c, d in
                                       zip(T, x, y, yaw, strict=True))


def _noisy(sigma: float, seed: int) -> CsvPath:
    rng = np.random.default_rng(seed)
    return parse_path_csv(_text(CLEAN_X + rng.normal(0, sigma, len(T)),
                                CLEAN_Y + rng.normal(0, sigma, len(T))), f"noisy{seed}.csv")


def _ref(path):
    return sample_path(path, 52.0, TS)


CLEAN = _ref(parse_path_csv(_text(CLEAN_X, CLEAN_Y)))


def _pos_rms(r) -> float:
    e = np.linalg.norm(r[:, REF_POS:REF_POS + 3] - CLEAN[:, REF_POS:REF_POS + 3], axis=1)
    return float(np.sqrt(np.mean(e ** 2)))


def _max_jerk(r) -> float:
    return float(np.linalg.norm(r[:, REF_JERK:REF_JERK + 3], axis=1).max())


@pytest.mark.parametrize("sigma", [5e-4, 2e-3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_smoothing_takes_the_noise_out_of_the_jerk_and_stays_on_the_clean_path(sigma, seed):
    raw = _noisy(sigma, seed)
    smooth = replace(raw, noise_m=sigma)
    r_raw, r_smooth = _ref(raw), _ref(smooth)
    assert _max_jerk(r_raw) > 20.0  # what the noise asks for through every sample
    assert _max_jerk(r_smooth) < 0.1  # the clean loop asks 0.0525 m/s^3
    assert _pos_rms(r_raw) > 1.1 * sigma
    assert _pos_rms(r_smooth) < 0.8 * sigma


def test_smoothed_path_is_at_rest_at_both_ends_of_the_file():
    """The fit itself is at rest at the ends, so the spline through its values has nothing
    to stop there. At 100 Hz with 1 mm of noise, FITPACK's own fit (free ends, on the
    samples mirrored about the ends) left 34 m/s^3 in the first 10 ms interval (measured)."""
    t = np.arange(0.0, 40.0 + 1e-9, 0.01)
    phi = 2.0 * np.pi * (10 * (t / 40) ** 3 - 15 * (t / 40) ** 4 + 6 * (t / 40) ** 5)
    rng = np.random.default_rng(0)
    x = 0.75 * np.sin(phi) + rng.normal(0, 1e-3, len(t))
    y = 0.75 * (1.0 - np.cos(phi)) + rng.normal(0, 1e-3, len(t))
    text = "t,x,y,z\n" + "\n".join(f"{a:.6f},{b:.9f},{c:.9f},1" for a, b, c in
                                    zip(t, x, y, strict=True))
    path = replace(parse_path_csv(text), noise_m=1e-3)
    r = sample_path(path, 52.0, np.array([10.0, 50.0]))
    np.testing.assert_allclose(r[:, REF_VEL:REF_VEL + 3], 0.0, atol=1e-12)
    ends = (TS >= 9.99) & (TS <= 10.3) | (TS >= 49.7) & (TS <= 50.01)
    assert _max_jerk(_ref(path)[ends]) < 0.1


def test_zero_noise_leaves_the_spline_through_every_sample():
    raw = _noisy(1e-3, 0)
    np.testing.assert_array_equal(raw.smoothed_samples()[:, :4], np.array(raw.samples))
    assert replace(raw, noise_m=0.0) == raw and raw.label == "csv noisy0.csv"
    assert replace(raw, noise_m=1e-3).label == "csv noisy0.csv, smoothed for 0.001 m"


def test_smoothing_takes_z_with_x_and_y_and_keeps_it_above_the_ground():
    """A file recorded from the ground: z climbs 0 -> 1 m by a quintic smoothstep in 10 s, with
    1 mm of noise where it is above 1 cm. Smoothed z is nearer the clean climb than the
    samples are (seeds 0-4: 0.21-0.41 mm against 0.98-1.03 mm), and the fit, which dips
    0.24 mm below the ground near the start for this seed, is clipped there."""
    from quadftc.paths.specs import smooth_at_rest

    rng = np.random.default_rng(0)
    u = np.clip(T / 10.0, 0.0, 1.0)
    clean = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
    z = clean + np.where(clean > 0.01, rng.normal(0, 1e-3, len(T)), 0.0)
    text = "t,x,y,z\n" + "\n".join(f"{a:.6f},0,0,{c:.9f}" for a, c in zip(T, z, strict=True))
    path = replace(parse_path_csv(text), noise_m=1e-3)
    assert path.on_ground
    assert smooth_at_rest(T, np.array(path.samples)[:, 3], 1e-3).min() < -1e-4
    smooth = path.smoothed_samples()[:, 3]
    assert smooth.min() == 0.0
    assert np.sqrt(np.mean((smooth - clean) ** 2)) < 0.6 * np.sqrt(np.mean((z - clean) ** 2))


def test_yaw_noise_is_smoothed_on_its_own_and_only_with_yaw_noise_rad():
    rng = np.random.default_rng(4)
    clean_yaw = 0.5 * _PHI
    noisy = parse_path_csv(_text(CLEAN_X, CLEAN_Y, clean_yaw + rng.normal(0, 0.01, len(T))))
    pos_only = replace(noisy, noise_m=1e-3)
    both = replace(noisy, noise_m=1e-3, yaw_noise_rad=0.01)
    ts = T[5:-5] + 10.0
    truth = clean_yaw[5:-5]
    raw_err = np.abs(sample_path(pos_only, 52.0, ts)[:, REF_YAW] - truth)
    err = np.abs(sample_path(both, 52.0, ts)[:, REF_YAW] - truth)
    assert raw_err.max() == pytest.approx(np.abs(noisy.smoothed_samples()[5:-5, 4]
                                                 - truth).max(), rel=1e-6)
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * np.sqrt(np.mean(raw_err ** 2))


@pytest.mark.parametrize("sigma", [1e-4, 1e-3, 5e-3])
def test_noise_estimate_reads_the_samples_noise(sigma):
    """Seeds 0-9 gave 0.95-1.13 sigma for the largest of x and y (z is constant)."""
    for seed in range(3):
        assert 0.85 * sigma < _noisy(sigma, seed).noise_estimate_m < 1.25 * sigma
    # The clean loop's own third differences (jerk up to 0.05 m/s^3, times 0.1^3 s^3) read
    # 1.6e-6 m: the estimate's floor for this file.
    assert parse_path_csv(_text(CLEAN_X, CLEAN_Y)).noise_estimate_m < 2e-6


def test_csv_path_file_reads_its_samples_relative_to_itself(tmp_path):
    raw = _noisy(1e-3, 0)
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "loop.csv").write_text(_text(*np.array(raw.samples)[:, 1:3].T))
    f = tmp_path / "rec" / "smooth.toml"
    f.write_text('type = "csv"\nfile = "loop.csv"\nnoise_m = 0.001\nclimb_s = 12\n')
    got = load_path(str(f))
    assert isinstance(got, CsvPath) and got.noise_m == 1e-3 and got.climb_s == 12.0
    assert got.name == "loop.csv"
    np.testing.assert_allclose(np.array(got.samples), np.array(raw.samples), atol=1e-9)


@pytest.mark.parametrize("text,needle", [
    ('type = "csv"\n', "key 'file' must name a .csv file, got None"),
    ('type = "csv"\nfile = "a.toml"\n', "key 'file' must name a .csv file, got 'a.toml'"),
    ('type = "csv"\nfile = "missing.csv"\n', "cannot read path file 'missing.csv'"),
    ('type = "csv"\nfile = "ok.csv"\nnoise_m = -0.001\n', "key 'noise_m'.*-0.001"),
    ('type = "csv"\nfile = "ok.csv"\nnoise_m = 2\n', "key 'noise_m'.*2"),
    ('type = "csv"\nfile = "ok.csv"\nyaw_noise_rad = 4\n', "key 'yaw_noise_rad'.*4"),
    ('type = "csv"\nfile = "ok.csv"\nsamples = []\n', "unknown key 'samples'"),
    ('type = "csv"\nfile = "ok.csv"\nsmoothing = 1\n', "unknown key 'smoothing'"),
])
def test_csv_path_file_errors_name_the_key_and_value(tmp_path, text, needle):
    (tmp_path / "ok.csv").write_text(_text(CLEAN_X, CLEAN_Y))
    with pytest.raises(InputError, match=needle):
        parse_path_toml(text, base=tmp_path)


def _fly(tmp_path, path_file, name, capsys):
    out = tmp_path / name
    rc = main(["run", "--vehicle", "x450", "--controller", "aftc", "--fault-motor", "none",
               "--duration", "52", "--path", str(path_file), "--no-figures", "--out", str(out)])
    assert rc == 0
    return json.loads((out / "metrics.json").read_text()), capsys.readouterr().out


def test_a_noisy_recorded_path_flips_the_mssc_and_flies_once_smoothed(tmp_path, capsys):
    """2 mm of noise at 10 Hz asks 86-266 m/s^3 of jerk, which the MSSC's tracking form
    follows (docs/paths.md): the x450 flips within 2 s of the file's start. Smoothed for
    2 mm it flies the loop; the crash's hint gives the noise estimate and the key."""
    raw = _noisy(2e-3, 0)
    (tmp_path / "loop.csv").write_text(_text(*np.array(raw.samples)[:, 1:3].T))
    (tmp_path / "loop.toml").write_text('type = "csv"\nfile = "loop.csv"\nnoise_m = 0.002\n')
    m_raw, said = _fly(tmp_path, tmp_path / "loop.csv", "raw", capsys)
    assert m_raw["crashed"] and 10.0 < m_raw["flip_time_s"] < 12.0
    assert "2.27 mm of noise" in said and "noise_m" in said
    m, said = _fly(tmp_path, tmp_path / "loop.toml", "smooth", capsys)
    assert not m["crashed"] and m["flip_time_s"] is None and "hint" not in said
    assert m["rmse_pre_fault_m"] < 0.05


def test_the_check_refuses_a_noisy_file_with_the_noise_estimate_and_passes_it_smoothed():
    from quadftc import preset
    from quadftc.paths import check_feasible

    raw = _noisy(5e-3, 0)  # 40 deg of tilt asked inside the file
    with pytest.raises(InputError, match=r"deg of tilt at t = .*suggest about 5\.[0-9]+ mm "
                                         r"of noise: if the file is recorded.*noise_m"):
        check_feasible(raw, preset("x450"), 52.0)
    with pytest.raises(InputError, match=r"smoothed for 1e-05 m .*5\.[0-9]+ mm of noise: a "
                                         r"larger noise_m"):
        check_feasible(replace(raw, noise_m=1e-5), preset("x450"), 52.0)
    check_feasible(replace(raw, noise_m=5e-3), preset("x450"), 52.0)


def test_a_run_lost_on_a_barely_smoothed_file_says_to_smooth_more(tmp_path, capsys):
    raw = _noisy(2e-3, 0)
    (tmp_path / "loop.csv").write_text(_text(*np.array(raw.samples)[:, 1:3].T))
    (tmp_path / "loop.toml").write_text('type = "csv"\nfile = "loop.csv"\nnoise_m = 1e-5\n')
    m, said = _fly(tmp_path, tmp_path / "loop.toml", "tiny", capsys)
    assert m["crashed"]
    assert "smoothed for 1e-05 m" in said and "a larger noise_m smooths more" in said


def test_a_run_lost_after_a_fault_gets_no_noise_hint(tmp_path, capsys):
    (tmp_path / "loop.csv").write_text(_text(CLEAN_X, CLEAN_Y))
    out = tmp_path / "f"
    rc = main(["run", "--vehicle", "x450", "--controller", "aftc", "--fault-motor", "1",
               "--fault-time", "20", "--duration", "30", "--path", str(tmp_path / "loop.csv"),
               "--no-figures", "--out", str(out)])
    said = capsys.readouterr().out
    assert rc == 0 and json.loads((out / "metrics.json").read_text())["crashed"]
    assert "noise" not in said and "--controller spin" in said


@pytest.mark.parametrize("rows", [4, 5, 6])
def test_a_short_file_smooths_to_a_path_at_rest(rows):
    """Four or five samples are too few for FITPACK's quintic: one quintic from rest to rest
    is fitted to them; six get FITPACK's knots."""
    t = np.arange(rows, dtype=float)
    text = "t,x,y,z\n" + "\n".join(f"{a},{0.1 * a + 0.01 * (-1) ** a},0,1" for a in t)
    path = replace(parse_path_csv(text), noise_m=0.01)
    smooth = path.smoothed_samples()
    assert np.all(np.isfinite(smooth))
    assert np.sqrt(np.mean((smooth[:, 1] - np.array(path.samples)[:, 1]) ** 2)) < 0.05
    r = sample_path(path, 30.0, np.array([10.0, 10.0 + t[-1]]))
    np.testing.assert_allclose(r[:, REF_VEL:REF_VEL + 3], 0.0, atol=1e-12)


def _fitpack_warns(monkeypatch, text):
    """scipy's UnivariateSpline, warning `text` as FITPACK does when its knot search stops."""
    import warnings

    import scipy.interpolate

    real = scipy.interpolate.UnivariateSpline

    def spline(*args, **kwargs):
        warnings.warn(text, UserWarning, stacklevel=2)
        return real(*args, **kwargs)

    monkeypatch.setattr(scipy.interpolate, "UnivariateSpline", spline)


def test_fitpack_falling_short_of_the_noise_is_one_warning_per_channel(monkeypatch):
    """FITPACK's "s too small" (its knot search ended above n sigma^2) becomes a warning that
    names the channel and its key, with the noise estimate for x, y, z; the fit is the same."""
    rng = np.random.default_rng(0)
    yaw = 0.3 * np.sin(_PHI) + rng.normal(0, 0.01, len(T))
    raw = parse_path_csv(_text(CLEAN_X + rng.normal(0, 1e-3, len(T)), CLEAN_Y, yaw), "w.csv")
    path = replace(raw, noise_m=1e-3, yaw_noise_rad=0.01)
    quiet = path.smoothed_samples()
    _fitpack_warns(monkeypatch, "\nThe maximal number of iterations maxit (set to 20 by the "
                                "program)\nallowed for finding a smoothing spline with fp=s has "
                                "been reached: s too small.\nThere is an approximation returned")
    with pytest.warns(PhysicsWarning) as rec:
        loud = path.smoothed_samples()
    np.testing.assert_array_equal(loud, quiet)
    texts = [str(w.message) for w in rec]
    assert len(texts) == 4
    est = f"suggest about {1e3 * path.noise_estimate_m:.3g} mm of noise"
    for name, text in zip(("x", "y", "z"), texts[:3], strict=True):
        assert text.startswith(f"path 'csv w.csv, smoothed for 0.001 m': its {name} samples vary "
                               f"more than noise_m = 0.001 allows") and est in text
    assert "its yaw samples vary more than yaw_noise_rad = 0.01 allows" in texts[3]
    assert "mm of noise" not in texts[3]


def test_other_warnings_of_the_fit_pass_through_as_they_are(monkeypatch):
    _fitpack_warns(monkeypatch, "something else")
    with pytest.warns(UserWarning) as rec:
        replace(_noisy(1e-3, 0), noise_m=1e-3).smoothed_samples()
    assert [str(w.message) for w in rec] == ["something else"] * 3
    assert not any(isinstance(w.message, PhysicsWarning) for w in rec)


def test_every_path_falling_short_is_warned_whatever_hides_fitpacks_own(tmp_path):
    """Outside pytest (which records every warning): under Python's own filters, with one that
    hides FITPACK's message, each channel of each path is still told."""
    import subprocess
    import sys

    script = tmp_path / "two.py"
    script.write_text(
        "import warnings, numpy as np, scipy.interpolate\n"
        "from quadftc._schema import replace\n"
        "from quadftc.paths import parse_path_csv\n"
        "real = scipy.interpolate.UnivariateSpline\n"
        "def spline(*a, **k):\n"
        "    warnings.warn('fp > s: s too small', UserWarning)\n"
        "    return real(*a, **k)\n"
        "scipy.interpolate.UnivariateSpline = spline\n"
        "told = []\n"
        "warnings.showwarning = lambda m, *a, **k: told.append(str(m))\n"
        "for name in ('a.csv', 'b.csv'):\n"
        "    rows = 't,x,y,z\\n' + '\\n'.join(f'{i},{0.01 * i * i},0,1' for i in range(12))\n"
        "    replace(parse_path_csv(rows, name), noise_m=1e-3).smoothed_samples()\n"
        "print(len([t for t in told if 'vary more than noise_m' in t]))\n")
    out = subprocess.run([sys.executable, "-W", "default", "-W", "ignore:fp > s", str(script)],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "6"  # x, y, z of each path


@settings(max_examples=60, deadline=None)
@given(n=st.integers(4, 300), seed=st.integers(0, 2 ** 32 - 1), even=st.booleans(),
       log_step=st.floats(-4.0, 1.0), log_noise=st.floats(-4.0, 1.0),
       log_sigma=st.floats(-5.0, 0.0))
def test_smoothing_any_file_gives_finite_values_as_many_as_the_samples(n, seed, even, log_step,
                                                                       log_noise, log_sigma):
    """FITPACK's knots meet the Schoenberg-Whitney conditions for the same samples, so the
    fit at rest is defined; checked on even and uneven spacing, and noise far from sigma."""
    import warnings

    from quadftc.paths.specs import smooth_at_rest

    rng = np.random.default_rng(seed)
    gaps = np.full(n - 1, 10 ** log_step) if even else 10 ** rng.uniform(-4.0, 1.0, n - 1)
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    y = np.sin(t) + rng.normal(0.0, 10 ** log_noise, n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # FITPACK's "s too small": tested above
        out = smooth_at_rest(t, y, 10 ** log_sigma)
    assert out.shape == (n,) and np.all(np.isfinite(out))
