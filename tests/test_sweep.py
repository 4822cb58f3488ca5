"""Sweeps: variant overrides reach the scenario, failures become rows, the table is complete."""

from __future__ import annotations

from pathlib import Path

import pytest

from dlcc_pin.sweep import apply_variant, markdown_table, sweep


def test_trajectory_override_reaches_task_and_base(planar_scenario):
    sc = apply_variant(planar_scenario, {"trajectory": {"direction": "ccw"}, "tolerance": 0.02})
    assert sc.task_trajectory.params["direction"] == "ccw"
    assert sc.base_path.params["direction"] == "ccw"
    assert sc.tolerance == 0.02
    # the original is untouched (frozen dataclass, copied params)
    assert planar_scenario.task_trajectory.params["direction"] == "cw"


def test_unknown_field_is_refused(planar_scenario):
    from dlcc_pin.errors import ScenarioError

    with pytest.raises(ScenarioError, match="toleranse"):
        apply_variant(planar_scenario, {"toleranse": 0.01})


def test_sweep_rows_and_failure_row(planar_scenario):
    """A feasible variant gives a DLCC on the precision grid; motors too weak for the empty
    robot give an error row (no payload is feasible) instead of stopping the sweep."""
    variants = {
        "lqr coarse": {"controller": "lqr", "precision": 5.0},
        "impossible": {"controller": "lqr", "stall_torque": (0.1, 0.1), "precision": 5.0},
    }
    rows = sweep(planar_scenario, variants, progress=False)
    assert [r.name for r in rows] == list(variants)
    ok, bad = rows
    assert ok.error is None and ok.dlcc_kg is not None
    assert ok.next_infeasible_kg == pytest.approx(ok.dlcc_kg + 5.0)
    assert bad.error is not None and "infeasible already" in bad.error and bad.dlcc_kg is None
    table = markdown_table(rows, paper_kg=5.04)
    assert "lqr coarse" in table and "impossible" in table and "| paper | 5.04 |" in table


CURVED = """
[robot]
urdf = "{urdf}"
base = "planar"
initial_configuration = {{ joint2 = 1.5707963267948966 }}

[task]
axes = ["x", "y"]
[task.trajectory]
type = "straight_line"
start = [0.5, 0.5]
end = [0.7, 0.7]
duration = 2.0

[redundancy]
nonholonomic = "differential_drive"
L0 = 0.4
base_coordinates = ["x_f", "y_f"]
[redundancy.base_path]       # a left turn: the heading, hence the arm, depends on L0
type = "arc_length"
waypoints = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.3]]
corner_radius = 0.15
duration = 2.0

[motors]
stall_torque = [34.67, 12.21]
no_load_speed = [5.37, 5.09]

[controller]
type = "lqr"
payload_aware = false

[dlcc]
tolerance = 0.01
precision = 4.0
m_max = 40.0
motion_dt = 0.02
"""


def test_motion_is_reused_only_for_an_equal_motion_spec(tmp_path, monkeypatch):
    """On a curved base path a variant of L0 gets its own desired motion, equal to that of a
    standalone run with that L0, and the same DLCC; a variant of the tolerance reuses the
    motion (the desired-motion solver runs once per distinct motion spec)."""
    import numpy as np

    import dlcc_pin.scenario as scenario_module
    from dlcc_pin.scenario import build_study, load_scenario

    urdf = Path(__file__).resolve().parents[1] / "robots" / "planar_mobile_manipulator.urdf"
    path = tmp_path / "curved.toml"
    path.write_text(CURVED.format(urdf=urdf.as_posix()))
    sc = load_scenario(path)

    solved = []
    solve = scenario_module.solve_desired_motion
    monkeypatch.setattr(
        scenario_module, "solve_desired_motion", lambda *a, **k: solved.append(1) or solve(*a, **k)
    )
    motions: dict = {}
    variants = {"as given": {}, "L0=0.8": {"L0": 0.8}, "looser": {"tolerance": 0.02}}
    rows = sweep(sc, variants, progress=False, motions=motions)
    assert all(r.error is None for r in rows), [r.error for r in rows]
    assert len(solved) == 2 and len(motions) == 2
    assert sc.with_overrides(tolerance=0.02).motion_spec() == sc.motion_spec()
    assert sc.with_overrides(L0=0.8).motion_spec() != sc.motion_spec()

    alone = build_study(sc.with_overrides(L0=0.8))
    swept = motions[sc.with_overrides(L0=0.8).motion_spec()]
    assert np.array_equal(swept.q, alone.motion.q) and np.array_equal(swept.qdot, alone.motion.qdot)
    # the two motions differ: the heading follows the turn by a law that depends on L0
    first = motions[sc.motion_spec()]
    assert np.max(np.abs(first.q[:, 2] - swept.q[:, 2])) > 1e-2
    result = alone.search(progress=False)
    assert rows[1].dlcc_kg == result.dlcc_kg
    assert rows[1].next_infeasible_kg == result.next_infeasible_kg
    assert rows[1].max_tracking_error_m == result.full_load.max_tracking_error


def test_a_motion_of_another_robot_is_refused(planar_scenario, planar_study, tmp_path):
    """build_study(sc, motion=...) refuses a desired motion that cannot be the scenario's."""
    from dlcc_pin.errors import ScenarioError
    from dlcc_pin.scenario import build_study, load_scenario

    urdf = (Path(__file__).resolve().parents[1] / "robots" / "planar_mobile_manipulator.urdf")
    path = tmp_path / "curved.toml"
    path.write_text(CURVED.format(urdf=urdf.as_posix()))
    short = load_scenario(path)  # same robot, 2 s instead of 12 s
    with pytest.raises(ScenarioError, match="lasts 12 s but the task 2 s"):
        build_study(short, motion=planar_study.motion)
    fixed = planar_scenario.with_overrides(base="fixed", nonholonomic="none", L0=0.0,
                                           base_path_coordinates=[], base_path=None,
                                           q0={"joint2": 1.5})
    with pytest.raises(ScenarioError, match="coordinates x_f, y_f, theta0, joint1, joint2 but"):
        build_study(fixed, motion=planar_study.motion)
