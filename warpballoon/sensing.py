"""What a balloon catheter's sensors and the paper's measures read from a run (seed 001):
CCF and BAF for the whole circumference and their maxima, the continuum tissue's stresses
and deflections, virtual strain sensors on the balloon (Fig. 11), and the lumped
estimates of Appendix 5 from their readings.  SI units: m, m², Pa.

Pure functions of a Model and a State (and of the rows they produced), like
:mod:`warpballoon.observables`, which provides the primitives.
"""

from __future__ import annotations

import numpy as np

from . import observables as obs
from .model import Model, State

NEAR_CONTACT_GAPS = (1e-8, 1e-7, 1e-6)  # m: the near_contact_fraction_* columns (10 nm, 100 nm, 1 µm)


def nodal_gaps(model: Model, contact, x: np.ndarray) -> np.ndarray:
    """Signed gap (m) of every node to the lumen (``contact.node_gaps``); inf for nodes
    that are not contact nodes."""
    return _spread(model, *contact.node_gaps(x))


def _spread(model: Model, nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
    gap = np.full(model.n_nodes, np.inf)
    # a contact node beyond the term's reach (gap inf) reads as 1 m away: a finite level set
    # keeps the contact area of a triangle with nodes on both sides finite
    gap[nodes] = np.minimum(values, 1.0)
    return gap


def nodal_contact(model: Model, contact, state: State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(gap, level, pressure) per node of the Model at ``state``: the gap (m) of
    :func:`nodal_gaps`; a level positive exactly where a node is in contact — minus the gap
    under a penalty; under augmented enforcement ±1 where the multiplier is positive or
    not, so that the contact edge lies halfway between the last node in contact and the
    first free one; the contact pressure (Pa), a contact node's normal contact force over
    its current area (0 elsewhere).

    Not a threshold on the contact pressure: on the node-to-segment contact the
    multipliers alternate from node to node (e.g. 774, 232, 766, 155 Pa over four nodes that
    all lie on the lumen within 0.2 nm, at 1330 Pa in seed 001's default lumen), and half
    the local pressure would count every other node as free."""
    nodes, values = contact.node_gaps(state.x, state.load)
    gap = _spread(model, nodes, values)
    balloon, history = model.body(), state.history.get(contact.name)
    normal = contact.normal_forces(state.x, values, state.load, history)
    pressure = np.zeros(model.n_nodes)
    pressure[nodes] = obs.nodal_traction(balloon.mesh, state.x[balloon.nodes], nodes, normal)[nodes]
    level = -gap
    if contact.augmented:
        touching = np.zeros(model.n_nodes, bool)
        touching[nodes] = contact.in_contact(state.x, state.load, history)
        level = np.where(touching, 1.0, -1.0)
    return gap, level, pressure


def near_contact_fraction(x: np.ndarray, ring: np.ndarray, nodal_gap: np.ndarray, within: float) -> float:
    """The fraction of the cross-section polyline ``ring`` (node numbers, in order) that lies
    within a gap ``within`` (m) of the lumen, the gap interpolated linearly along each chord."""
    p = x[ring][:, :2]
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1)
    f = within - np.minimum(nodal_gap[ring], 1.0)
    a, b = f[:-1], f[1:]
    crossing = (a > 0) != (b > 0)
    split = np.divide(np.maximum(a, b), np.abs(a - b), out=np.zeros_like(a), where=crossing)
    part = np.where((a > 0) & (b > 0), 1.0, split)
    return float(np.sum(part * chord) / np.sum(chord))


def contact_measures(model: Model, state: State, ring: np.ndarray, nodal_gap: np.ndarray, n_copies: float,
                     level: np.ndarray | None = None) -> dict:
    """CCF (eq. 12) and BAF (eq. 13) and the quantities they are made of, for the whole
    circumference (``n_copies`` modelled segments); the balloon is the model's first body,
    ``ring`` the nodes of its mid cross-section, ``nodal_gap`` the gaps (m) and ``level``
    the contact level of :func:`nodal_contact` (default minus the gap).

    The contact area is the sub-triangle area where the level is positive; BAF is the
    cross-section's perimeter over that of the circle through the innermost contact
    point, both as polylines of the same number of chords (None before contact).  The
    near-contact fractions are those of the circumference within 10 nm, 100 nm and 1 µm
    of the lumen (:func:`near_contact_fraction`)."""
    x = state.x
    level = -nodal_gap if level is None else level
    balloon = model.body()
    balloon_area = n_copies * obs.membrane_area(model, state)
    contact_area = n_copies * obs.level_set_area(x, balloon.mesh.triangles, level[balloon.nodes])
    perimeter = n_copies * obs.cross_section_perimeter(x, ring)
    touching = ring[level[ring] > 0.0]
    r_min = float(np.linalg.norm(x[touching, :2], axis=1).min()) if len(touching) else None
    ideal = obs.ideal_perimeter(r_min, int(round(n_copies)) * (len(ring) - 1)) if r_min else None
    return {"pressure_Pa": state.pressure, "ccf": obs.conformal_contact_factor(contact_area, balloon_area),
            "baf": obs.balloon_adaption_factor(perimeter, ideal), "contact_area_m2": contact_area,
            "balloon_area_m2": balloon_area, "perimeter_m": perimeter,
            "ideal_perimeter_m": ideal, "min_contact_radius_m": r_min,
            "max_principal_strain": obs.max_principal_strain(model, state),
            "max_penetration_m": float(max(0.0, -nodal_gap.min())),
            **{f"near_contact_fraction_{round(d * 1e9)}nm": near_contact_fraction(x, ring, nodal_gap, d)
               for d in NEAR_CONTACT_GAPS}}


def maxima(rows: list[dict], free_rows: list[dict]) -> dict:
    """Maxima of BAF and CCF over the steps ``rows`` (:func:`contact_measures`) and the
    pressures at which they occur (seed 001 Fig. 7), the final values, the largest
    penetration, the last step's largest principal strain, the solves of all steps
    (``contact_passes``: more than one a step where exact contact or friction solved it
    again) and the exact contact's tolerance (m, None under a penalty), and with a free
    inflation (``free_rows``) its largest relative pressure error against the reference."""
    baf = np.array([np.nan if r["baf"] is None else r["baf"] for r in rows])
    ccf = np.array([r["ccf"] for r in rows])
    pres = np.array([r["pressure_Pa"] for r in rows])
    out = {"max_baf": None, "pressure_at_max_baf_Pa": None, "final_baf": None,
           "max_ccf": float(ccf.max()), "pressure_at_max_ccf_Pa": float(pres[int(np.argmax(ccf))]),
           "final_ccf": float(ccf[-1]), "max_penetration_m": float(max(r["max_penetration_m"] for r in rows)),
           "max_principal_strain": float(rows[-1]["max_principal_strain"]),
           "contact_passes": int(sum(r.get("contact_passes", 0) for r in rows[1:])),
           "contact_tolerance_m": rows[-1].get("contact_tolerance_m")}
    if np.isfinite(baf).any():
        i = int(np.nanargmax(baf))
        out.update(max_baf=float(baf[i]), pressure_at_max_baf_Pa=float(pres[i]), final_baf=float(baf[-1]))
    if free_rows:
        out["free_max_pressure_error"] = float(max(abs(r["pressure_error"]) for r in free_rows))
    return out


def tissue_measures(model: Model, x: np.ndarray, x_pre: np.ndarray, n_copies: float, st: dict) -> dict:
    """Per-step quantities of the continuum tissue, the model's body "tissue" at positions
    ``x`` (m): the lumen's perimeter (whole circumference, ``n_copies`` modelled segments)
    and radii (m), the dense layer's stresses (Pa) from ``st``
    (:meth:`~warpballoon.solid.TissueTerm.stresses`), the displacement (m) from the
    pre-stretched positions ``x_pre`` and the tip's radial deflection (m), and the largest
    |J̄ − 1|."""
    tissue = model.body("tissue")
    term = model.term("tissue")
    xt = x[tissue.nodes]
    lumen = xt[term.tm.lumen][:, :2]
    radii = np.linalg.norm(lumen, axis=1)
    dense = st["layer"] == 0
    return {"lumen_perimeter_m": n_copies * float(np.linalg.norm(np.diff(lumen, axis=0), axis=1).sum()),
            "lumen_min_radius_m": float(radii.min()), "lumen_max_radius_m": float(radii.max()),
            "tissue_max_principal_stress_Pa": float(st["sigma1"][dense].max()),
            "tissue_max_von_mises_Pa": float(st["von_mises"][dense].max()),
            # the dense layer's σ1 averaged across its thickness (element rows), largest around the sector:
            # unlike the element maximum (a surface value of the folds' bending), it converges under refinement
            "tissue_mean_principal_stress_Pa": float(st["sigma1"][dense].reshape(-1, len(term.tm.lumen) - 1)
                                                     .mean(axis=0).max()),
            "fibre_stress_max_Pa": float(st["fibre_stress"].max()),
            "tissue_max_displacement_m": float(np.linalg.norm(xt - x_pre, axis=1).max()),
            "tip_radial_deflection_m": float(radii[-1] - np.linalg.norm(x_pre[term.tm.lumen[-1], :2])),
            "tissue_max_J_error": float(np.abs(term.mean_dilatation(xt) - 1.0).max())}


class StrainSensors:
    """Virtual strain sensors on the balloon's mid cross-section (seed 001 Fig. 11): the
    perimeter sensor, and small arc segments centred at ``angles`` (deg) of ``width`` (deg)
    that report their strain and whether they touch the lumen.  On a model of the sector
    0 ≤ θ ≤ ``sector_deg`` bounded by symmetry planes, a sensor outside it reads as its
    mirror image inside."""

    def __init__(self, x0: np.ndarray, ring: np.ndarray, angles, width: float, sector_deg: float | None = None):
        theta = np.degrees(np.arctan2(x0[ring, 1], x0[ring, 0]))
        order = np.argsort(theta, kind="stable")
        self.ring, self.theta = ring[order], theta[order]
        mid = 0.5 * (self.theta[1:] + self.theta[:-1])

        def fold(a):
            if sector_deg is None:
                return a
            a = a % (2.0 * sector_deg)
            return 2.0 * sector_deg - a if a > sector_deg else a

        half = 0.5 * width + 1e-9
        self.segments = {}
        for a in angles:
            f = fold(a)
            seg = np.flatnonzero(np.abs(mid - f) <= half)
            if not len(seg) and sector_deg is not None:  # narrower than an element: the nearest one
                seg = np.array([int(np.argmin(np.abs(mid - f)))])
            if len(seg) == 0:
                raise ValueError(f"sensor at {a} deg spans no element: widen sensor_width")
            self.segments[a] = seg
        self.length0 = self._chords(x0)
        self.perimeter0 = self.length0.sum()

    @classmethod
    def on_balloon(cls, model: Model, angles, width: float, sector_deg: float | None = None) -> "StrainSensors":
        """The sensors on the mid cross-section (node set ``end_0``) of the model's balloon,
        its first body, in its reference state."""
        return cls(model.mesh.vertices, model.body().mesh.node_sets["end_0"], angles, width, sector_deg)

    def _chords(self, x):
        p = x[self.ring][:, :2]
        return np.linalg.norm(np.diff(p, axis=0), axis=1)

    def read(self, x: np.ndarray, touching: np.ndarray, pressure: np.ndarray | None = None) -> dict:
        """Each sensor's strain and whether it touches (``touching``, per node of the
        Model); with nodal contact ``pressure`` (Pa) also its mean contact pressure."""
        chords = self._chords(x)
        row = {"perimeter_strain": chords.sum() / self.perimeter0 - 1.0}
        touch = touching[self.ring]
        for a, seg in self.segments.items():
            row[f"sensor_{a:g}deg_strain"] = chords[seg].sum() / self.length0[seg].sum() - 1.0
            row[f"sensor_{a:g}deg_contact"] = int(touch[seg].any() or touch[seg + 1].any())
            if pressure is not None:
                nodes = self.ring[np.union1d(seg, seg + 1)]
                row[f"sensor_{a:g}deg_contact_pressure_Pa"] = float(pressure[nodes].mean())
        return row

    def read_columns(self, columns: tuple, x: np.ndarray, touching: np.ndarray) -> tuple:
        """The readings at positions ``x`` as arrays, one per list of column names in
        ``columns`` (e.g. the strain columns and the contact columns), in its order."""
        row = self.read(x, touching)
        return tuple(np.array([row[c] for c in cols], float) for cols in columns)


def lumped_estimates(rows: list[dict], free_rows: list[dict], radius: float, thickness: float, wrinkles: int,
                     shear_modulus: float, true_modulus=None) -> dict:
    """Seed 001 Appendix 5 from the sensor readings (``rows``: per step, with the
    :class:`StrainSensors` readings and :func:`contact_measures`), next to the true values.

    E_bal (eq. 46) from the free inflation's perimeter at the same pressure; E_tiss (eq. 48,
    P(0) = 0) from the cylinder perimeter through the innermost touching contact sensor;
    the wrinkle depth ω0 (eq. 49, CF = 1, ν = 1/2, E0 = 3μ0) from the pressure rise
    between the first touch and the maximum BAF.  ``radius`` is the balloon's reference
    radius (m), ``true_modulus(min_contact_radius)`` the run's true tissue modulus (None:
    not known).
    """
    peri0 = 2.0 * np.pi * radius
    free_p = np.array([r["pressure_Pa"] for r in free_rows])
    free_peri = np.array([r["perimeter_m"] for r in free_rows])
    out = []
    for r in rows[1:]:
        strains = [r[k] for k in r if k.endswith("deg_strain") and r[k.replace("strain", "contact")]]
        e = {"pressure_Pa": r["pressure_Pa"], "E_bal_Pa": None, "E_tiss_estimate_Pa": None, "E_tiss_true_Pa": None}
        if len(free_p) and free_p[0] <= r["pressure_Pa"] <= free_p[-1]:
            peri_fr = float(np.interp(r["pressure_Pa"], free_p, free_peri))
            e["E_bal_Pa"] = r["pressure_Pa"] / ((peri_fr - peri0) / peri0)
            if strains:
                peri_cy = 2.0 * np.pi * radius * (1.0 + min(strains))
                e["E_tiss_estimate_Pa"] = r["pressure_Pa"] / ((peri_cy - peri0) / peri0) - e["E_bal_Pa"]
        if r["min_contact_radius_m"] is not None and true_modulus is not None:
            e["E_tiss_true_Pa"] = true_modulus(r["min_contact_radius_m"])
        out.append(e)
    touched = [r for r in rows[1:] if r["baf"] is not None]
    depth = None
    if touched and wrinkles >= 2:  # eq. 49 needs a wrinkle span
        i_max = int(np.argmax([r["baf"] for r in touched]))
        dp = touched[i_max]["pressure_Pa"] - touched[0]["pressure_Pa"]
        span = 2.0 * np.pi * radius / wrinkles
        depth = dp * span**4 * (1 - 0.25) / (2.0 * 3.0 * shear_modulus * thickness**3)
    return {"table": out, "wrinkle_depth_estimate_m": depth}
