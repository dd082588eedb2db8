"""Observer (Eq. 17-18), residuals, detection and isolation (Sec. 3.1) on any geometry."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadftc import (
    PATH_NAMES,
    PRESET_NAMES,
    CirclePath,
    DetectorConfig,
    Fault,
    ObserverConfig,
    Scenario,
    SensorConfig,
    Uncertainty,
    WindConfig,
    preset,
    simulate,
    simulate_batch,
)
from quadftc._schema import replace
from quadftc.control.gains import (
    ONSET_Z,
    mssc_for,
    mssc_gains,
    observer_for,
    observer_gains,
    onset_samples,
    partial_loss_limit,
    rate_detector,
)
from quadftc.fdi.detection import (
    D_ONSET_EARLY,
    DS_DETECTED,
    DS_EST,
    DS_JERK,
    DS_MODEL,
    DS_MOTOR,
    DS_ONSET_N,
    DS_ONSET_SUM,
    DS_RATE,
    DS_RAW,
    DS_STEP,
    DS_TIME,
    MAX_ONSET_SAMPLES,
    N_DET_STATE,
    angle_signature,
    detector_step,
    estimate_loss,
    isolate,
    loss_estimate,
    loss_evidence,
    onset_early_factor,
    rate_detector_step,
    start_onset,
    switch_estimate,
)
from quadftc.fdi.observer import N_OBS_STATE, OS_X, observer_init, observer_step
from quadftc.plant.model import E_PHI, E_PSI, E_THETA, E_Z, N_ATT, euler_trig
from quadftc.plant.vehicle import V_B, V_HOVER, V_KM_DOWN, V_KM_UP, V_SIG
from quadftc.studies.scenarios import PHYSICAL_STUDY

PAPER = preset("paper")


def paper_rules(r1, r2, sp, st_):
    """Sec. 3.1's isolation rules as the paper writes them."""
    if r2 > st_ and abs(r1) < abs(r2):
        return 1
    if r1 > sp and abs(r2) < abs(r1):
        return 2
    if r2 < -st_ and abs(r1) < abs(r2):
        return 3
    if r1 < -sp and abs(r2) < abs(r1):
        return 4
    return 0


residual = st.floats(-0.5, 0.5, allow_nan=False)


@given(residual, residual, st.floats(0.001, 0.1))
@settings(max_examples=400, deadline=None)
def test_geometric_isolation_on_plus_is_the_papers_rules(r1, r2, sigma):
    assert isolate(r1, r2, sigma, sigma, PAPER.pack()) == paper_rules(r1, r2, sigma, sigma)


def test_isolation_rules_at_the_boundaries():
    vp, s = PAPER.pack(), 0.02
    for r1, r2 in ((0.001, 0.03), (0.03, 0.001), (0.001, -0.03), (-0.03, 0.001), (0.001, 0.001),
                   (0.03, 0.03), (0.02, 0.0), (0.0, 0.02), (0.021, 0.0)):
        assert isolate(r1, r2, s, s, vp) == paper_rules(r1, r2, s, s)


@pytest.mark.parametrize("name", ["x500", "crazyflie", "x450"])
def test_each_rotors_signature_isolates_itself(name):
    vp = preset(name).pack()
    for k in range(4):
        dx, dy = angle_signature(vp, k)
        assert isolate(0.05 * dx, 0.05 * dy, 0.02, 0.02, vp) == k + 1
        assert isolate(0.01 * dx, 0.01 * dy, 0.02, 0.02, vp) == 0  # below the threshold


def test_x_signatures_point_where_the_lost_rotor_tilts_the_vehicle():
    """PX4 quad X, motor 1 front-right: losing it rolls right (phi > 0) and pitches nose-down
    (theta > 0 with y to the left, z up)."""
    dx, dy = angle_signature(preset("x500").pack(), 0)
    assert dx > 0.5 and dy > 0.5


def test_persistence_needs_consecutive_samples():
    dc = DetectorConfig(0.02, 0.02, 3).pack()
    ds = np.zeros(N_DET_STATE)
    vp = PAPER.pack()
    for t, r in enumerate([0.05, 0.05, 0.0, 0.05, 0.05]):
        detector_step(ds, 0.0, r, np.zeros(4), float(t), dc, vp)
    assert ds[DS_DETECTED] == 0
    detector_step(ds, 0.0, 0.05, np.zeros(4), 5.0, dc, vp)
    assert ds[DS_DETECTED] == 1 and ds[DS_TIME] == 5.0 and ds[DS_MOTOR] == 1


@pytest.mark.parametrize("r1,r2", [(-0.02, 0.0), (0.02, 0.0), (0.0, -0.03), (0.0, 0.03)])
def test_a_residual_at_the_threshold_is_a_fault(r1, r2):
    """Sec. 3.1: no fault while -sigma_phi < r1 < sigma_phi and -sigma_theta < r2 <
    sigma_theta, a fault otherwise; so just inside +-sigma (either side, either residual)
    nothing counts, and exactly at it one sample does (persistence 1)."""
    dc = DetectorConfig(0.02, 0.03, 1).pack()
    vp = PAPER.pack()
    ds = np.zeros(N_DET_STATE)
    detector_step(ds, 0.999 * r1, 0.999 * r2, np.zeros(4), 1.0, dc, vp)
    assert ds[DS_DETECTED] == 0
    detector_step(ds, r1, r2, np.zeros(4), 2.0, dc, vp)
    assert ds[DS_DETECTED] == 1 and ds[DS_TIME] == 2.0


@pytest.mark.parametrize("name", ["paper", "x500", "crazyflie"])
def test_lost_fraction_reads_back_a_constructed_three_axis_residual(name):
    """The rate detector's fit: a residual -s T g_k (rotor k's full signature g_k = row of
    V_SIG, yaw included) gives back s and a cosine of 1 for rotor k; with the yaw part
    dropped (nz = 0) the roll-pitch part alone still gives s. Against rotor k's neighbour the
    cosine is below 1."""
    from quadftc.fdi.detection import lost_fraction

    v = preset(name)
    vp = v.pack()
    for k in range(4):
        g = vp[V_SIG + 3 * k:V_SIG + 3 * k + 3]
        assert abs(g[2]) > 1e-3 * np.linalg.norm(g)  # the yaw part counts
        thrust, s = 0.37, 0.62
        n = -s * thrust * g
        got, fit = lost_fraction(vp, k, n[0], n[1], n[2], thrust)
        assert got == pytest.approx(s, rel=1e-12) and fit == pytest.approx(1.0, rel=1e-12)
        got2, _ = lost_fraction(vp, k, n[0], n[1], 0.0, thrust)
        assert got2 == pytest.approx(s, rel=1e-12)
        _, other = lost_fraction(vp, (k + 1) % 4, n[0], n[1], n[2], thrust)
        assert other < 0.999


def test_loss_estimate_recovers_a_constructed_loss():
    """A fraction s of rotor k's thrust T_k lost adds -s T_k tau_k to the torque: the estimator
    reads s back from the angular-acceleration innovation I^-1 (-s T_k tau_k)."""
    for v in (PAPER, preset("x500")):
        vp = v.pack()
        w = v.hover_speeds
        thrust = v.thrust_coefficients * w**2
        tau = v.torque_per_thrust()
        for k, s in ((0, 0.3), (2, 1.0), (3, 0.55)):
            innov = np.linalg.solve(v.inertia_matrix, -s * thrust[k] * tau[k])
            ds = np.zeros(N_DET_STATE)
            dc = DetectorConfig(est_tau=0.01).pack()
            for _ in range(200):
                estimate_loss(ds, innov, w, vp, dc, 1e-3)
            assert ds[DS_EST + k] == pytest.approx(s, rel=1e-6)


def test_onset_mean_is_the_mean_since_isolation_and_its_step_counts_after_onset_samples():
    """The onset mean sums the isolated rotor's per-tick fractions from the isolation tick on;
    at onset_samples samples it is held as the step. loss_estimate gives the low-pass
    estimate until then, then the step, unless the low-pass estimate exceeds the step by
    onset_margin; only for the isolated rotor."""
    v = preset("physical")
    vp, w = v.pack(), v.hover_speeds
    thrust = v.thrust_coefficients * w**2
    tau = v.torque_per_thrust()
    dc = DetectorConfig(est_tau=0.01, onset_samples=3, onset_margin=0.2).pack()
    k = 2  # rotor 2 (1-based)
    fractions = (0.9, 1.1, 0.7, 1.2)
    ds = np.zeros(N_DET_STATE)
    for i, s in enumerate(fractions):
        innov = np.linalg.solve(v.inertia_matrix, -s * thrust[k - 1] * tau[k - 1])
        estimate_loss(ds, innov, w, vp, dc, 1e-3)
        assert ds[DS_RAW + k - 1] == pytest.approx(s, rel=1e-9)
        if i == 0:
            ds[DS_DETECTED], ds[DS_MOTOR] = 1.0, float(k)
            start_onset(ds, k, dc)
        n = i + 1
        assert ds[DS_ONSET_N] == n
        assert ds[DS_ONSET_SUM] / n == pytest.approx(np.mean(fractions[:n]), rel=1e-9)
        step = np.mean(fractions[:3])  # held from the third sample on
        want = step if n >= 3 else ds[DS_EST + k - 1]
        assert loss_estimate(ds, k, dc) == pytest.approx(want, rel=1e-12)
        assert ds[DS_EST + k - 1] < 0.5  # the low-pass estimate lags (a = 1/11 a tick)
        assert loss_estimate(ds, 1, dc) == ds[DS_EST]  # not the isolated rotor
    assert ds[DS_STEP] == pytest.approx(0.9, rel=1e-12)
    # The low-pass estimate overrides the step only beyond the margin (the loss has grown).
    for low, want in ((0.9 + 0.19, 0.9), (0.9 + 0.21, 0.9 + 0.21), (0.3, 0.9)):
        ds[DS_EST + k - 1] = low
        assert loss_estimate(ds, k, dc) == pytest.approx(want, rel=1e-12), low
    off = DetectorConfig(est_tau=0.01, onset_samples=0).pack()
    assert loss_estimate(ds, k, off) == ds[DS_EST + k - 1]


def test_onset_early_factor_is_the_bonferroni_quantile():
    """c(n) ONSET_Z is the one-sided normal quantile of P(Z > ONSET_Z) / (n - 1), checked with
    scipy's independent inverse: the n - 1 early looks together pass it no more often than
    the one look at n samples passes ONSET_Z. 1 at n = 2 (one early look), growing with n, 0
    (no early look) below 2; packed with the detector."""
    from scipy.stats import norm
    assert onset_early_factor(0) == onset_early_factor(1) == 0.0
    assert onset_early_factor(2) == pytest.approx(1.0, rel=1e-9)
    previous = 1.0
    for n in (3, 8, 20, 1000, MAX_ONSET_SAMPLES):
        c = onset_early_factor(n)
        assert (n - 1) * norm.sf(c * ONSET_Z) == pytest.approx(norm.sf(ONSET_Z), rel=1e-6), n
        assert c > previous, n
        previous = c
    assert onset_early_factor(8) == pytest.approx(1.183, abs=5e-4)
    for n in (0, 3, 8):
        assert DetectorConfig(onset_samples=n).pack()[D_ONSET_EARLY] == onset_early_factor(n)


def test_loss_evidence_is_the_onset_means_lower_bound_while_it_builds():
    """While the onset mean has n < N samples, the supervisor escalates on its lower bound
    mean_n - c m N / n where that is above loss_estimate (c = onset_early_factor(N), m =
    onset_margin); from N samples on, on loss_estimate (the step); for a rotor not isolated,
    or with the onset mean off, on loss_estimate. switch_estimate keeps the onset mean while
    it builds (where larger), else loss_estimate."""
    v = preset("physical")
    vp, w = v.pack(), v.hover_speeds
    thrust = v.thrust_coefficients * w**2
    tau = v.torque_per_thrust()
    big_n, m = 5, 0.3
    dc = DetectorConfig(est_tau=0.01, onset_samples=big_n, onset_margin=m).pack()
    off = DetectorConfig(est_tau=0.01, onset_samples=0, onset_margin=m).pack()
    c = onset_early_factor(big_n)
    k = 3
    fractions = (1.3, 1.2, 0.9, 1.1, 1.0, 1.05)
    ds = np.zeros(N_DET_STATE)
    evidence, kept, low = [], [], []
    for i, s in enumerate(fractions):
        innov = np.linalg.solve(v.inertia_matrix, -s * thrust[k - 1] * tau[k - 1])
        estimate_loss(ds, innov, w, vp, dc, 1e-3)
        if i == 0:
            ds[DS_DETECTED], ds[DS_MOTOR] = 1.0, float(k)
            start_onset(ds, k, dc)
        evidence.append(loss_evidence(ds, k, dc))
        kept.append(switch_estimate(ds, k, dc))
        low.append(loss_estimate(ds, k, dc))
        assert loss_evidence(ds, 1, dc) == loss_estimate(ds, 1, dc) == ds[DS_EST]
        assert switch_estimate(ds, 1, dc) == ds[DS_EST]
        assert loss_evidence(ds, k, off) == switch_estimate(ds, k, off) == ds[DS_EST + k - 1]
    for n in range(1, big_n):  # while the mean builds
        mean = np.mean(fractions[:n])
        assert evidence[n - 1] == pytest.approx(max(low[n - 1], mean - c * m * big_n / n),
                                                rel=1e-12), n
        assert kept[n - 1] == pytest.approx(max(low[n - 1], mean), rel=1e-12), n
    assert evidence[0] == low[0]  # one sample: the bound (1.3 - 1.7) is below the estimate
    assert evidence[1] > low[1] + 0.1  # two: 1.25 - 0.85 = 0.40 against about 0.2
    step = np.mean(fractions[:big_n])
    for n in (big_n, big_n + 1):  # the step is known: loss_estimate alone
        assert evidence[n - 1] == kept[n - 1] == low[n - 1] == pytest.approx(step, rel=1e-12)


def test_a_complete_loss_is_escalated_before_the_onset_mean_is_complete():
    """On the x450 (onset_samples 8 at 0.01 rad/s gyro noise and 1 kHz, partial limit 0.815) a
    complete loss, every motor, three noise seeds, instant switch: the lost mode comes before
    the 8th sample, which is 7 ticks after the isolation's (measured 1-5 ticks after it; 7
    on every flight with the step alone), and the estimate kept reads
    the loss within the noise of a single sample (measured 0.965-1.000). Partial losses of
    0.8 times the limit on it stay partial (the early looks' lower bound stays below it)."""
    v = preset("x450")
    det = rate_detector(v, 0.01, 1e-3)
    assert det.onset_samples == 8
    limit = partial_loss_limit(v)
    sigma_1 = det.onset_margin * det.onset_samples / ONSET_Z  # one sample's noise, at most
    scn = PHYSICAL_STUDY.with_(plant=v, observer=observer_for(v, PHYSICAL_STUDY.observer),
                               mssc=mssc_for(v, True), detector=det, duration=22.05,
                               log_every=1, scheme="spin", switch_delay=0.0)
    for k in range(1, 5):
        for seed in range(3):
            r = simulate(scn.with_(faults=Fault(k, 22.0, 1.0), seed=seed))
            mode, t = r.series["mode"], r.series["t_s"]
            first = int(np.argmax((mode >= 1) & (mode <= 4)))
            assert mode[first] == k
            ticks = round((t[first] - r.metrics["detection_time_s"]) / scn.dt)
            assert 0 <= ticks < det.onset_samples - 1, (k, seed, ticks)  # 7: the step's
            assert abs(r.metrics["estimated_loss"] - 1.0) <= ONSET_Z * sigma_1, (k, seed)
    runs = simulate_batch([scn.with_(faults=Fault(k, 22.0, round(0.8 * limit, 2)), seed=s,
                                     duration=22.5, log_every=0)
                           for k in range(1, 5) for s in range(3)])
    for r in runs:
        assert "partly lost" in r.metrics["mode_after_switch"], r.metrics


def test_onset_samples_follows_its_rule():
    """onset_samples: the fewest n with ONSET_Z sqrt(2) sigma / (n dt a_k) <= min(L, 1 - L) / 2,
    a_k the tilt acceleration of losing rotor k in the hover (Vehicle.loss_tilt_acceleration,
    tested on its own in test_vehicle), L the partial-loss limit: the fewest, not just one
    that passes. Hand-checked on `physical`: a = 90.1 rad/s^2, L = 0.665, sigma 0.01 rad/s at
    1 kHz: 3 sqrt(2) 10 / 90.1 / 0.168 = 2.8, so 3."""
    for name in ("physical", "x450", "x500", "crazyflie", "paper"):
        v = preset(name)
        a = min(v.loss_tilt_acceleration(k) for k in range(1, 5))
        limit = partial_loss_limit(v)
        margin = 0.5 * min(limit, 1.0 - limit)
        for sigma, dt in ((0.01, 1e-3), (0.002, 1e-3), (0.01, 2e-3)):
            n = onset_samples(v, sigma, dt)
            z_sigma_1 = ONSET_Z * np.sqrt(2.0) * sigma / (dt * a)  # at one sample
            assert z_sigma_1 / n <= margin * (1 + 1e-12), (name, sigma, dt)
            assert n == 1 or z_sigma_1 / (n - 1) > margin, (name, sigma, dt)
            assert rate_detector(v, sigma, dt).onset_samples == n
            assert rate_detector(v, sigma, dt).onset_margin == pytest.approx(margin, rel=1e-12)
        assert onset_samples(v, 0.0, 1e-3) == 1
    assert onset_samples(preset("physical"), 0.01, 1e-3) == 3
    # A gyro this noisy would need more samples than the bound: the bound (no faster than
    # the low-pass estimate), and the rate detector is still built.
    assert onset_samples(preset("physical"), 50.0, 1e-3) == MAX_ONSET_SAMPLES
    assert rate_detector(preset("physical"), 50.0, 1e-3).onset_samples == MAX_ONSET_SAMPLES


def test_a_complete_loss_is_told_within_onset_samples_ticks():
    """With the onset mean the lost mode comes within onset_samples ticks of the isolation (3 on
    `physical`, noise and gyro clipping on; sooner where its lower bound passes the limit
    first: test_a_complete_loss_is_escalated_before_the_onset_mean_is_complete); with the
    low-pass estimate alone it waits for
    1 - exp(-t / est_tau) to reach the partial limit: about 11 ms (measured 11-12)."""
    v = preset("physical")
    det = rate_detector(v, 0.01, 1e-3)
    scn = PHYSICAL_STUDY.with_(detector=det, duration=22.05, log_every=1, scheme="spin",
                               switch_delay=0.0)
    for k in range(1, 5):
        lost = []
        for d in (det, replace(det, onset_samples=0)):
            r = simulate(scn.with_(faults=Fault(k, 22.0, 1.0), detector=d))
            mode, t = r.series["mode"], r.series["t_s"]
            first = int(np.argmax((mode >= 1) & (mode <= 4)))
            assert 1 <= mode[first] <= 4
            lost.append(t[first] - r.metrics["detection_time_s"])
        assert lost[0] <= (det.onset_samples + 0.5) * 1e-3, (k, lost)
        assert lost[1] >= 0.010, (k, lost)


def _partial_losses(fraction: float, seeds: int, duration: float) -> tuple[float, list[dict]]:
    """`physical`, rate detector with noise, instant switch: every motor loses `fraction` of
    the partial limit at 22 s, for each of `seeds` seeds; (the loss, the flights' metrics)."""
    v = preset("physical")
    sev = round(fraction * partial_loss_limit(v), 2)
    scn = PHYSICAL_STUDY.with_(detector=rate_detector(v, 0.01, 1e-3), duration=duration,
                               log_every=0, scheme="spin")
    runs = simulate_batch([scn.with_(faults=Fault(k, 22.0, sev), seed=s)
                           for k in range(1, 5) for s in range(seeds)])
    return sev, [r.metrics for r in runs]


def test_a_partial_loss_of_half_the_limit_stays_partial():
    """The onset mean must not turn a partial loss into a lost rotor: a loss of half the
    partial limit (0.33 on `physical`), every motor, eight noise seeds: all re-weight
    (mode 'partly lost') and the estimate reads the loss within 0.05."""
    sev, flights = _partial_losses(0.5, 8, 23.0)
    for m in flights:
        assert m["mode_after_switch"] == f"motor {m['fault_motor']} partly lost (re-weighted " \
            "allocation)", m
        assert abs(m["estimated_loss"] - sev) <= 0.05


def test_a_partial_loss_near_the_limit_is_re_weighted_from_the_onset_mean():
    """The re-weighting restarts from the onset mean when it counts, instead of averaging up
    from the estimate at the alarm over 0.5 s: a loss of 0.8 times the partial limit (0.53 on
    `physical`), every motor, five seeds, instant switch: all stay partial and fly on
    (measured RMSE after at most 0.034 m). Before, 12 of these 20 escalated to a lost rotor
    (the low-pass estimate read the under-compensated transient, mean 0.62), and at 0.60 8 of
    20 were lost."""
    sev, flights = _partial_losses(0.8, 5, 30.0)
    for m in flights:
        assert "partly lost" in m["mode_after_switch"] and not m["crashed"], m
        assert m["rmse_post_fault_m"] <= 0.05
        assert abs(m["estimated_loss"] - sev) <= 0.05


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
def test_observer_converges_in_hover(kind):
    vp = PAPER.pack()
    oc = ObserverConfig(kind=kind, limits=False).pack()
    y = np.zeros(12)
    y[E_Z] = 1.0
    w = PAPER.hover_speeds
    ost = np.zeros(N_OBS_STATE)
    observer_init(y, w, vp, 1e-3, ost)
    att = np.zeros(N_ATT)
    euler_trig(y[E_PHI], y[E_THETA], y[E_PSI], att)
    ost[OS_X + E_PHI] += 0.1  # start wrong
    ost[OS_X + E_Z] += 0.2
    errs = []
    for _ in range(1000):
        observer_step(ost, y, att, w, vp, oc, 1e-3)
        errs.append(np.abs(ost[OS_X:OS_X + 12] - y).max())
    assert errs[-1] < 1e-3 * 0.2  # exp(-10 1/s x 1 s) of 0.2 is 9e-6
    assert errs[100] < errs[10] < errs[0]


# measured 0.130-0.140 s and 0.022-0.023 s over the four motors
PAPER_DELAYS = {"theorem1": (0.128, 0.142), "luenberger": (0.021, 0.024)}


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
def test_each_motor_loss_isolated_to_that_motor(kind):
    scns = [Scenario(faults=Fault(k, 22.0), observer=ObserverConfig(kind=kind), duration=22.5,
                     log_every=0) for k in (1, 2, 3, 4)]
    lo, hi = PAPER_DELAYS[kind]
    for k, res in zip((1, 2, 3, 4), simulate_batch(scns), strict=True):
        m = res.metrics
        assert m["detected"] and not m["false_alarm"]
        assert m["isolated_motor"] == k and m["isolation_correct"]
        assert lo <= m["detection_delay_s"] <= hi


def test_theorem1_without_table2_limits_is_blind_for_a_while():
    """The Eq. (18) gain cancels the mismatch: residuals stay tiny until the vehicle is gone."""
    scn = Scenario(faults=Fault(1, 22.0), observer=ObserverConfig(limits=False), duration=22.2,
                   scheme="mssc", log_every=1)
    res = simulate(scn)
    s = res.series
    after = (s["t_s"] > 22.0) & (s["t_s"] < 22.15)
    assert np.abs(s["r2_rad"][after]).max() < 0.02
    assert not res.metrics["detected"]


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
def test_no_false_alarm_on_fault_free_paper_path(kind):
    m = simulate(Scenario(observer=ObserverConfig(kind=kind), log_every=0)).metrics
    assert not m["detected"] and not m["false_alarm"] and not m["crashed"]


def test_complete_loss_detected_on_every_preset_within_50_ms():
    """Issue target: each motor, three fault times, noise: detected, isolated, <= 50 ms."""
    scns, keys = [], []
    for name in PRESET_NAMES:
        v = preset(name)
        base = PHYSICAL_STUDY.with_(plant=v, mssc=mssc_gains(v), scheme="aftc", log_every=0,
                                    observer=observer_gains(v, PHYSICAL_STUDY.observer))
        for k in (1, 2, 3, 4):
            for t in (14.0, 23.0, 31.0):
                scns.append(base.with_(faults=Fault(k, t), duration=t + 0.3))
                keys.append((name, k))
    for (name, k), res in zip(keys, simulate_batch(scns), strict=True):
        m = res.metrics
        assert m["isolated_motor"] == k and not m["false_alarm"], (name, k)
        # measured 17-39 ms over presets, motors and fault times
        assert m["detection_delay_s"] <= 0.050, (name, k, m["detection_delay_s"])


def test_rate_threshold_rule_matches_the_filtered_noise_it_is_built_on():
    """rate_detector's sigma_a (differenced white gyro noise through the innovation's
    low-pass) against the same filter run on 200,000 samples of noise (independent check)."""
    v = preset("physical")
    dt, sigma = 1e-3, 0.01
    det = rate_detector(v, sigma, dt)
    rng = np.random.default_rng(3)
    w = sigma * rng.standard_normal(200_001)
    a = dt / (det.rate_tau + dt)
    y, out = 0.0, np.empty(200_000)
    for i, d in enumerate(np.diff(w) / dt):
        y += a * (d - y)
        out[i] = y
    g = np.linalg.norm(v.torque_per_thrust() @ np.linalg.inv(v.inertia_matrix).T, axis=1)
    hover = v.thrust_coefficients * v.hover_speeds**2
    sigma_s = np.std(out[1000:]) / np.min(hover * g)
    assert det.loss_threshold == pytest.approx(6.0 * sigma_s, rel=0.03)  # measured 0.4 %
    assert rate_detector(v, 0.0, dt).loss_threshold == 0.1  # the floor


@pytest.mark.parametrize("name", ["physical", "x450", "x500", "crazyflie"])
def test_rate_detector_isolates_every_motor_within_a_few_ms(name):
    """Noise, gyro bias and light gusts; each motor cut at hover: detected 1-3 ms after (the
    rotor's thrust decays with the motor lag), right motor, no alarm before."""
    v = preset(name)
    base = PHYSICAL_STUDY.with_(
        plant=v, mssc=mssc_gains(v), observer=observer_gains(v, PHYSICAL_STUDY.observer),
        detector=rate_detector(v, 0.01, 1e-3), duration=13.0, log_every=0, faults=(),
        path=CirclePath(), wind=WindConfig(mean_speed_m_s=2.0, turbulence="light"),
        sensors=SensorConfig(angle_noise_rad=0.002, rate_noise_rad_s=0.01,
                             gyro_bias_rad_s=0.001))
    res = simulate_batch([base.with_(faults=Fault(k, 12.0), seed=k) for k in (1, 2, 3, 4)])
    for k, r in zip((1, 2, 3, 4), res, strict=True):
        m = r.metrics
        assert not m["false_alarm"] and m["isolated_motor"] == k, (name, k)
        assert 0.0 < m["detection_delay_s"] < 0.005, (name, k)


def test_rate_detector_has_no_false_alarm_in_gusty_healthy_flights():
    """24 healthy 50 s flights on `physical` under moderate gusts with 5 % model error (the
    benchmark's 1,000-flight count is in the closing note, not in the suite)."""
    v = preset("physical")
    unc = Uncertainty(mass=0.02, inertia=0.05, thrust_factor=0.03, drag_factor=0.05,
                      motor_time_constant=0.05)
    scns = []
    for i in range(24):
        rng = np.random.default_rng([5, i])
        scns.append(PHYSICAL_STUDY.with_(
            plant=unc.sample(v, rng), model=v, faults=(), seed=i, log_every=0,
            detector=rate_detector(v, 0.01, 1e-3),
            wind=WindConfig(mean_speed_m_s=float(rng.uniform(0, 3)), turbulence="moderate",
                            mean_direction_rad=float(rng.uniform(0, 6))),
            path=PATH_NAMES[("paper", "figure8", "circle")[i % 3]]))
    res = simulate_batch(scns)
    assert sum(r.metrics["false_alarm"] for r in res) == 0
    assert not any(r.metrics["crashed"] for r in res)
    # The same flights with the threshold at a tenth do alarm: the test can fail.
    low = [s.with_(detector=replace(s.detector, loss_threshold=0.0178)) for s in scns[:6]]
    assert sum(r.metrics["false_alarm"] for r in simulate_batch(low)) >= 3


def test_partial_loss_limit_rule_and_escalation_to_a_lost_rotor():
    """limit = 1 - (O_hover / (0.9 O_max))^2: 0.665 on `physical`, 0.292 on the x500 (hover at
    75 % of its top speed). A 60 % loss on the x500 exceeds it: re-weighting is tried first
    only if the early estimate is small, and the mode ends in 'motor lost'."""
    p, x5 = preset("physical"), preset("x500")
    for v, want in ((p, 0.665), (x5, 0.292)):
        ratio = max(v.hover_speeds) / (0.9 * v.speed_max_rad_s)
        assert partial_loss_limit(v) == pytest.approx(1 - ratio**2, rel=1e-12)
        assert partial_loss_limit(v) == pytest.approx(want, abs=0.001)
    scn = PHYSICAL_STUDY.with_(detector=rate_detector(p, 0.01, 1e-3), duration=30.0,
                               log_every=0)
    half = simulate(scn.with_(faults=Fault(2, 22.0, 0.5))).metrics
    assert half["mode_after_switch"].startswith("motor 2 partly lost")
    assert half["estimated_loss"] == pytest.approx(0.5, abs=0.05)
    most = simulate(scn.with_(faults=Fault(2, 22.0, 0.85))).metrics
    assert most["mode_after_switch"] == "motor 2 lost" and not most["crashed"]


def test_rate_detector_is_armed_after_arm_s():
    """A 40 % loss during the first second (take-off) is flagged as soon as the detector is
    armed; arm_s = 0 flags it within milliseconds."""
    v = preset("physical")
    base = PHYSICAL_STUDY.with_(detector=rate_detector(v, 0.01, 1e-3), faults=Fault(1, 0.5, 0.4),
                                duration=1.5, log_every=0)
    m = simulate(base).metrics
    assert 1.0 <= m["detection_time_s"] < 1.01 and m["isolated_motor"] == 1
    m0 = simulate(base.with_(detector=replace(base.detector, arm_s=0.0))).metrics
    assert 0.5 < m0["detection_time_s"] < 0.505 and m0["isolated_motor"] == 1


@pytest.mark.parametrize("term", [DS_MODEL, DS_JERK])
def test_rate_threshold_adapts_to_the_model_acceleration_and_its_change(term):
    """The rate kind's test is s - u (|m| + |j| tau_m) >= threshold, with s, m, j the lost
    fractions that explain the residual, the model's acceleration and its change per second
    along rotor 1's signature; tau_m = 1 / min(k_up, k_down). A residual 10 % of the margin
    above the adapted threshold is flagged, 10 % below it is not (x450: g_1 has three
    unequal components, so a wrong slot moves the margin)."""
    vp = preset("x450").pack()
    g = vp[V_SIG:V_SIG + 3]
    assert len({round(abs(c), 6) for c in g}) == 3
    hover = vp[V_B] * vp[V_HOVER] ** 2
    tau_m = 1.0 / min(vp[V_KM_UP], vp[V_KM_DOWN])
    unc, thr, margin = 0.2, 0.15, 0.1
    size = margin / unc / (tau_m if term == DS_JERK else 1.0)  # the fraction that gives margin
    dc = DetectorConfig(kind="rate", loss_threshold=thr, model_uncertainty=unc).pack()
    for above, want in ((0.1, 1.0), (-0.1, 0.0)):
        for sign in (1.0, -1.0):  # |m|, |j|: a rotor speeding up or slowing down
            ds = np.zeros(N_DET_STATE)
            ds[DS_RATE:DS_RATE + 3] = -(thr + margin * (1.0 + above)) * hover * g
            ds[term:term + 3] = -sign * size * hover * g
            rate_detector_step(ds, np.zeros(4), 2.0, dc, vp)
            assert ds[DS_DETECTED] == want, (above, sign)
            assert ds[DS_MOTOR] == (1.0 if want else 0.0)


def test_estimated_loss_in_a_lost_mode_is_the_estimate_the_switch_was_made_on():
    """Once a rotor is commanded off its loss is unobservable: estimated_loss is the estimate
    the escalation to 'lost' was made on, the onset mean (quadftc.fdi.detection) after
    onset_samples ticks, or so far if its lower bound escalated sooner (`switch_estimate`):
    the loss itself within the step's noise bound margin / ONSET_Z (0.056 on `physical`;
    measured 0.963-1.000 for complete losses, 0.841-0.860 for 85 %; 0.991-1.000 for complete
    losses before the early escalation).
    Until 2026-12-15 it read the spin-down (0.0-0.39), then the low-pass estimate at the
    partial limit (0.665-0.691)."""
    v = preset("physical")
    det = rate_detector(v, 0.01, 1e-3)
    scn = PHYSICAL_STUDY.with_(detector=det, duration=23.0, log_every=0)
    limit = partial_loss_limit(v)
    noise = 0.5 * min(limit, 1.0 - limit) / ONSET_Z
    for k in range(1, 5):
        for sev in (1.0, 0.85):
            m = simulate(scn.with_(faults=Fault(k, 22.0, sev))).metrics
            assert m["mode_after_switch"] == f"motor {k} lost"
            assert abs(m["estimated_loss"] - sev) <= noise, (k, sev)
        # Without the onset mean: the low-pass estimate as it reached the limit.
        slow = simulate(scn.with_(faults=Fault(k, 22.0, 1.0),
                                  detector=replace(det, onset_samples=0))).metrics
        assert limit <= slow["estimated_loss"] <= limit + 0.05
        # Detected but not yet switched at the end: the estimator, still running, reads the
        # loss itself (est_tau 10 ms; measured 0.969-0.974 at 0.1 s, before the tumble).
        late = simulate(scn.with_(faults=Fault(k, 22.0, 1.0), switch_delay=5.0,
                                  duration=22.1)).metrics
        assert late["switch_time_s"] is None and late["isolated_motor"] == k
        assert late["estimated_loss"] >= 0.95
