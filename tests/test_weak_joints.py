"""A weak locked joint and a weak redundant joint limit the payload (issue 10, item 3).

The hand-written three-link arm in the vertical plane (tests/reference/small_urdf.py) moves its
hand slowly along a short line; j1, j2 carry the task (strong motors), j3 is either locked by
Pinocchio's reduced model or prescribed by an extra constraint, and its URDF effort is 3 N m.
Reference: the static holding torque of link 3 and the payload, (m3 L3 / 2 + m L3) g cos(phi)
<= 3 N m, written out by hand; the slow motion adds little inertia (checked within 3 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.actuators import JointMotors
from dlcc_pin.constraints import ConstraintSet, FrameTask, JointCombination
from dlcc_pin.controllers import LqrController
from dlcc_pin.dlcc import DlccProblem, find_dlcc
from dlcc_pin.motion import solve_desired_motion
from dlcc_pin.motor import MotorEnvelope
from dlcc_pin.reduced import ReducedModel
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.small_urdf import LENGTHS, MASSES, arm_urdf
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference.small_urdf import LENGTHS, MASSES, arm_urdf

G = 9.81
EFFORTS = (400.0, 300.0, 3.0)
T = 1.0


def _static_bound(phi_max_cos: float) -> float:
    """Largest payload [kg] link 3's 3 N m can hold where |cos(phi)| is largest."""
    return (EFFORTS[2] / (G * phi_max_cos) - MASSES[2] * LENGTHS[2] / 2) / LENGTHS[2]


def _problem(robot, cset, q0, nonred):
    motion = solve_desired_motion(cset, q0, T, 0.01)
    empty = ReducedModel(robot, motion, nonred, cset)
    motors = MotorEnvelope.from_urdf(robot, nonred)
    jm = JointMotors.build(robot, empty.redundant)
    problem = DlccProblem(
        empty, cset.constraints[0], motors, lambda d: LqrController(d, 1.0, 1e-4),
        tolerance=0.01, payload_aware=True, joint_motors=jm,
    )
    return motion, problem


def _j3_limits(result, kind: str) -> bool:
    """j3 limits the payload: its overload in a run (``torque``, the kind of joint said), or,
    the motion being slow, its motor cannot hold the next payload at rest at the start or end
    pose (``hold``, issue 19: decided without a run, at most the hold bound is reported)."""
    lim = result.limiting
    if lim.joint != "j3":
        return False
    if lim.constraint == "hold":
        return lim.detail in ("start pose", "end pose") and result.dlcc_kg <= result.hold.mass_kg
    return lim.constraint == "torque" and kind in lim.detail


def _line(robot, q0):
    p = robot.frame_position(q0)
    return FrameTask(StraightLine((p[0], p[2]), (p[0] - 0.05, p[2] + 0.03), T), ("x", "z"))


def test_a_weak_locked_joint_limits_the_payload(tmp_path):
    robot = load_robot(arm_urdf(tmp_path, efforts=EFFORTS), base="fixed", visuals=False,
                       locked_joints={"j3": 0.2})
    q0 = np.array([0.3, -0.6])
    cset = ConstraintSet(robot, [_line(robot, q0)])
    motion, problem = _problem(robot, cset, q0, ("j1", "j2"))
    cos_max = float(np.max(np.abs(np.cos(motion.q.sum(axis=1) + 0.2))))
    bound = problem.open_loop_bound()
    assert bound.joint == "j3"
    assert bound.mass_kg == pytest.approx(_static_bound(cos_max), rel=0.03)
    result = find_dlcc(problem, precision=0.05, m_max=20.0, progress=False)
    assert _j3_limits(result, "locked")
    assert result.fallback is None  # the joint-motor margin guided the root finding
    assert result.dlcc_kg == pytest.approx(_static_bound(cos_max), rel=0.05)
    assert result.dlcc_kg < 1.0  # without the check: the 300-400 N m joints carry ~100 kg
    run = result.full_load
    assert run.locked_joint_names == ("j3",) and run.locked_joint_torques.shape == (len(run.t), 1)
    assert np.max(np.abs(run.locked_joint_torques)) <= EFFORTS[2] + 1e-9
    assert "locked_joint_torques" in run.arrays() and "base_coordinate_names" in run.arrays()


def test_a_weak_redundant_joint_limits_the_payload(tmp_path):
    robot = load_robot(arm_urdf(tmp_path, efforts=EFFORTS), base="fixed", visuals=False)
    q0 = np.array([0.3, -0.6, 0.2])
    wrist = JointCombination({"j3": 1.0}, StraightLine((0.2,), (0.3,), T), name="j3_path")
    cset = ConstraintSet(robot, [_line(robot, q0), wrist])
    motion, problem = _problem(robot, cset, q0, ("j1", "j2"))
    cos_max = float(np.max(np.abs(np.cos(motion.q.sum(axis=1)))))
    result = find_dlcc(problem, precision=0.05, m_max=20.0, progress=False)
    assert _j3_limits(result, "redundant")
    assert result.dlcc_kg == pytest.approx(_static_bound(cos_max), rel=0.05)
    run = result.full_load
    assert run.redundant_joint_names == ("j3",) and run.base_forces.shape == (len(run.t), 0)
    # the recorded torque is the inverse dynamics of j3 along the run (Eq. 11's redundant row)
    k = len(run.t) // 2
    tau = problem.empty.robot.with_payload(run.payload_kg).rnea(
        run.q[k], run.v[k], motion.sample(run.t[k])[2])
    assert run.redundant_joint_torques[k, 0] == pytest.approx(tau[2], abs=0.05)
    assert math.isfinite(result.dlcc_kg)


def test_a_simulated_motion_leaving_a_position_limit_is_infeasible(tmp_path):
    """The desired motion stays inside j2's range [-1.25, 3] rad (it goes from -0.98 to about
    -1.17 rad), but the closed loop starts 0.3 rad below the desired j2 and so below the limit:
    a 'position' violation naming j2 at t = 0 (the run's own q, checked after the run)."""
    from dlcc_pin.actuators import check_run
    from dlcc_pin.simulate import simulate

    path = arm_urdf(tmp_path, lower=(-3.0, -1.25, -3.0))  # strong motors
    robot = load_robot(path, base="fixed", visuals=False, locked_joints={"j3": 0.2})
    q0 = np.array([0.6, -0.98])
    cset = ConstraintSet(robot, [_line(robot, q0)])
    motion, problem = _problem(robot, cset, q0, ("j1", "j2"))
    assert motion.q[:, 1].min() >= -1.25  # the desired motion is inside
    plant = problem.empty
    x0 = plant.desired_state(0.0)[0] + np.array([0.0, -0.3, 0.0, 0.0])
    run = simulate(plant, problem.controller_for(plant), problem.motors, problem.task,
                   tolerance=0.5, x0=x0)
    assert run.feasible  # tracking alone accepts it (tolerance 0.5 m)
    run = check_run(problem.joint_motors, plant, run)
    assert not run.feasible
    v = run.violation
    assert (v.constraint, v.joint, v.time, v.limit) == ("position", "j2", 0.0, -1.25)
    assert v.value == pytest.approx(-1.28)
    assert run.margins["position"] > 1.0


def test_a_locked_joint_too_weak_for_the_empty_arm_says_by_how_much(tmp_path):
    """j3's motor (0.5 N m, 3 rad/s) cannot hold link 3 itself: the open-loop bound is not
    feasible at zero, and its excess gives the holding torque (hand-computed static
    m3 g L3 / 2 |cos(phi)|, within 3 %: the slow motion adds little), the limit +-0.5 N m at
    rate 0, the motor's stall torque and no-load speed, all in the error message."""
    from dlcc_pin.errors import NoFeasiblePayloadError

    robot = load_robot(arm_urdf(tmp_path, efforts=(400.0, 300.0, 0.5)), base="fixed",
                       visuals=False, locked_joints={"j3": 0.2})
    q0 = np.array([0.3, -0.6])
    motion, problem = _problem(robot, ConstraintSet(robot, [_line(robot, q0)]), q0, ("j1", "j2"))
    bound = problem.open_loop_bound()
    assert not bound.feasible_at_zero and bound.mass_kg == 0.0
    first, worst = bound.excess, bound.worst_excess
    hold = MASSES[2] * G * LENGTHS[2] / 2  # [N m] at |cos(phi)| = 1
    for e in (first, worst):
        assert (e.joint, e.rate, e.stall_torque, e.no_load_speed) == ("j3", 0.0, 0.5, 3.0)
        assert abs(e.limit) == 0.5 and np.sign(e.limit) == np.sign(e.torque)
        cos = abs(math.cos(motion.sample(e.time)[0].sum() + 0.2))
        assert abs(e.torque) == pytest.approx(hold * cos, rel=0.03)
        assert e.excess == pytest.approx(abs(e.torque) - 0.5, abs=1e-12)
    assert first.time == 0.0  # already outside at the start
    cos_max = float(np.max(np.abs(np.cos(motion.q.sum(axis=1) + 0.2))))
    assert worst.excess == pytest.approx(hold * cos_max - 0.5, rel=0.03)
    err = bound.infeasible_error()
    assert isinstance(err, NoFeasiblePayloadError) and err.reason == worst
    text = str(err)
    for words in (f"j3 at t = 0.000 s needs {first.torque:.4g} N m",
                  f"at {'most' if first.torque > 0 else 'least'} {first.limit:.4g} N m at 0 rad/s",
                  f"{first.excess:.4g} N m beyond", "stall 0.5 N m, no-load 3 rad/s"):
        assert words in text, (words, text)


def test_a_commanded_joint_too_weak_for_the_empty_arm_says_by_how_much(tmp_path):
    """j2's motor (1 N m, 3 rad/s) cannot carry the arm: the excess at the first sample outside
    is the full model's inverse dynamics there (rnea on the desired motion) against the
    envelope's line tau_s (+-1 - qdot / omega_nl) at the desired rate (Eq. 32, by hand)."""
    robot = load_robot(arm_urdf(tmp_path, efforts=(400.0, 1.0, 60.0)), base="fixed",
                       visuals=False, locked_joints={"j3": 0.2})
    q0 = np.array([0.3, -0.6])
    motion, problem = _problem(robot, ConstraintSet(robot, [_line(robot, q0)]), q0, ("j1", "j2"))
    bound = problem.open_loop_bound()
    e = bound.excess
    assert not bound.feasible_at_zero and e.joint == "j2"
    assert (e.stall_torque, e.no_load_speed) == (1.0, 3.0)
    q, qd, qdd = (a[0] for a in motion.sample(np.array([e.time])))
    assert e.torque == pytest.approx(robot.rnea(q, qd, qdd)[1], rel=1e-9, abs=1e-9)
    assert e.rate == pytest.approx(qd[1], abs=1e-12)
    side = 1.0 if e.torque > 0 else -1.0
    assert e.limit == pytest.approx(side * 1.0 - qd[1] / 3.0, abs=1e-12)
    assert side * (e.torque - e.limit) > 0
    assert str(e).startswith(f"j2 at t = {e.time:.3f} s needs {e.torque:.4g} N m")
