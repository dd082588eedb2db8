"""The gain rules of docs/gains.md with their numbers: which vehicles keep the report's
settings, and what the rules give elsewhere."""

import dataclasses

import numpy as np
import pytest
from vehicles import HEAVY, RACER

from quadftc import Scenario, SensorConfig, load_path, preset, simulate
from quadftc.control import gains as G
from quadftc.control.mssc import MSSCConfig
from quadftc.fdi.detection import DetectorConfig
from quadftc.fdi.observer import ObserverConfig

X450 = preset("x450")


def test_physical_robust_mssc_is_the_reports_setting():
    """The docstring's numbers: k1 6, k2 20, k3 1.5, k4 4 [1/s], tau 0.05 s."""
    m = G.physical_robust_mssc()
    assert (m.k1, m.k2, m.k3, m.k4) == pytest.approx((6.0, 20.0, 1.5, 4.0))
    assert m.deriv_tau == pytest.approx(0.05) and m.boundary == 0.05 and m.form == "paper"


def test_mssc_rule_on_a_vehicle_from_its_motor_bandwidth():
    km = min(X450.km_up, X450.km_down)
    m = G.mssc_gains(X450)
    k2 = 0.75 * km
    assert (m.k2, m.k1, m.k3, m.k4) == pytest.approx((k2, 0.3 * k2, 0.075 * k2, 0.2 * k2))
    assert m.deriv_tau == pytest.approx(1.0 / km) and m.boundary == 0.05
    assert m.form == "tracking" and G.mssc_gains(X450, "paper").form == "paper"


def test_paper_vehicles_keep_the_reports_settings_and_others_take_the_rules():
    assert G.mssc_for(preset("paper"), robust=False) == MSSCConfig()
    # Table 2's gains flip the healthy `physical` at the path's corner: never its default.
    assert G.mssc_for(preset("physical"), robust=False) == G.physical_robust_mssc()
    for name in ("paper", "physical"):
        v = preset(name)
        # The fault-tolerance study's nominal loop: the report's robust MSSC, incremental
        # at a fifth of the 50 ms motor time constant.
        assert G.mssc_for(v, robust=True) == dataclasses.replace(G.physical_robust_mssc(),
                                                                 incremental_tau=0.01)
        base = ObserverConfig(kind="luenberger", gain=7.0)
        assert G.observer_for(v, base) is base
    km = min(X450.km_up, X450.km_down)
    assert G.mssc_for(X450, robust=False) == G.mssc_gains(X450)
    assert G.mssc_for(X450, robust=True) == dataclasses.replace(G.mssc_gains(X450),
                                                                incremental_tau=1.0 / (5 * km))
    assert G.mssc_gains(X450).incremental_tau == 0.0
    o = G.observer_for(X450, ObserverConfig(kind="luenberger", limits=False))
    assert o.gain == pytest.approx(km / 2) and o.eta == pytest.approx(km / 2)
    assert o.kind == "luenberger" and o.limits is False
    # A vehicle equal to a paper preset in every field but one is not a paper vehicle.
    other = dataclasses.replace(preset("physical"), mass_kg=preset("physical").mass_kg * 1.01)
    assert G.mssc_for(other, robust=False) == G.mssc_gains(other)


def test_detector_for_keeps_the_papers_and_builds_the_rate_detector_from_the_rule():
    base = DetectorConfig(persistence=3, arm_s=0.5)
    assert G.detector_for(X450, "paper", 0.01, 1e-3, base) is base
    d = G.detector_for(X450, "rate", 0.01, 1e-3, base)
    assert d.kind == "rate" and d.rate_tau == G.RATE_TAU_S == 0.003
    assert d.persistence == 3 and d.arm_s == 0.5  # the base's other settings kept
    assert d.loss_threshold == G.rate_detector(X450, 0.01, 1e-3).loss_threshold
    assert G.rate_detector(X450, 0.0, 1e-3).loss_threshold == G.LOSS_FLOOR == 0.1
    assert G.rate_detector(X450, 100.0, 1e-3).loss_threshold == 1.0  # capped at a whole rotor
    assert G.rate_detector(X450, 0.01, 1e-3).kind == "rate"


def test_partial_loss_limit_is_zero_for_a_vehicle_without_headroom():
    v = preset("physical")
    assert G.partial_loss_limit(v) == pytest.approx(0.665, abs=5e-4)  # the docstring's number
    # Hover at 95 % of the top speed: beyond the 90 % headroom, nothing to re-weight.
    slow = dataclasses.replace(v, speed_max_rad_s=float(max(v.hover_speeds)) / 0.95)
    assert G.partial_loss_limit(slow) == 0.0
    # No partial mode: every isolation is a lost rotor, so no onset mean is needed.
    assert G.onset_samples(slow, 0.01, 1e-3) == 0
    assert G.rate_detector(slow, 0.01, 1e-3).onset_samples == 0


def test_rate_detector_rule_overrides_the_base_kind_and_time_constant():
    d = G.rate_detector(X450, 0.01, 1e-3, DetectorConfig(kind="paper", rate_tau=0.01))
    assert d.kind == "rate" and d.rate_tau == G.RATE_TAU_S


def test_mssc_rule_bounds_the_desired_rates_by_the_rotors_authority():
    for v in (X450, RACER, HEAVY):
        a = v.hover_angular_acceleration
        assert G.mssc_gains(v).accel_limit == pytest.approx(tuple(a), rel=1e-12)
    assert G.physical_robust_mssc().accel_limit == (0.0, 0.0, 0.0)  # the report's setting
    assert MSSCConfig().accel_limit == (0.0, 0.0, 0.0)  # the paper's


def test_attitude_gain_cap_binds_only_where_the_rotors_cannot_brake_the_tilt():
    """k1 <= sqrt(min(a_x, a_y) / theta_max): the heavy vehicle (a = 56 rad/s^2, k1 from its
    motors 15.96 1/s) is capped at 10.3 1/s, k3 and k4 following k1; the x450 and the racer
    keep 3 k2 / 10."""
    h = G.mssc_gains(HEAVY)
    a = HEAVY.hover_angular_acceleration
    cap = np.sqrt(min(a[0], a[1]) / np.radians(30.0))
    assert cap == pytest.approx(10.33, abs=0.01) and 0.3 * h.k2 == pytest.approx(15.96, abs=0.01)
    assert h.k1 == pytest.approx(cap, rel=1e-12)
    assert (h.k3, h.k4) == pytest.approx((cap / 4, 2 * cap / 3), rel=1e-12)
    for v in (X450, RACER):
        m = G.mssc_gains(v)
        assert m.k1 == pytest.approx(0.3 * m.k2, rel=1e-12)
        assert m.k1 < G.attitude_gain_limit(v)


def _paper_path_flight(v, mssc):
    sensors = SensorConfig(angle_noise_rad=0.002, rate_noise_rad_s=0.01, gyro_range_deg_s=2000.0)
    return simulate(Scenario(plant=v, path=load_path("paper"), sensors=sensors, scheme="mssc",
                             mssc=mssc, duration=14.0, log_every=0, seed=1)).metrics


@pytest.mark.parametrize("v", [RACER, HEAVY], ids=["racer", "heavy"])
def test_the_paper_paths_velocity_step_is_flown_within_the_tilt_limit(v):
    """The paper's path steps its velocity at 10 s. Without the rate limit and the k1 cap the
    MSSC answers with bang-bang torques and both vehicles flip (the premise); with the rules
    they fly it within the 30 degree tilt limit. Each rule alone is needed by one of them:
    the racer (k1 not capped) flips without the rate limit, the heavy vehicle flips with the
    rate limit but without the cap (measured 128 and 178 degrees)."""
    rule = G.mssc_gains(v)
    km = min(v.km_up, v.km_down)
    uncapped = dataclasses.replace(rule, k1=0.225 * km, k3=0.05625 * km, k4=0.15 * km)
    plain = dataclasses.replace(uncapped, accel_limit=(0.0, 0.0, 0.0))
    m = _paper_path_flight(v, plain)
    assert m["crashed"] and m["flip_time_s"] is not None and m["flip_time_s"] > 10.0
    one_rule = dataclasses.replace(rule, accel_limit=(0.0, 0.0, 0.0)) if v is RACER else uncapped
    m = _paper_path_flight(v, one_rule)
    assert m["crashed"] and m["flip_time_s"] > 10.0
    m = _paper_path_flight(v, rule)
    assert not m["crashed"] and m["flip_time_s"] is None
    assert m["max_tilt_deg"] < 30.0 and m["rmse_pre_fault_m"] < 0.02
