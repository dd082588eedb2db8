"""Fault detection (FDD) and isolation (FDI): the paper's angle residuals (Sec. 3.1) and a
body-rate residual detector, for any geometry.

Paper (kind 'paper'): r1 = phi - phi_ob, r2 = theta - theta_ob. Fault when either leaves
[-sigma, sigma] for `persistence` consecutive samples (1 = the paper's rule). Isolation: the
lost thrust of rotor k takes away its torque tau_k (per newton: (y_k, -x_k, -s_k d_k / b_k)),
so the vehicle turns along -I^-1 tau_k: its roll-pitch part is rotor k's signature in the
(r1, r2) plane. The isolated rotor is the one whose signature direction the residual
projects on most, beyond the threshold along that direction and strictly more than on
any other. On the '+' layout the signatures are (0, 1), (1, 0), (0, -1), (-1, 0) and this
is the paper's four rules exactly:
    motor 1: r2 >  sigma_theta and |r1| < |r2|
    motor 2: r1 >  sigma_phi   and |r2| < |r1|
    motor 3: r2 < -sigma_theta and |r1| < |r2|
    motor 4: r1 < -sigma_phi   and |r2| < |r1|
Detection and isolation latch.

Rate (kind 'rate', beyond the paper; docs/detection.md): the observer's body-rate
innovation nu (sensed angular acceleration minus what the commanded inputs explain, rad/s^2)
is low-pass filtered over rate_tau; losing thrust dT of rotor k adds -dT g_k to it,
g_k = I^-1 tau_k (three axes, yaw included). The least-squares lost thrust of each rotor in
units of its hover thrust H_k, s_k = -(nu . g_k) / (|g_k|^2 H_k), is compared with
loss_threshold; a fault is declared, and isolated to the rotor of the largest s_k, when that
s_k passes the threshold for `persistence` samples and the innovation points along -g_k
(cosine >= FIT_COS).

Fault estimation (both kinds): the lost fraction of each rotor's thrust, from the same
projection restricted to roll and pitch, low-pass filtered over est_tau. At isolation the
estimate of the isolated rotor tells a partial loss from a complete one. Beside it, the
onset mean: the mean of the isolated rotor's per-tick fractions since isolation. A loss
is a step, so this mean is its least-squares size, and its noise falls as 1/n (the
differenced gyro noise telescopes: the mean of n samples is the rate change over n ticks).
At onset_samples samples it is held as the step, which the supervisor acts on from then on
unless the low-pass estimate exceeds it by onset_margin (loss_estimate): a complete loss is
told from a partial one within a few ticks instead of est_tau's ~11 ms. While the mean
builds, its lower bound escalates sooner (loss_evidence): a sequential test of the same
noise model, for a complete loss well past the limit.
"""

from __future__ import annotations

from statistics import NormalDist
from typing import Annotated, Literal

import numpy as np

from .._jit import jit_inline
from .._schema import Flag, bounds, frozen
from ..plant.vehicle import N_ROTORS, V_B, V_HOVER, V_KM_DOWN, V_KM_UP, V_SIG

(D_SIGMA_PHI, D_SIGMA_THETA, D_PERSIST, D_ENABLED, D_EST_TAU, D_CONFIRM, D_KIND, D_RATE_TAU,
 D_LOSS_THRESHOLD, D_MODEL_UNC, D_ARM, D_ONSET, D_ONSET_MARGIN, D_ONSET_EARLY) = range(14)
N_DETECTOR = 14
DETECTOR_KINDS = {"paper": 0, "rate": 1}
KIND_RATE = DETECTOR_KINDS["rate"]
# Detector state: consecutive count, detected (0/1), detection time, isolated motor
# (0 none), lost-thrust estimates of rotors 1-4, estimate of the isolated rotor at
# isolation, filtered rate innovation (3), filtered modelled angular acceleration (3) and
# its rate of change (3), the last per-tick lost fractions (4), the onset sum and count,
# and the onset mean as it counted (the step).
(DS_COUNT, DS_DETECTED, DS_TIME, DS_MOTOR, DS_EST, DS_SEVERITY, DS_RATE, DS_MODEL, DS_JERK,
 DS_RAW, DS_ONSET_SUM, DS_ONSET_N, DS_STEP) = (0, 1, 2, 3, 4, 8, 9, 12, 15, 18, 22, 23, 24)
N_DET_STATE = 25
NO_MOTOR = 0
MIN_THRUST_N = 1e-9  # below this a rotor carries nothing to lose
MAX_ONSET_SAMPLES = 10_000  # an onset mean longer than this is no faster than est_tau
ONSET_Z = 3.0  # onset mean: standard deviations between it and the partial limit
FIT_COS = 0.7  # rate kind: the filtered innovation must point along -g_k within ~45 deg


@frozen
class DetectorConfig:
    """kind: 'paper' (angle residuals, Sec. 3.1) or 'rate' (body-rate residuals).

    paper: thresholds sigma_phi, sigma_theta [rad] on r1 and r2; confirm: 0 = the paper's
    rule; > 0 = a fault is declared only when the candidate rotor's estimated lost fraction
    is at least this (rejects residuals from model mismatch in hard manoeuvres).
    rate: rate_tau [s], the low-pass time constant of the innovation; loss_threshold, the
    lost thrust of a rotor, in units of its hover thrust, that raises the alarm;
    model_uncertainty, the relative error of the model's angular acceleration allowed for
    on top of it (an adaptive threshold: hard manoeuvres raise it) (quadftc.control.gains.
    rate_detector sets both from the vehicle and the gyro noise); arm_s [s], the flight time
    before it is armed (on the ground at take-off the ground's reaction is not in the model:
    a rotor a few per cent weaker than modelled raised an alarm at the first tick in 1 of
    1,000 flights with parameter uncertainty).
    Both: persistence [samples]; est_tau [s] of the lost-thrust estimate; onset_samples:
    0 = off, n >= 1 = the mean of the isolated rotor's lost fractions over its first n
    samples from isolation (the step) is its estimate from then on, unless the low-pass
    estimate passes it by onset_margin (the loss has grown since); quadftc.control.gains.
    rate_detector derives both from the gyro noise and the partial-loss limit.
    """

    sigma_phi: Annotated[float, bounds(gt=0.0, le=np.pi)] = 0.02
    sigma_theta: Annotated[float, bounds(gt=0.0, le=np.pi)] = 0.02
    persistence: Annotated[int, bounds(1, 10_000)] = 1
    enabled: Flag = True
    est_tau: Annotated[float, bounds(1e-4, 10.0)] = 0.01
    confirm: Annotated[float, bounds(0.0, 1.0)] = 0.0
    kind: Literal["paper", "rate"] = "paper"
    rate_tau: Annotated[float, bounds(1e-4, 1.0)] = 0.003
    loss_threshold: Annotated[float, bounds(gt=0.0, le=1.0)] = 0.15
    model_uncertainty: Annotated[float, bounds(0.0, 1.0)] = 0.15
    arm_s: Annotated[float, bounds(0.0, 1e5)] = 1.0
    onset_samples: Annotated[int, bounds(0, MAX_ONSET_SAMPLES)] = 0
    onset_margin: Annotated[float, bounds(0.0, 1.0)] = 0.0

    def pack(self) -> np.ndarray:
        return np.array(
            [self.sigma_phi, self.sigma_theta, float(self.persistence), float(self.enabled),
             self.est_tau, self.confirm, DETECTOR_KINDS[self.kind], self.rate_tau,
             self.loss_threshold, self.model_uncertainty, self.arm_s,
             float(self.onset_samples), self.onset_margin,
             onset_early_factor(self.onset_samples)]
        )


def onset_early_factor(n: int) -> float:
    """c of the onset mean's lower bound before its n-th sample (loss_evidence): the one-
    sided normal quantile of P(Z > ONSET_Z) / (n - 1), over ONSET_Z (Bonferroni over the
    n - 1 early looks, so that together they escalate a partial loss no more often than the
    step at n samples does); 0 (no early look) for n < 2. 1.18 at n = 8."""
    if n < 2:
        return 0.0
    z = NormalDist()
    return -z.inv_cdf(z.cdf(-ONSET_Z) / (n - 1)) / ONSET_Z


@jit_inline
def angle_signature(vp, k):
    """Unit direction in the (r1, r2) plane along which losing rotor k (0-based) turns the
    vehicle: the roll-pitch part of -I^-1 tau_k."""
    j = V_SIG + 3 * k
    ax, ay = -vp[j], -vp[j + 1]
    n = np.sqrt(ax * ax + ay * ay)
    return ax / n, ay / n


@jit_inline
def lost_fraction(vp, k, nx, ny, nz, thrust):
    """Least-squares lost fraction of rotor k's (0-based) thrust thrust [N] that explains the
    angular-acceleration residual (nx, ny, nz) [rad/s^2] (nz = 0: roll and pitch only), and
    the cosine between the residual and -g_k."""
    j = V_SIG + 3 * k
    gx, gy, gz = vp[j], vp[j + 1], vp[j + 2]
    if nz == 0.0:
        gz = 0.0
    g2 = gx * gx + gy * gy + gz * gz
    dot = -(nx * gx + ny * gy + nz * gz)
    n2 = nx * nx + ny * ny + nz * nz
    fit = dot / np.sqrt(g2 * n2) if n2 > 0.0 else 0.0
    return dot / (g2 * thrust), fit


@jit_inline
def isolate(r1, r2, sp, st, vp):
    """The rotor (1-4) whose signature best explains (r1, r2), or 0 if the residual does not
    pass the threshold along it or two rotors explain it equally (Sec. 3.1's rules on '+')."""
    best, second, k_best = -np.inf, -np.inf, NO_MOTOR
    for k in range(N_ROTORS):
        dx, dy = angle_signature(vp, k)
        score = r1 * dx + r2 * dy
        if score > best:
            second = best
            best, k_best = score, k + 1
        elif score > second:
            second = score
    dx, dy = angle_signature(vp, k_best - 1)
    along = np.sqrt((dx * sp) ** 2 + (dy * st) ** 2)
    if best > along and best > second:
        return k_best
    return NO_MOTOR


EST_MAX = 2.0  # bound on one sample of the lost-fraction estimate (near-zero thrust)


@jit_inline
def estimate_loss(ds, innov, rotor, vp, dc, dt):
    """Update the lost-thrust fractions of rotors 1-4 from the rate innovation.

    innov: measured minus modelled (p', q', r') [rad/s^2]; rotor: modelled rotor speeds
    [rad/s]. Losing a fraction s of rotor k's thrust T_k adds -s T_k tau_k to the torque;
    s is the projection of I innov on -tau_k's roll-pitch part, over T_k |tau_k,xy|^2.
    """
    a = dt / (dc[D_EST_TAU] + dt)
    for k in range(N_ROTORS):
        thrust = vp[V_B + k] * rotor[k] * abs(rotor[k])
        if thrust <= MIN_THRUST_N:
            ds[DS_RAW + k] = 0.0
            continue
        s, _ = lost_fraction(vp, k, innov[0], innov[1], 0.0, thrust)
        s = min(EST_MAX, max(-EST_MAX, s))  # a lost fraction is in [0, 1]; noise, a little out
        ds[DS_RAW + k] = s
        ds[DS_EST + k] += a * (s - ds[DS_EST + k])
    k = int(ds[DS_MOTOR])
    if k > NO_MOTOR and ds[DS_ONSET_N] > 0.0:
        ds[DS_ONSET_SUM] += ds[DS_RAW + k - 1]
        ds[DS_ONSET_N] += 1.0
        _hold_step(ds, dc)


@jit_inline
def _hold_step(ds, dc):
    """The onset mean as it reaches onset_samples samples is the step: held from then on."""
    if ds[DS_ONSET_N] == dc[D_ONSET]:
        ds[DS_STEP] = ds[DS_ONSET_SUM] / ds[DS_ONSET_N]


@jit_inline
def start_onset(ds, k, dc):
    """Rotor k (1-4) isolated: its onset mean starts from this tick's lost fraction."""
    ds[DS_ONSET_SUM] = ds[DS_RAW + k - 1]
    ds[DS_ONSET_N] = 1.0
    _hold_step(ds, dc)


@jit_inline
def onset_ready(ds, dc):
    """The onset mean has just reached onset_samples samples (this tick)."""
    return dc[D_ONSET] >= 1.0 and ds[DS_ONSET_N] == dc[D_ONSET]


@jit_inline
def loss_estimate(ds, k, dc):
    """The lost fraction of rotor k (1-4) the supervisor acts on: the low-pass estimate
    until the step (the onset mean over onset_samples samples) is known; then the step,
    unless the low-pass estimate exceeds it by onset_margin (the loss has grown since: a
    degrading rotor, a motor spinning down). A step loss shows in the step first; a
    transient of the flight within the margin moves nothing."""
    est = ds[DS_EST + k - 1]
    if (dc[D_ONSET] >= 1.0 and ds[DS_ONSET_N] >= dc[D_ONSET]
            and int(ds[DS_MOTOR]) == k and est < ds[DS_STEP] + dc[D_ONSET_MARGIN]):
        est = ds[DS_STEP]
    return est


@jit_inline
def onset_mean(ds, k, dc):
    """The mean of rotor k's (1-4) per-tick lost fractions since its isolation while it
    builds (fewer than onset_samples samples), else -1."""
    n = ds[DS_ONSET_N]
    if int(ds[DS_MOTOR]) != k or not 0.0 < n < dc[D_ONSET]:
        return -1.0
    return ds[DS_ONSET_SUM] / n


@jit_inline
def loss_evidence(ds, k, dc):
    """The lost fraction of rotor k (1-4) the supervisor escalates on: loss_estimate, or
    while the onset mean builds (n < N = onset_samples samples) its lower bound if larger,
    mean_n - c m N / n. The mean's noise falls as 1 / n (the module docstring) and is at
    most m / ONSET_Z at N samples (m = onset_margin, quadftc.control.gains.onset_samples),
    so m N / n bounds ONSET_Z of its standard deviations at n; c = onset_early_factor(N)
    widens it for the N - 1 looks. A complete loss, past the limit L by 1 - L >= 2 m, is
    escalated at n >= c m N / (1 - L), about half of N, instead of at N."""
    est = loss_estimate(ds, k, dc)
    mean = onset_mean(ds, k, dc)
    if dc[D_ONSET_EARLY] > 0.0 and mean >= 0.0:
        n = ds[DS_ONSET_N]
        est = max(est, mean - dc[D_ONSET_EARLY] * dc[D_ONSET_MARGIN] * dc[D_ONSET] / n)
    return est


@jit_inline
def switch_estimate(ds, k, dc):
    """The lost fraction of rotor k (1-4) kept when it is switched off: loss_estimate, or
    the onset mean if the switch came while it builds (loss_evidence) and it is larger."""
    return max(loss_estimate(ds, k, dc), onset_mean(ds, k, dc))


@jit_inline
def filter_innovation(ds, innov, model_acc, dc, dt):
    """Low-pass filter the rate innovation innov and the modelled angular acceleration
    model_acc [rad/s^2] over rate_tau (both kinds: the residual is logged)."""
    a = dt / (dc[D_RATE_TAU] + dt)
    for i in range(3):
        ds[DS_RATE + i] += a * (innov[i] - ds[DS_RATE + i])
        step = a * (model_acc[i] - ds[DS_MODEL + i])
        ds[DS_MODEL + i] += step
        ds[DS_JERK + i] = step / dt


@jit_inline
def rate_detector_step(ds, rotor, t, dc, vp):
    """Rate kind: declare and isolate at time t [s] from the filtered innovation."""
    if ds[DS_DETECTED] > 0.5:
        return
    best, k_best, fit_best = -np.inf, NO_MOTOR, 0.0
    tau_m = 1.0 / min(vp[V_KM_UP], vp[V_KM_DOWN])
    for k in range(N_ROTORS):
        # Lost thrust in units of the rotor's hover thrust: the residual's noise does not
        # grow when a rotor runs slow, and a fraction of a small thrust is not a fault.
        hover = vp[V_B + k] * vp[V_HOVER + k] ** 2
        s, fit = lost_fraction(vp, k, ds[DS_RATE], ds[DS_RATE + 1], ds[DS_RATE + 2], hover)
        # Adaptive threshold: the model's own acceleration along g_k, and its change over
        # one motor time constant (a motor faster or slower than modelled), times the
        # model's relative uncertainty.
        m, _ = lost_fraction(vp, k, ds[DS_MODEL], ds[DS_MODEL + 1], ds[DS_MODEL + 2], hover)
        j, _ = lost_fraction(vp, k, ds[DS_JERK], ds[DS_JERK + 1], ds[DS_JERK + 2], hover)
        s -= dc[D_MODEL_UNC] * (abs(m) + abs(j) * tau_m)
        if s > best:
            best, k_best, fit_best = s, k + 1, fit
    if best >= dc[D_LOSS_THRESHOLD] and fit_best >= FIT_COS:
        ds[DS_COUNT] += 1.0
        if ds[DS_COUNT] >= dc[D_PERSIST]:
            ds[DS_DETECTED] = 1.0
            ds[DS_TIME] = t
            ds[DS_MOTOR] = float(k_best)
            ds[DS_SEVERITY] = min(1.0, max(0.0, ds[DS_EST + k_best - 1]))
            start_onset(ds, k_best, dc)
    else:
        ds[DS_COUNT] = 0.0


@jit_inline
def detector_step(ds, r1, r2, rotor, t, dc, vp):
    """Update detector state ds at time t [s] from the angle residuals r1, r2 [rad] (paper)
    or the filtered rate innovation (filter_innovation) with the modelled rotor speeds rotor
    [rad/s] (rate)."""
    if dc[D_ENABLED] < 0.5:
        return
    if int(dc[D_KIND]) == KIND_RATE:
        if t >= dc[D_ARM]:
            rate_detector_step(ds, rotor, t, dc, vp)
        return
    sp, st = dc[D_SIGMA_PHI], dc[D_SIGMA_THETA]
    outside = not (-sp < r1 < sp and -st < r2 < st)  # Sec. 3.1: no fault strictly inside
    if ds[DS_DETECTED] < 0.5:
        if outside:
            ds[DS_COUNT] += 1.0
            if ds[DS_COUNT] >= dc[D_PERSIST]:
                k = isolate(r1, r2, sp, st, vp)
                confirmed = dc[D_CONFIRM] <= 0.0 or (
                    k > NO_MOTOR and ds[DS_EST + k - 1] >= dc[D_CONFIRM])
                if confirmed:
                    ds[DS_DETECTED] = 1.0
                    ds[DS_TIME] = t
        else:
            ds[DS_COUNT] = 0.0
    if ds[DS_DETECTED] > 0.5 and ds[DS_MOTOR] < 0.5 and outside:
        k = isolate(r1, r2, sp, st, vp)
        ds[DS_MOTOR] = float(k)
        if k > NO_MOTOR:
            ds[DS_SEVERITY] = min(1.0, max(0.0, ds[DS_EST + k - 1]))
            start_onset(ds, k, dc)
