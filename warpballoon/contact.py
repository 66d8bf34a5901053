"""Contact between membrane nodes and a rigid collider, with Coulomb friction (Warp, float64).

Normal contact is a penalty energy on the penetration g = max(0, −d) of each node,

    E_n = ½ kᵢ g²,

with nodal stiffness kᵢ (N/m) chosen from an expected contact pressure so that the largest
penetration stays below a stated depth (:meth:`ContactTerm.calibrated`).

Friction is incremental and history dependent, for quasi-static load stepping.  A node that
touches the collider gets an anchor — the point of the collider's surface where it touched
(where its path since the last converged step crossed the surface), fixed to the (moving)
body — and a tangential elastic–slip energy of its tangential offset
u from the anchor (measured in the tangent plane at the anchor):

    E_t = ½ κ kᵢ |u|²                       while κ kᵢ |u| ≤ μ Fₙ  (stick)
    E_t = μ Fₙ (|u| − μ Fₙ / (2 κ kᵢ))       otherwise            (slip: force μ Fₙ)

with the normal force Fₙ lagged from the last converged state and κ the tangential penalty
(the stick stiffness over the normal one, :data:`TANGENTIAL_PENALTY`).  κ regularises stick:
a sticking node drifts from its anchor by at most μ Fₙ/(κ kᵢ), which is μ/κ times its
penetration.  With κ = 1 that stick window is so narrow (μ times the penetration, a micrometre
in the plates scene) that Newton, whose slip tangent has no stiffness along the slip, steps
across it again and again (25–67 iterations a step in a deep squeeze); κ = 0.1 widens it
tenfold and changes the plates' force, radii and pressure by at most 1.6e-4 (μ = 0.5, all
stick; 2e-5 at μ = 0.1; κ = 0.01 moves them by 2e-3).  After each converged step
:meth:`ContactTerm.commit` moves the anchors of slipping nodes to where the slip leaves them,
anchors new contacts and releases nodes that lifted off; the load stepper re-solves until
nothing changes (the lagged fixed point).  μ = 0 is frictionless (no anchors at all) and
μ = inf is no-slip (the stick energy without a cap, with κ = 1: there is no kink).

Exact enforcement (``enforcement="augmented"``) adds a nodal multiplier λᵢ ≥ 0 (N), kept
in the history, and the normal energy becomes the augmented Lagrangian

    E_n = ⟨λᵢ − kᵢ d⟩₊² / (2 kᵢ)                   (the penalty when λᵢ = 0),

whose force on the node is the contact force r = ⟨λᵢ − kᵢ d⟩₊ along the normal.  Each
commit sets λᵢ ← r (Uzawa), and the load stepper solves the step again until no node's
multiplier moves by more than kᵢ·``tolerance``: then every node that carries a force lies
within ``tolerance`` of the surface, and none that lies off it carries one, whatever kᵢ
is (kᵢ only sets how fast the updates converge).  A node is in contact where its
multiplier is positive, and the committed multipliers are the contact forces in
equilibrium with the committed positions (:meth:`ContactTerm.nodal_forces`).  Friction
caps the tangential force at μλᵢ, as it does at μ times the lagged penalty force.
Units: m, N, J.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .colliders import Collider, ColliderParams, signed_distance, signed_distance_hessian
from .kernels import FORWARD_ONLY
from .mesh import Mesh
from .model import Control, ContactTermBase

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64

FREE, STICK, SLIP = 0, 1, 2
ENFORCEMENTS = ("penalty", "augmented")
TANGENTIAL_PENALTY = 0.1  # κ, the stick stiffness over the normal penalty stiffness (see above)


@wp.func
def wall_energy(delta: wp.float64, q: wp.array(dtype=wp.float64), psi: wp.array(dtype=wp.float64),
                step: wp.float64):
    """Energy per area Ψ(δ) and pressure q(δ) of a tabulated wall law: q linear between
    the samples (extrapolated past the last), Ψ its exact integral."""
    n = q.shape[0]
    j = wp.min(int(delta / step), n - 2)
    t = delta - f64(float(j)) * step
    slope = (q[j + 1] - q[j]) / step
    return psi[j] + q[j] * t + f64(0.5) * slope * t * t, q[j] + slope * t


@wp.func
def wall_stiffness(delta: wp.float64, q: wp.array(dtype=wp.float64), step: wp.float64):
    """Slope q'(δ) of the table segment that :func:`wall_energy` uses at δ."""
    n = q.shape[0]
    j = wp.min(int(delta / step), n - 2)
    return (q[j + 1] - q[j]) / step


@wp.struct
class NodeContacts:
    """What the contact kernels read besides the positions and the collider: per contact
    node the stiffness k, the friction cap, the anchors and the multiplier λ (from the
    history), the compliant wall's law table, the stick stiffness factor κ, whether it is
    no slip, and the Control's penalty scale (see :func:`node_energy`)."""

    k: wp.array(dtype=wp.float64)
    cap: wp.array(dtype=wp.float64)
    anchored: wp.array(dtype=int)
    anchor: wp.array(dtype=wp.vec3d)
    anchor_n: wp.array(dtype=wp.vec3d)
    lam: wp.array(dtype=wp.float64)
    law_q: wp.array(dtype=wp.float64)
    law_psi: wp.array(dtype=wp.float64)
    law_step: wp.float64
    scale: wp.float64
    tangential: wp.float64
    no_slip: int


@wp.func
def node_energy(p: wp.vec3d, c: ColliderParams, a: NodeContacts, j: int, reported: int):
    """Contact energy of contact node j at p and its gradient ∂E/∂p.

    Rigid collider: penalty ½ s k d² with k the nodal stiffness and s the Control's
    ``penalty_scale``; with a multiplier λ > 0 the augmented Lagrangian ⟨λ − s k d⟩₊²/(2 s k).
    Compliant wall (a law table with more than one sample): k is the node's area and the
    energy k Ψ(−d).  Friction: stick stiffness ``tangential`` · k.  ``reported`` = 1: the
    normal force is the multiplier itself (the committed contact force), no energy.
    """
    k, cap, lam, scale = a.k[j], a.cap[j], a.lam[j], a.scale
    d, n = signed_distance(p, c)
    e = f64(0.0)
    g = wp.vec3d()
    if reported == 1:
        g = -lam * n
    elif lam > f64(0.0):
        r = lam - scale * k * d
        if r > f64(0.0):
            e = r * r / (f64(2.0) * scale * k)
            g = -r * n
    elif d < f64(0.0):
        if a.law_q.shape[0] > 1:
            psi, q = wall_energy(-d, a.law_q, a.law_psi, a.law_step)
            e = k * psi
            g = -k * q * n
        else:
            e = f64(0.5) * scale * k * d * d
            g = scale * k * d * n
    if a.anchored[j] == 1:
        u = p - c.offset - a.anchor[j]
        ut = u - a.anchor_n[j] * wp.dot(u, a.anchor_n[j])
        m = wp.length(ut)
        kt = a.tangential * k
        if a.no_slip == 1 or kt * m <= cap:
            e += f64(0.5) * kt * m * m
            g += kt * ut
        else:
            e += cap * (m - cap / (f64(2.0) * kt))
            g += ut * (cap / m)
    return e, g


@wp.kernel
def contact_forces_kernel(x: wp.array(dtype=wp.vec3d), nodes: wp.array(dtype=int), c: ColliderParams,
                          a: NodeContacts, reported: int, energy: wp.array(dtype=wp.float64),
                          f: wp.array(dtype=wp.vec3d)):
    j = wp.tid()
    i = nodes[j]
    e, g = node_energy(x[i], c, a, j, reported)
    if e != f64(0.0):
        wp.atomic_add(energy, 0, e)
    f[i] = f[i] - g


@wp.kernel
def contact_hessian_kernel(x: wp.array(dtype=wp.vec3d), nodes: wp.array(dtype=int), c: ColliderParams,
                           a: NodeContacts, hess: wp.array3d(dtype=wp.float64)):
    """3×3 nodal Hessian of :func:`node_energy`, in closed form.

    Normal part, with n = ∇d and ∇n = ∇²d from :func:`signed_distance_hessian`:
    penalty ½ s k d² → s k (n nᵀ + d ∇n); augmented, r = λ − s k d > 0 → s k n nᵀ − r ∇n;
    compliant wall k Ψ(−d) → k (q'(−d) n nᵀ − q(−d) ∇n),
    q' the slope of the table segment in use.  Friction part: κ k P (stick) or
    (μFₙ/|u|)(P − t tᵀ) (slip), P = I − nₐ nₐᵀ.  After each commit a slipping node sits
    exactly on the stick–slip kink κ k·m = cap; the Hessian takes one branch there (a
    difference across it would average the branches, and Newton would converge only
    linearly)."""
    j = wp.tid()
    i = nodes[j]
    k, scale = a.k[j], a.scale
    d, n, hd = signed_distance_hessian(x[i], c)
    hn = wp.mat33d()
    if a.lam[j] > f64(0.0):
        r = a.lam[j] - scale * k * d
        if r > f64(0.0):
            hn = wp.outer(n, n) * (scale * k) - hd * r
    elif d < f64(0.0):
        if a.law_q.shape[0] > 1:
            psi, q = wall_energy(-d, a.law_q, a.law_psi, a.law_step)
            hn = (wp.outer(n, n) * wall_stiffness(-d, a.law_q, a.law_step) - hd * q) * k
        else:
            hn = (wp.outer(n, n) + hd * d) * (scale * k)
    for r in range(3):
        for col in range(3):
            hess[j, r, col] = hn[r, col]
    if a.anchored[j] == 1:
        na = a.anchor_n[j]
        u = x[i] - c.offset - a.anchor[j]
        ut = u - na * wp.dot(u, na)
        m = wp.length(ut)
        proj = wp.identity(n=3, dtype=wp.float64) - wp.outer(na, na)
        kt = a.tangential * k
        h = proj * kt
        if a.no_slip == 0 and kt * m > a.cap[j]:
            t = ut / m
            h = (proj - wp.outer(t, t)) * (a.cap[j] / m)
        for r in range(3):
            for col in range(3):
                hess[j, r, col] = hess[j, r, col] + h[r, col]


@dataclass
class ContactHistory:
    """What a contact term carries from one converged step to the next, per contact node:
    ``k`` the stiffness (N/m; for a compliant wall the lagged nodal area, m²),
    ``anchored``/``anchor``/``anchor_n`` the friction anchors (body-fixed points, m, and
    their normals), ``normal_force`` (N, lagged), ``status`` (FREE/STICK/SLIP),
    ``previous`` (body-fixed positions at the last commit, m) and ``load`` (its load
    parameter); ``origin`` the body-fixed positions where the step being solved started (the
    last commit at an earlier load), ``gaps`` the gaps (m) at the starts of this step and the
    one before, ``gap_loads`` their loads (nan where unknown); ``multiplier`` the
    augmented-Lagrangian multipliers (N; zero under a penalty).  Never changed in place."""

    k: np.ndarray
    anchored: np.ndarray
    anchor: np.ndarray
    anchor_n: np.ndarray
    normal_force: np.ndarray
    status: np.ndarray
    previous: np.ndarray
    load: float
    origin: np.ndarray
    gaps: np.ndarray
    gap_loads: np.ndarray
    multiplier: np.ndarray
    _device: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # the kernels' args, lazily

    def node_contacts(self, term: "ContactTerm") -> NodeContacts:
        """The kernels' :class:`NodeContacts` of ``term`` with this history, made once per
        history (Warp copies); the caller sets its ``scale`` before each launch."""
        if not self._device:
            cap = np.zeros_like(self.normal_force) if term.no_slip else term.friction * self.normal_force
            anchored = self.anchored if term.friction > 0 else np.zeros_like(self.anchored)
            dev = term.device
            a = NodeContacts()
            a.k, a.cap = wp.array(self.k, dtype=f64, device=dev), wp.array(cap, dtype=f64, device=dev)
            a.anchored = wp.array(anchored, dtype=int, device=dev)
            a.anchor = wp.array(self.anchor, dtype=wp.vec3d, device=dev)
            a.anchor_n = wp.array(self.anchor_n, dtype=wp.vec3d, device=dev)
            a.lam = wp.array(self.multiplier, dtype=f64, device=dev)
            a.law_q, a.law_psi, a.law_step = term.law_q, term.law_psi, f64(term.law_step)
            a.tangential, a.no_slip = f64(term.tangential_penalty), term.no_slip
            self._device["args"] = a
        return self._device["args"]


class ContactTerm(ContactTermBase):
    """Contact of the nodes ``nodes`` (default all) of ``mesh`` with one ``collider``,
    posed by the Control's load parameter.

    ``friction`` is the Coulomb coefficient μ ≥ 0 (``float('inf')`` for no-slip).
    ``stiffness`` is the nodal penalty stiffness, N/m (scalar or per node); usually set
    by :meth:`calibrated` instead.  ``tangential_penalty`` is κ, the stick stiffness as a
    fraction of it at finite μ (module docstring).  ``first_node`` is the global number of the mesh's node 0
    in a Model of several bodies: ``nodes`` are the mesh's own numbers, :attr:`nodes_np`
    (and everything the term reports) the Model's, ``nodes + first_node``; positions x are
    always the Model's.

    ``enforcement`` is ``"penalty"`` or ``"augmented"`` (exact, to ``tolerance`` m: the
    module docstring); the stiffness then only regularises.
    """

    name = "contact"

    def __init__(self, mesh: Mesh, collider: Collider, friction: float = 0.0, stiffness=1.0,
                 nodes=None, wall: "WallLaw | None" = None, device=None, name: str = "contact",
                 first_node: int = 0, tangential_penalty: float = TANGENTIAL_PENALTY,
                 enforcement: str = "penalty", tolerance: float | None = None):
        self.augmented, self.tolerance = check_enforcement(enforcement, tolerance)
        if self.augmented and wall is not None:
            raise ValueError("a compliant wall's law is its contact physics: it takes no augmented enforcement")
        friction = float(friction)
        if not (friction >= 0.0):
            raise ValueError(f"friction coefficient must be >= 0 (inf for no-slip), got {friction}")
        if not (np.isfinite(float(tangential_penalty)) and float(tangential_penalty) > 0.0):
            raise ValueError(f"tangential_penalty (stick stiffness over the normal penalty) must be positive, "
                             f"got {tangential_penalty}")
        # no slip has no kink to regularise: it keeps the normal stiffness
        self.tangential_penalty = 1.0 if np.isinf(friction) else float(tangential_penalty)
        if wall is not None and friction > 0:
            raise ValueError("a compliant wall is frictionless here: give friction = 0 with a wall law")
        self.name = name
        self.wall = wall
        self.law_q = wp.array(wall.pressure if wall else np.zeros(1), dtype=f64, device=device)
        self.law_psi = wp.array(wall.energy if wall else np.zeros(1), dtype=f64, device=device)
        self.law_step = float(wall.step) if wall else 1.0
        self.mesh, self.collider, self.device = mesh, collider, device
        self.friction = friction
        self.no_slip = int(np.isinf(friction))
        self.first_node = int(first_node)
        if self.first_node < 0:
            raise ValueError(f"first_node must be >= 0, got {first_node}")
        local = np.arange(mesh.n_nodes) if nodes is None else np.asarray(nodes, int).ravel()
        if len(local) and (local.min() < 0 or local.max() >= mesh.n_nodes or len(np.unique(local)) != len(local)):
            raise ValueError("contact nodes must be distinct nodes of the mesh")
        self.local_nodes = local                    # the mesh's numbers (its nodal areas)
        self.nodes_np = local + self.first_node     # the Model's numbers (positions, forces)
        self.nodes = wp.array(self.nodes_np, dtype=int, device=device)
        m = len(self.nodes_np)
        if wall is not None:  # the nodal coefficient is the node's area, updated at each commit
            stiffness = mesh.nodal_areas()[self.local_nodes]
        self.k_np = np.broadcast_to(np.asarray(stiffness, float), (m,)).copy()

    def _nodal_areas(self, x: np.ndarray) -> np.ndarray:
        """Current lumped areas (m²) of the contact nodes, x the Model's positions."""
        body = x[self.first_node:self.first_node + self.mesh.n_nodes]
        return self.mesh.nodal_areas(body)[self.local_nodes]

    # ---- parameters (chosen while building the model, before a run) ------------------
    def calibrated(self, x: np.ndarray, pressure: float, penetration: float) -> "ContactTerm":
        """This term with kᵢ such that a contact pressure ``pressure`` (Pa) on the current
        nodal area (at the Model's positions ``x``, m) gives half the allowed
        ``penetration`` (m); the term itself is left as it is."""
        if self.wall is not None:
            raise ValueError("a compliant wall sets its own stiffness: calibrate only rigid contact")
        if penetration <= 0 or not np.isfinite(penetration):
            raise ValueError(f"allowed penetration must be positive, got {penetration}")
        term = copy.copy(self)
        term.k_np = 2.0 * abs(pressure) * self._nodal_areas(x) / penetration
        return term

    # ---- history (anchors, lagged normal force, stick/slip) -------------------------
    def path_dependent(self) -> bool:
        """Frictionless penalty contact on a rigid collider keeps only bookkeeping in its
        history (the touch-down predictor's gaps): its equilibrium is the load's alone.
        Friction's anchors, the multipliers and a compliant wall's lagged areas are not."""
        return self.friction > 0 or self.augmented or self.wall is not None

    def initial_history(self, x: np.ndarray, control) -> ContactHistory:
        m = len(self.nodes_np)
        return ContactHistory(k=self.k_np.copy(), anchored=np.zeros(m, np.int32), anchor=np.zeros((m, 3)),
                              anchor_n=np.zeros((m, 3)), normal_force=np.zeros(m), status=np.zeros(m, np.int32),
                              previous=np.full((m, 3), np.nan), load=np.nan, origin=np.full((m, 3), np.nan),
                              gaps=np.full((2, m), np.nan), gap_loads=np.full(2, np.nan), multiplier=np.zeros(m))

    def commit(self, x: np.ndarray, control, history: ContactHistory) -> tuple[ContactHistory, float]:
        """The history after converged positions x: anchors, lagged normal forces and
        stick/slip, and how much it changed — the number of nodes that touched or lifted
        off plus the largest change of a nodal tangential force relative to the largest
        normal force (0 when nothing changed); with augmented enforcement the multipliers
        too, and while a multiplier moves by more than k·tolerance the largest such move
        over k·tolerance (≥ 1) is added."""
        h = {name: np.array(getattr(history, name)) for name in
             ("k", "anchored", "anchor", "anchor_n", "normal_force", "status", "previous", "origin", "gaps",
              "gap_loads", "multiplier")}
        load = control.load
        offset = self.collider.offset_at(load)
        p = x[self.nodes_np]
        d, n = self.collider.query(p, load)
        if self.friction > 0 and load != history.load:  # a step's first commit: where it started (anchoring)
            h["origin"] = h["previous"]
            known = np.all(np.isfinite(h["origin"]), axis=1)
            start = np.full(len(d), np.nan)
            if known.any():
                start[known] = self.collider.query(h["origin"][known] + offset, load)[0]
            h["gaps"] = np.stack([h["gaps"][1], start])
            h["gap_loads"] = np.array([h["gap_loads"][1], history.load])
        k = h["k"]
        force = np.maximum(h["multiplier"] - k * d, 0.0) if self.augmented else None
        touching = force > 0.0 if self.augmented else d < 0.0
        changed = 0.0
        if self.augmented:
            violation = float(np.max(np.abs(force - h["multiplier"]) / k, initial=0.0))
            # not (≤): a NaN violation (a zero stiffness) must not read as settled
            changed = 0.0 if violation <= self.tolerance else violation / self.tolerance
            h["multiplier"] = force
        if self.wall is not None:
            # the wall pushes on the balloon's current area: lag the nodal areas like the
            # friction state, so a converged step has them consistent with its shape
            area = self._nodal_areas(x)
            if touching.any():
                changed = float(np.max(np.abs(area - k)[touching]) / np.max(area[touching]))
            h["k"] = k = area
        fn = force if self.augmented else self._penalty_forces(d, k)
        if self.friction > 0:
            body = p - offset
            new = touching & (h["anchored"] == 0)
            lifted = ~touching & (h["anchored"] == 1)
            changed += float(np.count_nonzero(new) + np.count_nonzero(lifted))
            self._anchor(h, new, body, d, offset, load)
            h["anchored"][lifted] = 0
            u = body - h["anchor"]
            ut = u - h["anchor_n"] * np.sum(u * h["anchor_n"], 1, keepdims=True)
            m = np.linalg.norm(ut, axis=1)
            kt = self.tangential_penalty * k
            cap_old = np.full_like(fn, np.inf) if self.no_slip else self.friction * h["normal_force"]
            ft_old = np.minimum(kt * m, cap_old)
            cap = np.full_like(fn, np.inf) if self.no_slip else self.friction * fn
            slip = touching & ~new & (kt * m > cap)
            if np.any(slip):
                keep = (cap[slip] / (kt[slip] * m[slip]))[:, None]
                h["anchor"][slip] += ut[slip] * (1.0 - keep)
            ft_new = np.where(touching, np.minimum(kt * m, cap), 0.0)
            scale = max(float(fn.max(initial=0.0)), 1e-300)
            changed += float(np.max(np.abs(ft_new - ft_old)[touching], initial=0.0) / scale)
            h["status"] = np.where(touching, np.where(slip, SLIP, STICK), FREE).astype(np.int32)
        else:
            h["status"] = np.where(touching, SLIP, FREE).astype(np.int32)
        h["previous"], h["load"] = p - offset, float(load)
        if self.friction > 0 and not self.no_slip and not self.augmented:
            # under exact contact the multipliers' own criterion bounds the change of the cap
            changed += float(np.max(np.abs(fn - h["normal_force"]), initial=0.0) /
                             max(float(fn.max(initial=0.0)), 1e-300))
        h["normal_force"] = fn
        return ContactHistory(**h), changed

    def _anchor(self, h: dict, new: np.ndarray, body: np.ndarray, d: np.ndarray, offset, load: float) -> None:
        """Anchor the nodes ``new`` (a mask) of the history arrays ``h`` where their path from
        the step's start to the body-fixed positions ``body`` (gaps ``d``) met the surface.

        A node arriving at a smooth surface meets it tangentially: near the contact edge its
        gap falls as the square of the distance, so √g falls linearly in the load.  The
        secant of √g through the starts of this step and the last one puts the arrival at a
        fraction t of the step, and the anchor at that fraction of the path (the solve let
        the node slide frictionless for the rest of the step).  A straight line between the
        step's ends would put every arrival at the step's end, where the gap is only the
        small penetration: the material would slide frictionless through its whole arrival
        step (a first-order error in the step, 1.6 % of λα near the pole of a neo-Hookean
        balloon at stretch 2 with 2.5 mm steps).  Without two earlier gaps, or where they do
        not close, the straight line."""
        start = h["origin"]
        touch = body.copy()
        known = new & np.all(np.isfinite(start), axis=1)
        if known.any():
            g0 = h["gaps"][1][known]
            t = np.clip(g0 / np.maximum(g0 - d[known], 1e-300), 0.0, 1.0)
            ga, (la, lb) = h["gaps"][0][known], h["gap_loads"]
            closing = np.isfinite(ga) & (ga > g0) & (g0 > 0.0) & (lb > la) & (load > lb)
            if closing.any():
                ra, rb = np.sqrt(ga[closing]), np.sqrt(g0[closing])
                arrival = lb + (lb - la) * rb / (ra - rb)
                t[closing] = np.clip((arrival - lb) / (load - lb), 0.0, 1.0)
            touch[known] = start[known] + t[:, None] * (body[known] - start[known])
        d_touch, n_touch = self.collider.query(touch[new] + offset, load)
        h["anchor"][new] = touch[new] - d_touch[:, None] * n_touch
        h["anchor_n"][new] = n_touch
        h["anchored"][new] = 1

    def repass(self, committed: ContactHistory, used: ContactHistory) -> ContactHistory:
        """The history to solve a step again from: ``committed``'s normal forces and new
        anchors, but every node anchored in ``used`` keeps its anchor from ``used``.  The
        commit moves a sliding node's anchor to trail it by the cap; solved again from
        there, friction would oppose the node's motion since the last pass, not since the
        step's start, and a node that the next pass carries back a little would slide out
        and back (backward Euler is over the step: the slip is the step's)."""
        if used is None or self.friction == 0:
            return committed
        keep = (used.anchored == 1) & (committed.anchored == 1)
        anchor, anchor_n = committed.anchor.copy(), committed.anchor_n.copy()
        anchor[keep], anchor_n[keep] = used.anchor[keep], used.anchor_n[keep]
        return dataclasses.replace(committed, anchor=anchor, anchor_n=anchor_n)

    # ---- active set and predictor ---------------------------------------------------
    def penalty_contacts(self, x: np.ndarray, load: float) -> int:
        if self.wall is not None:  # a compliant wall is physics: penalty_scale leaves it alone
            return 0
        return int(np.count_nonzero(self.gaps(x, load)[0] < 0.0))

    def correct_prediction(self, before, load_before, last, load_last, guess, load):
        """Where the contact edge will be: a membrane meets a smooth surface tangentially,
        so near the edge the gap grows as the square of the distance from it, and the
        square root of a free node's gap falls linearly as the edge advances.  A secant
        extrapolation of the gap itself (of the positions) puts every node near the edge
        into contact too early; Newton, whose stiff penalty springs hold an over-predicted
        patch flat, then releases it about one ring of nodes per iteration (the iterations
        grew with the mesh).  Of the nodes free at both converged states, those for which
        (√g_last + s (√g_last − √g_before)), s = (load − load_last)/(load_last −
        load_before), is ≤ 0 get the penetration of the nodes that touched during the last
        step (the typical penalty depth of a new contact), and those the secant puts into
        contact although it is positive get its square as their gap.  All other nodes keep
        the secant prediction."""
        g_a, _ = self.collider.query(before[self.nodes_np], load_before)
        g_b, _ = self.collider.query(last[self.nodes_np], load_last)
        g, n = self.collider.query(guess[self.nodes_np], load)
        free = (g_a > 0.0) & (g_b > 0.0)
        s = (load - load_last) / (load_last - load_before)
        root = np.sqrt(np.where(free, g_b, 0.0)) * (1.0 + s) - s * np.sqrt(np.where(free, g_a, 0.0))
        touching = free & (root <= 0.0)
        lifting = free & (root > 0.0) & (g <= 0.0)
        if not (touching.any() or lifting.any()):
            return None
        new = (g_a > 0.0) & (g_b < 0.0)
        depth = np.median(g_b[new]) if new.any() else (np.median(g_b[g_b < 0.0]) if np.any(g_b < 0.0) else 0.0)
        target = np.where(touching, depth, root * root)
        moved = touching | lifting
        return self.nodes_np[moved], ((target - g)[moved])[:, None] * n[moved]

    # ---- energy terms ---------------------------------------------------------------
    def _inputs(self, x, control, history: ContactHistory) -> list:
        a = history.node_contacts(self)
        a.scale = f64(control.penalty_scale)
        return [x, self.nodes, self.collider.params_at(control.load), a]

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control, history: ContactHistory,
                   reported: int = 0) -> None:
        wp.launch(contact_forces_kernel, dim=len(self.nodes_np),
                  inputs=self._inputs(x, control, history) + [reported, energy, f], device=self.device)

    def hessian_blocks(self, x: wp.array, control, history: ContactHistory) -> tuple[np.ndarray, np.ndarray]:
        hb = wp.empty((len(self.nodes_np), 3, 3), dtype=f64, device=self.device)
        wp.launch(contact_hessian_kernel, dim=len(self.nodes_np), inputs=self._inputs(x, control, history) + [hb],
                  device=self.device)
        return hb.numpy(), self.nodes_np[:, None]

    # ---- observables (the contact protocol, warpballoon.model.ContactTermBase) ----------
    @property
    def contact_nodes(self) -> np.ndarray:
        return self.nodes_np

    @property
    def force_nodes(self) -> np.ndarray:
        """The contact nodes: the collider is rigid."""
        return self.nodes_np

    def gaps(self, x: np.ndarray, load: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (m) and normals of the contact nodes at positions x, with the
        collider posed at ``load``."""
        return self.collider.query(x[self.nodes_np], load)

    def nodal_forces(self, x: np.ndarray, control: Control | None = None,
                     history: ContactHistory | None = None) -> np.ndarray:
        """Force (N) the collider exerts on each contact node, normal and friction, (m, 3),
        under ``control`` (default: no load) with ``history`` (default: the initial one,
        no friction anchors).  With augmented enforcement the normal force is the
        history's multiplier (the force the committed positions are in equilibrium with)."""
        control = Control() if control is None else control
        history = self.initial_history(x, control) if history is None else history
        xw = wp.array(x, dtype=wp.vec3d, device=self.device)
        f = wp.zeros(len(x), dtype=wp.vec3d, device=self.device)
        e = wp.zeros(1, dtype=f64, device=self.device)
        self.add_forces(xw, f, e, control, history, reported=int(self.augmented))
        return f.numpy()[self.nodes_np]

    def normal_forces(self, x: np.ndarray, gaps: np.ndarray, load: float = 0.0,
                      history: ContactHistory | None = None) -> np.ndarray:
        """The normal force (N) on each contact node from its gaps: the multiplier
        (augmented), the wall's pressure times the lagged area, or the penalty k·⟨−g⟩."""
        history = self.initial_history(x, Control()) if history is None else history
        return np.asarray(history.multiplier, float) if self.augmented else self._penalty_forces(gaps, history.k)

    def _penalty_forces(self, d: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Normal force (N) of the penalty or the wall law at gaps d with nodal k."""
        if self.wall is None:
            return np.where(d < 0.0, -k * d, 0.0)
        return np.where(d < 0.0, k * self.wall.pressure_at(np.maximum(-d, 0.0)), 0.0)

    def stick_drift(self, x: np.ndarray, load: float, history: ContactHistory) -> float:
        """Largest tangential distance (m) of a sticking node from its anchor."""
        stick = history.status == STICK
        if not stick.any():
            return 0.0
        u = x[self.nodes_np][stick] - self.collider.offset_at(load) - history.anchor[stick]
        n = history.anchor_n[stick]
        ut = u - n * np.sum(u * n, 1, keepdims=True)
        return float(np.linalg.norm(ut, axis=1).max())

    def initial_penetration(self, x: np.ndarray, load: float = 0.0) -> None:
        """Raise ValueError if a contact node at positions ``x`` already lies inside the
        collider posed at ``load``."""
        d, _ = self.gaps(x, load)
        inside = np.flatnonzero(d < 0)
        if len(inside):
            i = int(self.nodes_np[inside[np.argmin(d[inside])]])
            raise ValueError(f"{len(inside)} membrane node(s) start inside the {self.collider.name} collider "
                             f"(deepest: node {i}, {-d.min():.3g} m inside); move the collider or the mesh")


def check_enforcement(enforcement: str, tolerance: float | None) -> tuple[bool, float | None]:
    """(augmented?, tolerance in m) of a contact term's ``enforcement`` and ``tolerance``;
    ValueError for an unknown enforcement, or an augmented one without a finite positive
    tolerance."""
    if enforcement not in ENFORCEMENTS:
        raise ValueError(f"contact enforcement must be one of {ENFORCEMENTS}, got {enforcement!r}")
    if enforcement == "penalty":
        return False, None
    tolerance = float("nan") if tolerance is None else float(tolerance)
    if not (np.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f"augmented contact needs a positive gap tolerance (m), got {tolerance}")
    return True, tolerance


class WallLaw:
    """A compliant wall: contact pressure q(δ) (Pa) at penetration δ (m), sampled at
    δ = 0, step, 2 step, …; linear between samples and past the last.  The contact energy
    of a node is its area times Ψ(δ) = ∫ q dδ, so the wall's reaction is exactly the
    gradient of an energy like every other term."""

    def __init__(self, step: float, pressure):
        q = np.asarray(pressure, float)
        if not (np.isfinite(step) and step > 0) or q.ndim != 1 or len(q) < 2:
            raise ValueError("a wall law needs a positive step and at least two pressure samples")
        if q[0] != 0.0 or np.any(np.diff(q) < 0) or not np.all(np.isfinite(q)):
            raise ValueError("wall pressure must start at 0 and not decrease with penetration")
        self.step, self.pressure = float(step), q
        self.energy = np.concatenate([[0.0], np.cumsum(0.5 * (q[1:] + q[:-1]) * step)])

    def pressure_at(self, delta):
        delta = np.asarray(delta, float)
        j = np.minimum((delta / self.step).astype(int), len(self.pressure) - 2)
        t = delta - j * self.step
        return self.pressure[j] + (self.pressure[j + 1] - self.pressure[j]) / self.step * t


def initial_penetration(model, state) -> None:
    """Raise ValueError if a node of ``state`` already penetrates in a contact term of
    ``model`` (:meth:`~warpballoon.model.ContactTermBase.initial_penetration` of each)."""
    for t in model.contact_terms():
        t.initial_penetration(state.x, state.load)
