"""The spinning controller's path feedforward: the body drag at the path's velocity and the
thrust axis's lag times the path's jerk (SpinConfig.feedforward, docs/spinning-flight.md 5)."""

import numpy as np
import pytest

from quadftc import Fault, SpinConfig, preset, simulate_batch
from quadftc.control import spinning as S
from quadftc.paths import CirclePath, Figure8Path
from quadftc.studies.envelope import envelope_setting

PHYSICAL = preset("physical")
X450 = preset("x450")


def _steady_design(v, lost=1):
    cfg = SpinConfig()
    rs, points, K, _, _ = S._tables(v, lost, cfg)
    i = int(np.argmin(np.abs(np.abs(rs) - S.flown_spin(v, lost, cfg)[0])))
    return points[i], K[i], rs, points, K


@pytest.mark.parametrize("name", ["physical", "x450"])
def test_direction_lag_is_the_simulated_linear_loops_lag(name):
    """Integrate the design's closed loop e' = ... + R^T n_des' in the body with a constant
    earth-frame n_des' (it turns at -w_n in the body), rotate the error back to the earth:
    its mean over whole spin periods is tau n_des', the part across it 0."""
    d, k, *_ = _steady_design(preset(name))
    m, n = d.m, 4 + d.m
    gains = np.zeros((m, n))
    gains[:, :4], gains[:, 4:] = k[:m, :4], k[:m, 4:4 + m]
    a_cl = d.A - d.B @ gains
    w_n = float(np.asarray(d.hover.rates) @ d.axis)
    c = np.array([0.3, -0.1])  # n_des' in the earth frame [rad/s]

    def rot(a):
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    def f(t, z):
        dz = a_cl @ z
        dz[2:4] += rot(-w_n * t) @ c
        return dz

    dt, z, t = 1e-4, np.zeros(n), 0.0
    period = 2 * np.pi / abs(w_n)
    settle = 3.0  # s: the slowest root is above 3 1/s on both vehicles
    errs = []
    while t < settle + 4 * period:
        k1 = f(t, z)
        k2 = f(t + dt / 2, z + dt / 2 * k1)
        k3 = f(t + dt / 2, z + dt / 2 * k2)
        k4 = f(t + dt, z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        if t >= settle:
            errs.append(rot(w_n * t) @ z[2:4])
    mean = np.mean(errs, axis=0)
    tau = S.direction_lag(d, k)
    along = mean @ c / (c @ c)
    across = (mean @ np.array([-c[1], c[0]])) / (c @ c)
    assert 0.05 < tau < 0.5
    assert along == pytest.approx(tau, rel=2e-3)
    assert abs(across) < 2e-3 * tau


def test_direction_lag_is_inf_for_an_unstable_loop():
    d, k, *_ = _steady_design(PHYSICAL)
    assert np.isinf(S.direction_lag(d, np.zeros_like(k)))  # no feedback: the spin's own roots


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_packed_lag_is_the_steady_spins(lost):
    """Each lost rotor's block holds the lag of its own table at the spin it settles at
    (`physical`'s pairs spin opposite ways: motors 1, 3 at +25, 2, 4 at -25 rad/s)."""
    cfg = SpinConfig()
    d, k, rs, points, K = _steady_design(PHYSICAL, lost)
    assert abs(d.r) == pytest.approx(S.flown_spin(PHYSICAL, lost, cfg)[0], abs=1.0)
    lag = S.pack_spin(PHYSICAL, cfg)[S.S_BLOCKS + (lost - 1) * S.N_BLOCK + S.B_LAG]
    assert lag == pytest.approx(S.direction_lag(d, k), rel=1e-12)
    assert lag == S.steady_lag(S.flown_spin(PHYSICAL, lost, cfg)[0], rs, points, K,
                               S.lag_limit(cfg))
    assert lag == pytest.approx(0.162, abs=0.001)  # measured 0.162 s on every motor


def test_feedforward_is_packed_as_configured():
    assert S.pack_spin(PHYSICAL, SpinConfig())[S.S_FEEDFORWARD] == 1.0
    assert S.pack_spin(PHYSICAL, SpinConfig(feedforward=False))[S.S_FEEDFORWARD] == 0.0


def test_a_lag_past_the_limit_is_not_fed_forward():
    r = S.flown_spin(PHYSICAL, 1, SpinConfig())[0]
    _, _, rs, points, K = _steady_design(PHYSICAL)
    assert S.steady_lag(r, rs, points, K, 1.0) > 0.1
    assert S.steady_lag(np.nan, rs, points, K, 1.0) == 0.0  # a spin that does not settle
    assert S.steady_lag(r, rs, points, K, 0.1) == 0.0  # a limit below physical's 0.162 s


def test_lag_limit_is_the_position_loops_slowest_time_constant():
    """Defaults: s^3 + 4.5 s^2 + 6 s + 2.5 = (s + 1)^2 (s + 2.5), 1 s. Without the
    integrator, s^2 + 4.5 s + 6 has its roots at -2.25 +- 0.97j: 1 / 2.25 s. A loop with
    roots -10 (kp 300, kd 30, ki 1000: (s + 10)^3) packs no lag for physical's 0.162 s."""
    assert S.lag_limit(SpinConfig()) == pytest.approx(1.0, rel=1e-9)
    assert S.lag_limit(SpinConfig(ki=0.0)) == pytest.approx(1 / 2.25, rel=1e-9)
    fast = SpinConfig(kp=300.0, kd=30.0, ki=1000.0)
    assert S.lag_limit(fast) == pytest.approx(0.1, rel=1e-4)
    assert S.pack_spin(PHYSICAL, fast)[S.S_BLOCKS + S.B_LAG] == 0.0


def _steady_errors(v, path, on):
    scn = envelope_setting(v, path).with_(faults=(Fault(1, 22.0),), duration=50.0)
    scns = [scn.with_(spin=SpinConfig(feedforward=f)) for f in on]
    return [r.metrics["steady_error_m"] for r in simulate_batch(scns)]


def test_drag_feedforward_takes_out_the_slow_circles_error():
    """At 0.5 m/s the path's jerk is small (v^3 / R^2) and the drag (0.2 m/s^2 per m/s on
    `physical`) makes most of the steady error: measured 0.0094 m without, 0.0008 m with."""
    off, on = _steady_errors(PHYSICAL, CirclePath(speed_m_s=0.5), (False, True))
    assert off > 0.006
    assert on < 0.002


def test_lag_feedforward_takes_out_the_figure_eights_error():
    """On the figure-eight (peak 2.2 m/s) the axis's lag dominates: measured 0.0585 -> 0.0092
    m on `physical`, 0.080 -> 0.030 m on the x450 (the drag alone: 0.107 and 0.092 m)."""
    off, on = _steady_errors(PHYSICAL, Figure8Path(), (False, True))
    assert off > 0.04
    assert on < 0.015
    off, on = _steady_errors(X450, Figure8Path(), (False, True))
    assert off > 0.06
    assert on < 0.045
