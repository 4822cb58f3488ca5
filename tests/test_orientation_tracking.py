"""The closed loop checks the orientation rows of a task (``[dlcc] orientation_tolerance``).

Acceptance found a wrong answer: the tracking tolerance (Eq. 31) saw only the position rows, so a
Kinova orientation-only task got 'DLCC 12.70 kg' above its open-loop bound (4.77 kg) with its
wrists saturated on 99 % of the steps. References independent of the simulation's recorder:
scipy's ``Rotation`` for the angle of hand-built rotations; forward kinematics of the URDF read
again with Pinocchio and the quintic geodesic written out with scipy for the Kinova runs; the sum
of the joint angles (the hand's pitch) for a planar arm whose joints all turn about y.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import tomllib
from scipy.spatial.transform import Rotation

from dlcc_pin.errors import ParameterError, ScenarioError
from dlcc_pin.orientation import (
    DEFAULT_ORIENTATION_TOLERANCE,
    check_orientation_tolerance,
    orientation_angle,
)
from dlcc_pin.scenario import Scenario, build_study
from tests.reference.small_urdf import user_arm3_text
from tests.reference.user_scenarios import kinova_wrists_text


def _scenario(text: str, folder: Path | None = None) -> Scenario:
    return Scenario.from_table(tomllib.loads(text), source="test.toml", base_dir=folder)


# --- the angle itself ------------------------------------------------------------------------


@pytest.mark.parametrize("theta", [1e-7, 0.004, 0.3, 2.0, 3.1])
def test_the_orientation_angle_of_hand_built_rotations_is_scipys(theta):
    rng = np.random.default_rng(int(theta * 1000))
    R_d = Rotation.random(random_state=rng)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    w = theta * axis  # world-frame error: R = exp(w) R_d, so log3(R R_d') = w
    R = Rotation.from_rotvec(w) * R_d
    got = orientation_angle(R.as_matrix(), R_d.as_matrix())
    assert got == pytest.approx(theta, rel=1e-9, abs=1e-12)
    assert got == pytest.approx((R_d.inv() * R).magnitude(), rel=1e-9, abs=1e-12)
    # only some rows: the length of those components of the world rotation vector
    for rows in ([2], [0, 2], [1]):
        want = float(np.linalg.norm(w[rows]))
        assert orientation_angle(R.as_matrix(), R_d.as_matrix(), rows) == pytest.approx(
            want, rel=1e-9, abs=1e-12
        )


@pytest.mark.parametrize("bad", [0.0, -0.01, math.nan, math.inf, 3.2, True, "0.01"])
def test_a_bad_orientation_tolerance_is_refused(bad):
    with pytest.raises(ParameterError, match="orientation_tolerance"):
        check_orientation_tolerance(bad)


@pytest.mark.parametrize("bad", ["0.0", "-1.0", "nan", "inf", "3.5", '"small"', "true"])
def test_the_scenario_key_is_validated(bad):
    text = PLANAR_POSE.format(urdf="arm3.urdf", extra=f"orientation_tolerance = {bad}")
    with pytest.raises(ScenarioError, match=r"\[dlcc.orientation_tolerance\]"):
        _scenario(text)


def test_the_default_is_used_when_the_key_is_absent():
    sc = _scenario(PLANAR_POSE.format(urdf="arm3.urdf", extra=""))
    assert sc.spec.dlcc.orientation_tolerance is None  # hashes of older files unchanged
    assert sc.spec.dlcc.orientation_tolerance_rad == DEFAULT_ORIENTATION_TOLERANCE == 0.01
    sc = _scenario(PLANAR_POSE.format(urdf="arm3.urdf", extra="orientation_tolerance = 0.02"))
    assert sc.spec.dlcc.orientation_tolerance_rad == 0.02
    assert sc.with_overrides(orientation_tolerance=0.03).spec.dlcc.orientation_tolerance == 0.03


# --- a planar pose task (x, z, ry) whose weak wrist twists under load -----------------------

ARM3_URDF = user_arm3_text(elbow=40, wrist=0.5)  # a weak wrist

PLANAR_POSE = """
[robot]
urdf = "{urdf}"
base = "fixed"
ee_frame = "tool"
initial_configuration = {{ shoulder = -0.3, elbow = 0.6, wrist = -0.3 }}
[task]
axes = ["x", "z", "ry"]
[task.trajectory]
type = "straight_line"
start = [0.62544, 0.31478]
end = [0.60, 0.34]
duration = 0.5
[task.orientation]
start = "initial"
turn = [0.0, 0.1, 0.0]
[controller]
type = "computed_torque"
payload_aware = true
[dlcc]
tolerance = 0.005
motion_dt = 0.01
{extra}
"""


@pytest.fixture(scope="module")
def planar_pose(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arm3")
    (folder / "arm3.urdf").write_text(ARM3_URDF)
    return build_study(_scenario(PLANAR_POSE.format(urdf="arm3.urdf", extra=""), folder))


def test_a_pose_task_whose_weak_wrist_twists_under_load_is_infeasible(planar_pose):
    problem = planar_pose.problem
    light = problem.simulate(0.0)
    assert light.feasible and light.margins["orientation"] < 1.0
    # 0.5 kg at the tool: the wrist must hold 0.49 + 0.05 (hand) N m > its 0.5 N m stall torque
    heavy = problem.simulate(0.5)
    v = heavy.violation
    assert v is not None and v.constraint == "orientation", v
    assert v.limit == 0.01 and v.value > 0.01 and v.joint == "wrist"
    assert "orientation (wrist) at t = " in str(v) and " rad vs limit 0.01 rad" in str(v)
    # the hand is still on its path when it has turned too far: without the orientation rows'
    # check this step would have passed
    assert heavy.tracking_error[-1] < problem.tolerance
    assert heavy.margins["orientation"] > 1.0 > heavy.margins["tracking"]
    # independent reference: every joint turns about y, so the hand's pitch is the sum of the
    # joint angles and the error about y is the difference of the sums
    for run in (light, heavy):
        want = np.abs(run.q.sum(axis=1) - run.q_des.sum(axis=1))
        np.testing.assert_allclose(run.orientation_error, want, atol=1e-9)
        assert run.orientation_tolerance_rad == 0.01
        assert "orientation_error" in run.arrays()


def test_a_position_only_run_records_no_orientation(planar_study):
    run = planar_study.problem.simulate(1.0)
    assert run.orientation_error is None and "orientation" not in run.margins
    assert "orientation_error" not in run.arrays() and math.isnan(run.max_orientation_error)


# --- acceptance's Kinova wrists on an orientation-only task -----------------------------------

KINOVA_WRISTS = kinova_wrists_text(
    duration=0.5, turn=(0.05, 0.0, 0.075), R=0.01, dlcc="precision = 0.05\nm_max = 6.0\n"
)


def test_an_orientation_only_task_is_limited_by_its_orientation(tmp_path):
    """(Shorter and with softer gains than acceptance's 2 s case, for the test's time; the 2 s
    case itself went from 'DLCC 12.70 kg' to 0.47 kg, limited by orientation, see
    docs/results.md.)"""
    study = build_study(_scenario(KINOVA_WRISTS))
    result = study.search(progress=False)
    hold = study.problem.hold_bound()
    assert result.limiting is not None and result.limiting.constraint == "orientation"
    # (with integral action, the default, it carries more than the open-loop bound: its wrist
    # motors saturate and the tolerance absorbs the lag; never more than they hold at rest)
    assert 0.0 < result.dlcc_kg and (not hold.bounded or result.dlcc_kg <= hold.mass_kg)
    d = result.to_dict()
    assert d["orientation_tolerance_rad"] == 0.01
    assert d["full_load"]["max_orientation_error_rad"] <= 0.01
    # the recorded angle against forward kinematics of the URDF read again and the quintic
    # geodesic R_d(t) = R_0 exp(s(t/T) u), u = rotvec(Rpy(turn)), written out with scipy
    model = pin.buildModelFromUrdf(str(study.robot.source))
    data = model.createData()
    fid = model.getFrameId("j2s6s200_end_effector")
    names = list(study.robot.coordinate_names)
    q_init = {"j2s6s200_joint_1": 0.0, "j2s6s200_joint_2": 2.9, "j2s6s200_joint_3": 1.3}

    def rotation(q):
        values = dict(q_init, **dict(zip(names, q, strict=True)))
        q_pin = []
        for joint, name in zip(model.joints[1:], model.names[1:], strict=True):
            angle = values[name]
            q_pin += [np.cos(angle), np.sin(angle)] if joint.nq == 2 else [angle]
        pin.framesForwardKinematics(model, data, np.array(q_pin))
        return Rotation.from_matrix(data.oMf[fid].rotation)

    R0 = rotation(study.motion.q[0])
    u = Rotation.from_euler("xyz", [0.05, 0.0, 0.075]).as_rotvec()
    for run in (result.full_load, result.limiting_run):
        for k in np.linspace(0, len(run.t) - 1, 7).astype(int):
            tau = min(run.t[k] / 0.5, 1.0)
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            R_d = R0 * Rotation.from_rotvec(s * u)
            want = (R_d.inv() * rotation(run.q[k])).magnitude()
            assert run.orientation_error[k] == pytest.approx(want, abs=1e-9)
    assert result.limiting_run.orientation_error[-1] > 0.01
