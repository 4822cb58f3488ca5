"""A payload whose controller cannot be designed is an infeasible trial, not a crash."""

from __future__ import annotations

import math

import pytest

from dlcc_pin.controllers import Controller, LqrController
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


class _BlowsUp(LqrController):
    """An LQR whose law returns a NaN torque from the middle of the motion on (a generic
    law: the simulator calls ``command``); the state then leaves the finite numbers."""

    def feedback_law(self):
        return Controller.feedback_law(self)

    def command(self, k, x, plant=None):
        u = super().command(k, x, plant)
        return u * math.nan if k > len(self._times) // 2 else u


def _blowing_problem(study, above_kg: float, dt) -> DlccProblem:
    def factory(design):
        if design.robot.payload_mass > above_kg:
            return _BlowsUp(design, 1.0, 1e-4)
        return LqrController(design, 1.0, 1e-4)

    return DlccProblem(
        study.empty, study.task, study.motors, factory, tolerance=0.01, payload_aware=True,
        dt=dt, duration=2.0,
    )


@pytest.mark.parametrize("dt", [0.004, "auto"])
def test_a_state_that_goes_non_finite_is_a_diverged_trial(planar_study, dt):
    """A non-finite state (fixed step: the loop's SimulationError; "auto": the step choice's
    linearisation) is an infeasible "diverged" trial, not the end of the search."""
    result = find_dlcc(
        _blowing_problem(planar_study, 3.0, dt), precision=1.0, m_max=8.0, progress=False
    )
    assert result.dlcc_kg == pytest.approx(3.0)
    assert result.limiting is not None and result.limiting.constraint == "diverged"
    assert "the state went non-finite" in result.limiting.detail
    assert math.isfinite(result.limiting.time) and 0.0 <= result.limiting.time <= 2.0
    diverged = [t for t in result.trials if t.violation and t.violation.constraint == "diverged"]
    assert diverged and all(t.payload_kg > 3.0 and not t.feasible for t in diverged)
    assert result.to_dict()["limiting"]["constraint"] == "diverged"


def test_a_non_finite_worker_trial_comes_back_as_its_error(planar_study):
    """The worker-pool path returns the SimulationError (recorded as above), not a crash."""
    from dlcc_pin import dlcc as dlcc_module
    from dlcc_pin.errors import SimulationError

    dlcc_module._WORKER_PROBLEM[:] = [_blowing_problem(planar_study, 0.0, 0.004)]
    try:
        res, elapsed = dlcc_module._simulate_in_worker((1.0, None))
    finally:
        dlcc_module._WORKER_PROBLEM.clear()
    assert isinstance(res, SimulationError) and res.t is not None and elapsed >= 0.0


def test_non_finite_at_the_smallest_payload_says_so(planar_study):
    with pytest.raises(NoFeasiblePayloadError, match="the state went non-finite"):
        find_dlcc(_blowing_problem(planar_study, -1.0, 0.004), precision=1.0, progress=False)
