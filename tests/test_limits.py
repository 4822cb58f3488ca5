"""URDF position limits: a desired motion leaving them is refused with joint, limit, value and
time (hand-written three-link arm, tests/small_urdf.py)."""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.constraints import ConstraintSet, FrameTask, JointCombination
from dlcc_pin.errors import JointLimitError
from dlcc_pin.motion import solve_desired_motion
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.small_urdf import arm_urdf
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference.small_urdf import arm_urdf

Q0 = np.array([0.3, -0.6, -0.6])


def _cset(robot):
    p = robot.frame_position(Q0)
    line = StraightLine((p[0], p[2]), (p[0] - 0.3, p[2] + 0.1), 1.0)
    return ConstraintSet(robot, [FrameTask(line, ("x", "z")), JointCombination({"j3": 1.0},
                                                                               value=-0.6)])


def test_motion_below_a_lower_limit_is_refused(tmp_path):
    robot = load_robot(arm_urdf(tmp_path, lower=(-3.0, -1.2, -3.0)), base="fixed", visuals=False)
    lo, hi = robot.position_limits()
    np.testing.assert_array_equal(lo, (-3.0, -1.2, -3.0))
    np.testing.assert_array_equal(hi, (3.0, 3.0, 3.0))
    with pytest.raises(JointLimitError, match=r"'j2'.*lower limit -1\.2") as info:
        solve_desired_motion(_cset(robot), Q0, 1.0, 0.02)
    err = info.value
    assert (err.joint, err.side, err.limit) == ("j2", "lower", -1.2)
    # reference: the same motion without the check crosses -1.2 between the grid times
    # err.t - dt and err.t, and err.value is q_j2 at err.t
    motion = solve_desired_motion(_cset(robot), Q0, 1.0, 0.02, check_limits=False)
    k = int(np.searchsorted(motion.t, err.t))
    assert motion.q[k, 1] == pytest.approx(err.value) and err.value < -1.2
    assert motion.q[k - 1, 1] >= -1.2


def test_motion_inside_its_limits_passes_and_bases_have_none(tmp_path):
    robot = load_robot(arm_urdf(tmp_path), base="fixed", visuals=False)
    solve_desired_motion(_cset(robot), Q0, 1.0, 0.05)  # j2 reaches -1.39 > -3
    planar = load_robot(arm_urdf(tmp_path), base="planar", visuals=False)
    lo, hi = planar.position_limits()
    assert np.all(np.isinf(lo[:3])) and np.all(np.isinf(hi[:3]))
    np.testing.assert_array_equal(lo[3:], -3.0)


def test_urdf_limits_become_the_motor_envelope(tmp_path):
    """effort -> stall torque, velocity -> no-load speed: the available torque is the effort at
    rest and reaches zero at the URDF velocity limit."""
    from dlcc_pin.motor import MotorEnvelope, placeholder_limits

    robot = load_robot(arm_urdf(tmp_path, efforts=(50.0, 20.0, 5.0),
                                velocities=(2.0, 4.0, 8.0)), base="fixed", visuals=False)
    env = MotorEnvelope.from_urdf(robot, ["j1", "j3"])
    lo, hi = env.limits(np.array([0.0, 0.0]))
    np.testing.assert_allclose(hi, (50.0, 5.0))
    lo, hi = env.limits(np.array([2.0, 8.0]))  # at the URDF velocity: no torque left
    np.testing.assert_allclose(hi, 0.0, atol=1e-12)
    np.testing.assert_allclose(lo, (-100.0, -10.0))
    assert placeholder_limits(["j1", "j2", "j3"], [50, 20, 5], [2, 4, 8]) is None
    msg = placeholder_limits(["a", "b", "c"], [300.0] * 3, [10.0] * 3)
    assert "placeholders" in msg and "300 N m" in msg
