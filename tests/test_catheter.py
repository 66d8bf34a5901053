"""Seed 001 acceptance: CCF and BAF of the catheter balloon in a (wrinkled) lumen."""

import csv
import json

import numpy as np
import pytest

from warpballoon import vessel
from warpballoon.scene import execute, resolve
from warpballoon.studies import seed001

import warpballoon.scenes.catheter_wrinkled_lumen as cwl

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("catheter")

QUICK = ["growth=1.3", "max_pressure=5000", "render_at=100,300"]


def _rows(path):
    with open(path) as fh:
        return [{k: (float(v) if v != "" else None) for k, v in r.items()} for r in csv.DictReader(fh)]


def test_circular_lumen_gives_full_contact_and_unit_baf(tmp_path):
    """No wrinkles: CCF reaches 1 within a few steps of the first touch (the balloon is
    not perfectly round when it arrives) and stays there, and BAF stays 1; before contact
    CCF = 0 and BAF is undefined (an empty cell)."""
    execute(cwl, ["aspect=0", "distance=50e-6", "n_theta=32", "free_inflation=false", "fine_step=4",
                  "fine_until=200", "growth=1.5", "max_pressure=8000", "render_at=100"], tmp_path, progress=False)
    rows = _rows(tmp_path / "observables.csv")
    before = [r for r in rows if r["min_contact_radius_m"] is None]
    after = [r for r in rows if r["min_contact_radius_m"] is not None]
    assert len(before) >= 2 and len(after) >= 10
    for r in before:
        assert r["ccf"] == 0.0 and r["baf"] is None
    full = [k for k, r in enumerate(after) if r["ccf"] == pytest.approx(1.0, abs=1e-12)]
    assert full and full[0] <= 5 and full == list(range(full[0], len(after)))
    for r in after:
        assert abs(r["baf"] - 1.0) < 0.01


@pytest.fixture(scope="module")
def wrinkled_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("catheter")
    for n in (48, 96):
        execute(cwl, QUICK + [f"n_theta={n}"], out / f"n{n}", progress=False)
    return out


def test_ccf_and_baf_stay_in_range_and_converge_under_refinement(wrinkled_runs):
    maxima = {}
    for n in (48, 96):
        rows = _rows(wrinkled_runs / f"n{n}" / "observables.csv")
        for r in rows:
            assert 0.0 <= r["ccf"] <= 1.0
            assert r["baf"] is None or r["baf"] >= 1.0
        maxima[n] = max(r["baf"] for r in rows if r["baf"] is not None)
    assert maxima[96] > 1.2
    assert abs(maxima[48] / maxima[96] - 1) < 0.02


def test_free_inflation_matches_cylinder_reference(wrinkled_runs):
    rows = _rows(wrinkled_runs / "n96" / "free_inflation.csv")
    assert rows[-1]["pressure_Pa"] == 5000.0
    assert max(abs(r["pressure_error"]) for r in rows) < 0.01
    summary = json.loads((wrinkled_runs / "n96" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["max_baf"] > 1.0
    for name in ("baf_ccf.png", "cross_sections.png", "free_inflation.png", "maxima.csv"):
        assert (wrinkled_runs / "n96" / name).stat().st_size > 0


def test_bad_input(tmp_path):
    for bad, match in (("wrinkles=1", "wrinkles must be >= 2"), ("aspect=2e-3", "aspect"), ("thickness=-1", "thickness")):
        with pytest.raises(ValueError, match=match):
            execute(cwl, [bad], tmp_path, progress=False)
    assert np.all(np.diff(cwl.schedule(resolve(cwl.PARAMETERS, []))) > 0)


def test_compliant_round_lumen_balances_balloon_and_wall(tmp_path):
    """Round balloon in a round compliant lumen: p = p_free_cylinder(λ) + q_wall(δ), with
    the wall law the HGO bilayer tube's own pressure–radius response."""
    from warpballoon.materials import Ogden
    from warpballoon.reference import cylinder_pressure

    sets = ["tissue=compliant", "aspect=0", "n_theta=32", "free_inflation=false", "max_pressure=4000",
            "growth=1.3", "fine_step=50", "render_at=100"]
    execute(cwl, sets, tmp_path, progress=False)
    p = resolve(cwl.PARAMETERS, sets)
    law = vessel.wall_law(seed001.tissue_wall(p), p["mean_radius"], p["wall_law"])
    mat, r0 = Ogden(p["mu"], p["alpha"]), seed001.balloon_radius(p)
    rows = [r for r in _rows(tmp_path / "observables.csv") if r["pressure_Pa"] >= 100]
    assert rows[-1]["perimeter_m"] > 1.5 * 2 * np.pi * p["mean_radius"]  # the wall gave way a lot
    for r in rows:
        radius = r["perimeter_m"] / (2 * np.pi)
        predicted = cylinder_pressure(mat, r0, p["thickness"], radius / r0) + law.pressure_at(radius - p["mean_radius"])
        assert abs(predicted / r["pressure_Pa"] - 1) < 0.01


def test_lumped_ring_against_the_bilayer_tube():
    """The thin dense ring (the lumped law) follows the thick HGO bilayer (eq. 41) at small
    strain and is stiffer at large stretch, where the thick wall's outer fibres lag."""
    from warpballoon.reference.hgo import URETHRA_WALLS, bilayer_tube_pressure, ring_pressure

    for wall in URETHRA_WALLS.values():
        lam = np.array([1.02, 1.1, 1.3, 1.5])
        ring, tube = ring_pressure(wall, lam), bilayer_tube_pressure(wall, lam)
        assert np.all(tube > 0) and np.all(np.diff(tube) > 0)
        assert np.all(np.abs(ring / tube - 1) < 0.08)
        assert ring_pressure(wall, 3.0) > 2 * bilayer_tube_pressure(wall, 3.0)


@pytest.mark.slow
def test_compliant_tissue_reproduces_the_papers_baf_findings(tmp_path):
    """Seed 001 section 4.1 with the compliant lumen: the maximum BAF lies in the
    low-pressure range (< 2 kPa), BAF falls back towards 1 at higher pressure, and the
    thinner balloon reaches the higher maximum."""
    peak = {}
    for h in ("0.5e-6", "1.5e-6"):
        execute(cwl, ["tissue=compliant", "max_pressure=3000", "growth=1.3", "render_at=100", "n_theta=48",
                      f"thickness={h}"], tmp_path / h, progress=False)
        s = json.loads((tmp_path / h / "summary.json").read_text())
        assert s["pressure_at_max_baf_Pa"] < 2000
        assert s["final_baf"] - 1 < 0.5 * (s["max_baf"] - 1)
        peak[h] = s["max_baf"]
    assert peak["0.5e-6"] > peak["1.5e-6"] > 1.0


def test_any_wrinkle_count_runs_on_the_half_wrinkle_sector(tmp_path):
    """6 wrinkles (not a multiple of 4: the former quarter model refused it): the
    rigid lumen gives the same kind of result, CCF and BAF for the whole circumference."""
    s = execute(cwl, QUICK + ["wrinkles=6", "n_theta=48"], tmp_path, progress=False)
    rows = _rows(tmp_path / "observables.csv")
    assert s["status"] == "ok" and s["max_baf"] > 1.0 and 0.0 < s["max_ccf"] <= 1.0
    p = resolve(cwl.PARAMETERS, ["wrinkles=6"])
    assert seed001.copies(p) == 12 and seed001.sector_elements(p) == 96 // 3  # 30° of the 90° density
    whole = rows[-1]["perimeter_m"]
    assert whole == pytest.approx(2 * np.pi * rows[-1]["min_contact_radius_m"] * rows[-1]["baf"], rel=1e-3)
