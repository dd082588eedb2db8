"""The loop: tracking, crash handling, seeds, batch = single, symmetry."""

import numpy as np
import pytest

from quadftc import (
    PAPER,
    Fault,
    MSSCConfig,
    Scenario,
    SensorConfig,
    simulate,
    simulate_batch,
)
from quadftc.metrics import N_METRICS
from quadftc.simulation import N_LOG, run_core


def test_mssc_tracks_paper_path_noise_free():
    m = simulate(Scenario(scheme="mssc", log_every=0)).metrics
    assert m["rmse_pre_fault_m"] < 0.01
    assert m["max_error_pre_fault_m"] < 0.05
    assert not m["crashed"] and m["sim_time_s"] == pytest.approx(50.0)


def test_theorem2_gain_condition_checked():
    with pytest.raises(ValueError, match="Theorem 2"):
        MSSCConfig(k1=0.5, k2=0.5)


def test_crash_ends_run_cleanly_with_reason():
    res = simulate(Scenario(scheme="mssc", fault=Fault(1, 12.0), duration=20.0, log_every=1))
    m = res.metrics
    assert m["crashed"] and m["crash_reason"] in ("flip", "ground", "diverged")
    assert 12.0 < m["crash_time_s"] < 14.0
    assert np.isfinite(res.log).all()
    assert res.log[-1, 0] < m["crash_time_s"]


def test_nan_ends_run_with_reason_nan():
    scn = Scenario(duration=1.0, log_every=1)
    pk = scn.pack()
    ctrl = pk.control.copy()
    ctrl[0] = np.nan  # a NaN gain, past validation: the loop must still end cleanly
    log = np.zeros((scn.n_log, N_LOG))
    mt = np.zeros(N_METRICS)
    n = run_core(pk.plant, pk.model, pk.fault, pk.sensors, pk.observer, pk.detector, ctrl,
                 pk.spin, pk.wind, pk.supervisor, pk.run, scn.rng(), log, mt)
    from quadftc.metrics import CRASH_REASONS, M_CRASH

    assert CRASH_REASONS[int(mt[M_CRASH])] == "nan"
    assert np.isfinite(log[:n]).all()


def test_same_seed_same_result_other_seed_differs():
    scn = Scenario(sensors=SensorConfig(angle_noise=1e-3, rate_noise=1e-2), duration=5.0,
                   mssc=MSSCConfig(deriv_tau=0.02, boundary=0.05), seed=7)
    a, b = simulate(scn), simulate(scn)
    c = simulate(scn.with_(seed=8))
    assert np.array_equal(a.log, b.log)
    assert not np.array_equal(a.log, c.log)


def test_batch_gives_the_same_numbers_as_single_runs():
    base = Scenario(sensors=SensorConfig(angle_noise=5e-4), duration=23.0,
                    mssc=MSSCConfig(deriv_tau=0.02, boundary=0.05))
    scns = [base.with_(seed=s, fault=Fault(k, 22.0)) for s, k in ((1, 1), (2, 2), (3, 0), (4, 4))]
    batch = simulate_batch(scns, keep_logs=True)
    for scn, rb in zip(scns, batch, strict=True):
        rs = simulate(scn)
        assert np.array_equal(rs.log, rb.log)
        ms = {k: v for k, v in rs.metrics.items() if k != "wall_time_s"}
        mb = {k: v for k, v in rb.metrics.items() if k != "wall_time_s"}
        assert ms == mb


def test_mirror_symmetry_between_motors_1_and_3():
    """With no drag torque and no rotor momentum the '+' vehicle is mirror-symmetric in x:
    losing motor 1 (+x) mirrors losing motor 3 (-x)."""
    plant = PAPER.with_(d=0.0, Jtp=0.0)
    base = Scenario(plant=plant, path="hover", scheme="mssc", duration=12.3, log_every=1,
                    mssc=MSSCConfig(boundary=0.05, deriv_tau=0.02))
    a = simulate(base.with_(fault=Fault(1, 12.0))).series
    b = simulate(base.with_(fault=Fault(3, 12.0))).series
    n = min(len(a["t_s"]), len(b["t_s"]))
    assert np.allclose(a["x_m"][:n], -b["x_m"][:n], atol=1e-9)
    assert np.allclose(a["theta_rad"][:n], -b["theta_rad"][:n], atol=1e-9)
    assert np.allclose(a["z_m"][:n], b["z_m"][:n], atol=1e-9)
    assert np.allclose(a["omega2_rad_s"][:n], b["omega2_rad_s"][:n], atol=1e-6)
    assert np.abs(a["theta_rad"][:n]).max() > 0.1


def test_bad_scenarios_refused():
    with pytest.raises(ValueError, match="fault time"):
        Scenario(fault=Fault(1, 60.0), duration=50.0)
    with pytest.raises(ValueError, match="duration"):
        Scenario(duration=0.0)
    with pytest.raises(ValueError, match="severity"):
        Fault(1, 1.0, 1.5)
    with pytest.raises(ValueError, match="motor"):
        Fault(5, 1.0)


def test_packed_arrays_have_their_documented_layout():
    from quadftc.control import N_CONTROL
    from quadftc.detection import N_DETECTOR
    from quadftc.disturbances import N_WIND
    from quadftc.faults import N_FAULT
    from quadftc.observer import N_OBSERVER
    from quadftc.params import N_PARAMS
    from quadftc.sensors import N_SENSOR
    from quadftc.simulation import N_RUN
    from quadftc.spinning import N_SPIN
    from quadftc.supervision import N_SUPERVISOR

    pk = Scenario(scheme="spin").pack()
    sizes = {"plant": N_PARAMS, "model": N_PARAMS, "fault": N_FAULT, "sensors": N_SENSOR,
             "observer": N_OBSERVER, "detector": N_DETECTOR, "control": N_CONTROL,
             "spin": N_SPIN, "wind": N_WIND, "supervisor": N_SUPERVISOR, "run": N_RUN}
    for name, n in sizes.items():
        assert getattr(pk, name).shape == (n,), name
    assert Scenario(scheme="aftc").pack().spin.shape == (N_SPIN,)
