"""Identification of the pressed balloon (seed 000): material constants (and the stretch)
from plate force, pressure and equator radius against plate travel.  The path
derivatives — through the pre-inflated pressure that charges the gas, the first-touch
plate and the calibrated penalty — against finite differences of whole runs, a fit through
the command line, and bad input refused before any run."""

import json

import numpy as np
import pytest

import warpballoon.scenes.balloon_between_plates as plates
from warpballoon.cli import main
from warpballoon.measurement import Measurement
from warpballoon.scene import resolve

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("identify_plates")

SMALL = {"n": "12", "max_displacement": "0.03", "steps": "6", "reference": "false", "vtu": "false"}
COLUMNS = ("plate_force_N", "pressure_Pa", "equator_radius_m")


def test_path_derivatives_match_finite_differences_of_whole_runs():
    p = resolve(plates.PARAMETERS, SMALL)
    travel = np.array([0.0, 0.005, 0.01, 0.02, 0.03])
    meas = Measurement("plate_displacement_m", travel, np.zeros((5, 3)), COLUMNS, np.zeros((5, 0)), ())
    fit = ("c10", "c01", "stretch")
    base = plates.simulate_data(p, meas, fit)
    assert base["values"][1:, 0].min() > 1.0 and np.all(np.diff(base["values"][:, 0]) > 0)  # the force grows
    for k, name in enumerate(fit):
        v = plates.parameter_value(p, name)
        d = 1e-6 * v
        plus, minus = (plates.simulate_data({**p, name: v + s * d}, meas)["values"] for s in (1.0, -1.0))
        fd = (plus - minus)[1:] / (2.0 * d)
        jac = base["jacobian"][1:, :, k]
        for c, column in enumerate(COLUMNS):
            assert np.linalg.norm(jac[:, c]) > 0, (name, column)
            assert np.linalg.norm(fd[:, c] - jac[:, c]) <= 1e-5 * np.linalg.norm(jac[:, c]), (name, column)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The observables.csv of a frictionless neo-Hookean squeeze on a coarse mesh."""
    folder = tmp_path_factory.mktemp("plates") / "data"
    assert main(["run", "balloon_between_plates", "--out", str(folder), "--no-progress", "--set", "material=neo_hookean",
                 "--set", "c01=0", *[f"--set={k}={v}" for k, v in SMALL.items()]]) == 0
    return folder / "observables.csv"


def test_the_scenes_own_observables_are_a_data_file(data):
    """Its empty cells (the force balance before contact) and reference columns are not read."""
    from warpballoon.measurement import read_data

    meas = read_data(data, plates.data_columns(resolve(plates.PARAMETERS, SMALL)))
    assert meas.columns == COLUMNS and meas.abscissa[0] == 0.0 and meas.values[-1, 0] > 10.0


def test_identify_recovers_c10_from_force_and_pressure(tmp_path, data):
    """Only the force and pressure columns are kept (any subset may be fitted); C10 from
    twice its value."""
    rows = [line.split(",") for line in data.read_text().splitlines()]
    keep = [rows[0].index(c) for c in ("plate_displacement_m", "plate_force_N", "pressure_Pa")]
    subset = tmp_path / "force_pressure.csv"
    subset.write_text("\n".join(",".join(r[k] for k in keep) for r in rows) + "\n")
    out = tmp_path / "fit"
    assert main(["identify", "balloon_between_plates", "--data", str(subset), "--fit", "c10", "--out", str(out),
                 "--no-progress", "--set", "material=neo_hookean", "--set", "c01=0", "--set", "c10=1.8e6",
                 *[f"--set={k}={v}" for k, v in SMALL.items()]]) == 0
    rec = json.loads((out / "identified.json").read_text())
    assert rec["converged"] and rec["fitted_columns"] == ["plate_force_N", "pressure_Pa"]
    assert abs(rec["parameters"]["c10"]["value"] / 0.9e6 - 1.0) < 1e-4


@pytest.mark.parametrize("case, message", [
    ("friction", "friction=0"),
    ("no_column", "no column to fit"),
    ("c01_neo", "mooney_rivlin only"),
    ("constant_gas", "sealed gas"),
    ("augmented", "contact=penalty"),
])
def test_bad_input_is_refused_before_any_run(tmp_path, capsys, case, message):
    data = tmp_path / "data.csv"
    header = "plate_displacement_m,volume_m3" if case == "no_column" else "plate_displacement_m,plate_force_N"
    data.write_text(f"{header}\n0,0\n0.01,20\n0.02,50\n")
    args = ["identify", "balloon_between_plates", "--data", str(data), "--fit", "c10,c01" if case == "c01_neo"
            else "c10", "--out", str(tmp_path / "out")] + [f"--set={k}={v}" for k, v in SMALL.items()]
    args += {"friction": ["--set", "friction=0.3"], "c01_neo": ["--set", "material=neo_hookean", "--set", "c01=0"],
             "constant_gas": ["--set", "gas=constant", "--set", "max_displacement=0.005"],
             "augmented": ["--set", "contact=augmented"]}.get(case, [])
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
