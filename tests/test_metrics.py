"""Each metric's definition on small constructed trajectories (metrics_update + metrics_dict)."""

import json
import math

import numpy as np
import pytest

from quadftc.metrics import (
    CRASH_GROUND,
    FAR_M,
    M_CRASH,
    M_CRASH_T,
    M_DET,
    M_DET_T,
    M_ISO,
    M_MODE,
    M_SEVERITY,
    M_SWITCH_T,
    M_T_END,
    N_METRICS,
    STEADY_AFTER_S,
    metrics_dict,
    metrics_init,
    metrics_update,
)

DT = 0.1


def run(errs, alt=None, yaw=None, fault_t=2.0, has_fault=True, limit=None, duration=None,
        tilt=None):
    """Feed a constructed trajectory (one value per tick of DT) to the accumulator."""
    n = len(errs)
    duration = n * DT if duration is None else duration
    mt = np.zeros(N_METRICS)
    metrics_init(mt)
    for i in range(n):
        t = i * DT
        metrics_update(mt, t, DT, errs[i], 0.0 if alt is None else alt[i],
                       0.0 if yaw is None else yaw[i],
                       1.0 if tilt is None else math.cos(math.radians(tilt[i])), fault_t, has_fault,
                       False if limit is None else limit[i], duration)
    mt[M_T_END] = duration
    return mt


def as_dict(mt, motor=1, fault_t=2.0, duration=None):
    return metrics_dict(mt, [], motor, fault_t, duration if duration is not None
                        else mt[M_T_END], DT, 0.0)


def test_rmse_and_max_before_and_after_the_fault():
    errs = [0.0, 0.3, 0.4, 1.0, 2.0, 0.0]  # t = 0.0 ... 0.5
    m = as_dict(run(errs, fault_t=0.3), fault_t=0.3)
    assert m["rmse_pre_fault_m"] == pytest.approx(math.sqrt((0.09 + 0.16) / 3))
    assert m["max_error_pre_fault_m"] == pytest.approx(0.4)
    assert m["rmse_post_fault_m"] == pytest.approx(math.sqrt((1 + 4 + 0) / 3))
    assert m["max_error_post_fault_m"] == pytest.approx(2.0)


def test_healthy_flight_has_no_post_fault_metrics():
    m = as_dict(run([0.1] * 10, has_fault=False), motor=0)
    assert m["rmse_pre_fault_m"] == pytest.approx(0.1)
    for key in ("rmse_post_fault_m", "max_error_post_fault_m", "altitude_loss_m",
                "recovery_time_s", "fault_motor", "fault_time_s", "detection_delay_s"):
        assert m[key] is None, key


def test_recovery_time_is_the_last_time_beyond_far_plus_one_tick():
    errs = [0.0] * 20 + [0.5, 0.3, 2 * FAR_M, 0.05, FAR_M * 1.01, 0.01] + [0.0] * 10
    m = as_dict(run(errs, fault_t=2.0), fault_t=2.0)
    last_far = 24 * DT  # index 24 is the last > FAR_M
    assert m["recovery_time_s"] == pytest.approx(last_far + DT - 2.0)
    m0 = as_dict(run([0.0] * 40, fault_t=2.0), fault_t=2.0)
    assert m0["recovery_time_s"] == 0.0


def test_altitude_loss_is_the_largest_deficit_after_the_fault():
    alt = [0.5] * 10 + [0.0, 0.07, 0.12, 0.02] + [0.0] * 6  # t = 0.0 ... 1.9
    m = as_dict(run([0.0] * 20, alt=alt, fault_t=1.0), fault_t=1.0)
    assert m["altitude_loss_m"] == pytest.approx(0.12)  # the deficit before the fault is ignored
    m = as_dict(run([0.0] * 20, alt=alt, fault_t=0.9), fault_t=0.9)
    assert m["altitude_loss_m"] == pytest.approx(0.5)  # t = 0.9 counts (t >= fault time)


def test_steady_error_from_fault_plus_ten_seconds():
    n = int((2.0 + STEADY_AFTER_S + 3.0) / DT)
    errs = np.zeros(n)
    errs[int(5.0 / DT)] = 0.9  # inside the transient: not steady
    errs[int(13.0 / DT)] = 0.02
    m = as_dict(run(list(errs), fault_t=2.0), fault_t=2.0)
    assert m["steady_error_m"] == pytest.approx(0.02)


def test_time_at_motor_limit_counts_post_fault_ticks():
    limit = [True] * 5 + [False] * 5 + [True] * 3 + [False] * 7
    m = as_dict(run([0.0] * 20, limit=limit, fault_t=0.8), fault_t=0.8)
    assert m["time_at_motor_limit_s"] == pytest.approx(3 * DT)  # ticks 10-12 only (>= 0.8: 8, 9 no)


def test_spin_rates():
    yaw = [0.0] * 10 + [10.0] * 10 + [-25.0] * 60  # 8 s flight; last 5 s: -25
    m = as_dict(run([0.0] * 80, yaw=yaw, fault_t=1.0), fault_t=1.0)
    assert m["max_abs_yaw_rate_rad_s"] == 25.0
    assert m["max_spin_rate_post_fault_rad_s"] == 25.0
    assert m["steady_spin_rate_rad_s"] == pytest.approx(25.0)  # mean |r| over the last 5 s


def test_detection_fields_and_false_alarm():
    mt = run([0.0] * 30, fault_t=2.0)
    mt[M_DET], mt[M_DET_T], mt[M_ISO], mt[M_SWITCH_T], mt[M_MODE], mt[M_SEVERITY] = (
        1.0, 2.025, 3.0, 2.05, 3.0, 0.9)
    m = as_dict(mt, motor=1, fault_t=2.0)
    assert m["detected"] and not m["false_alarm"]
    assert m["detection_delay_s"] == pytest.approx(0.025)
    assert m["isolated_motor"] == 3 and m["isolation_correct"] is False
    assert m["mode_after_switch"] == "motor 3 lost" and m["estimated_loss"] == 0.9
    mt[M_DET_T] = 1.5  # an alarm before the fault
    m = as_dict(mt, motor=1, fault_t=2.0)
    assert m["false_alarm"] and m["detection_delay_s"] is None
    mt[M_MODE] = 6.0
    assert as_dict(mt)["mode_after_switch"].startswith("motor 2 partly lost")


def test_crash_fields_and_nothing_after_a_crash():
    mt = run([0.0] * 30, fault_t=2.0, duration=3.0)
    mt[M_CRASH], mt[M_CRASH_T], mt[M_T_END] = CRASH_GROUND, 2.7, 2.7
    m = metrics_dict(mt, [], 1, 2.0, 3.0, DT, 0.0)
    assert m["crashed"] and m["crash_reason"] == "ground" and m["crash_time_s"] == 2.7
    assert m["recovery_time_s"] is None and m["steady_spin_rate_rad_s"] is None
    assert m["sim_time_s"] == 2.7


def test_json_never_holds_nan():
    """Non-finite accumulators (a diverged run) become null, never NaN in the JSON."""
    mt = run([np.nan, np.inf, 1.0] * 10, yaw=[np.inf] * 30, fault_t=1.0)
    m = metrics_dict(mt, [], 1, 1.0, 3.0, DT, float("nan"))
    assert m["rmse_pre_fault_m"] is None and m["max_abs_yaw_rate_rad_s"] is None
    text = json.dumps(m, allow_nan=False)  # raises on NaN or infinity
    assert "NaN" not in text


def test_flip_is_the_first_tick_past_90_degrees_and_max_tilt_is_kept():
    errs = [0.0] * 6
    m = as_dict(run(errs, tilt=[0.0, 30.0, 89.0, 91.0, 170.0, 20.0]))
    assert m["flip_time_s"] == pytest.approx(0.3)
    assert m["max_tilt_deg"] == pytest.approx(170.0)
    assert not m["crashed"]  # a flip is an event, not the end of the flight
    m = as_dict(run(errs, tilt=[0.0, 30.0, 89.0, 45.0, 10.0, 0.0]))
    assert m["flip_time_s"] is None and m["max_tilt_deg"] == pytest.approx(89.0)
