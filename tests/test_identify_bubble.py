"""Identification of the bubble-inflation test (seed 002): material constants from pressure
against pole height.  The path derivatives against finite differences of whole runs, the
spline read-out at the data's own pole heights, fits through the command line (one start,
several starts, a profile) and bad input refused before any run."""

import json

import numpy as np
import pytest

import warpballoon.scenes.bubble_inflation as bubble
from warpballoon.cli import main
from warpballoon.measurement import Measurement, curve_at
from warpballoon.scene import resolve

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("identify_bubble")

MR = {"material": "mooney_rivlin", "c10": "2.2e5", "c01": "1.5e4", "n_rings": "6"}
SETS = ["--set", "material=mooney_rivlin", "--set", "n_rings=6"]


def _meas(heights, columns=("pressure_Pa", "volume_m3")):
    h = np.asarray(heights, float)
    return Measurement("pole_height_m", h, np.zeros((len(h), len(columns))), tuple(columns), np.zeros((len(h), 0)), ())


@pytest.mark.parametrize("sets, fit", [(MR, ("c10", "c01")),
                                       ({"material": "ogden", "mu": "3e5,-2e3", "alpha": "1.8,-2.5", "n_rings": "6"},
                                        ("mu_1", "alpha_1", "mu_2"))])
def test_path_derivatives_match_finite_differences_of_whole_runs(sets, fit):
    """dp/dh and dV/dh read at fixed pole heights, against central differences of whole
    runs (relative step 1e-4), to 1e-6 of the derivative's norm."""
    p = resolve(bubble.PARAMETERS, sets)
    meas = _meas(np.linspace(0.0, 0.08, 9))
    base = bubble.simulate_data(p, meas, fit)
    assert np.all(base["values"][0] == 0.0) and base["values"][-1, 0] > 1e3
    for k, name in enumerate(fit):
        v = bubble.parameter_value(p, name)
        d = 1e-4 * abs(v)
        plus, minus = (bubble.simulate_data(bubble.with_parameters(p, {name: v + s * d}), meas)["values"]
                       for s in (1.0, -1.0))
        fd = (plus - minus) / (2.0 * d)
        jac = base["jacobian"][:, :, k]
        assert np.linalg.norm(jac) * abs(v) > 1.0, name  # the pressure does depend on it
        assert np.linalg.norm(fd - jac) <= 1e-6 * np.linalg.norm(jac), name


def test_the_spline_reads_a_curve_and_its_derivatives_between_the_knots():
    """y = θ₀ x³ + θ₁ x on knots that move with θ: x_k(θ) = s_k (1 + θ₁ / 10).  The readings
    at fixed abscissae and their derivatives, against the exact ones (to the spline's
    fourth order in the 1/16 spacing)."""
    s = np.linspace(0.0, 1.0, 17)
    t0, t1 = 2.0, 0.5
    x = s * (1 + t1 / 10)
    y = (t0 * x ** 3 + t1 * x)[:, None]
    dx = np.column_stack([np.zeros_like(s), s / 10])
    dy = np.stack([x ** 3, x + (3 * t0 * x ** 2 + t1) * s / 10], axis=1)[:, None, :]
    at = np.array([0.13, 0.5, 0.77, 1.0])
    values, jac = curve_at(x, y, dx, dy, at)
    assert np.allclose(values[:, 0], t0 * at ** 3 + t1 * at, rtol=0, atol=1e-12)
    # at a fixed abscissa y depends on θ only explicitly: ∂y/∂θ₀ = x³, ∂y/∂θ₁ = x
    assert np.allclose(jac[:, 0, 0], at ** 3, atol=1e-7) and np.allclose(jac[:, 0, 1], at, atol=1e-7)
    with pytest.raises(ValueError, match="covers"):
        curve_at(x, y, dx, dy, np.array([1.2]))
    with pytest.raises(ValueError, match="does not increase"):
        curve_at(x[::-1], y, dx, dy, at)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The observables.csv of a Mooney–Rivlin bubble run on a coarse mesh (synthetic data)."""
    folder = tmp_path_factory.mktemp("bubble") / "data"
    assert main(["run", "bubble_inflation", "--out", str(folder), "--no-progress", "--set", "vtu=false",
                 *[f"--set={k}={v}" for k, v in MR.items()]]) == 0
    return folder / "observables.csv"


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_identify_recovers_c10_and_c01_from_half_and_twice_the_truth(tmp_path, data, factor):
    out = tmp_path / "fit"
    assert main(["identify", "bubble_inflation", "--data", str(data), "--fit", "c10,c01", "--out", str(out),
                 "--no-progress", "--set", f"c10={2.2e5 * factor}", "--set", f"c01={1.5e4 * factor}", *SETS]) == 0
    rec = json.loads((out / "identified.json").read_text())
    assert rec["converged"] and rec["abscissa"] == "pole_height_m"
    assert rec["fitted_columns"] == ["pressure_Pa", "volume_m3"]
    assert rec["reference_parameters"] == {"c10": 2.2e5, "c01": 1.5e4}
    for name, truth in (("c10", 2.2e5), ("c01", 1.5e4)):
        assert abs(rec["parameters"][name]["value"] / truth - 1.0) < 1e-3, name
    assert rec["condition_number_JtJ"] > 1.0 and len(rec["correlation"]) == 2
    for f in ("fit.png", "fitted_data.csv", "progress.log", "summary.json"):
        assert (out / f).exists(), f


def test_noisy_pressures_give_standard_errors_that_cover_the_truth(tmp_path, data):
    """0.5 % noise on each reading: the fit lands within three standard errors (and 2 %)."""
    out = tmp_path / "fit"
    assert main(["identify", "bubble_inflation", "--data", str(data), "--fit", "c10,c01", "--out", str(out),
                 "--no-progress", "--noise", "0.005", "--seed", "4", *SETS,
                 "--set", "c10=1.5e5", "--set", "c01=3e4"]) == 0
    rec = json.loads((out / "identified.json").read_text())
    for name, truth in (("c10", 2.2e5), ("c01", 1.5e4)):
        fitted = rec["parameters"][name]
        assert 0.0 < fitted["standard_error"] < 0.2 * truth
        assert abs(fitted["value"] - truth) < 3.0 * fitted["standard_error"], name
        assert abs(fitted["value"] / truth - 1.0) < 0.02, name
    assert 0.001 < rec["noise_level"] < 0.02  # the scaled residuals: about the 0.5 % put in


@pytest.mark.slow
def test_starts_report_the_minima_and_a_profile_is_drawn(tmp_path, data):
    """Three Latin-hypercube starts of C10 (C01 held at the truth) all reach the truth: one
    minimum, three starts; the profile (9 runs, nothing left to refit) has its bottom there."""
    out = tmp_path / "fit"
    assert main(["identify", "bubble_inflation", "--data", str(data), "--fit", "c10", "--out", str(out),
                 "--no-progress", "--starts", "3", "--profile", "c10", "--bounds", "c10=5e4:1e6",
                 "--set", "c10=2e5", "--set", "c01=1.5e4", *SETS]) == 0
    rec = json.loads((out / "identified.json").read_text())
    starts = rec["starts"]
    assert starts["count"] == 3 and len(starts["runs"]) == 3 and starts["failed"] == 0
    assert len(starts["minima"]) == 1 and starts["minima"][0]["starts"] == 3
    assert abs(starts["minima"][0]["c10"] / 2.2e5 - 1.0) < 1e-3
    assert abs(rec["parameters"]["c10"]["value"] / 2.2e5 - 1.0) < 1e-3
    drawn = sorted(r["start_c10"] for r in starts["runs"])
    assert 5e4 < drawn[0] < 2e5 < drawn[-1] < 1e6 and len(set(drawn)) == 3  # spread over the bounds
    profile = rec["profiles"]["c10"]
    misfits = [row["rms_misfit"] for row in profile]
    assert len(profile) == 9 and None not in misfits
    assert min(misfits) == misfits[4] and misfits[0] > 10 * misfits[4] < misfits[-1]  # the fit at the bottom
    assert (out / "profile_c10.png").exists()


@pytest.mark.parametrize("case, message", [
    ("no_pressure", "missing pressure_Pa"),
    ("typo", "unexpected volume_m^3"),
    ("decreasing", "strictly increasing"),
    ("nan", "NaN"),
    ("two_cases", "a second case"),
    ("c01_neo", "not a constant of material=neo_hookean"),
    ("starts_zero", "--starts must be >= 1"),
    ("bounds_exclude", "outside its bounds"),
    ("pressure_control", "volume control"),
    ("two_curves", "one c10"),
    ("profile_unfitted", "--profile c01"),
    ("sigma_bad", "--sigma"),
    ("few", "a fit needs more readings than parameters"),
])
def test_bad_input_is_refused_before_any_run(tmp_path, capsys, case, message):
    rows = [("case", "step", "pressure_Pa", "volume_m3", "pole_height_m"),
            ("a", 0, 0, 0, 0), ("a", 1, 500, 1e-4, 0.01), ("a", 2, 2000, 4e-4, 0.03)]
    if case == "no_pressure":
        rows = [r[:2] + r[3:] for r in rows]
    if case == "typo":
        rows[0] = rows[0][:3] + ("volume_m^3",) + rows[0][4:]
    if case == "decreasing":
        rows[3] = rows[3][:4] + (0.005,)
    if case == "nan":
        rows[2] = rows[2][:2] + ("nan",) + rows[2][3:]
    if case == "two_cases":
        rows[3] = ("b",) + rows[3][1:]
    if case == "few":  # one loaded row, pressure only: 1 reading for 2 parameters
        rows = [tuple(v for k, v in enumerate(r) if k != 3) for r in rows[:3]]
    data = tmp_path / "data.csv"
    data.write_text("\n".join(",".join(map(str, r)) for r in rows) + "\n")
    material = "neo_hookean" if case == "c01_neo" else "mooney_rivlin"
    args = ["identify", "bubble_inflation", "--data", str(data), "--fit", "c10,c01" if case != "profile_unfitted"
            else "c10", "--out", str(tmp_path / "out"), "--set", f"material={material}",
            "--set", "c10=2e5,1e5" if case == "two_curves" else "c10=2e5"]
    args += [] if case == "c01_neo" else ["--set", "c01=1e4"]
    args += {"starts_zero": ["--starts", "0"], "bounds_exclude": ["--bounds", "c10=3e5:4e5"],
             "pressure_control": ["--set", "control=pressure"], "profile_unfitted": ["--profile", "c01"],
             "sigma_bad": ["--sigma", "pressure_Pa=-1"]}.get(case, [])
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_data_file_is_read_as_a_spreadsheet_writes_it(tmp_path):
    """A byte-order mark, blank lines (the line numbers of errors are the file's), spaces
    around cells, and text or empty cells in the columns the fit does not read."""
    from warpballoon.measurement import read_data
    from warpballoon.scene import BadInput

    spec = bubble.data_columns(resolve(bubble.PARAMETERS, {}))
    path = tmp_path / "d.csv"
    path.write_text("\ufeffcase,pole_height_m,pressure_Pa,iterations\n\nA, 0 ,0,\n\nA,0.01, 500 ,x\nA,0.02,900,3\n",
                    encoding="utf-8")
    meas = read_data(path, spec)
    assert meas.columns == ("pressure_Pa",) and list(meas.abscissa) == [0.0, 0.01, 0.02]
    assert list(meas.values[:, 0]) == [0.0, 500.0, 900.0]
    path.write_text("pole_height_m,pressure_Pa\n0,0\n\n0.01,oops\n")
    with pytest.raises(BadInput, match="line 4, column pressure_Pa: 'oops' is not a number"):
        read_data(path, spec)
    path.write_text("pole_height_m,pressure_Pa,\n0,0,\n0.01,5,\n")
    with pytest.raises(BadInput, match=r"unexpected \(an empty name\)"):
        read_data(path, spec)
    path.write_text("pole_height_m,pressure_Pa\n-0.01,0\n0.01,5\n")
    with pytest.raises(BadInput, match="must be >= 0; line 2 reads -0.01"):
        read_data(path, spec)
