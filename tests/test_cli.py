"""The ``dlcc`` command line: one clear error line for broken scenarios, check and run outputs.

Broken scenario files are written to tmp_path (a copy of scenarios/planar_square.toml with its
URDF path made absolute, then one thing broken). Most go through ``dlcc_pin.cli.main`` in
process (an exception escaping main would be a traceback); a few go through the installed
console script in a subprocess to see the real exit status and stderr.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
ROBOTS = ROOT / "robots"
PLANAR_URDF = ROBOTS / "planar_mobile_manipulator.urdf"
DLCC = Path(sys.executable).with_name("dlcc")
URDF_LINE = 'urdf = "../robots/planar_mobile_manipulator.urdf"'


def planar_text(urdf: Path = PLANAR_URDF) -> str:
    text = (SCENARIOS / "planar_square.toml").read_text()
    assert URDF_LINE in text
    return text.replace(URDF_LINE, f'urdf = "{urdf}"')


def replace_once(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def negative_mass_urdf(tmp_path: Path) -> Path:
    text = PLANAR_URDF.read_text()
    head, rest = text.split('<link name="link1">', 1)
    rest = rest.replace('<mass value="5.0"/>', '<mass value="-5.0"/>', 1)
    path = tmp_path / "negative_mass.urdf"
    path.write_text(head + '<link name="link1">' + rest)
    return path


def broken_text(case: str, tmp_path: Path) -> str:
    text = planar_text()
    if case == "empty":
        return ""
    if case == "bad_syntax":
        return text.replace("[dlcc]", "[dlcc", 1)
    if case == "missing_robot":
        start = text.index("[robot]")
        end = text.index("[task]")
        return text[:start] + text[end:]
    if case == "missing_urdf_file":
        return planar_text(tmp_path / "no_such_robot.urdf")
    if case == "tolerance_string":
        return replace_once(text, "tolerance = 0.01 ", 'tolerance = "abc" ')
    if case == "tolerance_negative":
        return replace_once(text, "tolerance = 0.01 ", "tolerance = -1 ")
    if case == "stall_negative":
        return replace_once(text, "stall_torque = [34.67, 12.21]", "stall_torque = [34.67, -12.21]")
    if case == "unknown_frame":
        return replace_once(text, 'ee_frame = "ee"', 'ee_frame = "nope"')
    if case == "unknown_key":
        return replace_once(text, "precision = 0.01 ", "precison = 0.01 ")
    if case == "negative_mass":
        return planar_text(negative_mass_urdf(tmp_path))
    if case == "trajectory_param_type":
        head = '[task.trajectory]\ntype = "planar_square"\n'
        return replace_once(text, head, head + 'duration = "abc"\n')
    raise AssertionError(case)


#: case -> words the one error line must contain (the field first)
EXPECTED = {
    "empty": ["empty"],
    "bad_syntax": ["not valid TOML", "line"],
    "missing_robot": ["[robot]", "missing"],
    "missing_urdf_file": ["[robot.urdf]", "no_such_robot.urdf", "not found"],
    "tolerance_string": ["[dlcc.tolerance]", "'abc'"],
    "tolerance_negative": ["[dlcc.tolerance]", "> 0"],
    "stall_negative": ["[motors.stall_torque]", "> 0"],
    "unknown_frame": ["[robot.ee_frame]", "'nope'", "link2", "wheel_left"],
    "unknown_key": ["[dlcc.precison]", "unknown key"],
    "negative_mass": ["[robot]", "link1", "mass", "-5.0"],
    "trajectory_param_type": ["[task.trajectory.duration]", "must be a number"],
}
XFAIL: dict = {}


def _case_params():
    return [
        pytest.param(case, marks=[XFAIL[case]] if case in XFAIL else [], id=case)
        for case in sorted(EXPECTED)
    ]


def assert_one_error_line(stderr: str, words) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith("error: "), line
    assert "Traceback" not in stderr
    for w in words:
        assert w in line, (w, line)
    return line


@pytest.mark.parametrize("case", _case_params())
def test_broken_scenario_one_error_line(case, tmp_path, capsys):
    path = tmp_path / f"{case}.toml"
    path.write_text(broken_text(case, tmp_path))
    rc = main(["check", str(path)])
    out, err = capsys.readouterr()
    assert rc == 2
    assert_one_error_line(err, EXPECTED[case])
    assert "ok  " not in out


@pytest.mark.parametrize("case", ["bad_syntax", "stall_negative", "negative_mass"])
def test_console_script_exit_status(case, tmp_path):
    """The installed ``dlcc`` script: exit status 2, one stderr line, no traceback."""
    path = tmp_path / f"{case}.toml"
    path.write_text(broken_text(case, tmp_path))
    proc = subprocess.run(
        [str(DLCC), "check", str(path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert_one_error_line(proc.stderr, EXPECTED[case])


def test_check_weak_motor_says_by_how_much(tmp_path, capsys):
    """A 0.1 N m joint2 cannot move the empty arm: the one error line gives the torque needed,
    the envelope's limit at that rate, the rate and the motor's data, where it first leaves the
    envelope and where it is furthest outside."""
    path = tmp_path / "weak.toml"
    path.write_text(replace_once(planar_text(), "stall_torque = [34.67, 12.21]",
                                 "stall_torque = [34.67, 0.1]"))
    rc = main(["check", str(path)])
    _, err = capsys.readouterr()
    assert rc == 2
    assert_one_error_line(err, ["exceeds the motor envelope", "joint2 at t = ", " needs ",
                                " N m beyond", "stall 0.1 N m, no-load 5.09 rad/s",
                                "furthest outside", "no payload is feasible"])


def test_check_says_how_fine_the_closed_loop_is(planar_study, capsys):
    """``dlcc check`` gives the RK4 step, the steps per run and the pole that set the step;
    a simulation of the empty robot with the same controller takes exactly that step and that
    many steps, and the step is the largest that divides the 5 ms motion grid with
    |lambda| dt <= 2 for the printed pole (stable_step's rule, by hand)."""
    import math
    import re

    from dlcc_pin.simulate import simulate

    assert main(["check", str(SCENARIOS / "planar_square.toml")]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("ok  closed loop of the empty robot"))
    dt = float(re.search(r"RK4 step dt = (\S+) s", line)[1])
    steps = int(re.search(r", (\d+) steps per 12 s run", line)[1])
    pole = float(re.search(r"set by the fastest closed-loop pole (\S+) 1/s", line)[1])
    study = planar_study
    run = simulate(study.empty, study.controller_factory(study.empty), study.motors, study.task,
                   study.problem.options)
    assert run.feasible and len(run.t) == steps + 1
    assert np.allclose(np.diff(run.t), dt, rtol=1e-3, atol=0)
    assert dt == pytest.approx(0.005 / math.ceil(0.005 * pole / 2.0), rel=1e-3)
    assert f"|lambda| dt = {pole * dt:.3g} <= safety 2" in line


def test_check_warns_of_a_stiff_closed_loop(tmp_path, capsys):
    """An LQR with R = 1e-9 on the planar arm has a pole near 3e5 1/s: the RK4 step is more than
    ten times finer than dt_max, and `dlcc check` says so in one warning line (the step, the
    steps per run as the ok line gives them, the pole, what usually slows it); the shipped
    scenario's 1 ms step (2.5 times finer, 12 000 steps) gives no such warning."""
    import re

    text = replace_once(planar_text(), 'type = "ghjb"', 'type = "lqr"')
    # the GHJB's own keys are refused for an LQR (a key of another controller type)
    text = re.sub(r"(?m)^(basis_degrees|domain|tol|max_iter|quadrature|input_matrix) = .*$",
                  "", text)
    path = tmp_path / "stiff.toml"
    path.write_text(re.sub(r"(?m)^R = 1e-4.*$", "R = 1e-9", text))
    assert main(["check", str(path)]) == 0
    out, err = capsys.readouterr()
    line = next(x for x in out.splitlines() if x.startswith("ok  closed loop of the empty robot"))
    steps = re.search(r", (\d+) steps per 12 s run", line)[1]
    warned = [x for x in err.splitlines() if "stiff" in x]
    assert len(warned) == 1 and warned[0].startswith("warning: ")
    for part in ("fastest pole", f"takes {steps} steps", "times finer than dt_max", "larger"):
        assert part in warned[0], part
    assert main(["check", str(SCENARIOS / "planar_square.toml")]) == 0
    assert "stiff" not in capsys.readouterr().err


def test_run_missing_scenario(tmp_path, capsys):
    rc = main(["run", str(tmp_path / "nope.toml"), "--no-progress"])
    _, err = capsys.readouterr()
    assert rc == 2
    assert_one_error_line(err, ["not found", "nope.toml"])


def test_check_planar_scenario():
    """``dlcc check scenarios/planar_square.toml``: exit 0, one ok line per stage, no error."""
    proc = subprocess.run(
        [str(DLCC), "check", str(SCENARIOS / "planar_square.toml")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("scenario planar_square")
    ok = [line for line in lines if line.startswith("ok  ")]
    assert len(ok) >= 6, proc.stdout
    assert any("J_a square (5 x 5)" in line for line in ok)
    assert any("open-loop bound" in line for line in ok)
    assert "error" not in proc.stderr and "Traceback" not in proc.stderr


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """``python -m dlcc_pin.cli run`` on the planar scenario, LQR, 5 kg precision, searched from
    m_min = 34 kg (the coarse answer is 38 kg) on a 10 ms desired-motion grid: three or fewer
    simulations."""
    tmp = tmp_path_factory.mktemp("run")
    text = planar_text()
    text = replace_once(text, "motion_dt = 0.005", "motion_dt = 0.01\nm_min = 34.0")
    scenario = tmp / "planar_fast.toml"
    scenario.write_text(text)
    out = tmp / "out"
    cmd = [sys.executable, "-m", "dlcc_pin.cli", "run", str(scenario), "--out", str(out)]
    cmd += ["--controller", "lqr", "--precision", "5", "--no-figures", "--no-replay"]
    cmd += ["--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return out, proc


def test_run_writes_result_json(run_dir):
    out, proc = run_dir
    result = json.loads((out / "result.json").read_text())
    for key in (
        "dlcc_kg",
        "precision_kg",
        "open_loop_bound_kg",
        "limiting",
        "next_infeasible_kg",
        "simulations",
        "elapsed_s",
        "tracking_tolerance_m",
        "controller",
    ):
        assert key in result, key
    assert result["precision_kg"] == 5.0
    assert result["controller"]["name"] == "lqr"
    # the default mode: designed once before the search, for m_min (34 kg) as it is > 0
    assert result["controller"]["design"] == "designed_once"
    assert result["controller"]["payload_aware"] is False
    assert result["controller"]["design_payload_kg"] == 34.0
    assert "controller designed once for 34 kg, before the search" in proc.stdout
    assert result["tracking_tolerance_m"] == 0.01
    assert result["dlcc_kg"] >= 34.0
    assert (result["dlcc_kg"] - 34.0) / 5.0 == pytest.approx(round((result["dlcc_kg"] - 34.0) / 5))
    assert result["next_infeasible_kg"] == pytest.approx(result["dlcc_kg"] + 5.0)
    assert set(result["limiting"]) >= {"constraint", "joint", "time_s"}
    assert result["limiting"]["constraint"] in ("tracking", "torque", "diverged")
    assert 0 < result["limiting"]["time_s"] <= 12.0
    assert result["simulations"] == len(result["trials"]) >= 2
    assert result["elapsed_s"] > 0
    assert result["open_loop_bound_kg"] > 0
    assert "DLCC" in proc.stdout and "result.json" in proc.stdout


@pytest.mark.parametrize("name", ["full_load", "no_load"])
def test_run_writes_npz(run_dir, name):
    out, _ = run_dir
    result = json.loads((out / "result.json").read_text())
    with np.load(out / f"{name}.npz") as z:
        K = len(z["t"])
        assert z["t"][0] == 0.0 and z["t"][-1] == pytest.approx(12.0)  # completed runs
        assert np.allclose(np.diff(z["t"]), z["t"][1]) and z["t"][1] <= 0.0025 + 1e-12  # dt_max
        for key, width in [("q", 5), ("v", 5), ("q_des", 5), ("v_des", 5)]:
            assert z[key].shape == (K, width), key
        for key in ("tau", "tau_cmd", "tau_min", "tau_max"):
            assert z[key].shape == (K, 2), key
        for key in ("ee", "ee_des"):
            assert z[key].shape == (K, 3), key
        assert np.all(z["tau"] <= z["tau_max"] + 1e-9) and np.all(z["tau"] >= z["tau_min"] - 1e-9)
        expected = result["dlcc_kg"] if name == "full_load" else 34.0
        assert float(z["payload_kg"]) == pytest.approx(expected)
        assert list(z["joint_names"]) == ["joint1", "joint2"]


def test_import_is_light():
    """Importing the package (and its CLI / search modules) loads neither matplotlib nor
    meshcat: they are extras of the figures and the replay."""
    code = (
        "import sys, dlcc_pin\n"
        "a = sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'meshcat'))\n"
        "import dlcc_pin.cli, dlcc_pin.scenario, dlcc_pin.dlcc, dlcc_pin.report\n"
        "b = sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'meshcat'))\n"
        "print(len(a), len(b))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["0", "0"]


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert "dlcc_pin" in capsys.readouterr().out
