"""Observer (Eq. 17-18), residuals, detection and isolation (Sec. 3.1)."""

import numpy as np
import pytest

from quadftc import PAPER, DetectorConfig, Fault, ObserverConfig, Scenario, simulate
from quadftc.detection import DS_DETECTED, DS_MOTOR, DS_TIME, N_DET_STATE, detector_step, isolate
from quadftc.model import E_PHI, E_Z
from quadftc.observer import N_OBS_STATE, OS_X, observer_init, observer_step


def test_isolation_rules():
    s = 0.02
    assert isolate(0.001, 0.03, s, s) == 1
    assert isolate(0.03, 0.001, s, s) == 2
    assert isolate(0.001, -0.03, s, s) == 3
    assert isolate(-0.03, 0.001, s, s) == 4
    assert isolate(0.001, 0.001, s, s) == 0


def test_persistence_needs_consecutive_samples():
    dc = DetectorConfig(0.02, 0.02, 3).pack()
    ds = np.zeros(N_DET_STATE)
    for t, r in enumerate([0.05, 0.05, 0.0, 0.05, 0.05]):
        detector_step(ds, 0.0, r, float(t), dc)
    assert ds[DS_DETECTED] == 0
    detector_step(ds, 0.0, 0.05, 5.0, dc)
    assert ds[DS_DETECTED] == 1 and ds[DS_TIME] == 5.0 and ds[DS_MOTOR] == 1


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
def test_observer_converges_in_hover(kind):
    p = PAPER.pack()
    oc = ObserverConfig(kind=kind, limits=False).pack()
    y = np.zeros(12)
    y[E_Z] = 1.0
    w = PAPER.hover_speed
    ost = np.zeros(N_OBS_STATE)
    observer_init(y, np.full(4, w), p, 1e-3, ost)
    ost[OS_X + E_PHI] += 0.1  # start wrong
    ost[OS_X + E_Z] += 0.2
    errs = []
    for _ in range(1000):
        observer_step(ost, y, np.full(4, w), p, oc, 1e-3)
        errs.append(np.abs(ost[OS_X:OS_X + 12] - y).max())
    assert errs[-1] < 1e-3 * 0.2
    assert errs[100] < errs[10] < errs[0]


@pytest.mark.parametrize("kind", ["theorem1", "luenberger"])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_each_motor_loss_isolated_to_that_motor(kind, k):
    scn = Scenario(fault=Fault(k, 22.0), observer=ObserverConfig(kind=kind), duration=22.5,
                   log_every=0)
    m = simulate(scn).metrics
    assert m["detected"] and not m["false_alarm"]
    assert m["isolated_motor"] == k
    assert 0.0 < m["detection_delay_s"] < 0.3


def test_luenberger_detects_faster_than_theorem1():
    base = Scenario(fault=Fault(1, 22.0), duration=22.5, log_every=0)
    t1 = simulate(base).metrics["detection_delay_s"]
    lu = simulate(base.with_(observer=ObserverConfig(kind="luenberger"))).metrics
    assert lu["detection_delay_s"] < 0.05 < t1


def test_theorem1_without_table2_limits_is_blind_for_a_while():
    """The Eq. (18) gain cancels the mismatch: residuals stay tiny until the vehicle is gone."""
    scn = Scenario(fault=Fault(1, 22.0), observer=ObserverConfig(limits=False), duration=22.2,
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
