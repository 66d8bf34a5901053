"""Seed 000 Table 2: which modelling assumption the paper's theory row makes, the
absolute-pressure gas option, and the refusal of gas=constant with the default material."""

import csv

import numpy as np
import pytest
from scipy.interpolate import interp1d

from warpballoon.materials import make_material
from warpballoon.reference import PlatesProblem, constant_pressure_reach, sphere_pressure
from warpballoon.cli import run_reporting
from warpballoon.scene import execute
from warpballoon.studies.seed000 import PAPER_TABLE2

import warpballoon.scenes.balloon_between_plates as plates

R, H, STRETCH = 0.05, 3e-4, 3.0
DISPLACEMENTS = np.array(sorted(PAPER_TABLE2))
THEORY = np.array([PAPER_TABLE2[d][0] for d in DISPLACEMENTS])
MAT = make_material("mooney_rivlin", c10=0.9e6, c01=0.1e6)


def _rows(path):
    with open(path) as fh:
        return [{k: (float(v) if v not in ("", None) else None) for k, v in r.items()} for r in csv.DictReader(fh)]


def _l_over_r0(**kw):
    """l/r0 = ρ_eq/r0 − 1 of the frictionless ODE at the Table 2 plate displacements."""
    sols = PlatesProblem(MAT, R, H, STRETCH, **kw).frictionless(np.linspace(0.0, 1.0, 21))
    d = np.array([s.plate_displacement for s in sols])
    rho = np.array([s.equator_radius for s in sols])
    return interp1d(d, rho, kind="cubic")(DISPLACEMENTS) / R - 1.0


@pytest.mark.parametrize("kw, expected", [
    ({}, (2.0109, 2.0493, 2.1206)),                                  # the scene's default: gauge isothermal
    ({"ambient": 101325.0}, (2.0191, 2.0923, 2.2499)),               # Boyle's law on the absolute pressure
])
def test_gas_alternatives_fall_short_of_the_paper_theory(kw, expected):
    """Neither reproduces the paper's theory row (2.05 / 2.18 / 2.34) within 1 %: the paper's
    l/r0 − 2 grows like 0.4 d/r0 from the smallest displacement on, every membrane model
    here starts at 0.09–0.16 (the full table of alternatives is in docs/seed000.md)."""
    l = _l_over_r0(**kw)
    assert np.allclose(l, expected, atol=1.5e-3), l
    assert np.all(l / THEORY - 1 < -0.01), l / THEORY - 1


def test_ambient_pressure_option(tmp_path, capfd):
    """The absolute-pressure gas in the simulation: (p + p_amb) V conserved, the equator
    bulge follows its own ODE reference, table2.csv says how far it is from the paper, and
    the ODE and pre-inflation phases report progress."""
    execute(plates, ["ambient_pressure=101325", "n=12", "steps=1", "max_displacement=0.0213", "profile_at=0.0213",
                     "vtu=false"], tmp_path, progress=True)
    err = capfd.readouterr().err
    assert "ODE references" in err and "pre-inflation" in err
    rows = _rows(tmp_path / "observables.csv")
    assert max(abs(r["gas_invariant_change"]) for r in rows) < 1e-3
    last = rows[-1]
    assert abs(last["equator_radius_m"] / last["frictionless_equator_radius_m"] - 1) < 0.01, last
    table = _rows(tmp_path / "table2.csv")
    assert [r["plate_displacement_m"] for r in table] == [0.0063, 0.0213]
    for r in table:
        assert r["ambient_pressure_Pa"] == 101325.0
        assert r["vs_paper_theory"] == pytest.approx(r["l_over_r0"] / r["paper_theory_l_over_r0"] - 1)
        assert abs(r["l_over_r0"] / r["reference_l_over_r0"] - 1) < 0.01
    # the stiffer gas bulges the equator more than the gauge-pressure law (2.0493 at 2.13 cm)
    assert table[-1]["reference_l_over_r0"] == pytest.approx(2.0923, abs=2e-3)


def test_constant_pressure_is_near_neutral():
    """The physics behind the gas=constant refusal: λ = 3 sits half a pascal above the
    minimum of the free sphere's p(λ), and the pressed constant-pressure equilibria deflate
    the balloon (volume and equator radius fall as the contact grows)."""
    lam = np.linspace(2.9, 3.1, 2001)
    p = sphere_pressure(MAT, R, H, lam)
    k = int(np.argmin(p))
    assert 2.96 < lam[k] < 3.0 and 0 < sphere_pressure(MAT, R, H, 3.0) - p[k] < 1.0
    prob = PlatesProblem(MAT, R, H, STRETCH, gas="constant")
    sols = prob.frictionless(np.linspace(0.0, 0.008, 17))
    vol = np.array([s.volume for s in sols])
    rho = np.array([s.equator_radius for s in sols])
    assert np.all(np.diff(vol) < 0) and np.all(np.diff(rho) < 0)
    assert vol[-1] / vol[0] < 0.99 and sols[-1].plate_force < 0.1  # deflated by 1.7 %, almost no force
    info = constant_pressure_reach(MAT, R, H, STRETCH)
    assert info["lambda2"] == pytest.approx(2.9483, abs=1e-3)
    assert info["reach_m"] == pytest.approx(R * (STRETCH - 2.9483), rel=1e-2)
    assert info["reach_m"] > sols[-1].plate_displacement


def test_constant_pressure_is_refused_with_the_reason(tmp_path, capsys):
    out = tmp_path / "cp"
    with pytest.raises(ValueError, match=r"dp/dλ = 39\.5 Pa.*not the solver.*gas=isothermal"):
        execute(plates, ["gas=constant"], out, progress=False)
    assert not out.exists()
    assert run_reporting(plates, ["gas=constant"], out, progress=False) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: gas=constant") and "Traceback" not in err and "2.58 mm" in err
    assert not out.exists()


def test_constant_pressure_within_its_reach_runs(tmp_path):
    """Below the reach the solver follows the deflating branch (it is not a solver failure)."""
    execute(plates, ["gas=constant", "n=12", "steps=2", "max_displacement=0.0015", "profile_at=0.0015",
                     "vtu=false", "reference=false"], tmp_path, progress=False)
    rows = _rows(tmp_path / "observables.csv")
    assert len(rows) == 3
    assert rows[-1]["pressure_Pa"] == rows[0]["pressure_Pa"]
    assert rows[-1]["volume_m3"] < rows[1]["volume_m3"] < rows[0]["volume_m3"]
    assert 0 < rows[-1]["plate_force_N"] < 0.5


@pytest.mark.parametrize("bad, match", [
    ("n=3", "n must be an integer >= 4, got 3"),
    ("steps=0", "steps must be an integer >= 1"),
    ("penetration=1.5", r"penetration .* \(0, 1\); got 1.5"),
    ("pole_grading=1", r"pole_grading must lie in \[0, 1\)"),
    ("profile_at=0.05", r"profile_at \[0.05\] m must lie within \[0, max_displacement"),
    ("material=steel", "material must be one of neo_hookean, mooney_rivlin, got 'steel'"),
    ("radius=inf", "radius"),
    ("friction=0,nan", "friction"),
    ("ambient_pressure=-1", "ambient_pressure must be >= 0"),
    ("c01=-1e5", "c01 must be >= 0"),
])
def test_bad_parameters_are_refused_before_writing(tmp_path, bad, match):
    out = tmp_path / "bad"
    with pytest.raises(ValueError, match=match):
        execute(plates, [bad], out, progress=False)
    assert not out.exists()


def test_adiabatic_needs_gamma_above_one(tmp_path):
    with pytest.raises(ValueError, match="gamma must exceed 1 for gas=adiabatic"):
        execute(plates, ["gas=adiabatic", "gamma=1.0"], tmp_path / "bad", progress=False)
    assert not (tmp_path / "bad").exists()


def test_the_fixed_gas_volume_bounds_every_gas_law_below_the_paper_theory_row():
    """A sealed balloon's gas can be no stiffer than a fixed volume (p V^γ = const with
    γ → ∞): pressing then bulges the equator most.  That bound, 2.020 / 2.099 / 2.273 at
    0.63 / 2.13 / 4.25 cm, lies below the paper's theory row 2.05 / 2.18 / 2.34 at all
    three loads, so no gas law can reach the row; each gas law tried lies within it."""
    bound = _l_over_r0(gas="adiabatic", gamma=np.inf)
    assert np.allclose(bound, (2.020, 2.099, 2.273), atol=1.5e-3), bound
    assert np.all(THEORY > bound + 0.02), THEORY - bound
    for kw in ({}, {"gas": "adiabatic"}, {"ambient": 101325.0}, {"gas": "adiabatic", "ambient": 101325.0}):
        l = _l_over_r0(**kw)
        assert np.all(l <= bound + 1e-6), (kw, l - bound)
