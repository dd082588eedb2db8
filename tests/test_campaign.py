"""Campaigns: spec validation, seeds, false-alarm counting, resume, Dask = local."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadftc.campaign import SpecError, chunks, flight, parse_spec, run_campaign
from quadftc.cli import main
from quadftc.summary import summarise, write_summary

SPEC = """
[campaign]
name = "test"
seed = 11
duration_s = {duration}
healthy_runs = {healthy}
faulty_runs = {faulty}
chunk_size = {chunk}

[vehicle]
preset = "physical"

[vehicle.uncertainty]
mass = 0.02
thrust_factor = 0.02

[sensors]
angle_noise_rad = 0.002
rate_noise_rad_s = 0.01

[wind]
mean_speed_m_s = [0.0, 1.5]
turbulence = "light"

[faults]
motors = [1, 2, 3, 4]
time_window_s = [4.0, 6.0]

[[pairs]]
name = "spin"
controller = "spin"
observer = "luenberger"
observer_limits = false
persistence = 2
robust_mssc = true
"""


def spec_text(duration=8.0, healthy=4, faulty=4, chunk=3):
    return SPEC.format(duration=duration, healthy=healthy, faulty=faulty, chunk=chunk)


def test_valid_spec_and_its_chunks():
    spec = parse_spec(spec_text())
    assert len(spec.groups) == 1 and spec.groups[0].n == 8
    assert chunks(spec) == [(0, 0), (0, 1), (0, 2)]


@pytest.mark.parametrize("change,needle", [
    (("chunk_size = 3", "chunk_sise = 3"), "campaign.chunk_sise' (did you mean 'chunk_size'?)"),
    (('turbulence = "light"', 'turbulence = "gale"'), "'gale'"),
    (("motors = [1, 2, 3, 4]", "motors = [1, 5]"), "faults.motors[1]"),
    (("time_window_s = [4.0, 6.0]", "time_window_s = [4.0, 60.0]"), "time_window_s"),
    (("mass = 0.02", "mass = -0.1"), "vehicle.uncertainty.mass"),
    (('observer = "luenberger"', 'observer = "kalman"'), "'kalman'"),
    (("[wind]", "[winds]"), "'[winds]' (did you mean '[wind]'?)"),
    (("seed = 11", 'seed = "eleven"'), "campaign.seed"),
])
def test_spec_errors_name_key_and_value(change, needle):
    with pytest.raises(SpecError) as e:
        parse_spec(spec_text().replace(*change))
    assert needle in str(e.value)


def test_cli_bad_spec_exits_2_with_one_line(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(spec_text().replace("healthy_runs = 4", "healthy_runs = -4"))
    rc = main(["campaign", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "campaign.healthy_runs" in err and "-4" in err
    assert not (tmp_path / "o").exists()
    rc = main(["campaign", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "missing.toml" in capsys.readouterr().err


def test_flights_reproduce_from_the_seed_alone():
    spec = parse_spec(spec_text())
    g = spec.groups[0]
    a = [flight(spec, g, i) for i in range(8)]
    b = [flight(spec, g, i) for i in reversed(range(8))][::-1]
    assert [x[0] for x in a] == [x[0] for x in b]
    assert len({x[1]["seed"] for x in a}) == 8
    other = parse_spec(spec_text().replace("seed = 11", "seed = 12"))
    assert flight(other, other.groups[0], 0)[0] != a[0][0]


def test_same_spec_same_table_whatever_the_chunking(tmp_path):
    a = run_campaign(parse_spec(spec_text(chunk=3)), tmp_path / "a")
    b = run_campaign(parse_spec(spec_text(chunk=8)), tmp_path / "b")
    cols = [c for c in a.columns if c != "spec_digest"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert (tmp_path / "a" / "flights.parquet").exists()
    assert (tmp_path / "a" / "flights.csv").exists()
    assert set(a["quadftc_version"]) and set(a["campaign_seed"]) == {11}


def test_fault_free_spec_counts_its_false_alarms(tmp_path):
    spec = parse_spec(spec_text(healthy=6, faulty=0).replace("threshold", "threshold") +
                      "threshold_rad = 0.002\n")  # a threshold below the noise: alarms
    df = run_campaign(spec, tmp_path / "ff")
    s = summarise(df)["pairs"]["spin / paper"]
    assert s["faulty_flights"] == 0 and s["healthy_flights"] == 6
    assert s["false_alarms_healthy"] == int(df["false_alarm"].sum()) > 0
    hours = df["sim_time_s"].sum() / 3600
    assert s["false_alarms_per_flight_hour"] == pytest.approx(df["false_alarm"].sum() / hours)
    summary = write_summary(df, tmp_path / "ff", "ff")
    assert json.loads((tmp_path / "ff" / "summary.json").read_text()) == json.loads(
        json.dumps(summary))
    assert (tmp_path / "ff" / "SUMMARY.md").read_text().count("![") >= 2


def test_resume_after_a_killed_run(tmp_path):
    text = spec_text(duration=20.0, healthy=6, faulty=6, chunk=2)
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(text)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "quadftc.cli", "campaign", str(spec_file),
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "chunks").glob("*.parquet"))
                                         if (out / "chunks").exists() else []) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = {p: p.stat().st_mtime_ns for p in (out / "chunks").glob("*.parquet")}
    assert 2 <= len(kept) < 6, "the run should have been killed part-way"
    df = run_campaign(parse_spec(text), out)
    for p, mt in kept.items():
        assert p.stat().st_mtime_ns == mt  # finished chunks were not run again
    clean = run_campaign(parse_spec(text), tmp_path / "clean")
    pd.testing.assert_frame_equal(df, clean)


def test_resume_refuses_another_campaign(tmp_path):
    run_campaign(parse_spec(spec_text(healthy=1, faulty=0)), tmp_path / "x")
    with pytest.raises(SpecError, match="another campaign"):
        run_campaign(parse_spec(spec_text(healthy=2, faulty=0)), tmp_path / "x")


def test_dask_local_cluster_matches_the_default_path(tmp_path):
    distributed = pytest.importorskip("distributed")
    text = spec_text(healthy=3, faulty=3, chunk=2)
    local = run_campaign(parse_spec(text), tmp_path / "local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        remote = run_campaign(parse_spec(text), tmp_path / "dask",
                              scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(local, remote)
    assert np.isfinite(remote["sim_time_s"]).all()
    assert Path(tmp_path / "dask" / "flights.parquet").exists()


def test_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(spec_text(healthy=1, faulty=0))
    rc = main(["campaign", str(p), "--out", str(tmp_path / "o"),
               "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert rc == 2 and "tcp://127.0.0.1:9" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
