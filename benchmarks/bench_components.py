"""Where a 50 s flight's time goes: each per-tick component of the loop run 50,000 times
alone, in its own compiled loop, on the state of a healthy AFTC flight at 5 s.

Run: python benchmarks/bench_components.py. Prints ms per 50,000 ticks (one 50 s flight at
1 kHz) for each component and the whole loop; nothing here is a test. Each part runs on
borrowed views as the loop does; the parts add up to a little more than the loop (each alone
loses the loop's shared loads); the shares are what counts.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

import quadftc.simulation as S
from quadftc import Scenario, simulate
from quadftc._jit import borrowed
from quadftc.control.allocation import allocate, allocation_tables
from quadftc.control.mssc import N_WORK, mssc_control
from quadftc.fdi.detection import detector_step, estimate_loss, filter_innovation
from quadftc.fdi.observer import OS_INNOV, OS_MODEL_ACC, observer_step
from quadftc.metrics import N_METRICS, metrics_update
from quadftc.paths import reference
from quadftc.paths.evaluate import N_REF
from quadftc.plant.model import E_PHI, E_PSI, E_THETA, N_ATT, NX, X_ROTOR, euler_trig, rk4_step
from quadftc.plant.sensors import measure
from quadftc.plant.vehicle import N_ROTORS

TICKS = 50_000
DT = 1e-3


# Each component in its own loop, on borrowed views (quadftc._jit.borrowed) of arrays the
# caller owns, as in the loop: no reference counting per tick.
@njit
def _plant(x, om, eff, wind, vp, n):
    x, om, eff, wind, vp = borrowed(x), borrowed(om), borrowed(eff), borrowed(wind), borrowed(vp)
    for _ in range(n):
        rk4_step(x, om, eff, wind, vp, DT)
    return x[0]


@njit
def _sensors(x, sc, R, y, rng, bias, n):
    x, sc, R, y, bias = borrowed(x), borrowed(sc), borrowed(R), borrowed(y), borrowed(bias)
    for _ in range(n):
        measure(x, sc, R, y, rng, bias)
    return y[0]


@njit
def _observer(ost, y, att, om, vp, oc, n):
    ost, y, om, vp, oc = borrowed(ost), borrowed(y), borrowed(om), borrowed(vp), borrowed(oc)
    att = borrowed(att)
    for _ in range(n):
        observer_step(ost, y, att, om, vp, oc, DT)
    return ost[0]


@njit
def _detector(ds, ost, rotor, vp, dc, innov, macc, n):
    ds, ost, rotor, vp, dc = borrowed(ds), borrowed(ost), borrowed(rotor), borrowed(vp), \
        borrowed(dc)
    innov, macc = borrowed(innov), borrowed(macc)
    for i in range(n):
        for k in range(3):
            innov[k] = ost[OS_INNOV + k]
            macc[k] = ost[OS_MODEL_ACC + k]
        estimate_loss(ds, innov, rotor, vp, dc, DT)
        filter_innovation(ds, innov, macc, dc, DT)
        detector_step(ds, 0.0, 0.0, rotor, 5.0 + i * DT, dc, vp)
    return ds[0]


@njit
def _trig(y, att, n):
    y, att, s = borrowed(y), borrowed(att), 0.0
    for i in range(n):
        euler_trig(y[E_PHI] + i * 1e-9, y[E_THETA], y[E_PSI], att)
        s += att[0]
    return s


@njit
def _reference(pa, ref, n):
    pa, ref, s = borrowed(pa), borrowed(ref), 0.0
    for i in range(n):
        reference(pa, i * DT, ref)
        s += ref[0]
    return s


@njit
def _controller(y, att, rotor, innov, vp, cc, cs, ref, R, W, wk, u, om, A, n):
    y, rotor, vp, cc, cs = borrowed(y), borrowed(rotor), borrowed(vp), borrowed(cc), borrowed(cs)
    innov, att = borrowed(innov), borrowed(att)
    ref, R, W, wk, u, om, A = borrowed(ref), borrowed(R), borrowed(W), borrowed(wk), \
        borrowed(u), borrowed(om), borrowed(A)
    for _ in range(n):
        mssc_control(y, att, ref, rotor, innov, True, vp, cc, cs, DT, R, W, wk, u)
        allocate(A, 0, u, vp, om)
    return om[0]


@njit
def _metrics(mt, n):
    mt = borrowed(mt)
    for i in range(n):
        metrics_update(mt, i * DT, DT, 0.01, 0.0, 0.0, 1.0, 22.0, True, False, 50.0)
    return mt[0]


def _ms(fn, *args) -> float:
    fn(*args[:-1], 10)  # compile
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def main(ticks: int = TICKS, repeats: int = 10) -> dict[str, float]:
    """Prints and returns ms per `ticks` ticks of each part (tests run it with a few ticks:
    it calls the loop's compiled parts by their signatures, which a benchmark can drift
    from)."""
    scn = Scenario(scheme="aftc", log_every=0)
    p, rng = scn.pack(), scn.rng()
    st, mt = np.zeros(S.N_CORE), np.zeros(N_METRICS)
    log = np.zeros((1, len(S.LOG_COLUMNS)))
    S.core_init(p.plant, p.model, p.faults, p.sensors, p.observer, p.run, p.wind, rng, st, mt)
    S.core_advance(p.plant, p.model, p.faults, p.sensors, p.observer, p.detector, p.mssc,
                   p.pid, p.spin, p.wind, p.supervisor, p.run, p.path, rng, st, 5000,
                   S.SOURCE_BUILTIN, np.zeros(4), log, mt)
    x = st[S.C_X:S.C_X + NX]
    y = st[S.C_Y:S.C_OST]
    ost = st[S.C_OST:S.C_DS]
    ds = st[S.C_DS:S.C_SS]
    cs = st[S.C_CS:S.C_PS]
    rotor = x[X_ROTOR:X_ROTOR + N_ROTORS].copy()
    att = st[S.C_ATT:S.C_ATT + N_ATT]
    ref = np.zeros(N_REF)
    reference(p.path, 5.0, ref)
    z3 = np.zeros(3)
    parts = {
        "plant (RK4, 4 derivatives)": _ms(_plant, x.copy(), rotor.copy(), np.ones(N_ROTORS),
                                          z3.copy(), p.plant, ticks),
        "controller (MSSC + allocation)": _ms(
            _controller, y.copy(), att.copy(), rotor, ost[OS_INNOV:OS_INNOV + 3].copy(),
            p.model, p.mssc, cs.copy(), ref, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(N_WORK),
            np.zeros(4), np.zeros(N_ROTORS), allocation_tables(p.model), ticks),
        "observer": _ms(_observer, ost.copy(), y.copy(), att.copy(), rotor, p.model, p.observer,
                        ticks),
        "detector (estimate, filter, test)": _ms(_detector, ds.copy(), ost.copy(), rotor,
                                                 p.model, p.detector, z3.copy(), z3.copy(),
                                                 ticks),
        "attitude trig (euler_trig, once a tick)": _ms(_trig, y.copy(), att.copy(), ticks),
        "reference (paper path)": _ms(_reference, p.path, np.zeros(N_REF), ticks),
        "sensors": _ms(_sensors, x.copy(), p.sensors, np.zeros((3, 3)), y.copy(), scn.rng(),
                       z3.copy(), ticks),
        "metrics": _ms(_metrics, mt.copy(), ticks),
    }
    simulate(scn)
    whole = min(simulate(scn).metrics["wall_time_s"] for _ in range(repeats)) * 1e3
    print(f"quadftc loop components, ms per {ticks:,} ticks (50,000: a 50 s flight), best of 5")
    for name, ms in parts.items():
        print(f"  {name:40s} {ms:7.2f} ms  ({ms / sum(parts.values()) * 100:4.1f} % of the parts)")
    print(f"  {'sum of the parts':40s} {sum(parts.values()):7.2f} ms")
    print(f"  {f'the whole 50 s loop (simulate, best of {repeats})':40s} {whole:7.2f} ms")
    return {**parts, "whole": whole}


if __name__ == "__main__":
    main()
