"""solvers.dynamics.explicit_run: the time loop of an explicit run, its stop and its energy books."""

import numpy as np

from warpballoon.materials import NeoHookean
from warpballoon.model import Control
from warpballoon.setups import clamped_disk_model
from warpballoon.solvers.dynamics import EnergyLedger, explicit_run, kinetic_energy, stable_time_step, verlet_init


def test_stops_when_asked_and_books_the_energy():
    model = clamped_disk_model(0.075, 1.57e-3, NeoHookean(115590.0), 4, density=1040.0)
    dt = stable_time_step(model, 0.5)["dt_s"]
    s = verlet_init(model, model.initial_state(), Control(pressure=0.0))
    ledger = EnergyLedger(model, 0.0)
    seen = []

    def on_step(f):
        seen.append((f.k, f.time, f.pressure))
        return f.k == 40

    end = explicit_run(model, s, dt, 1000, on_step, pressure_at=lambda t: 2000.0 * min(t / (40 * dt), 1.0),
                       ledger=ledger)
    assert end.k == 40 and [k for k, _, _ in seen] == list(range(1, 41))
    assert np.isclose(seen[-1][1], 40 * dt) and np.isclose(seen[-1][2], 2000.0)
    assert end.finite and np.array_equal(end.positions(), s.x.numpy())
    # work in = strain + kinetic (no damping), up to the scheme's O(dt²) error
    strain = float(s.e.numpy()[0]) + end.pressure * end.volume
    kin = kinetic_energy(model, s)
    assert ledger.work_in > 0 and abs(ledger.work_in - strain - kin) < 1e-2 * ledger.work_in
