"""What a run file and result.json hold for an independent audit (issue 19, item 6).

References: Pinocchio's RNEA on the recorded (q, v, a) for the accelerations (the applied torques
on the non-redundant rows, the desired accelerations on the redundant ones), the recorded rates'
increments for the same accelerations integrated (RK4 steps), forward kinematics for the task
frame's rotation, the task's orientation trajectory for its desired one, the motors' own lines for
the redundant and locked joints' envelopes, and hashlib on the URDF file for its digest.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.cli import main
from dlcc_pin.report import jsonable
from dlcc_pin.scenario import build_study, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _audited(name: str, payload: float, **overrides):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    sc = sc.with_overrides(**overrides) if overrides else sc
    study = build_study(sc)
    run = study.problem.audited(study.problem.simulate(payload, stop_on_violation=False))
    plant = study.empty.with_robot(study.empty.robot.with_payload(payload))
    return study, plant, run


def _rnea_rows(plant, run) -> np.ndarray:
    """U = M a + C + G at every recorded sample, from Pinocchio's RNEA alone."""
    robot = plant.robot
    out = []
    for q, v, a in zip(run.q, run.v, run.audit["a"], strict=True):
        qp, vp = robot.to_pinocchio(q, v)
        ap = robot.acceleration_to_pinocchio(q, v, a)
        out.append(robot._torque_from_pinocchio(q, pin.rnea(robot.model, robot.data, qp, vp, ap)))
    return np.array(out)


@pytest.fixture(scope="module")
def ur5_run():
    return _audited("ur5_rail", 3.0, controller="lqr")


def test_accelerations_give_the_applied_torques_through_rnea(ur5_run):
    _, plant, run = ur5_run
    a = run.audit["a"]
    assert a.shape == run.q.shape and np.all(np.isfinite(a))
    U = _rnea_rows(plant, run)
    scale = np.abs(run.tau).max()
    np.testing.assert_allclose(U[:, plant.idx_nr], run.tau, atol=1e-9 * scale)
    qdd_d = plant.motion.sample(run.t)[2]
    np.testing.assert_allclose(a[:, plant.idx_r], qdd_d[:, plant.idx_r], atol=1e-12)


def test_accelerations_integrate_to_the_recorded_rates(ur5_run):
    # trapezoidal rule between samples: O(dt^2) against the RK4 increments
    _, plant, run = ur5_run
    a, v, t = run.audit["a"][:, plant.idx_nr], run.v[:, plant.idx_nr], run.t
    dv = np.diff(v, axis=0)
    trap = 0.5 * (a[1:] + a[:-1]) * np.diff(t)[:, None]
    assert np.abs(dv - trap).max() <= 1e-3 * max(np.abs(dv).max(), 1e-12) + 1e-7


def test_locked_joint_envelopes_are_their_motors_at_rest(ur5_run):
    study, _, run = ur5_run
    jm = study.problem.joint_motors
    names = list(run.audit["locked_motor_names"])
    assert names == list(jm.locked.names) and names  # the UR5's wrist is locked
    lo, hi = run.audit["locked_joint_min"], run.audit["locked_joint_max"]
    cap = np.minimum(jm.locked.stall_torque, jm.locked.peak_torque)
    np.testing.assert_allclose(hi, np.broadcast_to(cap, hi.shape))
    np.testing.assert_allclose(lo, -hi)


def test_a_pose_task_records_the_actual_and_desired_rotations():
    study, plant, run = _audited("panda_whole_arm", 1.0, controller="lqr")
    R, R_des = run.audit["R"], run.audit["R_des"]
    assert R.shape == R_des.shape == (len(run.t), 3, 3)
    k = len(run.t) // 2
    fk = plant.robot.frame_placement(run.q[k], study.task.frame).rotation
    np.testing.assert_allclose(R[k], fk)
    target = study.task.orientation.evaluate(np.array([run.t[k]]))[0][0]
    np.testing.assert_allclose(R_des[k], target)
    angle = [np.linalg.norm(pin.log3(Rd.T @ Ra)) for Rd, Ra in zip(R_des, R, strict=True)]
    np.testing.assert_allclose(angle, run.orientation_error, atol=1e-9)
    # the redundant joint path (panda_joint3) has its motor's envelope at its recorded rate
    jm = study.problem.joint_motors
    names = list(run.audit["redundant_motor_names"])
    assert names == ["panda_joint3"]
    rate = run.v[:, plant.robot.index("panda_joint3")][:, None]
    lo, hi = jm.redundant.limits(rate)
    np.testing.assert_allclose(run.audit["redundant_joint_max"], hi)
    np.testing.assert_allclose(run.audit["redundant_joint_min"], lo)


def test_dlcc_run_records_the_audit_data(tmp_path):
    out = tmp_path / "o"
    scenario = ROOT / "scenarios" / "planar_square.toml"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures", "--no-replay",
                 "--no-progress"]) == 0
    with np.load(out / "full_load.npz") as z:
        assert z["a"].shape == z["q"].shape
    d = json.loads((out / "result.json").read_text())
    model = d["model"]
    urdf = Path(model["urdf"])
    assert urdf.name == "planar_mobile_manipulator.urdf"
    assert model["urdf_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    assert model["gravity_m_s2"] == [0.0, 0.0, -9.81]
    assert model["payload"] == {"frame": "ee", "parent_joint": "joint2",
                                "offset_m": [0.0, 0.0, 0.0], "frame_in_parent_m": [0.5, 0.0, 0.0]}
    # the paper's motor data as used (Eq. 32 uncapped: its [motors] give no peak)
    assert model["motors"]["non_redundant"]["joint1"] == {"stall": 34.67, "no_load_speed": 5.37,
                                                          "peak": "inf"}
    assert model["scenario"]["redundancy"]["L0"] == 0.4
    assert model["locked_joints"] == {} and model["mount"] is None


def test_result_json_records_locked_values_and_urdf_peaks(tmp_path):
    study = build_study(load_scenario(ROOT / "scenarios" / "ur5_rail.toml"))
    model = study.provenance()
    assert model["locked_joints"] == pytest.approx(
        {"wrist_1_joint": -np.pi / 2, "wrist_2_joint": -np.pi / 2, "wrist_3_joint": 0.0}
    )
    locked = model["motors"]["locked"]
    eff = study.robot.full_model.effortLimit
    jid = study.robot.full_model.getJointId("wrist_1_joint")
    assert locked["wrist_1_joint"]["peak"] == pytest.approx(
        eff[study.robot.full_model.joints[jid].idx_v])
    assert model["urdf_sha256"] is not None and len(model["urdf_sha256"]) == 64
    json.dumps(jsonable(model), allow_nan=False)  # what result.json writes
