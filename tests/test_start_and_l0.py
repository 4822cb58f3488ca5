"""Rough edges of the desired motion: L0 = 0 on a differential drive (accepted when J_a is
regular, refused with the reason when it is not) and the start-offset check/report."""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.constraints import ConstraintSet, CoordinatePath, FrameTask, JointCombination, NoSlip
from dlcc_pin.errors import ConstraintError, SingularJacobianError
from dlcc_pin.motion import solve_desired_motion, start_offsets
from dlcc_pin.orientation import ConstantOrientation
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.small_urdf import arm_urdf
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference.small_urdf import arm_urdf

Q0 = np.array([0.0, 0.0, 0.0, 0.3, -0.6, -0.6])


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    return load_robot(arm_urdf(tmp_path_factory.mktemp("arm")), base="planar", visuals=False)


def _task(robot, q0=Q0, offset=(0.0, 0.0)):
    p = robot.frame_position(q0)
    start = (p[0] + offset[0], p[2] + offset[1])
    return FrameTask(StraightLine(start, (start[0] + 0.3, start[1] + 0.05), 1.0), ("x", "z"))


def test_l0_zero_with_the_heading_prescribed(robot):
    """TIAGo's case: the axle at F (L0 = 0) and theta0 prescribed: J_a is regular. The
    no-slip row then says ydot_f = xdot_f tan(theta0): with theta0 = 0.2 constant, y_f grows by
    tan(0.2) times the travel of x_f (reference written out)."""
    q0 = Q0.copy()
    q0[2] = 0.2
    path = CoordinatePath(["x_f", "theta0"], StraightLine((0.0, 0.2), (0.5, 0.2), 1.0))
    lock = JointCombination({"j3": 1.0}, value=-0.6)
    cset = ConstraintSet(robot, [_task(robot, q0), path, NoSlip(0.0), lock])
    motion = solve_desired_motion(cset, q0, 1.0, 0.05)
    np.testing.assert_allclose(motion.q[:, 1], np.tan(0.2) * motion.q[:, 0], atol=1e-9)
    assert motion.max_residuals()["nonholonomic"] < 1e-12


def test_l0_zero_without_the_heading_is_refused_with_the_reason(robot):
    path = CoordinatePath(["x_f", "y_f"], StraightLine((0.0, 0.0), (0.5, 0.0), 1.0))
    lock = JointCombination({"j3": 1.0}, value=-0.6)
    cset = ConstraintSet(robot, [_task(robot), path, NoSlip(0.0), lock])
    with pytest.raises(SingularJacobianError, match=r"L0 = 0.*cannot fix it"):
        solve_desired_motion(cset, Q0, 1.0, 0.05)


def test_start_offset_is_reported_and_refused_beyond_the_tolerance(robot):
    path = CoordinatePath(["x_f", "y_f"], StraightLine((0.0, 0.0), (0.5, 0.0), 1.0))
    lock = JointCombination({"j3": 1.0}, value=-0.6)
    cset = ConstraintSet(robot, [_task(robot, offset=(0.0, 0.14)), path, NoSlip(0.3), lock])
    assert start_offsets(cset, Q0) == pytest.approx((0.14, 0.0))
    with pytest.raises(ConstraintError, match=r"140 mm .* more than 0\.001") as info:
        solve_desired_motion(cset, Q0, 1.0, 0.05, start_tolerance=1e-3)
    p = robot.frame_position(Q0)
    assert f"{p[0]:.5f}" in str(info.value)  # the frame's actual position is in the message
    motion = solve_desired_motion(cset, Q0, 1.0, 0.05, start_tolerance=0.2)  # asked for
    assert motion.start_offset_m == pytest.approx(0.14)
    assert motion.start_move > 0.05  # the projection moved the arm to the task's start
    np.testing.assert_allclose(motion.q_guess, Q0)
    # an orientation row counts in rad
    tilt = FrameTask(None, ("ry",), orientation=ConstantOrientation([0.0, 0.5, 0.0], 1.0),
                     name="tilt")
    cset = ConstraintSet(robot, [_task(robot), tilt, path, NoSlip(0.3)])
    d_m, d_rad = start_offsets(cset, Q0)
    # the rotation is about y: 0.5 rad wanted, q3 + q4 + q5 = -0.9 rad at the start
    assert d_m == pytest.approx(0.0, abs=1e-12)
    assert d_rad == pytest.approx(0.5 - (0.3 - 0.6 - 0.6))
