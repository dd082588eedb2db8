"""Log replay from PX4's `actuator_motors` (the normalised motor commands of PX4 1.13 and
later, the only full-rate command topic of its high-rate logging profile) as well as from
`actuator_outputs`: PX4's thrust model THR_MDL_FAC inverted, NaN for a stopped motor, the
faster of the two topics replayed."""

from pathlib import Path

import numpy as np
import pytest

from quadftc import Fault, InputError, ObserverConfig, Scenario, load_path, preset, simulate
from quadftc._schema import replace
from quadftc.control.gains import detector_for, mssc_for, observer_for
from quadftc.fdi.detection import DetectorConfig
from quadftc.plant.vehicle import ThrottleMap, parse_vehicle
from quadftc.replay import read_csv_folder, replay
from quadftc.replay.core import prepare
from quadftc.replay.export import write_px4_csv
from quadftc.replay.logs import Log

X450 = preset("x450")
SHARED = Path(__file__).resolve().parents[2] / "shared" / "logs" / "rflymad"


def _with_factor(k: float):
    return X450.with_(throttle_map=replace(X450.throttle_map, thrust_model_factor=k))


@pytest.mark.parametrize("k", [0.0, 0.25, 0.7, 1.0])
def test_thrust_model_is_inverted_as_px4_applies_it(k):
    """PX4: rel_thrust = k x^2 + (1 - k) x for the output signal x (THR_MDL_FAC = k)."""
    tm = replace(X450.throttle_map, thrust_model_factor=k)
    sigma = np.linspace(0.0, 1.0, 101)
    control = k * sigma ** 2 + (1.0 - k) * sigma
    np.testing.assert_allclose(tm.signal_of_control(control), sigma, atol=1e-12)
    pwm = tm.pwm_min + sigma * (tm.pwm_max - tm.pwm_min)
    np.testing.assert_allclose(tm.speed_of_control(control), tm.speed(pwm), atol=1e-9)


def test_a_stopped_motor_nan_is_a_stopped_rotor():
    tm = ThrottleMap(slope_rad_s=1000.0, offset_rad_s=100.0, dead_zone=0.0)
    got = tm.speed_of_control(np.array([np.nan, 0.0, 0.5]))
    np.testing.assert_allclose(got, [0.0, 100.0, 600.0])  # 0 is a command: offset applies
    assert tm.speed_of_control(np.array([-0.2]))[0] == 100.0  # below 0: the signal's floor


def test_the_thrust_model_factor_is_a_vehicle_file_key():
    v = _with_factor(0.35)
    text = v.to_toml()
    assert "thrust_model_factor = 0.35" in text
    assert parse_vehicle(text).throttle_map.thrust_model_factor == 0.35
    with pytest.raises(InputError, match="thrust_model_factor.*1.5"):
        parse_vehicle(text.replace("thrust_model_factor = 0.35", "thrust_model_factor = 1.5"))


def _flight() -> Scenario:
    v = X450
    return Scenario(plant=v, scheme="spin", path=load_path("paper"), duration=13.0, log_every=1,
                    faults=(Fault(3, 12.0, type="loss"),), mssc=mssc_for(v, True),
                    observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
                    detector=replace(detector_for(v, "rate", 0.0, 1e-3, DetectorConfig()),
                                     onset_samples=0))


@pytest.fixture(scope="module")
def flight():
    return simulate(_flight())


def test_replay_from_actuator_motors_is_the_replay_from_actuator_outputs(tmp_path, flight):
    v = _with_factor(0.4)
    write_px4_csv(flight, v, tmp_path / "out", "f", commands="outputs")
    write_px4_csv(flight, v, tmp_path / "mot", "f", commands="motors")
    a = replay(read_csv_folder(tmp_path / "out"), v)
    b = replay(read_csv_folder(tmp_path / "mot"), v)
    assert a.prepared.command_topic == "actuator_outputs"
    assert b.prepared.command_topic == "actuator_motors"
    np.testing.assert_allclose(b.prepared.cmd, a.prepared.cmd, rtol=1e-6, atol=1e-4)
    assert b.isolated_motor == a.isolated_motor == 3
    assert b.detection_time_s == a.detection_time_s
    # The factor matters: read as linear, the same motor file gives other speeds.
    c = prepare(read_csv_folder(tmp_path / "mot"), X450.with_(
        throttle_map=replace(X450.throttle_map, thrust_model_factor=0.0)))
    assert np.abs(c.cmd - a.prepared.cmd).max() > 20.0


def _decimate(folder: Path, topic: str, every: int) -> None:
    f = next(folder.glob(f"*_{topic}_0.csv"))
    lines = f.read_text().splitlines()
    f.write_text("\n".join([lines[0], *lines[1::every]]) + "\n")


@pytest.mark.parametrize("slow,fast", [("actuator_outputs", "actuator_motors"),
                                       ("actuator_motors", "actuator_outputs")])
def test_the_faster_command_topic_is_replayed(tmp_path, flight, slow, fast):
    write_px4_csv(flight, X450, tmp_path / "both", "f", commands="both")
    _decimate(tmp_path / "both", slow, 25)  # 250 Hz -> 10 Hz, PX4's default logging rate
    p = prepare(read_csv_folder(tmp_path / "both"), X450)
    assert p.command_topic == fast
    write_px4_csv(flight, X450, tmp_path / "one", "f",
                  commands="motors" if fast == "actuator_motors" else "outputs")
    np.testing.assert_array_equal(p.cmd, prepare(read_csv_folder(tmp_path / "one"), X450).cmd)


def test_a_log_without_motor_commands_is_refused(tmp_path, flight):
    write_px4_csv(flight, X450, tmp_path, "f", commands="outputs")
    next(tmp_path.glob("*_actuator_outputs_0.csv")).unlink()
    with pytest.raises(InputError, match="'actuator_outputs' or 'actuator_motors'"):
        read_csv_folder(tmp_path)


def test_the_logs_thr_mdl_fac_is_the_one_replayed(tmp_path, flight):
    """A ULog carries PX4's parameters: its THR_MDL_FAC is what the firmware applied, so it
    wins over the vehicle file's."""
    write_px4_csv(flight, _with_factor(0.4), tmp_path, "f", commands="motors")
    log = read_csv_folder(tmp_path)
    as_logged = Log(log.name, log.start_us, log.topics, {"THR_MDL_FAC": 0.4})
    got = prepare(as_logged, X450).cmd  # the vehicle file says 0
    want = prepare(log, _with_factor(0.4)).cmd
    np.testing.assert_array_equal(got, want)


def test_nan_in_actuator_motors_is_read_and_nan_elsewhere_refused(tmp_path, flight):
    write_px4_csv(flight, X450, tmp_path, "f", commands="motors")
    f = next(tmp_path.glob("*_actuator_motors_0.csv"))
    lines = f.read_text().splitlines()
    head = lines[0].split(",")
    row = lines[1].split(",")
    row[head.index("control[1]")] = "nan"
    f.write_text("\n".join([lines[0], ",".join(row), *lines[2:]]) + "\n")
    p = prepare(read_csv_folder(tmp_path), X450)
    assert p.cmd[0, 1] == 0.0 and np.isfinite(p.cmd).all()
    g = next(tmp_path.glob("*_vehicle_attitude_0.csv"))
    lines = g.read_text().splitlines()
    g.write_text("\n".join([lines[0], lines[1].rsplit(",", 1)[0] + ",nan", *lines[2:]]) + "\n")
    with pytest.raises(InputError, match="not finite"):
        read_csv_folder(tmp_path)


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
def test_a_ulogs_parameters_are_read():
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    from quadftc.replay import read_ulog

    name = "TestCase_1_2000000000"
    log = read_ulog(SHARED / name / f"{name}.ulg")
    assert isinstance(log.params["THR_MDL_FAC"], float)
    assert 0.0 <= log.params["THR_MDL_FAC"] <= 1.0


def _keep_rows(folder: Path, topic: str, rows: int) -> None:
    f = next(folder.glob(f"*_{topic}_0.csv"))
    lines = f.read_text().splitlines()
    f.write_text("\n".join(lines[:1 + rows]) + "\n")


@pytest.mark.parametrize("broken", ["actuator_outputs", "actuator_motors"])
def test_an_unusable_command_topic_gives_way_to_the_other(tmp_path, flight, broken):
    """A log whose second command topic holds one sample replays from the first; with both
    unusable the refusal names the first."""
    write_px4_csv(flight, X450, tmp_path, "f", commands="both")
    _keep_rows(tmp_path, broken, 1)
    log = read_csv_folder(tmp_path)
    assert broken not in log.topics
    other = next(t for t in ("actuator_outputs", "actuator_motors") if t != broken)
    assert prepare(log, X450).command_topic == other
    _keep_rows(tmp_path, other, 1)
    with pytest.raises(InputError, match="topic 'actuator_outputs' has 1 samples"):
        read_csv_folder(tmp_path)


def test_nan_is_read_in_actuator_motors_controls_only_not_its_timestamps(tmp_path, flight):
    write_px4_csv(flight, X450, tmp_path, "f", commands="motors")
    f = next(tmp_path.glob("*_actuator_motors_0.csv"))
    lines = f.read_text().splitlines()
    row = lines[2].split(",")
    row[lines[0].split(",").index("timestamp")] = "nan"
    f.write_text("\n".join([lines[0], lines[1], ",".join(row), *lines[3:]]) + "\n")
    with pytest.raises(InputError, match="actuator_motors_0.csv: holds a value that is not "
                                         "finite"):
        read_csv_folder(tmp_path)


def _move_outputs(folder: Path, to: int, idle: float | None) -> None:
    """The log's actuator_outputs moved to instance `to`; with idle, instance 0 becomes a bus
    whose outputs never change (IO's MAIN while the motors are on the FMU's AUX, say)."""
    src = folder / "f_actuator_outputs_0.csv"
    text = src.read_text()
    src.rename(folder / f"f_actuator_outputs_{to}.csv")
    if idle is not None:
        head, *rows = text.splitlines()
        cols = head.split(",")
        const = [r.split(",")[0] + "," + ",".join(f"{idle:g}" for _ in cols[1:]) for r in rows]
        src.write_text("\n".join([head, *const]) + "\n")


@pytest.mark.parametrize("to, idle", [(1, 900.0), (2, 0.0), (1, None)])
def test_the_motors_are_read_from_the_instance_whose_outputs_move(tmp_path, flight, to, idle):
    """PX4 publishes one actuator_outputs instance per output driver; the motors may be on
    instance 1 or 2 with instance 0 idle (or absent): the replay reads the one that moves,
    with the same commands and alarm as the log written on instance 0."""
    write_px4_csv(flight, X450, tmp_path / "a", "f", commands="outputs")
    write_px4_csv(flight, X450, tmp_path / "b", "f", commands="outputs")
    _move_outputs(tmp_path / "b", to, idle)
    a = replay(read_csv_folder(tmp_path / "a"), X450)
    b = replay(read_csv_folder(tmp_path / "b"), X450)
    assert (a.prepared.command_instance, b.prepared.command_instance) == (0, to)
    np.testing.assert_array_equal(b.prepared.cmd, a.prepared.cmd)
    assert (b.isolated_motor, b.detection_time_s) == (a.isolated_motor, a.detection_time_s)
    from quadftc.replay.logs import logs_in_folder

    assert logs_in_folder(tmp_path / "b") == [("f", tmp_path / "b")]


def test_outputs_that_never_move_give_way_to_actuator_motors_or_refuse_the_log(tmp_path,
                                                                             flight):
    write_px4_csv(flight, X450, tmp_path / "both", "f", commands="both")
    write_px4_csv(flight, X450, tmp_path / "one", "f", commands="outputs")
    for d in ("both", "one"):
        _move_outputs(tmp_path / d, 1, 900.0)
        (tmp_path / d / "f_actuator_outputs_1.csv").unlink()  # only the idle bus is left
    log = read_csv_folder(tmp_path / "both")
    assert "actuator_outputs" not in log.topics and "actuator_motors" in log.topics
    with pytest.raises(InputError, match=r"log 'f': topic 'actuator_outputs': output\[0\], "
                                         r"output\[1\], output\[2\], output\[3\] never change"):
        read_csv_folder(tmp_path / "one")
    # another topic is read from instance 0 only: on instance 1 alone it is missing
    att = tmp_path / "both" / "f_vehicle_attitude_0.csv"
    att.rename(att.with_name("f_vehicle_attitude_1.csv"))
    with pytest.raises(InputError, match="topic 'vehicle_attitude' is missing"):
        read_csv_folder(tmp_path / "both")


def test_the_instance_rule_picks_the_largest_spread_and_the_lowest_on_a_tie():
    from quadftc.replay.logs import motor_instance

    def pick(by_id):
        return motor_instance("actuator_outputs", by_id)[0]

    def inst(*rng):
        t = np.arange(3)
        return {"timestamp": t, **{f"output[{i}]": np.array([1000.0, 1000.0 + r, 1000.0])
                                   for i, r in enumerate(rng)}}

    assert pick({0: inst(0, 0, 0, 0), 1: inst(5, 5, 5, 5), 2: inst(1, 1, 1, 1)}) == 1
    assert pick({2: inst(3, 0, 0, 0), 1: inst(0, 0, 0, 3)}) == 1
    assert pick({0: {"timestamp": np.arange(3)}, 1: inst(0, 0, 0, 0)}) == 1  # a field missing
    servos = {"timestamp": np.arange(3), **{f"output[{i}]": np.full(3, 2000.0) for i in range(4)}}
    assert pick({0: servos, 1: inst(5, 5, 5, 5)}) == 1  # ranges
    one = {"timestamp": np.arange(1), **{f"output[{i}]": np.array([1500.0]) for i in range(4)}}
    assert pick({0: one, 1: servos}) == 1  # one sample: no range
    holed = inst(9, 9, 9, 9)
    holed["output[0]"][0] = np.nan  # a gap in the samples: the range of the finite ones
    assert pick({0: holed, 1: inst(5, 5, 5, 5)}) == 0
    assert pick({0: inst(1, 1, 1, 1), 1: holed}) == 1


def _ulog_on_instance(src: Path, dst: Path, idle: float, moving: bool) -> None:
    """src's actuator_outputs written as PX4 writes two output drivers: instance 0 with every
    output at `idle`, and (if moving) the original samples as instance 1 under a new message
    id. ULog records: uint16 size, uint8 type, payload; 'A' adds a logged message (uint8
    multi_id, uint16 msg_id, name), 'D' holds one sample (uint16 msg_id, the struct)."""
    import struct

    import ulog_edit

    data = src.read_bytes()
    out, ids = [data[:16]], set()
    records = ulog_edit.records(data)
    fmt_off = ulog_edit.outputs_offset(records)
    for kind, body in records:
        if kind == "A":
            ids.add(struct.unpack_from("<H", body, 1)[0])
    new_id, old_id = max(ids) + 1, None
    rec = ulog_edit.record
    for kind, body in records:
        out.append(rec(kind, body))
        if kind == "A" and body[3:] == b"actuator_outputs" and body[0] == 0:
            old_id = struct.unpack_from("<H", body, 1)[0]
            if moving:
                out.append(rec("A", struct.pack("<BH", 1, new_id) + b"actuator_outputs"))
        elif kind == "D" and old_id is not None and struct.unpack_from("<H", body)[0] == old_id:
            assert len(body) >= 2 + fmt_off + 64  # float[16] output
            idle_body = (body[:2 + fmt_off] + struct.pack("<16f", *[idle] * 16)
                         + body[2 + fmt_off + 64:])
            out[-1] = rec("D", idle_body)
            if moving:
                out.append(rec("D", struct.pack("<H", new_id) + body[2:]))
    dst.write_bytes(b"".join(out))


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
def test_a_ulog_with_its_motors_on_instance_1_replays_as_the_original(tmp_path):
    """A RflyMAD log rewritten with an idle instance 0 (the IO board's MAIN bus, say) and its
    motors on instance 1: read from the ULog, the same commands and alarm as the original;
    with only the idle instance, refused."""
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    from quadftc.replay import read_ulog

    name = "TestCase_1_1000000000"
    src = SHARED / name / f"{name}.ulg"
    _ulog_on_instance(src, tmp_path / "two.ulg", 900.0, moving=True)
    _ulog_on_instance(src, tmp_path / "idle.ulg", 900.0, moving=False)
    a, b = read_ulog(src), read_ulog(tmp_path / "two.ulg")
    assert (a.instances, b.instances) == ({"actuator_outputs": 0}, {"actuator_outputs": 1})
    ra, rb = replay(a, X450), replay(b, X450)
    np.testing.assert_array_equal(rb.prepared.cmd, ra.prepared.cmd)
    assert (rb.detection_time_s, rb.isolated_motor) == (ra.detection_time_s, ra.isolated_motor)
    assert rb.prepared.command_instance == 1
    with pytest.raises(InputError, match="output\\[0\\].*never change"):
        read_ulog(tmp_path / "idle.ulg")
