"""A payload whose controller cannot be designed is an infeasible trial, not a crash."""

from __future__ import annotations

import pytest

from dlcc_pin.controllers import LqrController
from dlcc_pin.dlcc import DlccProblem, find_dlcc
from dlcc_pin.errors import DivergenceError, NoFeasiblePayloadError
from dlcc_pin.report import summary_table


def _problem(study, fail_above_kg: float) -> DlccProblem:
    def factory(design):
        if design.robot.payload_mass > fail_above_kg:
            raise DivergenceError(f"test: no design above {fail_above_kg} kg")
        return LqrController(design, 1.0, 1e-4)

    return DlccProblem(
        study.empty, study.task, study.motors, factory, tolerance=0.01, payload_aware=True
    )


def test_design_failure_bounds_the_dlcc(planar_study):
    """The real closed-loop DLCC of this case is far above 5 kg; designs failing above 5 kg make
    the answer exactly 5 kg (precision 1 kg), limited by "design" with the reason."""
    result = find_dlcc(_problem(planar_study, 5.0), precision=1.0, progress=False)
    assert result.dlcc_kg == pytest.approx(5.0)
    assert result.next_infeasible_kg == pytest.approx(6.0)
    assert result.limiting is not None and result.limiting.constraint == "design"
    assert "no design above 5.0 kg" in str(result.limiting)
    assert result.limiting_run is None
    failed = [
        t for t in result.trials if t.violation is not None and t.violation.constraint == "design"
    ]
    assert failed and all(t.payload_kg > 5.0 and not t.feasible for t in failed)
    assert result.to_dict()["limiting"]["constraint"] == "design"
    summary = summary_table(result)  # a method limit is not shown as the robot's capacity
    assert "limited by the method, not the robot" in summary
    free = find_dlcc(_problem(planar_study, 1e9), precision=1.0, m_max=3.0, progress=False)
    assert "limited by the method" not in summary_table(free)


def test_design_failure_at_the_smallest_payload(planar_study):
    with pytest.raises(NoFeasiblePayloadError, match="controller design failed"):
        find_dlcc(_problem(planar_study, -1.0), precision=1.0, progress=False)
