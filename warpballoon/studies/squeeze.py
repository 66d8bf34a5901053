"""Seed 000's squeeze, built from the plates scene's parameters ``p``: the octant balloon
pre-inflated to its stretch, the plate at first touch, the sealed gas; and the scene's
identification of the material constants (and the stretch) from plate force, pressure
and equator radius against plate travel.  Lengths in m, forces in N, pressures in Pa.

The identification's path derivatives follow everything the constants move: the
pre-inflated pressure p₀(θ), with which the gas is charged (so the gas law itself moves,
V = G(p; θ)), the first-touch plate position and the penalty calibrated at p₀ — each
perturbed squeeze is built from its own pre-inflation at θ(1 ± h).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from .. import observables as obs
from ..colliders import Plane
from ..contact import ContactTerm
from ..loads import AmbientGas
from ..materials import Material, make_material
from ..model import Control, Model, State
from ..protocol import DataColumns
from ..scene import contact_enforcement
from ..setups import sphere_model
from ..solvers.loadstep import continuation

NAME = "balloon_between_plates"


def material_of(p: dict) -> Material:
    """The balloon's material of the parameters (neo-Hookean or Mooney–Rivlin, Pa)."""
    return make_material(p["material"], c10=p["c10"], c01=p["c01"])


def balloon_model(p: dict, mat, extra_terms=()) -> Model:
    """The octant balloon of the parameters, with ``extra_terms`` (the plate contact)."""
    return sphere_model(p["radius"], p["thickness"], mat, p["n"], octants=1,
                        tension_field=p["membrane_law"] == "tension_field", bending=p["bending"],
                        pole_grading=p["pole_grading"], extra_terms=extra_terms)


def preinflate(p: dict, record: dict | None = None, progress: bool = False, on_step=None):
    """The free balloon at the stretch before contact, under volume control (octant model):
    (material, model, state)."""
    mat = material_of(p)
    model = balloon_model(p, mat)
    st = model.initial_state()
    loads = st.volume * np.linspace(1.0, p["stretch"], p["preinflation_steps"] + 1)[1:] ** 3
    loads[-1] = st.volume * p["stretch"] ** 3

    def step(k, s):
        bar.update(1)
        if on_step is not None:
            on_step(k, s)

    with tqdm(total=len(loads), desc=f"{NAME} pre-inflation", disable=not progress, leave=False) as bar:
        st = continuation(model, st, "volume", loads, record=record, on_step=step)[-1]
    return mat, model, st


@dataclass
class Squeeze:
    """A balloon ready to be squeezed: ``model`` (with the plate ``contact``), its ``state``
    at first touch (load 0 = plate displacement 0), the charged ``gas`` (None: constant
    pressure), the plate's first-touch height ``z_pole`` and the allowed penetration."""

    material: Material
    free: Model
    model: Model
    contact: ContactTerm
    plate: Plane
    state: State
    gas: AmbientGas | None
    z_pole: float
    allowed: float

    def close(self) -> None:
        self.free.close()
        self.model.close()


def squeeze(p: dict, mu: float, record: dict | None = None, progress: bool = False) -> Squeeze:
    """Pre-inflate, put the plate on the pole (plus ``plate_start_gap``), calibrate its
    penalty at the pre-inflated pressure and charge the gas (``gas``, ``gamma``,
    ``ambient_pressure``): the squeeze at friction ``mu``, ready for displacement control."""
    mat, free, st = preinflate(p, record, progress)
    z_pole = float(st.x[:, 2].max())  # first touch
    plate = Plane((0.0, 0.0, z_pole + p["plate_start_gap"]), (0.0, 0.0, -1.0))
    size = obs.mean_edge_length(free.mesh, st.x)
    allowed = p["penetration"] * size
    contact = ContactTerm(free.mesh, plate, friction=mu, tangential_penalty=p["tangential_penalty"],
                          **contact_enforcement(p, size)).calibrated(st.x, st.pressure, allowed)
    model = balloon_model(p, mat, [contact])
    st.load = 0.0  # the load parameter is now the plate displacement
    st.history = model.initial_history(st.x, Control(pressure=st.pressure), st.history)
    gas = None if p["gas"] == "constant" else AmbientGas(p["gas"], p["gamma"], p["ambient_pressure"]).charge(
        st.pressure, st.volume)
    return Squeeze(mat, free, model, contact, plate, st, gas, z_pole, allowed)


# ---- identification ---------------------------------------------------------------------
COLUMNS = ("plate_force_N", "pressure_Pa", "equator_radius_m")
MAX_STRETCH = 8.0  # a rubber balloon bursts well before (latex: about 6)
FIT_PARAMETERS = {"c10": lambda p: (0.0, np.inf), "c01": lambda p: (0.0, np.inf),
                  "stretch": lambda p: (1.0, MAX_STRETCH)}


def parameter_value(p: dict, name: str) -> float:
    """The value a run uses for ``name`` (``c01`` only for Mooney–Rivlin)."""
    if name == "c01" and p["material"] != "mooney_rivlin":
        raise ValueError("c01 is a constant of material=mooney_rivlin only, not of " + p["material"])
    return float(p[name])


def check_identification(p: dict) -> None:
    """The sensitivities exist for frictionless penalty contact (friction and the multipliers
    of contact=augmented are histories whose sensitivity is not carried) and a sealed gas
    (gas=constant holds a pressure the constants would not set)."""
    if p["friction"] != (0.0,):
        raise ValueError(f"identification needs one frictionless run (friction=0), got friction = "
                         f"{','.join(f'{m:g}' for m in p['friction'])}: the sensitivities do not follow friction's "
                         f"history yet")
    if p["contact"] != "penalty":
        raise ValueError("identification needs contact=penalty: its sensitivities do not follow the multipliers yet")
    if p["gas"] == "constant":
        raise ValueError("identification needs a sealed gas (gas=isothermal or adiabatic), not gas=constant")


def data_parameters(p: dict, sets: list[str], meas) -> list[str]:
    """The model's ``max_displacement`` is the data's last travel, so that the scene's check
    refuses data the plates cannot reach (and its ``steps`` size the steps between the
    data's travels)."""
    return [f"max_displacement={float(meas.abscissa[-1])!r}"]


def data_columns(p: dict) -> DataColumns:
    """Any of plate force, pressure and equator radius against the plate displacement, as
    the scene's ``observables.csv`` holds them (its other columns are not read)."""
    return DataColumns("plate_displacement_m", (), optional=COLUMNS, ignored=IGNORED, ignored_endings=REFERENCE_ENDINGS,
                       noise="relative", scale="max")


IGNORED = ("plate_gap_m", "volume_m3", "contact_radius_m", "contact_area_m2", "max_penetration_m",
           "allowed_penetration_m", "gas_invariant_change", "force_balance_error", "max_stick_drift_m", "stick_nodes",
           "slip_nodes", "fire_fallbacks", "predictor_discarded", "cutbacks", "contact_passes", "wrinkled_fraction",
           "iterations", "slip_front_radius_m")
REFERENCE_ENDINGS = tuple(f"{q}_{u}" for q, u in (("plate_force", "N"), ("contact_radius", "m"),
                                                  ("equator_radius", "m"), ("pressure", "Pa"), ("front_radius", "m")))


def _readings(sq: Squeeze, columns):
    """The read-out of the fitted ``columns`` at positions x (load d, pressure p): the plate
    force of the whole balloon (4 octants' quarter plates), the pressure, the equator radius."""
    eq = sq.model.mesh.node_sets["symmetry_z"]

    def read(x, d, pressure):
        out = []
        for c in columns:
            if c == "plate_force_N":
                f = sq.contact.nodal_forces(x, Control(pressure=pressure, load=d))
                out.append(4.0 * float(np.sum(f @ sq.plate.normal)))
            elif c == "pressure_Pa":
                out.append(pressure)
            else:
                out.append(float(np.mean(np.linalg.norm(x[eq, :2], axis=1))))
        return np.array(out)
    return read


REL_STEP = {"stretch": 1e-6}  # the stretch moves the plate against the penalty: a step well inside its window


def simulate_data(p: dict, meas, fit=(), rel_step: float = 1e-4) -> dict:
    """The fitted columns at the data's plate displacements and their derivatives in the
    ``fit`` parameters along the equilibrium path.

    The run squeezes frictionlessly through the data's displacements, with steps of at most
    ``max_displacement``/``steps`` between them.  At each data step the bordered tangent
    of the gas-closed squeeze gives dx/dθ and dp/dθ, with the gas law's own motion
    −∂G/∂θ on the border (:func:`warpballoon.sensitivity.equilibrium_derivatives`); the
    perturbed squeezes are pre-inflated at θ(1 ± ``rel_step``; the stretch at ±1e-6 of
    itself, :data:`REL_STEP`: it moves the first-touch plate, and a larger step carries
    nodes across the penalty's kink).  Returns {"values": (S, m), "jacobian": (S, m, k)};
    rows at displacement 0 read the state at first touch, without derivatives (they are
    not fitted)."""
    from ..linalg import make_solver
    from ..sensitivity import Perturbation, equilibrium_derivatives

    check_identification(p)
    columns = meas.columns
    base = squeeze(p, 0.0)
    built = [base]
    perts, gases = [], []
    for name in fit:
        v = parameter_value(p, name)
        h = REL_STEP.get(name, rel_step) * abs(v)
        plus, minus = (squeeze({**p, name: v + s * h}, 0.0) for s in (1.0, -1.0))
        built += [plus, minus]
        rp, rm = _readings(plus, columns), _readings(minus, columns)
        perts.append(Perturbation(name, h, plus.model, minus.model, rp, rm))
        gases.append((plus.gas, minus.gas, h))
    read = _readings(base, columns)
    travels = meas.abscissa
    wanted = travels[travels > 0]
    top = float(wanted[-1])
    fine = np.linspace(0.0, top, max(2, int(np.ceil(top / (p["max_displacement"] / p["steps"]) - 1e-9)) + 1))[1:]
    loads = np.unique(np.round(np.concatenate([fine, wanted]), 12))
    at = {round(float(d), 12): i for i, d in enumerate(travels)}
    values = np.zeros((len(travels), len(columns)))
    jac = np.zeros(values.shape + (len(fit),))
    st0 = base.state
    values[~meas.loaded] = read(st0.x, 0.0, st0.pressure)

    def on_step(k, s):
        i = at.get(round(float(loads[k]), 12))
        if i is None:
            return
        d = float(loads[k])
        values[i] = read(s.x, d, s.pressure)
        if not perts:
            return
        dg = np.array([(gp.volume_at(s.pressure) - gm.volume_at(s.pressure)) / (2.0 * h) for gp, gm, h in gases])
        dx, dp = equilibrium_derivatives(base.model, s, perts, Control(load=d, pressure=s.pressure, gas=base.gas),
                                         solver, volume_derivative=dg)
        for k_, (pert, dxk) in enumerate(zip(perts, dx)):
            hstep = pert.step
            plus = pert.read_plus(s.x + hstep * dxk, d, s.pressure + hstep * dp[k_])
            minus = pert.read_minus(s.x - hstep * dxk, d, s.pressure - hstep * dp[k_])
            jac[i, :, k_] = (plus - minus) / (2.0 * hstep)

    solver = make_solver() if perts else None  # one for the run: its symbolic analysis serves every step
    try:
        continuation(base.model, st0, "displacement", loads, gas=base.gas, on_step=on_step)
    finally:
        for sq in built:
            sq.close()
        if solver is not None:
            solver.close()
    return {"values": values, "jacobian": jac}
