"""Campaign statistics, figures and SUMMARY.md from the table of flights."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._figures import plt, save, styled


def _clean(obj: Any) -> Any:
    """JSON-safe copy: NaN and infinities become None (JSON has no NaN; docs/campaigns.md)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _q(x, q: float) -> float | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.quantile(x, q)) if x.size else None


def _rate(num: int, den: int) -> float | None:
    return num / den if den else None


def pair_stats(df) -> dict[str, Any]:
    """Statistics of one pair's flights (healthy and faulty)."""
    healthy = df[df["healthy"]]
    faulty = df[~df["healthy"]]
    hours = float(healthy["sim_time_s"].sum()) / 3600.0
    fa_h = int(healthy["false_alarm"].sum())
    fa_f = int(faulty["false_alarm"].sum())
    det = faulty[faulty["detected"] & ~faulty["false_alarm"]]
    delays = det["detection_delay_s"].astype(float)
    missed = int((~faulty["detected"]).sum())
    iso_ok = int((det["isolated_motor"] == det["fault_motor"]).sum())
    survived_f = faulty[~faulty["crashed"]]
    confusion = {}
    for k in (1, 2, 3, 4):
        rows = faulty[faulty["fault_motor"] == k]
        if len(rows) == 0:
            continue
        iso = rows["isolated_motor"].fillna(0).astype(int).where(~rows["false_alarm"], -1)
        confusion[str(k)] = {("false alarm" if j == -1 else "none" if j == 0 else str(j)):
                             int((iso == j).sum()) for j in (-1, 0, 1, 2, 3, 4)}
    spin = survived_f["steady_spin_rate_rad_s"].astype(float).abs()
    return {
        "healthy_flights": len(healthy),
        "healthy_flight_hours": hours,
        "false_alarms_healthy": fa_h,
        "false_alarms_per_flight_hour": (fa_h / hours) if hours > 0 else None,
        "false_alarms_before_fault": fa_f,
        "healthy_survival_rate": _rate(int((~healthy["crashed"]).sum()), len(healthy)),
        "faulty_flights": len(faulty),
        "missed_detections": missed,
        "missed_detection_rate": _rate(missed, len(faulty)),
        "detection_delay_p50_s": _q(delays, 0.5),
        "detection_delay_p95_s": _q(delays, 0.95),
        "detection_delay_max_s": float(delays.max()) if len(delays) else None,
        "detection_rate": _rate(len(det), len(faulty)),
        "isolation_accuracy": _rate(iso_ok, len(det)),
        "isolation_confusion": confusion,
        "survival_rate": _rate(len(survived_f), len(faulty)),
        "post_fault_rmse_p50_m": _q(survived_f["rmse_post_fault_m"], 0.5),
        "post_fault_rmse_p95_m": _q(survived_f["rmse_post_fault_m"], 0.95),
        "max_error_p95_m": _q(survived_f["max_error_post_fault_m"], 0.95),
        "steady_spin_p50_rad_s": _q(spin, 0.5),
        "max_spin_rad_s": _q(survived_f["max_spin_rate_post_fault_rad_s"], 1.0),
    }


def type_stats(df) -> dict[str, Any]:
    """Detection, isolation and survival of one pair's faulty flights per fault type."""
    out: dict[str, Any] = {}
    faulty = df[~df["healthy"]]
    for kind, g in faulty.groupby("fault_type"):  # sorted by type
        det = g[g["detected"] & ~g["false_alarm"]]
        delays = det["detection_delay_s"].astype(float)
        out[str(kind)] = {
            "flights": len(g), "detection_rate": _rate(len(det), len(g)),
            "detection_delay_p50_s": _q(delays, 0.5), "detection_delay_p95_s": _q(delays, 0.95),
            "isolation_accuracy": _rate(int((det["isolated_motor"] == det["fault_motor"]).sum()),
                                        len(det)),
            "survival_rate": _rate(int((~g["crashed"]).sum()), len(g))}
    return out


def summarise(df) -> dict[str, Any]:
    main = df[~df["sweep"]]
    out: dict[str, Any] = {"flights": len(df), "pairs": {}, "sweep": []}
    for (pair, vehicle, path), g in main.groupby(["pair", "vehicle", "path"], sort=False):
        st = pair_stats(g)
        st["by_fault_type"] = type_stats(g)
        out["pairs"][f"{pair} / {vehicle} / {path}"] = st
    sweep = df[df["sweep"]]
    for (pair, th, pe, cf), g in sweep.groupby(["pair", "threshold_rad", "persistence",
                                                "confirm_loss"], sort=False):
        s = pair_stats(g)
        out["sweep"].append({"setting": pair, "threshold_rad": float(th), "persistence": int(pe),
                             "confirm_loss": float(cf),
                             "false_alarms_per_flight_hour": s["false_alarms_per_flight_hour"],
                             "false_alarm_flights": s["false_alarms_healthy"],
                             "detection_delay_p95_s": s["detection_delay_p95_s"],
                             "missed_detection_rate": s["missed_detection_rate"]})
    return out


def hist_data(df, column: str, transform, rows) -> tuple[list[float], dict[str, np.ndarray]]:
    """Shared bin edges (80 bins) and each pair's values of one column, selected rows."""
    sel = df[rows]
    vals = {pair: transform(g[column].astype(float).to_numpy())
            for pair, g in sel.groupby("pair", sort=False)}
    allv = np.concatenate([v for v in vals.values() if v.size] or [np.zeros(1)])
    return np.linspace(float(allv.min()), float(allv.max()) + 1e-9, 81).tolist(), vals


def _finite(v: np.ndarray) -> np.ndarray:
    return v[np.isfinite(v)]


def delay_hist(df) -> tuple[list[float], dict[str, np.ndarray]]:
    """Detection delays [ms] of the faulty flights detected after their fault, per pair."""
    return hist_data(df, "detection_delay_s", lambda v: _finite(v) * 1e3,
                     ~df["sweep"] & ~df["healthy"] & df["detected"] & ~df["false_alarm"])


def rmse_hist(df) -> tuple[list[float], dict[str, np.ndarray]]:
    """log10 of the post-fault RMSE [m] of the faulty flights that survived, per pair."""
    return hist_data(df, "rmse_post_fault_m", lambda v: np.log10(_finite(v)[_finite(v) > 0]),
                     ~df["sweep"] & ~df["healthy"] & ~df["crashed"])


def hist_figure(bins: list[float], vals: dict[str, np.ndarray], xlabel: str):
    """One histogram per pair on shared bins; y: flights."""
    with styled():
        fig, ax = plt.subplots(figsize=(7, 4))
        for pair, v in vals.items():
            if v.size:
                ax.hist(v, bins=bins, alpha=0.55, label=pair)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("flights")
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
        ax.grid()
    return fig


DELAY_LABEL = "detection delay [ms]"
RMSE_LABEL = "log10 post-fault RMSE [m] (survived flights)"


def tradeoff_figure(sweep: list[dict]):
    """p95 delay [ms] against false alarms per flight hour, one line per persistence and
    confirmation setting, each point labelled by its threshold."""
    with styled():
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for pe, cf in sorted({(s["persistence"], s["confirm_loss"]) for s in sweep}):
            pts = sorted((s for s in sweep
                          if s["persistence"] == pe and s["confirm_loss"] == cf),
                         key=lambda s: s["threshold_rad"])
            x = [(s["detection_delay_p95_s"] or math.nan) * 1e3 for s in pts]
            y = [s["false_alarms_per_flight_hour"] or 0.0 for s in pts]
            ax.plot(x, y, "o-", label=f"persistence {pe}, confirm {cf:g}")
            for xi, yi, s in zip(x, y, pts, strict=True):
                ax.annotate(f"{s['threshold_rad']:g}", (xi, yi), textcoords="offset points",
                            xytext=(3, 3))
        ax.set_xlabel("p95 detection delay [ms]")
        ax.set_ylabel("false alarms per flight hour (healthy)")
        ax.set_title("Threshold sweep (labels: sigma [rad])")
        ax.legend()
        ax.grid()
    return fig


def summary_figures(df, s: dict) -> dict[str, Any]:
    """The campaign's figures by file name: delays, RMSE, and the sweep's trade-off if any."""
    figs = {"detection_delays.png": hist_figure(*delay_hist(df), DELAY_LABEL),
            "post_fault_rmse.png": hist_figure(*rmse_hist(df), RMSE_LABEL)}
    if s["sweep"]:
        figs["threshold_tradeoff.png"] = tradeoff_figure(s["sweep"])
    return figs


def _f(v, nd: int = 3, scale: float = 1.0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:.{nd}f}"


def _pct(v, nd: int = 1) -> str:
    """A rate as a percentage, or n/a."""
    return "n/a" if v is None else f"{_f(v, nd, 100)} %"


def write_summary(df, out: Path, title: str, timing: dict[str, Any] | None = None) -> dict:
    """summary.json, figures and SUMMARY.md for a campaign's flights."""
    s = summarise(df)
    if timing:
        s["timing"] = timing
    s = _clean(s)
    (out / "summary.json").write_text(json.dumps(s, indent=2, allow_nan=False) + "\n")
    figs = summary_figures(df, s)
    for name, fig in figs.items():
        save(fig, out / name)
    L = [f"# Campaign summary: {title}\n", f"{s['flights']} flights. Numbers below are from "
         "`flights.parquet` (one row per flight); `summary.json` has them all.\n"]
    if timing:
        L.append(f"Run time: {timing['wall_s']:.1f} s wall for {timing['flights_run']} flights "
                 f"run now ({_f(timing['flights_per_s'], 1)} flights/s, "
                 f"scheduler: {timing['scheduler']}).\n")
    L.append("## Detection, isolation, survival\n")
    L.append("| Pair / vehicle / path | Healthy | False alarms | per flight hour | Faulty "
             "| Missed | "
             "Delay p50 / p95 / max [ms] | Isolation correct | Survival | RMSE p50 / p95 [m] "
             "| Spin p50 [rad/s] |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, p in s["pairs"].items():
        L.append(
            f"| {name} | {p['healthy_flights']} | {p['false_alarms_healthy']} | "
            f"{_f(p['false_alarms_per_flight_hour'], 2)} | {p['faulty_flights']} | "
            f"{p['missed_detections']} | {_f(p['detection_delay_p50_s'], 0, 1e3)} / "
            f"{_f(p['detection_delay_p95_s'], 0, 1e3)} / {_f(p['detection_delay_max_s'], 0, 1e3)} "
            f"| {_pct(p['isolation_accuracy'], 2)} | {_pct(p['survival_rate'])} | "
            f"{_f(p['post_fault_rmse_p50_m'])} / {_f(p['post_fault_rmse_p95_m'])} | "
            f"{_f(p['steady_spin_p50_rad_s'], 1)} |")
    L.append("")
    types = [(name, kind, t) for name, p in s["pairs"].items()
             for kind, t in p["by_fault_type"].items()]
    if types:
        L.append("## By fault type\n")
        L.append("| Pair / vehicle / path | Fault type | Flights | Detected | Delay p50 / p95 [ms] "
                 "| Isolation correct | Survival |")
        L.append("|---|---|---|---|---|---|---|")
        for name, kind, t in types:
            L.append(f"| {name} | {kind} | {t['flights']} | {_pct(t['detection_rate'])} | "
                     f"{_f(t['detection_delay_p50_s'], 0, 1e3)} / "
                     f"{_f(t['detection_delay_p95_s'], 0, 1e3)} | "
                     f"{_pct(t['isolation_accuracy'])} | "
                     f"{_pct(t['survival_rate'])} |")
        L.append("")
    L.append("## Isolation confusion (rows: lost motor; columns: isolated)\n")
    for name, p in s["pairs"].items():
        if not p["isolation_confusion"]:
            continue
        L.append(f"**{name}**\n")
        cols = ["1", "2", "3", "4", "none", "false alarm"]
        L.append("| lost \\ isolated | " + " | ".join(cols) + " |")
        L.append("|---|" + "---|" * len(cols))
        for k, row in p["isolation_confusion"].items():
            L.append(f"| {k} | " + " | ".join(str(row[c]) for c in cols) + " |")
        L.append("")
    if s["sweep"]:
        L.append("## Threshold sweep\n")
        L.append("| Setting | False alarm flights | per flight hour | Delay p95 [ms] | Missed |")
        L.append("|---|---|---|---|---|")
        for w in s["sweep"]:
            L.append(f"| {w['setting']} | {w['false_alarm_flights']} | "
                     f"{_f(w['false_alarms_per_flight_hour'], 2)} | "
                     f"{_f(w['detection_delay_p95_s'], 0, 1e3)} | "
                     f"{_f(w['missed_detection_rate'])} |")
        L.append("")
    L.append("## Figures\n")
    L.extend(f"![{f}]({f})" for f in figs)
    L.append("")
    (out / "SUMMARY.md").write_text("\n".join(L))
    return s
