"""Coordinate names: the base coordinates are named x_f (, y_f, theta0) only for the root joint
the loader adds; locking that root joint leaves the URDF's own joint names alone."""

from __future__ import annotations

from dlcc_pin.robot import load_robot


def test_prismatic_root_is_x_f():
    r = load_robot("ur5", base="prismatic", axis="x", ee_frame="tool0", visuals=False)
    assert r.coordinate_names[0] == "x_f"
    assert r.coordinate_names[1:] == tuple(r.model.names[2:])


def test_locked_root_keeps_the_urdf_names():
    r = load_robot("ur5", base="prismatic", ee_frame="tool0", visuals=False,
                   locked_joints={"root_joint": 0.3})
    assert "x_f" not in r.coordinate_names
    assert r.coordinate_names[0] == "shoulder_pan_joint"
    # the locked rail position moved the whole arm by 0.3 m along x
    free = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    d = r.frame_position(r.neutral()) - free.frame_position(free.neutral())
    assert abs(d[0] - 0.3) < 1e-12 and abs(d[1]) < 1e-12 and abs(d[2]) < 1e-12


#: a joint and a link share the name ``hand`` (as the Unitree Z1's ``gripperStator`` does)
SHARED_NAME_URDF = """<?xml version="1.0"?>
<robot name="shared">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="arm"><inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="hand" type="fixed"><parent link="arm"/><child link="hand"/><origin xyz="0.5 0 0"/></joint>
  <link name="hand"><inertial><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
"""  # noqa: E501


def test_a_frame_name_shared_by_a_joint_and_a_link_takes_the_link(tmp_path, capsys):
    import pinocchio as pin

    from dlcc_pin import cli

    urdf = tmp_path / "shared.urdf"
    urdf.write_text(SHARED_NAME_URDF)
    r = load_robot(urdf, base="fixed", ee_frame="hand", visuals=False)
    frame = r.model.frames[r.ee_frame_id]
    assert frame.name == "hand" and frame.type == pin.FrameType.BODY
    assert r.frame_id("hand") == r.ee_frame_id
    assert abs(r.frame_position(r.neutral())[0] - 0.5) < 1e-12
    assert r.with_payload(1.0).ee_frame_id == r.ee_frame_id
    assert cli.main(["info", str(urdf), "--base", "fixed", "--ee-frame", "hand"]) == 0
    out = capsys.readouterr().out
    assert "end-effector frame: hand" in out and "hand (joint), hand (link)" in out


def test_frames_left_ambiguous_are_named():
    import pinocchio as pin
    import pytest

    from dlcc_pin.errors import ModelError, UnknownNameError
    from dlcc_pin.robot import find_frame

    model = pin.Model()
    for kind in (pin.FrameType.OP_FRAME, pin.FrameType.SENSOR):  # no link frame among them
        model.addFrame(pin.Frame("tip", 0, 0, pin.SE3.Identity(), kind))
    with pytest.raises(ModelError, match=r"2 frames are named 'tip'.*OP_FRAME.*rename one"):
        find_frame(model, "tip")
    with pytest.raises(UnknownNameError, match="unknown frame 'nope'"):
        find_frame(model, "nope")
