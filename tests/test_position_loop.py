"""The spinning controller's position loop: its integral gain rule and what the integrator
removes (a constant force the model does not know)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadftc import PATH_NAMES, Fault, SpinConfig, preset, simulate
from quadftc._schema import replace
from quadftc.control.gains import mssc_gains
from quadftc.control.spinning import (
    default_ki,
    double_root_ki,
    loop_rate,
    vertical_integrator_start,
)
from quadftc.plant.disturbances import WindConfig
from quadftc.simulation import LOG_COLUMNS
from quadftc.studies.scenarios import PHYSICAL_STUDY

COL = {c: k for k, c in enumerate(LOG_COLUMNS)}


def _roots(kp, kd, ki):
    return np.sort_complex(np.roots([1.0, kd, kp, ki]))


@settings(max_examples=60, deadline=None)
@given(kp=st.floats(0.5, 50.0), ratio=st.floats(1.05, 4.0))
def test_double_root_ki_puts_two_roots_together_on_the_real_axis(kp, ratio):
    kd = float(np.sqrt(3.0 * kp * ratio))  # kd^2 > 3 kp
    ki = double_root_ki(kp, kd)
    r = _roots(kp, kd, ki)
    scale = kd
    assert np.all(np.abs(r.imag) < 1e-4 * scale) and np.all(r.real < 0.0)
    gaps = np.abs(np.diff(np.sort(r.real)))
    assert gaps.min() < 1e-4 * scale  # a double root
    # Of the real-rooted gains it has the fastest slowest root: a little more ki leaves the
    # real axis, a little less slows the slowest root.
    assert np.abs(_roots(kp, kd, ki * 1.01).imag).max() > 1e-3 * scale
    assert loop_rate(kp, kd, ki * 0.99) < loop_rate(kp, kd, ki)


def test_default_gains_give_roots_at_one_one_and_two_and_a_half():
    cfg = SpinConfig()
    assert cfg.ki is None  # the rule, applied to whatever kp and kd are
    # (s + 1)^2 (s + 2.5) = s^3 + 4.5 s^2 + 6 s + 2.5
    assert (cfg.kp, cfg.kd, cfg.integral_gain) == (6.0, 4.5, 2.5)
    assert loop_rate(cfg.kp, cfg.kd, cfg.integral_gain) == pytest.approx(1.0, abs=1e-6)
    # The vertical loop's roots are vertical_scale (2) times these: its time constant 0.5 s.
    assert vertical_integrator_start(cfg) == pytest.approx(cfg.boost_time + 0.5, abs=1e-6)
    one = replace(cfg, vertical_scale=1.0)
    assert vertical_integrator_start(one) == pytest.approx(cfg.boost_time + 1.0, abs=1e-6)


@settings(max_examples=80, deadline=None)
@given(kp=st.floats(0.5, 50.0), ratio=st.floats(0.2, 4.0))
def test_default_ki_decays_fastest_of_every_stable_integral_gain(kp, ratio):
    """Over kd^2 / (3 kp) from 0.2 to 4 (both sides of the double root's limit), no ki on a
    grid of 400 up to the Routh bound kp kd gives a faster slowest root than the rule's."""
    kd = float(np.sqrt(3.0 * kp * ratio))
    best = loop_rate(kp, kd, default_ki(kp, kd))
    assert best > 0.0
    grid = np.linspace(0.0, kp * kd, 402)[1:-1]
    assert max(loop_rate(kp, kd, k) for k in grid) <= best * (1.0 + 1e-6)
    if ratio < 1.0:  # three roots on the line Re s = -kd / 3
        assert best == pytest.approx(kd / 3.0, rel=1e-6)


def test_the_rule_follows_a_users_kp_and_kd_and_a_given_ki_is_kept():
    # (s + 1)^2 (s + 4): kd 6, kp 9, ki 4
    assert SpinConfig(kp=9.0, kd=6.0).integral_gain == pytest.approx(4.0, rel=1e-12)
    # kd^2 < 3 kp: roots -2/3 and -2/3 +- j sqrt(6 - 4/3), ki = 2/3 (6 - 8/9)
    assert SpinConfig(kd=2.0).integral_gain == pytest.approx(2.0 / 3.0 * (6.0 - 8.0 / 9.0))
    assert replace(SpinConfig(ki=1.0), kp=9.0, kd=6.0).integral_gain == 1.0
    # continuous where the two forms meet (kd^2 = 3 kp): kd^3 / 27
    assert default_ki(12.0, 6.0) == pytest.approx(8.0)  # double_root_ki's branch
    assert 6.0 / 3.0 * (12.0 - 8.0) == pytest.approx(8.0)  # the other branch's formula there


def test_double_root_ki_rejects_an_underdamped_pd_naming_it():
    with pytest.raises(ValueError, match="kd\\^2 = 4 < 3 kp = 18"):
        double_root_ki(6.0, 2.0)


@pytest.mark.parametrize("ki", [27.0, 30.0])
def test_an_unstable_position_loop_is_refused_naming_it(ki):
    # Routh: ki < kp kd = 27 for the defaults; at 27 a root pair sits on the imaginary axis.
    assert loop_rate(6.0, 4.5, 26.9) > 0.0 and loop_rate(6.0, 4.5, 27.1) == 0.0
    with pytest.raises(ValueError, match=f"ki={ki:g} must be below kp\\*kd=27"):
        SpinConfig(ki=ki)


@pytest.mark.parametrize("gains", [{"kd": 0.0}, {"kp": 0.0}, {"kp": 0.0, "kd": 0.0, "ki": 0.0},
                                   {"kd": 0.0, "ki": 0.0}])
def test_a_position_loop_that_cannot_return_to_the_path_is_refused_naming_it(gains):
    """kd = 0: s^2 + kp is an undamped oscillation (with ki = 0 the PD part alone); kp = 0:
    nothing pulls the position back. Before, kd = 0 with ki = 0 was flown."""
    name = "kp" if "kp" in gains else "kd"
    with pytest.raises(ValueError, match=f"SpinConfig {name}=0 must be above 0"):
        SpinConfig(**gains)
    assert SpinConfig(kp=1e-3, kd=1e-3, ki=0.0).kd == 1e-3  # small but positive: accepted


def test_a_loop_without_integrator_never_starts_the_vertical_one():
    assert loop_rate(6.0, 4.5, 0.0) == 0.0
    assert vertical_integrator_start(replace(SpinConfig(), ki=0.0)) == np.inf


def _offset(name: str, disturb: str, ki: float | None = None,
            vertical_scale: float | None = None) -> tuple[float, float]:
    """Mean position error [m] 5-8 s and 12-15 s after a loss at 12 s in a hover, with a
    constant force the controller's model lacks: the plant's thrust 10 % low (vertical) or a
    3 m/s mean wind (horizontal, along x)."""
    v = preset(name)
    scn = PHYSICAL_STUDY.with_(plant=v, model=v, mssc=mssc_gains(v), path=PATH_NAMES["hover"],
                               duration=27.0, log_every=1, faults=Fault(1, 12.0))
    if ki is not None:
        scn = scn.with_(spin=replace(scn.spin, ki=ki))
    if vertical_scale is not None:
        scn = scn.with_(spin=replace(scn.spin, vertical_scale=vertical_scale))
    if disturb == "thrust":
        scn = scn.with_(plant=replace(v, thrust_coefficient=0.9 * v.thrust_coefficient))
        axis = "z"
    else:
        scn = scn.with_(wind=WindConfig(mean_speed_m_s=3.0))
        axis = "x"
    res = simulate(scn)
    assert not res.metrics["crashed"]
    log = res.log
    err = log[:, COL[f"{axis}_m"]] - log[:, COL[f"{axis}_ref_m"]]
    t = log[:, 0] - 12.0
    return (float(abs(err[(t > 5.0) & (t < 8.0)].mean())),
            float(abs(err[(t > 12.0) & (t < 15.0)].mean())))


@pytest.mark.parametrize("name", ["physical", "x450"])
@pytest.mark.parametrize("disturb", ["thrust", "wind"])
def test_the_integrator_removes_a_constant_force_in_spinning_flight(name, disturb):
    """Without integration a 10 % thrust shortfall leaves 0.17-0.20 m of height offset
    (0.98 m/s^2 / kp; measured with the integrator confined to 0.1 m, before 2026-12-21) and
    a 3 m/s wind 0.16 m on the x450. Measured with the rule: at most 0.027 m 5-8 s after the
    loss (the wind's at most 0.0045 m), at most 0.0013 m 12-15 s after; with the old ki =
    0.8, 0.04-0.19 and 0.014-0.099 m. With the stiffer vertical loop (SpinConfig.
    vertical_scale 2, 2026-12-24) the thrust's at most 0.0015 m 5-8 s after, the wind's
    0.0048 m (`physical`'s 0.0012 -> 0.0041 m)."""
    early, late = _offset(name, disturb)
    # The horizontal integrators run from the switch: made to wait like the vertical one,
    # the wind's offset 5-8 s after was 0.010-0.018 m.
    assert early < (0.04 if disturb == "thrust" else 0.008)
    assert late < 0.005


def test_the_old_integral_gain_leaves_the_thrust_offset_for_seconds():
    """The same flight with ki = 0.8 (roots -0.15, -2.2 +- 0.9j, with one loop for all three
    axes): the offset decays in 7 s, so the bound above is the rule's doing and not the
    loop's proportional part. Measured: 0.182 / 0.088 m against the rule's 0.022 / 0.000."""
    early, late = _offset("physical", "thrust", ki=0.8, vertical_scale=1.0)
    rule_early, rule_late = _offset("physical", "thrust", vertical_scale=1.0)
    assert early > 0.1 and late > 0.02
    assert early > rule_early + 0.02 and late > rule_late + 0.005


def test_the_old_integral_gain_leaves_an_offset_under_the_stiffer_vertical_loop_too():
    """vertical_scale 2 (ki x 8, kp x 4 vertically) makes the old ki's offset smaller and
    shorter, but still above the rule's. Measured: 0.028 / 0.0035 m against 0.0001 / 0.000
    (0.045 / 0.009 m before the twenty-third session's separate stiff integral and its
    vertical start 0.5 s sooner)."""
    early, late = _offset("physical", "thrust", ki=0.8, vertical_scale=2.0)
    rule_early, rule_late = _offset("physical", "thrust", vertical_scale=2.0)
    assert early > rule_early + 0.02 and late > rule_late + 0.002


def test_a_users_slower_loop_keeps_the_integrators_authority():
    """kp 4, kd 8: the rule gives ki 0.517, and the integral must reach 0.98 / 0.517 = 1.9 m s
    to cancel a 10 % thrust shortfall. Clamped at 1 m s (before 2026-12-21, thirteenth
    session) it stopped there, and the height offset stayed at 0.143 m to the end (0.177 m on
    the x450; measured). Clamped at INT_AUTHORITY / ki, measured: 0.0018 m 30-33 s after the
    loss, 0.0005 m 35-38 s after."""
    v = preset("physical")
    scn = PHYSICAL_STUDY.with_(
        plant=replace(v, thrust_coefficient=0.9 * v.thrust_coefficient), model=v,
        mssc=mssc_gains(v), path=PATH_NAMES["hover"], duration=50.0, log_every=1,
        faults=Fault(1, 12.0), spin=replace(PHYSICAL_STUDY.spin, kp=4.0, kd=8.0))
    assert scn.spin.integral_gain == pytest.approx(0.5168, abs=1e-4)
    res = simulate(scn)
    assert not res.metrics["crashed"]
    t = res.log[:, 0] - 12.0
    err = res.log[:, COL["z_m"]] - res.log[:, COL["z_ref_m"]]
    assert abs(err[(t > 30.0) & (t < 33.0)].mean()) < 0.01
    assert abs(err[(t > 35.0) & (t < 38.0)].mean()) < 0.005
