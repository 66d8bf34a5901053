"""Reverse identification: path sensitivities against finite differences of whole
runs, a fit through the command line, and bad input refused before any run."""

import json

import numpy as np
import pytest

import warpballoon.scenes.catheter_wrinkled_lumen as sc
from warpballoon.cli import main
from warpballoon.measurement import Measurement, add_noise, read_data
from warpballoon.materials import URETHRA_WALLS
from warpballoon.scene import BadInput, resolve
from warpballoon.studies.seed001 import sector_elements, tissue_wall

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("identify")

# a coarse continuum case: 8 balloon elements on the half wrinkle, 2 + 6 tissue elements
COARSE = {"tissue": "continuum", "n_theta": "48", "tissue_dense_elements": "2", "tissue_loose_elements": "6",
          "max_pressure": "400", "fine_step": "100", "free_inflation": "false"}


SETS = [f"--set={k}={v}" for k, v in COARSE.items()]


def coarse(**extra):
    return resolve(sc.PARAMETERS, {**COARSE, **{k: str(v) for k, v in extra.items()}})


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A folder with the sensors.csv (and summary.json) of a coarse run: synthetic data."""
    folder = tmp_path_factory.mktemp("identify") / "data"
    assert main(["run", "catheter_wrinkled_lumen", "--out", str(folder), "--no-progress"] + SETS) == 0
    return folder


def test_tissue_constants_override_the_set_with_the_loose_ratio():
    base = tissue_wall(coarse())
    assert base == URETHRA_WALLS["average"]
    wall = tissue_wall(coarse(tissue_c=5000.0, tissue_k2=0.3))
    assert wall.dense.c == 5000.0 and wall.dense.k1 == base.dense.k1 and wall.dense.k2 == 0.3
    assert wall.loose.c == pytest.approx(5000.0 / 208.0) and wall.loose.k1 == pytest.approx(base.dense.k1 / 208.0)
    assert wall.loose.k2 == 0.3
    with pytest.raises(ValueError, match="tissue_c"):
        sc.check(coarse(tissue_c=-1.0))
    with pytest.raises(ValueError, match="tissue=compliant or tissue=continuum"):
        sc.check(resolve(sc.PARAMETERS, {"tissue_k1": "100"}))


def test_path_sensitivities_match_finite_differences_of_whole_runs():
    """dy/dθ of every sensor strain at every step, against central differences of whole runs
    (relative step 1e-4), to 1e-4 of the derivative's norm, for c (k1 enters the energy
    linearly alike) and the wrinkle amplitude (which moves the tissue mesh, its pre-stretch
    and the balloon's radius)."""
    p = coarse()
    pressures = np.concatenate([[0.0], sc.schedule(p)])
    fit = ("tissue_c", "aspect")
    base = sc.simulate_sensors(p, pressures, fit)
    assert np.all(base["strains"][0] == 0.0) and np.all(base["jacobian"][0] == 0.0)
    for k, name in enumerate(fit):
        v = sc.parameter_value(p, name)
        d = 1e-4 * v
        plus, minus = (sc.simulate_sensors({**p, name: v + s * d}, pressures)["strains"] for s in (1.0, -1.0))
        fd = (plus - minus) / (2.0 * d)
        jac = base["jacobian"][:, :, k]
        assert np.linalg.norm(jac) * v > 1e-3  # the readings do depend on it
        assert np.linalg.norm(fd - jac) <= 1e-4 * np.linalg.norm(jac), name


def _write_sensors(path, p, pressures, strains=None, drop=None, extra=None):
    cols, contacts = sc.sensor_columns(p)
    header = ["step", "pressure_Pa"] + cols + contacts
    if drop:
        header.remove(drop)
    if extra:
        header.append(extra)
    rng = np.random.default_rng(0)
    lines = [",".join(header)]
    for i, pr in enumerate(pressures):
        row = {"step": i, "pressure_Pa": pr, **{c: 0.01 * i for c in cols}, **{c: 0 for c in contacts}}
        row.update((strains or {}).get(i, {}))
        lines.append(",".join(str(row.get(h, rng.random())) for h in header))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("case, message", [
    ("missing", "missing perimeter_strain"),
    ("extra", "unexpected bogus"),
    ("decreasing", "strictly increasing"),
    ("nan", "NaN"),
    ("text", "is not a number"),
    ("fit_unknown", "not a continuous parameter"),
    ("fit_discrete", "not a continuous parameter"),
    ("bounds_exclude", "outside its bounds"),
    ("bounds_bad", "LOW:HIGH"),
    ("enumerate_float", "integer parameter"),
    ("noise", "--noise"),
    ("scan_one", "--scan"),
    ("rigid", "tissue=continuum"),
    ("max_pressure", "last pressure"),
    ("workers", "--workers must be >= 1"),
    ("scheduler", "no Dask scheduler answered at tcp://127.0.0.1:1 within 1 s"),
    ("scheduler_file", "--scheduler-file"),
])
def test_bad_input_is_refused_before_any_run(tmp_path, capsys, monkeypatch, case, message):
    monkeypatch.setattr("warpballoon.sweep.CONNECT_TIMEOUT_S", 1.0)
    p = coarse()
    pressures = [0.0, 100.0, 200.0]
    sensors = tmp_path / "sensors.csv"
    _write_sensors(sensors, p, [0.0, 200.0, 100.0] if case == "decreasing" else pressures,
                   strains={1: {"perimeter_strain": "nan" if case == "nan" else "abc" if case == "text" else 0.01}},
                   drop="perimeter_strain" if case == "missing" else None, extra="bogus" if case == "extra" else None)
    fit = {"fit_unknown": "tissue_c,stiffness", "fit_discrete": "wrinkles"}.get(case, "tissue_c")
    args = ["identify", "catheter_wrinkled_lumen", "--sensors", str(sensors), "--fit", fit,
            "--out", str(tmp_path / "out")] + [f"--set={k}={v}" for k, v in COARSE.items() if k != "max_pressure"]
    args += {"bounds_exclude": ["--bounds", "tissue_c=5000:9000"], "bounds_bad": ["--bounds", "tissue_c=5000"],
             "enumerate_float": ["--enumerate", "aspect=1,2"], "noise": ["--noise", "-0.01"],
             "max_pressure": ["--set", "max_pressure=15000"], "rigid": ["--set", "tissue=rigid"],
             "scan_one": ["--scan", "tissue_c=1000:5000:3"],
             "workers": ["--enumerate", "wrinkles=10,12", "--workers", "0"],
             "scheduler": ["--enumerate", "wrinkles=10,12", "--scheduler", "tcp://127.0.0.1:1"],
             "scheduler_file": ["--enumerate", "wrinkles=10,12", "--scheduler-file", str(tmp_path / "none.json")]
             }.get(case, [])
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_noise_is_seeded_and_leaves_the_reference_row():
    meas = Measurement("pressure_Pa", np.array([0.0, 100.0, 200.0]), np.zeros((3, 2)), ("a", "b"), np.zeros((3, 1)),
                       ("c",))
    one, two = add_noise(meas, 0.01, 3), add_noise(meas, 0.01, 3)
    assert np.array_equal(one.values, two.values) and np.all(one.values[0] == 0.0)
    assert 0.001 < np.std(one.values[1:]) < 0.05
    ones = Measurement("pole_height_m", np.array([0.0, 0.01, 0.02]), np.array([[0.0], [100.0], [200.0]]),
                       ("pressure_Pa",), np.zeros((3, 0)), ())
    rel = add_noise(ones, 0.01, 3, "relative")
    assert rel.values[0, 0] == 0.0 and np.all(np.abs(rel.values[1:, 0] / ones.values[1:, 0] - 1.0) < 0.05)


def test_identify_recovers_the_dense_layer_stiffness_from_a_scene_run(tmp_path, data, capsys):
    """Synthetic sensors from the scene itself; tissue_c from half its value through the
    command line, with its files and a standard error that covers the truth."""
    meas = read_data(data / "sensors.csv", sc.data_columns(coarse()))
    assert meas.loaded.sum() == 4
    out = tmp_path / "fit"
    true_c = URETHRA_WALLS["average"].dense.c
    assert main(["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--fit", "tissue_c",
                 "--set", f"tissue_c={0.5 * true_c}", "--out", str(out), "--no-progress"] + SETS) == 0
    assert "identified: tissue_c " in capsys.readouterr().out  # --no-progress keeps the result line
    rec = json.loads((out / "identified.json").read_text())
    assert rec["converged"] is True
    c = rec["parameters"]["tissue_c"]
    assert abs(c["value"] / true_c - 1.0) < 1e-4
    assert rec["reference_parameters"]["tissue_c"] == true_c
    assert rec["forward_runs"] >= 2 and rec["rms_misfit"] < 1e-6
    for f in ("fit.png", "fitted_data.csv", "progress.log", "lumped_estimates.csv", "summary.json"):
        assert (out / f).exists(), f
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"
    # rerun into the same folder is refused (exit 2) unless --overwrite
    again = ["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--fit", "tissue_c",
             "--out", str(out), "--no-progress"] + SETS
    assert main(again) == 2


def test_read_sensors_rejects_a_file_without_loaded_rows(tmp_path):
    p = coarse()
    with pytest.raises(BadInput, match="at least 2"):
        read_data(_write_sensors(tmp_path / "s.csv", p, [0.0]), sc.data_columns(p))


def test_a_fit_cut_off_by_max_runs_says_not_converged_and_keeps_its_best_point(tmp_path, data, capsys):
    true_c = URETHRA_WALLS["average"].dense.c
    out = tmp_path / "fit"
    assert main(["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--fit", "tissue_c",
                 "--set", f"tissue_c={0.5 * true_c}", "--out", str(out), "--no-progress", "--max-runs", "2"]
                + SETS) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("not converged: the fit stopped at --max-runs 2 (2 forward runs); the best point "
                               "found: tissue_c ")
    assert not any(line.startswith("identified:") for line in lines)
    rec = json.loads((out / "identified.json").read_text())
    assert rec["converged"] is False and rec["forward_runs"] == 2 and rec["optimizer_status"] == 0
    assert 0.5 * true_c < rec["parameters"]["tissue_c"]["value"]  # a step was taken towards the truth
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "not_converged"
    assert {"identified.json", "fit.png", "fitted_data.csv", "progress.log"} <= set(summary["run"]["files"])


def test_a_plain_fit_takes_any_workers_and_allow_large(tmp_path, data, capsys, monkeypatch):
    """A plain fit runs in this process: ``--workers 0`` was refused all the same.  And the
    size check's refusal says "pass --allow-large", which identify did not take."""
    monkeypatch.setattr("warpballoon.scene.MAX_ESTIMATED_SECONDS", 0.0)
    out = tmp_path / "fit"
    args = ["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--fit", "tissue_c",
            "--set", "tissue_c=1000", "--out", str(out), "--no-progress", "--max-runs", "2", "--workers", "0"] + SETS
    capsys.readouterr()
    assert main(args) == 2
    (line,) = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert line.startswith("error: this run") and "pass --allow-large" in line and not out.exists()
    assert main(args + ["--allow-large"]) == 1  # not converged in 2 runs: the fit ran
    assert json.loads((out / "identified.json").read_text())["forward_runs"] == 2


@pytest.mark.slow
def test_enumeration_picks_the_wrinkle_count_and_the_scan_profiles_the_amplitude(tmp_path, data):
    """Synthetic sensors of 12 wrinkles: of 10 and 12 (each with tissue_c fitted) the fit
    keeps 12.  A scan of aspect (tissue_c fitted at each value) starts the full fit from its
    best value, the grid value nearest the truth; the full fit is cut off after 3 runs (its
    recovery from a near start is the plain fit's, tested above), having moved on towards
    the truth."""
    base = ["identify", "catheter_wrinkled_lumen", "--sensors", str(data / "sensors.csv"), "--no-progress"]
    true_c = URETHRA_WALLS["average"].dense.c
    sets_no_wrinkles = [s for s in SETS if "wrinkles" not in s]
    assert main(base + ["--fit", "tissue_c", "--enumerate", "wrinkles=10,12", "--set", f"tissue_c={0.7 * true_c}",
                        "--out", str(tmp_path / "enum"), "--max-runs", "8"] + sets_no_wrinkles) == 0
    rec = json.loads((tmp_path / "enum" / "identified.json").read_text())
    assert rec["enumerated"]["chosen"] == 12
    misfits = {row["wrinkles"]: row["rms_misfit"] for row in rec["enumerated"]["candidates"]}
    assert misfits[12] < 0.1 * misfits[10]
    grid = np.geomspace(0.06e-3, 0.15e-3, 3)
    assert main(base + ["--fit", "tissue_c,aspect", "--scan", "aspect=0.06e-3:0.15e-3:3", "--set",
                        f"tissue_c={0.7 * true_c}", "--set", "aspect=0.18e-3", "--out", str(tmp_path / "scan"),
                        "--max-runs", "3"] + SETS) == 1  # not converged in 3 runs
    rec = json.loads((tmp_path / "scan" / "identified.json").read_text())
    assert [row["aspect"] for row in rec["scan"]["profile"]] == pytest.approx(list(grid))
    best = min(rec["scan"]["profile"], key=lambda row: row["rms_misfit"])
    assert best["aspect"] == pytest.approx(grid[1])
    fitted = rec["parameters"]
    assert fitted["aspect"]["start"] == pytest.approx(best["aspect"]) and \
        fitted["tissue_c"]["start"] == pytest.approx(best["tissue_c"])
    assert abs(fitted["aspect"]["value"] / 1e-4 - 1.0) < abs(best["aspect"] / 1e-4 - 1.0)


def test_prestretch_of_a_soft_matrix_with_stiff_fibres_converges(monkeypatch):
    """Trial points of an identification wander to a soft matrix with stiff fibres (c 400 Pa,
    k1 3969 Pa, k2 0.25).  Four equal λz increments failed there with Newton at full κ (an
    identification lost a forward run to it) and needed halving; through the continuation
    in the bulk penalty they converge without a cutback, to the same state."""
    import dataclasses

    from warpballoon import solid, vessel
    from warpballoon.solvers import newton

    p = resolve(sc.PARAMETERS, {"tissue": "continuum", "tissue_c": "400", "tissue_k1": "3969.31",
                                "tissue_k2": "0.25", "aspect": "5e-5"})
    wall = dataclasses.replace(tissue_wall(p), inner_radius=p["mean_radius"])
    tm = solid.tissue_sector(p["mean_radius"], p["aspect"], 12, p["dense_thickness"], p["outer_radius"],
                             sector_elements(p), 4, 12)
    st = vessel.prestretch(tm, wall, max_cutbacks=0)
    assert st.residual < vessel.TISSUE_TOL
    assert 0.5 * p["mean_radius"] < vessel.lumen_radii(tm, st.x).min() < p["mean_radius"]
    monkeypatch.setattr(newton, "BULK_CONTINUATION", ())       # Newton at full κ alone
    with pytest.raises(RuntimeError, match="did not converge"):
        vessel.prestretch(tm, wall, max_cutbacks=0)
    halved = vessel.prestretch(tm, wall)
    assert np.abs(halved.x - st.x).max() < 1e-6 * p["mean_radius"]


def test_a_scene_without_the_optional_check_identification_hook_is_identified(tmp_path):
    """``check_identification`` is optional in the protocol: a registered scene without it
    must be fitted, not fail with an AttributeError.  Its strains are x · p / 1e4."""
    import types

    from warpballoon.identify import identify
    from warpballoon.protocol import check_scene
    from warpballoon.scene import Param

    from warpballoon.protocol import DataColumns

    def simulate_data(p, meas, fit=()):
        pr = meas.abscissa
        return {"values": (p["x"] * pr / 1e4)[:, None], "jacobian": (pr / 1e4)[:, None, None]}

    scene = types.SimpleNamespace(
        NAME="linear", DESCRIPTION="strain proportional to pressure",
        PARAMETERS=[Param("x", 1.0, "-", "the factor"), Param("max_pressure", 1e3, "Pa", "last pressure")],
        check=lambda p: None, run=lambda p, out, progress=True: {}, FIT_PARAMETERS={"x": lambda p: (0.0, np.inf)},
        parameter_value=lambda p, name: p[name], data_columns=lambda p: DataColumns("pressure_Pa", ("s_strain",)),
        simulate_data=simulate_data)
    check_scene(scene)
    sensors = tmp_path / "sensors.csv"
    sensors.write_text("pressure_Pa,s_strain\n0,0\n500,0.125\n1000,0.25\n")
    record = identify(scene, str(sensors), "x", [], tmp_path / "fit", progress=False)
    assert record["converged"] and record["parameters"]["x"]["value"] == pytest.approx(2.5, rel=1e-6)
