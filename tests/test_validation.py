"""The simulator against the closed-form and ODE references (acceptance 3-6)."""

import importlib

import numpy as np
import pytest

from warpballoon import observables as obs
from warpballoon.materials import PDMS_SYLGARD184, MooneyRivlin, NeoHookean, Ogden
from warpballoon.reference import cylinder_pressure, sphere_limit_point, sphere_pressure
from warpballoon.reference.clamped_disk import DiskCurve
from warpballoon.studies.seed002 import compare_quasi_static
from warpballoon.setups import sphere_model, tube_model
from warpballoon.solvers.loadstep import continuation

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("validation")

R, H = 0.05, 3e-4


def sphere_errors(material, model_kind="membrane", n=12, max_stretch=3.0, steps=12, solver="newton"):
    model = sphere_model(R, H, material, n, octants=1, model_kind=model_kind)
    st = model.initial_state()
    v0 = st.volume
    lam = np.linspace(1.0, max_stretch, steps + 1)[1:]
    states = continuation(model, st, "volume", v0 * lam ** 3, solver=solver)
    sim_lam = np.array([(s.volume / v0) ** (1 / 3) for s in states])
    p = np.array([s.pressure for s in states])
    return sim_lam, p, p / sphere_pressure(material, R, H, sim_lam) - 1.0


@pytest.mark.parametrize("material", [NeoHookean(1e6), MooneyRivlin(0.9e6, 0.1e6)], ids=["nh", "mr"])
def test_sphere_pressure_through_the_maximum(material):
    lam_max, _ = sphere_limit_point(material, R, H)
    lam, p, err = sphere_errors(material)
    assert np.sum(lam > 1.05 * lam_max) >= 5, "volume control must pass the pressure maximum"
    assert np.sum(lam < lam_max) >= 1
    assert np.abs(err).max() < 0.01, f"largest error {np.abs(err).max():.4f}"
    assert np.argmax(p) not in (0, len(p) - 1), "the simulated curve has an interior maximum"


def test_sphere_fire_agrees_with_newton():
    mat = NeoHookean(1e6)
    lam_n, p_n, _ = sphere_errors(mat, n=6, max_stretch=2.0, steps=3)
    lam_f, p_f, err_f = sphere_errors(mat, n=6, max_stretch=2.0, steps=3, solver="fire")
    assert np.allclose(lam_n, lam_f, rtol=1e-4)
    assert np.allclose(p_n, p_f, rtol=1e-3)


def test_spring_network_misses_the_sphere_reference():
    """A harmonic spring net with the same small-strain shear modulus is off by tens of percent.

    Measured at n = 12: it is close at small stretch, but has no Poisson contraction of the
    thickness, so the pressure keeps rising: 40-80 % too high beyond the limit point.
    """
    mat = NeoHookean(1e6)
    lam, p, err = sphere_errors(mat, model_kind="springs", max_stretch=2.5, steps=6)
    assert np.abs(err).max() > 0.3
    lam_m, p_m, err_m = sphere_errors(mat, max_stretch=2.5, steps=6)
    assert np.abs(err).max() > 20 * np.abs(err_m).max()


def test_pdms_tube_matches_cylinder_reference_up_to_hoop_stretch_2_4():
    radius, h = 1.01e-3, 0.5e-6
    model = tube_model(radius, h, PDMS_SYLGARD184, 0.5e-3, 24, 4)
    loads = np.concatenate([np.linspace(50, 1000, 8), np.linspace(2000, 22e3, 12)])
    states = continuation(model, model.initial_state(), "pressure", loads)
    lam = np.array([obs.mean_radial_position(model, s) / radius for s in states])
    err = np.array([s.pressure for s in states]) / cylinder_pressure(PDMS_SYLGARD184, radius, h, lam) - 1.0
    assert lam.max() >= 2.4
    assert np.abs(err[lam <= 2.4]).max() < 0.01


@pytest.fixture(scope="module")
def bubble():
    return importlib.import_module("warpballoon.scenes.bubble_inflation")


@pytest.fixture(scope="module")
def bubble_reference(bubble):
    return DiskCurve(NeoHookean(115590.0), 0.075, 1.57e-3)


def run_bubble(bubble, reference, tmp_path, **over):
    from warpballoon.io import ObservablesCSV
    from warpballoon.scene import resolve

    p = resolve(bubble.PARAMETERS, {"vtu": False, **over})
    csv = ObservablesCSV(tmp_path / "o.csv")
    _, _, rows = bubble.inflate(p, 115590.0, csv, tmp_path, False, "t")
    csv.close()
    return compare_quasi_static(rows, reference)


def test_clamped_disk_matches_ode_at_default_resolution(bubble, bubble_reference, tmp_path):
    c = run_bubble(bubble, bubble_reference, tmp_path)
    assert c["points_below_095pmax"] >= 5
    assert c["pole_height_max_error_below_095pmax"] < 0.01
    assert abs(c["max_pressure_error"]) < 0.01
    assert c["passed_maximum"]


def test_clamped_disk_error_falls_under_refinement(bubble, bubble_reference, tmp_path):
    rings = [8, 12, 16, 24]
    errs = [run_bubble(bubble, bubble_reference, tmp_path, n_rings=n)["pole_height_max_error_below_095pmax"]
            for n in rings]
    assert all(a > b for a, b in zip(errs, errs[1:])), errs
    order = np.polyfit(np.log(1.0 / np.array(rings)), np.log(errs), 1)[0]
    assert order > 1.5, f"observed order {order:.2f}"


OTHER_MATERIALS = {
    "mooney_rivlin": ({"material": "mooney_rivlin", "c10": (115590.0,), "c01": 2000.0}, MooneyRivlin(115590.0, 2000.0)),
    "ogden": ({"material": "ogden", "mu": (3.4e5, 650.0, -5.5e3), "alpha": (1.3, 5.0, -2.0)},
              Ogden((3.4e5, 650.0, -5.5e3), (1.3, 5.0, -2.0))),
}


@pytest.mark.parametrize("name", list(OTHER_MATERIALS))
def test_clamped_disk_other_materials_match_their_ode_reference(bubble, tmp_path, name):
    """Mooney-Rivlin and Ogden bubbles (coarser mesh, fewer steps) within the neo-Hookean tolerances."""
    from warpballoon.reference import ClampedDisk
    from warpballoon.scene import execute

    sets, material = OTHER_MATERIALS[name]
    summary = execute(bubble, {**sets, "vtu": False, "n_rings": 14, "steps": 18}, tmp_path / name, progress=False)
    (c,) = summary["cases"].values()
    # the comparison used this material's reference, not the neo-Hookean one
    assert c["reference_max_pressure_Pa"] == pytest.approx(
        ClampedDisk(material, 0.075, 1.57e-3).pressure_maximum(4.5).pressure, rel=1e-9)
    assert c["points_below_095pmax"] >= 5
    assert c["pole_height_max_error_below_095pmax"] < 0.01
    assert abs(c["max_pressure_error"]) < 0.01
    assert c["passed_maximum"]


@pytest.mark.parametrize("sets, match", [
    ({"mu": "1e5", "alpha": "2"}, r"mu = 100000.0 applies only to material=ogden, not neo_hookean"),
    ({"material": "mooney_rivlin", "c01": "1e4", "alpha": "2"}, r"alpha = 2.0 applies only to material=ogden"),
    ({"material": "ogden"}, r"material=ogden needs mu and alpha of equal length.*got 0 mu and 0 alpha"),
    ({"material": "ogden", "mu": "1e5,2e3", "alpha": "2"}, r"equal length.*got 2 mu and 1 alpha"),
    ({"material": "ogden", "mu": "1e5", "alpha": "2", "c10": "1e5"}, r"c10 = 100000.0 does not apply to material=ogden"),
    ({"material": "ogden", "mu": "1e5", "alpha": "2", "c01": "1e4"}, r"c01 = 10000.0 applies only to material=mooney_rivlin"),
    ({"material": "ogden", "mu": "1e5", "alpha": "-2"}, r"Ogden term 0: mu = 100000 Pa, alpha = -2 must have mu\*alpha > 0"),
    ({"material": "ogden", "mu": "1e5", "alpha": "0"}, r"alpha = 0 must have mu\*alpha > 0"),
    ({"material": "ogden", "mu": "1e5,nan", "alpha": "2,4"}, r"mu.* must be( a)? finite"),
    ({"c01": "1e4"}, r"c01 = 10000.0 applies only to material=mooney_rivlin, not neo_hookean"),
    ({"material": "mooney_rivlin"}, r"material=mooney_rivlin needs c01 > 0, got c01 = 0.0"),
    ({"c10": "1e5,-2"}, r"c10 values must be positive, got -2.0"),
    ({"c10": "nan"}, r"c10 must be( a)? finite"),
    ({"c10": "1e5,1e5"}, r"c10 lists a value twice"),
    ({"material": "rubber"}, r"material must be one of neo_hookean, mooney_rivlin, ogden, got 'rubber'"),
    ({"steps": "0"}, r"steps must be an integer >= 1, got 0"),
    ({"n_rings": "1"}, r"n_rings must be an integer >= 2, got 1"),
    ({"radius": "inf"}, r"radius must be( a)? finite"),
    ({"thickness": "-1e-3"}, r"thickness must be positive, got -0.001"),
    ({"control": "gas"}, r"control must be 'volume' or 'pressure', got 'gas'"),
    ({"solver": "cg"}, r"solver must be .*'cg'"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 3 else None)
def test_bubble_bad_parameters_raise_before_anything_is_written(bubble, tmp_path, sets, match):
    from warpballoon.scene import execute

    out = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        execute(bubble, sets, out, progress=False)
    assert not out.exists()
