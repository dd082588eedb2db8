"""Run metrics, accumulated every tick inside the compiled loop, and their dict form."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit, jit_inline
from ._schema import finite_or_none
from .plant.vehicle import N_ROTORS

(M_CRASH, M_CRASH_T, M_T_END, M_SSE_PRE, M_N_PRE, M_SSE_POST, M_N_POST, M_MAXERR_POST,
 M_MAX_YAW, M_DET, M_DET_T, M_ISO, M_SWITCH_T, M_SAT_TICKS, M_ALT_LOSS, M_SPIN_SUM,
 M_SPIN_N, M_LAST_FAR_T, M_STEADY_MAX, M_STEADY_N, M_MAXERR_PRE, M_MAX_SPIN_POST,
 M_MODE, M_SEVERITY, M_FLIP_T, M_MIN_COS_TILT) = range(26)
N_METRICS = 26

# A flight is lost on ground contact, divergence or NaN; a flip (tilt past 90 deg) is an
# event of the flight (flip_time_s), not its end.
CRASH_REASONS = (None, "ground", "diverged", "nan")
CRASH_GROUND, CRASH_DIVERGED, CRASH_NAN = 1, 2, 3

FAR_M = 0.1  # "back on the path" radius [m]
STEADY_AFTER_S = 10.0  # the steady error is the max error from fault + 10 s to the end [s]
SPIN_WINDOW_S = 5.0  # final window for the steady spin rate [s]


@jit
def metrics_init(mt):
    for i in range(N_METRICS):
        mt[i] = 0.0
    mt[M_CRASH_T] = -1.0
    mt[M_DET_T] = -1.0
    mt[M_SWITCH_T] = -1.0
    mt[M_LAST_FAR_T] = -1.0
    mt[M_FLIP_T] = -1.0
    mt[M_MIN_COS_TILT] = 1.0


@jit_inline
def metrics_update(mt, t, dt, err, alt_deficit, yaw_rate, cos_tilt, fault_t, has_fault, at_limit,
                   duration):
    """Accumulate one tick: err [m] position error, alt_deficit [m] = z_d - z,
    yaw_rate [rad/s] true body r, cos_tilt: cosine of the angle between body z and earth z
    (R33), at_limit: a healthy rotor commanded at its limit."""
    mt[M_MIN_COS_TILT] = min(mt[M_MIN_COS_TILT], cos_tilt)
    if cos_tilt < 0.0 and mt[M_FLIP_T] < 0.0:
        mt[M_FLIP_T] = t
    a = abs(yaw_rate)
    mt[M_MAX_YAW] = max(mt[M_MAX_YAW], a)
    if has_fault and t >= fault_t:
        mt[M_SSE_POST] += err * err
        mt[M_N_POST] += 1.0
        mt[M_MAXERR_POST] = max(mt[M_MAXERR_POST], err)
        mt[M_ALT_LOSS] = max(mt[M_ALT_LOSS], alt_deficit)
        mt[M_MAX_SPIN_POST] = max(mt[M_MAX_SPIN_POST], a)
        if at_limit:
            mt[M_SAT_TICKS] += 1.0
        if err > FAR_M:
            mt[M_LAST_FAR_T] = t
        if t >= fault_t + STEADY_AFTER_S:
            mt[M_STEADY_MAX] = max(mt[M_STEADY_MAX], err)
            mt[M_STEADY_N] += 1.0
    else:
        mt[M_SSE_PRE] += err * err
        mt[M_N_PRE] += 1.0
        mt[M_MAXERR_PRE] = max(mt[M_MAXERR_PRE], err)
    if t >= duration - SPIN_WINDOW_S:
        mt[M_SPIN_SUM] += a
        mt[M_SPIN_N] += 1.0


def _mode_name(mode: int) -> str | None:
    if mode == 0:
        return None
    if mode <= N_ROTORS:
        return f"motor {mode} lost"
    return f"motor {mode - N_ROTORS} partly lost (re-weighted allocation)"


_num = finite_or_none


def metrics_dict(mt: np.ndarray, faults: list[dict], fault_motor: int, fault_time: float,
                 duration: float, dt: float, wall_time_s: float) -> dict:
    """JSON-ready metrics; None (null) where a value does not apply or is not finite.

    faults: the faults as flown; detection and isolation are scored against the first
    (fault_motor, fault_time [s]; motor 0 = healthy flight)."""
    has_fault = fault_motor > 0
    crashed = int(mt[M_CRASH]) > 0
    detected = mt[M_DET] > 0.5
    det_t = float(mt[M_DET_T]) if detected else None
    false_alarm = bool(detected and (not has_fault or det_t < fault_time))
    post = has_fault and mt[M_N_POST] > 0
    t_end = float(mt[M_T_END])
    full = not crashed and t_end >= duration - 1e-9
    recover = None
    if post and full:
        recover = 0.0 if mt[M_LAST_FAR_T] < 0 else float(mt[M_LAST_FAR_T] + dt - fault_time)
    out = {
        "faults": faults,
        "fault_motor": fault_motor if has_fault else None,
        "fault_time_s": fault_time if has_fault else None,
        "detected": bool(detected),
        "detection_time_s": det_t,
        "detection_delay_s": (det_t - fault_time) if (detected and has_fault and not false_alarm)
        else None,
        "isolated_motor": int(mt[M_ISO]) if mt[M_ISO] > 0 else None,
        "isolation_correct": (int(mt[M_ISO]) == fault_motor) if (has_fault and detected) else None,
        "false_alarm": false_alarm,
        "switch_time_s": float(mt[M_SWITCH_T]) if mt[M_SWITCH_T] >= 0 else None,
        "mode_after_switch": _mode_name(int(mt[M_MODE])),
        "estimated_loss": float(mt[M_SEVERITY]) if mt[M_SEVERITY] >= 0 else None,
        "crashed": crashed,
        "crash_time_s": float(mt[M_CRASH_T]) if crashed else None,
        "crash_reason": CRASH_REASONS[int(mt[M_CRASH])],
        "flip_time_s": float(mt[M_FLIP_T]) if mt[M_FLIP_T] >= 0 else None,
        "max_tilt_deg": math.degrees(math.acos(min(1.0, max(-1.0, float(mt[M_MIN_COS_TILT]))))),
        "rmse_pre_fault_m": _num(math.sqrt(mt[M_SSE_PRE] / mt[M_N_PRE])) if mt[M_N_PRE] > 0
        else None,
        "max_error_pre_fault_m": float(mt[M_MAXERR_PRE]) if mt[M_N_PRE] > 0 else None,
        "rmse_post_fault_m": _num(math.sqrt(mt[M_SSE_POST] / mt[M_N_POST])) if post else None,
        "max_error_post_fault_m": float(mt[M_MAXERR_POST]) if post else None,
        "altitude_loss_m": float(mt[M_ALT_LOSS]) if post else None,
        "recovery_time_s": recover,
        "steady_error_m": float(mt[M_STEADY_MAX]) if (post and full and mt[M_STEADY_N] > 0)
        else None,
        "time_at_motor_limit_s": float(mt[M_SAT_TICKS] * dt) if post else None,
        "max_abs_yaw_rate_rad_s": float(mt[M_MAX_YAW]),
        "max_spin_rate_post_fault_rad_s": float(mt[M_MAX_SPIN_POST]) if post else None,
        "steady_spin_rate_rad_s": float(mt[M_SPIN_SUM] / mt[M_SPIN_N])
        if (full and mt[M_SPIN_N] > 0) else None,
        "sim_time_s": t_end,
        "wall_time_s": wall_time_s,
    }
    return {k: (_num(v) if isinstance(v, float) else v) for k, v in out.items()}
