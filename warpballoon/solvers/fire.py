"""FIRE energy minimisation (Bitzek et al., PRL 97, 170201, 2006), as LAMMPS ``min_style fire``.

An (init, step) pair over Warp arrays: each step evaluates forces, reduces P = F·v, |F|,
|v| and the largest nodal force, then mixes the velocity towards the force direction,
adapts the time step and takes a semi-implicit Euler step with lumped masses.  Volume
control uses an augmented Lagrangian on V − V* (see ``loads.pressure_forces_kernel``),
whose multiplier converges to the pressure.  Units: m, N, s, kg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels import FORWARD_ONLY
from ..model import Control, Model, State
from .newton import force_scale

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64


@wp.kernel
def fire_reduce_kernel(f: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    fi = f[i]
    vi = v[i]
    wp.atomic_add(out, 0, wp.dot(fi, vi))
    wp.atomic_add(out, 1, wp.dot(fi, fi))
    wp.atomic_add(out, 2, wp.dot(vi, vi))
    wp.atomic_max(out, 3, wp.dot(fi, fi))


@wp.kernel
def fire_update_kernel(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), f: wp.array(dtype=wp.vec3d),
                       inv_mass: wp.array(dtype=wp.float64), mix: wp.float64, fscale: wp.float64,
                       reset: int, dt: wp.float64):
    i = wp.tid()
    vi = v[i]
    if reset == 1:
        vi = wp.vec3d()
    else:
        vi = (f64(1.0) - mix) * vi + fscale * f[i]
    vi = vi + dt * inv_mass[i] * f[i]
    v[i] = vi
    x[i] = x[i] + dt * vi


@dataclass
class FireParams:
    dt_start: float
    dt_max: float
    n_delay: int = 5
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha_start: float = 0.1
    f_alpha: float = 0.99


@dataclass
class FireState:
    x: wp.array
    v: wp.array
    f: wp.array
    e: wp.array
    red: wp.array
    dt: float
    alpha: float
    n_pos: int = 0
    fmax: float = np.inf


def default_params(model: Model) -> FireParams:
    """Time steps from the fastest in-plane wave over the shortest edge (mass = ρ H A)."""
    x = model.mesh.vertices
    e = model.mesh.edges()
    h_min = float(np.min(np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)))
    dt = 0.3 * h_min * np.sqrt(1.0 / (3.0 * model.shear_modulus))
    return FireParams(dt_start=dt, dt_max=4.0 * dt)


def fire_init(model: Model, x: np.ndarray, params: FireParams) -> FireState:
    n = model.n_nodes
    return FireState(x=model.to_device(x), v=wp.zeros(n, dtype=wp.vec3d, device=model.device),
                     f=wp.zeros(n, dtype=wp.vec3d, device=model.device), e=wp.zeros(1, dtype=f64, device=model.device),
                     red=wp.zeros(4, dtype=f64, device=model.device), dt=params.dt_start, alpha=params.alpha_start)


def fire_step(model: Model, s: FireState, params: FireParams, inv_mass: wp.array, control: Control,
              history: dict) -> FireState:
    model.forces_into(s.x, s.f, s.e, control, history)
    s.red.zero_()
    wp.launch(fire_reduce_kernel, dim=len(s.f), inputs=[s.f, s.v, s.red], device=model.device)
    power, f2, v2, fmax2 = s.red.numpy()
    s.fmax = float(np.sqrt(fmax2))
    reset = 0
    if power > 0.0:
        s.n_pos += 1
        if s.n_pos > params.n_delay:
            s.dt = min(s.dt * params.f_inc, params.dt_max)
            s.alpha *= params.f_alpha
    else:
        s.n_pos = 0
        s.dt *= params.f_dec
        s.alpha = params.alpha_start
        reset = 1
    fscale = s.alpha * np.sqrt(v2 / f2) if f2 > 0 else 0.0
    wp.launch(fire_update_kernel, dim=len(s.f),
              inputs=[s.x, s.v, s.f, inv_mass, f64(s.alpha), f64(fscale), reset, f64(s.dt)], device=model.device)
    return s


def fire_solve(model: Model, state: State, control: Control, *, tol: float = 1e-4, max_iter: int = 200_000,
               params: FireParams | None = None) -> tuple[State, bool]:
    """Relax one load step with FIRE under pressure or volume control (same convergence
    measure as :func:`newton_solve`); the pressure of a volume-controlled step is the
    converged augmented-Lagrangian multiplier.  Returns (new state, converged)."""
    if control.mode == "gas":
        raise ValueError("FIRE takes pressure or volume control; an enclosed gas needs Newton")
    params = params or default_params(model)
    inv_mass = wp.array(1.0 / np.maximum(model.nodal_mass, 1e-300), dtype=f64, device=model.device)
    st = state.copy()
    s = fire_init(model, st.x, params)
    volume = control.volume
    iters, p = 0, (float(control.pressure) if volume is None else st.pressure)
    kappa = 0.0
    if volume is not None:
        area = float(model.mesh.triangle_areas(st.x).sum())
        h = float(np.mean(np.concatenate([b.triangle_thickness for b in model.bodies])))
        kappa = 2.0 * model.shear_modulus * h * area / volume ** 2
    converged = False
    for _outer in range(50):
        ctrl = control.at(pressure=p, volume_penalty=kappa)
        check_every = 10
        while iters < max_iter:
            fire_step(model, s, params, inv_mass, ctrl, st.history)
            iters += 1
            if iters % check_every == 0 or s.fmax == 0.0:
                x_now = s.x.numpy()
                p_now = p if volume is None else model.pressure.effective_pressure(model.volume(x_now), ctrl)
                if s.fmax < tol * force_scale(model, x_now, p_now):
                    break
            if not np.isfinite(s.fmax):
                break
        if volume is None:
            converged = iters < max_iter and np.isfinite(s.fmax)
            break
        x_now = s.x.numpy()
        v_now = model.volume(x_now)
        p = model.pressure.effective_pressure(v_now, ctrl)
        if abs(v_now - volume) < tol * abs(volume):
            converged = iters < max_iter
            break
        if iters >= max_iter or not np.isfinite(s.fmax):
            break
    st.x = s.x.numpy()
    st.pressure = p
    st.volume = model.volume(st.x)
    st.iterations = iters
    st.residual = s.fmax / force_scale(model, st.x, p)
    return st, bool(converged)
