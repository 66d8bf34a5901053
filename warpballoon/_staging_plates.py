"""Parts of the plates scene (seed 000) waiting to move into their modules: the lead moves
:func:`plot_side_by_side` into :mod:`warpballoon.plots` (being edited when the scene was
split up).  SI units.
"""

from __future__ import annotations

from pathlib import Path


def plot_side_by_side(path: Path, panels: list[dict], xlabel: str, title: str = "",
                      figsize: tuple[float, float] = (11, 4.2)) -> None:
    """One row of panels sharing the x label, each with its own y label.

    Each panel: {"ylabel", "curves": [...]}; each curve: x, y, label and optional style
    ('points': markers joined by a thin line, as for simulated bin means; 'line', the
    default: a line, as for a reference solution).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=figsize, dpi=120, squeeze=False)
    for ax, panel in zip(axes[0], panels):
        for c in panel["curves"]:
            if c.get("style") == "points":
                ax.plot(c["x"], c["y"], "o-", ms=3, label=c["label"])
            else:
                ax.plot(c["x"], c["y"], "-", lw=1.2, label=c["label"])
        ax.set_xlabel(xlabel)
        ax.set_ylabel(panel["ylabel"])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
