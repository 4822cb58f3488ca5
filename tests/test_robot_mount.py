"""Mount pose of the arm on the base, the base body's mass and inertia, free_joints.

References: the fixed-base model's forward kinematics composed by hand with the base pose and
the mount (pinocchio.SE3 products), the sum of the URDF masses, and the URDF's joint list."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import ModelError, UnknownNameError
from dlcc_pin.robot import Mounting, base_body_inertia, load_robot, mount_placement

ARM = np.array([0.3, -1.2, 1.5, -1.0, -1.4, 0.4])


def test_mount_pose_on_a_planar_base_composes_with_the_fixed_arm():
    mount = mount_placement((0.1, -0.05, 0.4), (0.0, 0.0, 0.3))
    robot = load_robot("ur5", base="planar", ee_frame="tool0", visuals=False,
                       mounting=Mounting(mount=mount))
    fixed = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    assert robot.coordinate_names[:3] == ("x_f", "y_f", "theta0")
    x, y, th = 0.7, -0.2, 0.9
    base = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, th), np.array([x, y, 0.0]))
    expected = base * mount * fixed.frame_placement(ARM)
    got = robot.frame_placement(np.concatenate([[x, y, th], ARM]))
    np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=1e-12)


def test_mount_on_a_fixed_base_and_a_rail():
    mount = mount_placement((0.0, 0.0, 0.75))
    fixed = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    table = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False,
                       mounting=Mounting(mount=mount))
    np.testing.assert_allclose(
        table.frame_position(ARM), np.add(fixed.frame_position(ARM), (0.0, 0.0, 0.75)), atol=1e-12
    )
    rail = load_robot("ur5", base="prismatic", axis="y", ee_frame="tool0", visuals=False,
                      mounting=Mounting(mount=mount))
    np.testing.assert_allclose(
        rail.frame_position(np.concatenate([[0.3], ARM])),
        np.add(fixed.frame_position(ARM), (0.0, 0.3, 0.75)),
        atol=1e-12,
    )
    assert rail.coordinate_names[0] == "x_f"


def test_base_body_mass_and_inertia_enter_the_dynamics():
    plain = load_robot("ur5", base="planar", ee_frame="tool0", visuals=False)
    body = base_body_inertia(40.0, (-0.1, 0.0, 0.2), (1.0, 2.0, 3.0))
    heavy = load_robot("ur5", base="planar", ee_frame="tool0", visuals=False,
                       mounting=Mounting(base_inertia=body))
    assert heavy.total_mass() == pytest.approx(plain.total_mass() + 40.0)
    q = np.concatenate([[0.2, 0.1, 0.5], ARM])
    dM = heavy.mass_matrix(q) - plain.mass_matrix(q)
    # a body on the planar joint: translation block m I2, yaw inertia izz + m |com_xy|^2, and
    # the coupling m * (-com_y', com_x') rotated by the heading; the arm block is unchanged
    c, s = math.cos(0.5), math.sin(0.5)
    com_world = np.array([c * -0.1, s * -0.1])
    np.testing.assert_allclose(dM[:2, :2], 40.0 * np.eye(2), atol=1e-10)
    assert dM[2, 2] == pytest.approx(3.0 + 40.0 * 0.01)
    np.testing.assert_allclose(dM[:2, 2], 40.0 * np.array([-com_world[1], com_world[0]]),
                               atol=1e-10)
    np.testing.assert_allclose(dM[3:, :], 0.0, atol=1e-10)
    with pytest.raises(ModelError, match="planar or prismatic"):
        load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False,
                   mounting=Mounting(base_inertia=body))
    with pytest.raises(ModelError, match="semi-definite"):
        base_body_inertia(1.0, inertia=(1.0, -2.0, 1.0))


def test_free_joints_lock_the_rest():
    free = [f"panda_joint{k}" for k in range(1, 8)]
    robot = load_robot("panda", base="planar", ee_frame="panda_hand", visuals=False,
                       mounting=Mounting(free_joints=free))
    assert robot.coordinate_names == ("x_f", "y_f", "theta0", *free)
    # fingers locked at 0 clipped into [0, 0.04]; with an initial value, there
    one = load_robot("panda", base="fixed", ee_frame="panda_hand", visuals=False,
                     mounting=Mounting(free_joints=free[:6], initial={"panda_joint7": 0.785}))
    full = load_robot("panda", base="fixed", ee_frame="panda_hand", visuals=False,
                      locked_joints={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})
    q6 = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.8])
    np.testing.assert_allclose(one.frame_position(q6),
                               full.frame_position(np.concatenate([q6, [0.785]])), atol=1e-12)
    with pytest.raises(UnknownNameError, match="panda_joint1"):
        load_robot("panda", base="fixed", ee_frame="panda_hand", visuals=False,
                   mounting=Mounting(free_joints=["elbow"]))
    with pytest.raises(ModelError, match="both free and locked"):
        load_robot("panda", base="fixed", ee_frame="panda_hand", visuals=False,
                   mounting=Mounting(free_joints=free), locked_joints={"panda_joint1": 0.0})
