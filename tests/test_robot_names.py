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
