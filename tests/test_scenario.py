"""Scenario files: field-by-field validation, building a study, and the check report.

Every broken input must raise :class:`~dlcc_pin.errors.ScenarioError` (or another package error)
whose message names the offending field, ``[table.key]``, and whose ``field`` attribute is that
field, before anything heavy is computed. The valid planar scenario is read back and compared
with the numbers written in its file.
"""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import pytest

from dlcc_pin.errors import DlccError, ModelError, ScenarioError
from dlcc_pin.scenario import build_study, check_scenario, load_scenario, parse_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
ROBOTS = ROOT / "robots"
PLANAR_TOML = SCENARIOS / "planar_square.toml"


@pytest.fixture(scope="module")
def planar_data():
    return tomllib.loads(PLANAR_TOML.read_text())


def mutated(data, changes):
    """A deep copy of ``data`` with ``changes`` applied: {("dlcc", "tolerance"): value}; the value
    ``...`` deletes the key."""
    out = copy.deepcopy(data)
    for path, value in changes.items():
        table = out
        for key in path[:-1]:
            table = table[key]
        if value is ...:
            del table[path[-1]]
        else:
            table[path[-1]] = value
    return out


def test_planar_scenario_values(planar_scenario):
    """The fields read back equal the file's literals (paper values)."""
    sc = planar_scenario
    assert sc.name == "planar_square"
    assert Path(sc.robot).resolve() == (ROBOTS / "planar_mobile_manipulator.urdf").resolve()
    assert sc.base == "planar" and sc.ee_frame == "ee"
    assert sc.q0["joint2"] == pytest.approx(math.pi / 2)
    assert sc.task_axes == ("x", "y") and sc.nonredundant == ("joint1", "joint2")
    assert sc.nonholonomic == "differential_drive" and sc.L0 == 0.4
    assert sc.base_path_coordinates == ("x_f", "y_f")
    assert sc.stall_torque == (34.67, 12.21) and sc.no_load_speed == (5.37, 5.09)
    assert sc.controller == "ghjb" and sc.Q == 1.0 and sc.R == 1e-4
    assert sc.tolerance == 0.01 and sc.precision == 0.01 and sc.method == "bisection"
    assert sc.motion_dt == 0.005
    assert sc.paper["dlcc_kg"] == 5.04


def test_study_of_planar_scenario(planar_study):
    """build_study stacks task + base path + no-slip into a square J_a; motors from the file."""
    st = planar_study
    assert [c.name for c in st.constraints.constraints] == ["task", "base_path", "no_slip"]
    assert st.robot.coordinate_names == ("x_f", "y_f", "theta0", "joint1", "joint2")
    assert st.motors.stall_torque.tolist() == [34.67, 12.21]
    assert st.motors.no_load_speed.tolist() == [5.37, 5.09]
    assert st.motors.names == ("joint1", "joint2")
    assert st.problem.tolerance == 0.01
    # designed once, for the empty robot, before the search (the paper's flow; issue 15)
    assert not st.problem.payload_aware and st.problem.design_payload_kg == 0.0
    assert st.problem.design_mode()["design"] == "designed_once"
    assert st.motion.duration == pytest.approx(12.0)


BROKEN = {
    # id: (changes, field, words in the message)
    "missing_robot": ({("robot",): ...}, "robot", ["missing"]),
    "missing_urdf_key": ({("robot", "urdf"): ...}, "robot.urdf", ["missing"]),
    "tolerance_string": ({("dlcc", "tolerance"): "abc"}, "dlcc.tolerance", ["number", "'abc'"]),
    "tolerance_negative": ({("dlcc", "tolerance"): -1}, "dlcc.tolerance", ["> 0", "-1"]),
    "tolerance_bool": ({("dlcc", "tolerance"): True}, "dlcc.tolerance", ["number"]),
    "tolerance_nan": ({("dlcc", "tolerance"): math.nan}, "dlcc.tolerance", ["finite"]),
    "tolerance_missing": ({("dlcc", "tolerance"): ...}, "dlcc.tolerance", ["missing"]),
    "stall_negative": (
        {("motors", "stall_torque"): [34.67, -12.21]},
        "motors.stall_torque",
        ["> 0"],
    ),
    "stall_not_list": ({("motors", "stall_torque"): "big"}, "motors.stall_torque", ["list"]),
    "speed_without_stall": ({("motors", "stall_torque"): ...}, "motors", ["both"]),
    "motor_lengths": ({("motors", "no_load_speed"): [5.37]}, "motors", ["2 entries"]),
    "typo_key": ({("dlcc", "precison"): 0.01}, "dlcc.precison", ["unknown key", "precision"]),
    "typo_table": ({("controler",): {"type": "lqr"}}, "controler", ["unknown key"]),
    "controller_type": ({("controller", "type"): "pid"}, "controller.type", ["ghjb", "lqr"]),
    "base_kind": ({("robot", "base"): "legs"}, "robot.base", ["planar", "'legs'"]),
    "axes": ({("task", "axes"): ["x", "q"]}, "task.axes", ["x, y, z"]),
    "trajectory_missing": ({("task", "trajectory"): ...}, "task.trajectory", ["missing"]),
    "trajectory_type": (
        {("task", "trajectory", "type"): "spiral"},
        "task.trajectory.type",
        ["polyline"],
    ),
    "L0_missing": ({("redundancy", "L0"): ...}, "redundancy.L0", ["missing", "L0"]),
    "base_path_alone": (
        {("redundancy", "base_coordinates"): ...},
        "redundancy.base_coordinates",
        ["missing"],
    ),
    "m_max_below_m_min": (
        {("dlcc", "m_min"): 10.0, ("dlcc", "m_max"): 5.0},
        "dlcc.m_max",
        ["m_min"],
    ),
    "m_min_negative": ({("dlcc", "m_min"): -1.0}, "dlcc.m_min", [">= 0"]),
    "dt_zero": ({("dlcc", "dt"): 0.0}, "dlcc.dt", ["> 0"]),
    "max_iter_float": ({("controller", "max_iter"): 2.5}, "controller.max_iter", ["integer"]),
    "payload_aware_string": (
        {("controller", "payload_aware"): "yes"},
        "controller.payload_aware",
        ["true or false"],
    ),
    "R_negative": ({("controller", "R"): -1.0}, "controller.R", ["> 0"]),
    "initial_configuration_string": (
        {("robot", "initial_configuration", "joint2"): "ninety"},
        "robot.initial_configuration.joint2",
        ["number"],
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_field_is_named(planar_data, case):
    changes, field, words = BROKEN[case]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(mutated(planar_data, changes), source="bad.toml", base_dir=SCENARIOS)
    err = info.value
    assert err.field == field
    msg = str(err)
    assert msg.startswith(f"bad.toml: [{field}] ")
    for w in words:
        assert w in msg, (w, msg)
    assert "\n" not in msg
    assert isinstance(err, ValueError)


def test_broken_files(tmp_path):
    """Missing, empty and malformed files: ScenarioError naming the file (and TOML's line)."""
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    empty = tmp_path / "empty.toml"
    empty.write_text("  \n\n")
    with pytest.raises(ScenarioError, match="empty") as info:
        load_scenario(empty)
    assert str(empty) in str(info.value)
    bad = tmp_path / "bad.toml"
    bad.write_text('[robot]\nurdf = "x.urdf"\n[dlcc\ntolerance = 0.01\n')
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        load_scenario(bad)
    assert str(bad) in str(info.value) and "line 3" in str(info.value)


def test_with_overrides(planar_scenario):
    sc = planar_scenario.with_overrides(controller="lqr", precision=0.5)
    assert sc.controller == "lqr" and sc.precision == 0.5
    assert planar_scenario.controller == "ghjb"  # frozen original untouched
    with pytest.raises(ScenarioError, match="precison"):
        planar_scenario.with_overrides(precison=0.5)


def _scenario(planar_data, tmp_path, changes, urdf=None):
    """A scenario (parsed, not built) with an absolute URDF path and some changes."""
    data = mutated(planar_data, changes)
    data["robot"]["urdf"] = str(urdf or (ROBOTS / "planar_mobile_manipulator.urdf"))
    return parse_scenario(data, source=str(tmp_path / "s.toml"), base_dir=tmp_path)


def test_missing_urdf_file(planar_data, tmp_path):
    sc = _scenario(planar_data, tmp_path, {}, urdf=tmp_path / "robots" / "missing.urdf")
    with pytest.raises(ModelError) as info:
        build_study(sc)
    msg = str(info.value)
    assert "[robot.urdf]" in msg and "missing.urdf" in msg and "not found" in msg


def test_negative_link_mass(planar_data, tmp_path):
    """A URDF whose link1 has mass -5 kg: ModelError naming the file, the link and the mass."""
    text = (ROBOTS / "planar_mobile_manipulator.urdf").read_text()
    head, rest = text.split('<link name="link1">', 1)
    rest = rest.replace('<mass value="5.0"/>', '<mass value="-5.0"/>', 1)
    urdf = tmp_path / "negative.urdf"
    urdf.write_text(head + '<link name="link1">' + rest)
    sc = _scenario(planar_data, tmp_path, {}, urdf=urdf)
    with pytest.raises(ModelError) as info:
        build_study(sc)
    msg = str(info.value)
    assert "[robot]" in msg and "link1" in msg and "-5.0" in msg and "mass" in msg


def test_unknown_ee_frame_lists_valid_frames(planar_data, tmp_path):
    """An unknown ee_frame: a package error naming [robot.ee_frame] and the valid frames."""
    sc = _scenario(planar_data, tmp_path, {("robot", "ee_frame"): "nope"})
    with pytest.raises(DlccError) as info:
        build_study(sc)
    msg = str(info.value)
    assert "[robot.ee_frame]" in msg and "'nope'" in msg
    assert "link2" in msg and "wheel_left" in msg  # the valid frame names


def test_unknown_locked_joint_lists_valid_joints(planar_data, tmp_path):
    sc = _scenario(planar_data, tmp_path, {("robot", "locked_joints"): {"elbow": 1.0}})
    with pytest.raises(DlccError) as info:
        build_study(sc)
    msg = str(info.value)
    assert "[robot.locked_joints]" in msg and "'elbow'" in msg and "joint2" in msg


@pytest.mark.parametrize("key, value", [("duration", "abc"), ("start", "abc")])
def test_trajectory_parameter_of_wrong_type(planar_data, key, value):
    from dlcc_pin.scenario import build_trajectory

    data = mutated(planar_data, {("task", "trajectory", key): value})
    sc = parse_scenario(data, source="bad.toml", base_dir=SCENARIOS)
    with pytest.raises(ScenarioError) as info:
        build_trajectory(sc.task_trajectory, sc.source, 2)
    assert info.value.field is not None and info.value.field.startswith("task.trajectory")
    assert key in str(info.value)


def test_unknown_names_in_redundancy_and_task(planar_data, tmp_path):
    sc = _scenario(planar_data, tmp_path, {("redundancy", "base_coordinates"): ["x_f", "z_f"]})
    with pytest.raises(ScenarioError) as info:
        build_study(sc)
    assert info.value.field == "redundancy.base_coordinates"
    assert "'z_f'" in str(info.value) and "theta0" in str(info.value)


def test_motor_count_must_match_joints(planar_data, tmp_path):
    """Three motors for two non-redundant joints (checked after the desired motion is solved,
    here on a coarse 50 ms grid so that it stays cheap)."""
    short = {
        ("motors", "stall_torque"): [1.0, 2.0, 3.0],
        ("motors", "no_load_speed"): [1.0, 2.0, 3.0],
        ("dlcc", "motion_dt"): 0.05,
    }
    sc = _scenario(planar_data, tmp_path, short)
    with pytest.raises(ScenarioError) as info:
        build_study(sc)
    assert info.value.field == "motors.stall_torque"
    assert "3 motors" in str(info.value) and "joint1, joint2" in str(info.value)


def test_check_report_of_literal_puma():
    """The literal Puma scenario is refused by check_scenario with one line about the reach."""
    report = check_scenario(load_scenario(SCENARIOS / "puma_track_paper.toml"))
    assert not report.ok
    assert "reach" in report.error and "\n" not in report.error
    assert report.lines[0].startswith("scenario puma_track_paper")
