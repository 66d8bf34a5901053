"""The library parts the plates scene (seed 000) is assembled from, each on its own: the
reference wrapper and its start-gap shift, the constant-pressure reach, the gas on the
absolute pressure, the plate-contact measures and the slip front, Table 2 and the
side-by-side figure."""

import csv
from types import SimpleNamespace

import numpy as np
import pytest

from warpballoon import observables as obs
from warpballoon.plots import plot_side_by_side
from warpballoon.loads import AmbientGas, GasLaw
from warpballoon.materials import make_material
from warpballoon.mesh import disk
from warpballoon.reference import (PlatesReferences, constant_pressure_reach, describe_constant_pressure,
                                   reference_kind)
from warpballoon.studies import seed000

R, H, STRETCH = 0.05, 3e-4, 3.0
MAT = make_material("mooney_rivlin", c10=0.9e6, c01=0.1e6)


def test_reference_kind():
    assert [reference_kind(m) for m in (0.0, 0.3, float("inf"))] == ["frictionless", "stick_slip", "no_slip"]


def test_references_count_from_first_touch():
    """A plate that starts 1 cm above the pole has the references of one that starts on it,
    1 cm later; before touch there are none (nan), and before the plate moves no columns."""
    ticks = []
    on_pole = PlatesReferences(MAT, R, H, STRETCH, (0.0,), 0.0425, on_step=ticks.append)
    gapped = PlatesReferences(MAT, R, H, STRETCH, (0.0,), 0.0525, start_gap=0.01)
    assert ticks == [26] * 26  # the frictionless curve's 26 contact angles, all planned at once
    a, b = on_pole.at("frictionless", 0.02), gapped.at("frictionless", 0.03)
    assert a == pytest.approx(b, rel=1e-12)
    assert all(np.isnan(v) for v in gapped.at("frictionless", 0.005).values())
    assert on_pole.for_run(0.0) == {"frictionless": "frictionless"} and not on_pole.failed
    cols = seed000.reference_columns(on_pole, 0.0, 0.02, 0.01)
    assert list(cols) == ["frictionless_plate_force_N", "frictionless_contact_radius_m",
                          "frictionless_equator_radius_m", "frictionless_pressure_Pa"]
    assert cols["frictionless_plate_force_N"] == a["plate_force"]
    assert set(seed000.reference_columns(on_pole, 0.0, 0.0, 0.0).values()) == {None}
    assert seed000.reference_columns(None, 0.0, 0.02, 0.01) == {}


def test_the_swept_slip_front_is_the_innermost_over_the_step():
    """A step's innermost sliding node slid at some time in it: the reference's front is
    the smallest over the step, whether it moves inwards (the slip spreading to the pole)
    or outwards (the stick zone regrowing from it, seed 000's deep squeeze at μ = 0.1)."""
    refs = PlatesReferences(MAT, R, H, STRETCH, (0.0,), 0.01)
    d = np.linspace(0.0, 0.1, 11)
    front = np.array([0.05, 0.03, 0.01, 0.0, 0.0, 0.0, 0.02, 0.04, 0.06, 0.08, 0.10])
    def state(a, f, radius, regime):
        return SimpleNamespace(plate_displacement=a, front_radius=f, plate_force=1.0, contact_radius=radius,
                               equator_radius=1.0, pressure=1.0, volume=1.0, regime=regime)

    refs.curves[("stick_slip", 0.1)] = [state(a, f, 0.2, "partial" if f > 0 else "slip") for a, f in zip(d, front)]
    # everything sticking: the front is the contact radius by convention, nothing was swept
    refs.curves[("stick_slip", 0.5)] = [state(a, 0.5 * a, 0.5 * a, "stick") for a in d]
    assert refs.swept_front(("stick_slip", 0.5), 0.02, 0.05) == pytest.approx(0.025)
    key = ("stick_slip", 0.1)
    assert refs.swept_front(key, 0.0, 0.015) == pytest.approx(0.02)     # inwards: the step's end
    assert refs.swept_front(key, 0.015, 0.045) == pytest.approx(0.0)    # reaches the pole inside
    assert refs.swept_front(key, 0.065, 0.095) == pytest.approx(0.03)   # outwards: the step's start
    assert refs.swept_front(key, 0.07, 0.07) == pytest.approx(0.04)
    assert np.isnan(refs.swept_front(key, 0.09, 0.2))                    # past the traced range
    row = seed000.reference_columns(refs, 0.1, 0.095, 0.065)
    assert row["stick_slip_front_radius_m"] == pytest.approx(0.03)


def test_constant_pressure_reach_and_its_reason():
    info = constant_pressure_reach(MAT, R, H, STRETCH)
    shifted = constant_pressure_reach(MAT, R, H, STRETCH, start_gap=0.004)
    assert shifted["reach_m"] == pytest.approx(info["reach_m"] + 0.004, rel=1e-12)
    text = describe_constant_pressure(info, STRETCH, "mooney_rivlin balloon")
    assert text.startswith("with the pressure held at its pre-squeeze value p_s = 14380.2 Pa, this mooney_rivlin")
    assert "dp/dλ = 39.5 Pa" in text and "2.58 mm" in text


def test_ambient_gas_conserves_the_absolute_pressure_law():
    gas = AmbientGas("adiabatic", 1.4, 101325.0).charge(14000.0, 2e-3)
    v = gas.volume_at(15000.0)
    assert gas.pressure(v) == pytest.approx(15000.0, rel=1e-12)
    assert (15000.0 + 101325.0) * v ** 1.4 == pytest.approx((14000.0 + 101325.0) * 2e-3 ** 1.4, rel=1e-12)
    assert gas.invariant(15000.0, v) == pytest.approx(gas.invariant(14000.0, 2e-3), rel=1e-12)
    plain, gauge = GasLaw("isothermal").charge(14000.0, 2e-3), AmbientGas("isothermal").charge(14000.0, 2e-3)
    assert gauge.pressure(2.1e-3) == plain.pressure(2.1e-3) and gauge.dvolume_dp(1e4) == plain.dvolume_dp(1e4)


def test_plate_contact_measures_a_patch_of_gas_pressure():
    """Traction p inside a circle of radius 0.5 m, none outside: the patch where the lumped
    traction exceeds p/2 is that circle to about an element, and the force balances p A."""
    mesh = disk(1.0, 20)
    x = mesh.vertices
    nodes = np.arange(mesh.n_nodes)
    p = 1e4
    inside = np.linalg.norm(x[:, :2], axis=1) < 0.5
    force = np.where(inside, p, 0.0) * mesh.nodal_areas(x)
    c = obs.plate_contact(mesh, x, nodes, force, p)
    assert c["radius"] == pytest.approx(0.5, abs=0.05)
    assert c["area"] == pytest.approx(np.pi * c["radius"] ** 2, rel=1e-12)
    assert abs(c["force_balance_error"]) < 0.1
    # a quarter model's patch and force are a quarter of the whole: the same balance
    quarter = obs.plate_contact(mesh, x, nodes, force, p, copies=4)
    assert quarter["force"] == 4 * c["force"] and quarter["area"] == pytest.approx(4 * c["area"], rel=1e-12)
    assert quarter["force_balance_error"] == pytest.approx(c["force_balance_error"], abs=1e-12)
    assert np.array_equal(c["traction"][inside], np.full(inside.sum(), p))
    none = obs.plate_contact(mesh, x, nodes, np.zeros(mesh.n_nodes), p)
    assert none["force"] == 0 and none["area"] == 0 and none["force_balance_error"] is None


def test_slip_front_is_the_innermost_node_whose_anchor_moved():
    x = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.03, 0.0, 0.0]])
    nodes = np.arange(4)
    hist = lambda anchored, anchor: SimpleNamespace(anchored=np.array(anchored), anchor=np.array(anchor, float))
    before = hist([1, 1, 1, 0], [[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0, 0, 0]])
    now = hist([1, 1, 1, 1], [[0, 0, 0], [0.011, 0, 0], [0.021, 0, 0], [0.03, 0, 0]])
    assert obs.slip_front(x, nodes, now, before, 0.03, R) == pytest.approx(0.01)
    assert obs.slip_front(x, nodes, before, before, 0.025, R) == 0.025  # all stick: the contact radius
    assert obs.slip_front(x, nodes, now, None, 0.03, R) == 0.03  # first contact
    assert obs.slip_front(x, nodes, hist([0] * 4, np.zeros((4, 3))), None, 0.0, R) is None


def test_table2_rows_and_the_side_by_side_figure(tmp_path):
    p = {"radius": R, "ambient_pressure": 0.0}
    rows = [{"plate_displacement_m": d, "equator_radius_m": 0.15 + d, "frictionless_equator_radius_m": 0.151 + d}
            for d in (0.0, 0.0063, 0.01, 0.0213)]
    seed000.table2(tmp_path, p, [{"friction": 0.0, "rows": rows}])
    with open(tmp_path / "table2.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [float(r["plate_displacement_m"]) for r in table] == [0.0063, 0.0213]
    assert float(table[0]["l_over_r0"]) == pytest.approx(0.1563 / R - 1)
    assert float(table[1]["paper_theory_l_over_r0"]) == 2.18
    seed000.table2(tmp_path / "none", p, [{"friction": 0.0, "rows": rows[:1]}])
    assert not (tmp_path / "none").exists()
    curve = {"x": [0, 1], "y": [1, 2], "label": "a"}
    plot_side_by_side(tmp_path / "f.png", [{"ylabel": "y", "curves": [dict(curve, style="points"), curve]},
                                           {"ylabel": "z", "curves": [curve]}], "x", "title")
    assert (tmp_path / "f.png").stat().st_size > 0


def test_many_curves_share_one_legend_beside_the_panels(tmp_path, monkeypatch):
    """Seed 000's 60° figure has 14 curves a panel: per-panel legends covered the data."""
    import matplotlib.figure

    saved = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", lambda fig, path, **kw: saved.append(fig))
    curves = [{"x": [0, 1], "y": [k, k + 1], "label": f"mu = {k}"} for k in range(8)]
    plot_side_by_side(tmp_path / "many.png", [{"ylabel": "y", "curves": curves}, {"ylabel": "z", "curves": curves}],
                      "x")
    plot_side_by_side(tmp_path / "few.png", [{"ylabel": "y", "curves": curves[:2]}, {"ylabel": "z", "curves": []}], "x")
    many, few = saved
    assert len(many.legends) == 1 and len(many.legends[0].get_texts()) == 8
    assert all(ax.get_legend() is None for ax in many.axes)
    assert not few.legends and few.axes[0].get_legend() is not None and few.axes[1].get_legend() is None
