"""Pictures: simulated curves against references (matplotlib) and renders of shapes (pyvista).

Both are writers, imported only by scenes and the CLI.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def plot_curves(path: Path, xlabel: str, ylabel: str, curves: list[dict], title: str = "") -> None:
    """``curves``: dicts with x, y, label and optional style ('line' or 'points')."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for c in curves:
        if c.get("style") == "points":
            ax.plot(c["x"], c["y"], "o", ms=5, mfc="none", label=c["label"])
        else:
            ax.plot(c["x"], c["y"], "-", lw=1.6, label=c["label"])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def render_surface(path: Path, points: np.ndarray, triangles: np.ndarray, cell_values: np.ndarray,
                   label: str, mirror: tuple[bool, bool, bool] = (False, False, False)) -> None:
    """Off-screen render of the deformed membrane coloured by a per-triangle field.

    ``mirror`` reflects a symmetric partial model across x = 0, y = 0, z = 0 so the
    picture shows the whole balloon.
    """
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    import pyvista as pv

    pv.OFF_SCREEN = True
    pts, tris, vals = [points], [triangles], [cell_values]
    for axis, on in enumerate(mirror):
        if not on:
            continue
        n = len(pts)
        for k in range(n):
            p = pts[k].copy()
            p[:, axis] *= -1.0
            pts.append(p)
            tris.append(tris[k][:, ::-1])
            vals.append(vals[k])
    offset = np.cumsum([0] + [len(p) for p in pts[:-1]])
    faces = np.concatenate([np.hstack([np.full((len(t), 1), 3), t + o]) for t, o in zip(tris, offset)])
    mesh = pv.PolyData(np.concatenate(pts), faces.ravel())
    mesh.cell_data[label] = np.concatenate(vals)
    plotter = pv.Plotter(off_screen=True, window_size=(900, 700))
    plotter.add_mesh(mesh, scalars=label, show_edges=True, edge_color="#444444", line_width=0.3,
                     cmap="viridis", scalar_bar_args={"title": label})
    plotter.view_isometric()
    plotter.screenshot(str(path))
    plotter.close()
