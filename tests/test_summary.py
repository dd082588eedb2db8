"""Campaign statistics on a hand-made table whose answers are known."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from quadftc.studies.summary import pair_stats, summarise, type_stats, write_summary


def row(**kw):
    base = dict(pair="p", vehicle="v", path="paper", sweep=False, healthy=True, detected=False,
                false_alarm=False, crashed=False, sim_time_s=50.0, detection_delay_s=np.nan,
                isolated_motor=np.nan, fault_motor=np.nan, fault_type=None,
                rmse_post_fault_m=np.nan, max_error_post_fault_m=np.nan,
                steady_spin_rate_rad_s=np.nan, max_spin_rate_post_fault_rad_s=np.nan,
                threshold_rad=0.02, persistence=1, confirm_loss=0.0)
    base.update(kw)
    return base


def table():
    rows = [row() for _ in range(70)]  # 72 healthy flights of 50 s = 1 flight hour
    rows += [row(detected=True, false_alarm=True), row(detected=True, false_alarm=True)]
    delays = [0.020, 0.022, 0.024, 0.030, 0.050]
    for i, d in enumerate(delays):  # five faulty flights, one isolated wrongly, one lost
        rows.append(row(healthy=False, detected=True, detection_delay_s=d, fault_motor=1 + i % 4,
                        isolated_motor=(1 + i % 4) if i != 3 else 2, fault_type="off",
                        crashed=(i == 4), rmse_post_fault_m=[0.05, 0.07, 0.09, 0.11, np.nan][i],
                        max_error_post_fault_m=0.4, steady_spin_rate_rad_s=-25.0 + i,
                        max_spin_rate_post_fault_rad_s=30.0 + i))
    rows.append(row(healthy=False, fault_motor=2, fault_type="stuck"))  # missed
    rows.append(row(healthy=False, detected=True, false_alarm=True, fault_motor=3,
                    fault_type="stuck"))  # alarm before its fault
    return pd.DataFrame(rows)


def test_pair_statistics():
    s = pair_stats(table())
    assert s["healthy_flights"] == 72 and s["healthy_flight_hours"] == pytest.approx(1.0)
    assert s["false_alarms_healthy"] == 2 and s["false_alarms_per_flight_hour"] == 2.0
    assert s["false_alarms_before_fault"] == 1
    assert s["faulty_flights"] == 7 and s["missed_detections"] == 1
    assert s["missed_detection_rate"] == pytest.approx(1 / 7)
    assert s["detection_delay_p50_s"] == pytest.approx(0.024)
    assert s["detection_delay_p95_s"] == pytest.approx(np.quantile([0.02, 0.022, 0.024, 0.03, 0.05],
                                                                   0.95))
    assert s["detection_delay_max_s"] == 0.05
    assert s["detection_rate"] == pytest.approx(5 / 7)
    assert s["isolation_accuracy"] == pytest.approx(4 / 5)
    assert s["survival_rate"] == pytest.approx(6 / 7)
    assert s["post_fault_rmse_p50_m"] == pytest.approx(0.08)  # survivors 0.05, 0.07, 0.09, 0.11
    assert s["steady_spin_p50_rad_s"] == pytest.approx(23.5)  # |-25, -24, -23, -22|
    assert s["max_spin_rad_s"] == 33.0
    c = s["isolation_confusion"]
    assert c["4"] == {"false alarm": 0, "none": 0, "1": 0, "2": 1, "3": 0, "4": 0}
    assert c["2"]["none"] == 1 and c["3"]["false alarm"] == 1 and c["1"]["1"] == 2  # i = 0, 4


def test_by_fault_type():
    t = type_stats(table())
    assert t["off"]["flights"] == 5 and t["off"]["detection_rate"] == 1.0
    assert t["off"]["isolation_accuracy"] == pytest.approx(0.8)
    assert t["off"]["survival_rate"] == pytest.approx(0.8)
    assert t["stuck"]["flights"] == 2 and t["stuck"]["detection_rate"] == 0.0
    assert t["stuck"]["detection_delay_p50_s"] is None


def test_summary_groups_and_is_json_safe(tmp_path):
    df = pd.concat([table(), table().assign(pair="q", vehicle="w")], ignore_index=True)
    s = summarise(df)
    assert list(s["pairs"]) == ["p / v / paper", "q / w / paper"]
    written = write_summary(df, tmp_path, "t")
    text = (tmp_path / "summary.json").read_text()
    assert json.loads(text) == written and "NaN" not in text
    md = (tmp_path / "SUMMARY.md").read_text()
    assert "| p / v / paper | 72 | 2 | 2.00 | 7 | 1 | 24 / 46 / 50 | 80.00 % | 85.7 % |" in md
    assert "| p / v / paper | stuck | 2 | 0.0 % | n/a / n/a | n/a | 100.0 % |" in md
    assert "| p / v / paper | stuck | 2 | 0.0 % |" in md


def test_empty_groups_give_nulls_not_nan(tmp_path):
    df = pd.DataFrame([row() for _ in range(3)])  # healthy only
    s = pair_stats(df)
    assert s["faulty_flights"] == 0 and s["survival_rate"] is None
    assert s["detection_delay_p50_s"] is None and s["isolation_accuracy"] is None
    write_summary(df, tmp_path, "h")
    for v in json.loads((tmp_path / "summary.json").read_text())["pairs"]["p / v / paper"].values():
        assert not (isinstance(v, float) and not math.isfinite(v))


def test_pair_statistics_keys_and_the_remaining_values():
    """Every key of a pair's statistics, and the values the test above leaves out."""
    s = pair_stats(table())
    assert set(s) == {
        "healthy_flights", "healthy_flight_hours", "false_alarms_healthy",
        "false_alarms_per_flight_hour", "false_alarms_before_fault", "healthy_survival_rate",
        "faulty_flights", "missed_detections", "missed_detection_rate",
        "detection_delay_p50_s", "detection_delay_p95_s", "detection_delay_max_s",
        "detection_rate", "isolation_accuracy", "isolation_confusion", "survival_rate",
        "post_fault_rmse_p50_m", "post_fault_rmse_p95_m", "max_error_p95_m",
        "steady_spin_p50_rad_s", "max_spin_rad_s"}
    assert s["healthy_survival_rate"] == 1.0
    assert s["post_fault_rmse_p95_m"] == pytest.approx(np.quantile([0.05, 0.07, 0.09, 0.11], 0.95))
    assert s["max_error_p95_m"] == pytest.approx(0.4)
    assert set(s["isolation_confusion"]) == {"1", "2", "3", "4"}
