"""Robust DLCC (dlcc_pin.robust, ``dlcc robust``) on a hand-written one-joint arm and the
planar case.

The one-joint arm (``ONE_JOINT``: a 2 kg link turning about world y, its centre of mass 0.25 m
out, the payload frame 0.5 m out; a locked rail below it so that the model has the two
coordinates the constraint layer needs) has torques written by hand:

    tau = a m_l (-g l_c cos q) + (a m_l l_c^2 + b I_yy) qdd
          + m [-g ((L + c_x) cos q + c_z sin q) + ((L + c_x)^2 + c_z^2) qdd]

(a, b the link's mass and inertia factors, c the payload's offset in the hand's frame), and
its motor's envelope tau_s s (-1 - qdot / (w omega), 1 - qdot / (w omega)). The tests:

* the closed-form worst vertex of the open-loop bound against the hand formula's bound at
  every one of the 2^6 corners (brute force), and on the planar case (coupled joints) against
  the package's exact open-loop bound at every corner of a 4-parameter box;
* the robust figure of the one-joint arm against the worst corner computed by hand (its DLCC
  there is the hold / open-loop bound at t = 0, on the payload grid);
* a zero-width box gives exactly the nominal DLCC, plant by plant;
* the robust figures are at most the nominal one; the plants share the nominal controller;
* ``dlcc robust``: the files, and bad input as one ``error:`` line with exit status 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.cli import main
from dlcc_pin.dlcc import open_loop_bound
from dlcc_pin.robust import (
    RobustOptions,
    json_content,
    open_loop_corners,
    plant_problem,
    robust_dlcc,
    write_robust,
)
from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.uncertainty import UncertaintyBox, build_plant

ROOT = Path(__file__).resolve().parents[1]

ONE_JOINT = """<?xml version="1.0"?>
<robot name="one_joint">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="4" lower="-3" upper="3"/>
  </joint>
  <link name="arm">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="arm"/>
    <child link="ee"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
"""
M_LINK, L_COM, I_YY, L_EE, G = 2.0, 0.25, 0.04, 0.5, 9.81
STALL, NO_LOAD = 30.0, 4.0

SCENARIO = f"""
[robot]
urdf = "one_joint.urdf"
base = "prismatic"
ee_frame = "ee"
initial_configuration = {{ j1 = 0.3 }}

[task]
axes = ["z"]
[task.trajectory]
type = "straight_line"
start = [{-L_EE * math.sin(0.3)!r}]
end = [{-L_EE * math.sin(0.7)!r}]
duration = 1.0

[redundancy]
lock = {{ x_f = 0.0 }}

[motors]
stall_torque = [{STALL}]
no_load_speed = [{NO_LOAD}]

[controller]
type = "lqr"

[dlcc]
tolerance = 0.005
precision = 0.01
m_max = 20.0
"""

BOX = """
[uncertainty]
mass = 0.05
inertia = 0.05
stall_torque = 0.1
no_load_speed = 0.1
payload_offset = [[-0.02, 0.02], [0.0, 0.0], [-0.02, 0.02]]
"""


@pytest.fixture(scope="module")
def arm_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("one_joint")
    (d / "one_joint.urdf").write_text(ONE_JOINT)
    (d / "arm.toml").write_text(SCENARIO + BOX)
    (d / "arm_zero.toml").write_text(SCENARIO + "\n[uncertainty]\nseed = 1\n")
    (d / "arm_bad.toml").write_text(SCENARIO + "\n[uncertainty]\nmass = 2.0\n")
    (d / "arm_none.toml").write_text(SCENARIO)
    return d


@pytest.fixture(scope="module")
def arm(arm_dir):
    sc = load_scenario(arm_dir / "arm.toml")
    study = build_study(sc)
    box = UncertaintyBox.build(sc.spec.uncertainty, study.robot, study.empty.nonredundant)
    return study, box


@pytest.fixture(scope="module")
def arm_result(arm_dir):
    return robust_dlcc(arm_dir / "arm.toml",
                       options=RobustOptions(samples=12, adversarial_evaluations=15,
                                             progress=False))


def _hand_bound(study, plant) -> tuple[float, float]:
    """The one-joint arm's open-loop bound [kg] at plant ``plant`` from the hand formula,
    over the open-loop bound's samples (every grid time from both sides), and its hold bound
    (the start and end poses at rest)."""
    t = open_loop_bound(study.empty, study.motors).t
    q, qd, qdd = (x[:, 1] for x in study.empty.motion.sample(t))
    a, b = plant.mass.get("arm", 1.0), plant.inertia.get("arm", 1.0)
    s, w = plant.stall_torque[0], plant.no_load_speed[0]
    cx, _, cz = plant.offset
    r = L_EE + cx

    def bound(q, qd, qdd):
        link = a * M_LINK * (-G * L_COM * np.cos(q)) + (a * M_LINK * L_COM**2 + b * I_YY) * qdd
        per_kg = -G * (r * np.cos(q) + cz * np.sin(q)) + (r**2 + cz**2) * qdd
        hi = s * STALL * (1.0 - qd / (w * NO_LOAD))
        lo = s * STALL * (-1.0 - qd / (w * NO_LOAD))
        with np.errstate(divide="ignore"):
            up = np.where(per_kg > 0, (hi - link) / per_kg, (lo - link) / per_kg)
        return float(up.min())

    ends = np.array([q[0], q[-1]])
    return bound(q, qd, qdd), bound(ends, 0.0 * ends, 0.0 * ends)


def test_open_loop_corners_against_the_hand_formula(arm):
    study, box = arm
    assert box.size == 6
    corners = box.corners()
    hand = [_hand_bound(study, box.plant(x))[0] for x in corners]
    ol = open_loop_corners(study.problem, box)
    assert ol.bound_kg == pytest.approx(min(hand), rel=1e-9)
    worst = ol.worst()
    assert _hand_bound(study, box.plant(worst.x))[0] == pytest.approx(min(hand), rel=1e-9)
    assert worst.x in {tuple(c) for c in corners}
    # the nominal plant of the hand formula is the package's nominal open-loop bound
    nominal = _hand_bound(study, box.plant(box.nominal))[0]
    assert nominal == pytest.approx(study.problem.open_loop_bound().mass_kg, rel=1e-9)


def test_open_loop_corners_brute_force_on_the_planar_case():
    """Two coupled joints: the closed form's per-joint worst vertex against the package's
    exact open-loop bound (q_nr motors) at all 16 corners."""
    sc = load_scenario(ROOT / "scenarios" / "planar_square.toml").with_overrides(
        uncertainty={"mass": {"link1": 0.1, "link2": 0.1}, "stall_torque": [0.1, 0.0],
                     "no_load_speed": [0.0, 0.2]})
    study = build_study(sc)
    box = UncertaintyBox.build(sc.spec.uncertainty, study.robot, study.empty.nonredundant)
    assert box.size == 4
    brute = []
    for x in box.corners():
        robot, motors = build_plant(study.robot, study.motors, box.plant(x))
        brute.append(open_loop_bound(study.empty.with_robot(robot), motors).mass_kg)
    ol = open_loop_corners(study.problem, box)
    assert ol.bound_kg == pytest.approx(min(brute), rel=1e-9)
    assert ol.bound_kg < study.problem.open_loop_bound().mass_kg


def test_robust_figure_against_the_corners_by_hand(arm, arm_result):
    """The one-joint arm is limited at rest at its start pose: at its worst corner its DLCC is
    the hand formula's hold bound there on the 0.01 kg grid, and nothing found is above it."""
    study, box = arm
    r = arm_result
    hold = min(_hand_bound(study, box.plant(x))[1] for x in box.corners())
    expected = math.floor(hold / 0.01 + 1e-9) * 0.01
    worst_corner = min(c.outcome.dlcc_kg for c in r.corners)
    assert worst_corner == pytest.approx(expected, abs=1e-9)
    assert r.worst_found.outcome.dlcc_kg <= expected + 1e-9
    assert r.open_loop.bound_kg == pytest.approx(
        min(_hand_bound(study, box.plant(x))[0] for x in box.corners()), rel=1e-9)


def test_robust_figures_at_most_nominal(arm_result):
    r = arm_result
    nominal = r.nominal.dlcc_kg
    assert r.worst_found.outcome.dlcc_kg <= nominal
    assert r.sampled_kg is not None and r.sampled_kg <= nominal
    assert r.open_loop.bound_kg <= r.nominal.open_loop.mass_kg
    assert len(r.samples) == 12 and r.epsilon == pytest.approx(1 - 0.01 ** (1 / 12))
    assert r.worst.outcome.dlcc_kg == min(
        p.outcome.dlcc_kg for p in [*r.corners, r.adversarial_plant, *r.samples])
    assert r.adversarial.evaluations <= 15
    content = json.loads(json.dumps(json_content(r)))
    assert content["sampled"]["samples"] == 12 and content["nominal"]["dlcc_kg"] == nominal


def test_zero_width_box_is_the_nominal(arm_dir):
    r = robust_dlcc(arm_dir / "arm_zero.toml",
                    options=RobustOptions(samples=3, adversarial_evaluations=5, progress=False))
    assert r.box.size == 0 and r.adversarial is None
    assert [p.outcome.dlcc_kg for p in [*r.corners, *r.samples]] == [r.nominal.dlcc_kg] * 4
    assert r.sampled_kg == r.nominal.dlcc_kg
    assert r.open_loop.bound_kg == r.nominal.open_loop.mass_kg


def test_plants_share_the_nominal_controller(arm):
    study, box = arm
    problem = plant_problem(study.problem, box.plant(box.high))
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(1.0))
    assert problem.controller_for(plant) is study.problem.controller_for(study.empty)
    assert problem.motors.stall_torque[0] == pytest.approx(1.1 * STALL)
    assert problem.empty.robot.payload_offset is not None
    assert study.robot.payload_offset is None  # the nominal robot untouched


def test_write_robust_files(arm_result, tmp_path):
    paths = write_robust(arm_result, tmp_path / "out", replay=False)
    assert set(paths) == {"result.json", "robust.md", "plants.csv", "histogram.png"}
    data = json.loads(paths["result.json"].read_text())
    assert set(data["files"]) == {"robust.md", "plants.csv", "histogram.png"}
    assert data["worst_found"]["note"].endswith("not a guarantee")
    assert "P(a plant drawn the same way fails) <= " in data["sampled"]["guarantee"]
    assert data["worst_plant"]["parameters"]["stall_torque_factor"]
    assert len(paths["plants.csv"].read_text().splitlines()) == 1 + 12 + len(
        arm_result.corners) + 1


def test_cli_robust(arm_dir, tmp_path, capsys):
    out = tmp_path / "rob"
    code = main(["robust", str(arm_dir / "arm.toml"), "--out", str(out), "--samples", "3",
                 "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "**sampled** (N = 3" in text and "nominal" in text
    assert {"result.json", "robust.md", "plants.csv", "histogram.png"} <= {
        p.name for p in out.iterdir()}


@pytest.mark.parametrize(("args", "words"), [
    (["arm_none.toml"], "[uncertainty] the scenario has no [uncertainty] table"),
    (["arm_bad.toml"], "[uncertainty.mass] must be in [0, 1)"),
    (["arm.toml", "--samples", "0"], "--samples must be an integer >= 1"),
    (["nothere.toml"], "scenario file not found"),
])
def test_cli_robust_bad_input_is_one_line(arm_dir, tmp_path, capsys, args, words):
    first = args[0] if args[0] == "nothere.toml" else str(arm_dir / args[0])
    code = main(["robust", first, *args[1:], "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    assert not (tmp_path / "o").exists()

