"""The ``spline`` time law: derivatives, monotonicity, rest to rest, errors, scenarios.

References: central finite differences (h = 1e-5, tolerances 1e-6 on ds/dtau and 1e-5 on
d2s/dtau2, as tests/test_trajectory.py uses for the other laws) and, for one knot, the closed
form derived by hand: the speed is the cubic Hermite piece v1 (3u^2 - 2u^3), u = 2 tau, on
[0, 1/2] (the PCHIP slope at the single knot, a local maximum, is 0; the end slopes are 0),
whose integral scaled to reach 1 is s = u^3 - u^4 / 2 on [0, 1/2], mirrored on [1/2, 1].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import tomllib
from dlcc_pin.trajectory import (
    MAX_SPLINE_KNOTS,
    TIME_LAW_NAMES,
    Polyline,
    SplineLaw,
    time_law,
)

KNOT_SETS = [
    (1.0,),
    (1.0, 2.0, 1.0),
    (0.3, 1.7, 0.2, 2.5, 1.0),
    (1.0, 0.0, 1.0),  # a rest in the middle: still monotone
    tuple(np.random.default_rng(7).uniform(0.05, 3.0, 9)),
]


@pytest.mark.parametrize("knots", KNOT_SETS)
@pytest.mark.parametrize("zero_end", [True, False])
def test_derivatives_match_central_differences(knots, zero_end):
    law = SplineLaw(knots, zero_end_acceleration=zero_end)
    h = 1e-5
    tau = np.linspace(2e-5, 1 - 2e-5, 997)  # avoid the end points (one-sided there)
    _, ds, dds = law.evaluate(tau)
    sp, dsp, _ = law.evaluate(tau + h)
    sm, dsm, _ = law.evaluate(tau - h)
    np.testing.assert_allclose(ds, (sp - sm) / (2 * h), atol=1e-6)
    # the jerk jumps at the knots: a difference straddling one is off by O(h * jump) there
    away = np.min(np.abs(tau[:, None] - np.array(law.knot_times)[None, :]), axis=1) > 2 * h
    np.testing.assert_allclose(dds[away], ((dsp - dsm) / (2 * h))[away], atol=1e-5)


def test_one_knot_matches_the_closed_form():
    assert time_law("spline").knots == (1.0,)  # the default: one knot, the same law
    law = SplineLaw((2.5,))
    np.testing.assert_allclose(time_law("spline").evaluate(0.3), law.evaluate(0.3), atol=1e-15)
    tau = np.linspace(0.0, 1.0, 201)
    u = np.where(tau <= 0.5, 2 * tau, 2 * (1 - tau))
    half = u**3 - u**4 / 2
    ref = np.where(tau <= 0.5, half, 1 - half)
    s, ds, dds = law.evaluate(tau)
    np.testing.assert_allclose(s, ref, atol=1e-14)
    np.testing.assert_allclose(ds, 2 * (3 * u**2 - 2 * u**3), atol=1e-12)  # peak 2 at 1/2
    ref_dds = np.where(tau <= 0.5, 1.0, -1.0) * 24 * u * (1 - u)
    np.testing.assert_allclose(dds, ref_dds, atol=1e-11)
    assert law.peak_velocity() == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("knots", KNOT_SETS)
def test_monotone_and_rest_to_rest(knots):
    law = SplineLaw(knots)
    tau = np.linspace(0.0, 1.0, 20001)
    s, ds, dds = law.evaluate(tau)
    assert np.all(ds >= -1e-15)
    assert np.all(np.diff(s) >= -1e-15)
    assert (s[0], s[-1]) == (0.0, 1.0)
    assert (ds[0], ds[-1], dds[0], dds[-1]) == (0.0, 0.0, 0.0, 0.0)
    # held at rest outside [0, 1]
    out = law.evaluate(np.array([-0.5, 1.5]))
    assert out[0].tolist() == [0.0, 1.0] and out[1].tolist() == [0.0, 0.0]
    # the acceleration is continuous at the knots (the speed is C1)
    for t in law.knot_times:
        a_left = law.evaluate(t - 1e-9)[2]
        a_right = law.evaluate(t + 1e-9)[2]
        assert abs(a_left - a_right) < 1e-5


def test_free_end_acceleration_is_pchips_own():
    law = SplineLaw((1.0, 2.0, 1.0), zero_end_acceleration=False)
    _, ds, dds = law.evaluate(np.array([0.0, 1.0]))
    assert ds.tolist() == [0.0, 0.0]
    assert dds[0] > 0 and dds[1] < 0  # jumps from 0 at rest, as the cubic's does
    assert law.to_table() == {"name": "spline", "knots": [1.0, 2.0, 1.0],
                              "zero_end_acceleration": False}


def test_only_the_ratios_of_the_knots_matter():
    tau = np.linspace(0, 1, 51)
    a = SplineLaw((1.0, 2.0, 1.0)).evaluate(tau)
    b = SplineLaw((2.0, 4.0, 2.0)).evaluate(tau)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-13)


def test_scalar_path_gives_the_array_numbers_bit_for_bit():
    law = SplineLaw((0.3, 1.7, 0.2, 2.5))
    for t in np.linspace(-0.1, 1.1, 57):
        one = law.evaluate1(float(t))
        arr = law.evaluate(np.array([t]))
        assert one == tuple(float(v[0]) for v in arr)


def test_sampled_law_takes_the_named_laws_speed():
    law = SplineLaw.sampled("quintic", 5)
    tau = np.array(law.knot_times)
    np.testing.assert_allclose(law.knots, 30 * tau**2 * (1 - tau) ** 2, rtol=1e-15)
    assert law.knot_times == pytest.approx([1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6])
    # the sampled spline is close to the law it samples, not equal
    s = law.evaluate(np.linspace(0, 1, 101))[0]
    q = time_law("quintic").evaluate(np.linspace(0, 1, 101))[0]
    assert 0 < np.max(np.abs(s - q)) < 0.02


def test_registered_and_built_from_a_table():
    assert "spline" in TIME_LAW_NAMES
    law = time_law({"name": "Spline", "knots": [1, 2, 1]})
    assert isinstance(law, SplineLaw) and law.knots == (1.0, 2.0, 1.0)
    assert time_law("spline", knots=[1.0, 2.0, 1.0]) == law
    assert hash(law) == hash(SplineLaw((1.0, 2.0, 1.0)))
    assert law.inverse(0.5)[0] == pytest.approx(0.5, abs=1e-12)  # symmetric knots


def test_in_a_polyline_the_velocity_is_continuous_at_the_waypoints():
    path = Polyline([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], [2.0, 3.0], {"name": "spline",
                                                                    "knots": [1, 3, 2]})
    assert path.max_velocity_jump() < 1e-9


@pytest.mark.parametrize(
    "params, words",
    [
        ({"knots": [1.0, -0.5]}, "knots[1] = -0.5 < 0"),
        ({"knots": [1.0, math.nan]}, "knots[1] must be finite"),
        ({"knots": [math.inf]}, "knots[0] must be finite"),
        ({"knots": []}, "1 to 64 numbers, found 0"),
        ({"knots": [1.0] * (MAX_SPLINE_KNOTS + 1)}, "found 65"),
        ({"knots": [0.0, 0.0]}, "every knot is 0"),
        ({"knots": [1.0, "fast"]}, "knots[1] must be a number"),
        ({"knots": [True]}, "knots[0] must be a number"),
        ({"knots": "1, 2"}, "must be a list of numbers"),
        ({"knots": 3.0}, "must be a list of numbers"),
        ({"knots": None}, "must be a list of numbers"),
    ],
)
def test_bad_knots_are_scenario_errors_naming_the_field(params, words):
    with pytest.raises(ScenarioError) as info:
        time_law("spline", **params)
    assert info.value.field == "time_law.knots"
    assert words in str(info.value)


def test_bad_end_flag_and_unknown_parameter():
    with pytest.raises(ScenarioError, match="zero_end_acceleration must be true or false"):
        time_law("spline", knots=[1.0], zero_end_acceleration="yes")
    with pytest.raises(ScenarioError, match="does not take parameters"):
        time_law("spline", knots=[1.0], accel_fraction=0.2)


PLANAR = "scenarios/planar_square.toml"


def _planar_with(ee_law: str, base_law: str) -> dict:
    with open(PLANAR, "rb") as fh:
        data = tomllib.load(fh)
    for table in (data["task"]["trajectory"], data["redundancy"]["base_path"]):
        table["ee_time_law"] = tomllib.loads(f"x = {ee_law}")["x"]
        table["base_time_law"] = tomllib.loads(f"x = {base_law}")["x"]
    return data


def test_a_scenario_with_spline_laws_loads_and_runs():
    from dlcc_pin.scenario import Scenario, build_study

    data = _planar_with('{ name = "spline", knots = [0.83, 1.33, 1.5, 1.33, 0.83] }',
                        '{ name = "spline", knots = [0.6, 1.6, 1.6, 0.6] }')
    sc = Scenario.from_table(data, source=PLANAR, base_dir="scenarios")
    study = build_study(sc)
    law = study.scenario.task_trajectory.params["ee_time_law"]
    assert law == {"name": "spline", "knots": [0.83, 1.33, 1.5, 1.33, 0.83]}
    res = study.search(progress=False, precision=0.05)
    assert res.dlcc_kg > 0.5  # the sampled-cubic-like law carries a few kg here
    assert res.full_load.feasible and res.next_infeasible_kg is not None


def test_a_bad_knot_in_a_scenario_names_its_field():
    from dlcc_pin.scenario import Scenario, build_study

    data = _planar_with('{ name = "spline", knots = [1.0, -2.0] }', '"quintic"')
    with pytest.raises(ScenarioError) as info:
        build_study(Scenario.from_table(data, source=PLANAR, base_dir="scenarios"))
    assert "task.trajectory.time_law.knots" in str(info.value)
    assert "knots[1] = -2.0 < 0" in str(info.value)
