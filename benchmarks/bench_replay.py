"""Speed of log replay: seconds to read and replay a log (target: a 40 s log in <= 2 s).

Run: python benchmarks/bench_replay.py. Prints its figures; nothing here is a test. A warm-up
replay first (compilation is cached, not counted). Uses ../shared/logs/rflymad when present
and always a simulated 40 s x450 flight written as a 250 Hz ulog2csv folder.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from quadftc import Fault, ObserverConfig, Scenario, load_path, preset, simulate
from quadftc.control.gains import detector_for, mssc_for, observer_for
from quadftc.fdi.detection import DetectorConfig
from quadftc.replay import load_log, replay
from quadftc.replay.export import write_px4_csv

SHARED = Path(__file__).resolve().parents[2] / "shared" / "logs" / "rflymad"


def timed(path: Path, v) -> tuple[float, float, float]:
    t0 = time.perf_counter()
    lg = load_log(path)
    t1 = time.perf_counter()
    r = replay(lg, v)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, float(r.prepared.t[-1] - r.prepared.t[0])


def main() -> None:
    v = preset("x450")
    scn = Scenario(plant=v, scheme="spin", path=load_path("paper"), duration=40.0, log_every=1,
                   faults=(Fault(1, 30.0),), mssc=mssc_for(v, True),
                   observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
                   detector=detector_for(v, "rate", 0.0, 1e-3, DetectorConfig()))
    with tempfile.TemporaryDirectory() as d:
        write_px4_csv(simulate(scn), v, Path(d), "sim40")
        timed(Path(d), v)  # warm-up
        cases = [("simulated x450, 40 s, 250 Hz ulog2csv folder", Path(d))]
        if SHARED.is_dir():
            cases += [(f"RflyMAD {p.stem}", p) for p in sorted(SHARED.rglob("*.ulg"))]
        print("quadftc replay benchmark (read + replay, median of 5)")
        for name, path in cases:
            runs = sorted((timed(path, v) for _ in range(5)), key=lambda x: x[0] + x[1])
            read, rep, span = runs[2]
            print(f"  {name:50s} {span:5.1f} s of log: read {read:6.3f} s, replay "
                  f"{rep:6.3f} s, total {read + rep:6.3f} s")


if __name__ == "__main__":
    main()
