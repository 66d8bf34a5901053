"""The control-volume (airbag) gas with mass inflow: energy balance and a transient inflation."""

import numpy as np
import pytest

from warpballoon.loads import ControlVolumeGas
from warpballoon.materials import NeoHookean
from warpballoon.reference.closed_form import sphere_pressure, sphere_volume
from warpballoon.setups import sphere_model
from warpballoon.model import Control
from warpballoon.solvers.dynamics import verlet_init, verlet_step
from warpballoon.solvers.loadstep import continuation

R, T_IN = 287.05, 293.15


def test_filling_a_rigid_vessel_heats_the_gas_towards_gamma_t_in():
    """Adiabatic filling at constant V: U = U0 + c_p T_in Δm exactly, so
    T = T_in (m0 + γ Δm) / m — the classic T → γ T_in of a vessel filled from empty."""
    law = ControlVolumeGas(2e-3, T_IN, "adiabatic")
    gas = law.fill(1e3, 0.1)
    m0 = gas.mass
    for _ in range(500):
        gas = law.advance(gas, 1e-2, 0.1)
    dm = 2e-3 * 5.0
    assert gas.mass == pytest.approx(m0 + dm, rel=1e-12)
    assert gas.temperature == pytest.approx(T_IN * (m0 + 1.4 * dm) / (m0 + dm), rel=1e-12)
    assert gas.temperature > 1.3 * T_IN
    assert gas.pressure == pytest.approx(gas.mass * R * gas.temperature / 0.1, rel=1e-12)


def test_sealed_adiabatic_gas_keeps_p_v_gamma_to_second_order():
    drift = []
    for n in (200, 400):
        law = ControlVolumeGas(0.0, T_IN, "adiabatic")
        gas = law.fill(1e5, 1.0)
        for k in range(1, n + 1):
            gas = law.advance(gas, 1.0 / n, 1.0 + 0.3 * np.sin(0.5 * np.pi * k / n))
        drift.append(abs(gas.pressure * gas.volume ** 1.4 / 1e5 - 1))
    assert drift[0] < 1e-4
    assert 3.5 < drift[0] / drift[1] < 4.5


def test_slow_inflow_inflates_the_balloon_along_its_static_curve():
    """Isothermal inflow into an octant balloon (explicit dynamics, light damping) ends
    where a quasi-static volume-controlled solve of the same model is, and p V = m R T."""
    mat, r0, h = NeoHookean(1e5), 0.05, 3e-4
    model = sphere_model(r0, h, mat, 6, octants=1, density=1100.0)
    st = model.initial_state()
    lam_end, t_end, dt = 1.3, 0.4, 2e-5
    m_end = sphere_pressure(mat, r0, h, lam_end) * sphere_volume(r0, lam_end) / (R * T_IN)
    law = ControlVolumeGas(m_end / t_end, T_IN, "isothermal", volume_factor=8.0)
    first = law.fill(1.0, st.volume)
    s = verlet_init(model, st, Control(), law, first)
    for _ in range(int(round(t_end / dt))):
        verlet_step(model, s, dt, damping=300.0, gas=law)
    gas, m0 = s.gas, first.mass
    assert first.time == 0.0 and gas.time == pytest.approx(t_end, rel=1e-12)  # the filled state is left as it was
    assert gas.mass == pytest.approx(m0 + m_end, rel=1e-9)
    assert gas.pressure * gas.volume == pytest.approx(gas.mass * R * T_IN, rel=1e-12)
    assert gas.volume == pytest.approx(8 * model.volume(s.x.numpy()), rel=1e-12)
    static = continuation(model, model.initial_state(), "volume",
                          np.linspace(st.volume, gas.volume / 8, 6)[1:])[-1]
    assert gas.pressure / static.pressure - 1 == pytest.approx(0.0, abs=5e-3)
    assert gas.volume > 0.9 * sphere_volume(r0, lam_end)


def test_bad_input():
    with pytest.raises(ValueError, match="thermal"):
        ControlVolumeGas(thermal="polytropic")
    with pytest.raises(ValueError, match="gamma"):
        ControlVolumeGas(gamma=1.0)
    model = sphere_model(0.05, 3e-4, NeoHookean(1e5), 2, octants=1)
    with pytest.raises(ValueError, match="fill"):
        verlet_init(model, None, Control(), ControlVolumeGas())
    with pytest.raises(ValueError, match="fill"):
        verlet_step(model, verlet_init(model, model.initial_state(), Control()), 1e-6, gas=ControlVolumeGas())
    with pytest.raises(ValueError, match="positive"):
        ControlVolumeGas().fill(-1.0, 1.0)
    with pytest.raises(ValueError, match="empties"):
        law = ControlVolumeGas(-1.0)
        law.advance(law.fill(1e5, 1e-3), 1.0, 1e-3)
