"""The base's own drive (issue 19, item 3c): ``[base_drive]``, wheel torques of a differential
drive and a rail's force limit, checked at every step and in the open-loop bound.

Tolerances: the wheel-force split and the wheel speeds against an independent rigid-body
computation (numpy cross products) to 1e-9 (relative to the forces' size); the open-loop bound
against a direct inverse-dynamics pass at that payload to 1e-6 relative; the DLCC searches on
the shipped planar (LQR, payload-aware, precision 0.5 kg) and UR5-rail (LQR, 0.1 kg) scenarios.
"""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.actuators import (
    RAIL_DRIVE,
    WHEELS,
    BaseDrive,
    drive_summary,
    wheel_forces,
    wheel_speeds,
)
from dlcc_pin.dlcc import find_dlcc
from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import build_study, check_scenario, load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

#: the paper's planar base: wheels of 0.075 m, 0.342 m apart (robots/planar_mobile_manipulator)
GEOMETRY = {"wheel_radius": 0.075, "track_width": 0.342}
STRONG = {**GEOMETRY, "stall_torque": 5.0, "no_load_speed": 500.0, "gear_ratio": 20.0}
WEAK = {**GEOMETRY, "stall_torque": 0.2, "no_load_speed": 500.0, "gear_ratio": 20.0}


def _z(a, b):
    """z component of a x b for planar vectors (numpy's cross on 3-vectors)."""
    a3 = np.concatenate([a, np.zeros((len(a), 1))], axis=1)
    b3 = np.concatenate([b, np.zeros((len(b), 1))], axis=1)
    return np.cross(a3, b3)[:, 2]


# --- (a) the split, against an independent moment balance ---------------------------------------


def test_wheel_forces_against_a_direct_moment_balance():
    """Random headings, wheel forces, no-slip reactions and geometries: the resultant force and
    moment about F (cross products of the contact points from F with the forces) split back
    into the same wheel forces and reaction; and random base forces split into forces whose
    resultant is the base forces again."""
    rng = np.random.default_rng(7)
    K = 200
    th = rng.uniform(-np.pi, np.pi, K)
    L0, b = rng.uniform(-0.5, 0.8, K), rng.uniform(0.2, 0.8, K)
    h = np.column_stack([np.cos(th), np.sin(th)])
    n = np.column_stack([-np.sin(th), np.cos(th)])
    r_G = -L0[:, None] * h  # r_G - r_F = -L0 h
    r_left, r_right = r_G + 0.5 * b[:, None] * n, r_G - 0.5 * b[:, None] * n
    f_l, f_r, lat = rng.normal(0, 50, (3, K))
    F = f_l[:, None] * h + f_r[:, None] * h + lat[:, None] * n
    Mz = _z(r_left, f_l[:, None] * h) + _z(r_right, f_r[:, None] * h) + _z(r_G, lat[:, None] * n)
    got = wheel_forces(th, F[:, 0], F[:, 1], Mz, L0, b)
    for a, want in zip(got, (f_l, f_r, lat), strict=True):
        np.testing.assert_allclose(a, want, rtol=0, atol=1e-9 * 50)
    # the other way: any base forces are carried by exactly one split
    Fx, Fy, M = rng.normal(0, 80, (3, K))
    gl, gr, gl_at = wheel_forces(th, Fx, Fy, M, L0, b)
    force = (gl + gr)[:, None] * h + gl_at[:, None] * n
    moment = (_z(r_left, gl[:, None] * h) + _z(r_right, gr[:, None] * h)
              + _z(r_G, gl_at[:, None] * n))
    np.testing.assert_allclose(force, np.column_stack([Fx, Fy]), atol=1e-9 * 80)
    np.testing.assert_allclose(moment, M, atol=1e-9 * 80)
    # the sign: a positive (counter-clockwise) yaw moment alone pushes the right wheel forward
    fl, fr, _ = wheel_forces(0.0, 0.0, 0.0, 1.0, 0.4, 0.5)
    assert fr > 0 > fl and fr == pytest.approx(-fl)


def test_wheel_speeds_are_the_contact_points_rigid_body_velocities():
    """v_point = v_F + thetadot z x (r_point - r_F), its component along the heading over the
    radius; on the no-slip motion (G has no lateral velocity) and off it."""
    rng = np.random.default_rng(3)
    K = 100
    th, thd = rng.uniform(-np.pi, np.pi, K), rng.normal(0, 1.5, K)
    xd, yd = rng.normal(0, 1.0, (2, K))
    L0, b, radius = 0.4, 0.342, 0.075
    h = np.column_stack([np.cos(th), np.sin(th)])
    n = np.column_stack([-np.sin(th), np.cos(th)])
    v_F = np.column_stack([xd, yd])
    wl, wr = wheel_speeds(th, xd, yd, thd, b, radius)
    for r, w in ((-L0 * h + 0.5 * b * n, wl), (-L0 * h - 0.5 * b * n, wr)):
        v = v_F + thd[:, None] * np.column_stack([-r[:, 1], r[:, 0]])  # z x r
        np.testing.assert_allclose(np.sum(v * h, axis=1) / radius, w, atol=1e-12)


# --- scenarios -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planar(planar_scenario, planar_study):
    """The planar case with LQR, payload-aware (fast), and its desired motion."""
    sc = planar_scenario.with_overrides(controller="lqr", payload_aware=True)
    return sc, planar_study.motion


@pytest.fixture(scope="module")
def planar_free(planar):
    """The DLCC without [base_drive] (the base assumed strong enough)."""
    sc, motion = planar
    return find_dlcc(build_study(sc, motion=motion).problem, precision=0.5, progress=False)


def test_without_base_drive_check_says_the_base_is_assumed_strong(planar):
    sc, _ = planar
    report = check_scenario(sc)
    lines = [line for line in report.lines if "base drive" in line]
    assert len(lines) == 1 and "not given, the base is assumed strong enough" in lines[0]
    assert "[base_drive]" in lines[0]
    assert sc.spec.base_drive is None and "base_drive" not in sc.to_table()


def test_weak_wheel_motors_limit_the_payload_and_are_named(planar, planar_free, tmp_path):
    """(b) wheel motors of 0.2 N m x 20 (4 N m at the wheel, 25 rad/s): the DLCC (19.0 kg
    measured) falls below the 39.5 kg without the drive, limited by a named wheel; the
    open-loop bound (19.49 kg) names a wheel too and is exact: at that payload a direct
    inverse-dynamics pass along the desired motion, split on the wheels, touches the envelope
    (to 1e-6 of the stall torque)."""
    sc, motion = planar
    sc = sc.with_overrides(base_drive=WEAK)
    study = build_study(sc, motion=motion)
    lines = [line for line in check_scenario(sc).lines if "base drive" in line]
    assert [line.split(":")[0] for line in lines] == [f"ok  base drive {w}" for w in WHEELS]
    bound = study.problem.open_loop_bound()
    assert bound.joint in WHEELS and 10 < bound.mass_kg < 25
    # exactness: at bound.mass_kg, the worst wheel torque is at its limit (ratio 1)
    bd = study.problem.joint_motors.base_drive
    robot = study.empty.robot.with_payload(bound.mass_kg)
    t = bound.t
    q, qd, qdd = motion.sample(t)
    U = np.array([robot.rnea(a, b, c)[:3] for a, b, c in zip(q, qd, qdd, strict=True)])
    tau, rate, _ = bd.loads(q[:, :3], qd[:, :3], U)
    lo, hi = bd.envelope.limits(rate)
    over = np.max(np.maximum(tau - hi, lo - tau) / bd.envelope.stall_torque)
    assert abs(over) < 1e-6
    result = find_dlcc(study.problem, precision=0.5, progress=False)
    lim = result.limiting
    assert lim.constraint == "torque" and lim.joint in WHEELS, lim
    assert "wheel" in lim.detail
    assert result.dlcc_kg < planar_free.dlcc_kg - 1.0
    assert bound.mass_kg - 2.0 < result.dlcc_kg <= bound.mass_kg + 0.5
    run = result.full_load
    d = run.base_drive
    K = len(run.t)
    assert tuple(d["base_drive_names"]) == WHEELS
    assert d["base_drive_torques"].shape == d["base_drive_speeds"].shape == (K, 2)
    assert d["base_lateral_force"].shape == (K,)
    assert np.all(d["base_drive_torques"] <= d["base_drive_max"] + 1e-9)
    assert np.all(d["base_drive_torques"] >= d["base_drive_min"] - 1e-9)
    # what is recorded is the split of the recorded base forces
    iq = [run.coordinate_names.index(c) for c in ("x_f", "y_f", "theta0")]
    again = bd.loads(run.q[:, iq], run.v[:, iq], run.base_forces)
    np.testing.assert_allclose(again[0], d["base_drive_torques"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(again[2], d["base_lateral_force"], rtol=0, atol=1e-12)
    # in the run file and result.json's summary
    from dlcc_pin.report import save_run

    with np.load(save_run(run, tmp_path / "full_load.npz")) as f:
        for key in ("base_drive_torques", "base_drive_speeds", "base_drive_names",
                    "base_drive_min", "base_drive_max", "base_lateral_force"):
            assert key in f.files, key
        np.testing.assert_array_equal(f["base_drive_torques"], d["base_drive_torques"])
    summary = result.to_dict()["full_load"]["base_drive"]
    assert summary["names"] == list(WHEELS)
    worst = summary["largest_load_vs_limit"]
    assert worst["name"] in WHEELS and 0.9 < worst["ratio"] <= 1.0 + 1e-9
    assert summary["max_abs_lateral_force_N"] > 0
    assert drive_summary(run) == summary
    shipped = pickle.loads(pickle.dumps(run))  # to worker processes
    assert type(shipped) is type(run) and tuple(shipped.base_drive) == tuple(d)


def test_strong_wheels_leave_the_dlcc_unchanged(planar, planar_free):
    """(c) wheel motors of 5 N m x 20 (100 N m at the wheel): the same DLCC and limit."""
    sc, motion = planar
    study = build_study(sc.with_overrides(base_drive=STRONG), motion=motion)
    result = find_dlcc(study.problem, precision=0.5, progress=False)
    assert result.dlcc_kg == planar_free.dlcc_kg
    assert result.limiting.constraint == planar_free.limiting.constraint
    assert result.limiting.joint == planar_free.limiting.joint
    assert result.open_loop.mass_kg == pytest.approx(planar_free.open_loop.mass_kg, rel=1e-12)
    ratio = result.to_dict()["full_load"]["base_drive"]["largest_load_vs_limit"]["ratio"]
    assert ratio < 0.5
    assert "base_drive" not in planar_free.to_dict()["full_load"]


def test_per_wheel_motor_data_and_peak():
    drive = parse_scenario({
        **copy.deepcopy(MINIMAL),
        "redundancy": {"nonholonomic": "differential_drive", "L0": 0.4},
        "base_drive": {**WEAK, "peak_torque": 0.2, "wheel_right": {"stall_torque": 0.6}},
    }).spec.base_drive.build(0.4)
    env = drive.envelope
    assert env.names == WHEELS
    np.testing.assert_allclose(env.stall_torque, [4.0, 12.0])
    np.testing.assert_allclose(env.no_load_speed, [25.0, 25.0])
    np.testing.assert_allclose(env.peak_torque, [4.0, 4.0])
    assert isinstance(drive, BaseDrive) and drive.L0 == 0.4


# --- (d) spec errors -----------------------------------------------------------------------------

MINIMAL = {
    "robot": {"urdf": "robot.urdf"},
    "task": {"axes": ["x", "y"], "trajectory": {"type": "straight_line"}},
    "dlcc": {"tolerance": 0.01},
}
DIFF = {"redundancy": {"nonholonomic": "differential_drive", "L0": 0.4}}
RAIL = {"robot": {"urdf": "robot.urdf", "base": "prismatic"}}


@pytest.mark.parametrize(
    ("tables", "drive", "field", "words"),
    [
        (DIFF, {**WEAK, "wheel_radius": -0.1}, "base_drive.wheel_radius", "must be > 0 [m]"),
        (DIFF, {**WEAK, "track_width": 0.0}, "base_drive.track_width", "must be > 0 [m]"),
        (DIFF, GEOMETRY, "base_drive.stall_torque", "missing: the wheel motors' stall_torque"),
        (DIFF, {**GEOMETRY, "stall_torque": 1.0}, "base_drive.no_load_speed", "missing"),
        (DIFF, {**WEAK, "wheel_radius": None}, "base_drive.wheel_radius", "missing"),
        (DIFF, {**WEAK, "gear_ratio": "x"}, "base_drive.gear_ratio", "must be a number"),
        (DIFF, {**WEAK, "force_limit": 100.0}, "base_drive.force_limit", "is a rail's key"),
        (DIFF, {**WEAK, "wheel_left": {"stall": 1.0}}, "base_drive.wheel_left.stall",
         "unknown key"),
        (DIFF, {**WEAK, "wheel_left": {"peak_torque": -1.0}},
         "base_drive.wheel_left.peak_torque", "must be > 0"),
        (DIFF, {**WEAK, "typo": 1.0}, "base_drive.typo", "unknown key"),
        ({}, WEAK, "base_drive", "nonholonomic = 'differential_drive'"),
        (RAIL, {"force_limit": 100.0, "wheel_radius": 0.1}, "base_drive.wheel_radius",
         "is a differential drive's key"),
        (RAIL, {}, "base_drive.force_limit", "missing"),
        (RAIL, {"stall_force": 100.0}, "base_drive.no_load_speed", "needs both"),
        (RAIL, {"force_limit": -5.0}, "base_drive.force_limit", "must be > 0 [N]"),
        ({"robot": {"urdf": "robot.urdf", "base": "fixed"}}, {"force_limit": 1.0},
         "base_drive", "a fixed base has no drive"),
    ],
)
def test_bad_base_drive_keys_name_the_field(tables, drive, field, words):
    data = copy.deepcopy(MINIMAL)
    for table, entries in copy.deepcopy(tables).items():
        data.setdefault(table, {}).update(entries)
    data["base_drive"] = {k: v for k, v in copy.deepcopy(drive).items() if v is not None}
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert info.value.field == field, str(info.value)
    assert words in str(info.value)


def test_a_base_drive_table_reads_back_and_hashes():
    data = {**copy.deepcopy(MINIMAL), **copy.deepcopy(DIFF), "base_drive": {**WEAK,
            "wheel_left": {"gear_ratio": 10.0}}}
    sc = parse_scenario(data)
    again = parse_scenario(sc.to_table())
    assert again == sc and again.content_hash() == sc.content_hash()
    assert sc.content_hash() != parse_scenario({**data, "base_drive": STRONG}).content_hash()
    plain = {k: v for k, v in data.items() if k != "base_drive"}
    assert "base_drive" not in parse_scenario(plain).to_table()


# --- (e) a rail's force limit --------------------------------------------------------------------


@pytest.fixture(scope="module")
def rail():
    sc = load_scenario(SCENARIOS / "ur5_rail.toml").with_overrides(controller="lqr")
    study = build_study(sc)
    return sc, study.motion, find_dlcc(study.problem, precision=0.1, progress=False)


@pytest.mark.parametrize(
    "drive", [{"force_limit": 20.0}, {"stall_force": 25.0, "no_load_speed": 1.0}],
    ids=["force_limit", "force_speed_line"],
)
def test_a_rail_force_limit_limits_the_payload(rail, drive):
    """(e) the UR5 on its rail: the force on x_f reaches ~17 N at 5 kg; a 20 N drive (or a
    25 N / 1 m/s line) limits the payload below the 16.5 kg of the arm alone, the violation
    names the rail's drive, and the DLCC is within a grid step of the exact open-loop bound."""
    sc, motion, free = rail
    study = build_study(sc.with_overrides(base_drive=drive), motion=motion)
    lines = [line for line in check_scenario(sc.with_overrides(base_drive=drive)).lines
             if "base drive" in line]
    assert len(lines) == 1 and RAIL_DRIVE in lines[0]
    bound = study.problem.open_loop_bound()
    assert bound.joint == RAIL_DRIVE and bound.mass_kg < free.dlcc_kg
    result = find_dlcc(study.problem, precision=0.1, progress=False)
    assert result.limiting.constraint == "torque" and result.limiting.joint == RAIL_DRIVE
    assert result.dlcc_kg < free.dlcc_kg - 1.0
    assert abs(result.dlcc_kg - bound.mass_kg) <= 0.3
    d = result.full_load.base_drive
    assert tuple(d["base_drive_names"]) == (RAIL_DRIVE,) and "base_lateral_force" not in d
    np.testing.assert_array_equal(d["base_drive_torques"][:, 0], result.full_load.base_forces[:, 0])
    assert np.max(np.abs(d["base_drive_torques"])) <= 25.0 + 1e-9
    assert result.to_dict()["full_load"]["base_drive"]["unit"] == "N"


def test_a_rail_drive_on_a_planar_robot_is_refused(planar):
    """A BaseDrive whose kind does not fit the robot's base (built by hand, past the spec)."""
    from dlcc_pin.actuators import JointMotors
    from dlcc_pin.errors import ModelError

    sc, motion = planar
    study = build_study(sc, motion=motion)
    with pytest.raises(ModelError, match="a rail drive needs a prismatic base"):
        JointMotors.build(study.robot, study.empty.redundant, base_drive=BaseDrive.rail(10.0))
