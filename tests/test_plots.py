"""Pictures (warpballoon.plots): nothing drawn over anything else."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.figure
import numpy as np
import pytest

from warpballoon.plots import render_cross_sections


def _collisions(fig) -> list[str]:
    """Tick labels of one axes that overlap another axes (its frame) or its tick labels."""
    renderer = fig.canvas.get_renderer()
    axes = [ax for ax in fig.axes if ax.get_visible()]
    labels = {}
    for n, ax in enumerate(axes):
        labels[n] = []
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for loc, t in zip(axis.get_ticklocs(), axis.get_ticklabels()):
                if lo <= loc <= hi and t.get_visible() and t.get_text():  # the ticks drawn
                    labels[n].append((t.get_text(), t.get_window_extent(renderer)))
    out = []
    for n, ax in enumerate(axes):
        for m, other in enumerate(axes):
            if m == n:
                continue
            frame = other.get_window_extent(renderer)
            for text, box in labels[n]:
                if box.overlaps(frame):
                    out.append(f"tick label {text!r} of axes {n} lies on axes {m}")
                for text2, box2 in labels[m]:
                    if m > n and box.overlaps(box2):
                        out.append(f"tick label {text!r} of axes {n} overlaps {text2!r} of axes {m}")
    return out


def _sections(with_tissue: bool) -> list[dict]:
    """Four growing rings in a wavy lumen, with the symmetry sector of 15°."""
    angle = np.pi / 12
    out = []
    for k, p in enumerate((100.0, 300.0, 500.0, 700.0)):
        th = np.linspace(0.0, angle, 25)
        r = 0.9e-3 + 0.1e-3 * k
        ring = np.column_stack([r * np.cos(th), r * np.sin(th)])
        sec = {"pressure": p, "balloon": np.stack([ring[:-1], ring[1:]], axis=1),
               "balloon_sigma1": np.linspace(0.0, 1e5 * (k + 1), len(th) - 1),
               "wall": np.column_stack([1.2e-3 * np.cos(th), 1.2e-3 * np.sin(th)])}
        if with_tissue:
            inner, outer = 1.2e-3, 1.6e-3
            quads = [[(inner * np.cos(a), inner * np.sin(a)), (outer * np.cos(a), outer * np.sin(a)),
                      (outer * np.cos(b), outer * np.sin(b)), (inner * np.cos(b), inner * np.sin(b))]
                     for a, b in zip(th[:-1], th[1:])]
            sec["tissue"] = np.array(quads)
            sec["tissue_sigma1"] = np.linspace(1e3, 1e4, len(quads))
        out.append(sec)
    return out, angle


@pytest.mark.parametrize("with_tissue", [False, True])
def test_cross_sections_tick_labels_collide_with_nothing(tmp_path, monkeypatch, with_tissue):
    found = {}
    real = matplotlib.figure.Figure.savefig

    def savefig(fig, path, *a, **k):
        real(fig, path, *a, **k)
        found["collisions"] = _collisions(fig)  # while the figure still has its canvas

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    sections, angle = _sections(with_tissue)
    render_cross_sections(tmp_path / "cross_sections.png", sections, angle, "title")
    assert (tmp_path / "cross_sections.png").stat().st_size > 10_000
    assert found["collisions"] == []


def test_panels_take_their_own_y_labels_and_open_markers(tmp_path, monkeypatch):
    from warpballoon.plots import plot_panels

    found = {}
    real = matplotlib.figure.Figure.savefig

    def savefig(fig, path, *a, **k):
        real(fig, path, *a, **k)
        found["axes"] = [ax for ax in fig.axes if ax.get_visible()]

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    curve = {"x": [0.5, 1.0], "y": [1.3, 1.2], "label": "a", "marker": "s", "mfc": "none"}
    plot_panels(tmp_path / "p.png", [{"ylabel": "max BAF", "curves": [curve]}, {"curves": [curve]}], "x [µm]", "shared")
    assert [ax.get_ylabel() for ax in found["axes"]] == ["max BAF", "shared"]
    line = found["axes"][0].get_lines()[0]
    assert line.get_marker() == "s" and line.get_markerfacecolor() == "none"


def test_render_surface_writes_the_picture_without_deprecated_vtk_calls(tmp_path):
    """The render on VTK directly: a 900 × 700 PNG of the mirrored octant, with no call VTK
    has deprecated (SetCells was, in 9.6)."""
    import warnings

    from PIL import Image

    from warpballoon.mesh import sphere
    from warpballoon.plots import render_surface

    m = sphere(1.0, 3, octants=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        render_surface(tmp_path / "s.png", m.vertices, m.triangles, 3.0 + 1e-3 * np.arange(m.n_triangles), "x",
                       mirror=(True, True, True), title="a title", bar_label="stretch [-]")
    img = np.asarray(Image.open(tmp_path / "s.png").convert("RGB"))
    assert img.shape == (700, 900, 3)
    centre = img[250:450, 350:550].reshape(-1, 3)
    assert (np.abs(centre.astype(int) - 255).sum(axis=1) > 60).mean() > 0.9  # the balloon fills the middle
