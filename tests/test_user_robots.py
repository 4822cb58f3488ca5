# ruff: noqa: E501  (the TOML and URDF texts below are kept one entry a line, as a user writes them)
"""Robots the project does not ship, written as a new user would from docs/scenario.md (issue 10's
"Why"), through the command line (`dlcc info`, `dlcc check`, one short `dlcc run`):

* TIAGo (example-robot-data) on its own differential drive, L0 = 0 (its axle is at the root link),
  heading prescribed, arm kept with `free_joints`; without a prescribed heading it is refused;
* a UR10 on a differential drive with a 6-D pose task (all six arm joints in q_nr), a mount and a
  base body;
* a Kinova arm on a fixed base with an orientation task; a motion below a URDF lower position limit
  is refused with the joint, the limit, the value and the time;
* a 7-joint iiwa-like URDF (tests/data/arm7.urdf) on a rail, 6-D pose + one joint_path; the same
  arm with placeholder limits gets the warning;
* a small URDF with continuous and fixed joints and a missing visual mesh;
* a weak locked elbow (URDF effort 3 N m) that limits the payload and is named.

References independent of the package: forward kinematics with Pinocchio of the solved motion (the
orientation reached), the no-slip row evaluated on the motion, the quintic law by its formula, and
the weak elbow's payload bound from Pinocchio's RNEA on the full model with a point mass added.
The controller is an LQR where the GHJB is not the point (design time)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin import cli
from dlcc_pin.scenario import build_study, check_scenario, load_scenario
from tests.reference.small_urdf import SMALL_SCENARIO, SMALL_URDF, user_arm3_text
from tests.reference.user_scenarios import KINOVA, kinova_wrists_text

DATA = Path(__file__).resolve().parent / "data"
ARM7 = DATA / "arm7.urdf"


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _check(path: Path, capsys) -> tuple[int, str, str]:
    rc = cli.main(["check", str(path)])
    out, err = capsys.readouterr()
    return rc, out, err


# --- TIAGo: differential drive with the axle at the root link (L0 = 0) -------------------------

TIAGO = """
[robot]
urdf = "tiago_no_hand"
base = "planar"
ee_frame = "arm_tool_link"
free_joints = ["arm_1_joint", "arm_2_joint", "arm_4_joint"]
initial_configuration = {{ torso_lift_joint = 0.15, arm_1_joint = 0.4, arm_2_joint = 0.3, arm_3_joint = -1.5, arm_4_joint = 1.5 }}
[task]
axes = ["x", "y", "z"]
[task.trajectory]
type = "straight_line"
start = [0.6365, -0.27052, 0.93655]
end = [0.9, -0.1, 0.9]
duration = 1.0
[redundancy]
nonholonomic = "differential_drive"
L0 = 0.0
base_coordinates = {base}
[redundancy.base_path]
type = "straight_line"
start = [0.0, 0.0]
end = {end}
duration = 1.0
[motors]
unactuated = ["wheel_left_joint", "wheel_right_joint"]
[controller]
type = "lqr"
[dlcc]
tolerance = 0.005
motion_dt = 0.02
"""


def test_tiago_axle_at_root_heading_prescribed(tmp_path, capsys):
    path = _write(tmp_path, "tiago.toml",
                  TIAGO.format(base='["x_f", "theta0"]', end="[0.2, 0.1]"))
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert "robot tiago: n_s = 6 coordinates (x_f, y_f, theta0, arm_1_joint, arm_2_joint, " \
           "arm_4_joint)" in out
    assert "J_a square (6 x 6)" in out
    # free_joints locked the torso, the rest of the arm and the head; each keeps its motor
    for joint in ("torso_lift_joint", "arm_3_joint", "arm_5_joint", "head_2_joint"):
        assert f"locked joint {joint}:" in out
    # the torso is prismatic: its motor in N and m/s (was 'stall 2000 N m, no-load 0.07 rad/s')
    assert "locked joint torso_lift_joint: stall 2000 N, no-load 0.07 m/s" in out
    assert "locked joint arm_3_joint: stall 17.86 N m, no-load 4.58 rad/s" in out
    assert "locked joint wheel_left_joint: stall" not in out  # declared unactuated
    # the motion really rolls without slip at L0 = 0 and turns as prescribed (independent rows)
    study = build_study(load_scenario(path))
    m, names = study.motion, list(study.robot.coordinate_names)
    x, y, th = (names.index(c) for c in ("x_f", "y_f", "theta0"))
    slip = m.qdot[:, x] * np.sin(m.q[:, th]) - m.qdot[:, y] * np.cos(m.q[:, th])
    assert np.max(np.abs(slip)) < 1e-9
    assert abs(m.q[-1, th] - 0.1) < 1e-9 and abs(m.q[-1, x] - 0.2) < 1e-9
    assert m.q[-1, y] > 1e-3  # y_f follows from the heading: the base drove along its axis


def test_tiago_axle_at_root_without_heading_is_refused(tmp_path, capsys):
    path = _write(tmp_path, "tiago_xy.toml",
                  TIAGO.format(base='["x_f", "y_f"]', end="[0.2, 0.0]"))
    rc, _, err = _check(path, capsys)
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "singular" in err and "L0 = 0" in err and "'theta0'" in err


# --- UR10 on a differential drive, 6-D pose task -------------------------------------------------

UR10 = """
[robot]
urdf = "ur10"
base = "planar"
ee_frame = "tool0"
mount = { xyz = [0.2, 0.0, 0.5] }
base_body = { mass = 60.0, com = [0.0, 0.0, 0.25], inertia = [2.0, 3.0, 3.5] }
initial_configuration = { shoulder_pan_joint = 0.0, shoulder_lift_joint = -1.2, elbow_joint = 1.6, wrist_1_joint = -1.0, wrist_2_joint = 1.2, wrist_3_joint = 0.0 }
[task]
axes = ["pose"]
[task.trajectory]
type = "straight_line"
start = [1.08514, 0.19735, 0.92787]
end = [1.25, 0.0, 0.8]
duration = 1.0
[task.orientation]
start = "initial"
turn = [0.1, 0.0, 0.2]
[redundancy]
nonholonomic = "differential_drive"
L0 = 0.3
base_coordinates = ["x_f", "y_f"]
[redundancy.base_path]
type = "straight_line"
start = [0.0, 0.0]
end = [0.2, 0.0]
duration = 1.0
[controller]
type = "lqr"
[dlcc]
tolerance = 0.005
motion_dt = 0.02
"""


def test_ur10_differential_drive_pose_task(tmp_path, capsys):
    path = _write(tmp_path, "ur10.toml", UR10)
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    # the robot keeps its URDF name on a mount (pin.appendModel dropped it: "ok  robot : ...")
    assert "ok  robot ur10: n_s = 9 coordinates" in out
    assert "J_a square (9 x 9)" in out
    assert ("non-redundant joints shoulder_pan_joint, shoulder_lift_joint, elbow_joint, "
            "wrist_1_joint, wrist_2_joint, wrist_3_joint;") in out
    assert "open-loop bound" in out


# --- Kinova on a fixed base: orientation task; a motion below a URDF lower limit -----------------



def test_kinova_fixed_base_orientation_task(tmp_path, capsys):
    turn = [0.0, 0.0, 0.3]
    path = _write(tmp_path, "kinova.toml", KINOVA.format(
        j3=1.3, start="[-0.21673, -0.16429, 0.53845]", end="[-0.25, -0.1, 0.5]", turn=turn))
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert "J_a square (6 x 6)" in out and "open-loop bound" in out
    # the hand ends turned by `turn` about its own axes: R_end = R_start Rpy(turn)
    study = build_study(load_scenario(path))
    model = pin.buildModelFromUrdf(str(study.robot.source))  # the URDF alone, read again
    data = model.createData()
    fid = model.getFrameId("j2s6s200_end_effector")
    names = list(study.robot.coordinate_names)

    def rotation(q):
        q_pin = []
        for joint, name in zip(model.joints[1:], model.names[1:], strict=True):
            angle = q[names.index(name)]  # continuous joints are (cos, sin) in Pinocchio
            q_pin += [np.cos(angle), np.sin(angle)] if joint.nq == 2 else [angle]
        pin.framesForwardKinematics(model, data, np.array(q_pin))
        return data.oMf[fid].rotation.copy()

    expected = rotation(study.motion.q[0]) @ pin.rpy.rpyToMatrix(*turn)
    assert np.linalg.norm(pin.log3(rotation(study.motion.q[-1]).T @ expected)) < 1e-6


def test_kinova_motion_below_a_lower_position_limit_is_refused(tmp_path, capsys):
    # joint 3 starts at 0.6 rad; the hand going 15 cm down drives it below its 0.331613 rad limit
    path = _write(tmp_path, "kinova_low.toml", KINOVA.format(
        j3=0.6, start="[-0.21673, -0.01553, 0.40119]", end="[-0.21673, -0.01553, 0.25]",
        turn=[0.0, 0.0, 0.0]))
    rc, _, err = _check(path, capsys)
    assert rc == 2 and "Traceback" not in err
    assert "'j2s6s200_joint_3'" in err and "lower limit 0.331613" in err
    value = float(err.split("q = ")[1].split()[0])
    t = float(err.split(" at t = ")[1].split()[0])
    assert value < 0.331613 and 0.0 < t < 3.0


# --- a 7-joint iiwa-like arm on a rail: 6-D pose + one joint_path --------------------------------

ARM7_RAIL = """
[robot]
urdf = "{urdf}"
base = "prismatic"
axis = "x"
ee_frame = "tool"
initial_configuration = {{ a1 = 0.0, a2 = 0.5, a3 = 0.0, a4 = -1.2, a5 = 0.0, a6 = 0.8, a7 = 0.0 }}
[task]
axes = ["pose"]
[task.trajectory]
type = "straight_line"
start = [0.67343, 0.0, 0.5761]
end = [0.9, 0.1, 0.6]
duration = 1.0
[task.orientation]
start = "initial"
turn = [0.0, 0.0, 0.2]
[redundancy]
base_coordinates = ["x_f"]
[redundancy.base_path]
type = "straight_line"
start = [0.0]
end = [0.3]
duration = 1.0
[[redundancy.joint_path]]
joint = "a3"
start = 0.0
end = 0.3
[controller]
type = "lqr"
[dlcc]
tolerance = 0.005
motion_dt = 0.02
"""


def test_seven_joint_arm_on_a_rail_pose_and_joint_path(tmp_path, capsys):
    path = _write(tmp_path, "arm7.toml", ARM7_RAIL.format(urdf=ARM7.as_posix()))
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert "constraints: task, base_path, joint_path; J_a square (8 x 8)" in out
    assert "non-redundant joints a1, a2, a4, a5, a6, a7;" in out
    assert "redundant joint a3: stall 176 N m" in out
    assert "placeholder" not in out + err
    study = build_study(load_scenario(path))
    a3 = study.motion.q[:, list(study.robot.coordinate_names).index("a3")]
    tau = study.motion.t / 1.0
    quintic = 0.3 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    assert np.max(np.abs(a3 - quintic)) < 1e-8


def test_seven_joint_arm_with_placeholder_limits_warns(tmp_path, capsys):
    text = ARM7.read_text()
    placeholder = re.sub(r'effort="[0-9.]+" velocity="[0-9.]+"', 'effort="300" velocity="10"', text)
    urdf = _write(tmp_path, "arm7_placeholder.urdf", placeholder)
    path = _write(tmp_path, "arm7p.toml", ARM7_RAIL.format(urdf=urdf.as_posix()))
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    warning = [line for line in err.splitlines() if "placeholder" in line]
    assert len(warning) == 1 and warning[0].startswith("warning: ") and "placeholder" not in out
    assert "(a1, a2, a4, a5, a6, a7, a3) the same effort 300 N m and velocity 10 rad/s" in warning[0]


# --- a small URDF: continuous and fixed joints, a missing visual mesh ---------------------------
# (tests/reference/small_urdf.py: SMALL_URDF, SMALL_SCENARIO)


def test_small_urdf_info_lists_joints_and_frames_without_a_frame(tmp_path, capsys):
    urdf = _write(tmp_path, "small.urdf", SMALL_URDF)
    assert cli.main(["info", str(urdf), "--base", "fixed"]) == 0
    out, err = capsys.readouterr()
    assert "coordinates (n_s = 2): turn, elbow" in out
    assert "end-effector frame: none given" in out
    assert "'turn' continuous" in out and "'bracket' fixed" in out and "'hand_joint' fixed" in out
    frames = next(line for line in out.splitlines() if line.startswith("frames ("))
    assert "bracket_link" in frames and frames.endswith("hand")
    assert err.count("warning:") == 1 and "meshes/base.stl" in err and "Traceback" not in err


def test_small_urdf_loads_with_one_warning(tmp_path, capsys):
    _write(tmp_path, "small.urdf", SMALL_URDF)
    path = _write(tmp_path, "small.toml", SMALL_SCENARIO)
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert err.count("warning:") == 1 and "1 visual mesh file(s) not found" in err
    assert "n_s = 2 coordinates (turn, elbow)" in out


def test_long_name_lists_of_dlcc_info_are_not_cut(capsys):
    assert cli.main(["info", "tiago", "--base", "planar"]) == 0
    out, _ = capsys.readouterr()
    coordinates = next(line for line in out.splitlines() if line.startswith("coordinates"))
    assert "characters)..." not in out
    assert coordinates.count(",") == 50 and coordinates.endswith("wheel_right_joint")


# --- a weak locked elbow limits the payload, named ----------------------------------------------

ARM3_URDF = user_arm3_text()  # the elbow holds 3 N m

WEAK = """
[robot]
urdf = "arm3.urdf"
base = "fixed"
ee_frame = "tool"
{robot}
[task]
axes = ["x", "z"]
[task.trajectory]
type = "straight_line"
start = [0.61967, 0.37174]
end = [0.58, 0.40]
duration = 1.0
{redundancy}
[controller]
type = "computed_torque"
payload_aware = true
[dlcc]
tolerance = 0.005
precision = 0.05
motion_dt = 0.01
"""
LOCKED = WEAK.format(robot="locked_joints = { elbow = 0.0 }\n"
                           "initial_configuration = { shoulder = 0.0, wrist = -0.8 }",
                     redundancy="")
HELD = WEAK.format(robot="initial_configuration = { shoulder = 0.0, elbow = 0.0, wrist = -0.8 }",
                   redundancy="[redundancy]\nlock = { elbow = 0.0 }")


def _elbow_bound(study) -> float:
    """The largest payload [kg] at 'tool' whose elbow torque stays within 3 N m along the
    desired motion: Pinocchio's RNEA on the URDF's full model with a point mass added at the
    tool frame (the elbow at 0), torque linear in the mass."""
    model = pin.buildModelFromUrdf(str(study.robot.source))
    fid = model.getFrameId("tool")
    frame = model.frames[fid]
    names = list(study.robot.coordinate_names)
    m = study.motion

    def column(arr, name):  # the elbow is frozen at 0
        return np.zeros(len(m.t)) if name == "elbow" else arr[:, names.index(name)]

    order = ["shoulder", "elbow", "wrist"]
    q_all, v_all, a_all = (np.stack([column(arr, n) for n in order], axis=1)
                           for arr in (m.q, m.qdot, m.qddot))
    e = model.getJointId("elbow") - 1

    def torque(mass, k):
        loaded = model.copy()
        loaded.appendBodyToJoint(frame.parentJoint, pin.Inertia.FromSphere(mass, 0.0),
                                 frame.placement)
        return pin.rnea(loaded, loaded.createData(), q_all[k], v_all[k], a_all[k])[e]

    bound = np.inf
    for k in range(len(m.t)):
        t0 = torque(0.0, k)
        slope = torque(1.0, k) - t0
        if slope > 0:
            bound = min(bound, (3.0 - t0) / slope)
        elif slope < 0:
            bound = min(bound, (-3.0 - t0) / slope)
    return bound


@pytest.mark.parametrize("text, kind", [(LOCKED, "locked"), (HELD, "redundant")])
def test_weak_elbow_limits_the_open_loop_bound(tmp_path, capsys, text, kind):
    _write(tmp_path, "arm3.urdf", ARM3_URDF)
    path = _write(tmp_path, "weak.toml", text)
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert f"{kind} joint elbow: stall 3 N m" in out
    line = next(x for x in out.splitlines() if "open-loop bound" in x)
    assert "(elbow at t = " in line
    printed = float(line.split("open-loop bound ")[1].split()[0])
    assert abs(printed - _elbow_bound(build_study(load_scenario(path)))) < 2e-3


def test_weak_locked_elbow_limits_the_dlcc(tmp_path, capsys):
    _write(tmp_path, "arm3.urdf", ARM3_URDF)
    path = _write(tmp_path, "weak.toml", LOCKED)
    out_dir = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out_dir)]) == 0
    out, _ = capsys.readouterr()
    result = json.loads((out_dir / "result.json").read_text())
    limiting = result["limiting"]
    assert limiting["constraint"] == "torque" and limiting["joint"] == "elbow"
    assert "locked joint" in limiting["detail"]
    assert result["dlcc_kg"] <= result["open_loop_bound_kg"] + 1e-9
    assert result["dlcc_kg"] > 0.5  # the arm tracks; the elbow, not the tracking, decides
    # the printed violation shows it is one: the value differs from the limit in the digits shown
    shown = next(x for x in out.splitlines() if x.startswith("limited by"))
    value, limit = shown.split(": ")[1].split(" N m vs limit ")
    assert value != limit.split(" N m")[0]


def test_a_violation_is_printed_with_the_digits_that_show_it():
    """'-3 N m vs limit -3 N m' (and '0.005 m vs limit 0.005 m') read as no violation at all."""
    from dlcc_pin.simulate import Violation
    from dlcc_pin.text import distinct_numbers

    text = str(Violation("torque", 0.0824, -3.000013100287825, -3.0, "elbow",
                         "locked joint holding torque"))
    assert text.endswith("-3.00001 N m vs limit -3 N m")
    assert str(Violation("tracking", 0.148, 0.0050000729, 0.005)).endswith(
        "0.0050001 m vs limit 0.005 m")
    assert str(Violation("tracking", 0.148, 0.0061234, 0.005)).endswith(
        "0.006123 m vs limit 0.005 m")  # 4 digits when they already differ
    assert distinct_numbers(5.0, 5.0) == ("5", "5")
    a, b = distinct_numbers(1.0 + 1e-15, 1.0)  # beyond 12 digits: the same text, no loop
    assert a == b == "1"


# --- the recipes of docs/scenario.md, as written there -------------------------------------------

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenario.md"
RECIPES = re.findall(r"```toml recipe\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_doc_has_the_three_recipes():
    assert len(RECIPES) == 3
    assert [("tiago" in r, "ur10" in r, "arm7" in r) for r in RECIPES] == [
        (True, False, False), (False, True, False), (False, False, True)]


@pytest.mark.parametrize("index", range(len(RECIPES)))
def test_a_recipe_passes_dlcc_check(index, tmp_path, capsys):
    text = RECIPES[index].replace('"../tests/data/arm7.urdf"', f'"{ARM7.as_posix()}"')
    path = _write(tmp_path, "recipe.toml", text)
    sc = load_scenario(path).with_overrides(**{"controller.type": "lqr", "dlcc.motion_dt": 0.02})
    report = check_scenario(sc)
    assert report.ok, report.error
    assert any("controller lqr designed" in line for line in report.lines)


def test_a_far_start_is_refused_with_the_unit_and_the_key(tmp_path, capsys):
    """A position-only task: the refusal gives the tolerance in m, names the key, and does not
    mention an angle; a pose task adds the angle."""
    _write(tmp_path, "small.urdf", SMALL_URDF)
    path = _write(tmp_path, "far.toml", SMALL_SCENARIO.replace("start = [0.39059, 0.23301]",
                                                               "start = [0.5, 0.2]"))
    rc, _, err = _check(path, capsys)
    assert rc == 2
    assert "the task frame 114 mm from the task's start, more than 0.001 m ([task] start_tolerance)" in err
    assert "frame is at [0.39059, 0.23301, 0.1    ] m" in err
    pose = _write(tmp_path, "far_pose.toml", KINOVA.format(
        j3=1.3, start="[-0.2, -0.16429, 0.53845]", end="[-0.25, -0.1, 0.5]", turn=[0, 0, 0]))
    rc, _, err = _check(pose, capsys)
    assert rc == 2 and "mm and " in err and "more than 0.001 m (or rad)" in err


@pytest.mark.parametrize("motors, message", [
    ('unactuated = ["shoulder"]', "joint(s) shoulder in joint_motors/unactuated are non-redundant"),
    ("joint_motors = { wrist = [3.0, 3.0] }", "joint(s) wrist in joint_motors/unactuated are non-redundant"),
])
def test_motor_data_for_a_commanded_joint_is_refused(tmp_path, capsys, motors, message):
    """joint_motors / unactuated on a q_nr joint were accepted and silently ignored (the
    controlled joints' motors are stall_torque/no_load_speed); 'unactuated joint shoulder: not
    checked (checked at every step)' was printed."""
    _write(tmp_path, "arm3.urdf", ARM3_URDF)
    path = _write(tmp_path, "m.toml", LOCKED.replace("[dlcc]", f"[motors]\n{motors}\n[dlcc]"))
    rc, _, err = _check(path, capsys)
    assert rc == 2 and message in err and "redundant or locked joints: elbow" in err


def test_an_unactuated_locked_joint_is_said_unchecked(tmp_path, capsys):
    _write(tmp_path, "arm3.urdf", ARM3_URDF)
    path = _write(tmp_path, "m.toml", LOCKED.replace("[dlcc]", '[motors]\nunactuated = ["elbow"]\n[dlcc]'))
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    assert "ok  unactuated joint elbow: not checked\n" in out
    assert "(elbow at t" not in out  # the bound is no longer the elbow's


def test_a_misspelt_free_joint_names_its_key(tmp_path, capsys):
    _write(tmp_path, "arm3.urdf", ARM3_URDF)
    path = _write(tmp_path, "m.toml", LOCKED.replace("locked_joints = { elbow = 0.0 }",
                                                     'free_joints = ["shoulder", "wrsit"]'))
    rc, _, err = _check(path, capsys)
    assert rc == 2 and "[robot.free_joints] unknown joint 'wrsit'; valid joint names: elbow, shoulder, wrist" in err


ORIENTATION_ONLY = kinova_wrists_text(duration=2.0)


@pytest.mark.parametrize("given", [None, 0.02])
def test_an_orientation_only_task_is_tracked_by_its_orientation_tolerance(tmp_path, capsys, given):
    """Kinova wrists on an orientation-only task got 'DLCC 12.70 kg' against an open-loop bound
    of 4.77 kg with 99 % of steps saturated when the tolerance checked position rows only; the
    orientation rows now have [dlcc] orientation_tolerance (tests/test_orientation_tracking.py
    runs the search), which dlcc check names."""
    text = ORIENTATION_ONLY + ("" if given is None else f"orientation_tolerance = {given}\n")
    path = _write(tmp_path, "ori.toml", text)
    rc, out, err = _check(path, capsys)
    assert rc == 0, err
    # the only warning: the light wrists' stiff loop (a 1.3e5 1/s pole, 128 680 steps a run)
    assert [w for w in err.splitlines() if w.startswith("warning:") and "stiff" not in w] == []
    beta = "0.01 rad = 0.573 deg ([dlcc] orientation_tolerance, the default)" if given is None \
        else "0.02 rad = 1.15 deg ([dlcc] orientation_tolerance)"
    assert ("ok  tracked (Eq. 31): orientation rows rx, ry, rz: angle of the task frame's "
            f"orientation error within {beta}\n") in out


def test_a_not_stabilising_design_is_reported_on_one_line():
    """A 12-state design failure printed its eigenvalues over six lines in 'limited by'."""
    from dlcc_pin.errors import NotStabilizingError
    from dlcc_pin.ghjb import _check_hurwitz

    A = np.diag(np.r_[np.linspace(-3000.0, -1.0, 11), 0.5])  # one unstable mode
    with pytest.raises(NotStabilizingError) as info:
        _check_hurwitz(A, np.zeros((12, 1)), np.zeros((1, 12)), "u0")
    text = str(info.value)
    assert "\n" not in text and "max Re eig(A - B K) = 0.5 >= 0" in text
