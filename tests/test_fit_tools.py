"""The fit's own parts, without a scene: Latin-hypercube starts, the grouping of minima,
a negative parameter through the log transform, and the residual scales."""

import math

import numpy as np
import pytest

from warpballoon.identify import distinct_minima, fit, parse_scan, parse_starts
from warpballoon.measurement import Measurement, parse_sigmas, residual_scales
from warpballoon.protocol import DataColumns
from warpballoon.scene import BadInput


def _record(values: dict, misfit: float, status: int = 1, se: float = 1e-4) -> dict:
    return {"rms_misfit": misfit, "optimizer_status": status,
            "parameters": {n: {"value": v, "standard_error": se * abs(v)} for n, v in values.items()}}


def test_starts_fill_the_bounds_and_a_decade_where_a_bound_is_open():
    starts = parse_starts(8, ["a", "b"], {"a": 2.0, "b": -3.0}, {"a": (0.0, math.inf), "b": (-10.0, -1.0)}, seed=3)
    a = np.array([s["a"] for s in starts])
    b = np.array([s["b"] for s in starts])
    assert np.all((0.2 < a) & (a < 20.0)) and np.all((-10.0 < b) & (b < -1.0))  # b keeps the start's sign
    # a Latin hypercube: one draw in each eighth of ln a's range
    bins = np.floor((np.log(a) - math.log(0.2)) / (math.log(100.0) / 8)).astype(int)
    assert sorted(bins) == list(range(8))
    assert parse_starts(1, ["a"], {"a": 1.0}, {"a": (0.0, 2.0)}, 0) is None
    with pytest.raises(BadInput, match="--starts must be >= 1"):
        parse_starts(0, ["a"], {"a": 1.0}, {"a": (0.0, 2.0)}, 0)


def test_minima_group_converged_fits_only():
    fits = [_record({"a": 1.0, "b": 2.0}, 0.1), _record({"a": 1.00005, "b": 2.0001}, 0.1001),
            _record({"a": 1.5, "b": 2.0}, 0.3), _record({"a": 1.2, "b": 2.0}, 0.2, status=0),
            _record({"a": 1.5, "b": 2.0}, 0.3001, se=math.inf)]
    minima = distinct_minima(fits, ["a", "b"])
    assert [m["starts"] for m in minima] == [2, 2] and [m["a"] for m in minima] == [1.0, 1.5]
    # an infinite standard error does not swallow every other fit
    wide = distinct_minima([_record({"a": 1.0}, 0.1, se=math.inf), _record({"a": 3.0}, 0.2)], ["a"])
    assert len(wide) == 2


def test_a_negative_parameter_keeps_its_sign_and_is_fitted():
    """y = θ x with θ = −2 from a start of −0.5 within (−10, 0)."""
    x = np.linspace(0.0, 1.0, 6)
    meas = Measurement("x", x, (-2.0 * x)[:, None], ("y",), np.zeros((6, 0)), ())
    res = fit(lambda v: ((v["t"] * x)[:, None], x[:, None, None]), meas, ["t"], {"t": -0.5}, {"t": (-10.0, 0.0)},
              progress=None)
    assert res["parameters"]["t"]["value"] == pytest.approx(-2.0, rel=1e-8)


def test_residual_scales_and_sigmas():
    meas = Measurement("x", np.array([0.0, 1.0, 2.0]), np.array([[9.0, 0.0], [-3.0, 1.0], [2.0, 2.0]]),
                       ("p", "q"), np.zeros((3, 0)), ())
    spec = DataColumns("x", ("p", "q"), scale="max")
    assert list(residual_scales(meas, spec, {})) == [3.0, 2.0]  # the loaded rows' largest magnitude
    assert list(residual_scales(meas, spec, parse_sigmas(["q=0.5"], meas))) == [3.0, 0.5]
    assert list(residual_scales(meas, DataColumns("x", ("p", "q")), {})) == [1.0, 1.0]
    for bad in ("q=-1", "q=nan", "r=1", "q"):
        with pytest.raises(BadInput, match="--sigma"):
            parse_sigmas([bad], meas)


def test_a_scan_of_a_negative_parameter():
    name, values = parse_scan("b=-4:-1:3", ["a", "b"], {"a": (0.0, math.inf), "b": (-10.0, 0.0)})
    assert name == "b" and values == pytest.approx([-4.0, -2.0, -1.0])
    for bad in ("b=-1:1:3", "b=-20:-1:3", "b=-4:-1:1", "b=0:1:3"):
        with pytest.raises(BadInput, match="--scan"):
            parse_scan(bad, ["a", "b"], {"a": (0.0, math.inf), "b": (-10.0, 0.0)})
