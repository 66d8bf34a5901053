"""The Coulomb stick–slip reference of seed 000 (warpballoon.reference.stick_slip): its
frictionless and no-slip limits against PlatesProblem, its bounds, its sliding front, its
convergence in load steps and meridian tolerance, and its refusals."""

import numpy as np
import pytest
from scipy.interpolate import interp1d

from warpballoon.materials import make_material
from warpballoon.reference import PlatesProblem
from warpballoon.reference.stick_slip import StickSlipPlates

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("stick_slip_reference")

R, H, STRETCH = 0.05, 3e-4, 3.0
MAT = make_material("mooney_rivlin", c10=0.9e6, c01=0.1e6)
D = (0.0063, 0.0213, 0.0425)  # seed 000 Table 2 plate displacements, m
KEYS = ("plate_force", "contact_radius", "equator_radius", "pressure")
_cache = {}


def stick_slip(mu, displacements=D, n_steps=60, angle_max=0.5, **kw):
    """States at the plate displacements, on a march grid up to α_c = angle_max (0.5 rad:
    4.6 cm and more)."""
    key = (mu, tuple(displacements), n_steps, angle_max, tuple(sorted(kw.items())))
    if key not in _cache:
        prob = StickSlipPlates(MAT, R, H, STRETCH, mu, **kw)
        _cache[key] = prob.at(displacements, n_steps=n_steps, angle_max=angle_max)
    return _cache[key]


@pytest.fixture(scope="module")
def frictionless():
    return PlatesProblem(MAT, R, H, STRETCH).frictionless_at(D)


@pytest.fixture(scope="module")
def no_slip():
    """PlatesProblem.no_slip at the plate displacements D: scalars by cubic interpolation of
    its march in displacement, λα linear between the two marched states around each, on
    α rescaled piecewise so that both contact edges (where λα has a kink) line up."""
    # a start angle below its default 0.02: the stuck disk it takes from the frictionless
    # solution there is O(start²) off near the pole (7.8e-4 in λα at 0.02)
    curve = PlatesProblem(MAT, R, H, STRETCH).no_slip(angle_max=0.48, n_steps=60, start_angle=0.005)
    d = np.array([s.plate_displacement for s in curve])
    out = []
    for target in D:
        k = int(np.searchsorted(d, target))
        w = (target - d[k - 1]) / (d[k] - d[k - 1])
        ref = {key: float(interp1d(d, [getattr(s, key) for s in curve], kind="cubic")(target)) for key in KEYS}
        ref["lam"] = lambda a, k=k, w=w: _lam_between(curve[k - 1], curve[k], w, a)
        out.append(ref)
    return out


def _lam_between(s0, s1, w, alpha):
    xi = _to_xi(alpha, (1 - w) * s0.contact_angle + w * s1.contact_angle)
    return (1 - w) * _lam(s0, _to_alpha(xi, s0.contact_angle)) + w * _lam(s1, _to_alpha(xi, s1.contact_angle))


def _to_xi(alpha, a_c):
    """The contact zone onto [0, 1], the free meridian onto [1, 2]."""
    return np.where(alpha < a_c, alpha / a_c, 1 + (alpha - a_c) / (np.pi / 2 - a_c))


def _to_alpha(xi, a_c):
    return np.where(xi < 1, xi * a_c, a_c + (xi - 1) * (np.pi / 2 - a_c))


def _lam(sol, alpha):
    return np.interp(alpha, sol.profile["alpha"], sol.profile["stretch_meridional"])


ALPHA = np.linspace(1e-3, np.pi / 2, 500)


def _rel(a, b):
    return abs(a / b - 1)


def test_small_friction_is_frictionless(frictionless):
    for s, f in zip(stick_slip(1e-4), frictionless):
        assert s.regime == "slip" and s.front_radius == 0.0
        for key in KEYS:
            assert _rel(getattr(s, key), getattr(f, key)) < 1e-3, (s.plate_displacement, key)
        assert np.max(np.abs(_lam(s, ALPHA) / _lam(f, ALPHA) - 1)) < 1e-3
    # μ = 0 solves the frictionless equations themselves: agreement to the solvers' tolerances
    s, f = stick_slip(0.0, D[:1])[0], frictionless[0]
    assert max(_rel(getattr(s, key), getattr(f, key)) for key in KEYS) < 1e-6
    assert np.max(np.abs(_lam(s, ALPHA) / _lam(f, ALPHA) - 1)) < 1e-6


def test_large_friction_is_no_slip(no_slip):
    for s, ref in zip(stick_slip(1e4), no_slip):
        assert s.regime == "stick" and s.front_radius == s.contact_radius
        for key in KEYS:
            assert _rel(getattr(s, key), ref[key]) < 1e-3, (s.plate_displacement, key)
        assert np.max(np.abs(_lam(s, ALPHA) / ref["lam"](ALPHA) - 1)) < 1e-3


def test_finite_friction_lies_between_the_limits(frictionless, no_slip):
    """μ = 0.1 slips (inwards, against the outward friction), so its plate force, contact
    and equator radii lie strictly between the frictionless and no-slip ones, its pressure
    between theirs (lower than frictionless)."""
    for s, f, n in zip(stick_slip(0.1), frictionless, no_slip):
        for key in ("plate_force", "contact_radius", "equator_radius"):
            assert getattr(f, key) < getattr(s, key) < n[key], key
        assert n["pressure"] < s.pressure < f.pressure


def test_the_sliding_front_starts_at_the_edge_and_moves_to_the_pole():
    """Kumar & DasGupta 2013: the front starts at the contact periphery and moves to the pole.
    Here the arriving material needs an outward shear, so the slip runs inwards; the shear is
    +μ p in the slip zone and within ±μ p in the stuck core.  In every regime the equator-cut
    plate force p π ρ_eq² − 2π ρ_eq t1 equals p π ρ_c² (the contact pressure is p on the flat
    plate, the friction is radial)."""
    mu = 0.1
    sols = StickSlipPlates(MAT, R, H, STRETCH, mu).curve(angle_max=0.1, n_steps=40)
    for s in sols:
        # the two terms of the cut (~1 kN) cancel to the force (mN near first touch)
        scale = s.pressure * np.pi * s.equator_radius ** 2
        assert abs(s.plate_force - s.pressure * np.pi * s.contact_radius ** 2) < 1e-10 * scale, s.regime
    regimes = [s.regime for s in sols]
    first_partial, first_slip = regimes.index("partial"), regimes.index("slip")
    assert set(regimes[:first_partial]) == {"stick"}
    assert set(regimes[first_partial:first_slip]) == {"partial"}
    assert set(regimes[first_slip:]) == {"slip"}
    ratio = np.array([s.front_radius / s.contact_radius for s in sols])
    assert np.all(ratio[:first_partial] == 1.0) and np.all(ratio[first_slip:] == 0.0)
    assert np.all(np.diff(ratio[first_partial - 1:first_slip + 1]) < 0)
    # onset and arrival at the pole (contact angles, rad) as reported, 3 digits
    assert sols[first_partial - 1].contact_angle == pytest.approx(0.03437, rel=1e-3)
    assert sols[first_slip].contact_angle == pytest.approx(0.07681, rel=1e-3)
    for s in sols:
        prof, bound = s.profile, mu * s.pressure
        tau = prof["shear_traction"]
        assert np.all(np.abs(tau) <= bound * (1 + 1e-9))
        contact = prof["alpha"] < s.contact_angle
        slipping = contact & (prof["rho"] > s.front_radius * (1 + 1e-9))
        if s.regime != "stick":
            assert np.allclose(tau[slipping], bound, rtol=1e-12)
        assert np.all(tau[~contact] == 0.0)


def _orders(values):
    d = np.abs(np.diff(np.asarray(values), axis=0))
    return d, np.log2(d[:-1] / d[1:])


def test_load_steps_converge_at_fourth_order():
    """The stick march integrates dρ_c/dα_c = R λ1e with a fourth-order multistep rule:
    observed order 4.59 (10 → 20 → 40 steps to 0.3 rad) at 2.13 cm, μ = 0.3 (all stuck)."""
    sols = [stick_slip(0.3, (0.0213,), n_steps=n, angle_max=0.3)[0] for n in (10, 20, 40)]
    for key in ("plate_force", "contact_radius"):
        diffs, order = _orders([getattr(s, key) for s in sols])
        assert order[0] > 3.5, (key, order)
        assert diffs[-1] / getattr(sols[-1], key) < 1e-6
    # the front of a partial-slip state (μ = 0.1, 1.5 mm) is the most sensitive output:
    # 2.7e-4 → 1.7e-6 relative changes (30 → 60 → 120 steps), order 7.3
    fronts = [stick_slip(0.1, (0.0015,), n_steps=n)[0].front_radius for n in (30, 60, 120)]
    assert all(f > 0 for f in fronts)
    diffs, order = _orders(fronts)
    assert np.all(order > 3.0), order
    assert diffs[-1] / fronts[-1] < 1e-5


def test_meridian_tolerance_converges():
    """The meridian ODEs (DOP853) at rtol 1e-8, 1e-9, 1e-10, compared at the same contact
    angles (a matched displacement carries its root find's 1e-11 m): the last partial-slip
    and the full-slip state of μ = 0.1 up to 0.1 rad.  Radii and pressure change by
    2e-11 then 4e-12 and less; the plate force, the small difference of two ~1 kN terms,
    by 1.8e-9 then 1.9e-10; the front radius by 1.6e-7 then 6.4e-8."""
    runs = [StickSlipPlates(MAT, R, H, STRETCH, 0.1, rtol=rtol).curve(angle_max=0.1, n_steps=20)
            for rtol in (1e-8, 1e-9, 1e-10)]
    for regime in ("partial", "slip"):
        a = max(s.contact_angle for s in runs[-1] if s.regime == regime)
        # a grid angle (the inserted regime changes move with rtol), so in every run
        sols = [next(s for s in run if s.contact_angle == a) for run in runs]
        assert all(s.regime == regime for s in sols)
        keys = ("contact_radius", "equator_radius", "pressure") + (("front_radius",) if regime == "partial" else ())
        for key in keys:
            v = np.array([getattr(s, key) for s in sols])
            diffs = np.abs(np.diff(v)) / abs(v[-1])
            assert diffs[1] < diffs[0] and diffs[1] < (1e-7 if key == "front_radius" else 1e-11), (regime, key, diffs)
        v = np.array([s.plate_force for s in sols])
        assert np.all(np.abs(np.diff(v)) / v[-1] < 2e-9), regime


@pytest.mark.parametrize("material, kw", [
    (make_material("neo_hookean", c10=0.9e6), {}),
    (make_material("neo_hookean", c10=0.9e6), {"gas": "constant"}),
    (MAT, {"gas": "adiabatic"}),
    (MAT, {"ambient": 101325.0}),
])
def test_materials_and_gases_lie_between_their_limits(material, kw):
    d = (0.0063,)
    f, s, n = (StickSlipPlates(material, R, H, STRETCH, mu, **kw).at(d, n_steps=24, angle_max=0.3)[0]
               for mu in (0.0, 0.3, np.inf))
    assert f.regime == "slip" and n.regime == "stick"
    assert f.plate_force < s.plate_force <= n.plate_force * (1 + 1e-9)
    assert f.contact_radius < s.contact_radius <= n.contact_radius * (1 + 1e-9)


def test_reversed_slip_is_refused():
    """μ = 0.2: all slipping from α_c = 0.35 rad, and from 0.526 rad material would slip
    outwards against its inward-slip friction (re-sticking, then reversal): not modelled."""
    with pytest.raises(RuntimeError, match="reversed slip is not modelled"):
        StickSlipPlates(MAT, R, H, STRETCH, 0.2).curve(angle_max=0.56, n_steps=40)


@pytest.mark.parametrize("mu", [-0.1, float("nan"), -np.inf])
def test_bad_friction_is_refused(mu):
    with pytest.raises(ValueError, match="friction coefficient must be a number >= 0"):
        StickSlipPlates(MAT, R, H, STRETCH, mu)


def test_bad_displacements_are_refused():
    prob = StickSlipPlates(MAT, R, H, STRETCH, 0.1)
    for d in ([0.0], [np.nan], [-0.01]):
        with pytest.raises(ValueError, match="plate displacements must be finite and > 0"):
            prob.at(d)
    with pytest.raises(ValueError, match="beyond the traced range"):
        prob.at([0.01], n_steps=10, angle_max=0.05)
