"""Explicit dynamics: velocity Verlet with lumped masses and viscous damping (Warp, float64).

m a = f(x) − c m v, with nodal masses m = ρ H A (kg) from the model's density.  An
(init, step) pair: ``verlet_init`` evaluates the first forces, ``verlet_step`` advances
one time step dt (s).  Stable for dt below the time a wave needs to cross the shortest
element, roughly h_min / sqrt(3 μ0 / ρ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels import FORWARD_ONLY
from ..model import Control, Model, State

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64


@wp.kernel
def half_kick_drift_kernel(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), f: wp.array(dtype=wp.vec3d),
                           inv_mass: wp.array(dtype=wp.float64), damping: wp.float64, dt: wp.float64):
    i = wp.tid()
    vi = v[i] + f64(0.5) * dt * (inv_mass[i] * f[i] - damping * v[i])
    v[i] = vi
    x[i] = x[i] + dt * vi


@wp.kernel
def half_kick_kernel(v: wp.array(dtype=wp.vec3d), f: wp.array(dtype=wp.vec3d), inv_mass: wp.array(dtype=wp.float64),
                     damping: wp.float64, dt: wp.float64):
    i = wp.tid()
    # implicit in the damping term so that the half kick stays stable for any c·dt
    h = f64(0.5) * dt
    v[i] = (v[i] + h * inv_mass[i] * f[i]) / (f64(1.0) + h * damping)


@dataclass
class VerletState:
    x: wp.array
    v: wp.array
    f: wp.array
    e: wp.array
    inv_mass: wp.array
    control: Control = None
    history: dict = None
    time: float = 0.0
    gas: object = None  # the GasState of a gas-driven run (warpballoon.loads), None otherwise


def verlet_init(model: Model, state: State, control: Control, gas=None, gas_state=None) -> VerletState:
    """First forces at ``state`` under ``control``; with ``gas`` (a
    :class:`~warpballoon.loads.ControlVolumeGas` or :class:`~warpballoon.loads.GaugeGas`)
    and its ``gas_state`` (from its ``fill``) the pressure is the gas's."""
    if (gas is None) != (gas_state is None):
        raise ValueError("a gas-driven run needs both the gas law and its filled state (gas.fill(...))")
    if gas is not None:
        control = control.at(pressure=gas.membrane_pressure(gas_state))
    inv_mass = wp.array(1.0 / np.maximum(model.nodal_mass, 1e-300), dtype=f64, device=model.device)
    s = VerletState(model.to_device(state.x), model.to_device(state.v),
                    wp.zeros(model.n_nodes, dtype=wp.vec3d, device=model.device),
                    wp.zeros(1, dtype=f64, device=model.device), inv_mass, control=control,
                    history=dict(state.history), gas=gas_state)
    model.forces_into(s.x, s.f, s.e, s.control, s.history)
    return s


def verlet_step(model: Model, s: VerletState, dt: float, damping: float = 0.0, gas=None,
                control: Control | None = None) -> VerletState:
    """Advance by dt (s); ``damping`` c in 1/s.  Positions and velocities stay on the device.

    ``control`` (default: the one the run started with) is the load at the end of the
    step.  ``gas`` (the law :func:`verlet_init` was given) advances ``s.gas`` to the
    volume after the drift, so the forces of the step see the gas's pressure; the step's
    Control (with that pressure) is kept in ``s.control``.
    """
    control = control or s.control
    n = model.n_nodes
    wp.launch(half_kick_drift_kernel, dim=n, inputs=[s.x, s.v, s.f, s.inv_mass, f64(damping), f64(dt)],
              device=model.device)
    if gas is not None:
        if s.gas is None:
            raise ValueError("a gas-driven step needs the gas's filled state: verlet_init(model, state, control, "
                             "gas, gas.fill(...))")
        s.gas = gas.advance(s.gas, dt, model.pressure.volume(s.x))
        control = control.at(pressure=gas.membrane_pressure(s.gas))
    s.control = control
    model.forces_into(s.x, s.f, s.e, control, s.history)
    wp.launch(half_kick_kernel, dim=n, inputs=[s.v, s.f, s.inv_mass, f64(damping), f64(dt)], device=model.device)
    s.time += dt
    return s


def kinetic_energy(model: Model, s: VerletState) -> float:
    v = s.v.numpy()
    return 0.5 * float(np.sum(model.nodal_mass * np.sum(v * v, axis=1)))


def stable_time_step(model: Model, safety: float = 0.5) -> dict:
    """The explicit time step from the element wave speed: dt = safety · h_min / c.

    c = sqrt(4 μ0 / ρ) is the in-plane (plane-stress, incompressible) dilatational wave
    speed of the stiffest body at small strain (μ0: :attr:`Model.shear_modulus`, ρ the
    smallest body density), h_min the smallest triangle altitude of the reference mesh.
    Returns {dt_s, wave_speed_m_s, h_min_m, safety}.
    """
    if not (np.isfinite(safety) and 0.0 < safety <= 1.0):
        raise ValueError(f"time-step safety factor must be in (0, 1], got {safety}")
    rho = min(float(b.density) for b in model.bodies)
    c = float(np.sqrt(4.0 * model.shear_modulus / rho))
    m = model.mesh
    x = m.vertices
    a, b, d = (x[m.triangles[:, k]] for k in range(3))
    longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(d - b, axis=1),
                               np.linalg.norm(a - d, axis=1)]), axis=0)
    h_min = float(np.min(2.0 * m.triangle_areas() / longest))
    return {"dt_s": safety * h_min / c, "wave_speed_m_s": c, "h_min_m": h_min, "safety": float(safety)}


class EnergyLedger:
    """Energy bookkeeping of :func:`verlet_step` under a uniform follower pressure.

    Per step, with p0, V0, v0 at its start and p1, V1, v1 at its end:

    * work in (the pressure's work on the membrane), trapezoidal: ½ (p0 + p1)(V1 − V0);
    * dissipated by the damping c: the two half kicks take c (dt/2) m (v0 + v1) of momentum,
      so the kinetic-energy identity of the scheme gives (dt/4) c Σ m |v0 + v1|².

    Then work_in = strain + kinetic + dissipated up to the integrator's O(dt²) energy
    error.  ``scale`` multiplies everything (4 for a quarter model).  Units: J.
    """

    def __init__(self, model: Model, damping: float, scale: float = 1.0):
        self.mass, self.damping, self.scale = model.nodal_mass, float(damping), float(scale)
        self.work_in = 0.0
        self.dissipated = 0.0

    def step(self, dt: float, p0: float, p1: float, v0_model: float, v1_model: float,
             vel0: np.ndarray, vel1: np.ndarray) -> None:
        self.work_in += self.scale * 0.5 * (p0 + p1) * (v1_model - v0_model)
        if self.damping:
            w = vel0 + vel1
            self.dissipated += self.scale * 0.25 * dt * self.damping * float(np.sum(self.mass * np.sum(w * w, axis=1)))

    def kinetic(self, vel: np.ndarray) -> float:
        return self.scale * 0.5 * float(np.sum(self.mass * np.sum(vel * vel, axis=1)))


@dataclass
class Frame:
    """One step of :func:`explicit_run` as its observer sees it: step ``k``, the
    pressure (Pa) and the model's enclosed volume (m³) at its end, a copy of the
    velocities (m/s), whether the state is finite; positions (m) on request (a copy from
    the device)."""

    k: int
    pressure: float
    volume: float
    v: np.ndarray
    finite: bool
    state: VerletState

    @property
    def time(self) -> float:
        return self.state.time

    def positions(self) -> np.ndarray:
        return self.state.x.numpy()


def explicit_run(model: Model, s: VerletState, dt: float, n_steps: int, on_step, damping: float = 0.0,
                 pressure_at=None, gas=None, ledger: EnergyLedger | None = None) -> Frame:
    """Advance ``s`` by up to ``n_steps`` steps of ``dt`` (s) with :func:`verlet_step`, the
    load a follower pressure history ``pressure_at(t)`` (Pa) or the ``gas`` law of ``s.gas``, the
    energy booked in ``ledger``; ``on_step(frame)`` after each step ends the run by
    returning True.  Returns the last frame."""
    vol0, vel0 = model.pressure.volume(s.x), s.v.numpy().copy()  # copies: on the CPU .numpy() is a view
    p0 = float(s.control.pressure)
    frame = Frame(0, p0, vol0, vel0, True, s)
    for k in range(1, n_steps + 1):
        if gas is not None:
            verlet_step(model, s, dt, damping, gas=gas)
        else:
            verlet_step(model, s, dt, damping, control=Control(pressure=pressure_at(s.time + dt)))
        vel1 = s.v.numpy().copy()
        vol1 = model.pressure.volume(s.x)
        p1 = float(s.control.pressure)
        if ledger is not None:
            ledger.step(dt, p0, p1, vol0, vol1, vel0, vel1)
        vel0, vol0, p0 = vel1, vol1, p1
        frame = Frame(k, p1, vol1, vel1, math.isfinite(vol1) and bool(np.all(np.isfinite(vel1))), s)
        if on_step(frame):
            break
    return frame
