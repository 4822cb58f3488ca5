"""The paper's extra kinematic constraints in general (Eq. 5): JointCombination.

A 7-joint Panda (fingers locked) with a 6-D pose task: its seventh coordinate is fixed by a
constraint on one joint (or a linear combination of joints), and that joint still moves.
References: the prescribed function of time itself, the pose from forward kinematics, and the
finite-difference derivative of the solved joint path.
"""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.constraints import ConstraintSet, FrameTask, JointCombination
from dlcc_pin.errors import ConstraintError, DlccError
from dlcc_pin.motion import solve_desired_motion
from dlcc_pin.orientation import OrientationInterpolation, rotation_matrix
from dlcc_pin.reduced import ReducedModel
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine

FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785])


@pytest.fixture(scope="module")
def panda():
    return load_robot(
        "panda", base="fixed", ee_frame="panda_hand", visuals=False, locked_joints=FINGERS
    )


def _pose_task(robot, T=1.0):
    M0 = robot.frame_placement(Q0)
    R1 = M0.rotation @ rotation_matrix([0.1, 0.15, -0.2])
    pos = StraightLine(tuple(M0.translation), tuple(np.add(M0.translation, (0.08, 0.1, -0.05))), T)
    return FrameTask(pos, ("pose",), orientation=OrientationInterpolation(M0.rotation, R1, T))


def test_one_joint_follows_a_time_law_while_the_pose_holds(panda):
    robot, T = panda, 1.0
    law = StraightLine((0.0,), (0.4,), T, "quintic")
    elbow = JointCombination({"panda_joint3": 1.0}, law, name="joint3_path")
    cset = ConstraintSet(robot, [_pose_task(robot, T), elbow])
    motion = solve_desired_motion(cset, Q0, T, 0.02)
    i3 = robot.index("panda_joint3")
    expected = law.evaluate(motion.t)
    np.testing.assert_allclose(motion.q[:, i3], expected[0][:, 0], atol=1e-10)
    np.testing.assert_allclose(motion.qdot[:, i3], expected[1][:, 0], atol=1e-9)
    np.testing.assert_allclose(motion.qddot[:, i3], expected[2][:, 0], atol=1e-8)
    assert np.ptp(motion.q[:, i3]) == pytest.approx(0.4)  # the joint moves
    assert motion.max_residuals()["holonomic"] < 1e-9
    # the other six joints carry the pose: qdot is the derivative of q (central differences)
    fd = (motion.q[2:] - motion.q[:-2]) / (2 * motion.dt)
    np.testing.assert_allclose(motion.qdot[1:-1], fd, atol=5e-3)
    # paper Eq. 10: joint3 is redundant (prescribed), the six others carry the dynamics
    others = [n for n in robot.coordinate_names if n != "panda_joint3"]
    reduced = ReducedModel(robot, motion, others, cset)
    assert reduced.redundant == ("panda_joint3",) and reduced.m == 6


def test_linear_combination_and_constant_value(panda):
    robot, T = panda, 1.0
    combo = JointCombination({"panda_joint3": 1.0, "panda_joint5": -0.5}, value=0.1)
    cset = ConstraintSet(robot, [_pose_task(robot, T), combo])
    motion = solve_desired_motion(cset, Q0, T, 0.05)
    i3, i5 = robot.index("panda_joint3"), robot.index("panda_joint5")
    np.testing.assert_allclose(motion.q[:, i3] - 0.5 * motion.q[:, i5], 0.1, atol=1e-10)
    np.testing.assert_allclose(motion.qdot[:, i3] - 0.5 * motion.qdot[:, i5], 0.0, atol=1e-9)
    assert np.ptp(motion.q[:, i3]) > 1e-3  # both move, their combination does not
    # a non-redundant coordinate inside the combination is refused (q_r must be known in time)
    others = [n for n in robot.coordinate_names if n != "panda_joint3"]
    with pytest.raises(ConstraintError, match="panda_joint5"):
        ReducedModel(robot, motion, others, cset)


def test_bad_combinations_are_clear_errors(panda):
    with pytest.raises(ConstraintError, match="trajectory or a constant"):
        JointCombination({"panda_joint3": 1.0})
    with pytest.raises(ConstraintError, match="non-zero"):
        JointCombination({"panda_joint3": 0.0}, value=0.0)
    with pytest.raises(ConstraintError, match="dim"):
        JointCombination({"panda_joint3": 1.0}, StraightLine((0.0, 0.0), (1.0, 1.0), 1.0))
    c = JointCombination({"nope": 1.0}, value=0.0)
    with pytest.raises(DlccError, match="panda_joint3"):  # the unknown name lists valid ones
        c.jacobian(panda, Q0)
