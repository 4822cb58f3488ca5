# ruff: noqa: E501  (the user-written URDF text below keeps one element a line)
"""Small hand-written URDFs for the tests: a three-link arm in the vertical x-z plane (and, last,
a two-joint arm with a continuous joint, ``SMALL_URDF``).

Joints j1, j2, j3 turn about the world y axis; links of length 0.5, 0.4, 0.3 m along x (rods,
mass at mid-length); the tool frame ``ee`` sits at the end of link 3. Effort, velocity and
position limits are parameters, so a test can make one joint weak or one range narrow.
"""

from __future__ import annotations

from pathlib import Path

LENGTHS = (0.5, 0.4, 0.3)
MASSES = (2.0, 1.5, 1.0)


def arm_urdf(
    folder: Path,
    *,
    efforts=(200.0, 120.0, 60.0),
    velocities=(3.0, 3.0, 3.0),
    lower=(-3.0, -3.0, -3.0),
    upper=(3.0, 3.0, 3.0),
    name: str = "arm3",
) -> Path:
    """Write ``folder/name.urdf`` and return its path."""
    parts = [f'<robot name="{name}">', '  <link name="base"/>']
    parent, offset = "base", 0.0
    for k, (L, m) in enumerate(zip(LENGTHS, MASSES, strict=True), start=1):
        izz = m * L * L / 12.0
        parts += [
            f'  <link name="l{k}">',
            f'    <inertial><origin xyz="{L / 2} 0 0"/><mass value="{m}"/>',
            f'      <inertia ixx="1e-4" iyy="{izz}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="j{k}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{k}"/><origin xyz="{offset} 0 0"/><axis xyz="0 1 0"/>'
            f'<limit effort="{efforts[k - 1]}" velocity="{velocities[k - 1]}" '
            f'lower="{lower[k - 1]}" upper="{upper[k - 1]}"/></joint>',
        ]
        parent, offset = f"l{k}", L
    parts += [
        '  <link name="ee"/>',
        f'  <joint name="tool" type="fixed"><parent link="l3"/><child link="ee"/>'
        f'<origin xyz="{LENGTHS[2]} 0 0"/></joint>',
        "</robot>",
    ]
    path = Path(folder) / f"{name}.urdf"
    path.write_text("\n".join(parts) + "\n")
    return path


_USER_ARM3 = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"><inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="{shoulder}" velocity="3"/>
  </joint>
  <link name="upper"><inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="0.001" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="{elbow}" velocity="3"/>
  </joint>
  <link name="fore"><inertial><origin xyz="0.125 0 0"/><mass value="0.3"/><inertia ixx="0.0002" iyy="0.0016" izz="0.0016" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="wrist" type="revolute">
    <parent link="fore"/><child link="hand"/><origin xyz="0.25 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="{wrist}" velocity="3"/>
  </joint>
  <link name="hand"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/><inertia ixx="0.00005" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
  <link name="tool"/>
</robot>
"""


def user_arm3_text(*, shoulder: float = 60, elbow: float = 3, wrist: float = 20) -> str:
    """A three-joint arm written by hand as a user would (base, upper, fore, hand and a fixed
    ``tool`` frame; joints about y), with the joints' URDF efforts [N m] as parameters: the
    default is the weak-elbow arm of tests/test_user_robots.py."""
    return _USER_ARM3.format(shoulder=shoulder, elbow=elbow, wrist=wrist)


#: A two-joint arm in the horizontal plane written by hand: a continuous joint (``turn``: cos and
#: sin in Pinocchio's q), fixed joints and a missing visual mesh. ``SMALL_SCENARIO`` (the URDF
#: saved next to it as ``small.urdf``) moves its ``hand`` frame along a straight line in x-y.
SMALL_URDF = """<?xml version="1.0"?>
<robot name="small">
  <link name="base">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/base.stl"/></geometry></visual>
  </link>
  <joint name="turn" type="continuous">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit effort="20" velocity="3"/>
  </joint>
  <link name="upper">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="0.001" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="bracket" type="fixed">
    <parent link="upper"/><child link="bracket_link"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="bracket_link">
    <inertial><mass value="0.2"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="bracket_link"/><child link="fore"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="3"/>
  </joint>
  <link name="fore">
    <inertial><origin xyz="0.125 0 0"/><mass value="0.5"/><inertia ixx="0.0005" iyy="0.003" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="hand_joint" type="fixed">
    <parent link="fore"/><child link="hand"/><origin xyz="0.25 0 0"/>
  </joint>
  <link name="hand"/>
</robot>
"""

SMALL_SCENARIO = """
[robot]
urdf = "small.urdf"
base = "fixed"
ee_frame = "hand"
initial_configuration = { turn = 0.0, elbow = 1.2 }
[task]
axes = ["x", "y"]
[task.trajectory]
type = "straight_line"
start = [0.39059, 0.23301]
end = [0.3, 0.35]
duration = 1.0
[dlcc]
tolerance = 0.005
motion_dt = 0.02
"""
