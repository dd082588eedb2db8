"""Figures of a run (matplotlib, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulation import Result  # noqa: E402

DPI = 100


def _layout(fig) -> None:
    # Fixed margins: tight_layout costs a third of a figure's time.
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.09, top=0.9, hspace=0.35)


def _mark_events(ax, res: Result) -> None:
    m = res.metrics
    if m["fault_time_s"] is not None:
        ax.axvline(m["fault_time_s"], color="tab:red", lw=0.8, ls="--", label="fault")
    if m["switch_time_s"] is not None:
        ax.axvline(m["switch_time_s"], color="tab:green", lw=0.8, ls=":", label="switch")
    if m["crash_time_s"] is not None:
        ax.axvline(m["crash_time_s"], color="k", lw=0.8, ls="-.",
                   label=f"crash ({m['crash_reason']})")


def tracking(res: Result, path: Path, title: str) -> None:
    """x, y, z against the desired path (the layout of the paper's Figs. 2-4)."""
    s = res.series
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for ax, c in zip(axes, "xyz", strict=True):
        ax.plot(s["t_s"], s[f"{c}_ref_m"], "k--", lw=1, label="desired")
        ax.plot(s["t_s"], s[f"{c}_m"], "tab:blue", lw=1.3, label="quadrotor")
        _mark_events(ax, res)
        ax.set_ylabel(f"{c} [m]")
        ax.set_title(f"Tracking control ({c.upper()})", fontsize=9)
        ax.grid(alpha=0.3)
        ref = s[f"{c}_ref_m"]
        lo, hi = float(ref.min()), float(ref.max())
        pad = max(0.5, 0.5 * (hi - lo))
        ax.set_ylim(lo - pad, hi + pad)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(0, res.scenario.duration)
    fig.suptitle(title, fontsize=10)
    _layout(fig)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def residuals(res: Result, path: Path, title: str, window: float | None = 1.0) -> None:
    """r1, r2 with the thresholds and the detection instant."""
    s = res.series
    m = res.metrics
    det = res.scenario.detector
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, key, sig, name in ((axes[0], "r1_rad", det.sigma_phi, "r1 = phi - phi_ob"),
                               (axes[1], "r2_rad", det.sigma_theta, "r2 = theta - theta_ob")):
        ax.plot(s["t_s"], s[key], lw=1.2, label=name)
        ax.axhline(sig, color="tab:orange", lw=0.8, ls="--", label="threshold")
        ax.axhline(-sig, color="tab:orange", lw=0.8, ls="--")
        if m["detection_time_s"] is not None:
            ax.axvline(m["detection_time_s"], color="tab:purple", lw=1.0, label="detected")
        _mark_events(ax, res)
        ax.set_ylabel("[rad]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    ft = m["fault_time_s"]
    if window is not None and ft is not None:
        t_hi = ft + window
        axes[1].set_xlim(ft - 0.2, t_hi)
        sel = (s["t_s"] >= ft - 0.2) & (s["t_s"] <= t_hi)
        for ax, key in ((axes[0], "r1_rad"), (axes[1], "r2_rad")):
            if sel.any():
                top = max(3 * det.sigma_phi, float(np.nanmax(np.abs(s[key][sel]))) * 1.1)
                ax.set_ylim(-top, top)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    _layout(fig)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def motors(res: Result, path: Path, title: str) -> None:
    """Yaw (spin) rate, the four rotor speeds, and the thrust direction."""
    s = res.series
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axes[0].plot(s["t_s"], s["r_rad_s"], "tab:blue", lw=1.2)
    axes[0].set_ylabel("yaw rate r [rad/s]")
    for k in range(1, 5):
        axes[1].plot(s["t_s"], s[f"omega{k}_rad_s"], lw=1.0, label=f"motor {k}")
    axes[1].set_ylabel("rotor speed [rad/s]")
    axes[1].legend(fontsize=7, ncol=4, loc="lower left")
    for c in "xyz":
        axes[2].plot(s["t_s"], s[f"thrust_dir_{c}"], lw=1.0, label=f"n_{c}")
    axes[2].set_ylabel("thrust direction\n(body z in earth)")
    axes[2].legend(fontsize=7, ncol=3, loc="lower left")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        _mark_events(ax, res)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    _layout(fig)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def path3d(res: Result, path: Path, title: str) -> None:
    """The flown 3-D path against the desired one."""
    s = res.series
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(s["x_ref_m"], s["y_ref_m"], s["z_ref_m"], "k--", lw=1, label="desired")
    ax.plot(s["x_m"], s["y_m"], s["z_m"], "tab:blue", lw=1.2, label="quadrotor")
    ft = res.metrics["fault_time_s"]
    if ft is not None:
        i = int(np.searchsorted(s["t_s"], ft))
        if i < len(s["t_s"]):
            ax.scatter([s["x_m"][i]], [s["y_m"][i]], [s["z_m"][i]], color="tab:red", label="fault")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    _layout(fig)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def run_figures(res: Result, out: Path, label: str) -> list[str]:
    """The standard figures of one run; returns their file names."""
    names = {
        "tracking.png": tracking,
        "residuals.png": residuals,
        "motors.png": motors,
        "path3d.png": path3d,
    }
    for name, fn in names.items():
        fn(res, out / name, label)
    return list(names)
