"""A replay's outputs on hand-made replays whose answers are known: metrics.json's
definitions, the folder summary, table.csv, the series CSV, the figures, the labels file."""

import math

import numpy as np
import pytest

from quadftc._schema import InputError
from quadftc.fdi.detection import DetectorConfig
from quadftc.replay.core import Prepared, Replay
from quadftc.replay.report import (
    MAX_LABELS,
    SERIES_COLUMNS,
    Label,
    effectiveness_figure,
    figures,
    metrics,
    read_labels,
    residual_figure,
    summary,
    write_series,
    write_table,
)

N = 11  # samples, 0.1 s apart; airborne from sample 2 to 8


def fake(detected_at: float | None = 0.55, motor: int | None = 3, kind: str = "rate",
         noise: float = 0.004) -> Replay:
    t = np.arange(N) * 0.1
    series = np.zeros((N, 10))
    series[:, 0] = t
    series[:, 1:4] = np.arange(3 * N).reshape(N, 3) * 0.5  # p', q', r' residuals
    series[:, 4:8] = 0.01 * np.arange(4)  # lost fractions of motors 1-4
    series[6:, 4 + 2] = 0.9  # motor 3 lost from 0.6 s
    series[:, 8:10] = 0.25
    air = np.zeros(N, bool)
    air[2:9] = True
    p = Prepared(t=t, y=np.zeros((N, 6)), cmd=np.full((N, 4), 900.0), airborne=air,
                 active=air & (t >= 0.3), dt=0.1, gyro_noise_rad_s=noise,
                 command_topic="actuator_motors", command_instance=2)
    det = DetectorConfig(kind=kind, loss_threshold=0.3)
    return Replay(p, det, series, detected_at is not None, detected_at, motor,
                  [1.0, 0.99, 0.1, 0.97])


def test_metrics_of_an_alarm_after_the_labelled_fault():
    m = metrics(fake(), Label("a", 0.5, 3))
    assert m == {"detector": "rate", "loss_threshold": 0.3, "grid_dt_s": 0.1,
                 "gyro_noise_rad_s": 0.004, "command_topic": "actuator_motors",
                 "command_instance": 2, "motor_channels": None, "motor_channels_from": None,
                 "log_damaged": False, "lift_over_weight": None, "detected": True,
                 "detection_time_s": 0.55,
                 "isolated_motor": 3, "estimated_effectiveness": [1.0, 0.99, 0.1, 0.97],
                 "airborne_s": pytest.approx(0.7), "fault_time_s": 0.5, "fault_motor": 3,
                 "false_alarm": False, "detection_delay_s": pytest.approx(0.05),
                 "isolation_correct": True}
    assert metrics(fake(motor=2), Label("a", 0.5, 3))["isolation_correct"] is False
    # An alarm at the labelled instant is on time, not false.
    at = metrics(fake(detected_at=0.5), Label("a", 0.5, 3))
    assert at["false_alarm"] is False and at["detection_delay_s"] == 0.0


def test_metrics_of_a_false_alarm_a_miss_and_an_unlabelled_log():
    early = metrics(fake(detected_at=0.4), Label("a", 0.5, 3))
    assert early["false_alarm"] is True
    assert early["detection_delay_s"] is None and early["isolation_correct"] is None
    miss = metrics(fake(detected_at=None, motor=None), Label("a", 0.5, 3))
    assert miss["detected"] is False and miss["false_alarm"] is False
    assert miss["detection_delay_s"] is None and miss["isolation_correct"] is None
    assert miss["detection_time_s"] is None
    bare = metrics(fake(kind="paper", noise=math.nan), None)
    assert bare["false_alarm"] is None and "fault_time_s" not in bare
    assert "detection_delay_s" not in bare and "isolation_correct" not in bare
    assert bare["loss_threshold"] is None and bare["gyro_noise_rad_s"] is None
    assert bare["detector"] == "paper"


def test_folder_summary_of_hand_made_rows():
    rows = [dict(detected=True, false_alarm=False, detection_delay_s=d, isolation_correct=ok,
                 airborne_s=900.0, fault_time_s=0.5)
            for d, ok in ((0.01, True), (0.02, True), (0.05, False))]
    rows.append(dict(detected=True, false_alarm=True, detection_delay_s=None,
                     isolation_correct=None, airborne_s=900.0, fault_time_s=0.5))
    rows.append(dict(detected=False, false_alarm=False, detection_delay_s=None,
                     isolation_correct=None, airborne_s=0.0, fault_time_s=0.5))
    s = summary(rows, labelled=True)
    assert s == {"logs": 5, "detected": 4, "airborne_h": 1.0, "labelled_logs": 5,
                 "false_alarms": 1,
                 "false_alarms_per_flight_hour": 1.0,
                 "detection_delay_s": {"p50": 0.02, "p95": pytest.approx(0.047),
                                       "max": 0.05},
                 "isolation_rate": pytest.approx(2 / 3)}
    assert summary(rows, labelled=False) == {"logs": 5, "detected": 4, "airborne_h": 1.0}
    half = summary([dict(r, airborne_s=r["airborne_s"] / 2) for r in rows], labelled=True)
    assert half["airborne_h"] == 0.5 and half["false_alarms_per_flight_hour"] == 2.0
    none = summary([dict(detected=False, false_alarm=False, detection_delay_s=None,
                         isolation_correct=None, airborne_s=0.0, fault_time_s=0.5)],
                   labelled=True)
    assert none["false_alarms_per_flight_hour"] is None
    assert none["detection_delay_s"] is None and none["isolation_rate"] is None


def test_replay_md_names_each_logs_command_topic_instance_and_channels():
    from quadftc.replay.report import markdown

    m = dict(metrics(fake(), None), log="a")  # actuator_motors, instance 2: no channels
    row = next(line for line in markdown([m], None, "x450", "rate").splitlines()
               if line.startswith("| `a`"))
    assert row == "| `a` | 0.7 | 0.550 | 3 | 1.00 / 0.99 / 0.10 / 0.97 | actuator_motors 2 |"
    m2 = dict(m, command_topic="actuator_outputs", command_instance=1,
              motor_channels=[10, 9, 12, 11])
    assert markdown([m2], None, "x450", "rate").splitlines()[-1].endswith(
        "| actuator_outputs 1: 10, 9, 12, 11 |")


def test_table_csv_is_exactly_one_row_per_log_with_blank_unknowns(tmp_path):
    a = dict(metrics(fake(), Label("a", 0.5, 3)), log="a")
    b = dict(metrics(fake(detected_at=None, motor=None), None), log="b", log_damaged=True)
    write_table([a, b], tmp_path / "table.csv")
    air, delay = repr(a["airborne_s"]), repr(a["detection_delay_s"])
    assert (tmp_path / "table.csv").read_text().splitlines() == [
        "log,detected,detection_time_s,isolated_motor,false_alarm,fault_time_s,fault_motor,"
        "detection_delay_s,isolation_correct,airborne_s,effectiveness1,effectiveness2,"
        "effectiveness3,effectiveness4,log_damaged",
        f"a,True,0.55,3,False,0.5,3,{delay},True,{air},1.0,0.99,0.1,0.97,False",
        f"b,False,,,,,,,,{air},1.0,0.99,0.1,0.97,True"]


def test_series_csv_has_the_documented_columns_and_values(tmp_path):
    rp = fake()
    write_series(rp, tmp_path / "s.csv")
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert lines[0] == ",".join(SERIES_COLUMNS) and len(lines) == N + 1
    data = np.loadtxt(tmp_path / "s.csv", delimiter=",", skiprows=1)
    assert data.shape == (N, len(SERIES_COLUMNS))
    assert np.allclose(data[:, :10], rp.series, rtol=1e-8, atol=0.0)  # %.9g: 9 digits
    assert np.all(data[:, 10:14] == 900.0)
    assert list(data[:, 14]) == [0, 0, 1, 1, 1, 1, 1, 1, 1, 0, 0]  # airborne
    assert list(data[:, 15]) == [0, 0, 0, 1, 1, 1, 1, 1, 1, 0, 0]  # active
    assert lines[2].split(",")[1] == "1.5"  # %.9g: no trailing zeros
    rp.series[0, 1] = 1.25e-12
    write_series(rp, tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().splitlines()[1].split(",")[1] == "1.25e-12"


def test_residual_figure_shows_the_series_threshold_alarm_fault_and_airborne_span():
    rp = fake()
    fig = residual_figure(rp, "title t", Label("a", 0.5, 3))
    top, bottom = fig.axes
    lines = top.get_lines()
    assert [ln.get_label() for ln in lines[:5]] == [
        "motor 1", "motor 2", "motor 3", "motor 4", "threshold"]
    for k in range(4):
        assert np.array_equal(lines[k].get_ydata(), rp.series[:, 4 + k])
        assert np.array_equal(lines[k].get_xdata(), rp.series[:, 0])
    assert list(lines[4].get_ydata()) == [0.3, 0.3]
    alarm, fault = lines[5], lines[6]
    assert list(alarm.get_xdata()) == [0.55, 0.55] and alarm.get_color() == "r"
    assert list(fault.get_xdata()) == [0.5, 0.5] and fault.get_color() == "g"
    assert [ln.get_label() for ln in bottom.get_lines()[:3]] == [
        "p' residual", "q' residual", "r' residual"]
    for k in range(3):
        assert np.array_equal(bottom.get_lines()[k].get_ydata(), rp.series[:, 1 + k])
        assert np.array_equal(bottom.get_lines()[k].get_xdata(), rp.series[:, 0])
    assert top.get_shared_x_axes().joined(top, bottom)
    span = top.patches[0]  # axvspan: one rectangle over the airborne samples
    assert span.get_x() == pytest.approx(0.2)
    assert span.get_x() + span.get_width() == pytest.approx(0.8)
    assert top.get_ylim() == (-0.5, 1.5) and fig.get_suptitle() == "title t"
    assert top.get_ylabel() == "estimated lost fraction"
    assert bottom.get_ylabel() == "rate residual [rad/s^2]"
    assert bottom.get_xlabel() == "time since the log's start [s]"
    assert [t.get_text() for t in top.get_legend().get_texts()][-1] == "threshold"
    # The paper's detector has no threshold line; no alarm, no label: no vertical lines.
    quiet = residual_figure(fake(detected_at=None, kind="paper"), "q", None).axes[0]
    assert len(quiet.get_lines()) == 4


def test_effectiveness_figure_plots_one_minus_the_lost_fraction_clipped():
    rp = fake()
    rp.series[0, 4] = 3.0  # wild estimates are shown at the clips, -0.5 and 1.5
    rp.series[1, 4] = -3.0
    ax = effectiveness_figure(rp).axes[0]
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["motor 1", "motor 2", "motor 3", "motor 4"]
    assert lines[0].get_ydata()[0] == -0.5 and lines[0].get_ydata()[1] == 1.5
    assert np.array_equal(lines[0].get_xdata(), rp.series[:, 0])
    assert np.allclose(lines[2].get_ydata()[6:], 0.1)
    assert ax.get_ylabel() == "estimated effectiveness"
    assert ax.get_xlabel() == "time since the log's start [s]"


def test_figures_writes_both_pngs(tmp_path):
    figures(fake(), tmp_path, "t", None)
    for name in ("residuals.png", "effectiveness.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_labels_file_rows_and_each_error_in_full(tmp_path):
    f = tmp_path / "lab.csv"
    f.write_text("log,fault_time_s,motor,type\n a ,1.5,2,off\nb,-3,4,\n")
    assert read_labels(f) == {"a": Label("a", 1.5, 2, "off"), "b": Label("b", -3.0, 4, None)}
    cases = {
        "log,fault_time_s,motor\nf,abc,1\n":
            "labels file 'lab.csv' line 2: fault_time_s 'abc' is not a number",
        "log,fault_time_s,motor\nf,1.0,5\n": "labels file 'lab.csv' line 2: motor '5' must be 1-4",
        "log,fault_time_s,motor\nf,1e8,1\n":
            "labels file 'lab.csv' line 2: fault_time_s '1e8' is out of range",
        "log,fault_time_s,motor\nf,1,1\n \t,2,2\n": "labels file 'lab.csv' line 3: log is empty",
        "log,fault_time_s,motor\nf,1,1\nf,2,2\n":
            "labels file 'lab.csv' line 3: log 'f' is labelled twice",
        "log,time,motor\nf,1,1\n": f"labels file {str(f)!r}: the header must be "
                                   "log,fault_time_s,motor (and optionally type)",
        "": f"labels file {str(f)!r}: the header must be log,fault_time_s,motor "
            "(and optionally type)"}
    for text, message in cases.items():
        f.write_text(text)
        with pytest.raises(InputError) as e:
            read_labels(f)
        assert str(e.value) == message
    for text in ("log,fault_time_s,motor\nf,0,0\n", "log,fault_time_s,motor\nf,0,\n"):
        f.write_text(text)
        with pytest.raises(InputError, match="must be 1-4"):
            read_labels(f)
    f.write_text("log,fault_time_s,motor\nf,1e7,1\ng,-1e7,4\n")  # the range's ends
    assert read_labels(f)["f"].fault_time_s == 1e7
    f.write_text("log,fault_time_s,motor\nf,10000000.5,1\n")
    with pytest.raises(InputError, match="out of range"):
        read_labels(f)
    f.write_text("log,fault_time_s,motor\n" + "".join(f"x{i},1,1\n" for i in range(MAX_LABELS)))
    assert len(read_labels(f)) == MAX_LABELS
    f.write_text("log,fault_time_s,motor\n" + "x,1,1\n" * (MAX_LABELS + 1))
    with pytest.raises(InputError) as e:
        read_labels(f)
    assert str(e.value) == f"labels file {str(f)!r}: {MAX_LABELS + 1} rows (at most {MAX_LABELS})"
    with pytest.raises(InputError) as e:
        read_labels(tmp_path / "none.csv")
    assert str(e.value) == f"labels file {str(tmp_path / 'none.csv')!r} does not exist"
    f.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(InputError) as e:
        read_labels(f)
    assert str(e.value) == f"labels file {str(f)!r} cannot be read (UnicodeDecodeError)"
