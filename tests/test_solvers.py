"""Solver core: linear solvers, the Model/State/Control split, Newton robustness, records."""

import numpy as np
import pytest
import scipy.sparse as sp
import warp as wp

from warpballoon import linalg
from warpballoon.colliders import Plane
from warpballoon.contact import ContactTerm
from warpballoon.loads import PressureTerm
from warpballoon.materials import MooneyRivlin, NeoHookean
from warpballoon.membrane import MembraneTerm
from warpballoon.mesh import sphere
from warpballoon.model import Body, BoundaryConditions, Control, Model
from warpballoon.scene import resolve
from warpballoon.scenes import balloon_between_plates as plates
from warpballoon.setups import sphere_model
from warpballoon.solvers import loadstep
from warpballoon.solvers.loadstep import continuation
from warpballoon.solvers.newton import newton_solve


def _indefinite(rng, n=300):
    a = sp.random(n, n, density=0.02, random_state=np.random.RandomState(3))
    a = a + a.T + sp.diags(rng.uniform(-1.0, 4.0, n))  # symmetric, some negative pivots
    return sp.csr_matrix(a)


@pytest.mark.parametrize("name", linalg.available())
def test_linear_solvers_solve_symmetric_indefinite_and_bordered_systems(name, rng):
    a = _indefinite(rng)
    solver = linalg.make_solver(name)
    solver.factorize(sp.triu(a, format="csr"))  # a symmetric matrix is given by its upper triangle
    b = rng.normal(size=a.shape[0])
    assert np.linalg.norm(a @ solver.solve(b) - b) < 1e-10 * np.linalg.norm(b)
    border, g, c = rng.normal(size=a.shape[0]), -0.3, 0.7
    dq, dp = linalg.solve_bordered(solver, border, g, b, c)
    full = sp.bmat([[a, -sp.csr_matrix(border[:, None])], [-sp.csr_matrix(border[None, :]), [[g]]]])
    x = np.append(dq, dp)
    assert np.linalg.norm(full @ x - np.append(b, c)) < 1e-10 * np.linalg.norm(np.append(b, c))


def test_pardiso_keeps_one_analysis_while_entries_vanish(rng):
    """scipy drops entries that are exactly zero (a contact node off the wall): a matrix on
    a sub-pattern reuses the analysis; a new entry triggers one more on the union."""
    if "pardiso" not in linalg.available():
        pytest.skip("MKL PARDISO is not installed here")
    a = _indefinite(rng)
    solver = linalg.make_solver("pardiso")
    solver.factorize(sp.triu(a, format="csr"))
    sub = a.tolil()
    sub[5, 7] = sub[7, 5] = 0.0
    sub = sp.csr_matrix(sub)
    sub.eliminate_zeros()
    solver.factorize(sp.triu(sub, format="csr"))
    b = rng.normal(size=a.shape[0])
    assert solver.analyses == 1
    assert np.linalg.norm(sub @ solver.solve(b) - b) < 1e-10 * np.linalg.norm(b)
    more = sub.tolil()
    more[0, a.shape[0] - 1] = more[a.shape[0] - 1, 0] = 0.01
    solver.factorize(sp.triu(more, format="csr"))
    assert solver.analyses == 2
    assert np.linalg.norm(more @ solver.solve(b) - b) < 1e-10 * np.linalg.norm(b)


def test_auto_falls_back_when_pardiso_is_missing(monkeypatch):
    class Missing:
        def __init__(self):
            raise ImportError("no MKL here")

    monkeypatch.setitem(linalg.SOLVERS, "pardiso", Missing)
    assert linalg.make_solver("auto").name == "superlu"
    assert linalg.available() == ["superlu"]
    with pytest.raises(ValueError, match="not available"):
        linalg.make_solver("pardiso")
    with pytest.raises(ValueError, match="unknown linear solver"):
        linalg.make_solver("umfpak")


def test_a_pardiso_that_cannot_load_mkl_falls_back_quietly(monkeypatch):
    """pypardiso installed but MKL not loadable: SuperLU, and no 'Exception ignored in
    PardisoSolver.__del__' from the half-built solver (seen in a venv made with
    --system-site-packages, whose MKL sits under sys.base_prefix)."""
    import gc
    import sys

    import pypardiso

    def broken(*args, **kwargs):
        raise OSError("libmkl_rt not found")

    seen = []
    monkeypatch.setattr(pypardiso, "PyPardisoSolver", broken)
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    assert linalg.make_solver("auto").name == "superlu"
    gc.collect()
    assert seen == []


@pytest.mark.parametrize("sets", [{"material": "neo_hookean", "stretch": 1.5},
                                  {"material": "mooney_rivlin", "stretch": 1.5}, {"n": 120}],
                         ids=["neo_hookean_1.5", "mooney_rivlin_1.5", "n120"])
def test_plates_preinflation_converges(sets):
    """These failed in step 0 ("6 cutbacks"): the Levenberg–Marquardt shift was
    proportional to each diagonal entry, and the nodes held only by slack or wrinkled
    tension-field elements (diagonal ≈ 0) were left undamped."""
    p = resolve(plates.PARAMETERS, sets)
    record = {}
    mat, model, st = plates.preinflate(p, record)
    assert st.volume == pytest.approx(model.initial_state().volume * p["stretch"] ** 3, rel=1e-7)
    assert record["cutbacks"] == 0 and record["symbolic_analyses"] == 1


def test_first_tension_field_step_from_the_stress_free_sphere():
    model = sphere_model(0.05, 3e-4, NeoHookean(1e6), 40, tension_field=True, pole_grading=0.4)
    st = model.initial_state()
    new, ok = newton_solve(model, st, Control(volume=st.volume * 1.0625 ** 3))
    assert ok and new.iterations < 20


def _two_spheres():
    """Two octant balloons, the second shifted, as two bodies of one Model."""
    mat = MooneyRivlin(0.9e6, 0.1e6)
    a, b = sphere(0.05, 4, 1), sphere(0.03, 3, 1)
    b.vertices[:] += [0.2, 0.0, 0.0]
    n_a = a.n_nodes
    terms = [MembraneTerm(a, mat, 3e-4), MembraneTerm(b, mat, 2e-4, first_node=n_a, name="membrane_b")]
    bodies = [Body("a", a, mat, 3e-4), Body("b", b, mat, 2e-4)]
    return Model(bodies, terms, pressure=PressureTerm(a, "closed")), a, b, mat


def test_a_model_of_two_bodies_is_the_sum_of_its_parts(rng):
    model, a, b, mat = _two_spheres()
    assert [bd.first for bd in model.bodies] == [0, a.n_nodes] and model.n_nodes == a.n_nodes + b.n_nodes
    x = model.mesh.vertices * 1.3 + 1e-3 * rng.normal(size=model.mesh.vertices.shape)
    e, f = model.energy_forces(x, Control(), project=False)
    ea, fa = Model(a, [MembraneTerm(a, mat, 3e-4)]).energy_forces(x[: a.n_nodes], project=False)
    eb, fb = Model(b, [MembraneTerm(b, mat, 2e-4)]).energy_forces(x[a.n_nodes:], project=False)
    assert e == pytest.approx(ea + eb, rel=1e-12)
    assert np.allclose(f, np.concatenate([fa, fb]), rtol=0, atol=1e-12 * np.abs(f).max())
    assert np.allclose(model.nodal_mass[a.n_nodes:], Body("b", b, mat, 2e-4).nodal_mass())
    k = model.hessian(x, Control(), model.initial_history(x, Control())).toarray()
    assert np.abs(k[: 3 * a.n_nodes, 3 * a.n_nodes:]).max() == 0.0  # the bodies do not interact


def test_reduced_hessian_is_the_projected_hessian(rng):
    model = sphere_model(0.05, 3e-4, MooneyRivlin(0.9e6, 0.1e6), 6, bending=True)
    x = model.mesh.vertices * 1.5 + 1e-4 * rng.normal(size=model.mesh.vertices.shape)
    control, hist = Control(pressure=2e3), model.initial_history(x, Control())
    t = model.bc.reduced_basis()
    full = (t.T @ model.hessian(x, control, hist) @ t).toarray()
    red = model.reduced_hessian(x, control, hist)  # the upper triangle of a symmetric matrix
    assert np.abs(full - full.T).max() < 1e-12 * np.abs(full).max()
    assert np.abs(red.toarray() - np.triu(full)).max() < 1e-12 * np.abs(full).max()
    x2 = x * 1.01
    assert np.array_equal(model.reduced_hessian(x2, control, hist).indices, red.indices)  # one pattern


def test_reduced_basis_spans_the_admissible_motions():
    bc = BoundaryConditions(4).plane([0, 1], (1.0, 1.0, 0.0)).fix([2])
    t = bc.reduced_basis().toarray()
    assert t.shape == (12, 2 + 2 + 0 + 3)
    assert np.allclose(t.T @ t, np.eye(t.shape[1]))
    proj = np.zeros((12, 12))
    for i in range(4):
        proj[3 * i:3 * i + 3, 3 * i:3 * i + 3] = bc.proj[i]
    assert np.allclose(t @ t.T, proj)
    assert bc.reduced_basis() is bc.reduced_basis()  # cached …
    bc.fix([3])
    assert bc.reduced_basis().shape[1] == 4  # … until the conditions change


def test_terms_belong_to_one_model_and_names_are_unique():
    m = sphere(1.0, 3, 1)
    term = MembraneTerm(m, NeoHookean(1e5), 1e-3)
    Model(m, [term])
    with pytest.raises(ValueError, match="another Model"):
        Model(m, [term])
    with pytest.raises(ValueError, match="unique"):
        Model(m, [MembraneTerm(m, NeoHookean(1e5), 1e-3), MembraneTerm(m, NeoHookean(1e5), 1e-3)])


def test_the_control_poses_the_collider_and_nothing_is_left_behind():
    """A contact term holds no load and no history: solving at plate positions A, B, A
    gives at A exactly what a fresh solve gives."""
    m = sphere(0.05, 6, 1)
    plate = Plane((0.0, 0.0, 0.0755), (0.0, 0.0, -1.0))
    contact = ContactTerm(m, plate)
    contact = contact.calibrated(m.vertices * 1.5, 1e4, 1e-5)
    model = sphere_model(0.05, 3e-4, MooneyRivlin(0.9e6, 0.1e6), 6, extra_terms=[contact])
    st = model.initial_state()
    st.x = st.x * 1.5
    st.pressure = 1.2e4
    st.history = model.initial_history(st.x, Control())

    def solve(state, load):
        new, ok = newton_solve(model, state, Control(pressure=1.2e4, load=load))
        assert ok
        return new

    first = solve(st, 0.002)
    solve(solve(first, 0.004), 0.002)
    again = solve(st, 0.002)
    assert np.array_equal(first.x, again.x)
    assert contact.collider.offset_at(0.0) @ plate.normal == 0.0


def test_fire_fallbacks_and_discarded_predictors_are_recorded(monkeypatch):
    """Newton made to fail: on the first call of each step (FIRE takes over, then Newton
    polishes), or on every secant prediction (the predictor is discarded and the step
    solved again from the last converged state).  Both are counted per step and in the
    run's record."""
    real = loadstep.SOLVERS["newton"]

    def run(fails, relax_iter):
        seen = set()

        def flaky(model, state, control, **kw):
            new, ok = real(model, state, control, **kw)
            if fails(state, control, seen):
                return new, False
            return new, ok

        monkeypatch.setitem(loadstep.SOLVERS, "newton", flaky)
        model = sphere_model(0.05, 3e-4, NeoHookean(1e5), 4)
        st = model.initial_state()
        record = {}
        states = continuation(model, st, "volume", st.volume * np.array([1.2, 1.4, 1.6]) ** 3, relax_iter=relax_iter,
                              record=record)
        return states, record

    def first_call(state, control, seen):
        new = control.load not in seen
        seen.add(control.load)
        return new

    states, record = run(first_call, 20000)
    assert [s.extra["fire_fallbacks"] for s in states] == [1, 1, 1]
    assert record["fire_fallbacks"] == 3 and record["predictor_discarded"] == 0
    assert record["linear_solver"] == linalg.default_name() and record["newton"]["iterations"] > 0
    states, record = run(lambda state, control, seen: state.extra.get("predicted", False), 0)
    assert [s.extra["predictor_discarded"] for s in states] == [0, 1, 1]
    assert record["predictor_discarded"] == 2 and record["fire_fallbacks"] == 0 and record["cutbacks"] == 0


def test_a_pressure_step_past_the_maximum_is_recorded_as_a_snap_through():
    """Mooney–Rivlin (C01/C10 = 1/9) has a pressure maximum (16.4 kPa for this sphere)
    and stiffens again far beyond: pressure control jumps onto the far branch.  The jump
    is found, recorded and warned about; PDMS, whose p(λ) rises monotonically, and a
    schedule below the maximum have none."""
    from warpballoon.materials import PDMS_SYLGARD184
    from warpballoon.reference import sphere_limit_point
    from warpballoon.solvers.loadstep import SnapThrough

    mat = MooneyRivlin(0.9e6, 0.1e6)
    model = sphere_model(0.05, 3e-4, mat, 6)
    p_max = sphere_limit_point(mat, 0.05, 3e-4)[1]
    record = {}
    with pytest.warns(SnapThrough, match="snap-through"):
        states = continuation(model, model.initial_state(), "pressure", np.array([0.5, 1.3, 2.2, 3.1]) * p_max,
                              record=record)
    assert len(record["snap_through"]) == 1
    jump = record["snap_through"][0]
    assert jump["before"]["pressure_Pa"] < 1.01 * p_max and jump["pressure_Pa"] > 0.99 * p_max
    assert jump["after"]["volume_m3"] > 2 * jump["before"]["volume_m3"]
    assert sum(bool(s.extra.get("snap_through")) for s in states) == 1
    for material, top in ((mat, 0.95 * p_max), (PDMS_SYLGARD184, 1e6)):
        smooth = {}
        m = sphere_model(0.05, 3e-4, material, 6)
        continuation(m, m.initial_state(), "pressure", np.linspace(0.0, top, 11)[1:], record=smooth)
        assert smooth["snap_through"] == [], material


def test_reduced_hessian_follows_a_change_of_the_boundary_conditions(rng):
    """The assembly plan holds T's values: a plane changed after a solve must give the new
    projected tangent (a plan cached by the basis' id could be reused for a new basis)."""
    model = sphere_model(0.05, 3e-4, MooneyRivlin(0.9e6, 0.1e6), 4)
    x = model.mesh.vertices * 1.4
    control, hist = Control(pressure=1e3), model.initial_history(x, Control())
    for trial in range(6):
        model.reduced_hessian(x, control, hist)
        model.bc.plane([3], rng.normal(size=3))  # same number of columns, other directions
        t = model.bc.reduced_basis()
        full = (t.T @ model.hessian(x, control, hist) @ t).toarray()
        red = model.reduced_hessian(x, control, hist).toarray()
        assert np.abs(red - np.triu(full)).max() < 1e-12 * np.abs(full).max(), trial


def test_volume_cutbacks_from_the_initial_state_never_deflate(monkeypatch):
    """A failed first volume step is halved towards the starting volume, not towards 0."""
    real = loadstep.SOLVERS["newton"]
    tried = []

    def once_failing(model, state, control, **kw):
        tried.append(control.volume)
        new, ok = real(model, state, control, **kw)
        return new, ok and len(tried) > 1

    monkeypatch.setitem(loadstep.SOLVERS, "newton", once_failing)
    model = sphere_model(0.05, 3e-4, NeoHookean(1e5), 4)
    st = model.initial_state()
    states = continuation(model, st, "volume", [1.6 * st.volume, 2.0 * st.volume])
    assert min(tried) > st.volume and states[0].extra["cutbacks"] == 1
    assert states[-1].volume == pytest.approx(2.0 * st.volume, rel=1e-7)


def test_a_stalled_step_far_from_any_maximum_is_not_called_a_pressure_maximum():
    """A neo-Hookean sphere at a third of its limit pressure, asked for a residual no solve
    can reach: the failure is a stall (StepFailed), not "past the pressure maximum"."""
    model = sphere_model(0.05, 3e-4, NeoHookean(0.2e6), 4)
    st = model.initial_state()
    st.x *= 1.05
    states = continuation(model, st, "pressure", [500.0, 1000.0])
    with pytest.raises(loadstep.StepFailed, match="stalled.*not a pressure maximum"):
        continuation(model, states[-1], "pressure", [1001.0], tol=1e-30, max_cutbacks=2)


def test_chord_steps_reach_the_same_equilibrium(monkeypatch):
    """In the quadratic basin Newton reuses the factorized tangent (chord steps) and keeps
    such a step only if it cuts the error tenfold; the equilibria are those of plain
    Newton, and a chord step that would not contract falls back to a fresh tangent."""
    from warpballoon.solvers import newton

    def run():
        model = sphere_model(0.05, 3e-4, MooneyRivlin(0.9e6, 0.1e6), 8, octants=1)
        st = model.initial_state()
        record = {}
        final = continuation(model, st, "volume", st.volume * np.linspace(1.0, 2.5, 5)[1:] ** 3, record=record)[-1]
        return final, record["newton"]

    chord, stats = run()
    assert stats["chord_steps"] > 0 and stats["factorizations"] + stats["chord_steps"] == stats["iterations"]
    monkeypatch.setattr(newton, "CHORD_RATE", 0.0)  # every chord trial is rejected
    rejected, stats_r = run()
    assert stats_r["chord_steps"] == 0 and stats_r["factorizations"] == stats_r["iterations"]
    monkeypatch.setattr(newton, "CHORD_BASIN", 0.0)  # none is tried
    plain, stats_p = run()
    assert stats_p["chord_steps"] == 0 and stats_p["factorizations"] > stats["factorizations"]
    for other in (rejected, plain):
        assert np.abs(chord.x - other.x).max() < 1e-7 * np.abs(plain.x).max()
        assert chord.pressure == pytest.approx(other.pressure, rel=1e-7)


def test_a_failed_soft_start_is_not_retried_as_a_discarded_predictor(monkeypatch):
    """First contact from rest with a prescribed ring: when the soft pass fails, the step
    starts from the last state itself, so a failing stiff solve is not run a second time
    from the same positions and counted as a discarded predictor (there was none)."""
    from warpballoon.mesh import sphere as sphere_mesh

    mesh = sphere_mesh(0.05, 6, 1)
    contact = ContactTerm(mesh, Plane((0, 0, 0.0501), (0, 0, -1.0)), stiffness=1e3)
    model = sphere_model(0.05, 3e-4, NeoHookean(1e5), 6, octants=1, extra_terms=[contact])
    ring = mesh.node_sets["symmetry_z"]
    model.bc.prescribe("ring", ring, lambda s: np.zeros((len(ring), 3)))
    real, starts = loadstep.SOLVERS["newton"], []

    def failing(model, state, control, **kw):
        new, _ = real(model, state, control, **{**kw, "max_iter": 3})
        if control.penalty_scale == 1.0:
            starts.append(state.x.copy())
        return new, False

    monkeypatch.setitem(loadstep.SOLVERS, "newton", failing)
    record = {}
    with pytest.raises(loadstep.StepFailed):
        continuation(model, model.initial_state(), "displacement", [0.002], max_cutbacks=0, record=record)
    assert record["soft_contact_starts"] == 1 and record["predictor_discarded"] == 0
    assert len(starts) == 1


def test_single_threaded_blas_contexts_overlap():
    """Contexts entered from several threads share the process-wide OpenBLAS limit: the
    first out must not lift it while another is in, the last out restores it."""
    from threadpoolctl import threadpool_info

    def openblas():
        return [i["num_threads"] for i in threadpool_info() if i["internal_api"] == "openblas"]

    before = openblas()
    if not before:
        pytest.skip("numpy without OpenBLAS: nothing to limit")
    a, b = linalg.single_threaded_blas(), linalg.single_threaded_blas()
    a.__enter__()
    b.__enter__()
    assert set(openblas()) == {1}
    a.__exit__(None, None, None)
    assert set(openblas()) == {1}
    b.__exit__(None, None, None)
    assert openblas() == before
