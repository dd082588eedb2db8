"""Rotor faults: each type's effect on the plant, the --fault parser, validation, metrics."""

import numpy as np
import pytest

from quadftc import Fault, InputError, Scenario, preset, simulate
from quadftc.plant.faults import fault_step, pack_faults, parse_fault_arg
from quadftc.plant.model import NX, X_ROTOR

HOVER = 400.0


def timeline(faults, ts, cmd=HOVER, rotor=HOVER):
    """eff and motor commands over times ts for a constant command (fresh fault state)."""
    fp = pack_faults(tuple(faults))
    fs = np.full(8, np.nan)
    x = np.zeros(NX)
    x[X_ROTOR:] = rotor
    effs, cmds = [], []
    for t in ts:
        eff = np.ones(4)
        c = np.full(4, cmd)
        fault_step(fp, t, x, fs, eff, c)
        effs.append(eff.copy())
        cmds.append(c.copy())
    return np.array(effs), np.array(cmds)


def test_loss_takes_its_fraction_from_onset_until_the_end():
    eff, _ = timeline([Fault(2, at=1.0, severity=0.3, until=2.0)], [0.5, 1.0, 1.5, 2.0, 2.5])
    np.testing.assert_allclose(eff[:, 1], [1.0, 0.7, 0.7, 1.0, 1.0])
    assert np.all(eff[:, [0, 2, 3]] == 1.0)


def test_off_is_complete_loss():
    eff, _ = timeline([Fault(4, at=1.0, type="off")], [0.9, 1.0, 5.0])
    np.testing.assert_array_equal(eff[:, 3], [1.0, 0.0, 0.0])


def test_intermittent_follows_period_and_duty():
    ts = np.arange(1.0, 3.0, 0.05)
    eff, _ = timeline([Fault(1, at=1.0, type="intermittent", period=0.5, duty=0.3)], ts)
    phase = ((ts - 1.0) / 0.5) % 1.0
    np.testing.assert_array_equal(eff[:, 0], np.where(phase < 0.3 - 1e-12, 0.0, 1.0))
    assert 0.25 < np.mean(eff[:, 0] == 0.0) < 0.35


def test_degrading_ramps_to_its_severity():
    ts = np.array([1.0, 1.5, 2.0, 3.0, 5.0])
    eff, _ = timeline([Fault(3, at=1.0, type="degrading", severity=0.8, ramp=2.0)], ts)
    np.testing.assert_allclose(eff[:, 2], [1.0, 0.8, 0.6, 0.2, 0.2])  # lost 0.8 (t - 1) / 2


def test_stuck_holds_the_speed_at_onset_whatever_is_commanded():
    fp = pack_faults((Fault(1, at=1.0, type="stuck"),))
    fs = np.full(8, np.nan)
    x = np.zeros(NX)
    for t, rotor, cmd in ((0.5, 380.0, 390.0), (1.0, 412.0, 300.0), (2.0, 405.0, 700.0)):
        x[X_ROTOR] = rotor
        eff, c = np.ones(4), np.full(4, cmd)
        fault_step(fp, t, x, fs, eff, c)
        expected = cmd if t < 1.0 else 412.0  # the rotor's own speed at onset
        assert c[0] == expected and np.all(c[1:] == cmd) and np.all(eff == 1.0)


def test_stuck_at_a_speed_and_several_faults():
    eff, c = timeline([Fault(2, at=1.0, type="stuck", speed=0.0), Fault(3, at=2.0, severity=0.5)],
                      [1.5, 2.5])
    assert c[0, 1] == 0.0 and eff[0, 2] == 1.0
    assert c[1, 1] == 0.0 and eff[1, 2] == 0.5


def test_two_faults_on_one_rotor_multiply():
    eff, _ = timeline([Fault(1, at=0.0, severity=0.5), Fault(1, at=0.0, severity=0.5)], [1.0])
    assert eff[0, 0] == 0.25


PARSE = [
    ("motor=2,type=stuck,at=22", Fault(2, at=22.0, type="stuck")),
    ("motor=1", Fault(1)),
    ("motor=3, type=loss, severity=0.4, at=15, until=25", Fault(3, 15.0, 0.4, until=25.0)),
    ("motor=4,type=intermittent,period=0.2,duty=0.5,at=5",
     Fault(4, 5.0, type="intermittent", period=0.2, duty=0.5)),
    ("motor=1,type=degrading,ramp=3,severity=0.9",
     Fault(1, severity=0.9, type="degrading", ramp=3.0)),
    ("motor=2,type=stuck,speed=0", Fault(2, type="stuck", speed=0.0)),
]


@pytest.mark.parametrize("text,fault", PARSE)
def test_fault_argument_parser(text, fault):
    assert parse_fault_arg(text) == fault


PARSE_BAD = [
    ("type=off", "'motor' is required"),
    ("motor=5", "motor"),
    ("motor=1.5", "motor"),
    ("motor=1,colour=red", "keys motor"),
    ("motor=1,at=x", "at must be a number"),
    ("motor=1,at=1,at=2", "given twice"),
    ("motor=1,type=explode", "type"),
    ("motor=1,type=stuck,severity=0.5", "'severity' does not apply to type 'stuck'"),
    ("motor=1,type=loss,period=1", "'period' does not apply"),
    ("motor=1,type=intermittent", "needs 'period'"),
    ("motor=1,type=degrading", "needs 'ramp'"),
    ("motor=1,at=10,until=5", "must come after"),
    ("motor=1,severity=1.5", "severity"),
    ("motor=1,at=-1", "at"),
    ("motor=1,at=inf", "at"),
    ("motor=1,type=intermittent,period=1,duty=1", "duty"),
]


@pytest.mark.parametrize("text,needle", PARSE_BAD)
def test_fault_argument_errors_name_the_value(text, needle):
    with pytest.raises(InputError, match=needle):
        parse_fault_arg(text)


def test_metrics_list_the_faults_and_score_the_first():
    scn = Scenario(plant=preset("physical"), duration=24.0, log_every=0,
                   faults=(Fault(3, at=21.0, type="off"), Fault(1, at=20.0, severity=0.6)))
    m = simulate(scn).metrics
    assert m["faults"] == [{"motor": 3, "type": "off", "at_s": 21.0},
                           {"motor": 1, "type": "loss", "at_s": 20.0, "severity": 0.6}]
    assert m["fault_motor"] == 1 and m["fault_time_s"] == 20.0  # the earliest onset


def test_scenario_checks_faults_against_the_flight_and_vehicle():
    with pytest.raises(ValueError, match="outside the run"):
        Scenario(faults=Fault(1, at=60.0), duration=50.0)
    with pytest.raises(ValueError, match="speed_max_rad_s"):
        Scenario(faults=Fault(1, type="stuck", speed=2000.0))  # paper rotors reach 900 rad/s
    with pytest.raises(ValueError, match=r"phase of 0\.0005 s, shorter than one step"):
        Scenario(faults=Fault(1, at=5.0, type="intermittent", period=0.001, duty=0.5))
    with pytest.raises(ValueError, match=r"period 0\.01 s with duty 0\.95 has a phase of "
                                         r"0\.0005 s"):
        Scenario(faults=Fault(1, at=5.0, type="intermittent", period=0.01, duty=0.95))
    Scenario(faults=Fault(1, at=5.0, type="intermittent", period=0.002, duty=0.5))  # 1 ms each
    with pytest.raises(ValueError, match="at most 8 faults"):
        Scenario(faults=tuple(Fault(1 + i % 4, at=1.0 + i) for i in range(9)))


def test_gusts_keep_the_dryden_intensity_and_correlation():
    """The discrete first-order gust g(n+1) = a g(n) + sigma sqrt(1 - a^2) xi: stationary
    standard deviation sigma and lag-one correlation a = exp(-V dt / L) on each axis
    (200,000 steps of 0.1 s: over seeds 0-9 sigma came within 0.7 % and a within 0.0033)."""
    from numba import njit

    from quadftc.plant.disturbances import W_L_U, W_SIG_U, W_V, WindConfig, wind_init, wind_step

    wc = WindConfig(mean_speed_m_s=5.0, turbulence="moderate").pack()
    dt, n = 0.1, 200_000

    @njit
    def fly(wc, seed_rng, n):
        gust, wind = np.zeros(3), np.zeros(3)
        wind_init(wc, gust, seed_rng)
        out = np.zeros((n, 3))
        for k in range(n):
            wind_step(wc, gust, dt, seed_rng, wind)
            out[k] = gust
        return out

    g = fly(wc, np.random.default_rng(3), n)
    for i in range(3):
        a = np.exp(-wc[W_V] * dt / wc[W_L_U + i])
        assert np.std(g[:, i]) == pytest.approx(wc[W_SIG_U + i], rel=0.03)
        assert np.corrcoef(g[:-1, i], g[1:, i])[0, 1] == pytest.approx(a, abs=0.01)


def test_gusts_start_from_their_stationary_distribution():
    """wind_init draws each axis's first gust from N(0, sigma_i^2), sigma_i the axis's own
    Dryden intensity (20,000 draws: the std of a std estimate is 0.5 %, 3 % is six of it)."""
    from numba import njit

    from quadftc.plant.disturbances import W_SIG_U, WindConfig, wind_init

    wc = WindConfig(mean_speed_m_s=5.0, turbulence="severe", altitude_m=20.0).pack()
    assert len({round(s, 9) for s in wc[W_SIG_U:W_SIG_U + 3]}) >= 2  # axes differ

    @njit
    def draws(wc, rng, n):
        out, gust = np.zeros((n, 3)), np.zeros(3)
        for k in range(n):
            wind_init(wc, gust, rng)
            out[k] = gust
        return out

    g = draws(wc, np.random.default_rng(5), 20_000)
    for i in range(3):
        assert np.mean(g[:, i]) == pytest.approx(0.0, abs=5 * wc[W_SIG_U + i] / np.sqrt(20_000))
        assert np.std(g[:, i]) == pytest.approx(wc[W_SIG_U + i], rel=0.03)
