"""Runs that used to finish silently with a wrong answer, or fail late, on values a user
will try: each is now refused before anything is written (exit 2, one line) or finishes
with a recorded warning."""

import json

import numpy as np
import pytest

from warpballoon.cli import main
from warpballoon.materials import Ogden
from warpballoon.reference import sphere_limit_point
from warpballoon.scene import BadInput, check_parameters, execute
from warpballoon.scenes import balloon_between_plates as plates
from warpballoon.scenes import bubble_inflation, catheter_free_inflation, catheter_wrinkled_lumen, spherical_balloon
from warpballoon.setups import sphere_model
from warpballoon.solvers.loadstep import SnapThrough, continuation

TRELOAR = ["material=ogden", "mu=630000,1200,-10000", "alpha=1.3,5.0,-2.0"]  # p(λ) maxima at 3296 and 1413 Pa


def test_a_jump_whose_rewalk_fails_is_still_a_snap_through():
    """Treloar's rubber under pressure control leaps from λ 1.27 to 11.5 between 3200 and
    3400 Pa.  The re-walk's sub-step past the maximum does not converge, which was read
    as "cannot tell": the run reported no jump at all."""
    mat = Ogden((630000.0, 1200.0, -10000.0), (1.3, 5.0, -2.0))
    model = sphere_model(0.05, 3e-4, mat, 6)
    record = {}
    with pytest.warns(SnapThrough, match="no equilibrium near the branch"):
        states = continuation(model, model.initial_state(), "pressure", [1600.0, 3200.0, 3400.0], record=record)
    (jump,) = record["snap_through"]
    assert jump["resolved"] is False
    assert 3200.0 <= jump["before"]["pressure_Pa"] < jump["pressure_Pa"] <= 3400.0
    assert jump["after"]["volume_m3"] > 100 * jump["before"]["volume_m3"]
    assert [bool(s.extra.get("snap_through")) for s in states] == [False, False, True]


def test_pressure_schedule_past_the_limit_point_is_recorded_and_warned(tmp_path, capsys):
    summary = execute(spherical_balloon, TRELOAR + ["control=pressure", "max_pressure=4000", "n=6", "steps=10",
                                                    "vtu=false"], tmp_path / "run", progress=False)
    assert summary["status"] == "ok"
    assert len(summary["snap_through"]) == 1 and summary["snap_through"][0]["pressure_Pa"] > 3200.0
    limit = sphere_limit_point(spherical_balloon.material(summary["parameters"]), 0.05, 3e-4)
    assert any(f"pressure maximum {limit[1]:.6g} Pa" in w for w in summary["warnings"])
    err = capsys.readouterr().err
    assert err.count("warning: ") == len(summary["warnings"]) == 2
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert on_disk["warnings"] == summary["warnings"]


def test_schedule_below_the_maximum_and_fine_mesh_warn_nothing(tmp_path):
    summary = execute(spherical_balloon, ["n=6", "steps=4", "vtu=false"], tmp_path / "run", progress=False)
    assert summary["warnings"] == [] and summary["snap_through"] == []


def test_a_mesh_too_coarse_is_warned_with_its_measured_error(tmp_path):
    summary = execute(spherical_balloon, ["n=1", "steps=4", "vtu=false"], tmp_path / "run", progress=False)
    (line,) = summary["warnings"]
    error = summary["max_pressure_error"]
    assert error > 0.5 and f"{100 * error:.3g} %" in line and "too coarse" in line


@pytest.mark.parametrize("scene, sets, match", [
    (spherical_balloon, ["radius=1e300"], r"radius = 1e\+300 m lies outside"),
    (spherical_balloon, ["thickness=0.2", "radius=0.1"], "must be far below the radius"),
    (spherical_balloon, ["c01=-1e5"], "c01 must be >= 0"),
    (spherical_balloon, ["steps=1000000"], "would take up to .*--allow-large"),
    (spherical_balloon, ["tol=1e6"], r"tol must lie in \[0, 0.001\]"),
    (spherical_balloon, ["tol=-1"], r"tol must lie in \[0, 0.001\]"),
    (spherical_balloon, ["max_pressure=5000"], "max_pressure is used only with control=pressure"),
    (spherical_balloon, ["control=pressure", "max_stretch=2"], "max_stretch is used only with control=volume"),
    (plates, ["radius=1e-12"], "radius = 1e-12 m lies outside"),
    (catheter_free_inflation, ["thicknesses=2e-3"], "must be far below the radius"),
    (catheter_wrinkled_lumen, ["bulk_modulus=1e7"], "bulk_modulus is used only with tissue=continuum"),
    (catheter_wrinkled_lumen, ["wall_law=ring"], "wall_law is used only with tissue=compliant"),
    (catheter_wrinkled_lumen, ["tissue=compliant", "penetration=0.1"], "penetration is used only with tissue=rigid"),
    (catheter_wrinkled_lumen, ["render_at=20000"], r"render_at \[20000.0\] Pa lies beyond max_pressure"),
    (catheter_wrinkled_lumen, ["fine_step=1e-9"], "makes 2e\\+12 steps"),
    (catheter_wrinkled_lumen, ["tissue_set=sample1"], "tissue_set is used only with tissue=compliant"),
    (bubble_inflation, ["radius=1e300"], r"radius = 1e\+300 m lies outside"),
    (bubble_inflation, ["thickness=1e-12"], "thickness = 1e-12 m lies outside"),
    (spherical_balloon, ["max_stretch=1e308"], r"max_stretch must lie in \(1, 20\]"),
    (spherical_balloon, ["c10=-5e4"], "c10 must be positive for mooney_rivlin"),
    (plates, ["n=8", "max_displacement=0.2"], "must stay below the inflated radius"),
    (plates, ["plate_start_gap=10"], "the plate never reaches the balloon"),
])
def test_values_that_used_to_fail_late_are_refused_first(tmp_path, scene, sets, match):
    out = tmp_path / "run"
    with pytest.raises(BadInput, match=match):
        execute(scene, sets, out, progress=False)
    assert not out.exists()


def test_refusals_exit_2_with_one_line(tmp_path, capsys):
    assert main(["run", "spherical_balloon", "--set", "tol=1e6", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: tol must lie")
    assert not (tmp_path / "r").exists()


def test_allow_large_lets_a_long_run_pass_the_checks():
    params, est = check_parameters(spherical_balloon, ["steps=1000000"], allow_large=True)
    assert est["time_s"] > 6 * 3600 and params["steps"] == 1000000


def test_profile_loads_follow_the_final_plate_displacement():
    """The default profiles (the Table 2 loads) refused max_displacement=0.03, a default
    the user never set; a profile the user asks for beyond it is still refused."""
    p, _ = check_parameters(plates, ["max_displacement=0.03"])
    assert plates.profile_displacements(p) == (0.0063, 0.0213)
    assert set(plates.profile_displacements(p)) <= set(plates.schedule(p))
    p, _ = check_parameters(plates, ["max_displacement=0.005"])
    assert plates.profile_displacements(p) == (0.005,)
    p, _ = check_parameters(plates, [])
    assert plates.profile_displacements(p) == (0.0063, 0.0213, 0.0425)
    with pytest.raises(BadInput, match="profile_at"):
        check_parameters(plates, ["max_displacement=0.03", "profile_at=0.04"])


def test_strain_limit_not_reached_says_so(tmp_path):
    summary = execute(catheter_free_inflation, ["thicknesses=1e-6", "steps=4", "n_theta=8", "n_z=1", "vtu=false"],
                      tmp_path / "run", progress=False)
    (line,) = summary["report"]
    assert summary["cases"]["h_1um"]["pressure_at_strain_limit_Pa"] is None
    assert "not reached up to 15000 Pa (largest " in line and "at not reached" not in line
    largest = float(line.split("(largest ")[1].split(" %")[0])
    assert 100 < largest < 140 and np.isfinite(largest)


def test_the_readme_names_every_paper():
    from pathlib import Path

    from warpballoon.papers import PAPERS, cite

    readme = Path(__file__).resolve().parents[1].joinpath("README.md").read_text()
    for seed, title in PAPERS.items():
        assert title.split(": ", 1)[-1].replace("Rigid-Flexible", "Rigid–Flexible") in readme, seed
        assert cite(seed, "Fig. 1").startswith(f"seed {seed} Fig. 1 (")


def test_without_a_tangent_no_snap_through_is_claimed(tmp_path):
    """FIRE has no tangent to predict the volume change: every step of more than 5 % was
    taken for a jump (one at 14531 → 15000 Pa, below the 16421 Pa maximum)."""
    summary = execute(spherical_balloon, ["control=pressure", "solver=fire", "max_pressure=15000", "n=6", "steps=4",
                                          "vtu=false"], tmp_path / "run", progress=False)
    assert summary["snap_through"] == []


def test_a_collapsed_free_tube_is_not_an_equilibrium(tmp_path):
    """A coarse tube's 5 kPa step converged to λ = 0.31: below its stress-free volume under a
    positive pressure, which no inflation reaches; it is now cut back onto the inflated branch."""
    summary = execute(catheter_free_inflation, ["n_theta=8", "steps=3", "vtu=false"], tmp_path / "run",
                      progress=False)
    for case in summary["cases"].values():
        assert case["final_hoop_stretch"] > 1.5 and case["max_pressure_error"] < 0.02, case


@pytest.mark.parametrize("args, match", [
    (["sphere", "--set", "radius=1e300"], "radius = 1e\\+300 m lies outside"),
    (["cylinder", "--set", "thickness=1"], "must be far below the radius"),
    (["sphere", "--set", "points=1000000000"], "points must be at most"),
])
def test_reference_lengths_are_checked(tmp_path, capsys, args, match):
    import re

    out = tmp_path / "ref.csv"
    assert main(["reference", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0]), err
    assert not out.exists()

