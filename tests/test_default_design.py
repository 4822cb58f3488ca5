# ruff: noqa: E501  (the TOML text below keeps one entry a line, as a user writes it)
"""The GHJB designs on any robot with its defaults (issue 20): weights scaled by Bryson's rule
(dlcc_pin.weights), the default box, converged quadrature, no stiff loop.

References: Bryson's rule written out here from the scenario's numbers (the tolerance over the
task Jacobian's columns, computed with Pinocchio's frame Jacobian independently of
dlcc_pin.weights; the URDF motors); the RK4 step choice of the simulator (StiffLoopWarning's
own rule) for stiffness; the quadrature check (tests/test_ghjb.py) for the integrals. Robots:
every shipped scenario with its Q, R and box removed, in every design mode of the search; the
docs' recipes (TIAGo, UR10 with a pose task, the 7-joint URDF) as written; and the SO-101 hobby
arm of example-robot-data, which no other test uses.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import QuadratureWarning, StiffLoopWarning
from dlcc_pin.robot import load_robot
from dlcc_pin.scenario import build_study, check_scenario, load_scenario
from dlcc_pin.simulate import step_choice
from dlcc_pin.weights import MAX_POSITION_SCALE

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.user_scenarios import KINOVA
except ImportError:  # plain `pytest`: tests/ itself is on sys.path
    from reference.user_scenarios import KINOVA

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
DEFAULTS = {"Q": None, "R": None, "domain": None}
MODES = {
    "once": {},
    "identified": {"controller.design": "identified"},
    "payload_aware": {"payload_aware": True},
}


def _design(study, payload: float):
    """The controller of the search's mode at ``payload`` [kg] and its RK4 step choice, with
    the package's warnings raised as errors."""
    plant = study.empty.with_robot(study.empty.robot.with_payload(payload))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffLoopWarning)
        warnings.simplefilter("error", QuadratureWarning)
        ctrl = study.problem.controller_for(plant)
        step = step_choice(plant, ctrl, study.problem.options)
    return ctrl, step


CASES = [(name, mode) for name in ("planar_square", "ur5_rail", "puma_track",
                                   "panda_diff_drive") for mode in MODES]
# 18 states: "identified" designs the same feedback as "once" (its feed-forward differs)
CASES += [("panda_whole_arm", "once"), ("panda_whole_arm", "payload_aware")]


@pytest.mark.parametrize(("name", "mode"), CASES)
def test_every_shipped_scenario_designs_with_the_defaults(name, mode):
    sc = load_scenario(SCENARIOS / f"{name}.toml").with_overrides(**DEFAULTS, **MODES[mode])
    study = build_study(sc)
    bound = study.problem.open_loop_bound().mass_kg
    payload = 0.5 * bound if mode == "payload_aware" else 0.0
    ctrl, step = _design(study, payload)
    d = ctrl.describe()
    assert d["weights"]["source"] == "scaled"
    assert all(c["converged"] for c in d["quadrature_check"])
    assert not step.stiff and step.fastest_pole <= d["weights"]["pole_cap_per_s"] * 4


def test_bryson_weights_are_the_tolerance_over_the_jacobian_the_speeds_and_torques():
    """ur5_rail: Q_q = 1 / e^2 with e = alpha / max_t |dX/dq_i| (Pinocchio's frame Jacobian
    at 16 samples of the desired motion, computed here), Q_v = 1 / w_nl^2, R = 1 / tau^2."""
    sc = load_scenario(SCENARIOS / "ur5_rail.toml").with_overrides(**DEFAULTS)
    study = build_study(sc)
    w = study.problem.controller_for(study.empty).weights
    robot, motion = study.robot, study.motion
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("tool0")
    cols = [model.joints[model.getJointId(n)].idx_v for n in study.empty.nonredundant]
    norms = np.zeros(3)
    for t in np.linspace(motion.t[0], motion.t[-1], 16):
        q = motion.sample(t)[0]
        qp = robot.to_pinocchio(q)[0]
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
        norms = np.maximum(norms, np.linalg.norm(J, axis=0))
    e = np.minimum(0.005 / norms, MAX_POSITION_SCALE)
    np.testing.assert_allclose(np.diag(w.Q)[:3], 1.0 / e**2, rtol=1e-9)
    np.testing.assert_allclose(np.diag(w.Q)[3:], 1.0 / 3.15**2, rtol=1e-12)  # URDF velocity
    np.testing.assert_allclose(np.diag(w.R), 1.0 / 150.0**2, rtol=1e-12)  # URDF effort
    assert w.softened == 1.0 and w.fastest_pole < w.pole_cap


def test_explicit_weights_are_kept_and_a_stiff_default_is_softened():
    """Q and R given: used as given (no scaling, no cap). A motor far too strong for its link
    (1e4 N m on the UR5) makes Bryson's loop stiff: R is raised until the fastest pole is
    under the cap, and said so."""
    given = build_study(load_scenario(SCENARIOS / "planar_square.toml"))
    ctrl = given.problem.controller_for(given.empty)
    assert ctrl.weights is None and "weights" not in ctrl.describe()
    np.testing.assert_allclose(ctrl.R, 1e-4 * np.eye(2))
    strong = load_scenario(SCENARIOS / "ur5_rail.toml").with_overrides(
        **DEFAULTS, stall_torque=[1e4] * 3, no_load_speed=[3.15] * 3)
    study = build_study(strong)
    ctrl, step = _design(study, 0.0)
    w = ctrl.weights
    assert w.softened > 1.0 and w.fastest_pole <= w.pole_cap
    assert "R raised" in w.summary() and not step.stiff


DOC = ROOT / "docs" / "scenario.md"
RECIPES = re.findall(r"```toml recipe\n(.*?)```", DOC.read_text(), flags=re.S)


@pytest.mark.parametrize("index", range(len(RECIPES)))
def test_the_docs_recipes_design_with_the_defaults(index, tmp_path):
    arm7 = (ROOT / "tests" / "data" / "arm7.urdf").as_posix()
    text = RECIPES[index].replace('"../tests/data/arm7.urdf"', f'"{arm7}"')
    assert not re.search(r"^(Q|R|domain) =", text, flags=re.M), "a recipe still hand-tunes"
    path = tmp_path / "recipe.toml"
    path.write_text(text)
    sc = load_scenario(path).with_overrides(**{"dlcc.motion_dt": 0.02})
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffLoopWarning)
        warnings.simplefilter("error", QuadratureWarning)
        report = check_scenario(sc)
    assert report.ok, report.error
    text = "\n".join(report.lines)
    assert "controller ghjb designed" in text and "weights scaled by Bryson's rule" in text
    assert "quadrature converged" in text


SO101 = """
[robot]
urdf = "so101"
base = "fixed"
ee_frame = "gripper_frame_link"
free_joints = ["shoulder_pan", "shoulder_lift", "elbow_flex"]
initial_configuration = {{ shoulder_pan = 0.0, shoulder_lift = -0.8, elbow_flex = 0.9, wrist_flex = 0.7 }}
[task]
axes = ["x", "y", "z"]
[task.trajectory]
type = "straight_line"
start = {start}
end = {end}
duration = 1.5
time_law = "quintic"
[motors]                      # the STS3215 servo: about 2.9 N m stall, 0.222 s / 60 deg
stall_torque = [2.9, 2.9, 2.9]
no_load_speed = [4.7, 4.7, 4.7]
[dlcc]
tolerance = 0.003
precision = 0.02
m_max = 2.0
motion_dt = 0.01
"""


def test_a_hobby_arm_designs_and_carries_a_payload_with_the_defaults(tmp_path):
    """The SO-101 (example-robot-data, 0.6 kg of arm; its URDF's 10 N m / 10 rad/s on every
    joint are placeholders, so the servos' datasheet values are given): with fixed weights its
    GHJB loop had a 6.6e4 1/s pole; with the scaled defaults the design converges, the loop is
    not stiff, and the search finds a payload below the hold bound."""
    robot = load_robot("so101", base="fixed", ee_frame="gripper_frame_link", visuals=False)
    q = np.zeros(robot.n)
    for name, v in (("shoulder_lift", -0.8), ("elbow_flex", 0.9), ("wrist_flex", 0.7)):
        q[robot.index(name)] = v
    start = robot.frame_position(q)
    end = start + np.array([0.03, 0.02, 0.02])
    text = SO101.format(start=[round(float(v), 6) for v in start],
                        end=[round(float(v), 6) for v in end])
    path = tmp_path / "so101.toml"
    path.write_text(text)
    study = build_study(load_scenario(path).with_overrides(
        **{"scenario.name": "so101", "task.start_tolerance": 1e-5}))
    ctrl, step = _design(study, 0.0)
    assert not step.stiff and ctrl.weights.source == "scaled"
    assert ctrl.describe()["quadrature_check"][0]["converged"]
    result = study.search(progress=False)
    hold = study.problem.hold_bound()
    assert 0.0 < result.dlcc_kg <= hold.mass_kg


def test_auto_is_the_same_as_leaving_the_weights_out():
    sc = load_scenario(SCENARIOS / "ur5_rail.toml")
    a = build_study(sc.with_overrides(Q="auto", R="auto"))
    b = build_study(sc.with_overrides(Q=None, R=None))
    wa = a.problem.controller_for(a.empty).weights
    wb = b.problem.controller_for(b.empty).weights
    np.testing.assert_array_equal(wa.Q, wb.Q)
    np.testing.assert_array_equal(wa.R, wb.R)
    assert sc.spec.controller.Q is None  # ur5_rail ships the defaults




@pytest.mark.parametrize("mode", ["once", "payload_aware"])  # identified: the once design
def test_a_kinova_pose_task_designs_with_the_defaults(tmp_path, mode):
    """The Kinova arm of example-robot-data, all six joints on a 6-D pose task (12 states, 18
    with integral action): its light wrists made fixed weights a stiff loop (128 680 RK4 steps
    a run); with the scaled defaults every design mode designs, converged, and is not stiff."""
    path = tmp_path / "kinova.toml"
    path.write_text(KINOVA.format(j3=1.3, start="[-0.21673, -0.16429, 0.53845]",
                                  end="[-0.25, -0.1, 0.5]", turn=[0.0, 0.0, 0.3]))
    sc = load_scenario(path).with_overrides(controller="ghjb", **MODES[mode])
    study = build_study(sc)
    payload = 0.5 * study.problem.open_loop_bound().mass_kg if mode == "payload_aware" else 0.0
    ctrl, step = _design(study, payload)
    assert ctrl.domain.shape == (18, 2) and ctrl.weights.source == "scaled"
    assert all(c["converged"] for c in ctrl.describe()["quadrature_check"])
    assert not step.stiff


def test_the_xarm7_pose_task_of_issue_20_designs_with_the_defaults():
    """The xArm7 (example-robot-data) with all seven joints on a 6-D pose task: the default
    GHJB failed on it ("V^(8) negative on average"). With the scaled defaults it designs on 18
    states, converged, not stiff, once its URDF's damping (a simulator's tuning value: a
    1.4e4 1/s pole, tests/test_friction.py) is set aside."""
    path = ROOT / "tests" / "data" / "xarm7_pose.toml"
    study = build_study(load_scenario(path).with_overrides(**{"motors.friction": "none"}))
    ctrl, step = _design(study, 0.0)
    assert ctrl.domain.shape == (18, 2) and ctrl.weights.source == "scaled"
    assert all(c["converged"] for c in ctrl.describe()["quadrature_check"])
    assert not step.stiff
