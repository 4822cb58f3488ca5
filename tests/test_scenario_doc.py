"""docs/scenario.md agrees with the scenario parser.

* every TOML block marked ```` ```toml scenario ```` is a complete scenario that
  ``load_scenario`` accepts (relative URDF paths are pointed at the repository's ``robots/``),
  and whose trajectories build;
* every key listed in a section table (``### `[section]` ``) is accepted by ``parse_scenario``
  when added with a valid value to a minimal scenario, and every key the parser accepts is listed;
* every parameter listed for a trajectory type (``### `type = "..."` ``) is accepted by
  ``build_trajectory``.

No robot is loaded: the whole module runs in well under a second.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import TrajectorySpec, build_trajectory, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scenario.md"
ROBOTS = ROOT / "robots"

MINIMAL = {
    "robot": {"urdf": "robot.urdf"},
    "task": {"axes": ["x", "y"], "trajectory": {"type": "straight_line"}},
    "dlcc": {"tolerance": 0.01},
}

LINE = {"type": "straight_line", "start": [0.0], "end": [1.0], "duration": 1.0}

_WHEELS = {"wheel_radius": 0.075, "track_width": 0.342, "stall_torque": 0.5,
           "no_load_speed": 500.0}

# For each documented key: the entries to add to its section (the key with a valid value, plus
# any companion key a cross-field rule requires).
SECTION_VALUES: dict[str, dict[str, dict]] = {
    "scenario": {"name": {"name": "x"}, "description": {"description": "text"}},
    "robot": {
        "urdf": {"urdf": "erd:ur5"},
        "base": {"base": "prismatic"},
        "axis": {"axis": [0.0, 1.0, 0.0]},
        "ee_frame": {"ee_frame": "tool0"},
        "locked_joints": {"locked_joints": {"wrist_1_joint": 0.0}},
        "initial_configuration": {"initial_configuration": {"x_f": 0.0, "joint1": 1.0}},
        "free_joints": {"free_joints": ["joint1", "joint2"]},
        "mount": {"mount": {"xyz": [0.0, 0.0, 0.4], "rpy": [0.0, 0.0, 0.1]}},
        "base_body": {"base_body": {"mass": 30.0, "com": [0.0, 0.0, 0.1],
                                    "inertia": [1.0, 1.0, 2.0]}},
        "allow_outside_meshes": {"allow_outside_meshes": True},
    },
    "task": {
        "axes": {"axes": ["x", "y", "z"]},
        "joints": {"joints": ["joint1", "joint2"]},
        "trajectory": {"trajectory": {"type": "polyline"}},
        "time_scale": {"time_scale": 0.8},
        "offset": {"offset": [0.1, -0.05]},
        "orientation": {"axes": ["x", "y", "rz"],
                        "orientation": {"start": "initial", "turn": [0.0, 0.0, 0.5]}},
        "start_tolerance": {"start_tolerance": 0.01},
    },
    "redundancy": {
        "nonholonomic": {"nonholonomic": "differential_drive", "L0": 0.4},
        "L0": {"L0": 0.4},
        "base_coordinates": {"base_coordinates": ["x_f"], "base_path": LINE},
        "base_path": {"base_path": LINE, "base_coordinates": ["x_f"]},
        "lock": {"lock": {"theta0": 0.0}},
        "joint_path": {"joint_path": [{"joint": "joint1", "start": 0.0, "end": 0.3},
                                      {"weights": {"joint1": 1.0, "theta0": 1.0}, "value": 0.0}]},
    },
    "motors": {
        "stall_torque": {"stall_torque": [10.0, 5.0], "no_load_speed": [3.0, 3.0]},
        "no_load_speed": {"no_load_speed": [3.0, 3.0], "stall_torque": [10.0, 5.0]},
        "gear_ratio": {"gear_ratio": 50.0},
        "peak_torque": {"peak_torque": [20.0, 8.0], "stall_torque": [10.0, 5.0],
                        "no_load_speed": [3.0, 3.0]},
        "torque_fraction": {"torque_fraction": 0.8},
        "joint_motors": {"joint_motors": {"joint3": [10.0, 2.0]}},
        "unactuated": {"unactuated": ["wheel_left"]},
        "friction": {"friction": "none"},
        "viscous_friction": {"viscous_friction": {"joint1": 0.5}},
        "coulomb_friction": {"coulomb_friction": {"joint2": 0.2}},
        "friction_smoothing": {"friction_smoothing": 0.05},
        "friction_feedforward": {"friction_feedforward": False},
        "armature": {"armature": {"joint1": 0.01}},
    },
    "controller": {
        "type": {"type": "lqr"},
        "Q": {"Q": [1.0, 1.0, 0.1, 0.1]},
        "R": {"R": [[1e-4, 0.0], [0.0, 1e-4]]},
        "basis_degrees": {"basis_degrees": [2, 4]},
        "domain": {"domain": [[-0.1, 0.1], [-0.1, 0.1], [-1.0, 1.0], [-1.0, 1.0]]},
        "domain_frame": {
            "domain_frame": "absolute",
            "domain": [[-3.0, 3.0], [0.1, 3.0], [-4.0, 4.0], [-4.0, 4.0]],
        },
        "tol": {"tol": 1e-3},
        "max_iter": {"max_iter": 10},
        "quadrature": {"quadrature": "sparse"},
        "design_times": {"design_times": [0.0, 0.5]},
        "payload_aware": {"payload_aware": True},
        "feedforward": {"feedforward": False},
        "input_matrix": {"input_matrix": "design"},
        "kp": {"type": "computed_torque", "kp": 100.0},
        "kd": {"type": "computed_torque", "kd": 20.0},
        "integral": {"integral": False},
        "integral_time": {"integral_time": 0.05},
        "integral_start": {"integral_start": "zero"},
        "anti_windup": {"anti_windup": "none"},
        "design": {"design": "identified"},
        "identification_error": {"design": "identified", "identification_error": 0.05},
        "quadrature_check": {"quadrature_check": False},
        "quadrature_tol": {"quadrature_tol": 0.05},
        "quadrature_max_nodes": {"quadrature_max_nodes": 4096},
        "recover": {"recover": False},
        "domain_margin": {"domain": "motion", "domain_margin": 2.0},
    },
    "dlcc": {
        "tolerance": {"tolerance": 0.002},
        "precision": {"precision": 0.1},
        "method": {"method": "scan"},
        "m_min": {"m_min": 1.0},
        "m_max": {"m_max": 10.0},
        "strict_torque": {"strict_torque": True},
        "dt": {"dt": 0.001},
        "dt_max": {"dt_max": 0.001},
        "motion_dt": {"motion_dt": 0.01},
        "monotone_check": {"monotone_check": 3},
        "orientation_tolerance": {"orientation_tolerance": 0.02},
    },
    "paper": {"dlcc_kg": {"dlcc_kg": 5.04}},
    "base_drive": {
        "wheel_radius": _WHEELS,
        "track_width": _WHEELS,
        "stall_torque": _WHEELS,
        "no_load_speed": _WHEELS,
        "gear_ratio": {**_WHEELS, "gear_ratio": 20.0},
        "peak_torque": {**_WHEELS, "peak_torque": 1.0},
        "wheel_left": {**_WHEELS, "wheel_left": {"stall_torque": 0.6, "gear_ratio": 10.0}},
        "wheel_right": {**_WHEELS, "wheel_right": {"no_load_speed": 400.0, "peak_torque": 1.0}},
        "force_limit": {"force_limit": 500.0},
        "stall_force": {"stall_force": 800.0, "no_load_speed": 1.0},
    },
    "uncertainty": {
        "mass": {"mass": {"link1": 0.05}},
        "inertia": {"inertia": 0.05},
        "links": {"links": ["link1", "link2"], "mass": 0.05},
        "payload_offset": {"payload_offset": [[-0.02, 0.02], [0.0, 0.0], [0.0, 0.01]]},
        "stall_torque": {"stall_torque": [0.1, 0.05]},
        "no_load_speed": {"no_load_speed": 0.1},
        "friction": {"friction": 0.1},
        "epsilon": {"epsilon": 0.05},
        "delta": {"delta": 0.05},
        "seed": {"seed": 3},
    },
}

# Keys whose cross-table rules need other tables too: (section, key) -> tables merged into
# MINIMAL first (a differential drive needs the no-slip constraint, a rail a prismatic base).
_DIFF_DRIVE = {"redundancy": {"nonholonomic": "differential_drive", "L0": 0.4}}
OTHER_TABLES: dict[tuple[str, str], dict] = {
    **{("base_drive", k): _DIFF_DRIVE for k in (
        "wheel_radius", "track_width", "stall_torque", "no_load_speed", "gear_ratio",
        "peak_torque", "wheel_left", "wheel_right")},
    ("base_drive", "force_limit"): {"robot": {"base": "prismatic"}},
    ("base_drive", "stall_force"): {"robot": {"base": "prismatic"}},
}

# For each trajectory type: the smallest valid parameters, and a valid value per parameter.
TRAJ_BASE: dict[str, dict] = {
    "straight_line": {"start": [0.0, 0.0], "end": [1.0, 0.5], "duration": 1.0},
    "polyline": {"waypoints": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], "durations": [1.0, 2.0]},
    "arc_length": {"waypoints": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], "duration": 3.0},
    "planar_square": {},
    "puma_line": {},
    "arc": {"centre": [0.0, 0.0], "radius": 0.1, "duration": 1.0},
    "circle": {"centre": [0.0, 0.0], "radius": 0.1, "duration": 1.0},
}
TRAJ_VALUES: dict[str, dict[str, dict]] = {
    "straight_line": {
        "start": {"start": [0.1, 0.2]},
        "end": {"end": [0.3, 0.4]},
        "duration": {"duration": 2.0},
        "time_law": {"time_law": {"name": "trapezoidal", "accel_fraction": 0.5}},
    },
    "polyline": {
        "waypoints": {"waypoints": [[0.0, 0.0], [0.0, 1.0], [0.0, 1.0]]},
        "durations": {"durations": [0.5, 0.5]},
        "time_law": {"time_law": ["cubic", {"name": "trapezoidal", "accel_fraction": 0.3}]},
    },
    "arc_length": {
        "waypoints": {"waypoints": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]},
        "duration": {"duration": 2.0},
        "time_law": {"time_law": "harmonic"},
        "corner_radius": {"corner_radius": 0.2},
    },
    "planar_square": {
        "direction": {"direction": "ccw"},
        "ee_time_law": {"ee_time_law": "quintic"},
        "ee_timing": {"ee_timing": "global"},
        "ee_corner_radius": {"ee_corner_radius": 0.1, "ee_timing": "global"},
        "base_time_law": {"base_time_law": {"name": "trapezoidal", "accel_fraction": 0.25}},
        "base_timing": {"base_timing": "four_legs"},
        "duration": {"duration": 10.0},
        "start": {"start": [0.4, 0.4]},
        "side": {"side": 0.8},
        "base_goal": {"base_goal": [1.0, 0.0]},
    },
    "puma_line": {
        "E0": {"E0": [0.5, 0.0, -0.1]},
        "Ef": {"Ef": [0.125, 0.769, 0.81]},
        "duration": {"duration": 2.0},
        "base_travel": {"base_travel": 0.3},
        "time_law": {"time_law": "cubic"},
    },
    "arc": {
        "centre": {"centre": [1.0, 2.0]},
        "radius": {"radius": 0.3},
        "duration": {"duration": 2.0},
        "sweep": {"sweep": -1.0},
        "start_angle": {"start_angle": 0.5},
        "normal": {"centre": [0.0, 0.0, 0.5], "normal": [0.0, 1.0, 0.0]},
        "axes": {"centre": [0.0, 0.0, 0.5], "axes": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]},
        "time_law": {"time_law": "septic"},
    },
    "circle": {
        "centre": {"centre": [1.0, 2.0]},
        "radius": {"radius": 0.3},
        "duration": {"duration": 2.0},
        "turns": {"turns": 2},
        "start_angle": {"start_angle": 0.5},
        "normal": {"centre": [0.0, 0.0, 0.5], "normal": [0.0, 1.0, 0.0]},
        "axes": {"centre": [0.0, 0.0, 0.5], "axes": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]},
        "time_law": {"time_law": "septic"},
    },
}

_HEADING = re.compile(r"^#{1,6} ")
_SECTION = re.compile(r"^### `\[([a-z_.]+)\]`$")
_TRAJ_TYPE = re.compile(r'^### `type = "([a-z_]+)"`$')
_KEY_ROW = re.compile(r"^\| `([A-Za-z0-9_]+)` \|")
_URDF = re.compile(r'^(\s*urdf\s*=\s*)"([^"]*)"', re.MULTILINE)


def _doc_text() -> str:
    return DOC.read_text()


def _tables(pattern: re.Pattern) -> dict[str, list[str]]:
    """Keys in the first column of the tables under each heading matching ``pattern``."""
    out: dict[str, list[str]] = {}
    current = None
    for line in _doc_text().splitlines():
        if _HEADING.match(line):
            m = pattern.match(line)
            current = m.group(1) if m else None
            if current is not None:
                out[current] = []
        elif current is not None:
            row = _KEY_ROW.match(line)
            if row and row.group(1) != "key":
                out[current].append(row.group(1))
    return out


def _scenario_blocks() -> list[str]:
    return re.findall(r"^```toml scenario\n(.*?)^```$", _doc_text(), re.MULTILINE | re.DOTALL)


def _fix_urdf(text: str) -> str:
    """Point relative robot files at the repository's robots/ folder."""

    def repl(m: re.Match) -> str:
        value = m.group(2)
        is_file = "/" in value or value.endswith((".urdf", ".xacro"))
        if value.startswith("erd:") or not is_file or Path(value).is_absolute():
            return m.group(0)
        return f'{m.group(1)}"{(ROBOTS / Path(value).name).as_posix()}"'

    return _URDF.sub(repl, text)


SECTIONS = _tables(_SECTION)
TRAJ_PARAMS = _tables(_TRAJ_TYPE)
BLOCKS = _scenario_blocks()


def test_doc_has_the_expected_structure():
    assert set(SECTIONS) == set(SECTION_VALUES), "a section table is missing or extra"
    assert all(SECTIONS.values()), "a section heading has no key table"
    assert set(TRAJ_PARAMS) == set(TRAJ_BASE), "a trajectory type is missing or extra"
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_complete_examples_parse(index, tmp_path):
    text = _fix_urdf(BLOCKS[index])
    path = tmp_path / f"example_{index}.toml"
    path.write_text(text)
    sc = load_scenario(path)
    assert sc.source == str(path)
    if not sc.robot.startswith("erd:") and ("/" in sc.robot or sc.robot.endswith(".urdf")):
        assert Path(sc.robot).exists(), sc.robot
    build_trajectory(sc.task_trajectory, sc.source, len(sc.task_axes), "ee")
    if sc.base_path is not None:
        build_trajectory(sc.base_path, sc.source, len(sc.base_path_coordinates), "base")


def test_fix_urdf_only_touches_relative_files():
    text = 'urdf = "../robots/a.urdf"\nurdf = "ur5"\nurdf = "erd:panda"  # x\n'
    fixed = _fix_urdf(text).splitlines()
    assert fixed[0] == f'urdf = "{(ROBOTS / "a.urdf").as_posix()}"'
    assert fixed[1:] == ['urdf = "ur5"', 'urdf = "erd:panda"  # x']


@pytest.mark.parametrize(("section", "key"), [(s, k) for s, keys in SECTIONS.items() for k in keys])
def test_documented_key_is_accepted(section, key):
    assert key in SECTION_VALUES.get(section, {}), f"no test value for [{section}] {key}"
    data = copy.deepcopy(MINIMAL)
    for table, entries in copy.deepcopy(OTHER_TABLES.get((section, key), {})).items():
        data.setdefault(table, {}).update(entries)
    data.setdefault(section, {}).update(copy.deepcopy(SECTION_VALUES[section][key]))
    parse_scenario(data)


@pytest.mark.parametrize("section", ["", *(s for s in SECTION_VALUES if s != "paper")])
def test_every_accepted_key_is_documented(section):
    """The parser's list of valid keys (from its unknown-key message) is in the doc."""
    data = copy.deepcopy(MINIMAL)
    (data.setdefault(section, {}) if section else data)["zz_not_a_key"] = 1
    with pytest.raises(ScenarioError, match="valid keys here: ") as info:
        parse_scenario(data)
    valid = str(info.value).split("valid keys here: ", 1)[1].split(", ")
    documented = set(SECTIONS) if section == "" else set(SECTIONS[section])
    assert set(valid) <= documented


@pytest.mark.parametrize(
    ("kind", "param"), [(t, p) for t, params in TRAJ_PARAMS.items() for p in params]
)
def test_documented_trajectory_parameter_is_accepted(kind, param):
    assert param in TRAJ_VALUES[kind], f"no test value for {kind} parameter {param}"
    params = {**TRAJ_BASE[kind], **TRAJ_VALUES[kind][param]}
    for part in ("ee", "base"):
        traj = build_trajectory(TrajectorySpec(kind, params, "task.trajectory"), None, None, part)
        assert traj.duration > 0
