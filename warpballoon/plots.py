"""Pictures: simulated curves against references (matplotlib) and renders of shapes (VTK).

Both are writers, imported only by scenes and the CLI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_curves(path: Path, xlabel: str, ylabel: str, curves: list[dict], title: str = "") -> None:
    """``curves``: dicts with x, y, label and optional style ('line' or 'points') and color.

    Give the simulation and the reference of one case the same ``color`` (any matplotlib
    colour, e.g. "C0"); curves without one take the next colour of the cycle.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    for c in curves:
        colour = {"color": c["color"]} if c.get("color") is not None else {}
        if c.get("style") == "points":
            ax.plot(c["x"], c["y"], "o", ms=5, mfc="none", label=c["label"], **colour)
        else:
            ax.plot(c["x"], c["y"], "-", lw=1.6, label=c["label"], **colour)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _font_file() -> str | None:
    """A TrueType font with Greek letters (matplotlib's DejaVu Sans); VTK's own fonts lack them."""
    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    except Exception:  # pragma: no cover - matplotlib is a dependency
        return None
    return str(path) if path.exists() else None


def render_surface(path: Path, points: np.ndarray, triangles: np.ndarray, cell_values: np.ndarray,
                   label: str, mirror: tuple[bool, bool, bool] = (False, False, False), *,
                   title: str | None = None, bar_label: str | None = None) -> None:
    """Off-screen render (PNG, 900 × 700) of the deformed membrane coloured by a per-triangle field.

    ``label`` names the field (the array name); ``bar_label`` is the colour bar's title, a
    name with its unit such as "largest principal stretch λ1 [-]" (default: ``label``);
    ``title`` is written above the picture (the case, the state).  ``mirror`` reflects a
    symmetric partial model across x = 0, y = 0, z = 0 so the picture shows the whole
    balloon.  VTK directly: pyvista's import alone cost 0.7 s, a sixth of the demo.
    """
    import textwrap

    import vtkmodules.vtkRenderingFreeType  # noqa: F401 -- registers the text renderer
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 -- registers the render window
    from matplotlib import colormaps
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkLookupTable, vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOImage import vtkPNGWriter
    from vtkmodules.vtkRenderingAnnotation import vtkScalarBarActor
    from vtkmodules.vtkRenderingCore import (vtkActor, vtkPolyDataMapper, vtkRenderer, vtkRenderWindow, vtkTextActor,
                                             vtkWindowToImageFilter)

    pts, tris, vals = [points], [triangles], [cell_values]
    for axis, on in enumerate(mirror):
        if not on:
            continue
        n = len(pts)
        for k in range(n):
            q = pts[k].copy()
            q[:, axis] *= -1.0
            pts.append(q)
            tris.append(tris[k][:, ::-1])
            vals.append(vals[k])
    offset = np.cumsum([0] + [len(q) for q in pts[:-1]])
    faces = np.concatenate([t + o for t, o in zip(tris, offset)]).astype(np.int64)
    xyz, values = np.concatenate(pts).astype(float), np.concatenate(vals).astype(float)
    mesh = vtkPolyData()
    vertices = vtkPoints()
    vertices.SetData(numpy_to_vtk(xyz, deep=True))
    mesh.SetPoints(vertices)
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(faces.ravel(), deep=True))
    mesh.SetPolys(cells)
    scalars = numpy_to_vtk(values, deep=True)
    scalars.SetName(label)
    mesh.GetCellData().SetScalars(scalars)
    low, high = float(np.min(values)), float(np.max(values))
    lut = vtkLookupTable()
    lut.SetNumberOfTableValues(256)
    for k, rgba in enumerate(colormaps["viridis"](np.linspace(0.0, 1.0, 256))):
        lut.SetTableValue(k, *rgba)
    lut.SetTableRange(low, high)
    mapper = vtkPolyDataMapper()
    mapper.SetInputData(mesh)
    mapper.SetLookupTable(lut)
    mapper.SetScalarModeToUseCellData()
    mapper.SetScalarRange(low, high)
    actor = vtkActor()
    actor.SetMapper(mapper)
    actor.GetProperty().EdgeVisibilityOn()
    actor.GetProperty().SetEdgeColor(0.27, 0.27, 0.27)
    actor.GetProperty().SetLineWidth(0.3)
    font = _font_file()

    def text(prop, size):
        prop.SetColor(0.0, 0.0, 0.0)
        prop.SetFontSize(size)
        prop.ShadowOff()
        if font is not None:
            prop.SetFontFamily(4)  # VTK_FONT_FILE
            prop.SetFontFile(font)

    def caption(words, size, x, y, top):
        actor2d = vtkTextActor()
        actor2d.SetInput(words)
        text(actor2d.GetTextProperty(), size)
        actor2d.GetTextProperty().SetJustificationToCentered()
        if top:
            actor2d.GetTextProperty().SetVerticalJustificationToTop()
        actor2d.GetPositionCoordinate().SetCoordinateSystemToNormalizedViewport()
        actor2d.SetPosition(x, y)
        return actor2d

    bar = vtkScalarBarActor()
    bar.SetLookupTable(lut)
    bar.SetOrientationToHorizontal()
    bar.SetTextPositionToPrecedeScalarBar()  # tick labels below the bar; its title, above, is a caption
    bar.SetPosition(0.2, 0.02)
    bar.SetWidth(0.6)
    bar.SetHeight(0.1)
    span, size = high - low, max(abs(low), abs(high))
    # enough digits that neighbouring ticks differ (a sphere's stretches span 2.99 ... 3.01)
    digits = int(np.clip(np.ceil(np.log10(size / span)) + 2, 3, 8)) if span > 0 and size > 0 else 3
    bar.SetLabelFormat(f"%.{digits}g")
    bar.UnconstrainedFontSizeOn()
    text(bar.GetLabelTextProperty(), 14)
    renderer = vtkRenderer()
    renderer.SetBackground(1.0, 1.0, 1.0)
    renderer.AddActor(actor)
    renderer.AddViewProp(bar)
    renderer.AddViewProp(caption(bar_label or label, 18, 0.5, 0.125, top=False))
    if title:
        renderer.AddViewProp(caption("\n".join(textwrap.wrap(title, 62)), 22, 0.5, 0.98, top=True))
    centre = 0.5 * (xyz.min(axis=0) + xyz.max(axis=0))
    camera = renderer.GetActiveCamera()  # isometric: looking along −(1, 1, 1), z up
    camera.SetFocalPoint(*centre)
    camera.SetPosition(*(centre + np.ptp(xyz, axis=0).max() * np.ones(3)))
    camera.SetViewUp(0.0, 0.0, 1.0)
    renderer.ResetCamera()
    window = vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(900, 700)
    window.AddRenderer(renderer)
    window.Render()
    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.Update()
    writer = vtkPNGWriter()
    writer.SetFileName(str(path))
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    window.Finalize()


def plot_panels(path: Path, panels: list[dict], xlabel: str, ylabel: str, title: str = "", columns: int = 4) -> None:
    """Side-by-side panels sharing the axes' labels.

    Each panel: {"title", "curves": [...], optional "hlines": [(y, label), ...], "ylim",
    "ylabel" (the panel's own, in place of ``ylabel``) and ``"legend_below": True`` (a legend
    of more entries than the axes can hold without covering the curves goes under them)};
    each curve: x, y, label and optional color, linestyle, lw, alpha, marker, mfc (the
    marker's face colour, "none" for open markers) and ``marker_at`` ((x, y) of a point to
    mark with a cross, e.g. where a run was flagged unstable; None for none).  More than
    ``columns`` panels wrap onto further rows.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(panels))
    cols, rows = min(n, columns), -(-n // columns)
    below = [_legend_entries(p) for p in panels if p.get("legend_below")]
    # the axes keep their height; the figure grows by the legend's (0.15 in a line at 7 pt)
    extra = 0.3 + 0.15 * max(below) if below else 0.0
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, (4.4 + extra) * rows), dpi=120, squeeze=False,
                             layout="constrained" if below else None)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, panel in zip(axes.ravel(), panels):
        for c in panel.get("curves", []):
            kw = {"color": c["color"]} if c.get("color") is not None else {}
            kw.update((key, c[key]) for key in ("marker", "mfc") if c.get(key))
            (line,) = ax.plot(c["x"], c["y"], linestyle=c.get("linestyle", "-"), lw=c.get("lw", 1.6),
                              alpha=c.get("alpha", 1.0), label=c["label"], **kw)
            mark = c.get("marker_at")
            if mark is not None and mark[1] is not None:
                ax.plot([mark[0]], [mark[1]], "x", ms=9, mew=2, color=line.get_color(),
                        label=f"{c['label']}: flagged unstable")
        for y, label in panel.get("hlines", []):
            ax.axhline(y, color="0.5", lw=0.8, ls=":", label=label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(panel.get("ylabel", ylabel))
        if panel.get("title"):
            ax.set_title(panel["title"], fontsize=9)
        if panel.get("ylim") is not None:
            ax.set_ylim(*panel["ylim"])
        ax.grid(alpha=0.3)
        if panel.get("legend_below"):
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12))
        else:
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    if not below:  # constrained layout has placed everything already
        fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _legend_entries(panel: dict) -> int:
    curves = panel.get("curves", [])
    marks = [c for c in curves if c.get("marker_at") is not None and c["marker_at"][1] is not None]
    return len(curves) + len(marks) + len(panel.get("hlines", []))


def symmetry_images(angle: float) -> list[np.ndarray]:
    """The 2×2 maps that tile the whole cross-section with copies of the sector
    0 ≤ θ ≤ ``angle`` bounded by two symmetry planes: rotations by 2·angle·k, each with
    and without the mirror image in θ = 0."""
    mirror = np.diag([1.0, -1.0])
    out = []
    for k in range(int(round(np.pi / angle))):
        c, s = np.cos(2 * angle * k), np.sin(2 * angle * k)
        rot = np.array([[c, -s], [s, c]])
        out += [rot, rot @ mirror]
    return out


def render_cross_sections(path: Path, sections: list[dict], angle: float, title: str = "") -> None:
    """Cross-sections at several pressures (seed 001 Fig. 6), one panel each, tiled by
    symmetry to the whole circumference.

    Each section: ``pressure`` (Pa), ``balloon`` (segments (m, 2, 2) of the balloon's
    mid cross-section, m) with ``balloon_sigma1`` (Pa per segment), optionally ``wall``
    (a polyline (k, 2) of the lumen, m) and ``tissue`` (polygons (q, 4, 2), m) with
    ``tissue_sigma1`` (Pa per polygon).  Balloon and tissue have their own colour bars.
    Every panel has the scale of the widest balloon, so the panels share their axes and
    only the outer ones carry tick labels (each panel's own labels ran into its neighbour).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PolyCollection

    images = symmetry_images(angle)
    b_max = max(float(np.max(s["balloon_sigma1"])) for s in sections)
    has_tissue = any(s.get("tissue") is not None for s in sections)
    if has_tissue:
        t_vals = np.concatenate([s["tissue_sigma1"] for s in sections])
        t_lo, t_hi = float(np.percentile(t_vals, 1)), float(np.percentile(t_vals, 99))
    fig, axes = plt.subplots(1, len(sections), figsize=(3.4 * len(sections), 3.9), dpi=120, squeeze=False,
                             sharex=True, sharey=True, layout="constrained")
    axes = axes[0]
    reach = 1.15e3 * max(float(np.max(np.abs(s["balloon"]))) for s in sections)
    lc = pc = None
    for ax, sec in zip(axes, sections):
        for m in images:
            if sec.get("tissue") is not None:
                pc = PolyCollection(sec["tissue"] @ m.T * 1e3, cmap="magma", edgecolors="none")
                pc.set_array(np.asarray(sec["tissue_sigma1"]))
                pc.set_clim(t_lo, t_hi)
                ax.add_collection(pc)
            lc = LineCollection(sec["balloon"] @ m.T * 1e3, cmap="viridis", linewidths=2.0)
            lc.set_array(np.asarray(sec["balloon_sigma1"]))
            lc.set_clim(0.0, b_max)
            ax.add_collection(lc)
            if sec.get("wall") is not None:
                w = sec["wall"] @ m.T * 1e3
                ax.plot(w[:, 0], w[:, 1], "-", color="#b03030", lw=0.8)
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        ax.set_title(f"{sec['pressure']:.0f} Pa", fontsize=10)
        ax.set_xlabel("x [mm]")
    axes[0].set_ylabel("y [mm]")
    fig.colorbar(lc, ax=list(axes), shrink=0.75, label="balloon σ1 [Pa]", pad=0.01)
    if pc is not None:
        fig.colorbar(pc, ax=list(axes), shrink=0.75, label="tissue σ1 [Pa]", pad=0.04)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path)
    plt.close(fig)


AXES_LEGEND_MAX = 6  # labels a panel's own legend may hold before one legend goes beside the panels


def plot_side_by_side(path: Path, panels: list[dict], xlabel: str, title: str = "",
                      figsize: tuple[float, float] = (11, 4.2)) -> None:
    """One row of panels sharing the x label, each with its own y label.

    Each panel: {"ylabel", "curves": [...]}; each curve: x, y, label and optional style
    ('points': markers, as for simulated nodes or bin means; 'line', the default: a line,
    as for a reference solution) and optional color (a simulation and its reference alike).
    More than :data:`AXES_LEGEND_MAX` labels go into one legend beside the panels (each
    label once), so that they cover no data.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=figsize, dpi=120, squeeze=False)
    legend = {}
    for ax, panel in zip(axes[0], panels):
        for c in panel["curves"]:
            if c.get("style") == "points":
                line, = ax.plot(c["x"], c["y"], "o", ms=3, label=c["label"], color=c.get("color"))
            else:
                line, = ax.plot(c["x"], c["y"], "-", lw=1.2, label=c["label"], color=c.get("color"))
            legend.setdefault(c["label"], line)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(panel["ylabel"])
        ax.grid(alpha=0.3)
    beside = max((len(pn["curves"]) for pn in panels), default=0) > AXES_LEGEND_MAX
    if beside:
        fig.legend(list(legend.values()), list(legend), loc="center right", fontsize=8)
    else:
        for ax, panel in zip(axes[0], panels):
            if panel["curves"]:
                ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 0.86, 1.0) if beside else None)
    fig.savefig(path)
    plt.close(fig)
