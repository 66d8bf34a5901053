"""io.Recorder: one row per recorded state, flushed as it goes, and closed on failure."""

import csv

import numpy as np
import pytest

from warpballoon.io import ObservablesCSV, Recorder
from warpballoon.materials import make_material
from warpballoon.setups import sphere_model
from warpballoon.solvers.loadstep import continuation

# the module's shared fixture runs once: its tests on one worker of `pytest -n 2 --dist loadgroup`
pytestmark = pytest.mark.xdist_group("recorder")


@pytest.fixture(scope="module")
def model():
    return sphere_model(0.05, 3e-4, make_material("neo_hookean", c10=1e5), 2, octants=1)


def rows_of(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_records_every_step_of_a_continuation(model, tmp_path):
    state = model.initial_state()
    with Recorder(tmp_path / "obs.csv", model, lambda k, s: {"step": k, "pressure_Pa": s.pressure}, tmp_path,
                  progress=False) as rec:
        rec.record(state)
        continuation(model, state, "pressure", [100.0, 200.0], on_step=rec)
    assert [r["step"] for r in rows_of(tmp_path / "obs.csv")] == ["0", "1", "2"]
    assert [r["pressure_Pa"] for r in rec.rows] == [0.0, 100.0, 200.0]
    assert sorted(p.name for p in (tmp_path / "vtu").iterdir()) == [f"step_000{k}.vtu" for k in range(3)]
    assert (tmp_path / "series.pvd").read_text().count("<DataSet") == 3


def test_rows_so_far_are_on_disk_when_the_run_fails(model, tmp_path):
    def measure(k, s):
        if k == 2:
            raise RuntimeError("boom")
        return {"step": k}, {"marker": np.full(len(s.x), float(k))}

    state = model.initial_state()
    with pytest.raises(RuntimeError, match="boom"):
        with Recorder(tmp_path / "obs.csv", model, measure, tmp_path, progress=False) as rec:
            for _ in range(3):
                rec.record(state)
    assert rec.csv._fh is None  # closed
    assert [r["step"] for r in rows_of(tmp_path / "obs.csv")] == ["0", "1"]


def test_a_shared_table_stays_open_for_the_next_case(model, tmp_path):
    table = ObservablesCSV(tmp_path / "obs.csv")
    state = model.initial_state()
    for case in ("a", "b"):
        with Recorder(table, model, lambda k, s: {"case": case, "step": k}, progress=False) as rec:
            rec.record(state)
            rec.write({"case": case, "step": 1}, state)
    table.close()
    assert [(r["case"], r["step"]) for r in rows_of(tmp_path / "obs.csv")] == [("a", "0"), ("a", "1"), ("b", "0"),
                                                                                ("b", "1")]


def test_write_table_leaves_a_value_not_reached_empty(tmp_path):
    """The catheter's maxima are None when nothing touched: ``float(None)`` used to raise."""
    from warpballoon.io import write_table

    write_table(tmp_path / "t.csv", {"max_baf": [None, 1.25], "final_baf": [float("nan"), 1.0]})
    assert rows_of(tmp_path / "t.csv") == [{"max_baf": "", "final_baf": ""}, {"max_baf": "1.25", "final_baf": "1"}]
