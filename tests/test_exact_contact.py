"""Exact (augmented-Lagrangian) contact and the C¹ spline lumen (issue 21)."""

import csv

import numpy as np
import pytest
import warp as wp

from warpballoon import solid, vessel
from warpballoon.colliders import Plane
from warpballoon.contact import ContactTerm
from warpballoon.materials import URETHRA_AVERAGE, Ogden
from warpballoon.mesh import disk
from warpballoon.model import Control
from warpballoon.node_segment import SegmentContactTerm, SegmentHistory
from warpballoon.reference import cylinder_hoop_stretch, cylinder_pressure
from warpballoon.reference.hgo import tube_pressure
from warpballoon.rundir import BadInput
from warpballoon.scene import check_parameters, execute
from warpballoon.solvers.loadstep import continuation

import warpballoon.scenes.balloon_between_plates as plates
import warpballoon.scenes.catheter_wrinkled_lumen as cwl

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("exact_contact")

W = URETHRA_AVERAGE
PDMS = Ogden((0.291e6, 3.4e3, 2.01e-5, -1.15e4), (2.17, 9.06, 34.3, -5.4))


def _round_vessel(enforcement="penalty", curve="spline", tolerance=None):
    tm = solid.tissue_sector(W.inner_radius, 0.0, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    pre = vessel.prestretch(tm, W, 1e-5)
    radius = vessel.lumen_radii(tm, pre.x).min() - 1e-6
    k = 15e3 / (0.01 * radius * tm.angle / 16)
    model, contact = vessel.balloon_in_vessel(radius, 0.5e-6, PDMS, 1e-5, 16, tm, W, k, enforcement=enforcement,
                                              tolerance=tolerance, curve=curve)
    return tm, pre, radius, model, contact


@pytest.mark.parametrize("enforcement", ["penalty", "augmented"])
def test_spline_gap_forces_and_hessian_are_exact_derivatives(enforcement):
    """The spline contact's energy, its gradient and its Hessian agree by central
    differences, on slaves spread over every span including the mirrored end spans and
    with multipliers on half of them."""
    tm, pre, radius, model, contact = _round_vessel(enforcement, tolerance=1e-9)
    x = vessel.start(model, pre.x).x
    nb = model.body().mesh.n_nodes
    rng = np.random.default_rng(1)
    x[:nb, :2] *= (radius + 1.3e-6) / radius
    x[:, :2] += 1e-8 * rng.standard_normal((len(x), 2))
    history = SegmentHistory(np.where(rng.random(nb) < 0.5, 1e-6 * rng.random(nb), 0.0), np.zeros(nb))
    e, grad = contact.energy_gradient(x, history)
    assert e > 0 and (contact.gaps(x)[0] < 0).all()
    hess = model.assemble(*contact.hessian_blocks(wp.array(x, dtype=wp.vec3d), None, history)).toarray()
    h = 1e-11
    lumen = nb + tm.lumen
    for node in (0, 1, 7, nb - 1, lumen[0], lumen[1], lumen[5], lumen[-2], lumen[-1]):
        for d in range(2):
            xp, xm = x.copy(), x.copy()
            xp[node, d] += h
            xm[node, d] -= h
            (ep, gp), (em, gm) = contact.energy_gradient(xp, history), contact.energy_gradient(xm, history)
            assert abs(grad[node, d] - (ep - em) / (2 * h)) < 1e-6 * np.abs(grad).max()
            assert np.abs((gp - gm).ravel() / (2 * h) - hess[:, 3 * node + d]).max() < 1e-6 * np.abs(hess).max()
    gap, normal = contact.gaps(x)
    xp, xm = x.copy(), x.copy()
    xp[3, 0] += 1e-10
    xm[3, 0] -= 1e-10
    assert (contact.gaps(xp)[0][3] - contact.gaps(xm)[0][3]) / 2e-10 == pytest.approx(normal[3, 0], rel=1e-6)


def test_at_a_lumen_vertex_the_spline_gap_stays_smooth_where_the_polyline_gap_is_singular():
    """A slave on the free side of a convex lumen vertex, on its bisector, at a gap ε that
    exact enforcement drives to zero: the polyline's gap is the distance to the vertex,
    whose Hessian grows as 1/ε (what stalled Newton at 5190 Pa in seed 001's lumen); the
    spline's Hessian stays of the order of its curvature."""
    angle = np.radians(30.0)
    theta = np.linspace(0.0, angle, 7)
    lumen = np.c_[np.cos(theta), np.sin(theta), np.zeros(7)] * 1e-3
    lumen[3, :2] *= 0.99                     # a vertex pointing at the axis: convex towards the balloon
    bisector = lumen[3] / np.linalg.norm(lumen[3])
    size = {}
    for curve in ("polyline", "spline"):
        term = SegmentContactTerm([0], [1e-8], np.arange(1, 8), 1e9, 1e-4, curve=curve, symmetry_angles=(0.0, angle))
        probe = np.vstack([0.98e-3 * bisector, lumen])
        on_curve = 0.98e-3 + term.gaps(probe)[0][0]        # where the curve crosses the bisector
        size[curve] = []
        for eps in (1e-7, 1e-9, 1e-11):
            x = np.vstack([(on_curve - eps) * bisector, lumen])
            detected = term._detect(x)
            assert detected[1][0] == pytest.approx(eps, rel=1e-3)
            hg = term._kinematics(x, np.array([0]), detected)[2]
            size[curve].append(float(np.abs(hg).max()))
    assert size["polyline"][-1] > 1e3 * size["polyline"][0]          # ~1/ε
    assert max(size["spline"]) < 1.01 * min(size["spline"])          # bounded
    assert max(size["spline"]) < 1e-6 * size["polyline"][-1]


def test_multipliers_carry_the_tube_pressure_of_a_round_lumen():
    """Round balloon in a round deformable lumen, exact contact on the spline: the balloon
    sits on the lumen (every gap within the tolerance), the contact pressure read from
    the multipliers (their sum over the balloon's area) is the tube's pressure at the
    lumen's radius (measured within 3.1e-4 from 100 Pa on), and p is the free cylinder's
    plus the tube's.  Node by node the multipliers are not uniform (±6–7 % about the mean
    up to 1.4 kPa, growing to ±89 % at 6 kPa, alternating along each ring): node-to-segment
    contact between the two bodies' unmatched nodes does not pass the patch test, which
    is why contact is read from the multipliers' sign and their sum, not their values."""
    tol = 1e-9
    tm, pre, radius, model, contact = _round_vessel("augmented", tolerance=tol)
    balloon, tissue = model.body().nodes, model.body("tissue").nodes
    checked = []

    def on_step(k, s):
        lam = s.history[contact.name].multiplier
        if not (lam > 0).all():
            return
        gap = contact.gaps(s.x)[0]
        assert np.abs(gap).max() <= tol
        area = model.body().mesh.nodal_areas(s.x[balloon])
        r_t = vessel.lumen_radii(tm, s.x[tissue]).mean()
        lam_b = np.linalg.norm(s.x[balloon][:, :2], axis=1).mean() / radius
        tube = float(tube_pressure(W, r_t)[0])
        checked.append((lam.sum() / area.sum() / tube - 1.0,
                        s.pressure / (float(cylinder_pressure(PDMS, radius, 0.5e-6, lam_b)) + tube) - 1.0))

    guess = vessel.start(model, pre.x)
    loads = np.concatenate([np.arange(10.0, 1000.0, 10.0), np.geomspace(1000.0, 6000.0, 6)[1:]])
    guess.x[balloon, :2] *= min(cylinder_hoop_stretch(PDMS, radius, 0.5e-6, loads[0]), 1 + 0.5e-6 / radius)
    continuation(model, guess, "pressure", loads, tol=vessel.TISSUE_TOL, on_step=on_step)
    checked = np.array(checked)
    assert len(checked) >= 20
    assert np.abs(checked[:, 1]).max() < 1e-2
    # below ~100 Pa the tube's reference pressure is a few Pa, and the faceted lumen's mean
    # radius moves it by a few tenths of a percent (0.9 % at 8 Pa)
    assert np.abs(checked[10:, 0]).max() < 1e-3


def test_the_outer_face_sits_on_the_lumen_half_the_current_thickness_off_the_mid_surface():
    """Contact on the balloon's outer face (a 20 µm wall, so that the offset is far above
    the tolerance): at every loaded step each node in contact has its outer face on the
    lumen within the tolerance, i.e. its mid-surface h/2 inside it with h = H A₀/A its
    current thickness, and the lagged offsets are those of the final positions to the
    tolerance.  At each polar angle one of the one-element tube's two nodes touches: the
    triangulation's two rings do not deform quite alike at this stiffness (the same
    without the offset), and the other node's outer face stays within 0.2 % of h/2 of
    the lumen."""
    tol = 1e-9
    tm = solid.tissue_sector(W.inner_radius, 0.0, 12, W.dense_thickness, W.outer_radius, 16, 4, 12)
    pre = vessel.prestretch(tm, W, 1e-5)
    thickness = 20e-6
    radius = vessel.lumen_radii(tm, pre.x).min() - 1e-6 - 0.5 * thickness
    k = 15e3 / (0.01 * radius * tm.angle / 16)
    model, contact = vessel.balloon_in_vessel(radius, thickness, PDMS, 1e-5, 16, tm, W, k, enforcement="augmented",
                                              tolerance=tol, curve="spline", offset=True)
    mesh = model.body().mesh
    checked = []

    def on_step(k, s):
        h = s.history[contact.name]
        on = h.multiplier > 0
        half = 0.5 * thickness * mesh.nodal_areas() / mesh.nodal_areas(s.x[model.body().nodes])
        outer = contact.gaps(s.x)[0]
        checked.append((on.sum(), np.abs(outer[on]).max(), np.abs(contact.pairs(s.x)[1] - half)[on].max(),
                        np.abs(h.offset - half).max(), np.abs(outer).max() / half.max()))

    guess = vessel.start(model, pre.x)
    guess.x[model.body().nodes, :2] *= 1 + 0.5e-6 / radius
    continuation(model, guess, "pressure", np.arange(200.0, 4001.0, 200.0), tol=vessel.TISSUE_TOL, on_step=on_step)
    checked = np.array(checked)
    assert len(checked) == 20 and checked[:, 0].min() >= mesh.n_nodes // 2
    assert checked[:, 1:4].max() <= tol * 1.0001
    assert checked[:, 4].max() < 2e-3


QUICK_CONTINUUM = ["tissue=continuum", "free_inflation=false", "n_theta=48", "tissue_dense_elements=2",
                   "tissue_loose_elements=6", "max_pressure=1500", "fine_step=25", "render_at=100",
                   "lumen_curve=spline", "contact=augmented"]


@pytest.fixture(scope="module")
def continuum_penalties(tmp_path_factory):
    out = tmp_path_factory.mktemp("exact")
    runs = {}
    for penetration in (0.1, 0.001):
        folder = out / f"p{penetration}"
        runs[penetration] = execute(cwl, QUICK_CONTINUUM + [f"penetration={penetration}"], folder, progress=False)
        runs[penetration]["rows"] = list(csv.DictReader(open(folder / "observables.csv")))
        runs[penetration]["sensors"] = list(csv.DictReader(open(folder / "sensors.csv")))
    return runs


def test_exact_ccf_and_baf_do_not_depend_on_the_penalty(continuum_penalties):
    """The regularising stiffness 100× apart: max and final CCF and max BAF agree to 1e-4
    (they moved by 12–50 % per decade under the penalty), every step's largest penetration
    is within the tolerance, and no step needed FIRE."""
    a, b = continuum_penalties[0.1], continuum_penalties[0.001]
    for key in ("max_ccf", "final_ccf", "max_baf"):
        assert a[key] == pytest.approx(b[key], rel=1e-4), key
    assert a["max_ccf"] > 0.1
    for run in (a, b):
        assert run["solver"]["fire_fallbacks"] == 0
        for r in run["rows"][1:]:
            assert float(r["max_penetration_m"]) <= run["contact_tolerance_m"]


def test_the_sensors_read_contact_pressure_and_the_edge_its_sharpness(continuum_penalties):
    """sensors.csv: a sensor that touches reads a positive mean contact pressure, one that
    does not reads 0; the near-contact fractions grow with the gap they allow and hold
    the contact."""
    touching = free = 0
    for row in continuum_penalties[0.001]["sensors"][1:]:
        for key in row:
            if key.endswith("deg_contact"):
                pressure = float(row[key + "_pressure_Pa"])
                if row[key] == "1":
                    touching += 1
                    assert pressure > 0
                else:
                    free += 1
                    assert pressure == 0
    assert touching and free
    last = continuum_penalties[0.001]["rows"][-1]
    near = [float(last[f"near_contact_fraction_{d}nm"]) for d in (10, 100, 1000)]
    assert near == sorted(near) and near[0] > 0


def test_plates_exact_contact_keeps_the_nodes_on_the_plate(tmp_path):
    """The plates with exact contact: every step's penetration is below the tolerance
    (the penalty's allowed depth is 20× that, of which it uses half), the plate force
    agrees with the penalty run's within 2 %, and some steps took a second solve."""
    sets = ["n=16", "steps=4", "vtu=false", "reference=false", "penetration=0.02"]
    pen = execute(plates, sets, tmp_path / "penalty", progress=False)["runs"][0]
    exact = execute(plates, sets + ["contact=augmented"], tmp_path / "exact", progress=False)["runs"][0]
    rows = {k: list(csv.DictReader(open(tmp_path / k / "observables.csv"))) for k in ("penalty", "exact")}
    assert exact["max_penetration_m"] < 0.2 * pen["max_penetration_m"]
    for rp, re in zip(rows["penalty"][1:], rows["exact"][1:]):
        # the tolerance is 1e-3 of the element size, the allowed penalty depth 0.02 of it
        assert float(re["max_penetration_m"]) <= 1e-3 * float(re["allowed_penetration_m"]) / 0.02 * (1 + 1e-12)
        assert float(re["plate_force_N"]) == pytest.approx(float(rp["plate_force_N"]), rel=2e-2)
    assert exact["contact_passes"] > pen["contact_passes"] >= len(rows["penalty"]) - 1


def test_exact_contact_forces_are_the_multipliers():
    """A flat membrane 1 cm through a plate (k = 10 N/m): the first commit sets every
    multiplier to k·1 cm and reports a violation of 1e4 tolerances, the term reports the
    multipliers as its forces, and a commit with the membrane on the plate keeps them and
    reads settled."""
    mesh = disk(1.0, 4)
    plate = Plane((0.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    term = ContactTerm(mesh, plate, stiffness=10.0, enforcement="augmented", tolerance=1e-6)
    x = mesh.vertices.copy()
    x[:, 2] = 0.01
    history = term.initial_history(x, Control())
    committed, change = term.commit(x, Control(), history)
    assert change == pytest.approx(1e4) and np.allclose(committed.multiplier, 0.1)
    forces = term.nodal_forces(x, Control(), committed)
    assert np.allclose(forces[:, 2], -committed.multiplier) and np.allclose(forces[:, :2], 0.0)
    on = x.copy()
    on[:, 2] = 0.0
    again, change = term.commit(on, Control(), committed)
    assert change == 0.0 and np.array_equal(again.multiplier, committed.multiplier)


def test_sensitivities_refuse_the_multipliers_and_identification_says_so_first():
    """Penalty node-to-segment contact keeps no physics in its history (its Hessian
    windows only, so its sensitivities hold); the multipliers are physics, and the direct
    method does not carry them."""
    from warpballoon.sensitivity import state_derivatives
    from warpballoon.studies.seed001 import check_identification

    for enforcement in ("penalty", "augmented"):
        tm, pre, radius, model, contact = _round_vessel(enforcement, tolerance=1e-9)
        assert model.path_dependent() == (enforcement == "augmented") and model.has_history()
    with pytest.raises(ValueError, match="contact=augmented"):
        state_derivatives(model, vessel.start(model, pre.x), [])
    for change in ({"contact": "augmented"}, {"contact_offset": True}):
        p = {q.name: q.default for q in cwl.PARAMETERS} | {"tissue": "continuum"} | change
        with pytest.raises(ValueError, match="contact=penalty and no contact_offset"):
            check_identification(p)


@pytest.mark.parametrize("collider", ["plane", "cylinder"])
@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_augmented_kernel_forces_and_hessian_are_exact_derivatives(collider, scale):
    """The rigid contact kernel with multipliers on 60 % of the nodes (some carrying a
    force at a positive gap, some released): forces −∂E/∂x and the nodal Hessian agree
    with central differences, at the calibrated stiffness and softened 100×."""
    import dataclasses
    from warpballoon.colliders import Cylinder

    rng = np.random.default_rng(0)
    mesh = disk(1.0, 4)
    x = mesh.vertices.copy()
    x[:, 2] = 0.01 * rng.standard_normal(len(x))
    if collider == "plane":
        body = Plane((0.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    else:
        body, x[:, 2] = Cylinder(0.8, side="outside", axis=(1.0, 0.0, 0.0)), x[:, 2] + 0.8
    term = ContactTerm(mesh, body, stiffness=10.0 * (1 + rng.random(mesh.n_nodes)), enforcement="augmented",
                       tolerance=1e-6)
    control = Control(penalty_scale=scale)
    lam = np.where(rng.random(mesh.n_nodes) < 0.6, 0.1 * rng.random(mesh.n_nodes), 0.0)
    history = dataclasses.replace(term.initial_history(x, control), multiplier=lam)

    def energy_forces(y):
        f, e = wp.zeros(len(y), dtype=wp.vec3d), wp.zeros(1, dtype=wp.float64)
        term.add_forces(wp.array(y, dtype=wp.vec3d), f, e, control, history)
        return e.numpy()[0], f.numpy()

    e, f = energy_forces(x)
    blocks, _ = term.hessian_blocks(wp.array(x, dtype=wp.vec3d), control, history)
    assert np.count_nonzero(np.linalg.norm(f, axis=1)) >= 5
    h = 1e-7
    for i in range(mesh.n_nodes):
        for d in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, d] += h
            xm[i, d] -= h
            (ep, fp), (em, fm) = energy_forces(xp), energy_forces(xm)
            assert abs(-f[i, d] - (ep - em) / (2 * h)) < 1e-7 * np.abs(f).max()
            assert np.abs(-(fp[i] - fm[i]) / (2 * h) - blocks[i][:, d]).max() < 1e-7 * np.abs(blocks).max()


def test_segment_contact_on_slaves_numbered_after_the_masters():
    """The Hessian's window slots for slaves whose node numbers exceed every master's
    (an IndexError once), checked against finite differences of the gradient."""
    theta = np.linspace(0.0, np.radians(30.0), 7)
    lumen = np.c_[np.cos(theta), np.sin(theta), np.zeros(7)] * 1e-3
    slaves = np.c_[np.cos(theta[1:-1] + 0.01), np.sin(theta[1:-1] + 0.01), np.zeros(5)] * 0.999e-3
    x = np.vstack([lumen, slaves])
    for curve in ("polyline", "spline"):
        term = SegmentContactTerm(np.arange(7, 12), np.full(5, 1e-8), np.arange(7), 1e12, 1e-4, curve=curve,
                                  symmetry_angles=(0.0, np.radians(30.0)))
        y = x.copy()
        y[7:, :2] *= 1.0 + 2e-3                              # every slave through the lumen
        blocks, nodes = term.hessian_blocks(wp.array(y, dtype=wp.vec3d))
        dense = np.zeros((36, 36))
        for b, n in zip(blocks, nodes):
            idx = (3 * n[:, None] + np.arange(3)).ravel()
            dense[np.ix_(idx, idx)] += b
        grad = term.energy_gradient(y)[1]
        assert np.abs(grad).max() > 0
        for node, d in ((7, 0), (9, 1), (3, 0), (0, 1)):
            yp, ym = y.copy(), y.copy()
            yp[node, d] += 1e-12
            ym[node, d] -= 1e-12
            col = (term.energy_gradient(yp)[1] - term.energy_gradient(ym)[1]).ravel() / 2e-12
            assert np.abs(col - dense[:, 3 * node + d]).max() < 1e-5 * np.abs(dense).max()


def test_a_multiplier_at_a_small_positive_gap_is_reported_as_contact():
    """A slave in contact (λ > 0) that the last solve left just off the lumen: the term
    reports its multiplier as its force, as in_contact says it touches."""
    theta = np.linspace(0.0, np.radians(30.0), 7)
    lumen = np.c_[np.cos(theta), np.sin(theta), np.zeros(7)] * 1e-3
    term = SegmentContactTerm([0], [1e-8], np.arange(1, 8), 1e9, 1e-4, enforcement="augmented", tolerance=1e-10,
                              curve="spline", symmetry_angles=(0.0, np.radians(30.0)))
    ray = np.array([np.cos(theta[3]), np.sin(theta[3]), 0.0])
    on_curve = 0.99e-3 + term.gaps(np.vstack([0.99e-3 * ray, lumen]))[0][0]
    x = np.vstack([(on_curve - 1e-9) * ray, lumen])                 # 1 nm off the spline
    history = SegmentHistory(np.array([1e-12]), np.zeros(1))     # λ/(kA) = 1e-13 m < the gap
    assert term.gaps(x)[0][0] > 1e-13 and term.in_contact(x, 0.0, history)[0]
    force = term.nodal_forces(x, Control(), history)[0]
    assert np.linalg.norm(force) == pytest.approx(1e-12, rel=1e-9)


def test_a_contact_history_that_never_settles_says_so():
    """A term whose history never settles: the step fails naming the history, not a
    pressure maximum."""
    from warpballoon.materials import make_material
    from warpballoon.model import Term
    from warpballoon.setups import sphere_model
    from warpballoon.solvers.loadstep import StepFailed

    class Restless(Term):
        name = "restless"

        def add_forces(self, x, f, energy, control, history):
            pass

        def hessian_blocks(self, x, control, history):
            return np.zeros((0, 3, 3)), np.zeros((0, 1), int)

        def commit(self, x, control, history):
            return history, 1.0

    model = sphere_model(1.0, 1e-2, make_material("neo_hookean", c10=1e5), 4, extra_terms=[Restless()])
    with pytest.raises(StepFailed, match="did not settle in 8 solves"):
        continuation(model, model.initial_state(), "pressure", [100.0], max_cutbacks=1)


@pytest.mark.parametrize("scene, sets, message", [
    (plates, ["contact=exact"], "contact must be one of"),
    (plates, ["contact=augmented", "contact_tolerance=0"], "contact_tolerance"),
    (plates, ["contact=augmented", "contact_tolerance=-1e-3"], "contact_tolerance"),
    (plates, ["contact=augmented", "contact_tolerance=1.5"], "contact_tolerance"),
    (plates, ["contact=augmented", "contact_tolerance=nan"], "contact_tolerance"),
    (plates, ["contact_tolerance=1e-4"], "contact=augmented"),
    (cwl, ["tissue=compliant", "contact=augmented"], "wall law"),
    (cwl, ["tissue=continuum", "lumen_curve=bezier"], "lumen_curve must be"),
    (cwl, ["lumen_curve=spline"], "tissue=continuum"),
    (cwl, ["contact_offset=true"], "tissue=continuum"),
])
def test_bad_contact_input_is_refused_before_anything_is_written(tmp_path, scene, sets, message):
    with pytest.raises(BadInput, match=message):
        check_parameters(scene, sets)
    with pytest.raises(ValueError):
        execute(scene, sets, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists() or not any((tmp_path / "run").iterdir())


def test_terms_refuse_a_bad_enforcement():
    mesh = disk(1.0, 2)
    plate = Plane((0.0, 0.0, 1.0), (0.0, 0.0, -1.0))
    for kwargs in ({"enforcement": "lagrange"}, {"enforcement": "augmented"},
                   {"enforcement": "augmented", "tolerance": 0.0}, {"enforcement": "augmented", "tolerance": np.nan}):
        with pytest.raises(ValueError):
            ContactTerm(mesh, plate, **kwargs)
        with pytest.raises(ValueError):
            SegmentContactTerm([0], [1.0], [1, 2, 3, 4], 1.0, 1.0, **kwargs)
    with pytest.raises(ValueError, match="symmetry planes"):
        SegmentContactTerm([0], [1.0], [1, 2, 3, 4], 1.0, 1.0, curve="spline")
    with pytest.raises(ValueError, match="master curve"):
        SegmentContactTerm([0], [1.0], [1, 2, 3, 4], 1.0, 1.0, curve="nurbs")
    for thickness in (0.0, -1e-6, np.nan):
        with pytest.raises(ValueError, match="thickness"):
            SegmentContactTerm(np.arange(mesh.n_nodes), mesh.nodal_areas(), [90, 91, 92, 93], 1.0, 1.0,
                               offset_mesh=mesh, thickness=thickness)
    with pytest.raises(ValueError, match="every node"):
        SegmentContactTerm([0], [1.0], [90, 91, 92, 93], 1.0, 1.0, offset_mesh=mesh, thickness=1e-6)
