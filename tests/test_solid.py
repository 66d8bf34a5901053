"""The continuum tissue (seed 001): element energy, its exact gradient and Hessian, the
patch test, incompressibility, the exact bilayer tube, two-body contact, and the balloon
in a round deformable lumen against the closed-form sum of both responses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp
from scipy.integrate import solve_ivp

from warpballoon import solid, vessel
from warpballoon.materials import URETHRA_AVERAGE, URETHRA_WALLS, HGOLayer, Ogden
from warpballoon.model import Body, Control, Model
from warpballoon.reference import cylinder_hoop_stretch, cylinder_pressure
from warpballoon.reference.hgo import prestretched_lumen_radius, tube_pressure
from warpballoon.solvers.loadstep import continuation
from warpballoon.studies import seed001

W = URETHRA_AVERAGE
PDMS = Ogden((0.291e6, 3.4e3, 2.01e-5, -1.15e4), (2.17, 9.06, 34.3, -5.4))


def _term_model(wall, x_scale, aspect=0.1e-3, seed=0, jitter=3e-6):
    tm = solid.tissue_sector(1.111e-3, aspect, 12, 0.25e-3, 4.352e-3, 6, 2, 3)
    term = solid.TissueTerm(tm, wall, 1.306, 1e-5, bulk_modulus=1e5)
    m = Model(Body("tissue", tm.mesh, wall), [term])
    x = tm.mesh.vertices.copy()
    x[:, :2] *= x_scale
    x[:, :2] += jitter * np.random.default_rng(seed).standard_normal((len(x), 2))
    return tm, term, m, x


@pytest.mark.parametrize("x_scale", [0.87, 0.45])  # fibres stretched (I4 > 1) / slack (I4 < 1)
def test_tissue_gradient_and_hessian_by_finite_differences(x_scale):
    tm, term, m, x = _term_model(W, x_scale)
    i4 = term.stresses(x)["fibre_stretch"] ** 2
    assert (i4 > 1).all() if x_scale > 0.8 else (i4 < 1).all()
    e, f = m.energy_forces(x, project=False)
    h = 1e-9
    hess = m.hessian(x, Control(), {}).toarray()
    for node in (0, 5, 17, len(x) - 1):
        for d in range(2):
            xp, xm = x.copy(), x.copy()
            xp[node, d] += h
            xm[node, d] -= h
            fd = -(m.energy_forces(xp)[0] - m.energy_forces(xm)[0]) / (2 * h)
            assert f[node, d] == pytest.approx(fd, rel=1e-6, abs=1e-8 * np.abs(f).max())
            col = -(m.energy_forces(xp, project=False)[1] - m.energy_forces(xm, project=False)[1]).ravel() / (2 * h)
            assert np.abs(col - hess[:, 3 * node + d]).max() < 1e-6 * np.abs(hess).max()
    assert np.abs(hess - hess.T).max() < 1e-12 * np.abs(hess).max()


def test_patch_test_homogeneous_deformation_is_in_equilibrium():
    """An affine deformation of a fibre-free wall is a homogeneous stress state: no force
    on interior nodes."""
    wall = dataclasses.replace(W, dense=HGOLayer(W.dense.c, 0.0, 0.1), loose=HGOLayer(W.dense.c, 0.0, 0.1))
    tm, term, m, x = _term_model(wall, 1.0, jitter=0.0)
    f_map = np.array([[0.9, 0.12], [-0.05, 0.93]])
    x[:, :2] = x[:, :2] @ f_map.T
    _, f = m.energy_forces(x, project=False)
    s = tm.mesh.node_sets
    interior = np.setdiff1d(np.arange(len(x)), np.concatenate([s["lumen"], s["outer"], s["symmetry_0"],
                                                             s["symmetry_1"]]))
    assert len(interior) > 0
    boundary = np.abs(f[s["outer"]]).max()
    assert np.abs(f[interior]).max() < 1e-9 * boundary


def test_exact_tube_matches_the_equilibrium_ode():
    """eq. 41 against dσrr/dr = (σθθ − σrr)/r integrated from the free outer surface."""
    for wall in URETHRA_WALLS.values():
        r_pre = prestretched_lumen_radius(wall)
        assert 0.93e-3 < r_pre < wall.inner_radius / np.sqrt(wall.axial_stretch)
        for lam in (1.0, 2.0, 3.0):
            r_in = lam * r_pre
            lz, r0 = wall.axial_stretch, wall.inner_radius

            def rhs(big_r, y):
                r = np.sqrt(r_in**2 + (big_r**2 - r0**2) / lz)
                layer = wall.dense if big_r < r0 + wall.dense_thickness else wall.loose
                return [layer.stress_difference(r / big_r, lz) / r * big_r / (lz * r)]

            sol = solve_ivp(rhs, (wall.outer_radius, r0), [0.0], rtol=1e-11, atol=1e-9,
                            t_eval=[r0], max_step=1e-5)
            assert -sol.y[0, -1] == pytest.approx(tube_pressure(wall, r_in)[0], rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("name", sorted(URETHRA_WALLS))
def test_round_lumen_pressurised_directly_follows_the_exact_tube(name):
    wall = URETHRA_WALLS[name]
    tm = solid.tissue_sector(wall.inner_radius, 0.0, 12, wall.dense_thickness, wall.outer_radius, 16, 4, 12)
    pre = vessel.prestretch(tm, wall, 1e-5)
    ref = prestretched_lumen_radius(wall)
    radii = vessel.lumen_radii(tm, pre.x)
    assert abs(radii.mean() / ref - 1.0) < 1e-3
    model = vessel.tissue_model(tm, wall, 1e-5)
    term = model.terms[0]
    rows = []

    def on_step(k, s):
        r = vessel.lumen_radii(tm, s.x).mean()
        rows.append((r / ref, s.pressure / tube_pressure(wall, r)[0] - 1.0,
                     np.abs(term.mean_dilatation(s.x) - 1.0).max()))
        if r > 3.0 * ref:
            raise StopIteration

    with pytest.raises(StopIteration):
        continuation(model, pre, "pressure", np.arange(250.0, 15001.0, 250.0), tol=vessel.TISSUE_TOL,
                     on_step=on_step)
    rows = np.array(rows)
    assert rows[:, 0].max() > 3.0
    assert np.abs(rows[:, 1]).max() < 5e-3
    assert rows[:, 2].max() < 1e-3


def _round_vessel(distance=1e-6, stiffness_fraction=0.01):
    tm = solid.tissue_sector(W.inner_radius, 0.0, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    pre = vessel.prestretch(tm, W, 1e-5)
    radius = vessel.lumen_radii(tm, pre.x).min() - distance
    k = 15e3 / (stiffness_fraction * radius * tm.angle / 16)
    model, contact = vessel.balloon_in_vessel(radius, 0.5e-6, PDMS, 1e-5, 16, tm, W, k)
    return tm, pre, radius, model, contact


def test_two_body_contact_action_reaction_and_gradient():
    tm, pre, radius, model, contact = _round_vessel()
    x = vessel.start(model, pre.x).x
    nb = model.body().mesh.n_nodes
    rng = np.random.default_rng(1)
    x[:nb, :2] *= (radius + 1.3e-6) / radius
    x[:, :2] += 1e-8 * rng.standard_normal((len(x), 2))
    e, grad = contact.energy_gradient(x)
    assert e > 0 and (contact.gaps(x)[0] < 0).sum() > nb // 2
    assert np.abs(grad.sum(axis=0)).max() < 1e-12 * np.abs(grad).max()                  # action = reaction
    moment = np.sum(x[:, 0] * grad[:, 1] - x[:, 1] * grad[:, 0])
    assert abs(moment) < 1e-10 * np.abs(grad).max() * radius
    blocks, nodes = contact.hessian_blocks(wp.array(x, dtype=wp.vec3d))
    hess = model.assemble(blocks, nodes).toarray()
    h = 1e-11
    for node in (3, nb + tm.lumen[-1], nb + tm.lumen[5]):
        for d in range(2):
            xp, xm = x.copy(), x.copy()
            xp[node, d] += h
            xm[node, d] -= h
            fd = (contact.energy_gradient(xp)[0] - contact.energy_gradient(xm)[0]) / (2 * h)
            assert grad[node, d] == pytest.approx(fd, rel=1e-5, abs=1e-9 * np.abs(grad).max())
            col = (contact.energy_gradient(xp)[1] - contact.energy_gradient(xm)[1]).ravel() / (2 * h)
            assert np.abs(col - hess[:, 3 * node + d]).max() < 1e-4 * np.abs(hess).max()


def test_balloon_in_round_deformable_lumen_matches_free_cylinder_plus_tube():
    """p = p_free_cylinder(λ_balloon) + p_tube(r_lumen) at every step in full contact."""
    tm, pre, radius, model, contact = _round_vessel()
    loads = np.concatenate([np.arange(10.0, 2000.0, 10.0), np.geomspace(2000.0, 15000.0, 8)[1:]])
    balloon, tissue = model.body().nodes, model.body("tissue").nodes
    errors = []

    def on_step(k, s):
        if (contact.gaps(s.x)[0] < 0).all():
            lam = np.linalg.norm(s.x[balloon][:, :2], axis=1).mean() / radius
            r_t = vessel.lumen_radii(tm, s.x[tissue]).mean()
            ref = float(cylinder_pressure(PDMS, radius, 0.5e-6, lam)) + float(tube_pressure(W, r_t)[0])
            errors.append(s.pressure / ref - 1.0)

    guess = vessel.start(model, pre.x)
    guess.x[balloon, :2] *= min(cylinder_hoop_stretch(PDMS, radius, 0.5e-6, loads[0]), 1 + 0.5e-6 / radius)
    continuation(model, guess, "pressure", loads, tol=vessel.TISSUE_TOL, on_step=on_step)
    assert len(errors) > 0.8 * len(loads)
    assert np.abs(errors).max() < 1e-2


@pytest.mark.parametrize("change, message", [
    ({"wrinkles": 1}, "wrinkles must be >= 2"),
    ({"outer_radius": 1.3e-3}, "inside the dense layer"),
    ({"axial_stretch": 0.0}, "axial_stretch must be positive"),
    ({"axial_stretch": -1.3}, "axial_stretch must be positive"),
    ({"axial_stretch": 1e9}, "at most 3"),
    ({"distance": 1e-3}, "leaves no room for the balloon"),
    ({"distance": 0.0}, "distance must be positive"),
    ({"aspect": 0.3e-3}, "exceeds the dense layer"),
    ({"tissue_set": "sample9"}, "tissue_set must be one of"),
])
def test_continuum_bad_input_is_refused_before_anything_runs(change, message):
    import warpballoon.scenes.catheter_wrinkled_lumen as cwl

    p = {q.name: q.default for q in cwl.PARAMETERS} | {"tissue": "continuum"} | change
    with pytest.raises(ValueError, match=message):
        cwl.check(p)


def test_continuum_round_lumen_any_wrinkle_count_is_accepted():
    import warpballoon.scenes.catheter_wrinkled_lumen as cwl

    p = {q.name: q.default for q in cwl.PARAMETERS} | {"tissue": "continuum", "aspect": 0.0, "wrinkles": 1}
    cwl.check(p)
    p = p | {"aspect": 0.1e-3, "wrinkles": 5}
    cwl.check(p)
    assert seed001.copies(p) == 10 and cwl.sector_elements(p) == round(96 * 2 / 5)


def test_contact_hessian_pattern_stays_fixed_while_contacts_change():
    """The contact blocks keep their nodes from one iteration to the next (else every
    Newton iteration costs a new scatter plan and symbolic analysis)."""
    tm, pre, radius, model, contact = _round_vessel()
    st = vessel.start(model, pre.x)
    nb = model.body().mesh.n_nodes
    patterns = []
    for push in (0.2e-6, 1.0e-6, 1.4e-6, 0.8e-6):
        y = st.x.copy()
        y[:nb, :2] *= (radius + push) / radius
        patterns.append(contact.hessian_blocks(wp.array(y, dtype=wp.vec3d), None, st.history[contact.name])[1])
    assert all(np.array_equal(patterns[0], q) for q in patterns[1:])


def test_contact_hessian_windows_live_in_the_history():
    """The windows move at a commit, to the touching features, and nowhere else: a Hessian
    is a function of its positions and history alone, whatever was evaluated before (the
    term once kept a cursor that every call moved)."""
    tm, pre, radius, model, contact = _round_vessel()
    st = vessel.start(model, pre.x)
    history = st.history[contact.name]
    nb = model.body().mesh.n_nodes
    twisted = st.x.copy()
    c, s = np.cos(0.02), np.sin(0.02)                      # the balloon turned by a few segments
    twisted[:nb, :2] = twisted[:nb, :2] @ np.array([[c, s], [-s, c]]) * (radius + 1.0e-6) / radius
    at = lambda y: contact.hessian_blocks(wp.array(y, dtype=wp.vec3d), None, history)  # noqa: E731
    fresh = at(st.x)
    at(twisted)
    again = at(st.x)
    assert np.array_equal(fresh[1], again[1]) and np.array_equal(fresh[0], again[0])
    assert history.window is not None and not np.array_equal(at(twisted)[1], fresh[1])
    committed, change = contact.commit(twisted, Control(), history)
    assert change == 0.0 and not contact.path_dependent()          # the windows are not physics
    assert not np.array_equal(committed.window, history.window)
    blocks, nodes = contact.hessian_blocks(wp.array(twisted, dtype=wp.vec3d), None, committed)
    assert np.array_equal(nodes, at(twisted)[1])                    # the committed windows hold the stencils


def test_model_keeps_a_bounded_number_of_scatter_plans():
    from warpballoon.model import MAX_PLANS

    tm, pre, radius, model, contact = _round_vessel()
    st = vessel.start(model, pre.x)
    nb = model.body().mesh.n_nodes
    history = st.history[contact.name]
    for k in range(MAX_PLANS + 4):
        history = dataclasses.replace(history, window=np.roll(history.window, 1))   # a new pattern each time
        y = st.x.copy()
        y[:nb, :2] *= (radius + 1e-6) / radius
        model.reduced_hessian(y, Control(pressure=10.0), st.history | {contact.name: history})
    assert len(model._patterns) <= MAX_PLANS


def test_first_contact_step_converges_in_a_quarter_round_lumen():
    """A quarter model (96 elements) once stalled at 10 Pa on the tissue's round-off floor
    (residual 1.6e-6 of p·A against tol 1e-6): the pressure floor of the force scale."""
    import warpballoon.scenes.catheter_wrinkled_lumen as cwl
    from warpballoon.solvers.newton import newton_solve

    p = {q.name: q.default for q in cwl.PARAMETERS} | {"tissue": "continuum", "aspect": 0.0, "wrinkles": 2}
    cwl.check(p)
    mat, free, model, contact, tm, allowed = cwl.build(p)
    first = vessel.start(model, cwl.prestretched(p).x)
    guess = cwl.start_guess(model, mat, p, 10.0, limit=0.5 * p["distance"], state=first)
    st, ok = newton_solve(model, guess, Control(pressure=10.0), tol=vessel.TISSUE_TOL)
    assert ok and (contact.gaps(st.x)[0] < 0).any()


def test_fibre_frame_follows_the_lumen():
    """The Laplace potential between the symmetry planes: hoop direction for a round lumen;
    along the wrinkled lumen for the elements that touch it."""
    tm = solid.tissue_sector(1.111e-3, 0.0, 12, 0.25e-3, 4.352e-3, 16, 4, 12)
    centre = tm.mesh.vertices[tm.quads].mean(axis=1)[:, :2]
    hoop = np.stack([-centre[:, 1], centre[:, 0]], -1) / np.linalg.norm(centre, axis=1)[:, None]
    assert np.degrees(np.arccos(np.clip(np.abs(np.sum(tm.fibre * hoop, axis=1)), 0, 1))).max() < 1.0
    tm = solid.tissue_sector(1.111e-3, 0.1e-3, 12, 0.25e-3, 4.352e-3, 16, 4, 12)
    first_row = np.arange(16)                                    # quads on the lumen
    lumen = tm.mesh.vertices[tm.lumen][:, :2]
    tangent = np.diff(lumen, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    along = np.abs(np.sum(tm.fibre[first_row] * tangent, axis=1))
    assert along.min() > np.cos(np.radians(10.0))


def test_a_failed_two_body_solve_keeps_its_steps_and_says_why(tmp_path, monkeypatch):
    import warpballoon.scenes.catheter_wrinkled_lumen as cwl
    from warpballoon.scene import execute
    from warpballoon.solvers.loadstep import StepFailed

    real = cwl.continuation

    def fails_after_three(model, state, control, loads, **kw):
        if model.pressure_floor == 0.0 or len(model.bodies) < 2:   # the free and the direct runs
            return real(model, state, control, loads, **kw)
        real(model, state, control, loads[:3], **kw)
        raise StepFailed("step 3: Newton stalled (test)")

    monkeypatch.setattr(cwl, "continuation", fails_after_three)
    with pytest.raises(StepFailed):
        execute(cwl, ["tissue=continuum", "free_inflation=false", "n_theta=48", "tissue_dense_elements=2",
                      "tissue_loose_elements=6"], tmp_path, progress=False)
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "Newton stalled (test)" in summary["error"]
    rows = (tmp_path / "observables.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4                                  # header, the start and three steps


def test_mesh_and_input_edge_cases_from_the_review(tmp_path):
    """One loose element takes any grading; a loose layer thinner than a dense element and a
    negative wrinkle count are refused with a message; a round lumen with 0 wrinkles runs to
    the end (the wrinkle-depth estimate needs a span and is left empty)."""
    import warpballoon.scenes.catheter_wrinkled_lumen as cwl
    from warpballoon.scene import execute

    tm = solid.tissue_sector(1.111e-3, 0.1e-3, 12, 0.25e-3, 4.352e-3, 8, 4, 1)
    assert len(tm.quads) == 8 * 5
    with pytest.raises(ValueError, match="thinner than one dense-layer element"):
        solid.tissue_sector(1.111e-3, 0.0, 12, 0.25e-3, 1.111e-3 + 0.26e-3, 8, 4, 12)
    base = {q.name: q.default for q in cwl.PARAMETERS} | {"tissue": "continuum"}
    with pytest.raises(ValueError, match="thinner than one dense-layer element"):
        cwl.check(base | {"aspect": 0.0, "outer_radius": 1.111e-3 + 0.26e-3})
    with pytest.raises(ValueError, match="wrinkles must be >= 0"):
        cwl.check(base | {"aspect": 0.0, "wrinkles": -3})
    s = execute(cwl, ["aspect=0", "wrinkles=0", "distance=50e-6", "n_theta=32", "fine_step=4", "fine_until=200",
                      "growth=1.5", "max_pressure=4000", "render_at=100"], tmp_path, progress=False)
    assert s["status"] == "ok" and s["wrinkle_depth_estimate_m"] is None and s["max_ccf"] > 0.99


def test_sweep_findings_survive_a_lumen_without_contact():
    prm = {"thickness": 1e-6, "wrinkles": 12, "aspect": 1e-4, "tissue": "continuum", "tissue_set": "average"}
    row = {"max_baf": "", "pressure_at_max_baf_Pa": "", "final_baf": "", "max_ccf": "0", "final_ccf": "0"}
    text = seed001.findings({(12, 1e-4, "continuum average"): [(prm, [], row)]})
    assert "nan" in text.splitlines()[-1]


def test_bulk_scale_softens_the_volumetric_penalty_alone():
    """Control.bulk_scale multiplies κ and nothing else: the energy is linear in it."""
    tm = solid.tissue_sector(W.inner_radius, 0.0, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    model = vessel.tissue_model(tm, W, 1e-5)
    x = model.mesh.vertices.copy()
    x[:, :2] *= 1.01 + 0.003 * np.sin(7.0 * np.arctan2(x[:, 1], x[:, 0]))[:, None]  # dilated, unevenly
    e = [model.energy_forces(x, Control(pressure=0.0, bulk_scale=s), model.initial_history(x, Control()))[0]
         for s in (0.0, 0.5, 1.0)]
    assert e[2] > 10.0 * e[0] > 0.0                     # the penalty dominates a dilated solid
    assert e[1] == pytest.approx(0.5 * (e[0] + e[2]), rel=1e-12)


def test_bulk_continuation_solves_a_large_step_in_fewer_iterations_to_the_same_state():
    """A 500 Pa step of the round lumen from its pre-stretch: Newton at full κ (κ/c about
    2·10⁴) needs 122 iterations, the continuation in κ 25, and both end in one state."""
    from warpballoon.solvers.newton import BULK_FIRST_TRY, bulk_continued_solve, newton_solve

    tm = solid.tissue_sector(W.inner_radius, 0.0, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    pre = vessel.prestretch(tm, W, 1e-5)
    model = vessel.tissue_model(tm, W, 1e-5)
    plain, ok_plain = newton_solve(model, pre, Control(pressure=500.0), tol=vessel.TISSUE_TOL, max_iter=200)
    continued, ok = bulk_continued_solve(model, pre, Control(pressure=500.0), tol=vessel.TISSUE_TOL, max_iter=200)
    assert ok_plain and ok and plain.iterations > BULK_FIRST_TRY
    assert continued.iterations < 0.5 * plain.iterations
    assert np.abs(continued.x - plain.x).max() < 1e-9 * W.inner_radius
    # a step Newton solves quickly at full κ is Newton's own
    easy, ok = bulk_continued_solve(model, continued, Control(pressure=510.0), tol=vessel.TISSUE_TOL)
    plain_easy, _ = newton_solve(model, continued, Control(pressure=510.0), tol=vessel.TISSUE_TOL)
    assert ok and 0 < easy.iterations == plain_easy.iterations <= BULK_FIRST_TRY
    assert np.array_equal(easy.x, plain_easy.x)


def test_prestretch_near_a_sector_is_the_cold_one_and_is_not_cached():
    """A perturbed tissue pre-stretched from a nearby sector (the identification's θ ± h
    runs) reaches the cold ramp's state within the tolerance, and stays out of the cache,
    whose answers would otherwise depend on what the process ran before."""
    cache = vessel.PrestretchCache()
    args = (W.inner_radius, 5e-5, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    base = cache.get(*args, W, 1.306, 50e6)
    stiffer = dataclasses.replace(W, dense=dataclasses.replace(W.dense, c=W.dense.c * 1.001))
    near = cache.get(*args, stiffer, 1.306, 50e6, near=base)
    assert len(cache) == 1
    cold = cache.get(*args, stiffer, 1.306, 50e6)
    assert len(cache) == 2 and cold is not near
    assert np.abs(near.x - cold.x).max() < 1e-6 * W.inner_radius
    assert np.abs(near.x - cold.x).max() < 1e-3 * np.abs(cold.x - base.x).max()  # far below c's own effect
    with pytest.raises(ValueError, match="same element counts"):
        cache.get(*args[:5], 20, 4, 12, stiffer, 1.306, 50e6, near=base)
