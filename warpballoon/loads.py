"""Follower pressure on the membrane and the enclosed volume it works against (Warp, float64).

The enclosed volume is written as a surface integral, V = ∫ Σ_k w_k x_k n_k dA with
Σ_k w_k = 1, which is exact for flat triangles: V_T = Σ_k w_k c_k N_k with c the centroid
and N the area vector of the triangle.  The weights w close open models for free:
any closing face on which Σ_k w_k x_k n_k vanishes contributes nothing, so

* closed surface, or symmetry planes through the origin: w = (1/3, 1/3, 1/3);
* clamped flat base in the plane z = 0: w = (0, 0, 1);
* tube along z closed by end planes z = const: w = (1/2, 1/2, 0).

The pressure load is conservative, E = −p V, so nodal forces are p ∂V/∂x exactly.
Units: Pa, m³, N.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels import FORWARD_ONLY
from .mesh import Mesh
from .model import Term, put_block

wp.set_module_options(FORWARD_ONLY)  # see warpballoon.kernels
f64 = wp.float64

CLOSURES = {"closed": (1 / 3, 1 / 3, 1 / 3), "base_z": (0.0, 0.0, 1.0), "tube_z": (0.5, 0.5, 0.0)}


@wp.func
def triangle_volume(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, w: wp.vec3d):
    """Weighted signed volume of one triangle and its gradient for each node."""
    third = f64(1.0) / f64(3.0)
    n = f64(0.5) * wp.cross(x1 - x0, x2 - x0)
    wc = wp.cw_mul(w, (x0 + x1 + x2) * third)
    wn = wp.cw_mul(w, n) * third
    v = wp.dot(wc, n)
    half = f64(0.5)
    return v, wn + half * wp.cross(x1 - x2, wc), wn + half * wp.cross(x2 - x0, wc), wn + half * wp.cross(x0 - x1, wc)


@wp.kernel
def volume_kernel(x: wp.array(dtype=wp.vec3d), tri: wp.array(dtype=wp.vec3i), w: wp.vec3d,
                  vol: wp.array(dtype=wp.float64)):
    t = wp.tid()
    i = tri[t]
    v, g0, g1, g2 = triangle_volume(x[i[0]], x[i[1]], x[i[2]], w)
    wp.atomic_add(vol, 0, v)


@wp.kernel
def pressure_forces_kernel(x: wp.array(dtype=wp.vec3d), tri: wp.array(dtype=wp.vec3i), w: wp.vec3d,
                           p_lagrange: wp.float64, kappa: wp.float64, target: wp.float64,
                           vol: wp.array(dtype=wp.float64), energy: wp.array(dtype=wp.float64),
                           f: wp.array(dtype=wp.vec3d)):
    """Adds p ∂V/∂x with p = p_λ − κ (V − V*), and the energy −p_λ (V − V*) + κ/2 (V − V*)².

    κ = 0, V* = 0 is pressure control (E = −pV); κ > 0 is the augmented-Lagrangian volume
    constraint used by the FIRE volume control.
    """
    t = wp.tid()
    i = tri[t]
    dv = vol[0] - target
    p = p_lagrange - kappa * dv
    v, g0, g1, g2 = triangle_volume(x[i[0]], x[i[1]], x[i[2]], w)
    if t == 0:
        wp.atomic_add(energy, 0, -p_lagrange * dv + f64(0.5) * kappa * dv * dv)
    wp.atomic_add(f, i[0], p * g0)
    wp.atomic_add(f, i[1], p * g1)
    wp.atomic_add(f, i[2], p * g2)


@wp.func
def area_jacobian(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, a: int):
    """J_a = ∂N/∂x_a = −½ [x_(a+1) − x_(a−1)]× of the area vector N = ½ Σ x_a × x_(a+1)."""
    d = x1 - x2
    if a == 1:
        d = x2 - x0
    if a == 2:
        d = x0 - x1
    return wp.skew(d) * f64(-0.5)


@wp.kernel(module="unique", module_options=FORWARD_ONLY)  # Newton's only: explicit and FIRE runs skip its compile
def volume_hessian_kernel(x: wp.array(dtype=wp.vec3d), tri: wp.array(dtype=wp.vec3i), w: wp.vec3d,
                          hess: wp.array3d(dtype=wp.float64)):
    """Closed-form 9×9 Hessian of V_T = (W c)·N, W = diag(w), c the centroid and N the
    area vector: block (a, b) = ⅓ (W J_b + J_aᵀ W) from the centroid–area cross terms,
    plus ∓½ [W c]× between neighbouring corners from the bilinear area."""
    t = wp.tid()
    i = tri[t]
    xs0 = x[i[0]]
    xs1 = x[i[1]]
    xs2 = x[i[2]]
    third = f64(1.0) / f64(3.0)
    wm = wp.diag(w)
    zx = wp.skew(wp.cw_mul(w, (xs0 + xs1 + xs2) * third)) * f64(0.5)
    for a in range(3):
        ja = area_jacobian(xs0, xs1, xs2, a)
        for b in range(3):
            m = (wm * area_jacobian(xs0, xs1, xs2, b) + wp.transpose(ja) * wm) * third
            if b == (a + 1) % 3:
                m = m - zx
            if a == (b + 1) % 3:
                m = m + zx
            put_block(hess, t, a, b, m)


class PressureTerm(Term):
    """Uniform follower pressure on every triangle of ``mesh``; ``closure`` picks w.

    The pressure comes from the Control: ``control.pressure`` (Pa), and under FIRE's
    volume control the augmented-Lagrangian penalty ``control.volume_penalty`` on
    V − ``control.volume``.  ``first_node`` places the mesh in a Model of several bodies.
    """

    name = "pressure"

    def __init__(self, mesh: Mesh, closure: str = "closed", device=None, first_node: int = 0):
        if closure not in CLOSURES:
            raise ValueError(f"unknown volume closure {closure!r}; choose one of {sorted(CLOSURES)}")
        self.device = device
        self.closure = closure
        self.w = wp.vec3d(*CLOSURES[closure])
        self.tri = wp.array(mesh.triangles + int(first_node), dtype=wp.vec3i, device=device)
        self._tri_np = mesh.triangles + int(first_node)
        self._loaded = np.unique(self._tri_np)
        self._vol = wp.zeros(1, dtype=f64, device=device)

    @staticmethod
    def penalty(control) -> tuple[float, float, float]:
        """(p_λ, κ, V*) of the control: the multiplier, the penalty and the target."""
        if control.volume_penalty > 0.0:
            return float(control.pressure), float(control.volume_penalty), float(control.volume)
        return float(control.pressure), 0.0, 0.0

    def effective_pressure(self, volume: float, control) -> float:
        """The pressure (Pa) the membrane feels at ``volume`` under ``control``."""
        p, k, v = self.penalty(control)
        return p - k * (volume - v)

    def volume(self, x: wp.array) -> float:
        self._vol.zero_()
        wp.launch(volume_kernel, dim=len(self.tri), inputs=[x, self.tri, self.w, self._vol], device=self.device)
        return float(self._vol.numpy()[0])

    def mean_nodal_area(self, x: np.ndarray) -> float:
        """Current loaded area per loaded node, m² (the force scale of the solvers)."""
        t = self._tri_np
        area = 0.5 * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1)
        return float(area.sum() / len(self._loaded))

    def add_forces(self, x: wp.array, f: wp.array, energy: wp.array, control, history=None) -> None:
        p, k, v = self.penalty(control)
        self._vol.zero_()
        wp.launch(volume_kernel, dim=len(self.tri), inputs=[x, self.tri, self.w, self._vol], device=self.device)
        wp.launch(pressure_forces_kernel, dim=len(self.tri),
                  inputs=[x, self.tri, self.w, f64(p), f64(k), f64(v), self._vol, energy, f], device=self.device)

    def volume_gradient(self, x: wp.array) -> np.ndarray:
        """∂V/∂x as an (n, 3) numpy array."""
        g = wp.zeros(len(x), dtype=wp.vec3d, device=self.device)
        e = wp.zeros(1, dtype=f64, device=self.device)
        vol = wp.zeros(1, dtype=f64, device=self.device)
        wp.launch(pressure_forces_kernel, dim=len(self.tri),
                  inputs=[x, self.tri, self.w, f64(1.0), f64(0.0), f64(0.0), vol, e, g], device=self.device)
        return g.numpy()

    def volume_hessian_blocks(self, x: wp.array) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form ∂²V/∂x² per triangle and the triangles' nodes."""
        hb = wp.empty((len(self.tri), 9, 9), dtype=f64, device=self.device)  # every entry is written once
        wp.launch(volume_hessian_kernel, dim=len(self.tri), inputs=[x, self.tri, self.w, hb], device=self.device)
        return hb.numpy(), self.tri.numpy()

    def hessian_blocks(self, x: wp.array, control, history=None) -> tuple[np.ndarray, np.ndarray]:
        """Hessian of the load's energy, −p ∂²V (+ κ ∇V ∇Vᵀ is left to the solvers that
        use the penalty: it is a dense rank-one term)."""
        hb, tri = self.volume_hessian_blocks(x)
        return -float(control.pressure) * hb, tri


class GasLaw:
    """A fixed amount of ideal gas enclosed by the membrane: p V^γ = C.

    ``kind="isothermal"`` is γ = 1 (pV = const), ``"adiabatic"`` uses the heat-capacity
    ratio ``gamma`` (1.4 for air).  :meth:`charge` gives the law with C fixed by the state
    after pre-inflation.  The volume is whatever the model measures (an octant model's volume
    is an eighth of the balloon's; C scales with it and p does not).  Units: Pa, m³.
    """

    def __init__(self, kind: str = "isothermal", gamma: float = 1.4):
        if kind not in ("isothermal", "adiabatic"):
            raise ValueError(f"gas law must be 'isothermal' or 'adiabatic', got {kind!r}")
        if kind == "adiabatic" and not (gamma > 1.0 and np.isfinite(gamma)):
            raise ValueError(f"adiabatic gas needs a heat-capacity ratio gamma > 1, got {gamma}")
        self.kind = kind
        self.gamma = 1.0 if kind == "isothermal" else float(gamma)
        self.constant = None

    def charge(self, pressure: float, volume: float) -> "GasLaw":
        """This law charged with the gas at ``pressure`` (Pa) in ``volume`` (m³): a copy that
        knows C; the law itself is left as it is."""
        if pressure <= 0 or volume <= 0:
            raise ValueError(f"the gas needs a positive pressure and volume to start from, got "
                             f"p = {pressure} Pa, V = {volume} m^3")
        gas = copy.copy(self)
        gas.constant = float(pressure) * float(volume) ** self.gamma
        return gas

    def _check(self):
        if self.constant is None:
            raise ValueError("charge the gas (GasLaw.charge(p, V)) before using it")

    def pressure(self, volume: float) -> float:
        self._check()
        return self.constant / float(volume) ** self.gamma

    def volume_at(self, pressure: float) -> float:
        """The volume (m³) the gas fills at ``pressure`` (Pa)."""
        self._check()
        return (self.constant / pressure) ** (1.0 / self.gamma)

    def dvolume_dp(self, pressure: float) -> float:
        return -self.volume_at(pressure) / (self.gamma * pressure)

    def invariant(self, pressure: float, volume: float) -> float:
        """p V^γ: constant along any run with this gas."""
        return float(pressure) * float(volume) ** self.gamma

    def potential(self, volume: float) -> float:
        """The gas's potential energy Φ(V) (J, up to a constant), dΦ/dV = −p(V): the work the
        gas does as the membrane lets it expand.  E(x) + Φ(V(x)) is the total potential of
        a sealed balloon, which the solvers' line search descends."""
        self._check()
        v = float(volume)
        if self.gamma == 1.0:
            return -self.constant * np.log(v)
        return self.constant * v ** (1.0 - self.gamma) / (self.gamma - 1.0)


@dataclass(frozen=True)
class GasState:
    """The control-volume gas at one instant: mass (kg), volume (m³, whole balloon),
    absolute pressure (Pa), temperature (K) and time (s).  A value: each step makes a new
    one (:meth:`ControlVolumeGas.advance`), kept in the explicit solver's state."""

    mass: float
    volume: float
    pressure: float
    temperature: float
    time: float = 0.0


class ControlVolumeGas:
    """Ideal gas with mass inflow: the uniform-pressure control-volume (airbag) model.

    The gas has mass m (kg) and temperature T (K) in the volume V the membrane encloses,
    p = m R T / V.  Gas enters at ``inflow_rate`` (kg/s; a number or a function of time
    t in s) with stagnation temperature ``inflow_temperature``.  With
    ``thermal="adiabatic"`` (the airbag model of Wang & Nefske) the walls exchange no
    heat, so the internal energy U = m c_v T = p V / (γ − 1) obeys

        dU/dt = c_p T_in ṁ − p dV/dt;

    with ``"isothermal"`` the gas stays at T_in.  :meth:`advance` integrates one time
    step given the volume at its end, with the trapezoidal rule for the p dV work (solved
    in closed form for the new pressure), so a sealed adiabatic gas keeps p V^γ to
    second order in the step.  The law holds no state: :meth:`fill` gives the first
    :class:`GasState`, :meth:`advance` the next.

    ``volume_factor`` is the real volume over the model's (8 for an octant model):
    masses and rates are those of the whole balloon.  Units: kg, K, Pa, m³, J/(kg K).
    """

    def __init__(self, inflow_rate=0.0, inflow_temperature: float = 293.15, thermal: str = "adiabatic",
                 gamma: float = 1.4, gas_constant: float = 287.05, volume_factor: float = 1.0):
        if thermal not in ("adiabatic", "isothermal"):
            raise ValueError(f"thermal must be 'adiabatic' or 'isothermal', got {thermal!r}")
        for name, v in (("inflow_temperature", inflow_temperature), ("gas_constant", gas_constant),
                        ("volume_factor", volume_factor)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        if not (np.isfinite(gamma) and gamma > 1.0):
            raise ValueError(f"gamma must exceed 1, got {gamma}")
        self.rate = inflow_rate if callable(inflow_rate) else (lambda t, r=float(inflow_rate): r)
        self.inflow_temperature, self.thermal = float(inflow_temperature), thermal
        self.gamma, self.gas_constant, self.volume_factor = float(gamma), float(gas_constant), float(volume_factor)
        self.cp = self.gamma * self.gas_constant / (self.gamma - 1.0)

    def fill(self, pressure: float, model_volume: float, temperature: float | None = None) -> GasState:
        """Gas at ``pressure`` (Pa) in the model's volume (m³), at T (default T_in), at t = 0."""
        t = self.inflow_temperature if temperature is None else float(temperature)
        if not (pressure > 0 and model_volume > 0 and t > 0):
            raise ValueError(f"the gas needs positive p, V and T to start from, got p = {pressure} Pa, "
                             f"V = {model_volume} m^3, T = {t} K")
        volume = float(model_volume) * self.volume_factor
        return GasState(float(pressure) * volume / (self.gas_constant * t), volume, float(pressure), t)

    def advance(self, gas: GasState, dt: float, model_volume: float) -> GasState:
        """The gas ``gas`` after dt (s), at the model volume (m³) at the end of the step."""
        v1 = float(model_volume) * self.volume_factor
        dm = 0.5 * (self.rate(gas.time) + self.rate(gas.time + dt)) * dt
        if gas.mass + dm <= 0:
            raise ValueError(f"the outflow empties the gas at t = {gas.time + dt:g} s")
        m1 = gas.mass + dm
        if self.thermal == "isothermal":
            p1 = m1 * self.gas_constant * self.inflow_temperature / v1
        else:
            g1, dv = self.gamma - 1.0, v1 - gas.volume
            p1 = (gas.pressure * (gas.volume / g1 - 0.5 * dv) + self.cp * self.inflow_temperature * dm) \
                / (v1 / g1 + 0.5 * dv)
        return GasState(m1, v1, p1, p1 * v1 / (m1 * self.gas_constant), gas.time + dt)

    def membrane_pressure(self, gas: GasState) -> float:
        """The pressure (Pa) the membrane carries: the gas's own."""
        return gas.pressure


class AmbientGas(GasLaw):
    """:class:`GasLaw` on the absolute pressure: (p + ambient) V^γ = const, p the gauge
    pressure (Pa) the membrane carries, ``ambient`` the outside pressure (Pa; 0 is the
    plain gauge-pressure law, 101325 a sealed balloon in air)."""

    def __init__(self, kind: str = "isothermal", gamma: float = 1.4, ambient: float = 0.0):
        super().__init__(kind, gamma)
        self.ambient = float(ambient)

    def charge(self, pressure: float, volume: float) -> "AmbientGas":
        return super().charge(pressure + self.ambient, volume)

    def pressure(self, volume: float) -> float:
        return super().pressure(volume) - self.ambient

    def volume_at(self, pressure: float) -> float:
        return super().volume_at(pressure + self.ambient)

    def dvolume_dp(self, pressure: float) -> float:
        return super().dvolume_dp(pressure + self.ambient)

    def invariant(self, pressure: float, volume: float) -> float:
        return super().invariant(pressure + self.ambient, volume)

    def potential(self, volume: float) -> float:
        """Φ(V) of the absolute-pressure law plus the ambient's work p_amb V (J)."""
        return super().potential(volume) + self.ambient * float(volume)


class GaugeGas:
    """A :class:`ControlVolumeGas` seen by the quarter model: the gas fills the bubble plus a
    chamber below the sheet (``chamber`` m³, whole), and the membrane feels the gauge
    pressure p − p_ambient.  ``advance`` and ``membrane_pressure`` as for the gas itself
    (what :func:`~warpballoon.solvers.dynamics.verlet_step` uses); ``fill`` takes the
    model volume alone: the gas starts at the ambient pressure."""

    def __init__(self, gas: ControlVolumeGas, ambient: float, chamber: float, share: float = 0.25):
        self.gas, self.ambient, self.offset = gas, float(ambient), float(chamber) * share

    def fill(self, model_volume: float) -> GasState:
        """Gas at the ambient pressure in the bubble's (model) volume plus the chamber."""
        return self.gas.fill(self.ambient, model_volume + self.offset)

    def advance(self, gas: GasState, dt: float, model_volume: float) -> GasState:
        return self.gas.advance(gas, dt, model_volume + self.offset)

    def membrane_pressure(self, gas: GasState) -> float:
        """The gauge pressure (Pa)."""
        return gas.pressure - self.ambient
