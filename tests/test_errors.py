"""Bad input gives a clear ValueError naming the problem, and nothing already written is lost."""

import csv
import json

import numpy as np
import pytest

from warpballoon.materials import MooneyRivlin, NeoHookean, Ogden
from warpballoon.membrane import MembraneTerm
from warpballoon.mesh import Mesh, check_mesh, sphere
from warpballoon.reference import sphere_limit_point
from warpballoon.scene import execute
from warpballoon.scenes import spherical_balloon
from warpballoon.setups import sphere_model
from warpballoon.solvers.loadstep import continuation

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)


def test_degenerate_reference_triangle():
    x = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    with pytest.raises(ValueError, match="degenerate"):
        check_mesh(Mesh(x, [[0, 1, 2]]))


def test_inverted_reference_triangle():
    with pytest.raises(ValueError, match="inverted"):
        check_mesh(Mesh(SQUARE, [[0, 1, 2], [0, 3, 2]]))


def test_non_manifold_mesh():
    x = np.vstack([SQUARE, [[0.5, 0.5, 1.0]]])
    with pytest.raises(ValueError, match="non-manifold"):
        check_mesh(Mesh(x, [[0, 1, 2], [0, 2, 3], [2, 0, 4]]))


def test_non_positive_thickness_and_moduli():
    m = sphere(1.0, 2, 1)
    with pytest.raises(ValueError, match="thickness"):
        MembraneTerm(m, NeoHookean(1e5), 0.0)
    with pytest.raises(ValueError, match="C10"):
        NeoHookean(-1.0)
    with pytest.raises(ValueError, match="shear modulus"):
        MooneyRivlin(1e5, -2e5)


def test_ogden_with_non_positive_initial_shear_modulus():
    with pytest.raises(ValueError, match="initial shear modulus"):
        Ogden((1e5, -2e5), (2.0, 2.0))


def test_unknown_set_key_writes_nothing(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("earlier result")
    with pytest.raises(ValueError, match="unknown parameter 'radiuss'.*valid keys"):
        execute(spherical_balloon, ["radiuss=0.1"], out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_pressure_beyond_maximum_suggests_volume_control():
    mat = NeoHookean(1e6)
    model = sphere_model(0.05, 3e-4, mat, 4, octants=1)
    _, p_max = sphere_limit_point(mat, 0.05, 3e-4)
    with pytest.raises(ValueError, match="pressure maximum.*volume control"):
        continuation(model, model.initial_state(), "pressure", [0.5 * p_max, 1.2 * p_max], max_cutbacks=3)


def test_failed_run_keeps_the_steps_already_written(tmp_path):
    # neo-Hookean: no equilibrium at all above the maximum (Mooney-Rivlin would snap through
    # to its stiffening branch, which is a legitimate answer under pressure control)
    _, p_max = sphere_limit_point(NeoHookean(1e6), 0.05, 3e-4)
    sets = [f"max_pressure={1.5 * p_max}", "control=pressure", "steps=3", "n=4", "vtu=true",
            "material=neo_hookean", "c10=1e6"]
    with pytest.raises(ValueError, match="volume control"):
        execute(spherical_balloon, sets, tmp_path, progress=False)
    rows = list(csv.DictReader(open(tmp_path / "observables.csv")))
    assert len(rows) >= 2  # step 0 and the first pressure, below the maximum
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "volume control" in summary["error"]
    assert (tmp_path / "series.pvd").exists()


def test_values_are_checked_for_type_and_finiteness():
    from warpballoon.scene import Param, resolve

    params = [Param("h", 1e-3, "m", "thickness"), Param("cap", float("inf"), "N", "force cap"),
              Param("mus", (0.0,), "-", "friction; inf = no slip"), Param("n", 4, "-", "divisions"),
              Param("vtu", True, "-", "write VTU")]
    for bad, match in (("h=nan", "finite"), ("h=inf", "finite"), ("h=-inf", "finite"), ("mus=0,nan", "finite"),
                       ("n=2.5", "expected int"), ("vtu=2", "expected bool")):
        with pytest.raises(ValueError, match=match):
            resolve(params, [bad])
    p = resolve(params, ["cap=inf", "mus=0,inf"])
    assert p["cap"] == float("inf") and p["mus"] == (0.0, float("inf"))
    with pytest.raises(ValueError, match="finite"):
        resolve(params, ["cap=nan"])
    # values given as a dict (execute(..., {key: value})) are checked the same way
    assert resolve(params, {"n": 8, "h": 2, "mus": [0.1]}) == {"h": 2.0, "cap": float("inf"), "mus": (0.1,),
                                                                "n": 8, "vtu": True}
    for bad in ({"n": 2.5}, {"h": "thin"}, {"vtu": 1}, {"n": True}):
        with pytest.raises(ValueError, match="expected"):
            resolve(params, bad)


def test_material_constants_only_with_their_material(tmp_path):
    for sets, match in ((["material=mooney_rivlin", "mu=1e5,2e3"], "mu is a constant of ogden only"),
                        (["material=neo_hookean", "c01=5e4"], "c01 is a constant of mooney_rivlin only"),
                        (["material=ogden", "c10=1e6"], "c10 is a constant of neo_hookean and mooney_rivlin"),
                        (["material=steel"], "material must be one of")):
        with pytest.raises(ValueError, match=match):
            execute(spherical_balloon, sets, tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("bad, match", [("steps=0", "steps must be >= 1"), ("steps=-3", "steps must be >= 1"),
                                        ("max_stretch=nan", "finite"), ("solver=foo", "solver must be one of"),
                                        ("n=0", "n must be >= 1"), ("tol=-1e-8", r"tol must lie in \[0, ")])
def test_scene_values_fail_before_the_folder_exists(tmp_path, bad, match):
    with pytest.raises(ValueError, match=match):
        execute(spherical_balloon, [bad], tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()
