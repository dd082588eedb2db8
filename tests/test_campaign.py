"""Campaigns: spec validation, seeds, common random numbers, resume, corrupt state, Dask = local."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from quadftc.cli import main
from quadftc.studies import campaign as C
from quadftc.studies.campaign import SpecError, chunks, flight, parse_spec, run_campaign

SPEC = """
[campaign]
name = "test"
seed = 11
duration_s = {duration}
healthy_runs = {healthy}
faulty_runs = {faulty}
chunk_size = {chunk}
vehicles = {vehicles}
paths = {paths}

[uncertainty]
mass = 0.02
thrust_factor = 0.02

[sensors]
angle_noise_rad = 0.002
rate_noise_rad_s = 0.01
gyro_range_deg_s = 2000.0

[wind]
mean_speed_m_s = [0.0, 1.5]
turbulence = "light"

[faults]
motors = [1, 2, 3, 4]
time_window_s = [4.0, 6.0]
types = {{ off = 3, loss = 1 }}
severity = [0.5, 1.0]

[[pairs]]
name = "spin"
controller = "spin"
observer = "luenberger"
observer_limits = false
persistence = 2
robust_mssc = true
"""


def spec_text(duration=8.0, healthy=4, faulty=4, chunk=3, vehicles='["physical"]',
              paths='["paper"]'):
    return SPEC.format(duration=duration, healthy=healthy, faulty=faulty, chunk=chunk,
                       vehicles=vehicles, paths=paths)


def test_a_pairs_partial_threshold_reaches_its_flights():
    spec = parse_spec(spec_text().replace("robust_mssc = true",
                                          "robust_mssc = true\npartial_threshold = 0.25"))
    scn, _ = flight(spec, spec.groups[0], 5)
    assert scn.partial_threshold == 0.25 and scn.partial_limit == 0.25
    plain = parse_spec(spec_text())
    default, _ = flight(plain, plain.groups[0], 5)
    assert default.partial_threshold is None and default.partial_limit == pytest.approx(0.665,
                                                                                        abs=1e-3)


def test_valid_spec_groups_and_chunks():
    spec = parse_spec(spec_text(vehicles='["physical", "x500"]', paths='["paper", "hover"]'))
    assert [(g.vehicle, g.path) for g in spec.groups] == [
        ("physical", "paper"), ("physical", "hover"), ("x500", "paper"), ("x500", "hover")]
    assert spec.n_flights == 4 * 8
    assert chunks(parse_spec(spec_text())) == [(0, 0), (0, 1), (0, 2)]


@pytest.mark.parametrize("change,needle", [
    (("chunk_size = 3", "chunk_sise = 3"), "campaign.chunk_sise' (did you mean 'chunk_size'?)"),
    (('turbulence = "light"', 'turbulence = "gale"'), "'gale'"),
    (("motors = [1, 2, 3, 4]", "motors = [1, 5]"), "faults.motors.1"),
    (("time_window_s = [4.0, 6.0]", "time_window_s = [4.0, 60.0]"), "time_window_s"),
    (("time_window_s = [4.0, 6.0]", "time_window_s = [6.0, 4.0]"), "min <= max"),
    (("mass = 0.02", "mass = -0.1"), "mass"),
    (("thrust_factor = 0.02", "thrust_factor = 0.29"), "3 sigma"),
    (('observer = "luenberger"', 'observer = "kalman"'), "'kalman'"),
    (("[wind]", "[winds]"), "'[winds]' (did you mean '[wind]'?)"),
    (("[uncertainty]", "[vehicle]"), "campaign.vehicles"),
    (("seed = 11", 'seed = "eleven"'), "seed"),
    (("types = { off = 3, loss = 1 }", 'types = ["off", "explode"]'),
     "key 'faults.types.1': input should be 'loss', 'off', 'stuck', 'intermittent' or "
     "'degrading', got 'explode'"),  # the list's error, not the table's (a union's first)
    (("types = { off = 3, loss = 1 }", "types = { explode = 1 }"),
     "key 'faults.types.explode': input should be 'loss'"),
    (("types = { off = 3, loss = 1 }", 'types = "off"'),
     "key 'faults.types': input should be a table or a list, got 'off'"),
    (("types = { off = 3, loss = 1 }", "types = { off = -1 }"),
     "key 'faults.types.off': input should be greater than 0, got -1"),
    (("types = { off = 3, loss = 1 }",
      "types = { off = 3, intermittent = 1 }\nperiod_s = [0.001, 0.2]\nduty = [0.3, 0.6]"),
     "faults.period_s [0.001, 0.2] with faults.duty [0.3, 0.6] allow a phase of 0.0003 s"),
    (("types = { off = 3, loss = 1 }",
      "types = { off = 3, intermittent = 1 }\nperiod_s = [0.01, 0.2]\nduty = [0.3, 0.95]"),
     "allow a phase of 0.0005 s"),
    (('vehicles = ["physical"]', 'vehicles = ["heavy"]'), "'heavy'"),
    (('vehicles = ["physical"]', 'vehicles = ["physical", "physical"]'), "repeats"),
    (('paths = ["paper"]', 'paths = ["spiral"]'), "'spiral'"),
    (("duration_s = 8.0", "duration_s = 1e9"), "duration_s"),
    (("healthy_runs = 4", "healthy_runs = 4000000000"), "healthy_runs"),
    (("chunk_size = 3", "chunk_size = 0"), "chunk_size"),
    (("angle_noise_rad = 0.002", "angle_noise_rad = 5.0"), "angle_noise_rad"),
    (('name = "spin"', 'name = ""'), "name"),
    (("robust_mssc = true", "robust_mssc = true\nincremental_tau_s = 5.0"), "incremental_tau_s"),
    (("robust_mssc = true", "robust_mssc = true\n[pairs.spin]\ninertia_error = 0.9"),
     "pairs[0].spin.inertia_error"),
    (("robust_mssc = true", "robust_mssc = true\n[pairs.spin]\ninertia_eror = 0.1"),
     "pairs[0].spin.inertia_eror"),
    (("robust_mssc = true", "robust_mssc = true\n[pairs.spin]\nki = 30.0"), "ki=30"),
    (("robust_mssc = true", "robust_mssc = 1"),
     "key 'pairs[0].robust_mssc': input should be a valid boolean, got 1"),
    (("robust_mssc = true", "robust_mssc = true\npartial_threshold = 1.2"),
     "pairs[0].partial_threshold': input should be less than or equal to 1, got 1.2"),
    (('controller = "spin"', 'controller = "aftc"\npartial_threshold = 0.3'),
     "pairs.partial_threshold sets the spinning scheme's supervisor; pair 'spin' has "
     "controller 'aftc'"),
])
def test_spec_errors_name_key_and_value(change, needle):
    with pytest.raises(SpecError) as e:
        parse_spec(spec_text().replace(*change))
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_spec_refuses_zero_flights_and_infeasible_paths(tmp_path):
    with pytest.raises(SpecError, match="no flights"):
        parse_spec(spec_text(healthy=0, faulty=0))
    (tmp_path / "fast.toml").write_text('type = "circle"\nradius_m = 1\nspeed_m_s = 9\n')
    with pytest.raises(SpecError, match="deg of tilt"):
        parse_spec(spec_text(duration=30.0, paths=f'["{tmp_path / "fast.toml"}"]'))


def test_flights_reproduce_from_the_seed_alone():
    spec = parse_spec(spec_text())
    g = spec.groups[0]
    a = [flight(spec, g, i) for i in range(8)]
    b = [flight(spec, g, i) for i in reversed(range(8))][::-1]
    assert [x[0] for x in a] == [x[0] for x in b]
    assert len({x[1]["seed"] for x in a}) == 8
    other = parse_spec(spec_text().replace("seed = 11", "seed = 12"))
    assert flight(other, other.groups[0], 0)[0] != a[0][0]


def test_every_pair_flies_the_same_flights():
    text = spec_text() + '\n[[pairs]]\nname = "aftc"\ncontroller = "aftc"\nobserver = "theorem1"\n'
    spec = parse_spec(text)
    for i in range(8):
        a, b = (flight(spec, g, i)[0] for g in spec.groups)
        assert (a.faults, a.wind, a.plant, a.seed) == (b.faults, b.wind, b.plant, b.seed)


def test_fault_types_follow_their_weights():
    spec = parse_spec(spec_text(faulty=400, healthy=0))
    kinds = [flight(spec, spec.groups[0], i)[1]["fault_type"] for i in range(400)]
    assert set(kinds) == {"off", "loss"}
    assert kinds.count("off") / 400 == pytest.approx(0.75, abs=0.07)  # 3 : 1, 4.4 sigma band


def test_same_spec_same_table_whatever_the_chunking(tmp_path):
    a = run_campaign(parse_spec(spec_text(chunk=3)), tmp_path / "a")
    b = run_campaign(parse_spec(spec_text(chunk=8)), tmp_path / "b")
    cols = [c for c in a.columns if c != "spec_digest"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert (tmp_path / "a" / "flights.parquet").exists()
    assert (tmp_path / "a" / "flights.csv").exists()
    assert set(a["campaign_seed"]) == {11}
    assert set(a["vehicle"]) == {"physical"} and set(a["path"]) == {"paper"}
    faulty = a[~a["healthy"]]
    assert faulty["fault_type"].notna().all() and a[a["healthy"]]["fault_type"].isna().all()
    pairs = zip(faulty["faults"], faulty["fault_motor"], strict=True)
    assert all(json.loads(f)[0]["motor"] == m for f, m in pairs)


def test_resume_runs_only_the_missing_chunks(tmp_path):
    """Interrupted after two chunks (run here by hand), the campaign resumes: the chunks on disk
    are not flown again and the table equals a clean run's."""
    spec = parse_spec(spec_text(healthy=4, faulty=4, chunk=2))
    out = tmp_path / "run"
    todo = C.prepare_out(spec, out)
    for g, c in todo[:2]:
        C._write_chunk(C.run_chunk(spec.text, g, c), C._chunk_path(out, g, c))
    kept = {p: p.stat().st_mtime_ns for p in (out / "chunks").glob("*.parquet")}
    assert len(kept) == 2 and len(C.pending(spec, out)) == 2
    df = run_campaign(spec, out)
    for p, mt in kept.items():
        assert p.stat().st_mtime_ns == mt
    pd.testing.assert_frame_equal(df, run_campaign(spec, tmp_path / "clean"))


def test_resume_after_sigkill(tmp_path):
    text = spec_text(duration=30.0, healthy=60, faulty=60, chunk=2)
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(text)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "quadftc.cli", "campaign", str(spec_file),
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("chunks/*.parquet")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = {p: p.stat().st_mtime_ns for p in (out / "chunks").glob("*.parquet")}
    assert 1 <= len(kept) < 60  # 60 chunks of about 0.1 s each: killed part-way
    df = run_campaign(parse_spec(text), out)
    for p, mt in kept.items():
        assert p.stat().st_mtime_ns == mt
    assert len(df) == 120


@pytest.mark.parametrize("damage", [b"", b"PAR1 not really parquet"])
def test_a_damaged_chunk_is_flown_again(tmp_path, damage):
    spec = parse_spec(spec_text(chunk=4))
    clean = run_campaign(spec, tmp_path / "clean")
    out = tmp_path / "run"
    run_campaign(spec, out)
    bad = C._chunk_path(out, 0, 1)
    bad.write_bytes(damage)
    df = run_campaign(spec, out)
    pd.testing.assert_frame_equal(df, clean)


def test_the_cli_counts_a_damaged_chunk_among_the_flights_to_fly(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(spec_text(chunk=4))
    out = tmp_path / "o"
    assert main(["campaign", str(p), "--out", str(out)]) == 0
    C._chunk_path(out, 0, 1).write_bytes(b"")
    capsys.readouterr()
    assert main(["campaign", str(p), "--out", str(out)]) == 0
    assert "8 flights (4 to fly)" in capsys.readouterr().err


def test_output_folders_of_other_or_corrupt_campaigns_are_refused(tmp_path):
    run_campaign(parse_spec(spec_text(healthy=1, faulty=0)), tmp_path / "x")
    with pytest.raises(SpecError, match="another campaign"):
        run_campaign(parse_spec(spec_text(healthy=2, faulty=0)), tmp_path / "x")
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "campaign.json").write_text("{not json")
    with pytest.raises(SpecError, match="corrupt campaign.json"):
        run_campaign(parse_spec(spec_text(healthy=1, faulty=0)), tmp_path / "y")
    assert sorted(p.name for p in (tmp_path / "y").iterdir()) == ["campaign.json"]


def test_a_folder_flown_by_another_build_is_refused_and_left_untouched(tmp_path, monkeypatch):
    """Same spec, other code (a source file or numba changed): resuming would mix two codes'
    numbers in one table, so the folder is refused before anything is written."""
    spec = parse_spec(spec_text(healthy=1, faulty=1, chunk=1))
    out = tmp_path / "x"
    run_campaign(spec, out)
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["build_digest"] == C.build_digest()
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    monkeypatch.setattr(C, "build_digest", lambda: "0123456789abcdef")
    with pytest.raises(SpecError, match="another quadftc build .* this build 0123456789abcdef"):
        run_campaign(spec, out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_a_folder_without_a_build_digest_is_refused(tmp_path):
    """A folder of a quadftc from before the digest cannot be shown to be this code's."""
    spec = parse_spec(spec_text(healthy=1, faulty=0))
    out = tmp_path / "x"
    run_campaign(spec, out)
    meta = json.loads((out / "campaign.json").read_text())
    del meta["build_digest"]
    (out / "campaign.json").write_text(json.dumps(meta))
    with pytest.raises(SpecError, match="build digest None"):
        run_campaign(spec, out)


def test_a_chunk_of_another_build_is_flown_again(tmp_path):
    spec = parse_spec(spec_text(chunk=4))
    clean = run_campaign(spec, tmp_path / "clean")
    out = tmp_path / "run"
    run_campaign(spec, out)
    path = C._chunk_path(out, 0, 1)
    df = pd.read_parquet(path)
    df["build_digest"] = "0123456789abcdef"
    df["rmse_post_fault_m"] = 99.0  # what another code might have said
    df.to_parquet(path, index=False)
    assert C.pending(spec, out) == [(0, 1)]
    pd.testing.assert_frame_equal(run_campaign(spec, out), clean)


def test_the_build_digest_follows_the_source_and_the_libraries(tmp_path):
    from quadftc._build import source_digest

    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "sub" / "v.toml").write_text("mass_kg = 0.5\n")
    base = source_digest(tmp_path / "pkg", ("numba 1",))
    assert source_digest(tmp_path / "pkg", ("numba 1",)) == base
    (tmp_path / "pkg" / "__pycache__").mkdir()
    (tmp_path / "pkg" / "__pycache__" / "a.py").write_text("cached")
    (tmp_path / "pkg" / "notes.txt").write_text("not source")
    assert source_digest(tmp_path / "pkg", ("numba 1",)) == base
    assert source_digest(tmp_path / "pkg", ("numba 2",)) != base
    (tmp_path / "pkg" / "sub" / "v.toml").write_text("mass_kg = 0.51\n")
    edited = source_digest(tmp_path / "pkg", ("numba 1",))
    assert edited != base
    (tmp_path / "pkg" / "sub" / "v.toml").rename(tmp_path / "pkg" / "v.toml")
    assert source_digest(tmp_path / "pkg", ("numba 1",)) != edited  # a file's place counts
    assert len(C.build_digest()) == 16


@pytest.mark.parametrize("library", ["numpy", "numba", "scipy"])
def test_the_build_digest_changes_with_each_numeric_librarys_version(monkeypatch, library):
    """scipy solves the spinning controller's tables, numba compiles the core, numpy runs
    both: another version of any of them is another build."""
    import importlib

    from quadftc import _build

    mod = importlib.import_module(library)
    base = _build.build_digest()
    _build.build_digest.cache_clear()
    monkeypatch.setattr(mod, "__version__", mod.__version__ + ".other")
    try:
        assert _build.build_digest() != base
    finally:
        _build.build_digest.cache_clear()


def test_fault_free_spec_counts_its_false_alarms(tmp_path):
    from quadftc.studies.summary import summarise, write_summary

    text = spec_text(healthy=6, faulty=0) + "threshold_rad = 0.002\n"  # below the noise: alarms
    df = run_campaign(parse_spec(text), tmp_path / "ff")
    s = summarise(df)["pairs"]["spin / physical / paper"]
    assert s["faulty_flights"] == 0 and s["healthy_flights"] == 6
    assert s["false_alarms_healthy"] == int(df["false_alarm"].sum()) > 0
    hours = df["sim_time_s"].sum() / 3600
    assert s["false_alarms_per_flight_hour"] == pytest.approx(df["false_alarm"].sum() / hours)
    summary = write_summary(df, tmp_path / "ff", "ff")
    assert json.loads((tmp_path / "ff" / "summary.json").read_text()) == summary
    assert (tmp_path / "ff" / "SUMMARY.md").read_text().count("![") >= 2


def test_cli_bad_spec_exits_2_with_one_line(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(spec_text().replace("healthy_runs = 4", "healthy_runs = -4"))
    rc = main(["campaign", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "healthy_runs" in err and "-4" in err
    assert not (tmp_path / "o").exists()
    rc = main(["campaign", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "missing.toml" in capsys.readouterr().err
    (tmp_path / "latin.toml").write_bytes("name = 'caf\xe9'".encode("latin-1"))
    rc = main(["campaign", str(tmp_path / "latin.toml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "not UTF-8" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_campaign_prints_its_plan_and_refuses_what_memory_cannot_hold(tmp_path, capsys,
                                                                       monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(spec_text(healthy=2, faulty=0))
    C.load_core()  # compiled or read by this process, however the tests were ordered
    assert main(["campaign", str(p), "--out", str(tmp_path / "ok")]) == 0
    err = capsys.readouterr().err
    assert "2 flights (2 to fly), about" in err and "MiB of memory" in err
    assert "compiled the core" not in err  # loaded in this process already: under 1 s
    monkeypatch.setattr(C, "load_core", lambda: 97.4)  # as a first run after an install
    assert main(["campaign", str(p), "--out", str(tmp_path / "first")]) == 0
    err = capsys.readouterr().err
    assert err.index("compiled the core in 97 s") < err.index("2 flights (2 to fly), about")
    monkeypatch.setattr(C, "available_memory", lambda: 1000)
    rc = main(["campaign", str(p), "--out", str(tmp_path / "big")])
    err = capsys.readouterr().err
    assert rc == 2 and "GiB of memory" in err and err.count("\n") == 1
    assert not (tmp_path / "big").exists()


def test_plan_adds_one_spin_design_per_vehicle_to_the_flights_compute(monkeypatch, tmp_path):
    """Estimate = flights x duration x CORE_S_PER_SIM_S / cores, plus SPIN_DESIGN_S for each
    vehicle a spin pair flies whose tables the design cache does not hold yet; nothing
    to fly costs nothing."""
    monkeypatch.setattr(C.os, "sched_getaffinity", lambda _: {0, 1}, raising=False)
    monkeypatch.setenv("QUADFTC_CACHE_DIR", str(tmp_path))  # empty: nothing designed yet
    two = parse_spec(spec_text(duration=10.0, vehicles='["physical", "x450"]',
                               paths='["paper", "hover"]'))
    flights = 50
    compute = flights * 10.0 * C.CORE_S_PER_SIM_S / 2
    assert C.plan(two, flights)["seconds"] == pytest.approx(compute + 2 * C.SPIN_DESIGN_S,
                                                             rel=1e-12)
    assert C.plan(two, 0)["seconds"] == 0.0
    monkeypatch.setattr(C, "tables_kept", lambda v, cfg: v.name == "x450")
    assert C.plan(two, flights)["seconds"] == pytest.approx(compute + C.SPIN_DESIGN_S,
                                                             rel=1e-12)
    mssc = parse_spec(spec_text(duration=10.0).replace('controller = "spin"',
                                                       'controller = "aftc"'))
    assert C.plan(mssc, flights)["seconds"] == pytest.approx(compute, rel=1e-12)


def test_dask_local_cluster_matches_the_default_path(tmp_path):
    import distributed

    text = spec_text(healthy=3, faulty=3, chunk=2)
    local = run_campaign(parse_spec(text), tmp_path / "local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        remote = run_campaign(parse_spec(text), tmp_path / "dask",
                              scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(local, remote)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "not-an-address", "tcp://"])
def test_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path, capsys, address):
    p = tmp_path / "s.toml"
    p.write_text(spec_text(healthy=1, faulty=0))
    rc = main(["campaign", str(p), "--out", str(tmp_path / "o"), "--scheduler", address])
    err = capsys.readouterr().err
    assert rc == 2 and address in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_pair_spin_table_reaches_the_scenario():
    """[pairs.spin] sets the spinning controller's fields (SpinConfig) for that pair; without
    it the pair flies the defaults."""
    from quadftc.control.spinning import SpinConfig

    plain = parse_spec(spec_text())
    assert flight(plain, plain.groups[0], 0)[0].spin == SpinConfig()
    spec = parse_spec(spec_text() + "\n[pairs.spin]\ninertia_error = 0.0\nboost = 0.5\n")
    scn, _ = flight(spec, spec.groups[0], 0)
    assert scn.spin == SpinConfig(inertia_error=0.0, boost=0.5)


def test_pair_detector_and_gains_reach_the_scenario():
    """detector = "rate" gives the rule's threshold (or the pair's loss_threshold); off the
    paper's vehicles the MSSC and observer gains come from the vehicle's rule."""
    from quadftc import preset
    from quadftc.control.gains import mssc_gains, observer_gains, rate_detector

    text = (spec_text(vehicles='["physical", "x450"]')
            + '\n[[pairs]]\nname = "rate"\ncontroller = "spin"\nobserver = "luenberger"\n'
              'detector = "rate"\n'
            + '\n[[pairs]]\nname = "rate2"\ncontroller = "spin"\nobserver = "luenberger"\n'
              'detector = "rate"\nloss_threshold = 0.4\nrobust_mssc = true\n'
              'incremental_tau_s = 0.0\n')
    spec = parse_spec(text)
    by = {(g.pair.name, g.vehicle): g for g in spec.groups}
    scn, row = flight(spec, by[("rate", "x450")], 0)
    x450 = preset("x450")
    assert row["detector"] == "rate" and scn.detector.kind == "rate"
    assert scn.detector.loss_threshold == rate_detector(x450, 0.01, 1e-3).loss_threshold
    assert scn.mssc == mssc_gains(x450)
    assert scn.observer.gain == observer_gains(x450).gain != 10.0
    scn, _ = flight(spec, by[("rate2", "x450")], 0)
    assert scn.detector.loss_threshold == 0.4
    assert scn.mssc == mssc_gains(x450)  # robust, its incremental form turned off
    scn, row = flight(spec, by[("spin", "physical")], 0)
    assert scn.detector.kind == "paper" and row["detector"] == "paper"
    assert scn.mssc.k2 == 20.0 and scn.observer.gain == 10.0  # the report's setting
    assert scn.mssc.incremental_tau == pytest.approx(0.01)  # robust_mssc: the rule, 1 / (5 K_m)


def test_a_recorded_path_file_in_paths_is_flown_smoothed(tmp_path):
    """paths = [a CSV path file (examples/recorded_loop.toml, noise_m = 2 mm), its raw CSV]:
    the x450's healthy flights keep to the smoothed path and are lost on the raw one. Six
    flights with this spec's wind and uncertainty: largest error 0.016-0.069 m smoothed; raw,
    on the ground at 11.5-13.8 s (docs/paths.md)."""
    examples = Path(__file__).parents[1] / "examples"
    files = [str(examples / "recorded_loop.toml"), str(examples / "recorded_loop.csv")]
    text = spec_text(duration=14.0, healthy=2, faulty=0, chunk=4, vehicles='["x450"]',
                     paths=json.dumps(files))
    df = run_campaign(parse_spec(text), tmp_path / "c").set_index(["path", "flight"])
    assert df.loc[files[0], "crashed"].tolist() == [False, False]
    assert df.loc[files[0], "max_error_pre_fault_m"].max() < 0.1
    assert df.loc[files[1], "crash_reason"].tolist() == ["ground", "ground"]
