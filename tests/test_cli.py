"""Command line: every flag reaches the scenario and moves the outcome; every error path is one
line, exit status 2, nothing written."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadftc.cli import main
from quadftc.plant.vehicle import parse_vehicle, preset
from quadftc.simulation import LOG_COLUMNS

ROOT = Path(__file__).parents[1]


def run(tmp_path, *args, name="r"):
    """`quadftc run ... --no-figures` into tmp_path/name; returns (metrics, scenario, series)."""
    out = tmp_path / name
    rc = main(["run", *args, "--no-figures", "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    scn = json.loads((out / "scenario.json").read_text())
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    return m, scn, data


def test_run_writes_metrics_series_and_figures(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "--fault-motor", "2", "--fault-time", "12", "--duration", "14",
               "--observer", "luenberger", "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["fault_motor"] == 2 and m["isolated_motor"] == 2 and m["detected"]
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == list(LOG_COLUMNS)
    for f in ("tracking.png", "residuals.png", "motors.png", "path3d.png", "scenario.json"):
        assert (out / f).stat().st_size > 0
    assert "quadftc run:" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_no_figures_writes_no_figures(tmp_path):
    run(tmp_path, "--duration", "2", "--fault-motor", "none")
    assert not list((tmp_path / "r").glob("*.png"))


def test_healthy_run_has_nulls_where_nothing_applies(tmp_path):
    m, _, _ = run(tmp_path, "--fault-motor", "none", "--duration", "3")
    assert m["fault_motor"] is None and m["detection_delay_s"] is None and m["faults"] == []
    assert m["rmse_post_fault_m"] is None and m["crash_reason"] is None
    assert m["crashed"] is False


def test_scenario_json_holds_the_spinning_loops_integral_gain_as_flown(tmp_path):
    """SpinConfig.ki None means the rule (default_ki of kp and kd); scenario.json writes the
    number flown (2.5 for the defaults), and SpinConfig(ki=that) flies the same gains."""
    from quadftc import SpinConfig

    _, scn, _ = run(tmp_path, "--duration", "1", "--fault-motor", "none",
                    "--controller", "spin", "--vehicle", "physical")
    assert scn["spin"]["ki"] == SpinConfig().integral_gain == 2.5
    assert SpinConfig(**scn["spin"]) == SpinConfig(ki=2.5)


def test_vehicle_and_path_reach_the_scenario(tmp_path):
    m, scn, data = run(tmp_path, "--vehicle", "x500", "--path", "line", "--duration", "12",
                       "--fault-motor", "none")
    assert scn["plant"]["name"] == "x500" and scn["path"]["type"] == "line"
    assert data["z_ref_m"][-1] == pytest.approx(1.0, abs=1e-6)
    _, scn, _ = run(tmp_path, "--preset", "physical", "--duration", "1", "--fault-motor", "none",
                    name="p")
    assert scn["plant"]["name"] == "physical"  # the old option name still works


def test_vehicle_and_path_files(tmp_path):
    vf = tmp_path / "v.toml"
    vf.write_text(preset("crazyflie").with_(name="my-cf", mass_kg=0.03).to_toml())
    pf = tmp_path / "p.toml"
    pf.write_text('type = "hover"\nheight_m = 1.5\n')
    _, scn, data = run(tmp_path, "--vehicle", str(vf), "--path", str(pf), "--duration", "12",
                       "--fault-motor", "none")
    assert scn["plant"]["name"] == "my-cf" and scn["plant"]["mass_kg"] == 0.03
    assert data["z_m"][-1] == pytest.approx(1.5, abs=0.01)


def test_fault_flags(tmp_path):
    m, _, _ = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--fault-motor", "3",
                  "--fault-time", "15", "--fault-severity", "0.5", "--duration", "17")
    assert m["faults"] == [{"motor": 3, "type": "loss", "at_s": 15.0, "severity": 0.5}]
    assert m["estimated_loss"] == pytest.approx(0.48, abs=0.05)  # the loss was flown
    m, _, _ = run(tmp_path, "--fault", "motor=2,type=stuck,speed=0,at=10",
                  "--fault", "motor=4,type=off,at=12", "--duration", "12.1", name="f")
    assert [f["type"] for f in m["faults"]] == ["stuck", "off"]
    assert m["fault_motor"] == 2 and m["fault_time_s"] == 10.0


def test_duration_flag(tmp_path):
    m, _, data = run(tmp_path, "--duration", "4.5", "--fault-motor", "none")
    assert m["sim_time_s"] == pytest.approx(4.5)
    assert data["t_s"][-1] == pytest.approx(4.5)


def test_noise_flag_widens_the_residuals(tmp_path):
    spreads = []
    for i, noise in enumerate(("0.0005", "0.004")):
        _, scn, data = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--noise",
                           noise, "--fault-motor", "none", "--duration", "15", "--detector",
                           "paper", "--threshold", "1", name=f"n{i}")
        assert scn["sensors"]["angle_noise_rad"] == float(noise)
        spreads.append(np.std(data["r1_rad"][data["t_s"] > 11]))
    assert spreads[1] / spreads[0] == pytest.approx(8.0, rel=0.25)  # linear in the noise


def test_rate_noise_flag_reaches_the_control_effort(tmp_path):
    """Rate noise passes through the MSSC's rate surface into the roll torque (measured std
    0.0016 / 0.0029 / 0.0097 N m at 0 / 0.05 / 0.2 rad/s)."""
    spreads = []
    for i, noise in enumerate(("0", "0.05", "0.2")):
        _, scn, data = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--noise",
                           "0.0005", "--rate-noise", noise, "--fault-motor", "none", "--duration",
                           "15", "--detector", "paper", "--threshold", "1", name=f"n{i}")
        assert scn["sensors"]["rate_noise_rad_s"] == float(noise)
        spreads.append(np.std(data["u2_Nm"][data["t_s"] > 11]))
    assert spreads[0] < spreads[1] < spreads[2]
    assert spreads[2] > 4 * spreads[0]


def test_gyro_range_flag_clips_what_the_controller_sees(tmp_path):
    m_ok, scn, _ = run(tmp_path, "--fault-motor", "none", "--duration", "15", "--gyro-range",
                       "2000")
    m_clip, scn2, _ = run(tmp_path, "--fault-motor", "none", "--duration", "15", "--gyro-range",
                          "1", name="c")
    assert scn2["sensors"]["gyro_range_deg_s"] == 1.0
    assert not m_ok["crashed"]
    assert m_clip["crashed"] or m_clip["rmse_pre_fault_m"] > 10 * m_ok["rmse_pre_fault_m"]


def test_threshold_flag_delays_detection(tmp_path):
    delays = []
    for i, th in enumerate(("0.015", "0.02", "0.03")):
        m, scn, _ = run(tmp_path, "--observer", "luenberger", "--observer-limits", "none",
                        "--threshold", th, "--duration", "23", name=f"t{i}")
        assert scn["detector"]["sigma_phi"] == float(th) == scn["detector"]["sigma_theta"]
        delays.append(m["detection_delay_s"])
    assert delays[0] < delays[1] < delays[2]


def test_persistence_flag_delays_detection_by_its_samples(tmp_path):
    m1, _, _ = run(tmp_path, "--observer", "luenberger", "--duration", "22.5")
    m5, scn, _ = run(tmp_path, "--observer", "luenberger", "--persistence", "5", "--duration",
                     "22.5", name="p")
    assert scn["detector"]["persistence"] == 5
    assert m5["detection_delay_s"] - m1["detection_delay_s"] == pytest.approx(0.004, abs=1e-9)


def test_incremental_tau_flag_reaches_the_mssc(tmp_path):
    """With --controller spin the nominal MSSC is incremental by the rule (1 / (5 K_m): 0.01 s
    on `physical`); --incremental-tau 0 turns it off, and a late switch then finds the
    vehicle tipped further (docs/spinning-flight.md, section 3)."""
    args = ("--vehicle", "physical", "--controller", "spin", "--fault-motor", "1",
            "--fault-time", "10", "--switch-delay", "0.1", "--duration", "11")
    m_on, scn_on, _ = run(tmp_path, *args, name="on")
    m_off, scn_off, _ = run(tmp_path, *args, "--incremental-tau", "0", name="off")
    assert scn_on["mssc"]["incremental_tau"] == pytest.approx(0.01)
    assert scn_off["mssc"]["incremental_tau"] == 0.0
    assert m_off["max_tilt_deg"] > m_on["max_tilt_deg"] + 10.0
    _, scn_aftc, _ = run(tmp_path, "--fault-motor", "none", "--duration", "2", name="a")
    assert scn_aftc["mssc"]["incremental_tau"] == 0.0


def test_switch_delay_flag_delays_the_switch(tmp_path):
    m0, _, _ = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--duration", "25")
    m, scn, _ = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--switch-delay",
                    "0.02", "--duration", "25", name="d")
    assert scn["switch_delay"] == 0.02
    assert m0["switch_time_s"] == pytest.approx(m0["detection_time_s"], abs=1e-9)
    assert m["switch_time_s"] - m["detection_time_s"] == pytest.approx(0.02, abs=1e-9)
    # A larger transient: the vehicle tilts further and leaves the path by more (measured, 0 /
    # 20 / 30 / 50 ms: tilt 33 / 50 / 56 / 66 deg, RMSE after 0.085 / 0.19 / 0.17 / 0.22 m,
    # peak error 0.23 / 0.35 / 0.28 / 0.50 m; height 0.055 / 0.048 / 0.053 / 0.27 m, not
    # monotone: at 0 ms the uncapped LQR flies, docs/spinning-flight.md section 2).
    assert m["max_tilt_deg"] > m0["max_tilt_deg"] + 10.0
    assert m["rmse_post_fault_m"] > 1.5 * m0["rmse_post_fault_m"]


def test_deriv_tau_and_boundary_flags_hold_the_mssc_in_noise(tmp_path):
    """The paper's literal MSSC is lost to 1e-4 rad of noise; the filtered one is not."""
    m_lit, scn, _ = run(tmp_path, "--noise", "0.0001", "--fault-motor", "none", "--duration", "5",
                        "--seed", "1")
    assert scn["mssc"]["deriv_tau"] == 0.0 and scn["mssc"]["boundary"] == 0.0
    m_f, scn, _ = run(tmp_path, "--noise", "0.0001", "--fault-motor", "none", "--duration", "5",
                      "--seed", "1", "--deriv-tau", "0.05", "--boundary", "0.05", name="f")
    assert scn["mssc"]["deriv_tau"] == 0.05 and scn["mssc"]["boundary"] == 0.05
    assert m_lit["crashed"] and not m_f["crashed"]


def test_spin_controller_flies_the_reports_mssc(tmp_path):
    from quadftc.studies.scenarios import ROBUST_MSSC

    _, scn, _ = run(tmp_path, "--controller", "spin", "--duration", "1", "--fault-motor", "none")
    for key in ("k1", "k2", "k3", "k4", "deriv_tau", "boundary"):
        assert scn["mssc"][key] == getattr(ROBUST_MSSC, key)


@pytest.mark.parametrize("controller", ["mssc", "aftc"])
def test_physical_flies_its_healthy_path_with_the_default_settings(tmp_path, controller,
                                                                    capsys):
    # Table 2's gains, once physical's default, flipped it at the corner (10.8 s).
    m, scn, _ = run(tmp_path, "--vehicle", "physical", "--controller", controller,
                    "--fault-motor", "none", "--duration", "15")
    assert not m["crashed"] and m["flip_time_s"] is None and not m["false_alarm"]
    assert m["max_tilt_deg"] < 30.0 and m["rmse_pre_fault_m"] < 0.05
    assert scn["mssc"]["deriv_tau"] > 0.0
    assert "hint" not in capsys.readouterr().out


def test_a_paper_controller_lost_after_the_fault_points_to_the_spinning_one(tmp_path, capsys):
    m, _, _ = run(tmp_path, "--vehicle", "physical", "--duration", "23")
    assert m["crashed"] and m["crash_time_s"] > m["fault_time_s"] == 22.0
    hint = [line for line in capsys.readouterr().out.splitlines() if "hint" in line]
    assert len(hint) == 1 and "the paper's AFTC" in hint[0] and "--controller spin" in hint[0]
    m, _, _ = run(tmp_path, "--vehicle", "physical", "--controller", "spin", "--duration", "23",
                  name="s")
    assert not m["crashed"] and "hint" not in capsys.readouterr().out
    # The spinning controller lost after the fault (the x500, beyond its limits): no hint.
    m, _, _ = run(tmp_path, "--vehicle", "x500", "--controller", "spin", "--path", "hover",
                  "--fault", "motor=1,at=5", "--duration", "7", name="x")
    assert m["crashed"] and m["crash_time_s"] > m["fault_time_s"]
    assert "hint" not in capsys.readouterr().out
    # Lost before its fault (the literal MSSC in 1e-3 rad of noise): not the fault's doing.
    m, _, _ = run(tmp_path, "--noise", "0.001", "--duration", "23", name="n")
    assert m["crashed"] and m["crash_time_s"] < m["fault_time_s"]
    assert "hint" not in capsys.readouterr().out


def test_controller_flag_changes_the_outcome(tmp_path):
    args = ("--vehicle", "physical", "--observer", "luenberger", "--observer-limits", "none",
            "--persistence", "2", "--deriv-tau", "0.05", "--boundary", "0.05", "--duration", "30")
    m_aftc, scn, _ = run(tmp_path, "--controller", "aftc", *args)
    m_spin, scn2, _ = run(tmp_path, "--controller", "spin", *args, name="s")
    assert scn["scheme"] == "aftc" and scn2["scheme"] == "spin"
    assert m_aftc["crash_reason"] == "ground" and m_aftc["flip_time_s"] is not None
    assert not m_spin["crashed"] and m_spin["flip_time_s"] is None


def test_spin_flag_sets_the_spinning_controller_it_flies(tmp_path):
    """--spin's fields reach scenario.json and the flight: on `physical` with motor 1 lost
    at 22 s, a softer position loop (kp=3, from 6) flies differently after the switch, the
    same before it."""
    args = ("--controller", "spin", "--vehicle", "physical", "--fault-motor", "1",
            "--duration", "23.5")
    m0, scn0, a = run(tmp_path, *args)
    m1, scn1, b = run(tmp_path, *args, "--spin", "kp=3,pair_only=true", "--spin", "ki=none",
                      name="b")
    assert scn0["spin"]["kp"] == 6.0 and not scn0["spin"]["pair_only"]
    assert scn1["spin"]["kp"] == 3.0 and scn1["spin"]["pair_only"]
    assert scn1["spin"]["ki"] < scn0["spin"]["ki"]  # none: the rule's, which follows kp
    from quadftc.control.spinning import default_ki
    assert scn1["spin"]["ki"] == pytest.approx(default_ki(3.0, scn1["spin"]["kd"]))  # not 0
    after = a["t_s"] > 22.0
    assert np.array_equal(a["z_m"][~after], b["z_m"][~after])
    gap = np.hypot(a["x_m"][after] - b["x_m"][after], a["y_m"][after] - b["y_m"][after])
    assert gap.max() > 0.01


def test_stretched_example_is_the_tests_vehicle_and_its_rear_losses_are_reported(capsys):
    """examples/stretched_x.toml is the tests' STRETCHED (but for name and description), and
    `quadftc vehicle` on it gives the centre-of-mass clause on motors 2 and 4 only."""
    import dataclasses

    from vehicles import STRETCHED

    from quadftc import load_vehicle

    path = Path(__file__).parents[1] / "examples" / "stretched_x.toml"
    v = load_vehicle(str(path))
    assert dataclasses.replace(v, name=STRETCHED.name, description="") == STRETCHED
    assert main(["vehicle", str(path)]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("#   motor")]
    assert [("2.9 mm outside the rotors left" in ln) for ln in lines] == [False, True, False,
                                                                          True]


def test_observer_flags(tmp_path):
    m_t1, scn, _ = run(tmp_path, "--duration", "22.5")
    m_lu, scn2, _ = run(tmp_path, "--observer", "luenberger", "--duration", "22.5", name="l")
    assert scn["observer"]["kind"] == "theorem1" and scn2["observer"]["kind"] == "luenberger"
    assert m_lu["detection_delay_s"] < 0.05 < m_t1["detection_delay_s"]
    m_nl, scn3, _ = run(tmp_path, "--observer-limits", "none", "--duration", "22.2", "--controller",
                        "mssc", name="n")
    assert scn3["observer"]["limits"] is False
    assert not m_nl["detected"]  # Theorem 1 without Table 2's clip is blind this long


def test_seed_flag(tmp_path):
    args = ("--noise", "0.002", "--fault-motor", "none", "--duration", "3", "--deriv-tau", "0.05",
            "--boundary", "0.05")
    _, scn, a = run(tmp_path, *args, "--seed", "5")
    _, _, b = run(tmp_path, *args, "--seed", "5", name="b")
    _, _, c = run(tmp_path, *args, "--seed", "6", name="c")
    assert scn["seed"] == 5
    assert np.array_equal(a["r1_rad"], b["r1_rad"]) and not np.array_equal(a["r1_rad"], c["r1_rad"])


BAD = [
    (["run", "--bogus"], "--bogus"),
    (["run", "--fault-motor", "5"], "'5'"),
    (["run", "--duration", "0"], "'0'"),
    (["run", "--duration", "-3"], "'-3'"),
    (["run", "--duration", "abc"], "'abc'"),
    (["run", "--duration", "1e9"], "'1e9'"),
    (["run", "--duration", "0.0001", "--fault-motor", "none"], "shorter than one step"),
    (["run", "--fault-time", "60"], "fault time 60 s is outside the run (0 to 50 s)"),
    (["run", "--duration", "5"], "fault time 22 s (the default: --fault-time sets it, "
     "--fault-motor none flies without a fault) is outside the run (0 to 5 s)"),
    (["run", "--fault-time", "-1"], "'-1'"),
    (["run", "--fault-severity", "1.5"], "'1.5'"),
    (["run", "--fault-severity", "-0.1"], "'-0.1'"),
    (["run", "--noise", "-1"], "'-1'"),
    (["run", "--noise", "nan"], "'nan'"),
    (["run", "--incremental-tau", "2"], "'2'"),
    (["run", "--incremental-tau", "-0.01"], "'-0.01'"),
    (["run", "--vehicle", "heavy"], "'heavy'"),
    (["run", "--controller", "lqr"], "'lqr'"),
    (["run", "--seed", "-4"], "'-4'"),
    (["run", "--seed", "4294967296"], "'4294967296'"),
    (["run", "--persistence", "0"], "'0'"),
    (["run", "--path", "spiral"], "'spiral'"),
    (["run", "--path", "figure-eight"], "got 'figure-eight' (did you mean 'figure8'?)"),
    (["run", "--vehicle", "X450"], "got 'X450' (did you mean 'x450'?)"),
    (["run", "--path", "/nonexistent/p.csv"], "p.csv"),
    (["run", "--fault", "motor=1", "--fault-motor", "2"], "not both"),
    (["run", "--fault", "motor=1,type=jam"], "jam"),
    (["run", "--fault-motor", "none", "--fault-time", "3"], "need a --fault-motor"),
    (["run", "--path", "circle", "--vehicle", "physical", "--duration", "5",
      "--fault-motor", "none", "--gyro-range", "0"], "'0'"),
    (["run", "--spin", "boost=0"], "needs --controller spin"),
    (["run", "--partial-threshold", "0.3"], "--partial-threshold sets the spinning scheme's"),
    (["run", "--controller", "spin", "--partial-threshold", "1.5"], "'1.5'"),
    (["run", "--controller", "spin", "--partial-threshold", "nan"], "'nan'"),
    (["run", "--controller", "spin", "--partial-threshold", "-0.1"], "'-0.1'"),
    (["run", "--controller", "spin", "--spin", "pair_onl=true"], "'pair_onl=true'"),
    (["run", "--controller", "spin", "--spin", "boost=abc"], "'abc'"),
    (["run", "--controller", "spin", "--spin", "boost=nan"], "nan"),
    (["run", "--controller", "spin", "--spin", "boost=1.5"], "1.5"),
    (["run", "--controller", "spin", "--spin", "pair_only=1"], "pair_only must be true or false"),
    (["run", "--controller", "spin", "--spin", "boost=0", "--spin", "boost=0.5"], "twice"),
    (["run", "--controller", "spin", "--spin", "kp=0"], "kp=0 must be above 0"),
    (["vehicle", "nope"], "'nope'"),
    (["frobnicate"], "frobnicate"),
    ([], "command"),
]


@pytest.mark.parametrize("argv,needle", BAD)
def test_bad_input_one_line_exit_2(argv, needle, tmp_path, capsys):
    out = tmp_path / "never"
    rc = main([*argv, "--out", str(out)] if argv and argv[0] == "run" else argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("quadftc: error:")
    assert needle in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bad_vehicle_file_names_key_and_value(tmp_path, capsys):
    vf = tmp_path / "v.toml"
    vf.write_text(preset("physical").to_toml().replace("mass_kg = 0.5", "mass_kg = -0.5"))
    rc = main(["run", "--vehicle", str(vf), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "mass_kg" in err and "-0.5" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_infeasible_path_is_refused(tmp_path, capsys):
    pf = tmp_path / "fast.toml"
    pf.write_text('type = "circle"\nradius_m = 1.0\nspeed_m_s = 8.0\n')
    rc = main(["run", "--path", str(pf), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "deg of tilt at t =" in err and not (tmp_path / "o").exists()


def test_warning_is_one_line_and_the_run_goes_on(tmp_path, capsys):
    vf = tmp_path / "rotorpy.toml"
    vf.write_text(preset("crazyflie").to_toml().replace(
        "inertia_kg_m2 = [1.395e-05, 1.436e-05, 2.173e-05]",
        "inertia_kg_m2 = [1.43e-5, 1.43e-5, 2.89e-5]"))
    rc = main(["run", "--vehicle", str(vf), "--duration", "1", "--fault-motor", "none",
               "--no-figures", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 0 and err.startswith("quadftc: warning: inertia") and err.count("\n") == 1


@pytest.mark.parametrize("text, shown", [
    ("\nThe maximal number\nof iterations", "The maximal number"), ("  \n\n", "UserWarning"),
    ("one", "one")])
def test_a_warning_shows_its_first_line_with_text(text, shown, capsys):
    """A library's warning may start with a newline (FITPACK's do): its first line with text."""
    from quadftc.cli import _show_warning

    _show_warning(UserWarning(text), UserWarning, "f.py", 1)
    assert capsys.readouterr().err == f"quadftc: warning: {shown}\n"


def test_output_folder_errors(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for target, needle in ((blocker / "sub", "under a file"), (blocker, "is a file"),
                           (tmp_path / ("n" * 300), "too long")):
        rc = main(["run", "--fault-motor", "none", "--duration", "1", "--out", str(target)])
        err = capsys.readouterr().err
        assert rc == 2 and needle in err and err.count("\n") == 1, (target, err)
    dangling = tmp_path / "link"
    dangling.symlink_to(tmp_path / "gone")
    rc = main(["run", "--fault-motor", "none", "--duration", "1", "--out", str(dangling)])
    assert rc == 2 and "dangling" in capsys.readouterr().err
    assert blocker.read_text() == "x" and not (tmp_path / "gone").exists()


def test_vehicle_command_prints_a_complete_file(capsys):
    assert main(["vehicle", "x450"]) == 0
    assert parse_vehicle(capsys.readouterr().out) == preset("x450")


def test_real_process_exit_status_and_no_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadftc.cli", "run", "--fault-motor", "9"],
                       capture_output=True, text=True, cwd=tmp_path, check=False)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_reader_closing_the_pipe_is_not_an_error():
    p = subprocess.run(f"{sys.executable} -m quadftc.cli vehicle x450 | head -n 1", shell=True,
                       capture_output=True, text=True, check=False)
    assert p.returncode == 0 and "Traceback" not in p.stderr and p.stderr == ""
    assert p.stdout.startswith("# quadftc vehicle file: x450")


def test_example_script_runs():
    p = subprocess.run([sys.executable, "examples/lose_a_motor.py"], capture_output=True,
                       text=True, check=False, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("flew 50 s") == 4 and p.stdout.count("lost (ground") == 4


def test_detector_flag_selects_the_rate_detector(tmp_path):
    """Same flight, paper vs rate detector: the rate detector flags the loss within a few
    ms (measured 1-2 ms), the paper's angle residuals after about 20 ms."""
    args = ("--vehicle", "physical", "--controller", "spin", "--noise", "0.002", "--rate-noise",
            "0.01", "--fault-time", "22", "--duration", "23")
    m_r, scn_r, _ = run(tmp_path, *args)
    m_p, scn_p, _ = run(tmp_path, *args, "--detector", "paper", name="p")
    assert scn_r["detector"]["kind"] == "rate" and scn_p["detector"]["kind"] == "paper"
    assert m_r["isolated_motor"] == m_p["isolated_motor"] == 1
    assert m_r["detection_delay_s"] < 0.005
    assert m_p["detection_delay_s"] > 0.015
    m_hi, scn_hi, _ = run(tmp_path, *args, "--loss-threshold", "0.9", name="h")
    assert scn_hi["detector"]["loss_threshold"] == 0.9
    assert m_hi["detection_delay_s"] > m_r["detection_delay_s"]


@pytest.mark.parametrize("args", [("--detector", "rate", "--threshold", "0.1"),
                                  ("--detector", "paper", "--loss-threshold", "0.3"),
                                  ("--loss-threshold", "0.3"),
                                  ("--controller", "spin", "--detector", "rate",
                                   "--loss-threshold", "1.5")])
def test_detector_threshold_flags_must_match_the_detector(tmp_path, capsys, args):
    out = tmp_path / "o"
    assert main(["run", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "threshold" in err[0]
    assert not out.exists()


def test_vehicle_command_adds_what_the_vehicle_can_do_after_a_loss(capsys):
    """The derived comments: thrust-to-weight, and per motor the relaxed hover of
    docs/spinning-flight.md - `physical` spins at 25.0 rad/s on the pair left, x450 at 31.0 on
    three rotors, the x500 needs 99 % of its top speed (beyond the 90 % headroom), the
    Crazyflie spins at 41.5 rad/s, beyond a +-2000 deg/s gyro's 31.4 rad/s limit; a loss tips
    the Crazyflie 2.4 times as fast as `physical`."""
    expect = {
        "physical": ("thrust-to-weight 3.68; hover speeds 469, 469, 469, 469 rad/s; angular "
                     "acceleration from the hover (roll, pitch, yaw) 180, 180, 30 rad/s^2",
                     "motor 1 lost: rotors 2, 4 left, steady spin 25.0",
                     False),
        "x450": ("thrust-to-weight 6.69;", "motor 1 lost: rotors 3, 4, 2 left, steady spin 31.0",
                 False),
        "x500": ("thrust-to-weight 1.74;", "fastest rotor at 99 % of its top speed; beyond the "
                 "limits (rotor above 90 % of top speed)", True),
        "crazyflie": ("thrust-to-weight 2.25;", "steady spin 41.5 rad/s (body rate 47.3), fastest "
                      "rotor at 96 % of its top speed; beyond the limits (body rate above 31.4 "
                      "rad/s, rotor above 90 % of top speed)", True),
    }
    tips = {"physical": "90 rad/s^2 until a switch (26 deg and 9.0 rad/s",
            "x450": "62 rad/s^2 until a switch (18 deg and 6.2 rad/s",
            "x500": "56 rad/s^2 until a switch (16 deg and 5.6 rad/s",
            "crazyflie": "215 rad/s^2 until a switch (62 deg and 21.5 rad/s"}
    for name, (tw, plan, beyond) in expect.items():
        assert main(["vehicle", name]) == 0
        out = capsys.readouterr().out
        assert parse_vehicle(out) == preset(name)
        derived = [ln for ln in out.splitlines() if ln.startswith("#   motor")]
        assert len(derived) == 4 and tw in out and plan in out
        assert all(("beyond the limits" in ln) == beyond for ln in derived)
        # Only the x500's pair cannot carry the weight until its opposite rotor comes in.
        falls = ("the pair left lifts at most 87 % of the weight until the opposite rotor can "
                 "come in")
        assert all((falls in ln) == (name == "x500") for ln in derived)
        # the tip before a switch (Vehicle.loss_tilt_acceleration), the same for every motor
        assert all(ln.endswith(f"tips at {tips[name]} after 100 ms)") for ln in derived)


@pytest.mark.parametrize("bench", sorted(p.name for p in
                                         (Path(__file__).parents[1] / "benchmarks").glob("*.py")))
def test_every_benchmark_imports_what_exists(bench):
    """A benchmark is not run in CI; importing it in a fresh interpreter (its main() is not
    called) catches a name it uses that the package no longer has (bench_campaign read
    quadftc.campaign after it moved to quadftc.studies), and its campaign spec, if it has one,
    must parse (bench_campaign's had a [vehicle.uncertainty] table the format dropped)."""
    path = Path(__file__).parents[1] / "benchmarks" / bench
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.spec_from_file_location('bench', {str(path)!r})\n"
            "mod = importlib.util.module_from_spec(spec)\n"
            "spec.loader.exec_module(mod)\n"
            "if hasattr(mod, 'SPEC'):  # a campaign spec it runs must parse\n"
            "    from quadftc.studies.campaign import parse_spec\n"
            "    parse_spec(mod.SPEC)\n"
            "sys.exit(0 if callable(mod.main) else 3)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, check=False)
    assert p.returncode == 0, p.stderr[-1500:]


def test_the_components_benchmark_runs_on_the_loops_signatures(capsys):
    """bench_components calls the loop's compiled parts directly, by their signatures; an
    import does not compile them, and it drifted once (mssc_control gained two arguments and
    the benchmark failed at its first call). Run with 20 ticks a part, every part reports a
    positive time."""
    path = Path(__file__).parents[1] / "benchmarks" / "bench_components.py"
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_components", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    parts = mod.main(ticks=20, repeats=1)
    assert len(parts) == 9 and all(ms > 0.0 for ms in parts.values())
    assert "ms per 20 ticks" in capsys.readouterr().out


def test_a_spin_run_warns_when_the_lost_motors_steady_spin_is_beyond_the_limits(tmp_path,
                                                                                capsys):
    """x500: every loss leaves its fastest rotor at 99 % of its top speed (above the 90 %
    headroom): one warning line naming the motor and the number, and the run still flies;
    `physical`'s losses are within the limits: no warning."""
    args = ["--controller", "spin", "--fault", "motor=2,type=loss,at=1", "--duration", "1.5",
            "--path", "hover"]
    run(tmp_path, "--vehicle", "x500", *args, name="x500")
    err = capsys.readouterr().err.splitlines()
    warned = [line for line in err if line.startswith("quadftc: warning:")]
    assert len(warned) == 1 and "after losing motor 2" in warned[0]
    assert "fastest rotor at 99 % of its top speed, above 90 %" in warned[0]
    run(tmp_path, "--vehicle", "physical", *args, name="physical")
    assert "warning" not in capsys.readouterr().err
    partial = [a.replace("type=loss,at=1", "type=loss,at=1,severity=0.2") for a in args]
    run(tmp_path, "--vehicle", "x500", *partial, name="partial")  # under its 0.29 limit
    assert "warning" not in capsys.readouterr().err


def test_partial_threshold_decides_re_weighting_or_switching_off(tmp_path):
    """--partial-threshold is the supervisor's partial limit: a 50 % loss on `physical`
    (below its rule's 0.665) is re-weighted by default and at 0.6, and switches the rotor
    off at 0.4."""
    base = ["run", "--vehicle", "physical", "--controller", "spin", "--duration", "6",
            "--fault", "motor=2,severity=0.5,at=5", "--no-figures"]
    modes = {}
    for limit in (None, "0.6", "0.4"):
        out = tmp_path / f"o{limit}"
        assert main([*base, *([] if limit is None else ["--partial-threshold", limit]),
                     "--out", str(out)]) == 0
        m = json.loads((out / "metrics.json").read_text())
        assert m["isolated_motor"] == 2 and not m["crashed"]
        modes[limit] = m["mode_after_switch"]
        scn = json.loads((out / "scenario.json").read_text())
        assert scn["partial_threshold"] == (None if limit is None else float(limit))
    assert modes[None].startswith("motor 2 partly lost")
    assert modes["0.6"].startswith("motor 2 partly lost")
    assert modes["0.4"] == "motor 2 lost"


def test_a_vehicle_the_spinning_controller_cannot_fly_is_one_line_exit_2(tmp_path, capsys,
                                                                         monkeypatch):
    """A design that finds no relaxed hover is bad input (the vehicle), not a traceback; the
    disk cache is off so that the design runs."""
    from quadftc.control import spinning

    monkeypatch.setenv("QUADFTC_CACHE_DIR", "")
    nowhere = spinning.RelaxedHover(1, (3, 4), 0.0, (0.0, 0.0, np.nan), (0.0,) * 4, (0.0,) * 4,
                                    0.0, 0.0, 1.0, np.inf)
    monkeypatch.setattr(spinning, "spinning_equilibrium", lambda v, lost: nowhere)
    monkeypatch.setattr(spinning, "relaxed_hover", lambda *a, **k: nowhere)
    # a vehicle of its own, so that no design cached in this process answers for it
    file = tmp_path / "own.toml"
    file.write_text(preset("x450").with_(name="own x450").to_toml())
    try:
        code = main(["run", "--vehicle", str(file), "--controller", "spin", "--duration", "1",
                     "--fault-time", "0.5", "--no-figures", "--out", str(tmp_path / "o")])
    finally:
        spinning.recovery_plan.cache_clear()
    err = capsys.readouterr().err
    assert code == 2
    assert err.splitlines()[-1] == ("quadftc: error: vehicle 'own x450': the spinning "
                                    "controller finds no relaxed hover after losing rotor 1")
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()
