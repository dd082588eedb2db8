"""One look for the report figures (campaign summary, envelope, replay): rc settings, saving.

Matplotlib with the Agg backend (no screen needed). Builders draw inside `styled()`, so line
widths, font sizes, layout and resolution are set here once, not at every call.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {"lines.linewidth": 0.8, "legend.fontsize": 7, "axes.titlesize": 9,
         "figure.titlesize": 9, "grid.alpha": 0.3, "savefig.dpi": 110,
         "figure.constrained_layout.use": True, "axes.grid": False}


def styled():
    """Context in which report figures are built and saved."""
    return plt.rc_context(STYLE)


def save(fig, path: Path) -> None:
    """Write fig as a PNG at the style's resolution and release it."""
    with styled():
        fig.savefig(path)
    plt.close(fig)
