"""Scenario keys of issue 10 end to end (parse -> build): pose tasks with [task.orientation],
[[redundancy.joint_path]], free_joints, mount, base_body, start_tolerance, L0 = 0, the joint
motors in `dlcc check`, and the shipped panda_whole_arm scenario.

References: forward kinematics of the solved motion (pose residual), the URDF joint list, the
prescribed joint law, and the numbers in the scenario file."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.errors import ConstraintError, ScenarioError
from dlcc_pin.orientation import rotation_matrix
from dlcc_pin.scenario import build_study, check_scenario, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
ARM = {"shoulder_pan_joint": 0.3, "shoulder_lift_joint": -1.2, "elbow_joint": 1.5,
       "wrist_1_joint": -1.0, "wrist_2_joint": -1.4, "wrist_3_joint": 0.4}

UR5_POSE = {
    "robot": {"urdf": "erd:ur5", "base": "fixed", "ee_frame": "tool0",
              "initial_configuration": ARM},
    "task": {
        "axes": ["pose"],
        "trajectory": {"type": "straight_line", "start": [0.0, 0.0, 0.0],
                       "end": [0.0, 0.0, 0.0], "duration": 1.0},
        "orientation": {"start": "initial", "turn": [0.1, -0.1, 0.2]},
    },
    "controller": {"type": "lqr"},
    "dlcc": {"tolerance": 0.01, "motion_dt": 0.02},
}


def _ur5_start():
    """The tool0 position at ARM (from the fixed-base model, loaded on its own)."""
    from dlcc_pin.robot import load_robot

    robot = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    return robot.frame_position(np.array(list(ARM.values())))


def _with(base, **tables):
    data = copy.deepcopy(base)
    for k, v in tables.items():
        data[k] = {**data.get(k, {}), **v}
    return data


@pytest.fixture(scope="module")
def ur5_pose():
    p = _ur5_start()
    data = copy.deepcopy(UR5_POSE)
    data["task"]["trajectory"]["start"] = p.tolist()
    data["task"]["trajectory"]["end"] = np.add(p, (0.05, 0.05, -0.05)).tolist()
    return data


def test_pose_task_from_a_scenario(ur5_pose):
    study = build_study(parse_scenario(ur5_pose, source="pose.toml"))
    m = study.motion
    R0 = study.robot.frame_placement(m.q[0]).rotation
    R1 = study.robot.frame_placement(m.q[-1]).rotation
    np.testing.assert_allclose(R1, R0 @ rotation_matrix([0.1, -0.1, 0.2]), atol=1e-9)
    np.testing.assert_allclose(study.robot.frame_position(m.q[-1]),
                               ur5_pose["task"]["trajectory"]["end"], atol=1e-9)
    assert study.empty.m == 6 and study.task.dim == 6


def test_start_tolerance_refuses_a_far_start(ur5_pose):
    data = copy.deepcopy(ur5_pose)
    data["task"]["trajectory"]["start"] = [0.5, 0.0, 0.5]
    with pytest.raises(ConstraintError, match="from the task's start"):
        build_study(parse_scenario(data, source="far.toml"))
    data["task"]["start_tolerance"] = 2.0
    study = build_study(parse_scenario(data, source="far.toml"))
    assert study.motion.start_offset_m > 0.01


def test_orientation_keys_are_validated(ur5_pose):
    bad = copy.deepcopy(ur5_pose)
    del bad["task"]["orientation"]
    with pytest.raises(ScenarioError, match=r"\[task.orientation\] missing"):
        parse_scenario(bad, source="x.toml")
    bad = copy.deepcopy(ur5_pose)
    bad["task"]["orientation"] = {"start": "initial", "end": [0, 0, 0], "turn": [0, 0, 1]}
    with pytest.raises(ScenarioError, match="exactly one of end"):
        parse_scenario(bad, source="x.toml")
    bad["task"]["orientation"] = {"value": [1.0, 2.0]}
    with pytest.raises(ScenarioError, match="roll, pitch, yaw"):
        parse_scenario(bad, source="x.toml")


def test_free_joints_mount_base_body_and_l0_zero():
    """A UR5 on a planar base, wrists locked by free_joints, mounted 0.4 m up, with a 30 kg
    base; axle at F (L0 = 0) with the heading prescribed: accepted (J_a regular)."""
    robot_table = {
        "urdf": "erd:ur5", "base": "planar", "ee_frame": "tool0",
        "free_joints": ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"],
        "initial_configuration": ARM,
        "mount": {"xyz": [0.0, 0.0, 0.4]},
        "base_body": {"mass": 30.0, "inertia": [1.0, 1.0, 1.5]},
    }
    sc = parse_scenario({"robot": robot_table, "task": {"trajectory": {"type": "straight_line"}},
                         "dlcc": {"tolerance": 0.01}}, source="x.toml")
    robot = sc.spec.robot.load()
    assert robot.coordinate_names == ("x_f", "y_f", "theta0", "shoulder_pan_joint",
                                      "shoulder_lift_joint", "elbow_joint")
    assert robot.locked == {k: ARM[k] for k in ("wrist_1_joint", "wrist_2_joint",
                                                 "wrist_3_joint")}
    q = np.zeros(6)
    q[3:] = [ARM["shoulder_pan_joint"], ARM["shoulder_lift_joint"], ARM["elbow_joint"]]
    p = robot.frame_position(q)
    np.testing.assert_allclose(p, np.add(_ur5_start(), (0.0, 0.0, 0.4)), atol=1e-12)
    data = {
        "robot": robot_table,
        "task": {"trajectory": {"type": "straight_line", "start": p.tolist(),
                                "end": np.add(p, (0.2, 0.0, 0.0)).tolist(), "duration": 1.0}},
        "redundancy": {"nonholonomic": "differential_drive", "L0": 0.0,
                       "base_coordinates": ["x_f", "theta0"],
                       "base_path": {"type": "straight_line", "start": [0.0, 0.0],
                                     "end": [0.2, 0.0], "duration": 1.0}},
        "controller": {"type": "lqr"},
        "dlcc": {"tolerance": 0.01, "motion_dt": 0.05},
    }
    report = check_scenario(parse_scenario(data, source="l0.toml"))
    assert report.ok, report.error
    assert any("locked joint wrist_1_joint: stall 28 N m" in line for line in report.lines)
    assert any("initial configuration projected" in line for line in report.lines)
    assert any("effort -> stall torque" in line for line in report.lines)


def test_joint_path_keys():
    base = {"robot": {"urdf": "erd:panda"}, "task": {"trajectory": {"type": "straight_line"}},
            "dlcc": {"tolerance": 0.01}}
    sc = parse_scenario(_with(base, redundancy={"joint_path": [
        {"joint": "panda_joint3", "start": 0.0, "end": 0.3},
        {"weights": {"panda_joint1": 1.0, "theta0": 1.0}, "value": 0.0, "name": "yaw"}]}),
        source="x.toml")
    rows = sc.spec.redundancy.joint_path
    assert rows[0]["weights"] == {"panda_joint3": 1.0} and rows[0]["time_law"] == "quintic"
    assert rows[1]["name"] == "yaw" and rows[1]["value"] == 0.0
    with pytest.raises(ScenarioError, match="exactly one of joint"):
        parse_scenario(_with(base, redundancy={"joint_path": [{"value": 0.0}]}), source="x")
    with pytest.raises(ScenarioError, match=r"joint_path\[0\].start"):
        parse_scenario(_with(base, redundancy={"joint_path": [{"joint": "a", "end": 1.0}]}),
                       source="x")


def test_shipped_panda_whole_arm_moves_all_seven_joints():
    sc = load_scenario(ROOT / "scenarios" / "panda_whole_arm.toml")
    study = build_study(sc)
    arm = [f"panda_joint{k}" for k in range(1, 8)]
    assert study.robot.coordinate_names[3:] == tuple(arm)
    idx = [study.robot.index(n) for n in arm]
    assert np.all(np.ptp(study.motion.q[:, idx], axis=0) > 0.05)  # every arm joint moves
    j3 = study.motion.q[:, study.robot.index("panda_joint3")]
    assert (j3[0], j3[-1]) == pytest.approx((0.0, 0.3), abs=1e-10)
    assert study.empty.redundant == ("x_f", "y_f", "theta0", "panda_joint3")
    # the default box on 12 error states and their 6 integrals (integral action, T_i = 0.02 s)
    assert study.empty.n_x == 12 and sc.spec.controller.domain is None
    ctrl = study.problem.controller_for(study.empty)
    assert ctrl.domain.shape == (18, 2)
    np.testing.assert_allclose(ctrl.domain[12:], [[-0.05 * 0.02, 0.05 * 0.02]] * 6)
    assert study.problem.joint_motors.redundant.names == ("panda_joint3",)


def test_check_refuses_a_motion_outside_the_position_limits(tmp_path):
    """`dlcc check` (and so `dlcc run`) refuses a desired motion below j2's URDF lower limit,
    naming the joint, the limit, the value and the time."""
    try:
        from tests.reference.small_urdf import arm_urdf
    except ImportError:
        from reference.small_urdf import arm_urdf
    from dlcc_pin.robot import load_robot

    path = arm_urdf(tmp_path, lower=(-3.0, -1.2, -3.0))
    q0 = {"j1": 0.3, "j2": -0.6, "j3": -0.6}
    p = load_robot(path, base="fixed", visuals=False).frame_position(np.array(list(q0.values())))
    data = {
        "robot": {"urdf": str(path), "base": "fixed", "initial_configuration": q0},
        "task": {"axes": ["x", "z"], "trajectory": {
            "type": "straight_line", "start": [p[0], p[2]], "end": [p[0] - 0.3, p[2] + 0.1],
            "duration": 1.0}},
        "redundancy": {"joint_path": [{"joint": "j3", "value": -0.6}]},
        "controller": {"type": "lqr"},
        "dlcc": {"tolerance": 0.01, "motion_dt": 0.02},
    }
    report = check_scenario(parse_scenario(data, source="limits.toml"))
    assert not report.ok
    assert "joint 'j2'" in report.error and "lower limit -1.2" in report.error
    assert "at t = " in report.error
