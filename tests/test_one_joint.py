"""A robot with one joint: Pinocchio's binding returns a (6,) frame Jacobian for one velocity
coordinate, which the batched kinematics took for (6, nv) and failed on ("could not broadcast").
Reference: the tip's position of a 0.5 m link turning about y, written out by hand."""

from __future__ import annotations

import numpy as np

from dlcc_pin.robot import load_robot

URDF = """<robot name="one"><link name="base"/>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0.25 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit effort="20" velocity="4" lower="-3" upper="3"/></joint>
  <joint name="t" type="fixed"><parent link="l1"/><child link="tip"/><origin xyz="0.5 0 0"/>
  </joint>
</robot>
"""


def test_one_joint_kinematics_single_and_batched(tmp_path):
    path = tmp_path / "one.urdf"
    path.write_text(URDF)
    robot = load_robot(str(path), base="fixed", ee_frame="tip", visuals=False)
    Q = np.array([[0.3], [-0.7]])
    P, J = robot.frame_positions_and_jacobians(Q)
    for q, p, j in zip(Q[:, 0], P, J, strict=True):
        # rotation about +y by q: x = 0.5 cos q, z = -0.5 sin q; d/dq = (-0.5 sin q, 0, -0.5 cos q)
        np.testing.assert_allclose(p, [0.5 * np.cos(q), 0.0, -0.5 * np.sin(q)], atol=1e-12)
        np.testing.assert_allclose(j[:, 0], [-0.5 * np.sin(q), 0.0, -0.5 * np.cos(q)],
                                   atol=1e-12)
    assert robot.frame_jacobian(Q[0]).shape == (3, 1)
    assert robot.frame_jacobian6(Q[0]).shape == (6, 1)
