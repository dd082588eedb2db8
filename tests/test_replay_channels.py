"""Which actuator_outputs channels carry motors 1-4: PX4's output-function parameters
(<PREFIX>_FUNCn = 100 + k for Motor k), its older MOT_ORDERING, or the user's
--motor-channels; a log whose motors sit elsewhere than output[0..3] replays as the original."""

import struct
from pathlib import Path

import numpy as np
import pytest
from test_replay_motors import SHARED, X450, _flight
from ulog_edit import outputs_offset, record, records

from quadftc import InputError, simulate
from quadftc.replay import read_csv_folder, replay
from quadftc.replay.channels import (
    BETAFLIGHT,
    IDENTITY,
    Channels,
    airframe_problem,
    motor_channels,
    parse_channels,
)
from quadftc.replay.core import prepare
from quadftc.replay.export import write_px4_csv


def _funcs(prefix: str, funcs: dict[int, int]) -> dict[str, float]:
    """{channel (1-based): function} as PX4's parameters."""
    return {f"{prefix}_FUNC{n}": float(f) for n, f in funcs.items()}


def test_the_channel_map_of_each_parameter_rule():
    assert motor_channels({}) == [IDENTITY]
    assert motor_channels({"MOT_ORDERING": 0.0}) == [IDENTITY]
    # PX4's reorderOutputs: output 0 = motor 4, outputs 1-3 = motors 1-3
    assert motor_channels({"MOT_ORDERING": 1.0}) == [Channels((1, 2, 3, 0), "MOT_ORDERING = 1 "
                                                              "(Betaflight order)")]
    main = _funcs("PWM_MAIN", {1: 101, 2: 102, 3: 103, 4: 104, 5: 0, 6: 201})  # 201: a servo
    assert motor_channels(main) == [Channels((0, 1, 2, 3), "PWM_MAIN_FUNCn")]
    assert motor_channels({**main, "PWM_MAIN_FUNC9": 113.0}) == motor_channels(main)  # no motor
    aux = _funcs("PWM_AUX", {5: 103, 6: 104, 7: 101, 8: 102})
    assert motor_channels(aux) == [Channels((6, 7, 4, 5), "PWM_AUX_FUNCn")]
    # function-mapped outputs are not reordered; a static mixer (1.13, SYS_CTRL_ALLOC 0) is
    assert motor_channels({**aux, "MOT_ORDERING": 1.0})[0].channels == (6, 7, 4, 5)
    assert motor_channels({**aux, "MOT_ORDERING": 1.0, "SYS_CTRL_ALLOC": 0.0})[0].channels \
        == BETAFLIGHT
    assert motor_channels({**aux, "SYS_CTRL_ALLOC": 1.0})[0].channels == (6, 7, 4, 5)
    both = motor_channels({**aux, **_funcs("UAVCAN_EC", {1: 102, 2: 101, 3: 104, 4: 103})})
    assert [c.channels for c in both] == [(6, 7, 4, 5), (1, 0, 3, 2)]
    # a value that is no motor function, a channel past 16, a name that is no _FUNCn: ignored
    assert motor_channels({**main, "PWM_MAIN_FUNC2": 101.5, "PWM_MAIN_FUNC17": 102.0,
                           "PWM_MAIN_FUNCX": 102.0}) == (
        "no output driver carries motors 1-4 (PWM_MAIN_FUNCn: motor(s) 1, 3, 4)")


@pytest.mark.parametrize("params, needle", [
    (_funcs("PWM_MAIN", {1: 101, 2: 102, 3: 103, 4: 104, 5: 105}),
     "parameter PWM_MAIN_FUNC5 = 105 (Motor 5): quadftc replays 4 motors"),
    (_funcs("PWM_MAIN", {1: 101, 2: 102, 3: 103, 4: 104, 8: 112}),
     "parameter PWM_MAIN_FUNC8 = 112 (Motor 12): quadftc replays 4 motors"),
    (_funcs("PWM_MAIN", {1: 101, 2: 102, 3: 103, 4: 104, 6: 102}),
     "parameters PWM_MAIN_FUNC2 and PWM_MAIN_FUNC6 both drive Motor 2"),
    ({**_funcs("PWM_MAIN", {1: 101, 2: 102}), **_funcs("PWM_AUX", {1: 103, 2: 104})},
     "no output driver carries motors 1-4 (PWM_AUX_FUNCn: motor(s) 3, 4; PWM_MAIN_FUNCn: "
     "motor(s) 1, 2)"),
])
def test_a_map_that_cannot_be_replayed_says_why(params, needle):
    assert motor_channels(params) == needle


def test_an_airframe_that_is_not_a_quadrotor_is_named():
    assert airframe_problem({}) is None
    assert airframe_problem({"MAV_TYPE": 2.0, "CA_ROTOR_COUNT": 4.0}) is None
    assert airframe_problem({"MAV_TYPE": 20.0}) is None  # a quad tailsitter
    assert airframe_problem({"MAV_TYPE": 13.0}) == ("parameter MAV_TYPE = 13 (hexarotor): "
                                                    "quadftc replays quadrotors")
    assert airframe_problem({"MAV_TYPE": 2.0, "CA_ROTOR_COUNT": 6.0}) == (
        "parameter CA_ROTOR_COUNT = 6: quadftc replays 4 rotors")
    assert airframe_problem({"MAV_TYPE": 14.0, "CA_ROTOR_COUNT": 4.0}).startswith(
        "parameter MAV_TYPE = 14 (octorotor)")


def test_user_channels_are_parsed_1_based():
    assert parse_channels("5, 6,7,8") == Channels((4, 5, 6, 7), "--motor-channels 5, 6,7,8")
    for bad in ("1,2,3", "1,2,3,4,5", "0,1,2,3", "1,2,3,17", "1,1,2,3", "1,2,3,x", ""):
        with pytest.raises(InputError, match="--motor-channels"):
            parse_channels(bad)


def test_the_first_of_two_maps_that_move_alike_is_picked():
    """Two output drivers both mapping motors 1-4 (PWM and UAVCAN ESCs, say), each on an
    instance: the pair that moves the most; on a tie, the lowest instance, then the first map."""
    from quadftc.replay.logs import motor_instance

    t = np.arange(3)

    def moving(chans, r):
        return {"timestamp": t, **{f"output[{c}]": np.array([1000.0, 1000.0 + r, 1000.0])
                                   for c in chans}}

    low, high = Channels((0, 1, 2, 3), "A"), Channels((4, 5, 6, 7), "B")
    same = {0: moving(range(8), 5.0)}
    assert motor_instance("actuator_outputs", same, (low, high)) == (0, low)
    assert motor_instance("actuator_outputs", same, (high, low)) == (0, high)
    two = {0: moving(range(4), 5.0), 1: moving(range(4, 8), 6.0)}
    assert motor_instance("actuator_outputs", two, (low, high)) == (1, high)
    assert motor_instance("actuator_outputs", {1: same[0], 0: same[0]}, (low,)) == (0, low)


@pytest.fixture(scope="module")
def flight():
    return simulate(_flight())


def _rewire(folder: Path, channels: tuple[int, ...], idle: float = 900.0) -> None:
    """The folder's actuator_outputs rewritten with motor k on output[channels[k]] of 8, the
    other outputs at idle (servos or unused channels)."""
    f = folder / "f_actuator_outputs_0.csv"
    head, *rows = f.read_text().splitlines()
    cols = head.split(",")
    motor = [cols.index(f"output[{k}]") for k in range(4)]
    keep = [j for j, c in enumerate(cols) if not c.startswith("output[")]
    out = [",".join([cols[j] for j in keep] + [f"output[{i}]" for i in range(8)])]
    for r in rows:
        v = r.split(",")
        outs = [f"{idle:g}"] * 8
        for k, c in enumerate(channels):
            outs[c] = v[motor[k]]
        out.append(",".join([v[j] for j in keep] + outs))
    f.write_text("\n".join(out) + "\n")


@pytest.mark.parametrize("channels", [(4, 5, 6, 7), (1, 2, 3, 0), (3, 2, 1, 0)])
def test_motors_on_other_channels_replay_as_the_original(tmp_path, flight, channels):
    """Motors moved to other channels replay, on the right map, to the same commands and
    alarm as the log on output[0..3]; read on output[0..3], each rotor gets another's command
    (or the log is refused where output[0..3] never move)."""
    write_px4_csv(flight, X450, tmp_path / "a", "f", commands="outputs")
    write_px4_csv(flight, X450, tmp_path / "b", "f", commands="outputs")
    _rewire(tmp_path / "b", channels)
    a = replay(read_csv_folder(tmp_path / "a"), X450)
    user = Channels(channels, "test")
    b = replay(read_csv_folder(tmp_path / "b", channels=user), X450)
    np.testing.assert_array_equal(b.prepared.cmd, a.prepared.cmd)
    assert (b.isolated_motor, b.detection_time_s) == (a.isolated_motor, a.detection_time_s)
    assert a.isolated_motor == 3  # the motor the flight lost
    assert b.prepared.motor_channels == tuple(c + 1 for c in channels)
    assert a.prepared.motor_channels == (1, 2, 3, 4)
    if channels == (4, 5, 6, 7):  # output[0..3] idle: refused, naming them
        with pytest.raises(InputError, match=r"output\[0\].*never change"):
            read_csv_folder(tmp_path / "b")
    else:
        wrong = prepare(read_csv_folder(tmp_path / "b"), X450)  # each rotor another's command
        assert np.abs(wrong.cmd - a.prepared.cmd).max() > 100.0


def _ulog_rewired(src: Path, dst: Path, channels: tuple[int, ...],
                  params: dict[str, int]) -> None:
    """src with motor k's output on output[channels[k]] (the other 12 outputs at 900) and
    int32 parameters added to its definitions (before the first subscription)."""
    data = src.read_bytes()
    recs = records(data)
    off, out_id = outputs_offset(recs), None
    out, added = [data[:16]], False
    for kind, body in recs:
        if kind == "A" and not added:
            for key, val in params.items():
                k = f"int32_t {key}".encode()
                out.append(record("P", bytes([len(k)]) + k + struct.pack("<i", val)))
            added = True
        if kind == "A" and body[3:] == b"actuator_outputs":
            out_id = struct.unpack_from("<H", body, 1)[0]
        if kind == "D" and out_id is not None and struct.unpack_from("<H", body)[0] == out_id:
            old = struct.unpack_from("<16f", body, 2 + off)
            new = [900.0] * 16
            for k, c in enumerate(channels):
                new[c] = old[k]
            out.append(record(kind, body[:2 + off] + struct.pack("<16f", *new)
                            + body[2 + off + 64:]))
            continue
        out.append(record(kind, body))
    dst.write_bytes(b"".join(out))


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared RflyMAD logs not found at {SHARED}")
@pytest.mark.parametrize("channels, params, source", [
    ((9, 8, 11, 10), {"PWM_AUX_FUNC10": 101, "PWM_AUX_FUNC9": 102, "PWM_AUX_FUNC12": 103,
                      "PWM_AUX_FUNC11": 104, "PWM_MAIN_FUNC1": 201}, "PWM_AUX_FUNCn"),
    ((1, 2, 3, 0), {"MOT_ORDERING": 1}, "MOT_ORDERING = 1 (Betaflight order)"),
])
def test_a_ulog_whose_parameters_move_the_motors_replays_as_the_original(tmp_path, channels,
                                                                          params, source):
    """A RflyMAD log rewritten as a vehicle whose motors sit on other outputs, with the
    parameters that say so: read from the ULog, the same commands and alarm as the original;
    the same outputs without those parameters put the lost rotor's estimate on another motor
    or are refused."""
    pytest.importorskip("pyulog", reason="the 'logs' extra (pyulog) is not installed")
    from quadftc.replay import read_ulog

    name = "TestCase_1_2000000000"
    src = SHARED / name / f"{name}.ulg"
    _ulog_rewired(src, tmp_path / "moved.ulg", channels, params)
    _ulog_rewired(src, tmp_path / "bare.ulg", channels, {})
    _ulog_rewired(src, tmp_path / "hex.ulg", channels, {**params, "MAV_TYPE": 13})
    with pytest.raises(InputError, match="log 'hex.ulg': parameter MAV_TYPE = 13 \\(hexarotor\\)"):
        read_ulog(tmp_path / "hex.ulg")
    a, b = read_ulog(src), read_ulog(tmp_path / "moved.ulg")
    assert (a.channels, b.channels) == (IDENTITY, Channels(channels, source))
    ra, rb = replay(a, X450), replay(b, X450)
    np.testing.assert_array_equal(rb.prepared.cmd, ra.prepared.cmd)
    assert (rb.detection_time_s, rb.isolated_motor) == (ra.detection_time_s, ra.isolated_motor)
    assert ra.isolated_motor == 1  # RflyMAD's label
    user = read_ulog(tmp_path / "bare.ulg", Channels(channels, "user"))  # --motor-channels
    np.testing.assert_array_equal(prepare(user, X450).cmd, ra.prepared.cmd)
    if "MOT_ORDERING" in params:
        # the alarm (the gyro's signature) stands, the lost rotor's estimate moves to another
        bare = replay(read_ulog(tmp_path / "bare.ulg"), X450).estimated_effectiveness
        assert int(np.argmin(ra.estimated_effectiveness)) == 0 and int(np.argmin(bare)) != 0
    else:
        with pytest.raises(InputError, match="never change"):
            read_ulog(tmp_path / "bare.ulg")


def test_an_unreadable_map_gives_way_to_actuator_motors_or_refuses_the_log(tmp_path, flight):
    """Parameters that put motors 1-4 on no single output driver: actuator_outputs is dropped
    for actuator_motors where the log has it; without it the log is refused, saying why."""
    from quadftc.replay.logs import _check

    write_px4_csv(flight, X450, tmp_path, "f", commands="both")
    log = read_csv_folder(tmp_path)
    why = motor_channels({**_funcs("PWM_MAIN", {1: 101, 2: 102}),
                          **_funcs("PWM_AUX", {1: 103, 2: 104})})
    assert isinstance(why, str)
    topics = dict(log.topics)
    _check(topics, "log 'f'", why)
    assert "actuator_outputs" not in topics and "actuator_motors" in topics
    del topics["actuator_motors"]
    topics["actuator_outputs"] = log.topics["actuator_outputs"]
    with pytest.raises(InputError, match="log 'f': topic 'actuator_outputs': no output driver "
                                         "carries motors 1-4"):
        _check(topics, "log 'f'", why)


def test_quadftc_replay_reads_the_users_channels(tmp_path, flight, capsys):
    """quadftc replay --motor-channels on a log whose motors are on output[4..7]: the alarm
    of the original log, and metrics.json names the map; without it, refused by name."""
    import json

    from quadftc.cli import main

    write_px4_csv(flight, X450, tmp_path / "a", "f", commands="outputs")
    write_px4_csv(flight, X450, tmp_path / "b", "f", commands="outputs")
    _rewire(tmp_path / "b", (4, 5, 6, 7))
    for d in ("a", "b"):
        extra = ["--motor-channels", "5,6,7,8"] if d == "b" else []
        assert main(["replay", str(tmp_path / d), "--out", str(tmp_path / f"out_{d}"),
                     "--no-figures", *extra]) == 0
    ma, mb = (json.loads((tmp_path / f"out_{d}" / "f" / "metrics.json").read_text())
              for d in ("a", "b"))
    assert (mb["motor_channels"], mb["motor_channels_from"]) == ([5, 6, 7, 8],
                                                                 "--motor-channels 5,6,7,8")
    assert (mb["isolated_motor"], mb["detection_time_s"]) == (ma["isolated_motor"],
                                                              ma["detection_time_s"])
    assert "| actuator_outputs 0: 5, 6, 7, 8 |" in (tmp_path / "out_b" / "REPLAY.md").read_text()
    capsys.readouterr()
    assert main(["replay", str(tmp_path / "b"), "--out", str(tmp_path / "out_c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "never change" in err[0] and not (tmp_path / "out_c").exists()
