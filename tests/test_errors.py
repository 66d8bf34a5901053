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
