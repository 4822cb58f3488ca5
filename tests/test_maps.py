"""Maps, engine-independent: ranges and lists, the grid, point keys, the append-only store (torn
last line), resume, error rows and the final files. The engine here is the serial one; the Dask
engine has its own tests (tests/test_maps_dask.py).

The points are the Puma reachable case with an LQR and coarse payload grids: about a second
each, and a DLCC that depends on the grid, so a row given to the wrong point is seen.
"""

from __future__ import annotations

import csv
import functools
import json
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.maps import (
    Axis,
    MapPoint,
    PointResult,
    PointStore,
    grid,
    parse_axis,
    plan_map,
    point_key,
    run_map,
    variant_of,
)

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PUMA = SCENARIOS / "puma_track.toml"
CHEAP = ["controller=lqr", "m_max=4.0", "precision=0.25,0.5,0.7"]


# --- ranges, lists, grid -------------------------------------------------------------------------


def test_range_is_linspace_with_both_ends():
    ax = parse_axis("time_scale=0.8:1.2:3")
    assert ax == Axis("time_scale", (0.8, 1.0, 1.2))
    ax = parse_axis("tolerance=0.001:0.002:11")
    assert np.allclose(ax.values, np.linspace(0.001, 0.002, 11), rtol=0, atol=1e-15)
    assert ax.values[3] == 0.0013  # tidied: not 0.0013000000000000002
    assert parse_axis("m_max=50:100:6").values == (50, 60, 70, 80, 90, 100)
    assert parse_axis("precision=0.5:0.5:1").values == (0.5,)


def test_lists_read_values_as_toml():
    ax = parse_axis("controller=ghjb,lqr")
    assert ax.values == ("ghjb", "lqr") and not ax.numeric
    assert parse_axis("strict_torque=true,false").values == (True, False)
    # commas inside brackets belong to one value
    assert parse_axis("stall_torque=[40, 120, 26.68],[20, 60, 13.34]").values == (
        [40, 120, 26.68],
        [20, 60, 13.34],
    )
    assert parse_axis("tolerance=0.002").values == (0.002,)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("tolerance", "FIELD=V1"),
        ("=1,2", "field name is empty"),
        ("tolerance=", "no value"),
        ("tolerance=a:1:3", "needs numbers"),
        ("tolerance=0:1:0", "integer >= 1"),
        ("tolerance=0:1:2.5", "integer >= 1"),
        ("tolerance=0:1:1", "START = STOP"),
        ("tolerance=0.1,0.1", "listed twice"),
        ("tolerance=0.1,,0.2", "empty value"),
    ],
)
def test_bad_set_is_refused_with_its_text(text, match):
    with pytest.raises(ScenarioError, match=match) as info:
        parse_axis(text)
    assert f"--set {text}" in str(info.value)


def test_grid_last_axis_fastest_and_names():
    pts = grid([Axis("a", (1, 2)), Axis("b", ("x", "y", "z"))])
    assert [p.overrides for p in pts][:4] == [
        {"a": 1, "b": "x"},
        {"a": 1, "b": "y"},
        {"a": 1, "b": "z"},
        {"a": 2, "b": "x"},
    ]
    assert len(pts) == 6 and pts[0].name == "a=1, b=x"
    assert grid([]) == [MapPoint(())] and grid([])[0].name == "as given"
    with pytest.raises(ScenarioError, match="varied twice"):
        grid([Axis("a", (1,)), Axis("a", (2,))])


def test_variant_gathers_trajectory_keys():
    assert variant_of({"trajectory.direction": "ccw", "tolerance": 0.01}) == {
        "trajectory": {"direction": "ccw"},
        "tolerance": 0.01,
    }


def test_point_key_depends_on_text_overrides_and_version_only():
    k = point_key("a = 1", {"x": 1, "y": 2}, "0.1")
    assert k == point_key("a = 1", {"y": 2, "x": 1}, "0.1")  # order of the fields
    assert (
        len(
            {
                k,
                point_key("a = 2", {"x": 1, "y": 2}, "0.1"),
                point_key("a = 1", {"x": 1, "y": 3}, "0.1"),
                point_key("a = 1", {"x": 1, "y": 2}, "0.2"),
            }
        )
        == 4
    )


def test_point_key_reads_the_robot_file(tmp_path):
    """An edited URDF makes every point new (a resumed map never reuses a stale DLCC)."""
    import shutil

    text = PUMA.read_text()
    urdf_line = next(line for line in text.splitlines() if line.startswith("urdf"))
    urdf = (PUMA.parent / urdf_line.split("=", 1)[1].split("#")[0].strip().strip('"')).resolve()
    shutil.copy(urdf, tmp_path / "robot.urdf")
    scenario = tmp_path / "s.toml"
    scenario.write_text(text.replace(urdf_line, 'urdf = "robot.urdf"'))
    keys = plan_map(scenario, CHEAP).keys
    assert plan_map(scenario, CHEAP).keys == keys  # same files: same points
    (tmp_path / "robot.urdf").write_text(
        (tmp_path / "robot.urdf").read_text().replace("</robot>", "<!-- edited -->\n</robot>")
    )
    edited = plan_map(scenario, CHEAP).keys
    assert len(set(edited)) == len(keys) and not set(edited) & set(keys)


def test_plan_refuses_a_bad_point_before_computing():
    with pytest.raises(ScenarioError, match="toleranse"):
        plan_map(PUMA, ["toleranse=0.1,0.2"])
    with pytest.raises(ScenarioError, match=r"\[dlcc.tolerance\] point tolerance=-1: must be"):
        plan_map(PUMA, ["tolerance=0.002,-1"])
    with pytest.raises(ScenarioError, match="not found"):
        plan_map(SCENARIOS / "nope.toml", [])


# --- the store ----------------------------------------------------------------------------------


def _row(key: str, dlcc: float | None = 1.0, **kw) -> PointResult:
    return PointResult(key, f"p={key}", {"p": key}, dlcc_kg=dlcc, **kw)


def test_store_round_trip_inf_and_torn_last_line(tmp_path):
    path = tmp_path / "sweep.jsonl"
    with PointStore(path) as store:
        store.append(_row("a", open_loop_bound_kg=float("inf")))
        store.append(_row("b", 2.0))
    text = path.read_text()
    assert text.count("\n") == 2 and '"inf"' in text
    path.write_text(text + text.splitlines()[1][:17])  # a client killed mid-write
    got = PointStore(path).load()
    assert set(got.rows) == {"a", "b"} and got.ignored_lines == 1
    assert got.rows["a"].open_loop_bound_kg == float("inf") and got.rows["b"].dlcc_kg == 2.0
    with PointStore(path) as store:  # the torn tail is cut before appending
        store.append(_row("c", 3.0))
    lines = path.read_text().splitlines()
    assert [json.loads(x)["key"] for x in lines] == ["a", "b", "c"]


def test_store_last_row_of_a_key_wins_and_error_kinds(tmp_path):
    path = tmp_path / "sweep.jsonl"
    with PointStore(path) as store:
        store.append(_row("a", None, error="worker died", error_kind="worker"))
        store.append(_row("a", 4.0))
        store.append(_row("b", None, error="infeasible already", error_kind="dlcc"))
        store.append(_row("c", None, error="boom", error_kind="exception"))
    rows = PointStore(path).load().rows
    assert rows["a"].dlcc_kg == 4.0 and rows["a"].reusable
    assert rows["b"].reusable and not rows["c"].reusable


# --- runs (serial engine) -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def cheap_map(tmp_path_factory):
    """The Puma points computed once, serially; (plan, result, folder)."""
    out = tmp_path_factory.mktemp("map")
    plan = plan_map(PUMA, CHEAP)
    return plan, run_map(plan, out, progress=False), out


def reference_dlcc(overrides: dict) -> tuple[float, float]:
    """The point computed by the library's one-scenario path (no map code)."""
    return _reference(json.dumps(overrides, sort_keys=True))


@functools.lru_cache
def _reference(overrides_json: str) -> tuple[float, float]:
    from dlcc_pin.scenario import build_study, load_scenario
    from dlcc_pin.sweep import apply_variant

    sc = apply_variant(load_scenario(PUMA), json.loads(overrides_json))
    res = build_study(sc).search(progress=False)
    return res.dlcc_kg, res.open_loop.mass_kg


def test_serial_map_equals_standalone_searches(cheap_map):
    plan, result, _ = cheap_map
    assert result.computed == 3 and result.reused == 0 and result.failed == 0
    dlccs = [r.dlcc_kg for r in result.rows]
    assert len(set(dlccs)) == 3  # the grid sets the DLCC: rows cannot be swapped unseen
    for point, key, row in zip(plan.points, plan.keys, result.rows, strict=True):
        assert row.overrides == point.overrides and row.key == key
        assert (row.dlcc_kg, row.open_loop_bound_kg) == reference_dlcc(point.overrides)
        assert row.limiting_joint in ("joint1", "joint2", "joint3", "tracking")


def test_final_files(cheap_map):
    _plan, result, out = cheap_map
    assert {p.name for p in result.paths.values()} == {
        "sweep.json",
        "sweep.md",
        "sweep.csv",
        "sweep.png",
    }
    rows = json.loads((out / "sweep.json").read_text())
    assert [r["dlcc_kg"] for r in rows] == [r.dlcc_kg for r in result.rows]
    table = list(csv.DictReader((out / "sweep.csv").open()))
    assert [float(r["precision"]) for r in table] == [0.25, 0.5, 0.7]
    assert [float(r["dlcc_kg"]) for r in table] == [r.dlcc_kg for r in result.rows]
    md = (out / "sweep.md").read_text()
    assert "precision=0.25" in md and "3 computed on serial" in md
    assert not list(out.parent.glob(".dlcc-tmp-*"))  # the staging folder is gone


def test_rerun_reuses_every_point(cheap_map, capsys):
    plan, result, out = cheap_map
    notes = []
    again = run_map(plan, out, progress=True, log=notes.append, figure=False)
    bar = capsys.readouterr().err
    assert "3/3" in bar and "failed=0" in bar and "reused=3" in bar  # the progress bar
    assert again.reused == 3 and again.computed == 0 and again.workers is None
    assert again.rows == result.rows
    assert notes == [f"reused 3 of 3 points from {out / 'sweep.jsonl'}"]


def test_resume_after_an_interrupted_map(cheap_map, tmp_path):
    """A store cut after one complete line and half of the next (the client killed): the rerun
    reuses one point, computes two, ends with three complete lines and the same numbers."""
    plan, result, out = cheap_map
    lines = (out / "sweep.jsonl").read_text().splitlines()
    (tmp_path / "sweep.jsonl").write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    notes = []
    resumed = run_map(plan, tmp_path, progress=False, log=notes.append, figure=False)
    assert (resumed.reused, resumed.computed, resumed.ignored_lines) == (1, 2, 1)
    assert "reused 1 of 3" in notes[0] and "1 incomplete line(s) ignored" in notes[0]
    assert [r.dlcc_kg for r in resumed.rows] == [r.dlcc_kg for r in result.rows]
    stored = [json.loads(x) for x in (tmp_path / "sweep.jsonl").read_text().splitlines()]
    assert sorted(r["key"] for r in stored) == sorted(plan.keys)


def test_error_rows_are_kept_and_failures_retried(tmp_path):
    """An infeasible point is a reused 'dlcc' error row; a point function that raises gives an
    'exception' row (nothing is dropped) that the next run computes again."""
    plan = plan_map(
        PUMA,
        [
            "controller=lqr",
            "m_max=4.0",
            "precision=0.5",
            "stall_torque=[40.0, 120.0, 26.68],[0.1, 0.1, 0.1]",
        ],
    )
    calls = []

    def flaky(*args):
        calls.append(args[3])
        if len(calls) == 1:
            raise RuntimeError("lost the network")
        from dlcc_pin.maps import evaluate_point

        return evaluate_point(*args)

    first = run_map(plan, tmp_path, progress=False, point_fn=flaky, figure=False)
    assert first.failed == 2
    kinds = [r.error_kind for r in first.rows]
    assert kinds == ["exception", "dlcc"]
    assert "RuntimeError: lost the network" in first.rows[0].error
    assert "infeasible already" in first.rows[1].error
    notes = []
    second = run_map(plan, tmp_path, progress=False, point_fn=flaky, log=notes.append, figure=False)
    assert (second.reused, second.computed, second.failed) == (1, 1, 1)
    assert (
        second.rows[0].ok and second.rows[0].dlcc_kg == reference_dlcc(plan.points[0].overrides)[0]
    )
    assert "1 stored error rows computed again" in notes[0]


def test_map_figure_curve_and_heatmap():
    from dlcc_pin.plots import plot_map

    rows = [
        _row(str(i), float(i), open_loop_bound_kg=2.0 * i + 1, limiting_joint="joint2")
        for i in range(3)
    ]
    rows[1] = _row("1", None, error="infeasible already", error_kind="dlcc")
    fig = plot_map(rows, [Axis("time_scale", (0.8, 1.0, 1.2)), Axis("precision", (0.5,))])
    ax = fig.axes[0]
    (dlcc,) = [ln for ln in ax.lines if ln.get_gid() == "dlcc"]
    assert np.allclose(dlcc.get_xdata(), [0.8, 1.0, 1.2])
    assert np.array_equal(dlcc.get_ydata(), [0.0, np.nan, 2.0], equal_nan=True)
    (err,) = [ln for ln in ax.lines if ln.get_gid() == "error"]
    assert np.allclose(err.get_xdata(), [1.0])
    assert "precision=0.5" in ax.get_title()
    joints = ["joint1", "joint2", "joint1", "joint1", "joint2", "tracking"]
    rows = [_row(str(i), float(i), limiting_joint=j) for i, j in enumerate(joints)]
    fig = plot_map(rows, [Axis("x", (0.0, 0.1)), Axis("y", ("a", "b", "c"))])
    ax = fig.axes[0]
    image = next(c for c in ax.collections if c.get_gid() == "dlcc").get_array()
    assert np.array_equal(np.asarray(image).reshape(3, 2), [[0, 3], [1, 4], [2, 5]])
    marks = {
        c.get_gid(): c.get_offsets().tolist()
        for c in ax.collections
        if str(c.get_gid()).startswith("limiting:")
    }
    assert marks == {
        "limiting:joint1": [[0.0, 0.0], [0.0, 2.0], [0.1, 0.0]],
        "limiting:joint2": [[0.0, 1.0], [0.1, 1.0]],
        "limiting:tracking": [[0.1, 2.0]],
    }
    with pytest.raises(ValueError, match="one or two"):
        plot_map(rows[:1], [Axis("x", (1,))])


def test_vector_components_are_set_one_by_one():
    from dlcc_pin.scenario import load_scenario

    ur5 = load_scenario(SCENARIOS / "ur5_rail.toml")
    assert variant_of({"task.offset[0]": 0.1, "task.offset[2]": -0.05}, ur5) == {
        "task.offset": [0.1, 0.0, -0.05]
    }
    moved = ur5.with_overrides(task_offset=[0.0, 0.2, 0.0])
    assert variant_of({"task_offset[0]": 0.1}, moved) == {"task_offset": [0.1, 0.2, 0.0]}
    assert variant_of({"trajectory.end[1]": 0.0}, ur5) == {"trajectory": {"end": [1.05, 0.0, 0.45]}}
    with pytest.raises(ScenarioError, match=r"--set task.offset\[3\]\] index 3 out of range"):
        variant_of({"task.offset[3]": 0.1}, ur5)
    with pytest.raises(ScenarioError, match="is not a list"):
        variant_of({"tolerance[0]": 0.1}, ur5)


def test_time_scale_map_point_at_one_is_the_scenario_itself(tmp_path):
    """Payload against cycle time: the point time_scale = 1.0 gives the DLCC of the scenario
    without the key (same spec, same motion), the others a different motion."""
    plan = plan_map(PUMA, ["controller=lqr", "m_max=4.0", "precision=0.5", "time_scale=0.9:1.1:3"])
    assert [p.overrides["time_scale"] for p in plan.points] == [0.9, 1.0, 1.1]
    result = run_map(plan, tmp_path, progress=False, figure=False)
    plain = {"controller": "lqr", "m_max": 4.0, "precision": 0.5}
    assert (result.rows[1].dlcc_kg, result.rows[1].open_loop_bound_kg) == reference_dlcc(plain)
    bounds = [r.open_loop_bound_kg for r in result.rows]
    assert bounds[0] < bounds[1] < bounds[2]  # a faster cycle needs more torque per kg


def test_a_workers_error_rows_carry_the_clients_keys():
    """evaluate_point without a search: a client of another version gets a 'version' row under
    the key that client plans (its version, the robot file digested); a point the worker cannot
    parse gets a 'dlcc' row under the key of the text and overrides alone (no robot to
    digest)."""
    from dlcc_pin.maps import evaluate_point, robot_files_digest, scenario_from_text

    plan = plan_map(PUMA, ["tolerance=0.002,0.003"])
    digest = robot_files_digest(scenario_from_text(plan.scenario_text, plan.source, plan.base_dir))
    assert plan.keys[1] == point_key(plan.scenario_text, {"tolerance": 0.003}, plan.version, digest)
    args = list(plan.task(1))
    args[4] = "0.0-other"
    refused = evaluate_point(*args)
    assert refused.key == point_key(plan.scenario_text, {"tolerance": 0.003}, "0.0-other", digest)
    assert refused.error_kind == "version" and refused.elapsed_s == 0.0
    assert "the client 0.0-other" in refused.error
    bad = evaluate_point(plan.scenario_text, plan.source, plan.base_dir, {"tolerance": -1.0},
                         plan.version)
    assert bad.error_kind == "dlcc" and "tolerance" in bad.error
    assert bad.key == point_key(plan.scenario_text, {"tolerance": -1.0}, plan.version)
