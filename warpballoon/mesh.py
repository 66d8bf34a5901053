"""Triangle meshes of membranes: generators, input checks and file loading.

All lengths are in metres.  A :class:`Mesh` is plain data (vertex positions in the
reference, stress-free configuration and triangle connectivity, counter-clockwise
seen from the side the pressure pushes towards) plus the node sets that scenes use
for boundary conditions.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Mesh:
    """Reference configuration of a membrane.

    vertices  : (n, 3) float64, m
    triangles : (m, 3) int32, outward (pressure-side) normals by the right-hand rule
    node_sets : named integer arrays of vertex indices (``"rim"``, ``"symmetry_x"`` ...)
    """

    vertices: np.ndarray
    triangles: np.ndarray
    node_sets: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.triangles = np.ascontiguousarray(self.triangles, dtype=np.int32)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"mesh vertices must have shape (n, 3), got {self.vertices.shape}")
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"mesh triangles must have shape (m, 3), got {self.triangles.shape}")

    @property
    def n_nodes(self) -> int:
        return len(self.vertices)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def edges(self) -> np.ndarray:
        """Unique undirected edges, (k, 2) int, each with the smaller index first."""
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        return np.unique(np.sort(e, axis=1), axis=0)

    def hinges(self) -> tuple[np.ndarray, np.ndarray]:
        """Edge–wing stencils for bending.

        Returns ``interior`` (k, 4): [x1, x2, x3, x4] for each edge shared by two
        triangles, with (x1, x2, x3) and (x2, x1, x4) the two triangles as wound; and
        ``boundary`` (j, 3): [x1, x2, x3] for each edge of only one triangle (x1, x2, x3).
        """
        t = self.triangles
        directed = np.concatenate([t[:, [0, 1, 2]], t[:, [1, 2, 0]], t[:, [2, 0, 1]]])
        n = self.n_nodes
        key = directed[:, 0].astype(np.int64) * n + directed[:, 1]
        twin = directed[:, 1].astype(np.int64) * n + directed[:, 0]
        order = np.argsort(key)
        pos = np.searchsorted(key[order], twin)
        pos = np.minimum(pos, len(key) - 1)
        has_twin = key[order][pos] == twin
        mate = order[pos]
        first = has_twin & (directed[:, 0] < directed[:, 1])
        interior = np.column_stack([directed[first], directed[mate[first], 2]])
        return interior.astype(np.int32), directed[~has_twin].astype(np.int32)

    def triangle_areas(self, x: np.ndarray | None = None) -> np.ndarray:
        x = self.vertices if x is None else x
        a, b, c = (x[self.triangles[:, k]] for k in range(3))
        return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)

    def nodal_areas(self, x: np.ndarray | None = None) -> np.ndarray:
        """Lumped area per node (a third of each adjacent triangle), m^2."""
        return np.bincount(self.triangles.ravel(), np.repeat(self.triangle_areas(x) / 3.0, 3),
                           minlength=self.n_nodes)


def check_mesh(mesh: Mesh, min_angle_warn_deg: float = 10.0) -> None:
    """Raise ``ValueError`` for meshes the mechanics cannot use; warn on poor quality.

    Rejected: indices out of range, repeated vertices in a triangle, degenerate
    (zero-area) triangles, edges shared by more than two triangles (non-manifold), and
    neighbouring triangles with opposite orientation (an inverted triangle).
    """
    t, x = mesh.triangles, mesh.vertices
    if mesh.n_triangles == 0:
        raise ValueError("mesh has no triangles")
    if t.min() < 0 or t.max() >= mesh.n_nodes:
        raise ValueError("mesh triangle indices out of range")
    if np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
        raise ValueError("mesh has triangles that repeat a vertex (degenerate triangles)")
    area = mesh.triangle_areas()
    e_len2 = np.stack([np.sum((x[t[:, (k + 1) % 3]] - x[t[:, k]]) ** 2, axis=1) for k in range(3)], 1)
    bad = np.flatnonzero(area <= 1e-10 * e_len2.max(axis=1))
    if len(bad):
        raise ValueError(f"mesh has {len(bad)} degenerate (zero-area) reference triangles, "
                         f"first: triangle {bad[0]}")
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, inv, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    if counts.max() > 2:
        raise ValueError(f"mesh is non-manifold: {np.sum(counts > 2)} edges are shared by more "
                         "than two triangles")
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    if dcounts.max() > 1:
        tri_of_edge = np.tile(np.arange(mesh.n_triangles), 3)
        uniq_d, dinv, dc = np.unique(directed, axis=0, return_inverse=True, return_counts=True)
        first = tri_of_edge[np.flatnonzero(dc[dinv.ravel()] > 1)[0]]
        raise ValueError("mesh has inverted reference triangles: neighbouring triangles have "
                         f"opposite orientation (e.g. near triangle {first}); fix the winding")
    angles = []
    for k in range(3):
        u = x[t[:, (k + 1) % 3]] - x[t[:, k]]
        v = x[t[:, (k + 2) % 3]] - x[t[:, k]]
        c = np.sum(u * v, 1) / np.sqrt(np.sum(u * u, 1) * np.sum(v * v, 1))
        angles.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    min_angle = np.min(angles)
    if min_angle < min_angle_warn_deg:
        warnings.warn(f"mesh quality: smallest triangle angle is {min_angle:.2f} degrees", stacklevel=2)


def _merge(vertices: np.ndarray, triangles: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    key = np.round(vertices / (scale * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return vertices[first], inverse.ravel()[triangles]


def _snap_to_planes(x: np.ndarray, scale: float) -> np.ndarray:
    x = x.copy()
    x[np.abs(x) < 1e-12 * scale] = 0.0
    return x


def sphere(radius: float, n: int, octants: int = 8, pole_grading: float = 0.0) -> Mesh:
    """Sphere, or the part of it in the first ``octants`` octants (1, 2, 4 or 8).

    Each octant is one face of an octahedron, subdivided ``n`` times along each edge and
    mapped to the sphere with a sine warp so that nodes are evenly spaced along the
    great-circle edges.  Node sets name the nodes on the symmetry planes
    (``symmetry_x`` is the plane x = 0, and so on) that a partial sphere has.
    1 octant: x, y, z >= 0; 2: z >= 0, y >= 0; 4: z >= 0.

    ``pole_grading`` c (0 ≤ c < 1) moves nodes towards the poles along their meridians,
    θ → θ − (c/2) sin 2θ: elements at the poles shrink by 1 − c and those at the equator
    grow by 1 + c, for contact at the poles (plates) at the same node count.
    """
    if octants not in (1, 2, 4, 8):
        raise ValueError(f"octants must be 1, 2, 4 or 8, got {octants}")
    if n < 1:
        raise ValueError(f"sphere subdivision n must be >= 1, got {n}")
    if radius <= 0:
        raise ValueError(f"sphere radius must be positive, got {radius}")
    if not 0.0 <= pole_grading < 1.0:
        raise ValueError(f"pole_grading must be in [0, 1), got {pole_grading}")
    signs = [(sx, sy, sz) for sz in (1, -1) for sy in (1, -1) for sx in (1, -1)]
    keep = {1: signs[:1], 2: [s for s in signs if s[2] > 0 and s[1] > 0],
            4: [s for s in signs if s[2] > 0], 8: signs}[octants]
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    index = {p: k for k, p in enumerate(ij)}
    local = []
    for i in range(n):
        for j in range(n - i):
            local.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if j < n - i - 1:
                local.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    local = np.array(local)
    bary = np.array([(i / n, j / n, 1 - (i + j) / n) for i, j in ij])
    warped = np.sin(0.5 * np.pi * np.clip(bary, 0, 1))
    unit = warped / np.linalg.norm(warped, axis=1, keepdims=True)
    verts, tris = [], []
    for s in keep:
        s = np.array(s, dtype=float)
        tri = local if np.prod(s) > 0 else local[:, [0, 2, 1]]
        tris.append(tri + sum(len(v) for v in verts))
        verts.append(unit * s)
    x, t = _merge(np.concatenate(verts), np.concatenate(tris), 1.0)
    if pole_grading > 0:
        theta = np.arccos(np.clip(x[:, 2], -1.0, 1.0))
        graded = theta - 0.5 * pole_grading * np.sin(2.0 * theta)
        rho = np.linalg.norm(x[:, :2], axis=1)
        scale = np.where(rho > 0, np.sin(graded) / np.where(rho > 0, rho, 1.0), 0.0)
        x = np.column_stack([x[:, 0] * scale, x[:, 1] * scale, np.cos(graded)])
    x = _snap_to_planes(x, 1.0) * radius
    sets = {}
    if octants in (1, 2):
        sets["symmetry_y"] = np.flatnonzero(x[:, 1] == 0.0)
    if octants == 1:
        sets["symmetry_x"] = np.flatnonzero(x[:, 0] == 0.0)
    if octants in (1, 2, 4):
        sets["symmetry_z"] = np.flatnonzero(x[:, 2] == 0.0)
    sets["pole"] = np.array([np.argmax(x[:, 2])])
    return Mesh(x, t, sets)


def _zip_rings(inner: np.ndarray, a: np.ndarray, outer: np.ndarray, b: np.ndarray) -> list:
    """Triangulate the strip between two arcs of nodes ordered by angle (CCW normals +z)."""
    tris, i, j = [], 0, 0
    p, q = len(inner) - 1, len(outer) - 1
    while i < p or j < q:
        if j < q and (i == p or b[j + 1] <= a[i + 1]):
            tris.append((inner[i], outer[j], outer[j + 1]))
            j += 1
        else:
            tris.append((inner[i], outer[j], inner[i + 1]))
            i += 1
    return tris


def disk(radius: float, n_rings: int, sector: str = "full") -> Mesh:
    """Flat circular disk in the plane z = 0 (normals +z), in concentric rings.

    ``sector`` is ``"full"`` or ``"quarter"`` (x >= 0, y >= 0 with symmetry planes).
    Node sets: ``rim`` (outer ring, to clamp), ``pole`` (centre) and, for the quarter,
    ``symmetry_x`` / ``symmetry_y``.
    """
    if n_rings < 1:
        raise ValueError(f"disk n_rings must be >= 1, got {n_rings}")
    if radius <= 0:
        raise ValueError(f"disk radius must be positive, got {radius}")
    if sector not in ("full", "quarter"):
        raise ValueError(f"disk sector must be 'full' or 'quarter', got {sector!r}")
    full = sector == "full"
    theta_max = 2 * np.pi if full else 0.5 * np.pi
    pts = [(0.0, 0.0)]
    rings = [(np.array([0]), np.array([0.0]))]
    tris = []
    for i in range(1, n_rings + 1):
        r = radius * i / n_rings
        nseg = max(3 if full else 1, int(round(theta_max * i)))
        ang = np.linspace(0.0, theta_max, nseg + 1)
        if full:
            ang = ang[:-1]
        idx = np.arange(len(pts), len(pts) + len(ang))
        c, s = np.cos(ang), np.sin(ang)
        if not full:
            c[-1] = 0.0
        pts.extend(zip(r * c, r * s))
        inner, a = rings[-1]
        if full:
            if len(inner) == 1:
                inner_c, a_c = np.array([inner[0], inner[0]]), np.array([0.0, 2 * np.pi])
            else:
                inner_c, a_c = np.append(inner, inner[0]), np.append(a, 2 * np.pi)
            tris += _zip_rings(inner_c, a_c, np.append(idx, idx[0]), np.append(ang, 2 * np.pi))
        else:
            inner_o, a_o = (np.array([inner[0], inner[0]]), np.array([0.0, theta_max])) \
                if len(inner) == 1 else (inner, a)
            tris += _zip_rings(inner_o, a_o, idx, ang)
        rings.append((idx, ang))
    tris = np.array([t for t in tris if len(set(t)) == 3])
    x = np.zeros((len(pts), 3))
    x[:, :2] = pts
    x = _snap_to_planes(x, radius)
    sets = {"rim": rings[-1][0], "pole": np.array([0])}
    if sector == "quarter":
        sets["symmetry_x"] = np.flatnonzero(x[:, 0] == 0.0)
        sets["symmetry_y"] = np.flatnonzero(x[:, 1] == 0.0)
    return Mesh(x, tris, sets)


def cylinder(radius: float, length: float, n_theta: int, n_z: int, sector: str = "quarter",
             angle: float | None = None) -> Mesh:
    """Open cylinder segment around the z axis, 0 <= z <= length, normals outward.

    ``sector``: ``"quarter"`` (x >= 0, y >= 0, symmetry planes x = 0 and y = 0),
    ``"full"``, or ``"sector"``: 0 <= θ <= ``angle`` (rad), symmetry planes θ = 0 and
    θ = angle.  Diagonals alternate so that the mesh has no preferred handedness.
    Node sets: ``end_0`` (z = 0), ``end_1`` (z = length), ``symmetry_x``, ``symmetry_y``
    (quarter), ``symmetry_0``, ``symmetry_1`` (sector).
    """
    if min(n_theta, n_z) < 1:
        raise ValueError("cylinder n_theta and n_z must be >= 1")
    if radius <= 0 or length <= 0:
        raise ValueError("cylinder radius and length must be positive")
    if sector not in ("full", "quarter", "sector"):
        raise ValueError(f"cylinder sector must be 'full', 'quarter' or 'sector', got {sector!r}")
    if sector == "sector" and not (angle is not None and 0 < angle < 2 * np.pi):
        raise ValueError(f"a cylinder sector needs an angle in (0, 2π) rad, got {angle}")
    full = sector == "full"
    nt = n_theta if full else n_theta + 1
    end = {"full": 2 * np.pi, "quarter": 0.5 * np.pi, "sector": angle}[sector]
    ang = np.linspace(0, end, n_theta + 1)[:nt]
    z = np.linspace(0.0, length, n_z + 1)
    A, Z = np.meshgrid(ang, z, indexing="ij")
    c, s = np.cos(A), np.sin(A)
    if sector == "quarter":
        c[-1] = 0.0
    x = np.stack([radius * c, radius * s, Z], -1).reshape(-1, 3)
    node = lambda i, j: (i % nt) * (n_z + 1) + j  # noqa: E731
    tris = []
    for i in range(n_theta):
        for j in range(n_z):
            a, b, cc, d = node(i, j), node(i + 1, j), node(i + 1, j + 1), node(i, j + 1)
            if (i + j) % 2 == 0:
                tris += [(a, b, cc), (a, cc, d)]
            else:
                tris += [(a, b, d), (b, cc, d)]
    x = _snap_to_planes(x, radius)
    sets = {"end_0": np.flatnonzero(x[:, 2] == 0.0), "end_1": np.flatnonzero(x[:, 2] == length)}
    if sector == "quarter":
        sets["symmetry_x"] = np.flatnonzero(x[:, 0] == 0.0)
        sets["symmetry_y"] = np.flatnonzero(x[:, 1] == 0.0)
    if sector == "sector":
        sets["symmetry_0"] = np.arange(n_z + 1)
        sets["symmetry_1"] = n_theta * (n_z + 1) + np.arange(n_z + 1)
    return Mesh(x, np.array(tris), sets)


def load(path: str) -> Mesh:
    """Read any triangle mesh that meshio (or, failing that, trimesh) understands."""
    import meshio

    try:
        m = meshio.read(path)
        cells = [c.data for c in m.cells if c.type == "triangle"]
        if not cells:
            raise ValueError(f"{path}: no triangle cells")
        return Mesh(m.points[:, :3], np.concatenate(cells))
    except meshio.ReadError:
        import trimesh

        tm = trimesh.load(path, force="mesh", process=False)
        return Mesh(np.asarray(tm.vertices), np.asarray(tm.faces))
