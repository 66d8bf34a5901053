"""Contact and friction energy, tension-field law and gas law: gradients, history, errors."""

import numpy as np
import pytest
import warp as wp

from warpballoon.colliders import Plane, WrinkledLumen
from warpballoon.contact import ContactTerm, initial_penetration
from warpballoon.loads import AmbientGas, GasLaw
from warpballoon.materials import MooneyRivlin, NeoHookean, make_material
from warpballoon.membrane import MembraneTerm
from warpballoon.mesh import Mesh, cylinder, disk
from warpballoon.model import Control, Model


class Held:
    """A term with its history and a fixed Control, as a load stepper carries them."""

    def __init__(self, term, load=0.0):
        self.term, self.control = term, Control(load=load)
        self.history = term.initial_history(None, self.control)

    def commit(self, x):
        self.history, change = self.term.commit(x, self.control, self.history)
        return change

    @property
    def status(self):
        return self.history.status

    def hessian_blocks(self, xw):
        return self.term.hessian_blocks(xw, self.control, self.history)


def _energy_forces(term, x):
    """Energy and forces of a bare term (no history) or of a :class:`Held` one."""
    held = term if isinstance(term, Held) else Held(term)
    f = wp.zeros(len(x), dtype=wp.vec3d)
    e = wp.zeros(1, dtype=wp.float64)
    held.term.add_forces(wp.array(x, dtype=wp.vec3d), f, e, held.control, held.history)
    return float(e.numpy()[0]), f.numpy()


def _fd_check(term, x, nodes, h):
    _, f = _energy_forces(term, x)
    worst = 0.0
    for i in nodes:
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += h
            xm[i, c] -= h
            g = (_energy_forces(term, xp)[0] - _energy_forces(term, xm)[0]) / (2 * h)
            worst = max(worst, abs(-g - f[i, c]) / max(np.abs(f).max(), 1e-300))
    return worst


@pytest.mark.parametrize("friction", [0.0, 0.4, np.inf])
def test_contact_forces_are_the_energy_gradient(rng, friction):
    """Against a curved collider (the wrinkled lumen), in stick and in slip."""
    m = cylinder(1.0e-3, 0.4e-3, 24, 3, "full")
    lumen = WrinkledLumen(1.111e-3, 0.2e-3, 12)
    x = m.vertices * 1.12 + rng.normal(scale=2e-5, size=m.vertices.shape)
    term = Held(ContactTerm(m, lumen, friction=friction, stiffness=50.0))
    d, _ = lumen.query(x)
    assert (d < 0).sum() > 5 and (d > 0).sum() > 5
    term.commit(x)  # anchors where the nodes touch now
    x2 = x + rng.normal(scale=3e-5, size=x.shape)
    if friction > 0:
        assert term.status.max() >= 1
    err = _fd_check(term, x2, np.flatnonzero(d < 0)[:12], 1e-9)
    assert err < 1e-6


def test_friction_sticks_then_slips():
    """One node pressed on a plane and dragged sideways: force κ k·u until μ Fn, then μ Fn
    (κ the tangential penalty)."""
    m = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]))
    plane = Plane((0, 0, 0.0), (0, 0, 1.0), motion=None)
    term = Held(ContactTerm(m, plane, friction=0.5, stiffness=100.0, nodes=[0], tangential_penalty=0.2))
    kt = 0.2 * 100.0
    x = m.vertices.copy()
    x[0, 2] = -0.01  # normal force 1 N
    term.commit(x)
    assert term.status[0] == 1
    small = x.copy()
    small[0, 0] = 0.002
    ft = -_energy_forces(term, small)[1][0, 0]
    assert ft == pytest.approx(kt * 0.002)
    far = x.copy()
    far[0, 0] = 2.0 * 0.5 / kt  # twice the stick window μ Fn / (κ k)
    ft = -_energy_forces(term, far)[1][0, 0]
    assert ft == pytest.approx(0.5 * 1.0)
    term.commit(far)
    assert term.status[0] == 2
    anchor = term.history.anchor[0]
    assert anchor[0] == pytest.approx(far[0, 0] - 0.5 / kt)


def test_tangential_penalty_is_checked():
    m = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]))
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="tangential_penalty"):
            ContactTerm(m, Plane((0, 0, 0.0), (0, 0, 1.0)), friction=0.3, tangential_penalty=bad)


@pytest.mark.parametrize("friction", [0.0, 0.4, np.inf])
def test_contact_hessian_matches_finite_differences_of_the_forces(rng, friction):
    """Normal part, stick and slip (away from the stick–slip kink)."""
    m = cylinder(1.0e-3, 0.4e-3, 24, 3, "full")
    lumen = WrinkledLumen(1.111e-3, 0.2e-3, 12)
    x = m.vertices * 1.12 + rng.normal(scale=2e-5, size=m.vertices.shape)
    term = Held(ContactTerm(m, lumen, friction=friction, stiffness=5e4))
    term.commit(x)
    x2 = x + rng.normal(scale=3e-6, size=x.shape)
    if np.isfinite(friction) and friction > 0:
        term.commit(x + rng.normal(scale=1e-6, size=x.shape))  # lagged normal forces, some nodes slip
        assert (term.status == 2).any() or (term.status == 1).any()
    blocks, nodes = term.hessian_blocks(wp.array(x2, dtype=wp.vec3d))
    d, _ = lumen.query(x2)
    worst = 0.0
    for j in np.flatnonzero(d < 0)[:10]:
        i = nodes[j, 0]
        for c in range(3):
            h = 1e-12
            xp, xm = x2.copy(), x2.copy()
            xp[i, c] += h
            xm[i, c] -= h
            col = -(_energy_forces(term, xp)[1][i] - _energy_forces(term, xm)[1][i]) / (2 * h)
            worst = max(worst, np.abs(col - blocks[j][:, c]).max() / np.abs(blocks[j]).max())
    assert worst < 1e-4


def test_hessian_takes_a_branch_on_the_stick_slip_kink():
    """After a commit a slipping node sits exactly on the kink κ k·m = cap (its anchor is
    moved there).  A central difference would average the two branches (κ k/2 along the
    slip); the Hessian must take one (κ k or 0), or Newton converges only linearly."""
    m = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]) * 6e-3, np.array([[0, 1, 2]]))
    term = Held(ContactTerm(m, Plane((0, 0, 0.0), (0, 0, 1.0), motion=None), friction=0.1, stiffness=8e4, nodes=[0]))
    kt = term.term.tangential_penalty * 8e4
    x = m.vertices.copy()
    x[0, 2] = -7e-6
    term.commit(x)
    x[0, 0] = 2.0 * 0.1 * 8e4 * 7e-6 / kt  # twice the stick window
    term.commit(x)
    assert term.status[0] == 2
    k_tt = term.hessian_blocks(wp.array(x, dtype=wp.vec3d))[0][0][0, 0]
    assert min(abs(k_tt - kt), abs(k_tt)) < 1e-6 * kt


@pytest.mark.parametrize("material", [NeoHookean(0.3e6), MooneyRivlin(0.9e6, 0.1e6),
                                      make_material("ogden", mu=(0.291e6, 3.4e3, 2.01e-5, -1.15e4),
                                                    alpha=(2.17, 9.06, 34.3, -5.4))])
def test_tension_field_gradient_in_taut_wrinkled_and_slack_states(rng, material):
    m = disk(0.01, 4, "full")
    term = MembraneTerm(m, material, 1e-4, tension_field=True)
    x = m.vertices.copy()
    # stretch along x, squeeze along y: wrinkled triangles; plus random noise
    x[:, 0] *= 1.6
    x[:, 1] *= 0.55
    x[:, 2] += rng.normal(scale=3e-4, size=len(x))
    err = _fd_check(term, x, range(0, len(x), 3), 1e-9)
    assert err < 1e-6
    # all compressed: slack, no energy and no force
    e, f = _energy_forces(term, m.vertices * 0.8)
    assert e == 0.0 and np.abs(f).max() == 0.0
    # biaxial tension: the relaxed law is the plain one
    plain = MembraneTerm(m, material, 1e-4)
    xs = m.vertices * 1.3 + rng.normal(scale=1e-5, size=m.vertices.shape)
    assert np.allclose(_energy_forces(term, xs)[1], _energy_forces(plain, xs)[1], rtol=0, atol=1e-12)


def test_gas_law():
    law = GasLaw("adiabatic", 1.4)
    with pytest.raises(ValueError, match="charge"):
        law.pressure(1.0)
    gas = law.charge(1e5, 2e-3)
    with pytest.raises(ValueError, match="charge"):  # a charged copy: the law is left alone
        law.pressure(1.0)
    assert gas.pressure(1e-3) == pytest.approx(1e5 * 2 ** 1.4)
    assert gas.volume_at(gas.pressure(1.3e-3)) == pytest.approx(1.3e-3)
    h = 1e-3
    fd = (gas.volume_at(1e5 + h) - gas.volume_at(1e5 - h)) / (2 * h)
    assert gas.dvolume_dp(1e5) == pytest.approx(fd, rel=1e-8)
    with pytest.raises(ValueError, match="gamma"):
        GasLaw("adiabatic", 0.9)


@pytest.mark.parametrize("gas", [GasLaw("isothermal"), GasLaw("adiabatic", 1.4),
                                 AmbientGas("isothermal", ambient=101325.0), AmbientGas("adiabatic", 1.4, 101325.0)])
def test_gas_potential_is_minus_the_work_of_the_pressure(gas):
    """dΦ/dV = −p(V) (central differences): the Newton line search under gas control
    descends E + Φ(V), so Φ must be the potential of exactly this law."""
    gas = gas.charge(2e4, 3e-3)
    for v in (1e-3, 3e-3, 7e-3):
        h = 1e-6 * v
        fd = (gas.potential(v + h) - gas.potential(v - h)) / (2 * h)
        assert fd == pytest.approx(-gas.pressure(v), rel=1e-7)
    with pytest.raises(ValueError, match="isothermal"):
        GasLaw("polytropic")


def test_contact_input_errors():
    m = disk(0.01, 3, "full")
    plane = Plane((0, 0, 0.001), (0, 0, -1.0))
    with pytest.raises(ValueError, match=">= 0"):
        ContactTerm(m, plane, friction=-0.1)
    term = ContactTerm(m, plane)
    with pytest.raises(ValueError, match="penetration must be positive"):
        term.calibrated(m.vertices, 1e3, 0.0)
    model = Model(m, [MembraneTerm(m, NeoHookean(1e5), 1e-4), term])
    st = model.initial_state()
    st.x[:, 2] = 0.002  # every node above the plate at z = 1 mm, i.e. inside it
    with pytest.raises(ValueError, match="start inside the plane"):
        initial_penetration(model, st)


def test_compliant_wall_forces_are_the_energy_gradient(rng):
    """A tabulated wall law on the radially measured lumen: the nodal forces are the
    gradient of area × Ψ(δ), also where δ passes table samples and beyond the last."""
    from warpballoon.contact import WallLaw

    law = WallLaw(2e-6, np.concatenate([[0.0], np.cumsum(rng.uniform(1e3, 5e3, 40))]))
    samples = np.arange(len(law.pressure)) * law.step
    assert np.allclose(law.pressure_at(samples), law.pressure, rtol=1e-12)
    m = cylinder(1.0e-3, 0.4e-3, 24, 3, "full")
    lumen = WrinkledLumen(1.111e-3, 0.1e-3, 12, distance="radial")
    x = m.vertices * 1.06 + rng.normal(scale=2e-5, size=m.vertices.shape)
    term = ContactTerm(m, lumen, wall=law)
    d, _ = lumen.query(x)
    assert (d < 0).sum() > 5 and (d < -80e-6).sum() > 0  # some beyond the table's end
    err = _fd_check(term, x, np.flatnonzero(d < 0)[:12], 1e-10)
    assert err < 1e-6
    with pytest.raises(ValueError, match="frictionless"):
        ContactTerm(m, lumen, friction=0.2, wall=law)
    with pytest.raises(ValueError, match="start at 0"):
        WallLaw(1e-6, [1.0, 2.0])


def test_radial_lumen_distance_is_the_radial_gap(rng):
    lumen = WrinkledLumen(1.111e-3, 0.1e-3, 8, distance="radial")
    p = np.column_stack([rng.uniform(-1.5e-3, 1.5e-3, (500, 2)), rng.uniform(-1, 1, 500) * 1e-3])
    d, n = lumen.query(p)
    theta = np.arctan2(p[:, 1], p[:, 0])
    assert np.allclose(d, 1.111e-3 + 0.1e-3 * np.cos(8 * theta) - np.hypot(p[:, 0], p[:, 1]), rtol=0, atol=1e-15)
    h = 1e-9
    for c in range(2):
        dp = np.zeros(3)
        dp[c] = h
        fd = (lumen.query(p + dp)[0] - lumen.query(p - dp)[0]) / (2 * h)
        assert np.allclose(n[:, c], fd, atol=1e-5)


def _penetrating_cases(rng, m=400):
    """(name, collider, points with d < 0, length scale) for every collider kind."""
    import trimesh

    from warpballoon.colliders import Cylinder, TriangleMesh

    cases = []
    plane = Plane((1e-4, 0, 0), (0.2, -0.3, 1.0), motion=lambda load: np.array([0.0, 0.0, load]))
    cases.append(("plane", plane, rng.uniform(-1e-3, 1e-3, (4 * m, 3)), 1e-3))
    r = 1.3e-3
    box = rng.uniform(-2e-3, 2e-3, (4 * m, 3))
    for side in ("inside", "outside"):
        cyl = Cylinder(r, axis=(0.3, 0.2, 1.0), side=side)
        p = box[np.abs(np.linalg.norm(box - np.outer(box @ cyl.params.axis, cyl.params.axis), axis=1) - r) < 0.3 * r]
        cases.append((f"cylinder-{side}", cyl, p, r))  # off the axis, where ∇²d is singular
    s = rng.uniform(-np.pi, np.pi, 4 * m)
    for name, lumen in [("lumen", WrinkledLumen(1.111e-3, 0.2e-3, 12)),
                        ("lumen-radial", WrinkledLumen(1.111e-3, 0.1e-3, 12, distance="radial"))]:
        rad = 1.111e-3 + lumen.amplitude * np.cos(12 * s) + rng.uniform(-2e-5, 8e-5, len(s))
        cases.append((name, lumen, np.stack([rad * np.cos(s), rad * np.sin(s), rng.uniform(-1e-3, 1e-3, len(s))], -1),
                      1.111e-3))
    ico = trimesh.creation.icosphere(subdivisions=2, radius=1e-3)
    star = TriangleMesh(ico.vertices * rng.uniform(0.75, 1.25, (len(ico.vertices), 1)), ico.faces)  # non-convex
    cases.append(("mesh", star, rng.uniform(-1.1e-3, 1.1e-3, (4 * m, 3)), 1e-3))
    out = []
    for name, col, p, length in cases:
        d, _ = col.query(p)
        p = p[(d < -1e-3 * length) & (d > -0.3 * length)][:m]
        p = p[:len(p) - len(p) % 3]
        assert len(p) > m // 2, name
        out.append((name, col, p, length))
    return out


@pytest.mark.parametrize("wall", [False, True])
def test_closed_form_contact_hessian_matches_finite_differences_of_the_gradient(rng, wall):
    """The closed-form nodal Hessian k (n nᵀ + d ∇n) (penalty) or k (q' n nᵀ − q ∇n) (wall
    law) against Richardson central differences of the exact gradient, at random
    penetrating points of every collider kind.  Left out: points whose stencil crosses a
    wall-table sample (q' jumps there), and the rare ones whose stencil straddles a kink of
    d (medial axis, mesh region boundary), seen as the two step sizes disagreeing."""
    from warpballoon.contact import WallLaw

    law = WallLaw(7e-6, np.concatenate([[0.0], np.cumsum(rng.uniform(1e3, 5e3, 12))])) if wall else None
    for name, col, p, length in _penetrating_cases(rng):
        m = len(p)
        mesh = Mesh(p, np.arange(m).reshape(-1, 3))  # only the nodes (and, for the wall, their areas) matter
        term = Held(ContactTerm(mesh, col, stiffness=rng.uniform(1e3, 1e5, m), wall=law))
        blocks, nodes = term.hessian_blocks(wp.array(p, dtype=wp.vec3d))
        assert np.array_equal(nodes[:, 0], np.arange(m))
        d, n = col.query(p)
        h = 1e-3 * np.minimum(-d, 0.1 * length)
        keep = np.ones(m, bool)
        if wall:
            frac = -d / law.step
            keep = np.abs(frac - np.round(frac)) * law.step > 4 * h * np.linalg.norm(n, axis=1)
        grad = lambda x: -_energy_forces(term, x)[1]

        def central(hh):
            return np.stack([(grad(p + hh[:, None] * e) - grad(p - hh[:, None] * e)) / (2 * hh[:, None])
                             for e in np.eye(3)], 2)

        coarse, fine = central(h), central(h / 2)
        fd = (4 * fine - coarse) / 3
        scale = np.abs(blocks).max((1, 2))
        smooth = keep & (np.abs(fine - fd).max((1, 2)) / scale < 1e-4)
        err = np.abs(blocks - fd).max((1, 2)) / scale
        assert smooth.sum() > 0.95 * keep.sum() and keep.mean() > 0.5, name
        assert err[smooth].max() < 1e-6, (name, err[smooth].max())
        # the curvature term ∇n is exercised: the part across n vanishes only for the plane
        u = n / np.linalg.norm(n, axis=1, keepdims=True)
        proj = np.eye(3) - np.einsum("ir,ic->irc", u, u)
        across = np.abs(proj @ blocks @ proj).max((1, 2)) / scale
        assert (across.max() < 1e-12) if name == "plane" else (across.max() > 1e-2), name


def test_contact_nodes_must_be_distinct_nodes_of_the_mesh():
    m = disk(0.01, 3, "full")
    plane = Plane((0, 0, 0.001), (0, 0, -1.0))
    for bad in ([0, 0], [m.n_nodes], [-1]):
        with pytest.raises(ValueError, match="distinct nodes"):
            ContactTerm(m, plane, nodes=bad)


@pytest.mark.parametrize("wall", [False, True])
def test_penalty_scale_scales_the_rigid_penalty_only(rng, wall):
    """Control.penalty_scale s multiplies energy, forces and Hessian of a rigid collider's
    penalty by s (the stepper's soft first-contact pass); a compliant wall is physics and
    does not follow it."""
    from warpballoon.contact import WallLaw

    law = WallLaw(7e-6, np.concatenate([[0.0], np.cumsum(rng.uniform(1e3, 5e3, 12))])) if wall else None
    name, col, p, length = _penetrating_cases(rng)[0]
    mesh = Mesh(p, np.arange(len(p)).reshape(-1, 3))
    plain = Held(ContactTerm(mesh, col, stiffness=rng.uniform(1e3, 1e5, len(p)), wall=law))
    soft = Held(plain.term)
    soft.control = Control(penalty_scale=0.01)
    e1, f1 = _energy_forces(plain, p)
    es, fs = _energy_forces(soft, p)
    xw = wp.array(p, dtype=wp.vec3d)
    h1, hs = plain.hessian_blocks(xw)[0], soft.hessian_blocks(xw)[0]
    s = 1.0 if wall else 0.01
    assert e1 > 0 and es == pytest.approx(s * e1, rel=1e-12)
    assert np.allclose(fs, s * f1, rtol=1e-12, atol=0) and np.allclose(hs, s * h1, rtol=1e-12, atol=0)


def test_touchdown_prediction_extrapolates_the_root_of_the_gap():
    """A membrane leaving a plane tangentially has the gap g = C (r − a)² beyond the
    contact edge a.  With the edge advancing steadily, a(λ) = a0 + v λ, √g is linear in λ:
    the correction gives the nodes that the secant guess (which extrapolates g) puts into
    contact too early their exact gaps, and the nodes the edge will pass the penetration
    of the last step's new contacts; the other nodes keep the secant."""
    r = np.linspace(0.0, 1.0, 41)
    c, a0, v, depth = 2.0, 0.2, 0.1, 1e-5

    def positions(lam):
        a = a0 + v * lam
        gap = np.where(r > a, c * (r - a) ** 2, -depth)
        return np.stack([r, np.zeros_like(r), gap], 1)

    mesh = Mesh(positions(0.0), np.arange(39).reshape(-1, 3))
    term = ContactTerm(mesh, Plane((0, 0, 0.0), (0, 0, 1.0), motion=None))
    before, last = positions(0.0), positions(1.0)
    guess = last + 1.5 * (last - before)  # the secant to λ = 2.5
    nodes, dx = term.correct_prediction(before, 0.0, last, 1.0, guess, 2.5)
    fixed = guess.copy()
    fixed[nodes] += dx
    exact = positions(2.5)[:, 2]
    edge = a0 + 2.5 * v
    free = r > edge + 1e-9
    early = free & (guess[:, 2] < 0)
    assert early.sum() >= 3  # the ring the secant puts into contact too early
    assert np.allclose(fixed[early, 2], exact[early], rtol=1e-9, atol=1e-15)
    assert np.array_equal(fixed[free & ~early], guess[free & ~early])
    passed = (r <= edge) & (r > a0 + v)  # touching during the step
    assert np.allclose(fixed[passed, 2], -depth)
    held = r <= a0 + v  # in contact at the last state: the secant stays
    assert np.array_equal(fixed[held], guess[held])
    assert np.all(dx[:, :2] == 0)  # along the plane's normal


@pytest.mark.parametrize("case", ["friction", "wall"])
def test_contact_on_a_second_body_is_the_first_body_result_shifted(rng, case):
    """A contact term built with ``first_node`` (its mesh the Model's second body) gives
    the gaps, forces, Hessian blocks, history, calibration and predictor corrections of
    the same term on the mesh alone, on node numbers shifted by the first body's nodes."""
    from warpballoon.contact import WallLaw
    from warpballoon.model import Body

    other = disk(0.02, 3, "full")           # the first body: not in contact, nodes 0 … k − 1
    m = cylinder(1.0e-3, 0.4e-3, 24, 3, "full")
    lumen = WrinkledLumen(1.111e-3, 0.2e-3, 12)
    k = other.n_nodes
    subset = np.arange(0, m.n_nodes, 2)
    law = WallLaw(7e-6, np.concatenate([[0.0], np.cumsum(rng.uniform(1e3, 5e3, 12))])) if case == "wall" else None
    kw = dict(friction=0.0 if law else 0.4, nodes=subset, wall=law)
    alone = ContactTerm(m, lumen, **kw)
    shifted = ContactTerm(m, lumen, first_node=k, **kw)
    x = m.vertices * 1.12 + rng.normal(scale=2e-5, size=m.vertices.shape)
    xx = np.concatenate([other.vertices - [0, 0, 1.0], x])    # the Model's positions
    if law is None:
        before = alone.k_np.copy()
        alone_k, shifted_k = alone.calibrated(x, 1e4, 1e-5).k_np, shifted.calibrated(xx, 1e4, 1e-5).k_np
        assert np.array_equal(alone_k, shifted_k) and not np.array_equal(alone_k, before)
        assert np.array_equal(alone.k_np, before)  # a calibrated copy: the built term is left alone
    assert np.array_equal(shifted.nodes_np, subset + k) and np.array_equal(shifted.contact_nodes, subset + k)
    assert np.array_equal(shifted.force_nodes, subset + k)
    for a, b in zip(alone.gaps(x), shifted.gaps(xx)):
        assert np.array_equal(a, b)
    nodes, g = shifted.node_gaps(xx)
    assert np.array_equal(nodes, alone.node_gaps(x)[0] + k) and np.array_equal(g, alone.node_gaps(x)[1])
    assert (g < 0).sum() > 3
    assert shifted.penalty_contacts(xx, 0.0) == alone.penalty_contacts(x, 0.0)

    one = Model(m, [alone])
    two = Model([Body("other", other), Body("balloon", m)], [shifted])
    c = Control()
    h1 = {alone.name: alone.initial_history(x, c)}
    h2 = {shifted.name: shifted.initial_history(xx, c)}
    x2 = x + rng.normal(scale=3e-6, size=x.shape)
    xx2 = np.concatenate([xx[:k], x2])
    for _ in range(2):  # anchors, then the lagged normal forces (and nodal areas of a wall)
        h1, ch1 = one.commit(x2, c, h1)
        h2, ch2 = two.commit(xx2, c, h2)
        assert ch1 == ch2
    for name in ("k", "anchored", "anchor", "anchor_n", "normal_force", "status", "previous"):
        assert np.array_equal(getattr(h1[alone.name], name), getattr(h2[shifted.name], name)), name
    if law is None:
        assert (h1[alone.name].status > 0).any()
    e1, f1 = one.energy_forces(x2, c, h1, project=False)
    e2, f2 = two.energy_forces(xx2, c, h2, project=False)
    assert e1 > 0 and e1 == e2
    assert np.array_equal(f2[k:], f1) and not f2[:k].any()
    assert np.array_equal(shifted.nodal_forces(xx2, c, h2[shifted.name]), alone.nodal_forces(x2, c, h1[alone.name]))
    b1, n1 = alone.hessian_blocks(one.to_device(x2), c, h1[alone.name])
    b2, n2 = shifted.hessian_blocks(two.to_device(xx2), c, h2[shifted.name])
    assert np.array_equal(b1, b2) and np.array_equal(n2, n1 + k)
    fix1 = alone.correct_prediction(x * 0.99, 0.0, x, 1.0, x * 1.01, 2.0)
    fix2 = shifted.correct_prediction(np.concatenate([xx[:k], x * 0.99]), 0.0, xx, 1.0,
                                      np.concatenate([xx[:k], x * 1.01]), 2.0)
    assert (fix1 is None) == (fix2 is None)
    if fix1 is not None:
        assert np.array_equal(fix2[0], fix1[0] + k) and np.array_equal(fix2[1], fix1[1])
    st = two.initial_state()
    st.x[:] = xx2
    nodes, g = shifted.node_gaps(xx2)
    with pytest.raises(ValueError, match=f"start inside .* node {nodes[np.argmin(g)]},"):
        initial_penetration(two, st)
