"""Motors of the joints the controller does not command (dlcc_pin.actuators).

References: the static holding torque of the hand-written arm's last link written out by hand
(m g l cos(phi)); the unlocked model's inverse dynamics at the locked joint (a different
Pinocchio model: the full URDF with the joint free, at its locked value with zero rate); the
motor envelope's line evaluated by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.actuators import JointMotors, base_coordinates, first_overload
from dlcc_pin.errors import ModelError
from dlcc_pin.robot import load_robot

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.small_urdf import LENGTHS, MASSES, arm_urdf
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference.small_urdf import LENGTHS, MASSES, arm_urdf

G = 9.81


def test_static_holding_torque_of_a_locked_joint_by_hand(tmp_path):
    robot = load_robot(arm_urdf(tmp_path), base="fixed", visuals=False,
                       locked_joints={"j3": 0.4})
    assert robot.coordinate_names == ("j1", "j2") and robot.locked_names == ("j3",)
    z = np.zeros(2)
    for q in (np.array([0.3, -0.6]), np.array([-1.0, 0.2])):
        phi = q.sum() + 0.4  # link 3's angle from world x (rotation about +y lowers it)
        for mass in (0.0, 5.0):
            tau = robot.with_payload(mass).locked_torques(q, z, z)
            hand = -(MASSES[2] * LENGTHS[2] / 2 + mass * LENGTHS[2]) * G * math.cos(phi)
            assert tau[0] == pytest.approx(hand, rel=1e-12)


def test_moving_holding_torque_equals_the_unlocked_model(tmp_path):
    """On a planar base with the arm moving: the locked joint's torque is the unlocked model's
    inverse dynamics at that joint (q = locked value, zero rate and acceleration there)."""
    path = arm_urdf(tmp_path)
    locked = load_robot(path, base="planar", visuals=False, locked_joints={"j2": -0.5})
    free = load_robot(path, base="planar", visuals=False)
    rng = np.random.default_rng(3)
    Q, V, A = (rng.standard_normal((4, 5)) for _ in range(3))
    tau = locked.with_payload(2.0).locked_torques(Q, V, A)
    for k in range(4):
        # j2 sits between j1 and j3: coordinate 4 of the unlocked robot
        ref = free.with_payload(2.0).rnea(np.insert(Q[k], 4, -0.5), np.insert(V[k], 4, 0.0),
                                          np.insert(A[k], 4, 0.0))
        assert tau[k, 0] == pytest.approx(ref[4], rel=1e-10, abs=1e-10)


def test_joint_motors_from_urdf_and_overrides(tmp_path):
    robot = load_robot(arm_urdf(tmp_path, efforts=(200.0, 120.0, 3.0)), base="planar",
                       visuals=False, locked_joints={"j3": 0.0})
    assert base_coordinates(robot) == ("x_f", "y_f", "theta0")
    jm = JointMotors.build(robot, ("x_f", "y_f", "theta0", "j2"))
    assert jm.base_columns == (0, 1, 2) and jm.redundant_columns == (3,)
    assert jm.redundant.names == ("j2",) and jm.redundant.stall_torque[0] == 120.0
    assert jm.locked.names == ("j3",) and jm.locked.stall_torque[0] == 3.0
    jm = JointMotors.build(robot, ("x_f", "y_f", "theta0", "j2"), motors={"j3": (9.0, 2.0)},
                           unactuated=["j2"])
    assert jm.redundant is None and jm.locked.stall_torque[0] == 9.0
    assert jm.redundant_joint_names == ("j2",)
    with pytest.raises(ModelError, match="unknown joint"):
        JointMotors.build(robot, ("j2",), unactuated=["wheel"])


def test_first_overload_finds_the_earliest_joint(tmp_path):
    robot = load_robot(arm_urdf(tmp_path, efforts=(200.0, 120.0, 3.0),
                                velocities=(3.0, 2.0, 3.0), lower=(-3, -1.0, -3)),
                       base="fixed", visuals=False, locked_joints={"j3": 0.0})
    jm = JointMotors.build(robot, ("j2",))
    t = np.arange(11) / 10.0
    q = np.zeros((11, 2))
    qd = np.zeros((11, 2))
    qd[:, 1] = 1.0  # j2 at 1 rad/s (no-load 2): envelope [-180, 60] N m
    U_r = np.zeros((11, 1))
    U_r[6:, 0] = 61.0  # beyond 120 - 120/2 * 1 = 60 N m from t = 0.6 s
    hold = np.zeros((11, 1))
    hold[8:, 0] = -3.5  # beyond the locked joint's 3 N m from t = 0.8 s
    over = first_overload(jm, robot, t, q, qd, U_r, hold, [1])
    assert (over.constraint, over.joint, over.time) == ("torque", "j2", 0.6)
    assert over.limit == pytest.approx(60.0) and "redundant" in over.detail
    U_r[:] = 0.0
    over = first_overload(jm, robot, t, q, qd, U_r, hold, [1])
    assert (over.joint, over.time, over.limit) == ("j3", 0.8, -3.0)
    q[3:, 1] = -1.2  # j2 below its lower limit from 0.3 s: earlier than the locked overload
    over = first_overload(jm, robot, t, q, qd, U_r, hold, [1])
    assert (over.constraint, over.joint, over.time, over.limit) == ("position", "j2", 0.3, -1.0)
    hold[:] = 0.0
    q[:] = 0.0
    assert first_overload(jm, robot, t, q, qd, U_r, hold, [1]) is None
