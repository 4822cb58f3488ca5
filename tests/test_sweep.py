"""Sweeps: variant overrides reach the scenario, failures become rows, the table is complete."""

from __future__ import annotations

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
