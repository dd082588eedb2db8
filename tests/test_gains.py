"""The gain rules of docs/gains.md with their numbers: which vehicles keep the report's
settings, and what the rules give elsewhere."""

import dataclasses

import pytest

from quadftc import preset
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
    for name in ("paper", "physical"):
        v = preset(name)
        assert G.mssc_for(v, robust=False) == MSSCConfig()
        assert G.mssc_for(v, robust=True) == G.physical_robust_mssc()
        base = ObserverConfig(kind="luenberger", gain=7.0)
        assert G.observer_for(v, base) is base
    km = min(X450.km_up, X450.km_down)
    assert G.mssc_for(X450, robust=False) == G.mssc_for(X450, robust=True) == G.mssc_gains(X450)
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
