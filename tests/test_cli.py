"""Command line: outputs of `run`, and every bad-input path (one line, exit 2, nothing written)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quadftc.cli import main
from quadftc.simulation import LOG_COLUMNS

REQUIRED = ["fault_motor", "fault_time_s", "detected", "detection_time_s", "detection_delay_s",
            "isolated_motor", "false_alarm", "crashed", "crash_time_s", "crash_reason",
            "rmse_pre_fault_m", "rmse_post_fault_m", "max_abs_yaw_rate_rad_s", "sim_time_s",
            "wall_time_s"]


def test_run_writes_metrics_series_and_figures(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["run", "--fault-motor", "2", "--fault-time", "12", "--duration", "14",
               "--observer", "luenberger", "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    for k in REQUIRED:
        assert k in m
    assert m["fault_motor"] == 2 and m["isolated_motor"] == 2 and m["detected"]
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == list(LOG_COLUMNS)
    for f in ("tracking.png", "residuals.png", "motors.png", "path3d.png", "scenario.json"):
        assert (out / f).stat().st_size > 0
    assert "quadftc run:" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_healthy_run_has_nulls_where_nothing_applies(tmp_path):
    out = tmp_path / "h"
    assert main(["run", "--fault-motor", "none", "--duration", "3", "--no-figures",
                 "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["fault_motor"] is None and m["detection_delay_s"] is None
    assert m["rmse_post_fault_m"] is None and m["crash_reason"] is None
    assert m["crashed"] is False


BAD = [
    (["run", "--bogus"], "--bogus"),
    (["run", "--fault-motor", "5"], "'5'"),
    (["run", "--duration", "0"], "'0'"),
    (["run", "--duration", "-3"], "'-3'"),
    (["run", "--duration", "abc"], "'abc'"),
    (["run", "--fault-time", "60"], "60"),
    (["run", "--fault-time", "-1"], "'-1'"),
    (["run", "--fault-severity", "1.5"], "'1.5'"),
    (["run", "--fault-severity", "-0.1"], "'-0.1'"),
    (["run", "--noise", "-1"], "'-1'"),
    (["run", "--preset", "heavy"], "'heavy'"),
    (["run", "--controller", "lqr"], "'lqr'"),
    (["run", "--seed", "-4"], "'-4'"),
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
    assert not out.exists()


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["run", "--fault-motor", "none", "--duration", "1", "--out", str(blocker / "sub")])
    err = capsys.readouterr().err
    assert rc == 2 and str(blocker / "sub") in err and err.count("\n") == 1
    rc = main(["run", "--fault-motor", "none", "--duration", "1", "--out", str(blocker)])
    assert rc == 2
    assert blocker.read_text() == "x"


def test_real_process_exit_status_and_no_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadftc.cli", "run", "--fault-motor", "9"],
                       capture_output=True, text=True, cwd=tmp_path, check=False)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_example_script_runs():
    root = Path(__file__).parents[1]
    p = subprocess.run([sys.executable, "examples/lose_a_motor.py"], capture_output=True,
                       text=True, check=False, cwd=root)
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("flew 50 s") == 4 and p.stdout.count("lost (flip") == 4
