"""Every preset on six paths (healthy tracking RMSE, false alarms), a complete loss of each
motor at 15, 22 and 30 s with both detectors, and the spinning controller on `physical` on
each path (noise 0.002 rad / 0.01 rad/s, gyro clipping, 40 s flights).

Run: python benchmarks/bench_presets.py. Prints its figures; nothing here is a test.
"""

from __future__ import annotations

from quadftc import (
    PRESET_NAMES,
    CirclePath,
    Fault,
    HoverPath,
    LinePath,
    ObserverConfig,
    PaperPath,
    Scenario,
    SensorConfig,
    preset,
    simulate_batch,
)
from quadftc.control.gains import detector_for, mssc_for, observer_for
from quadftc.fdi.detection import DetectorConfig
from quadftc.paths import load_path

PATHS = {"hover": HoverPath(), "paper": PaperPath(),
         "circle": CirclePath(radius_m=2.0, speed_m_s=2.0, height_m=2.0),
         "figure8": load_path("figure8"),
         "line": LinePath(start_m=(0, 0, 1.5), end_m=(20, 0, 1.5), speed_m_s=3.0),
         "waypoints": load_path("waypoints")}
SENSORS = SensorConfig(angle_noise_rad=0.002, rate_noise_rad_s=0.01, gyro_range_deg_s=2000.0)


def scenario(v, path, faults=(), kind="paper") -> Scenario:
    return Scenario(plant=v, path=path, faults=faults, sensors=SENSORS, scheme="spin",
                    observer=observer_for(v, ObserverConfig(kind="luenberger", limits=False)),
                    detector=detector_for(v, kind, 0.01, 1e-3, DetectorConfig(0.02, 0.02, 2)),
                    mssc=mssc_for(v, True), duration=40.0, log_every=0, seed=3)


def main() -> None:
    for name in PRESET_NAMES:
        v = preset(name)
        healthy = [(p, scenario(v, path)) for p, path in PATHS.items()]
        res = simulate_batch([s for _, s in healthy])
        cells = []
        for (p, _), r in zip(healthy, res, strict=True):
            m = r.metrics
            flag = " FALSE ALARM" if m["false_alarm"] else " LOST" if m["crashed"] else ""
            cells.append(f"{p} {m['rmse_pre_fault_m']:.3f}{flag}")
        print(f"{name}: healthy RMSE [m] " + ", ".join(cells))
        for kind in ("paper", "rate"):
            scns = [scenario(v, PATHS["paper"], (Fault(k, t),), kind)
                    for k in (1, 2, 3, 4) for t in (15.0, 22.0, 30.0)]
            ms = [r.metrics for r in simulate_batch(scns)]
            d = [m["detection_delay_s"] for m in ms if m["detection_delay_s"] is not None]
            iso = sum(bool(m["isolation_correct"]) for m in ms)
            worst = f"{1e3 * max(d):.1f} ms" if d else "none"
            print(f"  {kind:5s} detector: detected {len(d)}/12, isolated {iso}/12, max delay "
                  f"{worst}, false alarms {sum(m['false_alarm'] for m in ms)}")
    v = preset("physical")
    runs = [(p, scenario(v, path, (Fault(k, 22.0),), "rate"))
            for p, path in PATHS.items() for k in (1, 2, 3, 4)]
    res = simulate_batch([s for _, s in runs])
    for p in PATHS:
        ms = [r.metrics for (q, _), r in zip(runs, res, strict=True) if q == p]
        rmse = max((m["rmse_post_fault_m"] or float("inf")) for m in ms)
        print(f"spinning controller, physical, {p}: survived "
              f"{sum(not m['crashed'] for m in ms)}/4, worst RMSE after {rmse:.3f} m")


if __name__ == "__main__":
    main()
