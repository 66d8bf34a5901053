"""The Model's contracts: the abstract Term and contact protocols, every term on a body
other than the first (node offsets), and closing a Model (threads and memory)."""

from __future__ import annotations

import inspect
import subprocess
import sys
import threading

import numpy as np
import pytest

from warpballoon import mesh as meshes
from warpballoon import solid
from warpballoon.bending import BendingTerm
from warpballoon.colliders import Plane
from warpballoon.contact import ContactTerm
from warpballoon.loads import PressureTerm
from warpballoon.materials import URETHRA_AVERAGE, NeoHookean
from warpballoon.membrane import MembraneTerm
from warpballoon.model import Body, ContactTermBase, Control, Model, Term
from warpballoon.node_segment import SegmentContactTerm
from warpballoon.setups import sphere_model
from warpballoon.springs import SpringTerm

MAT = NeoHookean(1e5)


def _segment_term():
    """Slaves 0..5 on a circle of radius 0.9, masters 6..13 on a polyline at radius 1."""
    th = np.linspace(0.05, 1.5, 6)
    tm = np.linspace(0.0, 1.57, 8)
    x = np.zeros((14, 3))
    x[:6, :2] = 0.9 * np.column_stack([np.cos(th), np.sin(th)])
    x[6:, :2] = np.column_stack([np.cos(tm), np.sin(tm)])
    return SegmentContactTerm(np.arange(6), np.full(6, 1e-2), np.arange(6, 14), 1e3, 0.5), x


def test_term_requires_forces_and_hessian():
    with pytest.raises(TypeError, match="abstract"):
        Term()

    class NoHessian(Term):
        def add_forces(self, x, f, energy, control, history):
            pass

    with pytest.raises(TypeError, match="hessian_blocks"):
        NoHessian()
    with pytest.raises(TypeError, match="abstract"):
        ContactTermBase()
    assert {"add_forces", "hessian_blocks"} <= Term.__abstractmethods__


def test_every_term_instantiates_and_has_the_optional_hooks():
    m = meshes.sphere(0.01, 3, 1)
    tm = solid.tissue_sector(1.111e-3, 0.0, 12, 0.25e-3, 4.352e-3, 6, 2, 3)
    terms = [MembraneTerm(m, MAT, 1e-4), MembraneTerm(m, MAT, 1e-4, threads=2, name="m2"), SpringTerm(m, MAT, 1e-4),
             BendingTerm(m, MAT, 1e-4), PressureTerm(m), ContactTerm(m, Plane((0, 0, 0.02), (0, 0, -1.0))),
             _segment_term()[0], solid.TissueTerm(tm, URETHRA_AVERAGE, 1.306, 1e-5),
             solid.LumenPressureTerm(tm, 1e-5)]
    for t in terms:
        assert isinstance(t, Term) and not inspect.isabstract(type(t))
        assert isinstance(t, ContactTermBase) == isinstance(t, (ContactTerm, SegmentContactTerm))
        t.close()
        t.close()  # idempotent

    def concrete(cls):
        for sub in cls.__subclasses__():
            if sub.__module__.startswith("warpballoon.") and not inspect.isabstract(sub):
                yield sub
            yield from concrete(sub)

    assert set(concrete(Term)) <= {type(t) for t in terms}  # every term of the package is built above


def test_both_contact_terms_share_one_protocol():
    for name in ("gaps", "node_gaps", "nodal_forces", "initial_penetration"):
        a = inspect.signature(getattr(ContactTerm, name))
        b = inspect.signature(getattr(SegmentContactTerm, name))
        assert list(a.parameters) == list(b.parameters), name
        assert [p.default for p in a.parameters.values()] == [p.default for p in b.parameters.values()], name
    seg, x = _segment_term()
    assert isinstance(seg, ContactTermBase) and issubclass(ContactTerm, ContactTermBase)
    g, n = seg.gaps(x)
    nodes, g2 = seg.node_gaps(x, 0.0)
    assert np.array_equal(nodes, np.arange(6)) and np.array_equal(g, g2)
    assert np.all(g > 0) and np.allclose(np.linalg.norm(n, axis=1), 1.0) and np.all(n[:, 2] == 0.0)
    # the normal is the gap's gradient in the slave's position
    h = 1e-7
    for d in range(2):
        xp, xm = x.copy(), x.copy()
        xp[:6, d] += h
        xm[:6, d] -= h
        assert np.allclose((seg.gaps(xp)[0] - seg.gaps(xm)[0]) / (2 * h), n[:, d], atol=1e-6)
    seg.initial_penetration(x)
    f = seg.nodal_forces(x, Control(), None)
    assert f.shape == (len(seg.force_nodes), 3) and not f.any()
    xin = x.copy()
    xin[2, :2] *= 1.2                                   # slave 2 pushed past the polyline
    f = seg.nodal_forces(xin)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * np.abs(f).max()  # equal and opposite
    with pytest.raises(ValueError, match="node 2"):
        seg.initial_penetration(xin)
    # a state without this term's history commits from the one it would start with
    committed, change = seg.commit(xin, Control(), None)
    assert change == 0.0 and np.array_equal(committed.window, seg.initial_history(xin, Control()).window)


def test_loadstep_does_not_import_the_contact_module():
    code = "import sys, warpballoon.solvers.loadstep; print('warpballoon.contact' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"


def _two_bodies(term_b, mesh_b, mesh_a):
    """A Model with ``mesh_a`` first and ``term_b`` on ``mesh_b`` second."""
    return Model([Body("a", mesh_a), Body("b", mesh_b)], [term_b])


@pytest.mark.parametrize("kind", ["springs", "bending"])
def test_springs_and_bending_on_a_second_body(kind, rng):
    mb = meshes.sphere(0.01, 3, 1)
    ma = meshes.disk(0.02, 2)
    planes = [(np.zeros(3), np.eye(3)[k]) for k in range(3)]

    def make(first):
        if kind == "springs":
            return SpringTerm(mb, MAT, 1e-4, first_node=first)
        return BendingTerm(mb, MAT, 1e-4, planes, first_node=first)

    alone = Model(mb, [make(0)])
    both = _two_bodies(make(ma.n_nodes), mb, ma)
    xb = mb.vertices * 1.2 + 1e-4 * rng.standard_normal(mb.vertices.shape)
    x = np.concatenate([ma.vertices, xb])
    e0, f0 = alone.energy_forces(xb, project=False)
    e1, f1 = both.energy_forces(x, project=False)
    assert e0 > 0 and e1 == e0
    assert np.array_equal(f1[ma.n_nodes:], f0) and not f1[:ma.n_nodes].any()
    b0, n0 = alone.terms[0].hessian_blocks(alone.to_device(xb), Control(), None)
    b1, n1 = both.terms[0].hessian_blocks(both.to_device(x), Control(), None)
    assert np.array_equal(b0, b1) and np.array_equal(n1, n0 + ma.n_nodes)


def test_close_releases_the_membrane_threads():
    m = sphere_model(0.01, 1e-4, MAT, 4, threads=2)
    m.energy_forces(m.mesh.vertices * 1.1)
    # the pool's own threads: other tests' threads may come and go meanwhile
    workers = list(m.terms[0]._pool._threads)
    assert workers and all(t.is_alive() for t in workers)
    with m as same:
        assert same is m
    assert m.closed and not any(t.is_alive() for t in workers)
    m.close()  # idempotent
    with pytest.raises(RuntimeError):
        m.energy_forces(m.mesh.vertices)

    class Bare:  # a term by duck typing only, without close()
        name = "bare"

        def add_forces(self, x, f, energy, control, history):
            pass

    Model(m.mesh, [Bare()]).close()


def _rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_fifty_models_built_and_closed_keep_threads_and_memory_flat():
    """Each closed Model takes its threads with it: the count stays flat however many
    Models a process builds (a sweep worker builds hundreds), and so does the memory
    (measured: under 3 MB of growth over 45 Models after a warm-up of 5)."""
    control = Control(pressure=1.0)
    threads, rss = [], []
    for _ in range(50):
        with sphere_model(0.01, 1e-4, MAT, 6, threads=2) as m:
            x = m.mesh.vertices * 1.1
            m.energy_forces(x)
            m.reduced_hessian(x, control, {})
        threads.append(threading.active_count())
        rss.append(_rss_mb())
    assert max(threads[5:]) <= threads[4]
    assert rss[-1] - rss[4] < 50.0
