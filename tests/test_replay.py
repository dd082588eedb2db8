"""Log replay: a simulated flight written as a PX4 log replays to the in-loop alarm; the
shared RflyMAD logs (when present) are flagged on time; every bad input is refused."""

from pathlib import Path

import numpy as np
import pytest

from quadftc import Fault, ObserverConfig, Scenario, load_path, preset, simulate
from quadftc._schema import replace
from quadftc.cli import main
from quadftc.control.gains import detector_for, mssc_for, observer_for
from quadftc.fdi.detection import DetectorConfig
from quadftc.replay import read_csv_folder, replay
from quadftc.replay.export import GYRO_HZ, write_px4_csv

X450 = preset("x450")
SHARED = Path(__file__).resolve().parents[2] / "shared" / "logs" / "rflymad"
TRIGGERS = {"TestCase_1_1000000000": 33.012, "TestCase_1_2000000000": 19.113,
            "TestCase_7_1000000006": 34.137, "TestCase_7_2000000006": 19.112}


def _flight(fault: Fault) -> Scenario:
    # Without the onset mean (onset_samples 0): with it a noiseless gyro's one sample puts
    # the lost mode 1 ms after the alarm, the rotor commanded off, and a 250 Hz log of the
    # commands explains the loss from its first sample after the fault. The low-pass
    # estimate escalates after about 11 ms, as a switch delay would; never switching (the
    # MSSC) tumbles the vehicle and the estimates of the other rotors with it.
    v = X450
    return Scenario(plant=v, scheme="spin", path=load_path("paper"), duration=13.0, log_every=1,
                    faults=(fault,), mssc=mssc_for(v, True),
                    observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
                    detector=replace(detector_for(v, "rate", 0.0, 1e-3, DetectorConfig()),
                                     onset_samples=0))


@pytest.mark.parametrize("fault,tol", [
    (Fault(1, 12.0, type="off"), 1.0 / GYRO_HZ), (Fault(3, 12.0, type="loss"), 1.0 / GYRO_HZ),
    (Fault(2, 12.0, type="stuck", speed=0.0), 3.0 / GYRO_HZ)])
def test_round_trip_replays_to_the_in_loop_alarm(tmp_path, fault, tol):
    """Within one 250 Hz log sample for a thrust lost at once; a rotor spinning down over
    its 20 ms lag crosses the threshold on a slope, measured 11 ms apart (3 samples)."""
    res = simulate(_flight(fault))
    m = res.metrics
    assert m["isolated_motor"] == fault.motor
    write_px4_csv(res, X450, tmp_path, "flight")
    r = replay(read_csv_folder(tmp_path), X450)
    assert r.isolated_motor == fault.motor
    assert 0.0 <= r.detection_time_s - m["detection_time_s"] <= tol + 1e-9
    # The same folder through the CLI, scored by a labels file.
    labels = tmp_path / "labels.csv"
    labels.write_text(f"log,fault_time_s,motor\nflight,12.0,{fault.motor}\n")
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path), "--labels", str(labels), "--out", str(out),
                 "--no-figures"]) == 0
    import json
    mm = json.loads((out / "flight" / "metrics.json").read_text())
    assert mm["isolated_motor"] == fault.motor and mm["false_alarm"] is False
    assert mm["detection_delay_s"] == pytest.approx(r.detection_time_s - 12.0)
    assert (out / "table.csv").exists() and (out / "summary.json").exists()


def test_replay_without_a_fault_raises_no_alarm(tmp_path):
    scn = _flight(Fault(1, 12.0)).with_(faults=())
    write_px4_csv(simulate(scn), X450, tmp_path, "calm")
    r = replay(read_csv_folder(tmp_path), X450)
    assert not r.detected and r.isolated_motor is None
    assert np.allclose(r.estimated_effectiveness, 1.0, atol=0.05)


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
@pytest.mark.parametrize("name", sorted(TRIGGERS))
def test_shared_rflymad_logs_are_flagged_on_time(name):
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    from quadftc.replay import read_ulog

    r = replay(read_ulog(SHARED / name / f"{name}.ulg"), X450)
    delay = r.detection_time_s - TRIGGERS[name]
    assert 0.0 < delay <= 0.060  # measured 13.5-22 ms
    assert r.isolated_motor == 1
    assert r.estimated_effectiveness[0] <= 0.2  # measured 0.0-0.17
    assert min(r.estimated_effectiveness[1:]) > 0.8


def _csv_log(folder: Path, landed: int = 0, drop: str | None = None) -> None:
    res = simulate(_flight(Fault(1, 12.0)).with_(duration=3.0, faults=()))
    write_px4_csv(res, X450, folder, "x")
    if drop:
        (folder / f"x_{drop}_0.csv").unlink()
    if landed:
        (folder / "x_vehicle_land_detected_0.csv").write_text("timestamp,landed\n0,1\n")


@pytest.mark.parametrize("case,needle", [
    ("not_ulog", "not a ULog file"), ("truncated", "no logged data"), ("missing_topic",
                                                              "vehicle_land_detected"),
    ("ground_only", "airborne"), ("vehicle", "vehicle"), ("labels", "not in"),
    ("no_throttle_map", "throttle_map"), ("missing", "does not exist"),
    ("channels_count", "--motor-channels '1,2,3'"), ("channels_range", "outside 1-16"),
    ("channels_twice", "given twice"), ("channels_word", "--motor-channels 'a,b,c,d'"),
    ("channels_idle", "no field 'output[4]'")])
def test_bad_replay_inputs_exit_2_with_one_line(tmp_path, capsys, case, needle):
    src = tmp_path / "in"
    src.mkdir()
    args = []
    if case == "not_ulog":
        (src / "a.ulg").write_text("hello\n")
        args = [str(src / "a.ulg")]
    elif case == "truncated":
        (src / "a.ulg").write_bytes(b"ULog\x01\x12\x35" + bytes(40))
        args = [str(src / "a.ulg")]
    elif case == "missing_topic":
        _csv_log(src, drop="vehicle_land_detected")
        args = [str(src)]
    elif case == "ground_only":
        _csv_log(src, landed=1)
        args = [str(src)]
    elif case == "vehicle":
        _csv_log(src)
        args = [str(src), "--vehicle", "no_such_vehicle"]
    elif case == "labels":
        _csv_log(src)
        (tmp_path / "l.csv").write_text("log,fault_time_s,motor\nother,1.0,1\n")
        args = [str(src), "--labels", str(tmp_path / "l.csv")]
    elif case == "no_throttle_map":
        _csv_log(src)
        args = [str(src), "--vehicle", "physical"]
    elif case == "missing":
        args = [str(src / "nothing.ulg")]
    elif case.startswith("channels"):
        _csv_log(src)
        given = {"channels_count": "1,2,3", "channels_range": "1,2,3,17",
                 "channels_twice": "1,2,2,4", "channels_word": "a,b,c,d",
                 "channels_idle": "5,6,7,8"}[case]  # the log has no output[4..7]
        args = [str(src), f"--motor-channels={given}"]
    out = tmp_path / "out"
    assert main(["replay", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
def test_a_truncated_shared_log_is_refused(tmp_path, capsys):
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    name = "TestCase_1_2000000000"
    data = (SHARED / name / f"{name}.ulg").read_bytes()
    (tmp_path / "cut.ulg").write_bytes(data[:150_000])  # about the first second
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path / "cut.ulg"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut.ulg" in err[0] and not out.exists()


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
def test_a_damaged_ulog_is_replayed_with_a_warning_and_marked(tmp_path, capsys):
    """Every 50th sample of a topic replay does not read given a message id no subscription
    has: pyulog skips those records and flags the file as corrupt. The replay says so once
    (pyulog's own lines do not reach the terminal), marks the log in metrics.json, REPLAY.md
    and its summary line, and its figures are the original's (nothing it reads was hit)."""
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    import json
    import struct
    from collections import Counter

    import ulog_edit

    from quadftc.replay.logs import WANTED

    name = "TestCase_1_2000000000"
    data = (SHARED / name / f"{name}.ulg").read_bytes()
    recs = ulog_edit.records(data)
    subs = {struct.unpack_from("<H", b, 1)[0]: b[3:].decode() for k, b in recs if k == "A"}
    count = Counter(struct.unpack_from("<H", b)[0] for k, b in recs if k == "D")
    other = max((i for i, topic in subs.items() if topic not in WANTED), key=count.__getitem__)
    out, n = [data[:16]], 0
    for kind, body in recs:
        hit = kind == "D" and struct.unpack_from("<H", body)[0] == other
        n += hit
        out.append(ulog_edit.record(kind, struct.pack("<H", max(subs) + 7) + body[2:]
                                    if hit and n % 50 == 0 else body))
    assert n >= 100
    (tmp_path / "damaged.ulg").write_bytes(b"".join(out))
    runs = {}
    for log in (SHARED / name / f"{name}.ulg", tmp_path / "damaged.ulg"):
        dest = tmp_path / log.stem
        assert main(["replay", str(log), "--out", str(dest), "--no-figures"]) == 0
        runs[log.stem] = (json.loads((dest / "metrics.json").read_text()),
                          (dest / "REPLAY.md").read_text(), capsys.readouterr())
    (good, good_md, good_io), (bad, bad_md, bad_io) = runs[name], runs["damaged"]
    assert good["log_damaged"] is False and bad["log_damaged"] is True
    assert bad["detection_time_s"] == good["detection_time_s"]
    assert bad["isolated_motor"] == good["isolated_motor"] == 1
    warned = [ln for ln in bad_io.err.splitlines() if "warning" in ln]
    assert warned == ["quadftc: warning: log 'damaged.ulg' is damaged: pyulog skipped what it "
                      "could not read, so its replay may be wrong (metrics.json log_damaged)"]
    assert "warning" not in good_io.err and "subscription" not in bad_io.out + bad_io.err
    assert bad_io.out.splitlines()[0].endswith("; damaged log")
    assert "damaged log" not in good_io.out
    assert "| `damaged.ulg` (damaged) |" in bad_md and "(damaged) |" not in good_md


@pytest.mark.parametrize("changes,ratio", [({}, None), ({"mass_kg": 1.5}, 1 / 1.5),
                                           ({"thrust_coefficient": 1.3}, 1.3),
                                           ({"mass_kg": 1.2}, None)])
def test_a_vehicle_that_does_not_match_the_logs_commands_is_warned_of(tmp_path, changes,
                                                                       ratio):
    """The commands of a simulated x450 log lift 1.004 of its weight on average while
    airborne; replayed on a vehicle that is heavier or whose rotors lift more, the ratio
    moves by that factor, and beyond 1.25 either way the replay says so."""
    import warnings

    from quadftc._schema import PhysicsWarning

    write_px4_csv(simulate(_flight(Fault(4, 12.0, type="off"))), X450, tmp_path, "f")
    log = read_csv_folder(tmp_path, "f")
    v = X450.with_(**{k: getattr(X450, k) * f for k, f in changes.items()})
    base = replay(log, X450).lift_over_weight
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        r = replay(log, v)
    said = [str(w.message) for w in seen if issubclass(w.category, PhysicsWarning)]
    factor = float(np.prod([1 / f if k == "mass_kg" else f for k, f in changes.items()]))
    # (the window ends at the alarm, which another thrust coefficient moves by a sample)
    assert r.lift_over_weight == pytest.approx(base * factor, rel=1e-3)
    expected = [] if ratio is None else [
        f"log 'f': its commands lift {r.lift_over_weight:.2f} times the weight of vehicle 'x450' "
        "while airborne: is it the vehicle flown, with its throttle map? "
        "(the vehicle argument, --vehicle of quadftc replay; lift_over_weight)"]
    assert said == expected


def test_replay_outputs_have_exactly_their_documented_keys(tmp_path):
    import csv as _csv
    import json

    res = simulate(_flight(Fault(4, 12.0, type="off")))
    write_px4_csv(res, X450, tmp_path / "logs", "f")
    labels = tmp_path / "labels.csv"
    labels.write_text("log,fault_time_s,motor\nf,12.0,4\n")
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path / "logs"), "--labels", str(labels), "--out", str(out),
                 "--no-figures"]) == 0
    m = json.loads((out / "f" / "metrics.json").read_text())
    assert set(m) == {"log", "detector", "loss_threshold", "grid_dt_s", "gyro_noise_rad_s",
                      "command_topic", "command_instance", "motor_channels",
                      "motor_channels_from", "log_damaged", "lift_over_weight", "detected",
                      "detection_time_s",
                      "isolated_motor", "estimated_effectiveness", "airborne_s",
                      "fault_time_s", "fault_motor",
                      "false_alarm", "detection_delay_s", "isolation_correct"}
    assert m["motor_channels"] == [1, 2, 3, 4] and "no output functions" in \
        m["motor_channels_from"]
    assert m["log_damaged"] is False
    assert m["lift_over_weight"] == pytest.approx(1.0, abs=0.02)  # measured 1.004
    assert m["detector"] == "rate" and m["loss_threshold"] == pytest.approx(0.1)
    assert m["grid_dt_s"] == pytest.approx(1.0 / GYRO_HZ) and m["fault_motor"] == 4
    assert m["isolation_correct"] is True and len(m["estimated_effectiveness"]) == 4
    # The simulated controller turns motor 4 off at the switch, which freezes its estimate
    # part-way (measured 0.71, 0.57 before the spin table had a point at r_on; the others
    # within 0.05 of 1).
    assert m["estimated_effectiveness"][3] < min(m["estimated_effectiveness"][:3]) - 0.2
    assert m["airborne_s"] == pytest.approx(12.0, abs=0.05)  # 13 s, above 0.1 m from 1.0 s
    s = json.loads((out / "summary.json").read_text())
    assert s["logs"] == 1 and s["detected"] == 1 and s["false_alarms"] == 0
    assert s["isolation_rate"] == 1.0
    assert s["detection_delay_s"]["p50"] == pytest.approx(m["detection_delay_s"])
    assert s["false_alarms_per_flight_hour"] == 0.0
    rows = list(_csv.DictReader(open(out / "table.csv")))
    assert len(rows) == 1 and rows[0]["log"] == "f" and rows[0]["isolated_motor"] == "4"
    assert rows[0]["effectiveness4"] == repr(m["estimated_effectiveness"][3])
    series = np.genfromtxt(out / "f" / "timeseries.csv", delimiter=",", names=True)
    from quadftc.replay.report import SERIES_COLUMNS

    assert series.dtype.names == SERIES_COLUMNS and len(SERIES_COLUMNS) == 16
    assert series["active"][series["t_s"] < 1.9].max() == 0.0  # armed 1 s after take-off
    assert series["active"][(series["t_s"] > 2.1) & (series["t_s"] < 12.0)].min() == 1.0


@pytest.mark.parametrize("text,needle", [
    ("log,fault_time_s,motor\nf,abc,1\n", "line 2: fault_time_s 'abc'"),
    ("log,fault_time_s,motor\nf,1.0,5\n", "line 2: motor '5'"),
    ("log,fault_time_s,motor\nf,1.0,1\nf,2.0,2\n", "line 3: log 'f' is labelled twice"),
    ("log,time,motor\nf,1.0,1\n", "the header must be"),
    ("log,fault_time_s,motor\n,1.0,1\n", "line 2: log is empty"),
    ("log,fault_time_s,motor\nf,inf,1\n", "out of range")])
def test_labels_errors_name_file_line_and_value(tmp_path, text, needle):
    from quadftc._schema import InputError
    from quadftc.replay.report import read_labels

    f = tmp_path / "lab.csv"
    f.write_text(text)
    with pytest.raises(InputError) as e:
        read_labels(f)
    assert needle in str(e.value) and "lab.csv" in str(e.value)


def test_a_labels_file_may_score_some_of_a_folders_logs(tmp_path):
    """Before 2026-12-24 a labels file naming only some of the folder's logs raised a
    KeyError (a traceback) in the summary. The scores now come from the labelled logs only,
    and REPLAY.md has one row per log."""
    import json

    logs = tmp_path / "logs"
    for name, fault in (("lost", Fault(2, 12.0, type="off")), ("other", Fault(3, 12.0))):
        write_px4_csv(simulate(_flight(fault)), X450, logs, name)
    labels = tmp_path / "labels.csv"
    labels.write_text("log,fault_time_s,motor\nlost,12.0,2\n")
    out = tmp_path / "out"
    assert main(["replay", str(logs), "--labels", str(labels), "--out", str(out),
                 "--no-figures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["logs"] == 2 and s["labelled_logs"] == 1 and s["isolation_rate"] == 1.0
    m = json.loads((out / "lost" / "metrics.json").read_text())
    assert s["detection_delay_s"]["max"] == pytest.approx(m["detection_delay_s"])
    other = json.loads((out / "other" / "metrics.json").read_text())
    assert "fault_time_s" not in other and other["false_alarm"] is None
    md = (out / "REPLAY.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| `lost`"))
    assert f"{1e3 * m['detection_delay_s']:.1f} | isolated" in row
    assert f"{m['detection_time_s']:.3f}" in row
    assert "| `other` |" in md and "no label" in md
    assert "Labelled 1 of 2" in md


def test_an_unlabelled_folder_gets_a_replay_md_without_scores(tmp_path):
    write_px4_csv(simulate(_flight(Fault(1, 12.0, type="off"))), X450, tmp_path / "f", "f")
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path / "f"), "--out", str(out), "--no-figures"]) == 0
    md = (out / "REPLAY.md").read_text()
    assert "| Log | Airborne [s] | Alarm [s] | Motor | Effectiveness 1-4 |" in md
    assert "Verdict" not in md and "Labelled" not in md  # no labels, no score
    assert "Detected in 1 of 1 logs" in md


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
def test_one_ulog_file_gets_a_replay_md(tmp_path):
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    name = "TestCase_1_2000000000"
    out = tmp_path / "out"
    assert main(["replay", str(SHARED / name / f"{name}.ulg"), "--out", str(out),
                 "--no-figures"]) == 0
    import json
    m = json.loads((out / "metrics.json").read_text())
    md = (out / "REPLAY.md").read_text()
    assert f"| `{name}.ulg` | {m['airborne_s']:.1f} | {m['detection_time_s']:.3f} | 1 |" in md
    assert md.splitlines()[-1].endswith("| actuator_outputs 0: 1, 2, 3, 4 |")


def test_false_alarms_per_hour_count_the_labelled_flights_hours(tmp_path):
    import json

    logs = tmp_path / "logs"
    for name in ("early", "unlabelled"):
        write_px4_csv(simulate(_flight(Fault(1, 12.0, type="off"))), X450, logs, name)
    labels = tmp_path / "labels.csv"
    labels.write_text("log,fault_time_s,motor\nearly,12.5,1\n")  # the alarm comes before it
    out = tmp_path / "out"
    assert main(["replay", str(logs), "--labels", str(labels), "--out", str(out),
                 "--no-figures"]) == 0
    s = json.loads((out / "summary.json").read_text())
    m = json.loads((out / "early" / "metrics.json").read_text())
    assert m["false_alarm"] is True and s["false_alarms"] == 1
    assert s["false_alarms_per_flight_hour"] == pytest.approx(3600.0 / m["airborne_s"])
    assert "false alarm |" in (out / "REPLAY.md").read_text()
