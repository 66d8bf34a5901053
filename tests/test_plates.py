"""Seed 000 acceptance: the plates scene against its own ODE references (default resolution)."""

import csv

import numpy as np
import pytest

from warpballoon.contact import TANGENTIAL_PENALTY
from warpballoon.scene import execute, resolve

import warpballoon.scenes.balloon_between_plates as plates

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("plates")

FRICTIONS = (0.0, 0.1, 0.5, float("inf"))
# The sweep's load steps: 7 mm.  A node that has just arrived must be carried
# (μ/κ)·penetration along before it slides (κ the tangential penalty), so the FE's slip
# reaches the pole one step after the reference's; with 1 cm steps (steps=4) that step is
# the second, 1.06 cm, and the FE's front is 11 mm out there (test_finite_friction_...).
STEPS = "steps=6"


def _rows(path):
    with open(path) as fh:
        return [{k: (float(v) if v not in ("", None) else None) for k, v in r.items()} for r in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def friction_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("plates")
    execute(plates, ["friction=" + ",".join(map(str, FRICTIONS)), STEPS, "vtu=false"], out, progress=False)
    return out


def _errors(rows, kind, keys=("plate_force_N", "contact_radius_m", "equator_radius_m", "pressure_Pa")):
    out = []
    for r in rows:
        if r["plate_displacement_m"] < 0.01:
            continue
        out.append({k: r[k] / r[f"{kind}_{k}"] - 1 for k in keys})
    return out


@pytest.mark.slow
def test_frictionless_matches_reference(friction_sweep):
    rows = _rows(friction_sweep / "mu_0" / "observables.csv")
    errs = _errors(rows, "frictionless")
    assert len(errs) >= 3
    for e in errs:
        assert max(abs(v) for v in e.values()) < 0.02, e
    for r in rows[1:]:
        assert r["max_penetration_m"] <= r["allowed_penetration_m"]
        assert abs(r["gas_invariant_change"]) < 1e-3
    _assert_force_balance(rows)


def _assert_force_balance(rows):
    """plate force = pressure × contact area (the traction half-height patch) at every step
    of the squeeze."""
    checked = [r for r in rows if r["plate_displacement_m"] > 0]
    assert len(checked) >= 5
    for r in checked:
        assert abs(r["force_balance_error"]) < 0.01, r


def test_no_slip_matches_reference_and_sticks(friction_sweep):
    rows = _rows(friction_sweep / "mu_inf" / "observables.csv")
    errs = _errors(rows, "no_slip")
    assert len(errs) >= 3
    for e in errs:
        assert max(abs(v) for v in e.values()) < 0.03, e
    for r in rows[1:]:
        assert r["slip_nodes"] == 0 and r["stick_nodes"] > 0
        assert r["max_stick_drift_m"] <= r["allowed_penetration_m"]


def test_stick_slip_lies_between_frictionless_and_no_slip(friction_sweep):
    """Checked where the contact zone spans several elements (d ≥ 1 cm): in the first
    step the nodes touch during the step, and their anchors come from the path between
    two converged states, so frictional and frictionless runs differ by less than that
    approximation."""
    runs = {mu: _rows(friction_sweep / f"mu_{mu:g}" / "observables.csv") for mu in FRICTIONS}
    for k in range(1, len(runs[0.0])):
        if runs[0.0][k]["plate_displacement_m"] < 0.01:
            continue
        lo, hi = runs[0.0][k]["plate_force_N"], runs[float("inf")][k]["plate_force_N"]
        assert hi > lo
        for mu in (0.1, 0.5):
            f = runs[mu][k]["plate_force_N"]
            assert lo - 1e-6 * hi <= f <= hi * (1 + 1e-6), (mu, k)


def test_finite_friction_matches_the_stick_slip_reference(friction_sweep):
    """At 0 < μ < inf the run is compared with the Coulomb stick–slip reference of the same
    μ (reference.StickSlipPlates), where the contact zone spans several elements."""
    for mu in (0.1, 0.5):
        rows = _rows(friction_sweep / f"mu_{mu:g}" / "observables.csv")
        errs = _errors(rows, "stick_slip")
        assert errs, mu
        for e in errs:
            assert abs(e["plate_force_N"]) < 0.02 and abs(e["contact_radius_m"]) < 0.02, (mu, e)
            assert abs(e["equator_radius_m"]) < 0.005 and abs(e["pressure_Pa"]) < 0.005, (mu, e)
        if mu != 0.1:
            continue
        # the FE's slip front (innermost node that slid in the step) within two element rings
        # (about 4 mm each at the pole) of the reference's: μ = 0.1 slides all over from
        # 2.8 mm of travel on.  Not after the 0.05 mm step that the Table 2 load 2.13 cm
        # inserts: the growth of the cap μ Fₙ absorbs so small an increment in the stick
        # springs, and no node slides in it.  (μ = 0.5 sticks everywhere in the reference,
        # 0.5 > 0.267, the largest shear in units of p that the no-slip contact needs; with
        # these 1 cm steps the FE slides inside the patch: its anchors of nodes that touch
        # during a step are not converged in the load step.)
        step = max(b["plate_displacement_m"] - a["plate_displacement_m"] for a, b in zip(rows, rows[1:]))
        for a, r in zip(rows, rows[1:]):
            if r["plate_displacement_m"] >= 0.01 and r["plate_displacement_m"] - a["plate_displacement_m"] > 0.2 * step:
                assert abs(r["slip_front_radius_m"] - r["stick_slip_front_radius_m"]) < 0.008, (mu, r)
        assert all("stick_slip_stretch_meridional" in r for r in _rows(friction_sweep / f"mu_{mu:g}" /
                                                                       "profile_4.25cm.csv"))
    # the bounds' own runs carry no stick-slip columns
    assert "stick_slip_plate_force_N" not in _rows(friction_sweep / "mu_0" / "observables.csv")[0]


def test_friction_creates_the_dividing_point(friction_sweep):
    """Seed 000 Fig. 4: λα rises monotonically from the pole without friction; with friction
    it falls inside the contact zone and rises outside, the minimum near the contact edge."""
    d = "4.25cm"
    free = _rows(friction_sweep / "mu_0" / f"profile_{d}.csv")
    lam0 = np.array([r["stretch_meridional"] for r in free])
    assert np.all(np.diff(lam0) > -2e-3)
    rows = _rows(friction_sweep / "mu_0.5" / "observables.csv")
    radius = rows[-1]["contact_radius_m"]
    for mu in (0.5, float("inf")):
        prof = _rows(friction_sweep / f"mu_{mu:g}" / f"profile_{d}.csv")
        alpha = np.array([r["alpha_rad"] for r in prof])
        lam = np.array([r["stretch_meridional"] for r in prof])
        rho = np.array([r["rho_m"] for r in prof])
        k = int(np.argmin(lam))
        assert 2 < k < len(lam) - 3
        assert lam[0] - lam[k] > 0.1 and lam[-1] - lam[k] > 0.1
        # the dividing point is the contact edge (within two bins)
        edge = alpha[np.argmin(np.abs(rho - radius))]
        assert abs(alpha[k] - edge) < 2.5 * (alpha[1] - alpha[0])


def test_neo_hookean_frictionless(tmp_path):
    execute(plates, ["material=neo_hookean", "c10=1e6", "steps=4", "vtu=false", "profile_at=0.0425"], tmp_path,
            progress=False)
    rows = _rows(tmp_path / "observables.csv")
    errs = _errors(rows, "frictionless")
    assert len(errs) >= 3
    for e in errs:
        assert max(abs(v) for v in e.values()) < 0.02, e
    _assert_force_balance(rows)


def test_adiabatic_gas_is_conserved(tmp_path):
    execute(plates, ["gas=adiabatic", "steps=2", "n=16", "vtu=false", "reference=false", "profile_at=0.0425"],
            tmp_path, progress=False)
    rows = _rows(tmp_path / "observables.csv")
    assert rows[-1]["pressure_Pa"] > rows[0]["pressure_Pa"]
    assert max(abs(r["gas_invariant_change"]) for r in rows) < 1e-3


def test_bad_input_and_failed_step(tmp_path, monkeypatch):
    for bad, match in (("friction=-0.1", "friction"), ("plate_start_gap=-0.001", "inside the balloon"),
                       ("plate_radius=3", "unknown")):
        with pytest.raises(ValueError, match=match):
            execute(plates, [bad], tmp_path / "bad", progress=False)
    from warpballoon.solvers import loadstep

    real = loadstep.SOLVERS["newton"]
    calls = {"n": 0}

    def failing(model, state, control, **kw):
        calls["n"] += 1
        new, ok = real(model, state, control, **kw)
        return new, ok and control.mode != "gas" or (ok and calls["n"] < 12)

    monkeypatch.setitem(loadstep.SOLVERS, "newton", failing)
    with pytest.raises(loadstep.StepFailed, match=r"step \d+"):
        execute(plates, ["n=12", "steps=6", "vtu=false", "reference=false"], tmp_path / "fail", progress=False)
    rows = _rows(tmp_path / "fail" / "observables.csv")
    assert len(rows) >= 2
    import json

    assert json.loads((tmp_path / "fail" / "summary.json").read_text())["status"] == "failed"


def test_bending_barely_changes_the_thin_balloon(friction_sweep, tmp_path):
    """With h = 0.3 mm the bending length √(D/T) ≈ 0.1 mm is far below the element size:
    the hinge energy must change the frictionless squeeze by far less than the mesh error."""
    execute(plates, ["bending=true", STEPS, "vtu=false", "reference=false"], tmp_path, progress=False)
    bent = _rows(tmp_path / "observables.csv")
    plain = _rows(friction_sweep / "mu_0" / "observables.csv")
    assert len(bent) == len(plain)
    for b, r in zip(bent[1:], plain[1:]):
        assert abs(b["plate_force_N"] / r["plate_force_N"] - 1) < 1e-4
        assert abs(b["contact_radius_m"] / r["contact_radius_m"] - 1) < 2e-3


def test_the_stick_regularisation_is_converged(friction_sweep, tmp_path):
    """The tangential penalty κ (stick stiffness over the normal penalty, finite μ only)
    regularises stick.  κ = 1 gives the narrowest stick window and Newton's hardest problem;
    the default must give the same squeeze to 5e-4 at μ = 0.5, which sticks everywhere
    (measured: 1.6e-4; κ = 0.01 moves the plate force by 2e-3)."""
    assert TANGENTIAL_PENALTY < 1.0
    execute(plates, ["friction=0.5", "tangential_penalty=1", STEPS, "vtu=false", "reference=false"], tmp_path,
            progress=False)
    stiff = _rows(tmp_path / "observables.csv")
    default = _rows(friction_sweep / "mu_0.5" / "observables.csv")
    assert len(stiff) == len(default)
    for a, b in zip(stiff[1:], default[1:]):
        for key in ("plate_force_N", "contact_radius_m", "equator_radius_m", "pressure_Pa"):
            assert abs(b[key] / a[key] - 1) < 5e-4, (key, a["plate_displacement_m"], a[key], b[key])


def _squeeze(tmp_path, n, name, *extra):
    import json

    execute(plates, [f"n={n}", "steps=8", "vtu=false", "reference=false", *extra], tmp_path / name, progress=False)
    record = json.loads((tmp_path / name / "summary.json").read_text())["runs"][0]["solver"]["squeeze"]
    return _rows(tmp_path / name / "observables.csv")[1:], record


@pytest.mark.slow
def test_newton_iterations_do_not_grow_with_the_mesh(tmp_path, monkeypatch):
    """The solver-core issue's growth: the contact phase's Newton iterations doubled from
    n = 40 to 160, as every step's first iterate put a too wide ring of nodes into
    contact and Newton released it one ring per iteration.  With the touch-down predictor
    and the soft pass into first contact, each later step takes at most 5 iterations at
    n = 40 and 80 alike (chord steps included); without them, 6–8 at n = 80 (59
    factorizations against 33), and the same equilibria."""
    from warpballoon.contact import ContactTerm
    from warpballoon.solvers import loadstep

    runs = {n: _squeeze(tmp_path, n, f"n{n}") for n in (40, 80)}
    for n, (rows, record) in runs.items():
        its = [int(r["iterations"]) for r in rows]
        assert max(its[1:]) <= 5 and its[0] <= 12, (n, its)
        assert record["soft_contact_starts"] == 1 and record["newton"]["chord_steps"] > 0, n
    # first contact after two free steps: the touch-down correction meets it, no soft pass
    gap_rows, gap_record = _squeeze(tmp_path, 40, "gap", "plate_start_gap=0.012")
    assert gap_record["soft_contact_starts"] == 0 and max(int(r["iterations"]) for r in gap_rows) <= 12
    monkeypatch.setattr(ContactTerm, "correct_prediction", lambda self, *a: None)
    monkeypatch.setattr(loadstep.Stepper, "soft_start", lambda self, state, control: (state, 0))
    rows, record = _squeeze(tmp_path, 80, "plain")
    assert max(int(r["iterations"]) for r in rows[1:]) > 5
    assert runs[80][1]["newton"]["factorizations"] < 0.7 * record["newton"]["factorizations"]
    for a, b in zip(runs[80][0], rows):
        for key in ("plate_force_N", "contact_radius_m", "pressure_Pa", "equator_radius_m"):
            assert a[key] == pytest.approx(b[key], rel=1e-7), key


def test_stick_slip_costs_newton_little_more_than_no_slip(tmp_path):
    """Under gas control Newton descends the sealed balloon's potential E + Φ(V), and the
    residual filter may not overrule it: the filter had accepted steps that carried a
    sliding node back and forth across its anchor (μ = 0.1 took 7.0×, μ = 0.3 2.75× the
    no-slip run's Newton iterations here, failed solves included; now about 1.75×)."""
    its = {mu: _squeeze(tmp_path, 20, f"mu{mu}", f"friction={mu}")[1]["newton"]["iterations"]
           for mu in ("inf", "0.1", "0.3")}
    assert its["0.1"] <= 2.5 * its["inf"] and its["0.3"] <= 2.5 * its["inf"], its


def test_references_start_where_the_plate_touches(tmp_path):
    """With ``plate_start_gap`` the plate touches after that much travel; the ODE counts
    its displacement from touch.  The references were compared at the plate's own
    displacement, so every contact row was reported 100 % off."""
    execute(plates, ["steps=8", "vtu=false", "plate_start_gap=0.012"], tmp_path, progress=False)
    rows = _rows(tmp_path / "observables.csv")
    before = [r for r in rows if 0 < r["plate_displacement_m"] < 0.012]
    assert before and all(r["plate_force_N"] == 0 and not np.isfinite(r["frictionless_plate_force_N"] or np.nan)
                          for r in before)
    errs = _errors([dict(r, plate_displacement_m=r["plate_displacement_m"] - 0.012) for r in rows
                    if r["plate_displacement_m"] > 0.012], "frictionless", ("plate_force_N", "contact_radius_m"))
    assert len(errs) >= 3
    for e in errs:
        assert abs(e["plate_force_N"]) < 0.015 and abs(e["contact_radius_m"]) < 0.02, e
