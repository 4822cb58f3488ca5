"""Orientation rows of the frame task (dlcc_pin.orientation, FrameTask with rx/ry/rz/pose).

References: finite differences on the manifold (pin.integrate) for the angular Jacobian, central
differences of J(q + h qdot) qdot for the drift, scipy's Rotation/Slerp for the SO(3)
interpolation, and the forward kinematics along a solved desired motion for the residual.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation, Slerp

from dlcc_pin.constraints import ConstraintSet, CoordinatePath, FrameTask, NoSlip
from dlcc_pin.errors import ConstraintError, ScenarioError
from dlcc_pin.motion import solve_desired_motion
from dlcc_pin.orientation import (
    ConstantOrientation,
    OrientationInterpolation,
    expand_axes,
    orientation_error,
    orientation_error_jacobian,
    orientation_trajectory,
    rotation_matrix,
)
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine


@pytest.fixture(scope="module")
def ur5_planar():
    return load_robot("ur5", base="planar", ee_frame="tool0", visuals=False)


@pytest.fixture(scope="module")
def ur5_fixed():
    return load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)


@pytest.fixture(scope="module")
def ur5_rail():
    return load_robot("ur5", base="prismatic", axis="x", ee_frame="tool0", visuals=False)


Q_ARM = np.array([0.3, -1.2, 1.5, -1.0, -1.4, 0.4])


def _q(robot, rng):
    q = np.zeros(robot.n)
    q[-6:] = Q_ARM + 0.2 * rng.standard_normal(6)
    if robot.n > 6:
        q[: robot.n - 6] = 0.3 * rng.standard_normal(robot.n - 6)
    return q


def test_angular_jacobian_matches_manifold_differences(ur5_planar):
    """Angular rows of frame_jacobian6 = log3(R(q+) R(q-)') / 2h with q+- = integrate(q, +-h v),
    v = T(q) dq (the planar chart's velocity map); linear rows = position differences."""
    robot, rng = ur5_planar, np.random.default_rng(0)
    fid = robot.frame_id()
    for _ in range(3):
        q, dq = _q(robot, rng), rng.standard_normal(robot.n)
        J = robot.frame_jacobian6(q)
        q_pin, v_pin = robot.to_pinocchio(q, dq)
        h = 1e-6
        placements = []
        for sign in (1.0, -1.0):
            qq = pin.integrate(robot.model, q_pin, sign * h * v_pin)
            pin.framesForwardKinematics(robot.model, robot.data, qq)
            placements.append(pin.SE3(robot.data.oMf[fid]))
        w_fd = pin.log3(placements[0].rotation @ placements[1].rotation.T) / (2 * h)
        v_fd = (placements[0].translation - placements[1].translation) / (2 * h)
        np.testing.assert_allclose(J[3:] @ dq, w_fd, atol=1e-7)
        np.testing.assert_allclose(J[:3] @ dq, v_fd, atol=1e-7)


def test_drift_matches_derivative_of_jacobian_times_rates(ur5_planar):
    """Jdot qdot = d/dh [J6(q + h qdot) qdot] at h = 0 (qddot = 0 in paper coordinates)."""
    robot, rng = ur5_planar, np.random.default_rng(1)
    for _ in range(3):
        q, qd = _q(robot, rng), rng.standard_normal(robot.n)
        h = 1e-5
        fd = (robot.frame_jacobian6(q + h * qd) @ qd - robot.frame_jacobian6(q - h * qd) @ qd) / (
            2 * h
        )
        np.testing.assert_allclose(robot.frame_acceleration_bias6(q, qd), fd, atol=2e-6)


def test_orientation_error_jacobian_matches_differences(ur5_fixed):
    """d log3(R(q) R_d') / dq against central differences, with R_d far (0.6 rad) from R(q)."""
    robot, rng = ur5_fixed, np.random.default_rng(2)
    q = _q(robot, rng)
    R_d = robot.frame_placement(q).rotation @ pin.exp3(np.array([0.3, -0.4, 0.35]))
    J_e = orientation_error_jacobian(
        robot.frame_placement(q).rotation, R_d, robot.frame_jacobian6(q)[3:]
    )
    h = 1e-6
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = h
        e_p = orientation_error(robot.frame_placement(q + dq).rotation, R_d)
        e_m = orientation_error(robot.frame_placement(q - dq).rotation, R_d)
        np.testing.assert_allclose(J_e[:, i], (e_p - e_m) / (2 * h), atol=1e-7)


def test_interpolation_matches_scipy_slerp_and_its_own_rates():
    R0 = rotation_matrix([0.1, -0.2, 0.3])
    R1 = rotation_matrix([0.8, 0.4, -0.9])
    traj = OrientationInterpolation(R0, R1, 2.0, "linear")
    slerp = Slerp([0.0, 2.0], Rotation.from_matrix([R0, R1]))
    ts = np.linspace(0.0, 2.0, 9)
    R, _, _ = traj.evaluate(ts)
    np.testing.assert_allclose(R, slerp(ts).as_matrix(), atol=1e-12)
    # quintic law: rates by central differences of R(t) and omega(t)
    traj = OrientationInterpolation(R0, R1, 2.0, "quintic")
    h = 1e-5
    for t in (0.3, 1.0, 1.7):
        Rp, wp, _ = traj.evaluate(t + h)
        Rm, wm, _ = traj.evaluate(t - h)
        _, w, wd = traj.evaluate(t)
        np.testing.assert_allclose(w, pin.log3(Rp @ Rm.T) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(wd, (wp - wm) / (2 * h), atol=1e-7)
    # ends and rest outside the interval
    np.testing.assert_allclose(traj.evaluate(2.5)[0], R1, atol=1e-12)
    np.testing.assert_allclose(traj.evaluate(2.5)[1], 0.0)
    c = ConstantOrientation([0.0, 0.0, 0.5], 1.0)
    np.testing.assert_allclose(c.evaluate(0.4)[0], Rotation.from_euler("z", 0.5).as_matrix())


def test_bad_orientation_input_is_a_clear_error():
    with pytest.raises(ScenarioError, match="roll, pitch, yaw"):
        rotation_matrix([1.0, 2.0])
    with pytest.raises(ScenarioError, match="rotation matrix"):
        rotation_matrix(2 * np.eye(3))
    with pytest.raises(ScenarioError, match="180 deg"):
        OrientationInterpolation([0, 0, 0], [0, 0, np.pi], 1.0)
    with pytest.raises(ScenarioError, match="end_orientation"):
        orientation_trajectory(1.0, start_orientation=[0, 0, 0])
    with pytest.raises(ConstraintError, match="orientation trajectory"):
        FrameTask(None, ("rz",))
    with pytest.raises(ConstraintError, match="distinct names"):
        FrameTask(None, ("pose", "x"), orientation=ConstantOrientation(np.eye(3), 1.0))
    assert expand_axes(["pose"]) == ("x", "y", "z", "rx", "ry", "rz")


def _pose_task(robot, q0, duration, dp=(0.1, -0.05, 0.08), drpy=(0.2, -0.15, 0.25)):
    M0 = robot.frame_placement(q0)
    p0 = M0.translation
    R0 = M0.rotation
    R1 = R0 @ rotation_matrix(list(drpy))
    pos = StraightLine(tuple(p0), tuple(p0 + np.asarray(dp)), duration, "quintic")
    rot = OrientationInterpolation(R0, R1, duration, "quintic")
    return FrameTask(pos, ("pose",), orientation=rot), (R0, R1)


def _check_pose_residual(robot, motion, R0, R1, duration, pos):
    """Forward kinematics of the desired motion against the task, with the orientation reference
    from scipy (quintic law written out here)."""
    tau = motion.t / duration
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ref = Slerp([0.0, 1.0], Rotation.from_matrix([R0, R1]))(s).as_matrix()
    for k in range(0, len(motion.t), 5):
        M = robot.frame_placement(motion.q[k])
        angle = np.linalg.norm(Rotation.from_matrix(M.rotation @ ref[k].T).as_rotvec())
        assert angle < 1e-9
        np.testing.assert_allclose(M.translation, pos.evaluate(motion.t[k])[0], atol=1e-9)
    assert motion.max_residuals()["velocity"] < 1e-9


def test_pose_task_fixed_base_desired_motion(ur5_fixed):
    robot = ur5_fixed
    q0 = Q_ARM.copy()
    task, (R0, R1) = _pose_task(robot, q0, 1.0)
    motion = solve_desired_motion(ConstraintSet(robot, [task]), q0, 1.0, 0.02)
    _check_pose_residual(robot, motion, R0, R1, 1.0, task.trajectory)
    # the world angular velocity along the motion, by differences of the rotations
    R = [robot.frame_placement(q).rotation for q in motion.q]
    k = len(R) // 2
    w_fd = pin.log3(R[k + 1] @ R[k - 1].T) / (2 * motion.dt)
    np.testing.assert_allclose(w_fd, task.orientation.evaluate(motion.t[k])[1], atol=1e-3)


def test_pose_task_on_a_rail(ur5_rail):
    robot = ur5_rail
    q0 = np.concatenate([[0.0], Q_ARM])
    task, (R0, R1) = _pose_task(robot, q0, 1.0, dp=(0.3, 0.0, 0.05))
    rail = CoordinatePath(["x_f"], StraightLine((0.0,), (0.25,), 1.0, "quintic"))
    motion = solve_desired_motion(ConstraintSet(robot, [task, rail]), q0, 1.0, 0.02)
    _check_pose_residual(robot, motion, R0, R1, 1.0, task.trajectory)
    np.testing.assert_allclose(motion.q[-1, 0], 0.25, atol=1e-10)


def test_pose_task_on_a_differential_drive(ur5_planar):
    robot = ur5_planar
    q0 = np.concatenate([[0.0, 0.0, 0.0], Q_ARM])
    task, (R0, R1) = _pose_task(robot, q0, 1.0, dp=(0.3, 0.1, 0.0))
    base = CoordinatePath(
        ["x_f", "y_f"], StraightLine((0.0, 0.0), (0.2, 0.02), 1.0, "quintic")
    )
    cset = ConstraintSet(robot, [task, base, NoSlip(0.3)])
    motion = solve_desired_motion(cset, q0, 1.0, 0.02)
    _check_pose_residual(robot, motion, R0, R1, 1.0, task.trajectory)
    assert motion.max_residuals()["nonholonomic"] < 1e-9
    assert abs(motion.q[-1, 2]) > 1e-3  # the heading turned to follow the path


def test_partial_orientation_rows_keep_their_component(ur5_fixed):
    """Task x, y, z, rz on a 6-joint arm plus two locked wrist joints... here: rz only with a
    locked rest, the residual of the rz row is the z component of log3(R R_d')."""
    robot = ur5_fixed
    q0 = Q_ARM.copy()
    R_d = robot.frame_placement(q0).rotation @ pin.exp3(np.array([0.0, 0.0, 0.01]))
    task = FrameTask(
        StraightLine(tuple(robot.frame_position(q0)), tuple(robot.frame_position(q0)), 1.0),
        ("x", "y", "z", "rz"),
        orientation=ConstantOrientation(R_d, 1.0),
    )
    res = task.residual(robot, q0, 0.0)
    np.testing.assert_allclose(res[:3], 0.0, atol=1e-12)
    full = orientation_error(robot.frame_placement(q0).rotation, R_d)
    assert res[3] == pytest.approx(full[2])
    assert task.dim == 4 and task.rows == [0, 1, 2] and task.rot_rows == [2]
