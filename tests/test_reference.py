"""The clamped-disk ODE reference: the same curve as the shooting-with-bisection solver it
replaced, clamped rims, failures that raise, and speed."""


import numpy as np
import pytest

from warpballoon.materials import MooneyRivlin, NeoHookean, Ogden
from warpballoon.reference import ClampedDisk
from warpballoon.reference import clamped_disk as cd

A, H = 0.075, 1.57e-3
NH = NeoHookean(115590.0)
MR = MooneyRivlin(115590.0, 10000.0)
OGDEN = Ogden((3.4e5, 650.0, -5.5e3), (1.3, 5.0, -2.0))
LAM = (1.001, 1.5, 1.6 + 2.9 / 11, 1.6 + 4 * 2.9 / 11, 4.5)

# Pressures (Pa) and pole heights (m) at the pole stretches LAM from the previous solver
# (shooting from the pole at fixed pressure, brentq on λ2(a) = 1 with xtol 1e-14, DOP853
# rtol 1e-10), and its pressure maximum (pole stretch, Pa).
OLD = {
    "nh": (NH, (4.122218893515957, 7953.897365661284, 8937.867467422962, 8951.449077281604, 7782.2907869589235),
           (0.0029370577910333606, 0.05990919098103636, 0.07610281798004652, 0.1021860952048806,
            0.14590415321594855), (2.1959446075152305, 9094.011951155057)),
    "mr": (MR, (4.479830850178789, 9449.369823476973, 11198.857887055201, 12470.80297506984, 13630.566760763882),
           (0.002937183580020189, 0.0614554808807057, 0.08003348039063711, 0.11609208629651493,
            0.2145860725347704), None),
    "ogden": (OGDEN, (4.0698618363436525, 8270.368401897613, 9038.864107056652, 8776.92632116474,
                      7373.322983580755),
              (0.002937354994726866, 0.060861661252275566, 0.07584718318270692, 0.09987029304984534,
               0.174775210875119), (2.016321513085586, 9076.91742431673)),
}


@pytest.mark.parametrize("key", list(OLD))
def test_same_curve_as_the_bisection_solver(key):
    material, p_old, h_old, top_old = OLD[key]
    disk = ClampedDisk(material, A, H)
    sols = disk.curve(LAM)
    assert np.allclose([s.pressure for s in sols], p_old, rtol=1e-6, atol=0)
    assert np.allclose([s.pole_height for s in sols], h_old, rtol=1e-6, atol=0)
    if top_old is None:
        with pytest.raises(ValueError, match="no pressure maximum below pole stretch 3"):
            disk.pressure_maximum()
    else:
        top = disk.pressure_maximum()
        assert abs(top.pressure / top_old[1] - 1.0) < 1e-6
        assert abs(top.pole_stretch - top_old[0]) < 1e-3  # flat maximum: λ0 is found to ~sqrt(rtol)


@pytest.mark.parametrize("material", [NH, MR, OGDEN], ids=["nh", "mr", "ogden"])
def test_rim_stays_clamped(material):
    """A shot from the pole at the reference pressure ends with λ2(a) = 1 (a pressure on a
    failure boundary of the shooting would fail here: the shot fails or misses the rim)."""
    disk = ClampedDisk(material, A, H)
    for lam in (1.01, 1.3, 2.0, 3.0, 4.5):
        s = disk.solve(lam)
        assert abs(disk._rim_mismatch(lam, disk.pressure_for_pole_stretch(lam))) < 1e-8
        assert s.stretch_hoop[-1] == pytest.approx(1.0, abs=1e-8)
        assert s.r[-1] == pytest.approx(A, rel=1e-8) and abs(s.z[-1]) < 1e-9 * A
        assert s.stretch_meridional[0] == pytest.approx(lam, rel=1e-9)
        assert s.z[0] == pytest.approx(s.pole_height, rel=1e-9)


def test_a_failed_shot_raises_instead_of_returning_a_sentinel():
    """The old _rim_mismatch returned -1.0 here, a sign change brentq could settle on."""
    disk = ClampedDisk(NH, A, H)
    with pytest.raises(cd.ShootingError, match=r"pole stretch 2.0.*p a/\(mu0 H\) = 5"):
        disk._rim_mismatch(2.0, 5.0)


def test_a_failed_integration_raises(monkeypatch):
    real = cd.solve_ivp

    def failing(*args, **kwargs):
        sol = real(*args, **kwargs)
        sol.status, sol.message = -1, "Required step size is less than spacing between numbers."
        return sol

    monkeypatch.setattr(cd, "solve_ivp", failing)
    cd._scaled_solution.cache_clear()
    disk = ClampedDisk(NH, A, H)
    with pytest.raises(cd.ShootingError, match="pole stretch 1.7"):
        disk.solve(1.7)
    with pytest.raises(cd.ShootingError):
        disk.pressure_for_pole_stretch(1.8)
    with pytest.raises(cd.ShootingError):
        disk.pressure_maximum()
    monkeypatch.undo()
    cd._scaled_solution.cache_clear()
    assert disk.solve(1.7).pressure > 0


def test_a_missed_rim_raises(monkeypatch):
    """λ2 never returning to 1 inside the span is an error, not the end of the span."""
    real = cd.solve_ivp
    monkeypatch.setattr(cd, "solve_ivp", lambda f, span, *a, **k: real(f, (span[0], 1e-3), *a, **k))
    cd._scaled_solution.cache_clear()
    with pytest.raises(cd.ShootingError, match="never returned to 1"):
        ClampedDisk(NH, A, H).solve(2.0)
    monkeypatch.undo()
    cd._scaled_solution.cache_clear()


def test_pole_stretch_must_exceed_one():
    with pytest.raises(ValueError, match="pole stretch"):
        ClampedDisk(NH, A, H).solve(1.0)


def test_neo_hookean_curves_scale_with_c10_h_over_a():
    a, b = ClampedDisk(NeoHookean(115590.0), A, H), ClampedDisk(NeoHookean(105010.0), 2 * A, 3 * H)
    for lam in (1.2, 2.5):
        sa, sb = a.solve(lam), b.solve(lam)
        assert sb.pressure / sa.pressure == pytest.approx(105010.0 / 115590.0 * 3 / 2, rel=1e-12)
        assert sb.pole_height == pytest.approx(2 * sa.pole_height, rel=1e-12)
        assert sb.volume == pytest.approx(8 * sa.volume, rel=1e-12)


def test_look_ups_by_pressure_and_pole_height():
    disk = ClampedDisk(NH, A, H)
    top = disk.pressure_maximum()
    s = disk.at_pressure(0.8 * top.pressure)
    assert s.pressure == pytest.approx(0.8 * top.pressure, rel=1e-9) and s.pole_stretch < top.pole_stretch
    s = disk.at_pressure(0.8 * top.pressure, before_maximum=False)
    assert s.pressure == pytest.approx(0.8 * top.pressure, rel=1e-9) and s.pole_stretch > top.pole_stretch
    assert disk.at_pole_height(0.05).pole_height == pytest.approx(0.05, rel=1e-9)


def test_reference_curve_reports_progress_from_an_empty_cache():
    """The demo's reference (pressure maximum and 35 points) from an empty cache, with a
    progress callback per point (its speed is measured in the closing notes, not here)."""
    cd._scaled_solution.cache_clear()
    disk = ClampedDisk(OGDEN, A, H)
    top = disk.pressure_maximum(4.5)
    calls = []
    disk.curve(np.linspace(1.001, 4.5, 35), callback=lambda: calls.append(1))
    assert len(calls) == 35 and top.pressure > 0


@pytest.mark.parametrize("mu, alpha", [((2.0,), (2.0,)), ((1.8, -0.2), (2.0, -2.0)),
                                       ((0.6, 0.003, -0.01), (1.3, 5.0, -2.0))])
def test_scalar_derivatives_are_the_energy_derivatives(mu, alpha, rng):
    """The plain-float derivatives the meridian ODEs use (plates, clamped disk) against
    the numpy formulas of W̃₁, W̃₂, W̃₁₁, W̃₁₂, from compression to large stretch."""
    from warpballoon.reference.ogden import MembraneEnergy

    w = MembraneEnergy(mu, alpha)
    d = w.scalar_derivatives()
    for l1, l2 in rng.uniform(0.5, 6.0, (50, 2)):
        fast = d(float(l1), float(l2))
        slow = (w.w1(l1, l2), w.w2(l1, l2), w.w11(l1, l2), w.w12(l1, l2))
        for f, s in zip(fast, slow):
            assert f == pytest.approx(float(s), rel=1e-12, abs=1e-14 * max(abs(v) for v in slow))


def test_a_shot_gone_astray_reads_as_nan():
    """The plain-float right-hand sides return NaN (as numpy did) for a negative stretch
    or radius instead of complex numbers or exceptions escaping the integrator."""
    from warpballoon.reference import PlatesProblem
    from warpballoon.reference.ogden import MembraneEnergy

    d = MembraneEnergy((0.6, 0.003, -0.01), (1.3, 5.0, -2.0)).scalar_derivatives()
    assert all(np.isnan(v) for v in d(-0.5, 1.2)) and all(np.isnan(v) for v in d(1.2, 0.0))
    prob = PlatesProblem(Ogden([0.6e6, 0.003e6, -0.01e6], [1.3, 5.0, -2.0]), 0.05, 3e-4, 2.0)
    for y in ([-0.1, 1.5, 0.2, 0.0, 0.0], [0.5, 1e308, 0.2, 0.0, 0.0], [0.0, 1.5, 0.2, 0.0, 0.0]):
        out = prob._free_rhs(0.3, np.array(y), 1.0)
        assert all(isinstance(v, float) for v in out) and np.isnan(out).any(), y
    assert np.isnan(prob._contact_rhs(0.3, np.array([-0.1, 1.5]))).any()
