"""Hostile inputs (issue 14): every one gives exactly one ``error:`` line, exit status 2, no
traceback, and leaves the folders the user named as they were.

The cases are generated: scenario TOML values replaced one key at a time (types, signs, NaN,
infinities, sizes that would exhaust the memory), whole-file damage (encodings, binary, folders),
URDF mutations of the paper's planar robot (each error must name the joint or link at fault, as
the parser's own report does) and command-line flags. Most run in-process through
``dlcc_pin.cli.main`` (mostly ``dlcc check``, which stops at the first failure before any
simulation); a few run as real processes (exit status, SIGINT during a run).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from dlcc_pin import cli
from dlcc_pin.text import LINE_LIMIT

ROOT = Path(__file__).resolve().parents[1]
PLANAR_URDF = ROOT / "robots" / "planar_mobile_manipulator.urdf"
SCENARIO = (ROOT / "scenarios" / "planar_square.toml").read_text()
URDF_LINE = 'urdf = "../robots/planar_mobile_manipulator.urdf"'
assert URDF_LINE in SCENARIO


def set_key(text: str, table: str, key: str, literal: str | None) -> str:
    """``text`` with ``key = literal`` in ``[table]`` (replaced, or added at the table's top);
    ``literal`` None removes the key."""
    lines = text.split("\n")
    current = None
    for i, line in enumerate(lines):
        if line.startswith("["):
            current = line.split("]")[0][1:]
        elif current == table and line.split("=")[0].strip() == key:
            if literal is None:
                del lines[i]
            else:
                lines[i] = f"{key} = {literal}"
            return "\n".join(lines)
    if literal is None:
        return text
    start = next(i for i, line in enumerate(lines) if line.startswith(f"[{table}]"))
    lines.insert(start + 1, f"{key} = {literal}")
    return "\n".join(lines)


def scenario_text(urdf: str = str(PLANAR_URDF)) -> str:
    return SCENARIO.replace(URDF_LINE, f'urdf = "{urdf}"')


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under ``folder`` with its content (None for folders)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


def run_main(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse refusals
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error(code: int, out: str, err: str) -> str:
    """Exit 2, one ``error:`` line (on stderr), no traceback, nothing raw or endless."""
    errors = [line for line in err.splitlines() if "error:" in line]
    assert code == 2, (code, out, err)
    assert len(errors) == 1, err
    assert "error:" not in out
    assert "Traceback" not in err + out
    assert "\x1b" not in err + out and "\r" not in err + out
    assert max(len(line) for line in (err + out).splitlines()) <= LINE_LIMIT + 10
    return errors[0]


def check_case(tmp_path: Path, text: str | bytes, capsys, *, name: str = "case.toml") -> str:
    """Write a scenario file, run ``dlcc check`` on it, assert the contract; the error line."""
    folder = tmp_path / "user"
    folder.mkdir(exist_ok=True)
    path = folder / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    before = snapshot(tmp_path)
    line = assert_one_error(*run_main(["check", str(path)], capsys))
    assert snapshot(tmp_path) == before
    return line


def test_the_unmutated_inputs_are_accepted(tmp_path):
    """The controls: the base scenario parses and its robot (a copy, as the URDF cases use it)
    loads, so each case below fails for its own mutation."""
    from dlcc_pin.robot import load_robot
    from dlcc_pin.scenario import load_scenario

    robot = tmp_path / "robot.urdf"
    robot.write_text(PLANAR_URDF.read_text())
    (tmp_path / "s.toml").write_text(scenario_text(str(robot)))
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.spec.dlcc.tolerance == 0.01
    assert load_robot(sc.robot, base="planar").n == 5
    for old, _, _ in URDF_MUTATIONS.values():
        assert old in robot.read_text()


# --- scenario values, one key at a time -------------------------------------------------------

BAD_VALUES = {
    ("dlcc", "tolerance"): ["-1", "0", "nan", "inf", "-inf", '"abc"', "true", "[0.01]", "{a = 1}"],
    ("dlcc", "precision"): ["0", "-0.01", "nan", "inf", '"x"', "1e9", "1e-300"],
    ("dlcc", "m_min"): ["-1", "nan", "300", "inf"],
    ("dlcc", "m_max"): ["0", "-5", "inf", "nan", "0.001"],
    ("dlcc", "method"): ['"newton"', "3"],
    ("dlcc", "dt"): ["0", "-1", '"fast"', "nan", "1e-9", "inf"],
    ("dlcc", "dt_max"): ["0", "nan", "1e-10", "-0.001"],
    ("dlcc", "motion_dt"): ["0", "-1", "1e-8", "inf", "nan"],
    ("dlcc", "monotone_check"): ["-1", "1.5", "1000000000000", '"x"'],
    ("dlcc", "strict_torque"): ['"yes"', "1"],
    ("dlcc", "typo_key"): ["1"],
    ("controller", "type"): ['"pid"', "1"],
    ("controller", "R"): [
        "0",
        "-1",
        "nan",
        "[1e-4, 0]",
        "[[1, 2], [2, 1]]",
        "[[1, 0], [0]]",
        '"x"',
        "[]",
        "[[1, 0], [1, 1]]",
    ],
    ("controller", "Q"): ["0", "-1", "[0, 0, 0, 0]", "[[1, 2], [3, 4]]", "inf"],
    ("controller", "tol"): ["0", "-1", "nan"],
    ("controller", "max_iter"): ["0", "-1", "2.5"],
    ("controller", "basis_degrees"): ["[0]", "[1.5]", "[]", '"2"'],
    ("controller", "domain"): ["[[1, 0]]", '"x"', "[[1]]"],
    ("controller", "design_times"): ["[]", '["x"]'],
    ("controller", "kp"): ["0", "-400"],
    ("motors", "stall_torque"): ["[nan, 1]", "[-1, 1]", "[0, 1]", "[1]", '"x"', "[inf, 1]"],
    ("motors", "no_load_speed"): ["[0, 1]", "[-1, 1]", "[1]", "[1, nan]"],
    ("motors", "gear_ratio"): ["0", "-1", "nan"],
    ("redundancy", "L0"): ["nan", "inf", '"x"'],
    ("redundancy", "nonholonomic"): ['"tank"', "0"],
    ("redundancy", "base_coordinates"): ['["nope", "y_f"]', "3"],
    ("robot", "base"): ['"flying"', "3"],
    ("robot", "ee_frame"): ['"nope"', "7"],
    ("robot", "axis"): ['"w"', "[1, 2]"],
    ("robot", "locked_joints"): ["{ nope = 1.0 }", '{ joint1 = "x" }'],
    ("robot", "initial_configuration"): ["{ nope = 0.0 }", "{ joint1 = nan }"],
    ("robot", "urdf"): ['"no_such_robot.urdf"', '"."', "3"],
    ("task", "axes"): ['["w"]', "[]", '["x", "x"]'],
    ("task", "joints"): ['["nope"]'],
    ("task.trajectory", "type"): ['"spiral"'],
    ("task.trajectory", "direction"): ['"up"'],
    ("scenario", "name"): ["3"],
    ("paper", "dlcc_kg"): ["nan", "-1", '"5 kg"'],
}
# magnitudes that overflow the Riccati and eigenvalue solvers, steps longer than the motion
BAD_VALUES[("controller", "Q")] += ["1e308", "[1e300, 1, 1, 1]"]
BAD_VALUES[("controller", "R")] += ["1e308", "1e-300"]
BAD_VALUES[("dlcc", "dt")] += ["1e308", "5.0"]
BAD_VALUES[("dlcc", "dt_max")] += ["100.0"]
BAD_VALUES[("dlcc", "motion_dt")] += ["3.0"]
VALUE_CASES = [(t, k, v) for (t, k), vs in BAD_VALUES.items() for v in vs]


@pytest.mark.parametrize(("table", "key", "literal"), VALUE_CASES)
def test_a_bad_scenario_value_is_one_error_line(tmp_path, capsys, table, key, literal):
    line = check_case(tmp_path, set_key(scenario_text(), table, key, literal), capsys)
    assert key in line or table in line, line  # the line names the field


@pytest.mark.parametrize(
    ("table", "key"), [("dlcc", "tolerance"), ("robot", "urdf"), ("task", "trajectory")]
)
def test_a_missing_required_key_is_one_error_line(tmp_path, capsys, table, key):
    text = scenario_text()
    if key == "trajectory":  # a whole sub-table
        text = re.sub(r"\[task\.trajectory\][^\[]*", "", text)
    else:
        text = set_key(text, table, key, None)
    assert key in check_case(tmp_path, text, capsys)


def test_an_axle_offset_of_a_picometre_does_not_hang(tmp_path, capsys):
    """Issue 14's hang: the heading would need ~1e12 rad/s (now refused in about a second)."""
    line = check_case(tmp_path, set_key(scenario_text(), "redundancy", "L0", "1e-12"), capsys)
    assert "too fast to follow" in line


def test_a_control_character_name_cannot_fake_an_ok_line(tmp_path, capsys):
    """A name holding a newline, a carriage return and ANSI codes is printed escaped."""
    name = '"x\\n\\rok  robot fine\\u001b[2K\\u001b[1A"'
    text = set_key(scenario_text(), "scenario", "name", name)
    text = set_key(text, "robot", "ee_frame", '"nope"')  # fails after the name is printed
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "c.toml").write_text(text)
    code, out, err = run_main(["check", str(folder / "c.toml")], capsys)
    assert_one_error(code, out, err)
    assert not any(line.startswith("ok") for line in out.splitlines())
    assert "\\n\\rok  robot fine\\x1b[2K" in out  # escaped, visible


@pytest.mark.parametrize("where", ["name", "tolerance", "ee_frame"])
def test_a_100000_character_value_is_shortened(tmp_path, capsys, where):
    huge = '"' + "A" * 100_000 + '"'
    text = scenario_text()
    if where == "name":  # printed in the first line of `dlcc check`, then a failure
        text = set_key(set_key(text, "scenario", "name", huge), "robot", "ee_frame", '"nope"')
    elif where == "tolerance":
        text = set_key(text, "dlcc", "tolerance", huge)
    else:
        text = set_key(text, "robot", "ee_frame", huge)
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "c.toml").write_text(text)
    code, out, err = run_main(["check", str(folder / "c.toml")], capsys)
    assert_one_error(code, out, err)  # every line <= LINE_LIMIT + 10 characters
    assert "characters)" in (out if where == "name" else err)


# --- whole files -------------------------------------------------------------------------------

FILE_CASES = {
    "empty": b"",
    "blank": b"   \n\t\n",
    "binary": bytes(range(256)) * 4,
    "utf16": scenario_text().encode("utf-16"),
    "utf16be": scenario_text().encode("utf-16-be"),
    "utf32": scenario_text().encode("utf-32"),
    "latin1": scenario_text().replace("Paper planar", "Papier é").encode("latin-1"),
    "nul": scenario_text().encode() + b"\x00",
    "unclosed": b"[dlcc\ntolerance = 0.01\n",
    "duplicate_key": (scenario_text() + "\n[dlcc]\ntolerance = 0.02\n").encode(),
    "no_value": b"[dlcc]\ntolerance =\n",
    "table_is_number": b"robot = 3\n",
    "list_top": b"x = [1, 2\n",
    "only_scenario": b'[scenario]\nname = "x"\n',
    "unknown_table": (scenario_text() + "\n[foo]\nbar = 1\n").encode(),
    "unknown_top_key": (b"oops = 1\n" + scenario_text().encode()),
    "html": b"<html><body>not toml</body></html>",
}


#: what the line must say, by case
FILE_WORDS = {
    "binary": "binary",
    "nul": "binary",
    "utf16": "UTF-16",
    "utf16be": "UTF-16",
    "utf32": "UTF-32",
    "latin1": "not UTF-8",
    "empty": "empty",
    "blank": "empty",
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_a_damaged_scenario_file_is_one_error_line(tmp_path, capsys, case):
    line = check_case(tmp_path, FILE_CASES[case], capsys)
    assert FILE_WORDS.get(case, "") in line


@pytest.mark.parametrize("case", ["folder", "missing", "long_name", "nul_in_name"])
def test_a_scenario_path_that_is_no_file_is_one_error_line(tmp_path, capsys, case):
    target = {
        "folder": tmp_path / "a_folder.toml",
        "missing": tmp_path / "nope.toml",
        "long_name": tmp_path / ("s" * 300 + ".toml"),
        "nul_in_name": f"{tmp_path}/a\0b.toml",
    }[case]
    if case == "folder":
        Path(target).mkdir()
    before = snapshot(tmp_path)
    assert_one_error(*run_main(["check", str(target)], capsys))
    assert snapshot(tmp_path) == before


# --- URDF mutations ------------------------------------------------------------------------------


def mesh_link(ref: str) -> str:
    """A link ``m`` with a visual mesh ``ref``, fixed to link2, then ``</robot>``."""
    return (
        f'<link name="m"><visual><geometry><mesh filename="{ref}"/></geometry></visual></link>'
        '<joint name="jm" type="fixed"><parent link="link2"/><child link="m"/></joint></robot>'
    )


#: (old, new, element the error must name); old must occur in the planar URDF
URDF_MUTATIONS = {
    "mass_negative": ('<mass value="3.0"/>', '<mass value="-3.0"/>', "link 'link2'"),
    "mass_nan": ('<mass value="3.0"/>', '<mass value="nan"/>', "link 'link2'"),
    "mass_inf": ('<mass value="5.0"/>\n      <!--', '<mass value="inf"/>\n      <!--', "link '"),
    "mass_text": ('<mass value="3.0"/>', '<mass value="heavy"/>', "link 'link2'"),
    "inertia_negative": ('iyy="0.0625"', 'iyy="-0.0625"', "link 'link2'"),
    "inertia_nan": ('izz="0.0625"', 'izz="nan"', "link 'link2'"),
    "axis_nan": (
        '<axis xyz="0 0 1"/>\n    <limit effort="12.21"',
        '<axis xyz="nan 0 1"/>\n    <limit effort="12.21"',
        "joint 'joint2'",
    ),
    "axis_zero": (
        '<axis xyz="0 0 1"/>\n    <limit effort="12.21"',
        '<axis xyz="0 0 0"/>\n    <limit effort="12.21"',
        "joint 'joint2'",
    ),
    "axis_short": (
        '<axis xyz="0 0 1"/>\n    <limit effort="12.21"',
        '<axis xyz="0 1"/>\n    <limit effort="12.21"',
        "joint 'joint2'",
    ),
    "origin_inf": ('xyz="0.5 0 0"/>\n    <axis', 'xyz="inf 0 0"/>\n    <axis', "joint 'joint2'"),
    "origin_text": ('xyz="0.5 0 0"/>\n    <axis', 'xyz="a b c"/>\n    <axis', "joint 'joint2'"),
    "limit_nan": ('velocity="5.09"', 'velocity="nan"', "joint 'joint2'"),
    "limit_order": (
        'lower="-3.141592653589793" upper="3.141592653589793"',
        'lower="3.2" upper="-3.2"',
        "joint 'joint2'",
    ),
    "limit_negative_effort": ('effort="12.21"', 'effort="-12.21"', "joint 'joint2'"),
    "joint_type": (
        '<joint name="joint2" type="revolute">',
        '<joint name="joint2" type="spinny">',
        "joint 'joint2'",
    ),
    "child_unknown": ('<child link="link2"/>', '<child link="link9"/>', "joint 'joint2'"),
    "child_missing": ('<child link="link2"/>', "", "joint 'joint2'"),
    "parent_missing": (
        '<parent link="link1"/>\n    <child link="link2"/>',
        '<child link="link2"/>',
        "joint 'joint2'",
    ),
    "duplicate_link": ('<link name="link2">', '<link name="link1">', "link 'link1'"),
    "duplicate_joint": ('<joint name="joint2"', '<joint name="joint1"', "joint 'joint1'"),
    "two_parents": ('<child link="link2"/>', '<child link="link1"/>', "joint 'joint2'"),
    "zero_mass_arm": ('<mass value="3.0"/>', '<mass value="0.0"/>', "joint 'joint2'"),
    **{
        f"mesh_{name}": ("</robot>", mesh_link(ref), "link 'm'")
        for name, ref in (
            ("outside", "../../../etc/passwd"),
            ("package_escape", "package://../../etc/passwd"),
            ("absolute", "/etc/passwd"),
            ("file_url", "file:///etc/passwd"),
            ("http", "http://x/a.stl"),
        )
    },
}
#: damage to the XML itself: the error gives the line or the element
URDF_XML = {
    "not_xml": "this is not xml",
    "truncated": PLANAR_URDF.read_text()[:2000],
    "root_html": "<html><robot name='x'/></html>",
    "entity": '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY e SYSTEM "/etc/passwd">]>'
    '<robot name="r"><link name="a"/></robot>',
    "no_links": '<robot name="r"></robot>',
    "empty": "",
}


def urdf_case(tmp_path: Path, urdf_text: str, capsys) -> str:
    robot = tmp_path / "user" / "robot.urdf"
    robot.parent.mkdir(exist_ok=True)
    robot.write_text(urdf_text)
    return check_case(tmp_path, scenario_text(str(robot)), capsys)


@pytest.mark.parametrize("case", sorted(URDF_MUTATIONS))
def test_a_broken_urdf_names_the_joint_or_link(tmp_path, capsys, case):
    old, new, element = URDF_MUTATIONS[case]
    text = PLANAR_URDF.read_text()
    assert old in text, case
    line = urdf_case(tmp_path, text.replace(old, new, 1), capsys)
    assert element in line, line


@pytest.mark.parametrize("case", sorted(URDF_XML))
def test_a_broken_urdf_file_is_one_error_line(tmp_path, capsys, case):
    line = urdf_case(tmp_path, URDF_XML[case], capsys)
    assert "robot.urdf" in line


# --- command-line flags ---------------------------------------------------------------------


def flag_cases(tmp: Path) -> dict[str, list[str]]:
    scen = str(tmp / "user" / "ok.toml")
    return {
        "run_out_empty": ["run", scen, "--out", ""],
        "run_out_blank": ["run", scen, "--out", "  "],
        "run_out_file": ["run", scen, "--out", str(tmp / "user" / "ok.toml")],
        "run_out_below_file": ["run", scen, "--out", str(tmp / "user" / "ok.toml" / "o")],
        "run_out_result_dir": ["run", scen, "--out", str(tmp / "user" / "busy")],
        "run_out_long": ["run", scen, "--out", str(tmp / ("o" * 300))],
        "run_precision_nan": ["run", scen, "--precision", "nan", "--out", str(tmp / "o")],
        "run_precision_negative": ["run", scen, "--precision", "-1", "--out", str(tmp / "o")],
        "run_precision_range": ["run", scen, "--precision", "1e9", "--out", str(tmp / "o")],
        "run_tolerance_inf": ["run", scen, "--tolerance", "inf", "--out", str(tmp / "o")],
        "run_tolerance_zero": ["run", scen, "--tolerance", "0", "--out", str(tmp / "o")],
        "run_tolerance_text": ["run", scen, "--tolerance", "abc"],
        "run_method": ["run", scen, "--method", "newton"],
        "run_controller": ["run", scen, "--controller", "pid"],
        "run_missing_scenario": ["run", str(tmp / "nope.toml"), "--out", str(tmp / "o")],
        "check_missing": ["check", str(tmp / "nope.toml")],
        "sweep_unknown_field": ["sweep", scen, "--set", "foo=1,2", "--out", str(tmp / "o")],
        "sweep_bad_value": ["sweep", scen, "--set", "tolerance=-1,abc", "--out", str(tmp / "o")],
        "sweep_text_value": ["sweep", scen, "--set", "tolerance=0.01,abc", "--out", str(tmp / "o")],
        "sweep_no_value": ["sweep", scen, "--set", "tolerance=", "--out", str(tmp / "o")],
        "sweep_no_equals": ["sweep", scen, "--set", "tolerance", "--out", str(tmp / "o")],
        "sweep_out_empty": ["sweep", scen, "--out", ""],
        "sweep_out_file": ["sweep", scen, "--out", str(tmp / "user" / "ok.toml")],
        "info_missing": ["info", str(tmp / "nope.urdf")],
        "info_folder": ["info", str(tmp / "user")],
        "info_frame": ["info", str(PLANAR_URDF), "--ee-frame", "nope"],
        "info_base": ["info", str(PLANAR_URDF), "--base", "flying"],
        "info_erd_name": ["info", "no_such_robot_name"],
        "replay_missing": ["replay", str(tmp / "nope")],
        "unknown_command": ["fly"],
    }


FLAG_CASES = sorted(flag_cases(Path("/x")))


@pytest.mark.parametrize("case", FLAG_CASES)
def test_a_bad_command_line_is_one_error_line(tmp_path, capsys, case, monkeypatch):
    user = tmp_path / "user"
    user.mkdir()
    (user / "ok.toml").write_text(scenario_text())
    (user / "busy" / "result.json").mkdir(parents=True)
    (user / "busy" / "notes.txt").write_text("mine")
    # a run or sweep that got past its checks would simulate: make that a failure
    monkeypatch.setattr("dlcc_pin.scenario.Study.search", lambda *a, **k: pytest.fail("ran"))
    before = snapshot(tmp_path)
    assert_one_error(*run_main(flag_cases(tmp_path)[case], capsys))
    assert snapshot(tmp_path) == before


# --- real processes ----------------------------------------------------------------------------


def cli_process(args: list[str], **kwargs) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), DLCC_PIN_NO_CACHE="1")
    return subprocess.Popen(
        [sys.executable, "-m", "dlcc_pin.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kwargs,
    )


def test_a_real_process_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    proc = cli_process(["check", str(bad)])
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and err.count("error:") == 1 and "Traceback" not in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_leaves_the_previous_run_whole(tmp_path, sig):
    """`dlcc run` into a folder holding an earlier run and a user's file, interrupted while it
    builds or searches: the earlier run stays complete (its listing matches its files), the
    user's file is untouched, no temporary folder is left."""
    from test_outputs import check_complete, leftovers, tiny_result

    from dlcc_pin.report import write_outputs

    out = tmp_path / "out"
    write_outputs(tiny_result(2.0, limiting=True), out, scenario="old")
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_text())
    proc = cli_process(["run", str(scen), "--out", str(out), "--no-progress"])
    try:
        assert "building model" in proc.stderr.readline()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    assert snapshot(out) == before and leftovers(out) == []
    check_complete(out)


# --- paths the system refuses, odd files, gains and motions (bug list of the layers change) ----


def _odd_paths(tmp: Path) -> dict[str, tuple[list[str], str]]:
    """argv and a word the error line must hold."""
    long = str(tmp / ("a" * 5000))
    return {
        "info_long_path": (["info", long + ".urdf"], "too long"),
        "check_long_path": (["check", long + ".toml"], "too long"),
        "info_dev_null": (["info", "/dev/null"], "character device"),
        "info_empty": (["info", ""], "empty"),
        "info_symlink_loop": (["info", str(tmp / "loop1")], "symlink loop"),
        "check_symlink_loop": (["check", str(tmp / "loop.toml")], "symlink loop"),
        "info_dangling_symlink": (["info", str(tmp / "dangling.urdf")], "does not exist"),
        "info_below_a_file": (["info", str(tmp / "user" / "ok.toml" / "x.urdf")], "not found"),
    }


@pytest.mark.parametrize("case", sorted(_odd_paths(Path("/x"))))
def test_a_path_the_system_refuses_is_one_error_line(tmp_path, capsys, case):
    user = tmp_path / "user"
    user.mkdir()
    (user / "ok.toml").write_text(scenario_text())
    os.symlink(tmp_path / "loop2", tmp_path / "loop1")
    os.symlink(tmp_path / "loop1", tmp_path / "loop2")
    os.symlink(tmp_path / "loop1", tmp_path / "loop.toml")
    os.symlink(tmp_path / "nowhere.urdf", tmp_path / "dangling.urdf")
    argv, word = _odd_paths(tmp_path)[case]
    before = snapshot(tmp_path)
    line = assert_one_error(*run_main(argv, capsys))
    assert word in line, line
    assert "is a folder" not in line and "scenario file not found" not in line
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("where", ["long", "loop", "dev_null"])
def test_a_scenario_robot_path_the_system_refuses_is_one_error_line(tmp_path, capsys, where):
    target = {
        "long": str(tmp_path / ("r" * 5000)) + ".urdf",
        "loop": str(tmp_path / "loop1"),
        "dev_null": "/dev/null",
    }[where]
    os.symlink(tmp_path / "loop2", tmp_path / "loop1")
    os.symlink(tmp_path / "loop1", tmp_path / "loop2")
    line = check_case(tmp_path, scenario_text(target), capsys)
    assert "robot.urdf" in line or "robot source" in line, line
    assert {"long": "too long", "loop": "symlink loop", "dev_null": "character device"}[
        where
    ] in line


def test_a_huge_computed_torque_kp_is_named_as_the_lever(tmp_path, capsys):
    """kp = 1e12 puts the closed loop's poles near 1e6 1/s: refused naming the pole and kp,
    not as a tiny dt."""
    text = set_key(scenario_text(), "controller", "type", '"computed_torque"')
    for key in ("Q", "R", "basis_degrees", "tol", "design_times"):
        text = set_key(text, "controller", key, None)
    text = set_key(text, "controller", "kp", "1e12")
    line = check_case(tmp_path, text, capsys)
    assert "fastest pole is 1e+06 1/s" in line and "lower [controller] kp" in line, line


@pytest.mark.parametrize("end", ["[-0.39059, -0.23301]", "[0.0, 0.03]"])
def test_a_motion_inside_the_inner_workspace_boundary_says_so(tmp_path, capsys, end):
    """A straight line through the small arm's inner boundary (0.30 - 0.25 = 0.05 m around the
    shoulder): the integrator gave up with scipy's step-size message or 'too fast to follow'."""
    from reference.small_urdf import SMALL_SCENARIO, SMALL_URDF

    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "small.urdf").write_text(SMALL_URDF)
    text = SMALL_SCENARIO.replace("end = [0.3, 0.35]", f"end = {end}")
    line = check_case(tmp_path, text, capsys)
    assert "inner workspace boundary" in line and "joint 'turn'" in line, line
    assert "elbow = " in line and "Required step size" not in line
