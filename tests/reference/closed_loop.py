"""The plain closed loop the fast simulator is checked against: the package's own reference
engine (:mod:`dlcc_pin.reference_loop`, ``simulate(..., engine="reference")``), and the test
helper that runs it at both ends of a DLCC search's answer."""

from __future__ import annotations

from dlcc_pin.reference_loop import reference_simulate
from dlcc_pin.simulate import step_choice

__all__ = ["reference_ends", "reference_simulate"]


def reference_ends(problem, result) -> list:
    """The plain loop's runs at both ends of a DLCC search's answer: ``[(mass [kg], fast run,
    reference run)]`` at ``result.dlcc_kg`` and at ``result.next_infeasible_kg`` (when the
    search was not capped), each at the step the search's own run took (the library's
    :func:`~dlcc_pin.simulate.step_choice` under the problem's options: the auto step of that
    payload's closed loop, or the fixed ``[dlcc] dt``), with the redundant and locked joints'
    motors checked as the search checks them."""
    from dlcc_pin.actuators import check_run

    ends = [(result.dlcc_kg, result.full_load)]
    if result.next_infeasible_kg is not None:
        ends.append((result.next_infeasible_kg, result.limiting_run))
    out = []
    for mass, fast in ends:
        plant = problem.empty.with_robot(problem.empty.robot.with_payload(mass))
        ctrl = problem.controller_for(plant)
        dt = step_choice(plant, ctrl, problem.options).dt
        ref = reference_simulate(plant, ctrl, problem.motors, problem.task,
                                 tolerance=problem.tolerance, dt=dt,
                                 strict_torque=problem.strict_torque,
                                 orientation_tolerance=problem.orientation_tolerance)
        if problem.joint_motors is not None:
            ref = check_run(problem.joint_motors, plant, ref)
        out.append((mass, fast, ref))
    return out
