"""``[uncertainty]`` and the perturbed plants (dlcc_pin.uncertainty, RobotModel.with_payload's
offset), against hand computation and independent Pinocchio kinematics.

* the table: defaults, the forms of every key, the round trip through ``to_table``, and bad
  input naming the field;
* N = ceil(ln(delta) / ln(1 - epsilon)) (459 for 1 % / 1 %);
* perturbed links: the masses, centres of mass and rotational inertias of the scaled bodies
  computed by hand from the URDF's numbers, in the reduced and the full model, the nominal
  robot untouched, factors 1 bit for bit the nominal model;
* the payload offset: the gravity torque of a point mass at ``frame * c`` against J' m g from
  the frame Jacobian of that point, and the whole RNEA against J' m (a - g) with the point's
  classical acceleration (Pinocchio kinematics only, no inertia);
* motors scaled per joint, stall and no-load separately;
* the box: 2^k corners, samples inside it, the plant of a vector.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import ModelError, ScenarioError
from dlcc_pin.motor import MotorEnvelope
from dlcc_pin.robot import load_robot
from dlcc_pin.scenario import parse_scenario
from dlcc_pin.uncertainty import (
    UncertaintyBox,
    UncertaintySpec,
    epsilon_for,
    link_inertias,
    perturbed_motors,
    perturbed_robot,
    sample_count,
)

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "robots" / "planar_mobile_manipulator.urdf"
UR5_LOCKS = {"wrist_1_joint": -1.5707963267948966, "wrist_2_joint": -1.5707963267948966,
             "wrist_3_joint": 0.0}

MINIMAL = {
    "robot": {"urdf": "robot.urdf"},
    "task": {"axes": ["x", "y"], "trajectory": {"type": "straight_line"}},
    "dlcc": {"tolerance": 0.01},
}


def _spec(table: dict) -> UncertaintySpec:
    return parse_scenario({**MINIMAL, "uncertainty": table}).spec.uncertainty


@pytest.fixture(scope="module")
def planar():
    return load_robot(PLANAR, base="planar", ee_frame="ee", visuals=False)


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5", base="prismatic", ee_frame="tool0", locked_joints=UR5_LOCKS,
                      visuals=False)


# --- the table --------------------------------------------------------------------------------


def test_defaults_and_forms():
    assert parse_scenario(MINIMAL).spec.uncertainty is None
    s = _spec({})
    assert (s.mass, s.inertia, s.stall_torque, s.friction) == (0.0, 0.0, 0.0, 0.0)
    assert (s.epsilon, s.delta, s.seed, s.samples) == (0.01, 0.01, 0, 459)
    s = _spec({"mass": {"link1": 0.1}, "inertia": 0.05,
               "payload_offset": [[-0.01, 0.01], [0.0, 0.0], [0.0, 0.03]],
               "stall_torque": [0.1, 0.2], "no_load_speed": 0.1, "friction": 0.2,
               "epsilon": 0.05, "delta": 0.05, "seed": 7})
    assert dict(s.mass) == {"link1": 0.1} and s.stall_torque == (0.1, 0.2)
    assert s.payload_offset == ((-0.01, 0.01), (0.0, 0.0), (0.0, 0.03))
    assert s.samples == 59
    assert _spec({"payload_offset": 0.02}).payload_offset == ((-0.02, 0.02),) * 3
    assert _spec({"payload_offset": [0.01, 0.0, 0.02]}).payload_offset[2] == (-0.02, 0.02)


def test_round_trip_through_the_table():
    sc = parse_scenario({**MINIMAL, "uncertainty": {"mass": {"link1": 0.1}, "inertia": 0.05,
                                                     "payload_offset": 0.02, "seed": 3}})
    again = parse_scenario(sc.to_table())
    assert again.spec.uncertainty == sc.spec.uncertainty
    assert again.content_hash() == sc.content_hash()
    assert sc.content_hash() != parse_scenario(MINIMAL).content_hash()


@pytest.mark.parametrize(("table", "field", "words"), [
    ({"mass": 1.5}, "uncertainty.mass", "[0, 1)"),
    ({"mass": -0.1}, "uncertainty.mass", "[0, 1)"),
    ({"mass": "5 %"}, "uncertainty.mass", "must be a number"),
    ({"inertia": {"link1": 2.0}}, "uncertainty.inertia.link1", "[0, 1)"),
    ({"stall_torque": [0.1, True]}, "uncertainty.stall_torque", "must be a number"),
    ({"no_load_speed": []}, "uncertainty.no_load_speed", "empty"),
    ({"payload_offset": [0.01, 0.02]}, "uncertainty.payload_offset", "3 entries"),
    ({"payload_offset": [[0.02, 0.01], [0, 0], [0, 0]]}, "uncertainty.payload_offset",
     "above high"),
    ({"payload_offset": "big"}, "uncertainty.payload_offset", "half-width"),
    ({"epsilon": 1.0}, "uncertainty.epsilon", "(0, 1)"),
    ({"delta": 0.0}, "uncertainty.delta", "> 0"),
    ({"seed": 1.5}, "uncertainty.seed", "integer"),
    ({"friction": 1.0}, "uncertainty.friction", "[0, 1)"),
    ({"links": ["a", "a"]}, "uncertainty.links", "twice"),
    ({"links": ["a"], "mass": {"a": 0.1}}, "uncertainty.links", "table mass"),
    ({"masses": 0.1}, "uncertainty.masses", "unknown key"),
])
def test_bad_input_names_the_field(table, field, words):
    with pytest.raises(ScenarioError) as info:
        _spec(table)
    assert info.value.field == field
    assert words in str(info.value)


def test_sample_count():
    assert sample_count(0.01, 0.01) == 459
    assert sample_count(0.05, 0.05) == 59
    assert sample_count(0.1, 0.5) == math.ceil(math.log(0.5) / math.log(0.9))
    for n in (10, 459):
        eps = epsilon_for(n, 0.01)
        assert (1.0 - eps) ** n == pytest.approx(0.01, rel=1e-12)
    with pytest.raises(ScenarioError):
        sample_count(0.0, 0.01)


# --- perturbed links --------------------------------------------------------------------------


def test_links_split_the_bodies(planar, ur5):
    for robot in (planar, ur5):
        links = link_inertias(robot.model)
        for j in range(1, robot.model.njoints):
            total = sum((li.inertia for li in links.values() if li.joint == j), pin.Inertia.Zero())
            np.testing.assert_allclose(total.toDynamicParameters(),
                                       robot.model.inertias[j].toDynamicParameters(), atol=1e-12)
    assert set(link_inertias(planar.model)) == {"base_link", "link1", "link2", "wheel_left",
                                                "wheel_right"}
    assert {"forearm_link", "wrist_1_link", "wrist_3_link"} <= set(link_inertias(ur5.model))


def test_scaled_link_by_hand(planar):
    before = [pin.Inertia(i) for i in planar.model.inertias]
    r = perturbed_robot(planar, {"link1": 1.1}, {"link1": 0.9})
    # the URDF's link1: 5 kg, its centre of mass 0.25 m along x (robots/), the rotational
    # inertia about it 0.9 times the nominal one
    j1 = planar.model.getJointId("joint1")
    nom = planar.model.inertias[j1]
    got = r.model.inertias[j1]
    assert got.mass == pytest.approx(1.1 * 5.0, abs=1e-12)
    np.testing.assert_allclose(got.lever, [0.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(got.inertia, 0.9 * nom.inertia, atol=1e-12)
    # the other bodies and the nominal robot untouched
    j2 = planar.model.getJointId("joint2")
    np.testing.assert_array_equal(r.model.inertias[j2].toDynamicParameters(),
                                  planar.model.inertias[j2].toDynamicParameters())
    for a, b in zip(before, planar.model.inertias, strict=True):
        np.testing.assert_array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    assert r.model is not planar.model and r.payload_offset is None


def test_merged_and_locked_links_by_hand(ur5):
    """The UR5's elbow body holds the forearm and the three locked wrist links: scaling the
    forearm's mass by 1.1 moves the body's mass and centre of mass as the weighted sum says,
    in the reduced model, and only the forearm's joint in the full model."""
    links = link_inertias(ur5.model)
    r = perturbed_robot(ur5, {"forearm_link": 1.1})
    j = ur5.model.getJointId("elbow_joint")
    parts = [links[n].inertia for n in ("forearm_link", "wrist_1_link", "wrist_2_link",
                                       "wrist_3_link")]
    masses = np.array([1.1 * parts[0].mass] + [p.mass for p in parts[1:]])
    levers = np.array([p.lever for p in parts])
    got = r.model.inertias[j]
    assert got.mass == pytest.approx(masses.sum(), rel=1e-12)
    np.testing.assert_allclose(got.lever, masses @ levers / masses.sum(), atol=1e-12)
    assert got.mass == pytest.approx(ur5.model.inertias[j].mass + 0.1 * 2.275, rel=1e-9)
    jf = ur5.full_model.getJointId("elbow_joint")
    assert r.full_model.inertias[jf].mass == pytest.approx(1.1 * 2.275, rel=1e-12)
    for name in ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint"):
        k = ur5.full_model.getJointId(name)
        np.testing.assert_array_equal(r.full_model.inertias[k].toDynamicParameters(),
                                      ur5.full_model.inertias[k].toDynamicParameters())


def test_factors_one_are_the_nominal_model(ur5):
    r = perturbed_robot(ur5, {"forearm_link": 1.0}, {"upper_arm_link": 1.0})
    for a, b in zip(r.model.inertias, ur5.model.inertias, strict=True):
        np.testing.assert_array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    q = ur5.neutral() + 0.3
    np.testing.assert_array_equal(r.rnea(q, q, q), ur5.rnea(q, q, q))


def test_unknown_link_is_refused(planar):
    with pytest.raises(ScenarioError, match="unknown link 'nope'; links with mass: "):
        perturbed_robot(planar, {"nope": 1.1})


# --- the payload offset -----------------------------------------------------------------------


def _point_frame(robot, c):
    """A Pinocchio model with an operational frame at ``frame * c`` (kinematics only)."""
    model = robot.model.copy()
    ee = model.frames[robot.ee_frame_id]
    fid = model.addFrame(pin.Frame("payload_point", ee.parentJoint, ee.parentFrame,
                                   ee.placement * pin.SE3(np.eye(3), np.asarray(c)),
                                   pin.FrameType.OP_FRAME))
    return model, fid


def test_offset_gravity_against_the_point_jacobian():
    robot = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    m, c = 3.0, np.array([0.02, -0.01, 0.05])
    loaded = robot.with_payload(m, offset=c)
    model, fid = _point_frame(robot, c)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(-2.0, 2.0, robot.n)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        # the point's potential m g z: its generalized gravity is m g dz/dq
        expected = m * 9.81 * J[2]
        np.testing.assert_allclose(loaded.gravity(q) - robot.gravity(q), expected, atol=1e-10)


def test_offset_rnea_against_newton_on_the_point():
    robot = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    m, c = 2.0, np.array([0.0, 0.02, 0.02])
    loaded = robot.with_payload(m, offset=c)
    model, fid = _point_frame(robot, c)
    data = model.createData()
    rng = np.random.default_rng(1)
    q, v, a = (rng.uniform(-1.0, 1.0, robot.n) for _ in range(3))
    pin.forwardKinematics(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    expected = J.T @ (m * (acc - model.gravity.linear))  # a point mass: f = m (a - g)
    np.testing.assert_allclose(loaded.rnea(q, v, a) - robot.rnea(q, v, a), expected, atol=1e-9)


def test_offset_is_kept_and_the_default_is_unchanged(ur5):
    c = (0.01, 0.0, -0.02)
    a = ur5.with_payload(2.0, offset=c)
    b = a.with_payload(0.0).with_payload(2.0)
    np.testing.assert_array_equal(a.payload_offset, c)
    for x, y in zip(a.model.inertias, b.model.inertias, strict=True):
        np.testing.assert_array_equal(x.toDynamicParameters(), y.toDynamicParameters())
    # the locked joints' holding torques see the offset too
    q = ur5.neutral() + 0.2
    z = np.zeros_like(q)
    assert not np.allclose(a.locked_torques(q, z, z), ur5.with_payload(2.0).locked_torques(q, z, z))
    # no offset: the payload's inertia is the point mass at the frame's origin, as before
    plain = ur5.with_payload(2.0)
    assert plain.payload_offset is None
    frame = ur5.model.frames[ur5.ee_frame_id]
    point = frame.placement.act(pin.Inertia(2.0, np.zeros(3), np.zeros((3, 3))))
    j = frame.parentJoint
    np.testing.assert_array_equal(
        plain.model.inertias[j].toDynamicParameters(),
        (ur5.model.inertias[j] + point).toDynamicParameters())
    with pytest.raises(ModelError, match="payload offset"):
        ur5.with_payload(1.0, offset=(0.0, math.nan, 0.0))


# --- motors and the box -----------------------------------------------------------------------


def test_motors_scaled_per_joint():
    env = MotorEnvelope([10.0, 5.0], [3.0, 4.0], ("a", "b"), peak_torque=[12.0, np.inf])
    out = perturbed_motors(env, [1.1, 0.9], [0.95, 1.05])
    np.testing.assert_allclose(out.stall_torque, [11.0, 4.5])
    np.testing.assert_allclose(out.no_load_speed, [2.85, 4.2])
    np.testing.assert_allclose(out.peak_torque, [13.2, np.inf])
    np.testing.assert_array_equal(env.stall_torque, [10.0, 5.0])  # untouched
    lo, hi = out.limits(np.array([1.0, -1.0]))
    np.testing.assert_allclose(hi, [min(11.0 - 11.0 / 2.85, 13.2), 4.5 + 4.5 / 4.2])
    np.testing.assert_allclose(lo, [max(-11.0 - 11.0 / 2.85, -13.2), -4.5 + 4.5 / 4.2])


def test_box_corners_samples_and_plants(planar):
    spec = _spec({"mass": {"link1": 0.1, "link2": 0.05}, "stall_torque": [0.1, 0.0],
                  "payload_offset": [[0.0, 0.0], [-0.02, 0.02], [0.01, 0.01]]})
    box = UncertaintyBox.build(spec, planar, ("joint1", "joint2"))
    assert box.names == ("mass:link1", "mass:link2", "stall_torque:joint1", "payload_offset:y")
    corners = box.corners()
    assert corners.shape == (16, 4) and len({tuple(c) for c in corners}) == 16
    assert set(map(tuple, corners)) == {
        (a, b, s, y) for a in (0.9, 1.1) for b in (0.95, 1.05) for s in (0.9, 1.1)
        for y in (-0.02, 0.02)}
    xs = box.sample(200)
    assert np.all((xs >= box.low) & (xs <= box.high))
    np.testing.assert_array_equal(xs, box.sample(200))  # seeded
    p = box.plant([1.1, 0.95, 0.9, -0.01])
    assert p.mass == {"link1": 1.1, "link2": 0.95}
    assert p.stall_torque == (0.9, 1.0) and p.no_load_speed == (1.0, 1.0)
    assert p.offset == (0.0, -0.01, 0.01)  # z: the zero-width box's value
    with pytest.raises(ScenarioError, match="unknown link 'nope'") as info:
        UncertaintyBox.build(_spec({"mass": {"nope": 0.1}}), planar, ("joint1", "joint2"))
    assert info.value.field == "uncertainty.mass.nope"
    with pytest.raises(ScenarioError) as info:
        UncertaintyBox.build(_spec({"links": ["nope"], "mass": 0.1}), planar, ("joint1",))
    assert info.value.field == "uncertainty.links"
    with pytest.raises(ScenarioError, match="3 widths given for 2 joints") as info:
        UncertaintyBox.build(_spec({"stall_torque": [0.1, 0.1, 0.1]}), planar,
                             ("joint1", "joint2"))
    assert info.value.field == "uncertainty.stall_torque"
