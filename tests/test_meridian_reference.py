"""The meridian-element reference of seed 000's plates (reference.MeridianPlates): its limits
against the shooting ODEs, its finite friction against the stick–slip march where that is
valid, its convergence in the meridian and in the load step, Coulomb's law in its states,
the reversed slip that the march cannot follow, and bad input."""

import functools
import math

import numpy as np
import pytest

from warpballoon.materials import make_material
from warpballoon.reference import MeridianPlates, PlatesProblem, StickSlipPlates
from warpballoon.studies.seed000 import crossings, dividing_point

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("meridian_reference")

MAT = make_material("mooney_rivlin", c10=0.9e6, c01=0.1e6)
R, H, STRETCH = 0.05, 3e-4, 3.0
D = 0.02  # m of plate travel: a contact angle of about 0.3 rad
KEYS = ("plate_force", "contact_radius", "equator_radius", "pressure")


def _meridian(mu, n=200, steps=20, d=D, **kw):
    return MeridianPlates(MAT, R, H, STRETCH, mu, n_elements=n, **kw).at([d], n_steps=steps)[0]


@functools.lru_cache(maxsize=None)
def _meridian_once(mu):
    """``_meridian(mu)``, solved once per module run (the solutions are only read)."""
    return _meridian(mu)


def _rel(a, b):
    return {k: abs(getattr(a, k) / getattr(b, k) - 1) for k in KEYS}


@pytest.fixture(scope="module")
def odes():
    prob = PlatesProblem(MAT, R, H, STRETCH)
    return {"frictionless": prob.frictionless_at([D])[0],
            "no_slip": StickSlipPlates(MAT, R, H, STRETCH, 1e4).at([D], n_steps=60)[0]}


def _profile_error(sol, ref):
    """Largest relative λα difference at the meridian's element midpoints, away from the
    contact edge's element (where the slope of λα jumps)."""
    a = sol.profile["alpha"]
    edge = abs(a - sol.contact_angle) < 2 * (a[1] - a[0])
    ref_l1 = np.interp(a, ref.profile["alpha"], ref.profile["stretch_meridional"])
    return float(np.max(np.abs(sol.profile["stretch_meridional"] / ref_l1 - 1)[~edge]))


@pytest.mark.parametrize("mu,kind", [(0.0, "frictionless"), (1e-4, "frictionless"), (math.inf, "no_slip"),
                                     (1e4, "no_slip")])
def test_the_limits_are_the_shooting_references(odes, mu, kind):
    sol = _meridian_once(mu)
    assert max(_rel(sol, odes[kind]).values()) < 1e-3, _rel(sol, odes[kind])
    assert _profile_error(sol, odes[kind]) < 1e-3


@pytest.mark.parametrize("mu", [3.0, 30.0, 100.0, 300.0, 1e4])
def test_a_plate_that_holds_every_node_is_the_no_slip_plate(mu):
    """The no-slip march's largest |T|/N on the plate is 2.6 (a node the step after it
    lands), so from μ = 3 on nothing ever slides and every state is the no-slip one: the same
    equations (a stick row holds the radius μ = ∞ fixes), equal to Newton's tolerance
    (nodal forces to 1e-8 of μ0 H R Δα: ~1e-9 of the plate force, seen 1e-13).  μ = 100 gave
    11 % less force and μ = 300 crashed while a tensile edge node took μ|N| of 'friction'."""
    sol, ref = _meridian_once(mu), _meridian_once(math.inf)
    assert max(_rel(sol, ref).values()) < 1e-8, _rel(sol, ref)
    assert sol.regime == "stick" and sol.front_radius == pytest.approx(ref.front_radius, rel=1e-8)
    assert np.max(np.abs(sol.profile["stretch_meridional"] / ref.profile["stretch_meridional"] - 1)) < 1e-8


def test_a_node_the_plate_pulls_carries_no_shear():
    """Coulomb with N < 0 (a node the contact set will release): the return map's row is T,
    whatever μ and the slide, and its Jacobian is the derivative of that row."""
    mer = MeridianPlates(MAT, R, H, STRETCH, 100.0, n_elements=20)
    start = mer._start
    on = np.zeros(mer.n + 1, bool)
    on[:4] = True  # three nodes lifted onto a plate at the pole: it pulls the outermost
    x = start.x.copy()
    x[1::2][on] = start.h
    anchor = x[0::2] - 1e-3  # they slid outward in the step
    fixed = np.zeros(2 * mer.n + 2, bool)
    fixed[0] = fixed[-1] = True
    fixed[1::2] |= on
    free = np.flatnonzero(~fixed)
    stiff = np.abs(mer._membrane(x)[1].diagonal()[0::2])
    res, parts = mer._residual(x, start.p, on, anchor, free, stiff, False)
    grad, nodes, rows = parts[4], parts[5], parts[6]
    pulled = -grad[2 * nodes + 1] < 0
    assert list(nodes[pulled]) == [3] and parts[7][3] != 0
    assert res[rows[pulled]] == pytest.approx(grad[2 * nodes[pulled]], abs=1e-15)
    jac = mer._jacobian(free, stiff, parts).toarray()
    eps = 1e-7
    for j in range(len(free)):
        xp, xm = x.copy(), x.copy()
        xp[free[j]] += eps
        xm[free[j]] -= eps
        fd = (mer._residual(xp, start.p, on, anchor, free, stiff, False)[0]
              - mer._residual(xm, start.p, on, anchor, free, stiff, False)[0]) / (2 * eps)
        assert jac[rows, j] == pytest.approx(fd[rows], rel=1e-5, abs=1e-6 * np.abs(jac).max())


def test_a_line_search_that_finds_no_admissible_point_raises(monkeypatch):
    """A Newton step that sends every radius through the axis at each of the twelve
    lengths tried is a RuntimeError, which the load step's halving catches (it read an
    unbound trial before: μ = 300 crashed with UnboundLocalError)."""
    import warpballoon.reference.meridian as meridian

    mer = MeridianPlates(MAT, R, H, STRETCH, 0.1, n_elements=20)
    monkeypatch.setattr(meridian, "spsolve", lambda a, b: np.full(len(b), -1e6))
    with pytest.raises(RuntimeError, match="line search found no admissible point"):
        mer.at([D], n_steps=1)


def test_finite_friction_matches_the_stick_slip_march():
    """μ = 0.1 slides all over from 2.8 mm on; the march is valid to 0.84 rad."""
    ref = StickSlipPlates(MAT, R, H, STRETCH, 0.1).at([D], n_steps=60)[0]
    sol = _meridian(0.1)
    assert max(_rel(sol, ref).values()) < 1e-3, _rel(sol, ref)
    assert sol.regime == ref.regime == "slip"
    assert _profile_error(sol, ref) < 1e-3


def test_converges_in_the_meridian_and_in_the_load_step():
    """Second order in the element size (observed 1.7–2.3 from 100 to 800 elements at 60°,
    docs/seed000.md); the load step's error is far below the mesh's."""
    force = [_meridian(0.1, n=n, steps=20).plate_force for n in (50, 100, 200)]
    order = math.log2(abs(force[0] - force[1]) / abs(force[1] - force[2]))
    assert order > 1.5, (force, order)
    steps = [_meridian(0.1, n=100, steps=s).plate_force for s in (10, 20, 40)]
    assert abs(steps[2] - steps[1]) < 1e-4 * steps[2] and abs(steps[2] - steps[0]) < abs(force[1] - force[2]) * 2


def test_coulomb_holds_and_the_reversed_slip_is_followed():
    """μ = 0.2 reverses its slip at 0.53 rad (the march refuses it); the meridian goes on to
    60° and every node on the plate keeps |τ| ≤ μ p, the sliding ones at the bound."""
    mer = MeridianPlates(MAT, R, H, STRETCH, 0.2, n_elements=100)
    sol = mer.at_contact_angle(math.radians(60.0), n_steps=80)
    assert sol.contact_angle == pytest.approx(math.radians(60.0), abs=1e-8)
    assert 0.105 < sol.plate_displacement < 0.108 and sol.min_tension > 0
    on = sol.profile["alpha"] < sol.contact_angle - 2 * mer.da
    tau = np.abs(sol.profile["shear_traction"][on])
    assert tau.max() <= 0.2 * sol.pressure * 1.03  # midpoint averages of nodal tractions
    with pytest.raises(RuntimeError, match="reversed slip"):
        StickSlipPlates(MAT, R, H, STRETCH, 0.2).curve(angle_max=0.6, n_steps=40)


def test_friction_orders_the_squeeze_at_a_contact_angle():
    """At one contact angle a stickier plate needs more travel and more force."""
    sols = [MeridianPlates(MAT, R, H, STRETCH, mu, n_elements=60).at_contact_angle(0.5, n_steps=30)
            for mu in (0.0, 0.1, math.inf)]
    assert sols[0].plate_displacement < sols[1].plate_displacement < sols[2].plate_displacement
    assert sols[0].plate_force < sols[1].plate_force < sols[2].plate_force


@pytest.mark.parametrize("gas,kw", [("adiabatic", {}), ("isothermal", {"ambient": 101325.0})])
def test_gases_and_neo_hookean_lie_between_their_limits(gas, kw):
    mat = make_material("neo_hookean", c10=1e6)
    f = [MeridianPlates(mat, R, H, 2.0, mu, gas=gas, n_elements=60, **kw).at([0.01], n_steps=10)[0].plate_force
         for mu in (0.0, 0.1, math.inf)]
    assert f[0] < f[1] <= f[2] * (1 + 1e-9)


@pytest.mark.parametrize("mu", [-0.1, float("nan")])
def test_bad_friction_is_refused(mu):
    with pytest.raises(ValueError, match="friction"):
        MeridianPlates(MAT, R, H, STRETCH, mu, n_elements=20)


def test_bad_angles_and_travels_are_refused():
    mer = MeridianPlates(MAT, R, H, STRETCH, 0.1, n_elements=40)
    for angle in (0.0, -0.1, math.pi / 2, float("nan")):
        with pytest.raises(ValueError, match="contact angle"):
            mer.at_contact_angle(angle)
    with pytest.raises(ValueError, match="not reached within"):
        mer.at_contact_angle(math.radians(60.0), max_displacement=0.02, n_steps=5)
    with pytest.raises(ValueError, match="plate displacements"):
        mer.at([0.0])


def test_crossings_and_the_dividing_point():
    a = np.linspace(0.0, 1.5, 301)
    curves = {0.0: (a, 1.0 + a), 0.5: (a, 1.2 + 0.5 * a), 1.0: (a, 2.0 - 0.2 * a)}
    rows = crossings(curves)
    found = {(r["mu_a"], r["mu_b"]): r["alpha_rad"] for r in rows}
    assert found == pytest.approx({(0.0, 0.5): 0.4, (0.0, 1.0): 1.0 / 1.2, (0.5, 1.0): 0.8 / 0.7}, abs=1e-6)
    assert dividing_point(a, (a - 1.05) ** 2) == pytest.approx(1.05, abs=0.006)


@pytest.mark.parametrize("bad,match", [("profile_at_contact_angle=-5", r"\(0, 90\) degrees"),
                                       ("profile_at_contact_angle=90", r"\(0, 90\) degrees"),
                                       ("profile_at_contact_angle=nan", "profile_at_contact_angle"),
                                       ("profile_at_contact_angle=60", "beyond max_displacement = 0.0425")])
def test_the_scene_refuses_a_bad_contact_angle_before_writing(tmp_path, bad, match):
    """60° needs 0.103 m of travel even without friction: refused at the default 4.25 cm."""
    from warpballoon.scene import execute

    import warpballoon.scenes.balloon_between_plates as plates

    with pytest.raises(ValueError, match=match):
        execute(plates, [bad], tmp_path / "bad", progress=False)
    assert not (tmp_path / "bad").exists()


def test_the_scene_draws_a_contact_angle_profile_without_a_frictionless_run(tmp_path):
    """Without μ = 0 there is no Δρ to draw: the figure has λα and ρ only, and matplotlib
    must not warn about an empty panel's legend."""
    import warnings

    import warpballoon.scenes.balloon_between_plates as plates
    from warpballoon.scene import execute

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = execute(plates, ["friction=0.1,inf", "n=12", "steps=4", "max_displacement=0.015",
                                   "profile_at_contact_angle=12", "vtu=false", "reference=false"], tmp_path, progress=False)
    assert not [w for w in caught if "legend" in str(w.message)], [str(w.message) for w in caught]
    assert (tmp_path / "profiles_12deg.png").stat().st_size > 0
    assert (tmp_path / "dividing_points_12deg.csv").exists()
    assert summary["contact_angle_profiles"]["contact_angle_deg"] == 12.0
