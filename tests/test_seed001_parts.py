"""The library parts the seed 001 scene is assembled from: the pre-stretch cache, the lumped
wall's modulus, the study module's place in the import graph, and the hooks the scene
declares from it."""

import ast
from pathlib import Path

import numpy as np
import pytest

import warpballoon.scenes.catheter_wrinkled_lumen as cwl
from warpballoon import protocol, vessel
from warpballoon.materials import URETHRA_AVERAGE, tissue_layers
from warpballoon.studies import seed001

# a coarse round sector: 8 elements around, 2 + 4 across
SECTOR = (1.111e-3, 0.0, 12, 0.25e-3, 4.352e-3, 8, 2, 4)


def test_prestretch_cache_solves_each_sector_once_and_forgets_the_least_recently_used(monkeypatch):
    solved = []
    real = vessel.prestretch

    def counting(tm, wall, *args, **kwargs):
        solved.append(wall.dense.c)
        return real(tm, wall, *args, **kwargs)

    monkeypatch.setattr(vessel, "prestretch", counting)
    cache = vessel.PrestretchCache(size=2)
    soft, stiff, other = (tissue_layers("average", c=c) for c in (3000.0, 5000.0, 4000.0))
    get = lambda layers: cache.get(*SECTOR, layers, 1.306, 50e6)  # noqa: E731
    first = get(soft)
    assert get(soft) is first and solved == [3000.0]
    get(stiff)
    get(soft)                          # soft is now the most recently used
    get(other)                         # evicts stiff
    assert len(cache) == 2 and solved == [3000.0, 5000.0, 4000.0]
    assert get(soft) is first
    get(stiff)
    assert solved == [3000.0, 5000.0, 4000.0, 5000.0]
    assert first.wall.axial_stretch == 1.306 and first.wall.inner_radius == SECTOR[0]
    assert first.lumen_radii.min() < SECTOR[0]      # the axial pre-stretch shrinks the free lumen
    with pytest.raises(ValueError):                 # shared by every run of the process
        first.x[0, 0] = 0.0


def test_wall_modulus_is_the_secant_of_the_wall_law():
    law = vessel.wall_law(URETHRA_AVERAGE, 1.111e-3)
    modulus = vessel.wall_modulus(law, 1.111e-3, 1.0e-3)
    assert modulus(1.0e-3) == np.inf and vessel.wall_modulus(None, 1.111e-3, 1.0e-3)(1.2e-3) == np.inf
    give = 0.05e-3
    assert modulus(1.0e-3 + give) == pytest.approx(float(law.pressure_at(give)) / (give / 1.111e-3))
    ring = vessel.wall_law(URETHRA_AVERAGE, 1.111e-3, "ring")
    assert ring.pressure_at(give) == pytest.approx(law.pressure_at(give), rel=0.08)


def test_the_studies_import_no_scene():
    """The scenes import the studies: a study that imported a scene would close a cycle."""
    studies = Path(seed001.__file__).parent
    for path in studies.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            level = getattr(node, "level", 0)
            for name in names:
                assert "scenes" not in name.split("."), f"{path.name} imports {'.' * level}{name}"


def test_the_scene_declares_every_hook_it_takes_from_the_study():
    assert protocol.hooks(cwl) == ["kernels", "size_estimate", "build", "sweep_report", "FIT_PARAMETERS",
                                   "parameter_value", "data_columns", "simulate_data", "check_identification",
                                   "data_parameters", "lumped_identification"]
    assert cwl.sweep_report is seed001.sweep_report and cwl.FIT_PARAMETERS is seed001.FIT_PARAMETERS
    assert cwl.simulate_data.func is seed001.simulate_data and cwl.simulate_data.args == (cwl.build,)


def test_an_impossible_wrinkle_depth_estimate_is_withheld_with_its_reason(tmp_path):
    """Eq. 49 treats the balloon as a thin plate: for a 0.5 µm membrane it gives a depth of
    hundreds of metres.  The run withholds it and says why instead of recording it."""
    from warpballoon.scene import execute
    from warpballoon.scenes import load_scene

    s = execute(load_scene("catheter_wrinkled_lumen"), ["vtu=false", "render_at=", "free_inflation=true"],
                tmp_path / "run", progress=False)
    assert s["wrinkle_depth_estimate_m"] is None and "deeper than the lumen" in s["wrinkle_depth_estimate_note"]
    assert any(line.startswith("wrinkle depth: eq. 49") for line in s["report"])
