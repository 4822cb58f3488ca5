"""The desired motion's samples treated all at once give the sample-by-sample numbers bit for bit.

``dlcc_pin.motion._samples`` projects, differentiates and checks every sample of the integrated
motion in one stacked pass (:func:`~dlcc_pin.motion._samples_at_once`: one kinematics pass per
sample and Newton step, stacked solves and SVDs) instead of one sample at a time
(:func:`~dlcc_pin.motion._samples_one_by_one`, the reference here, built on the one-sample
methods :meth:`ConstraintSet.jacobian`, :meth:`~ConstraintSet.position_residual`,
:meth:`~ConstraintSet.drift`, :meth:`~ConstraintSet.targets` and
:func:`~dlcc_pin.motion.project`). Tolerance: none — every array must be equal (the same
operations on the same numbers), for every base kind (planar, prismatic rail, fixed), a
continuous joint, pose and partial orientation rows and joint combinations, and a sample that
fails must raise the one-by-one error of the earliest failing time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin import motion as motion_module
from dlcc_pin.constraints import ConstraintSet, CoordinatePath, FrameTask, JointCombination, NoSlip
from dlcc_pin.errors import SingularJacobianError
from dlcc_pin.motion import _samples, _samples_at_once, _samples_one_by_one, solve_desired_motion
from dlcc_pin.orientation import OrientationInterpolation, rotation_matrix
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine
from tests.reference import paper_paths as pp
from tests.reference.small_urdf import user_arm3_text

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
FIELDS = ("q", "qdot", "qddot", "qddot_left", "ee", "condition", "holonomic_residual",
          "nonholonomic_residual", "velocity_residual")


def _planar():
    robot = load_robot(ROBOTS / "planar_mobile_manipulator.urdf", base="planar", visuals=False)
    base = StraightLine((0.0, 0.0), (1.0, 0.6), 2.0, "quintic")
    ee = StraightLine((0.6, 0.2), (1.6, 0.8), 2.0, "cubic")  # acceleration jumps at the ends
    cset = ConstraintSet(robot, [FrameTask(ee, ("x", "y")), CoordinatePath(["x_f", "y_f"], base),
                                 NoSlip(pp.PLANAR_L0)])
    th1, th2 = pp.two_link_ik(np.array([0.6, 0.2]))
    return cset, np.array([0.0, 0.0, 0.0, th1, th2]), 2.0


def _puma():
    robot = load_robot(ROBOTS / "puma_linear_track.urdf", base="fixed", visuals=False)
    ee, base = pp.puma_case_reachable()
    cset = ConstraintSet(robot, [FrameTask(ee, ("x", "y", "z")), CoordinatePath(["track"], base)])
    return cset, np.array([0.0, 0.0, -math.pi / 2, math.pi / 2]), ee.duration


def _continuous_on_a_drive(tmp_path: Path):
    """A hand-written three-joint arm in its x-z plane whose shoulder is continuous (Pinocchio's
    cos/sin chart) on a differential drive, its wrist following a time law."""
    text = user_arm3_text().replace('name="shoulder" type="revolute"',
                                    'name="shoulder" type="continuous"', 1)
    path = tmp_path / "arm3c.urdf"
    path.write_text(text)
    robot = load_robot(path, base="planar", ee_frame="tool", visuals=False)
    q0 = np.array([0.0, 0.0, 0.0, -0.6, 1.2, 0.4])
    p0 = robot.frame_position(q0)
    ee = StraightLine((p0[0], p0[2]), (p0[0] + 0.25, p0[2] + 0.05), 1.5, "quintic")
    base = StraightLine((0.0, 0.0), (0.2, 0.0), 1.5, "quintic")
    wrist = JointCombination({"wrist": 1.0}, StraightLine((0.4,), (0.1,), 1.5), name="wrist")
    cset = ConstraintSet(robot, [FrameTask(ee, ("x", "z")), CoordinatePath(["x_f", "y_f"], base),
                                 NoSlip(0.3), wrist])
    return cset, q0, 1.5


def _pose_path(robot, q0, dp, drpy):
    """From the frame's pose at q0 over 1 s: a straight line by dp [m] and a turn by the
    roll-pitch-yaw drpy [rad]."""
    M0 = robot.frame_placement(q0)
    pos = StraightLine(tuple(M0.translation), tuple(M0.translation + np.asarray(dp)), 1.0)
    R1 = M0.rotation @ rotation_matrix(list(drpy))
    return pos, OrientationInterpolation(M0.rotation, R1, 1.0)


def _panda_pose_and_combination():
    """A pose task (orientation rows: the row-by-row defaults) and a joint combination."""
    robot = load_robot("panda", base="fixed", ee_frame="panda_hand", visuals=False,
                       locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785])
    pos, rot = _pose_path(robot, q0, (0.08, 0.1, -0.05), (0.1, 0.15, -0.2))
    combo = JointCombination({"panda_joint3": 1.0, "panda_joint5": -0.5}, value=0.0)
    cset = ConstraintSet(robot, [FrameTask(pos, ("pose",), orientation=rot), combo])
    return cset, q0, 1.0


def _ur5_rail_pose():
    robot = load_robot("ur5", base="prismatic", axis="x", ee_frame="tool0", visuals=False)
    q0 = np.array([0.0, 0.3, -1.2, 1.5, -1.0, -1.4, 0.4])
    pos, rot = _pose_path(robot, q0, (0.1, -0.05, 0.08), (0.2, -0.15, 0.25))
    rail = CoordinatePath(["x_f"], StraightLine((0.0,), (0.3,), 1.0, "cubic"))
    cset = ConstraintSet(robot, [FrameTask(pos, ("pose",), orientation=rot), rail])
    return cset, q0, 1.0


def _ur5_drive_partial_pose():
    """Position and two of the three orientation rows on a differential drive (the planar
    chart's velocity map on the spatial Jacobian), the last wrist joint on a time law."""
    robot = load_robot("ur5", base="planar", ee_frame="tool0", visuals=False)
    q0 = np.array([0.0, 0.0, 0.0, 0.3, -1.2, 1.5, -1.0, -1.4, 0.4])
    pos, rot = _pose_path(robot, q0, (0.05, -0.03, 0.04), (0.1, -0.1, 0.1))
    base = StraightLine((0.0, 0.0), (0.3, 0.1), 1.0, "quintic")
    wrist = JointCombination({"wrist_3_joint": 1.0}, StraightLine((0.4,), (0.6,), 1.0),
                             name="wrist")
    task = FrameTask(pos, ("x", "y", "z", "ry", "rz"), orientation=rot)
    cset = ConstraintSet(robot, [task, CoordinatePath(["x_f", "y_f"], base), NoSlip(0.2), wrist])
    return cset, q0, 1.0


CASES = {
    "planar": lambda tmp: _planar(),
    "puma_fixed": lambda tmp: _puma(),
    "continuous_on_drive": _continuous_on_a_drive,
    "panda_pose_combination": lambda tmp: _panda_pose_and_combination(),
    "ur5_rail_pose": lambda tmp: _ur5_rail_pose(),
    "ur5_drive_partial_pose": lambda tmp: _ur5_drive_partial_pose(),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request, tmp_path_factory):
    cset, q0, duration = CASES[request.param](tmp_path_factory.mktemp(request.param))
    motion = solve_desired_motion(cset, q0, duration, 0.02)
    return cset, motion


def _states(motion, seed: int):
    """The motion's samples moved off the constraints: tiny offsets everywhere (one or two
    Newton steps), larger ones on a few samples, and one step longer than 0.5 (project's
    damping)."""
    rng = np.random.default_rng(seed)
    y = motion.q.T + 1e-7 * rng.standard_normal(motion.q.T.shape)
    y[-1, 3::7] += 0.05
    y[-1, 5] += 0.6
    return y


def test_batched_kinematics_equal_the_one_configuration_methods(case):
    cset, motion = case
    robot = cset.robot
    rng = np.random.default_rng(1)
    Q = _states(motion, 2).T
    Qdot = motion.qdot + 0.1 * rng.standard_normal(motion.qdot.shape)
    np.testing.assert_array_equal(robot.to_pinocchio_rows(Q),
                                  [robot.to_pinocchio(q)[0] for q in Q])
    np.testing.assert_array_equal(robot.velocity_maps(Q), [robot.velocity_map(q) for q in Q])
    P, J = robot.frame_positions_and_jacobians(Q)
    np.testing.assert_array_equal(P, [robot.frame_position(q) for q in Q])
    np.testing.assert_array_equal(J, [robot.frame_jacobian(q) for q in Q])
    np.testing.assert_array_equal(robot.frame_positions(Q), P)
    P6, R6, J6 = robot.frame_poses_and_jacobians6(Q)
    placements = [robot.frame_placement(q) for q in Q]
    np.testing.assert_array_equal(P6, [M.translation for M in placements])
    np.testing.assert_array_equal(R6, [M.rotation for M in placements])
    np.testing.assert_array_equal(J6, [robot.frame_jacobian6(q) for q in Q])
    pairs = list(zip(Q, Qdot, strict=True))
    np.testing.assert_array_equal(robot.frame_acceleration_biases(Q, Qdot),
                                  [robot.frame_acceleration_bias(q, qd) for q, qd in pairs])
    np.testing.assert_array_equal(robot.frame_acceleration_biases(Q, Qdot, spatial=True),
                                  [robot.frame_acceleration_bias6(q, qd) for q, qd in pairs])


def _check_stacked_rows(cset, Q, Qdot, times):
    """ConstraintSet.targets_at, velocity_targets, residuals_and_jacobians and drifts at
    (Q, Qdot, times) against the one-sample methods, exactly; returns the stacked J_a."""
    targets = cset.targets_at(times)
    for k, t in enumerate(times):
        for a, b in zip(targets, cset.targets(float(t)), strict=True):
            np.testing.assert_array_equal(a[k], b)
        np.testing.assert_array_equal(cset.velocity_targets(float(t)), cset.targets(float(t))[1])
    R, J = cset.residuals_and_jacobians(Q, times, targets[0])
    np.testing.assert_array_equal(
        R, [cset.position_residual(q, float(t)) for q, t in zip(Q, times, strict=True)])
    np.testing.assert_array_equal(J, [cset.jacobian(q) for q in Q])
    np.testing.assert_array_equal(
        cset.drifts(Q, Qdot), [cset.drift(q, qd) for q, qd in zip(Q, Qdot, strict=True)])
    return J


def test_batched_constraint_rows_equal_the_one_sample_methods(case):
    cset, motion = case
    rng = np.random.default_rng(5)
    Q = _states(motion, 6).T
    Qdot = motion.qdot + 0.1 * rng.standard_normal(motion.qdot.shape)
    times = motion.t.copy()
    times[1::3] -= 1e-9  # just before the grid times too
    J = _check_stacked_rows(cset, Q, Qdot, times)
    s = [np.linalg.svd(j, compute_uv=False) for j in J]
    np.testing.assert_array_equal(cset.conditions(J), [x[0] / x[-1] for x in s])


def test_samples_at_once_equal_sample_by_sample(case):
    """The whole post-integration pass (Newton projection, Eq. 7-8, one-sided accelerations,
    residuals, condition numbers) from perturbed states: equal arrays, field by field."""
    cset, motion = case
    y = _states(motion, 7)
    cset.preload_targets(np.concatenate([motion.t, motion.t[1:] - 1e-9]))
    try:
        at_once = _samples_at_once(cset, y, motion.t, 1e-12)
        one = _samples_one_by_one(cset, y, motion.t, 1e-12)
    finally:
        cset.preload_targets(None)
    assert at_once is not None  # no sample failed: the stacked pass answered
    for name in FIELDS:
        np.testing.assert_array_equal(at_once[name], one[name], err_msg=name)
    assert not np.array_equal(one["q"], y.T)  # the samples were projected
    # and the solver's own motion is its samples' projection, unchanged by it
    again = _samples_at_once(cset, motion.q.T, motion.t, 1e-12)
    for name in FIELDS:
        np.testing.assert_array_equal(again[name], getattr(motion, name), err_msg=name)


def test_a_failing_sample_raises_the_error_of_the_earliest_one():
    """Two samples of the planar arm stretched straight (J_a singular) and one non-finite: the
    stacked pass declines, and _samples raises the sample-by-sample error, at the earliest
    failing time."""
    cset, q0, duration = _planar()
    motion = solve_desired_motion(cset, q0, duration, 0.02)
    y = motion.q.T.copy()
    y[4, [40, 12]] = 0.0  # joint2 = 0: the two links aligned
    assert _samples_at_once(cset, y, motion.t, 1e-12) is None
    with pytest.raises(SingularJacobianError) as at_once:
        _samples(cset, y, motion.t, 1e-12)
    with pytest.raises(SingularJacobianError) as one:
        _samples_one_by_one(cset, y, motion.t, 1e-12)
    assert str(at_once.value) == str(one.value)
    assert at_once.value.t == pytest.approx(motion.t[12])
    y = motion.q.T.copy()
    y[0, 20] = math.nan
    assert _samples_at_once(cset, y, motion.t, 1e-12) is None


def test_velocity_targets_are_the_targets_velocities(case):
    """ConstraintSet.velocity_targets (the integrator's right-hand side, no memo) gives exactly
    the velocities of ConstraintSet.targets, at the grid times, between them and outside the
    motion."""
    cset, motion = case
    times = np.concatenate([motion.t, motion.t[:-1] + 0.37 * motion.dt, [-0.1, motion.t[-1] + 1]])
    for t in times:
        np.testing.assert_array_equal(cset.velocity_targets(float(t)), cset.targets(float(t))[1])


def test_samples_in_pieces_equal_sample_by_sample(case, monkeypatch):
    """_samples treats the samples SAMPLES_AT_ONCE at a time (memory proportional to the
    samples): pieces of 7, the left-hand accelerations at the pieces' first samples included,
    give the one-by-one arrays exactly."""
    cset, motion = case
    y = _states(motion, 8)
    monkeypatch.setattr(motion_module, "SAMPLES_AT_ONCE", 7)
    pieces = _samples(cset, y, motion.t, 1e-12)
    one = _samples_one_by_one(cset, y, motion.t, 1e-12)
    for name in FIELDS:
        np.testing.assert_array_equal(pieces[name], one[name], err_msg=name)


def test_a_failure_in_a_later_piece_is_the_one_by_one_error(monkeypatch):
    cset, q0, duration = _planar()
    motion = solve_desired_motion(cset, q0, duration, 0.02)
    y = motion.q.T.copy()
    y[4, [90, 61]] = 0.0  # in the fourth and the third of five pieces of 25 samples
    monkeypatch.setattr(motion_module, "SAMPLES_AT_ONCE", 25)
    with pytest.raises(SingularJacobianError) as err:
        _samples(cset, y, motion.t, 1e-12)
    assert err.value.t == pytest.approx(motion.t[61])


def test_a_subclass_overriding_a_one_sample_method_keeps_its_numbers():
    """A user's constraint subclass overriding target, jacobian or drift but not the stacked
    methods: the stacked pass uses the row-by-row defaults built on its own methods
    (dlcc_pin.fast_paths), so it still equals the one-sample methods."""

    class ShiftedBase(CoordinatePath):
        def target(self, t):
            p, v, a = super().target(t)
            return p + 0.01, v, a

    class ScaledTask(FrameTask):
        def jacobian(self, robot, q):
            return 1.5 * super().jacobian(robot, q)

        def drift(self, robot, q, qdot):
            return 1.5 * super().drift(robot, q, qdot)

    cset0, q0, _ = _planar()
    task, base, slip = cset0.constraints
    cset = ConstraintSet(cset0.robot, [ScaledTask(task.trajectory, task.axes),
                                       ShiftedBase(["x_f", "y_f"], base.trajectory), slip])
    rng = np.random.default_rng(9)
    Q = q0 + 0.1 * rng.standard_normal((20, 5))
    Qdot = rng.standard_normal((20, 5))
    _check_stacked_rows(cset, Q, Qdot, np.linspace(0.0, 2.0, 20))
