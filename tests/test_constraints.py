"""The constraint layer (paper Eq. 3-8) and the desired motion, against independent references.

References, none of them derived from dlcc_pin.constraints or dlcc_pin.motion:

- planar case: the closed-form two-link inverse kinematics of
  :func:`dlcc_pin.paper_paths.planar_joint_trajectory` (heading from its own integration of the
  no-slip ODE, analytic rates and accelerations), and Eq. 35 written out by hand below;
- Puma: the Denavit-Hartenberg product of ``tests/reference/puma_dh.py``;
- Jacobians and drifts: central finite differences of forward kinematics, in the paper's
  coordinates and on Pinocchio's configuration manifold (``pin.integrate``);
- the no-slip row: the lateral velocity of the wheel axle midpoint G, the midpoint of the two
  wheel frames of the URDF, differentiated numerically, and the local form vy - L0 wz.

Tolerances (absolute) are stated with each test. Finite differences: central, step h; the
truncation error is ~h^2 |third derivative| and the round-off ~1e-16 |value| / h.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.constraints import ConstraintSet, CoordinatePath, FrameTask, NoSlip
from dlcc_pin.errors import ConstraintError, SingularJacobianError, UnreachableTargetError
from dlcc_pin.motion import solve_desired_motion
from dlcc_pin.robot import load_robot
from dlcc_pin.trajectory import StraightLine
from tests.reference import paper_paths as pp

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference import puma_dh
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference import puma_dh

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
L0, L1, L2 = pp.PLANAR_L0, pp.PLANAR_L1, pp.PLANAR_L2
RESIDUAL_TOL = 1e-9  # [m, rad, m/s]: constraints along the desired motion (Newton tol 1e-12)
#: times of the planar square's corners [s]: the cubic per-side time law has acceleration jumps
#: there (a rest-to-rest cubic starts and ends with a non-zero acceleration)
CORNERS = np.array([0.0, 3.0, 6.0, 9.0, 12.0])


# --- fixtures ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def planar_robot():
    return load_robot(ROBOTS / "planar_mobile_manipulator.urdf", base="planar", visuals=False)


@pytest.fixture(scope="module")
def puma_robot():
    return load_robot(ROBOTS / "puma_linear_track.urdf", base="fixed", visuals=False)


@pytest.fixture(scope="module")
def planar_paths():
    """The scenario's default planar paths (cw, cubic per side, quintic base legs)."""
    return pp.planar_square_case()


@pytest.fixture(scope="module")
def planar_reference(planar_study, planar_paths):
    """Closed-form IK of the planar case on the desired motion's grid."""
    ee, base = planar_paths
    return pp.planar_joint_trajectory(ee, base, planar_study.motion.t)


@pytest.fixture(scope="module")
def puma_case():
    """Reachable Puma variant: constraint set, its paths and the desired motion (dt 0.01 s)."""
    robot = load_robot(ROBOTS / "puma_linear_track.urdf", base="fixed", visuals=False)
    ee, base = pp.puma_case_reachable()
    cset = ConstraintSet(robot, [FrameTask(ee, ("x", "y", "z")), CoordinatePath(["track"], base)])
    q0 = np.array([0.0, 0.0, -math.pi / 2, math.pi / 2])  # forearm-horizontal elbow posture
    motion = solve_desired_motion(cset, q0, ee.duration, 0.01)
    return robot, cset, ee, base, motion


@pytest.fixture(scope="module")
def curved_case(planar_robot):
    """A planar motion whose heading changes: F drives diagonally from heading 0 (the no-slip
    constraint turns the base), the end-effector keeps a fixed world offset from F."""
    base = StraightLine((0.0, 0.0), (1.0, 0.6), 4.0, "quintic")
    ee = StraightLine((0.6, 0.2), (1.6, 0.8), 4.0, "quintic")
    cset = ConstraintSet(
        planar_robot,
        [FrameTask(ee, ("x", "y")), CoordinatePath(["x_f", "y_f"], base), NoSlip(L0)],
    )
    th1, th2 = pp.two_link_ik(np.array([0.6, 0.2]))
    motion = solve_desired_motion(cset, np.array([0.0, 0.0, 0.0, th1, th2]), 4.0, 0.01)
    return cset, ee, base, motion


def planar_states(seed: int, n: int = 8):
    rng = np.random.default_rng(seed)
    lo = np.array([-2.0, -2.0, -math.pi, -3 * math.pi, -math.pi])
    q = rng.uniform(lo, -lo, size=(n, 5))
    qdot = rng.uniform(-3.0, 3.0, size=(n, 5))
    return list(zip(q, qdot, strict=True))


def puma_states(seed: int, n: int = 8):
    rng = np.random.default_rng(seed)
    lo = np.array([-0.5, -math.pi, -math.pi, -math.pi])
    q = rng.uniform(lo, -lo, size=(n, 4))
    qdot = rng.uniform(-3.0, 3.0, size=(n, 4))
    return list(zip(q, qdot, strict=True))


def eq35(q):
    """End-effector position, Jacobian and acceleration bias of paper Eq. 35, by hand."""
    x, y, th0, th1, th2 = q
    a1, a2 = th0 + th1, th0 + th1 + th2
    p = np.array(
        [x + L1 * math.cos(a1) + L2 * math.cos(a2), y + L1 * math.sin(a1) + L2 * math.sin(a2)]
    )
    s1, c1, s2, c2 = math.sin(a1), math.cos(a1), math.sin(a2), math.cos(a2)
    J = np.array(
        [
            [1.0, 0.0, -L1 * s1 - L2 * s2, -L1 * s1 - L2 * s2, -L2 * s2],
            [0.0, 1.0, L1 * c1 + L2 * c2, L1 * c1 + L2 * c2, L2 * c2],
        ]
    )
    return p, J


def eq35_bias(q, qdot):
    """Jdot qdot of Eq. 35: -L1 e(a1) a1'^2 - L2 e(a2) a2'^2."""
    a1, a2 = q[2] + q[3], q[2] + q[3] + q[4]
    w1, w2 = qdot[2] + qdot[3], qdot[2] + qdot[3] + qdot[4]
    return (
        -L1 * np.array([math.cos(a1), math.sin(a1)]) * w1**2
        - L2 * np.array([math.cos(a2), math.sin(a2)]) * w2**2
    )


# --- desired motion: planar case -------------------------------------------------------------


def test_planar_motion_satisfies_constraints(planar_study, planar_paths):
    """Every sample of the desired motion satisfies the task (Eq. 35 by hand), the base path, the
    no-slip row (Eq. 36 by hand) and the velocity rows, to 1e-9 [m, rad, m/s]."""
    m = planar_study.motion
    ee, base = planar_paths
    pe, ve, _ = ee.evaluate(m.t)
    pb, vb, _ = base.evaluate(m.t)
    task = np.array([eq35(q)[0] for q in m.q])
    assert np.max(np.abs(task - pe)) < RESIDUAL_TOL
    assert np.max(np.abs(m.q[:, :2] - pb)) < RESIDUAL_TOL
    th, qd = m.q[:, 2], m.qdot
    noslip = qd[:, 0] * np.sin(th) - qd[:, 1] * np.cos(th) + L0 * qd[:, 2]
    assert np.max(np.abs(noslip)) < RESIDUAL_TOL
    vel = np.array([eq35(q)[1] @ v for q, v in zip(m.q, qd, strict=True)])
    assert np.max(np.abs(vel - ve)) < RESIDUAL_TOL
    assert np.max(np.abs(qd[:, :2] - vb)) < RESIDUAL_TOL
    # what the motion reports about itself agrees
    r = m.max_residuals()
    assert r["holonomic"] < RESIDUAL_TOL
    assert r["nonholonomic"] < RESIDUAL_TOL
    assert r["velocity"] < RESIDUAL_TOL
    np.testing.assert_allclose(m.ee[:, :2], task, rtol=0, atol=1e-12)


def test_planar_motion_matches_closed_form_ik(planar_study, planar_reference):
    """q_d equals the closed-form IK to 1e-8 rad [m]; qdot_d to 1e-8 /s; qddot_d to 1e-7 /s^2
    (the reference is analytic; the motion is Newton-projected to 1e-12)."""
    m, ref = planar_study.motion, planar_reference
    np.testing.assert_allclose(m.q, ref.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(m.qdot, ref.dq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(m.qddot, ref.ddq, rtol=0, atol=1e-7)
    # the motion really moves: theta1 winds once around, theta2 swings
    assert np.ptp(m.q[:, 3]) > 5.0
    assert np.ptp(m.q[:, 4]) > 1.0


def test_curved_base_heading_and_no_slip(curved_case, planar_robot):
    """A base that turns: theta0 from the integrated no-slip ODE (reference: solve_ivp on
    L0 theta0' = y' cos - x' sin) to 1e-8 rad, the arm from the closed-form IK to 1e-8 rad, and
    |J_c qdot| < 1e-9 m/s at every grid sample (rates solved from J_a) and < 1e-8 m/s between
    samples (quintic Hermite, h = 0.01 s: rate error ~ h^5 |q^(6)|)."""
    cset, ee, base, m = curved_case
    ref = pp.planar_joint_trajectory(ee, base, m.t)
    assert np.ptp(ref.q[:, 2]) > 0.3  # the heading really changes
    np.testing.assert_allclose(m.q, ref.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(m.qdot, ref.dq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(m.qddot, ref.ddq, rtol=0, atol=1e-6)
    noslip = cset.constraints[2]
    res = [abs(noslip.residual(planar_robot, q, v)) for q, v in zip(m.q, m.qdot, strict=True)]
    assert max(res) < RESIDUAL_TOL
    ts = np.random.default_rng(3).uniform(0.0, 4.0, 50)
    q, qd, _ = m.sample(ts)
    res = [abs(noslip.residual(planar_robot, a, b)) for a, b in zip(q, qd, strict=True)]
    assert max(res) < 1e-8


# --- desired motion: Puma -------------------------------------------------------------------


def test_puma_motion_satisfies_constraints(puma_case):
    """Reachable Puma: the DH forward kinematics of q_d hits the target to 1e-9 m, the track
    follows the base path to 1e-12 m; velocities and accelerations of the DH end-effector,
    differentiated numerically along (qdot_d, qddot_d), equal the target's: 1e-7 m/s (h = 1e-5)
    and 1e-5 m/s^2 (second difference, h = 1e-4: round-off 1e-16 / h^2 ~ 1e-8)."""
    _, _, ee, base, m = puma_case
    pe, ve, ae = ee.evaluate(m.t)
    pb, vb, ab = base.evaluate(m.t)

    def fk(q):
        return puma_dh.ee_position(q[0], q[1:])

    pos = np.array([fk(q) for q in m.q])
    assert np.max(np.abs(pos - pe)) < RESIDUAL_TOL
    np.testing.assert_allclose(m.q[:, 0], pb[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.qdot[:, 0], vb[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.qddot[:, 0], ab[:, 0], rtol=0, atol=1e-12)
    h = 1e-5
    vel = np.array(
        [(fk(q + h * v) - fk(q - h * v)) / (2 * h) for q, v in zip(m.q, m.qdot, strict=True)]
    )
    assert np.max(np.abs(vel - ve)) < 1e-7
    h = 1e-4
    acc = np.array(
        [
            (fk(q + h * v + 0.5 * h * h * a) - 2 * fk(q) + fk(q - h * v + 0.5 * h * h * a)) / h**2
            for q, v, a in zip(m.q, m.qdot, m.qddot, strict=True)
        ]
    )
    assert np.max(np.abs(acc - ae)) < 1e-5
    r = m.max_residuals()
    assert r["holonomic"] < RESIDUAL_TOL and r["velocity"] < RESIDUAL_TOL
    assert r["nonholonomic"] == 0.0  # no nonholonomic row on the Puma


# --- NoSlip -----------------------------------------------------------------------------------


def _axle_midpoint(robot, q):
    return 0.5 * (robot.frame_position(q, "wheel_left") + robot.frame_position(q, "wheel_right"))


@pytest.mark.parametrize("k", range(8))
def test_no_slip_row_against_local_form_and_axle_velocity(planar_robot, k):
    """J_c qdot = -(vy - L0 wz) with Pinocchio's local rates (1e-12 m/s), and = minus the lateral
    velocity of the axle midpoint G (wheel frames of the URDF), G' by central differences
    (h = 1e-6: 1e-8 m/s)."""
    q, qdot = planar_states(10)[k]
    c = NoSlip(L0)
    v_pin = planar_robot.velocity_to_pinocchio(q, qdot)
    jc = c.jacobian(planar_robot, q)
    assert jc.shape == (1, 5)
    assert c.residual(planar_robot, q, qdot) == pytest.approx(
        -(v_pin[1] - L0 * v_pin[2]), abs=1e-12
    )
    h = 1e-6
    g_dot = (
        _axle_midpoint(planar_robot, q + h * qdot) - _axle_midpoint(planar_robot, q - h * qdot)
    ) / (2 * h)
    lateral = -math.sin(q[2]) * g_dot[0] + math.cos(q[2]) * g_dot[1]
    assert float(jc[0] @ qdot) == pytest.approx(-lateral, abs=1e-8)
    # it touches the base coordinates only
    assert np.all(jc[0, 3:] == 0.0)


def test_no_slip_row_is_zero_for_rolling_and_not_for_sliding(planar_robot):
    """Driving along the heading while G stays on its wheel line: zero; sliding sideways: not."""
    c = NoSlip(L0)
    q = np.array([0.3, -0.2, 0.7, 0.1, 0.5])
    th = q[2]
    rolling = np.array([math.cos(th), math.sin(th), 0.0, 0.4, -0.2])
    assert abs(c.residual(planar_robot, q, rolling)) < 1e-15
    # pivoting about G: F moves sideways at L0 * w while the base turns at w
    w = 0.8
    pivot = np.array([-math.sin(th) * L0 * w, math.cos(th) * L0 * w, w, 0.0, 0.0])
    assert abs(c.residual(planar_robot, q, pivot)) < 1e-15
    sliding = np.array([-math.sin(th), math.cos(th), 0.0, 0.0, 0.0])
    assert abs(c.residual(planar_robot, q, sliding)) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("k", range(8))
def test_no_slip_drift_against_finite_differences(planar_robot, k):
    """Jdot_c qdot = d/dt [J_c(q + t qdot)] qdot at t = 0, central differences h = 1e-6: 1e-8."""
    q, qdot = planar_states(11)[k]
    c = NoSlip(L0)
    h = 1e-6
    fd = (
        (c.jacobian(planar_robot, q + h * qdot) - c.jacobian(planar_robot, q - h * qdot))
        @ qdot
        / (2 * h)
    )
    np.testing.assert_allclose(c.drift(planar_robot, q, qdot), fd, rtol=0, atol=1e-8)


# --- FrameTask --------------------------------------------------------------------------------


def _fd_jacobian(fun, q, h=1e-6):
    cols = []
    for i in range(len(q)):
        e = np.zeros(len(q))
        e[i] = h
        cols.append((fun(q + e) - fun(q - e)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("k", range(6))
def test_planar_task_jacobian_and_drift(planar_robot, k):
    """Planar task rows: J against Eq. 35 by hand (1e-12) and against finite differences of
    frame_position in paper coordinates (h = 1e-6: 1e-8); Jdot qdot against Eq. 35 by hand
    (1e-12) and against d/dt(J(q + t qdot) qdot) (h = 1e-6: 1e-7)."""
    q, qdot = planar_states(12)[k]
    task = FrameTask(StraightLine((0.0, 0.0), (1.0, 0.0), 1.0), ("x", "y"))
    J = task.jacobian(planar_robot, q)
    np.testing.assert_allclose(task.value(planar_robot, q), eq35(q)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, eq35(q)[1], rtol=0, atol=1e-12)
    fd = _fd_jacobian(lambda x: planar_robot.frame_position(x)[:2], q)
    np.testing.assert_allclose(J, fd, rtol=0, atol=1e-8)
    drift = task.drift(planar_robot, q, qdot)
    np.testing.assert_allclose(drift, eq35_bias(q, qdot), rtol=0, atol=1e-12)
    h = 1e-6
    fd_drift = (
        (task.jacobian(planar_robot, q + h * qdot) - task.jacobian(planar_robot, q - h * qdot))
        @ qdot
        / (2 * h)
    )
    np.testing.assert_allclose(drift, fd_drift, rtol=0, atol=1e-7)


@pytest.mark.parametrize("robot_name", ["planar", "puma"])
def test_task_jacobian_on_the_manifold(planar_robot, puma_robot, robot_name):
    """J in paper coordinates times T(q)^-1 = T(q)' is the Jacobian in Pinocchio's tangent space:
    compared with central differences of the raw frame position along pin.integrate(q_pin,
    +-h e_i) (h = 1e-6: 1e-8 m). The Puma's world z row is included."""
    robot = planar_robot if robot_name == "planar" else puma_robot
    states = planar_states(13, 4) if robot_name == "planar" else puma_states(13, 4)
    axes = ("x", "y") if robot_name == "planar" else ("x", "y", "z")
    rows = [0, 1] if robot_name == "planar" else [0, 1, 2]
    task = FrameTask(StraightLine(np.zeros(len(axes)), np.ones(len(axes)), 1.0), axes)
    model = robot.model
    data = model.createData()
    fid = model.getFrameId("ee")

    def pos(q_pin):
        pin.framesForwardKinematics(model, data, q_pin)
        return data.oMf[fid].translation[rows].copy()

    h = 1e-6
    for q, _ in states:
        q_pin, _ = robot.to_pinocchio(q)
        fd = []
        for i in range(model.nv):
            e = np.zeros(model.nv)
            e[i] = h
            fd.append(
                (pos(pin.integrate(model, q_pin, e)) - pos(pin.integrate(model, q_pin, -e)))
                / (2 * h)
            )
        J_tangent = task.jacobian(robot, q) @ robot.velocity_map(q).T
        np.testing.assert_allclose(J_tangent, np.column_stack(fd), rtol=0, atol=1e-8)


@pytest.mark.parametrize("k", range(6))
def test_puma_task_jacobian_and_drift(puma_robot, k):
    """Puma: J against finite differences of the DH forward kinematics (h = 1e-6: 1e-8) and
    Jdot qdot against the second difference of the DH position along a straight line in q,
    (p(q + h qdot) - 2 p(q) + p(q - h qdot)) / h^2 (h = 1e-4: 1e-6 m/s^2)."""
    q, qdot = puma_states(14)[k]
    task = FrameTask(StraightLine((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 1.0), ("x", "y", "z"))

    def fk(x):
        return puma_dh.ee_position(x[0], x[1:])

    np.testing.assert_allclose(task.value(puma_robot, q), fk(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(task.jacobian(puma_robot, q), _fd_jacobian(fk, q), rtol=0, atol=1e-8)
    h = 1e-4
    fd = (fk(q + h * qdot) - 2 * fk(q) + fk(q - h * qdot)) / h**2
    np.testing.assert_allclose(task.drift(puma_robot, q, qdot), fd, rtol=0, atol=1e-6)


def test_task_rows_select_axes(puma_robot):
    """A task on (z, x) returns those world rows, in that order."""
    q = np.array([0.1, 0.3, -0.4, 0.9])
    full = FrameTask(StraightLine((0.0,) * 3, (1.0,) * 3, 1.0), ("x", "y", "z"))
    zx = FrameTask(StraightLine((0.0, 0.0), (1.0, 1.0), 1.0), ("z", "x"))
    np.testing.assert_array_equal(zx.jacobian(puma_robot, q), full.jacobian(puma_robot, q)[[2, 0]])
    np.testing.assert_array_equal(zx.value(puma_robot, q), full.value(puma_robot, q)[[2, 0]])


# --- ConstraintSet: square system and errors ----------------------------------------------------


def test_constraint_set_solves_eq7_eq8(curved_case):
    """velocities / accelerations of the set at a grid sample equal the motion's, which equal the
    closed-form reference (checked above); J_a is the stack of the rows."""
    cset, _, _, m = curved_case
    k = 137
    q, t = m.q[k], float(m.t[k])
    np.testing.assert_allclose(cset.velocities(q, t), m.qdot[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cset.accelerations(q, m.qdot[k], t), m.qddot[k], rtol=0, atol=1e-10)
    J = cset.jacobian(q)
    assert J.shape == (5, 5)
    np.testing.assert_array_equal(J[2:4], np.eye(5)[:2])  # the base-path rows
    assert cset.row_owner == ["task", "task", "base_path", "base_path", "no_slip"]


def test_non_square_stack_lists_dimensions(planar_robot):
    """Task (2) + no-slip (1) on n_s = 5: ConstraintError naming each block's size and n_s."""
    task = FrameTask(StraightLine((0.0, 0.0), (1.0, 0.0), 1.0), ("x", "y"))
    with pytest.raises(ConstraintError) as info:
        ConstraintSet(planar_robot, [task, NoSlip(L0)])
    msg = str(info.value)
    assert "task: 2" in msg and "no_slip: 1" in msg
    assert "3 equations" in msg and "n_s = 5" in msg
    assert "x_f" in msg and "joint2" in msg
    assert isinstance(info.value, ValueError)


def test_duplicate_names_and_bad_constraints(planar_robot):
    task = FrameTask(StraightLine((0.0, 0.0), (1.0, 0.0), 1.0), ("x", "y"))
    a = CoordinatePath(["x_f"], values=[0.0], name="lock")
    b = CoordinatePath(["y_f"], values=[0.0], name="lock")
    with pytest.raises(ConstraintError, match="distinct"):
        ConstraintSet(planar_robot, [task, a, b, NoSlip(L0)])
    with pytest.raises(ConstraintError, match="x, y, z"):
        FrameTask(StraightLine((0.0, 0.0), (1.0, 0.0), 1.0), ("x", "w"))
    with pytest.raises(ConstraintError, match="dim 2, expected 3"):
        FrameTask(StraightLine((0.0, 0.0), (1.0, 0.0), 1.0), ("x", "y", "z"))
    with pytest.raises(ConstraintError, match="either a trajectory or constant values"):
        CoordinatePath(["x_f"])
    with pytest.raises(ConstraintError, match="1 coordinates but 2 values"):
        CoordinatePath(["x_f"], values=[0.0, 1.0])
    with pytest.raises(ConstraintError, match="three base coordinates"):
        NoSlip(L0, coordinates=("x_f", "y_f"))


def test_target_through_the_shoulder_is_singular(planar_robot):
    """The hand passes straight through the shoulder at t = 1 s (base held at the origin):
    SingularJacobianError with t within one sample (0.01 s) of 1 s, the constraints involved
    and a condition number above the limit."""
    ee = StraightLine((0.6, 0.0), (-0.6, 0.0), 2.0, "quintic")
    cset = ConstraintSet(
        planar_robot,
        [FrameTask(ee, ("x", "y")), CoordinatePath(["x_f", "y_f"], values=(0.0, 0.0)), NoSlip(L0)],
    )
    with pytest.raises(SingularJacobianError) as info:
        solve_desired_motion(cset, np.array([0.0, 0.0, 0.0, -0.5, 1.0]), 2.0, 0.01)
    err = info.value
    assert err.t is not None and abs(err.t - 1.0) <= 0.01 + 1e-12
    assert "singular" in str(err) and "task" in str(err)
    assert re.search(r"t = 1\.0\d* s|t = 0\.99\d* s", str(err))
    if err.condition is not None:
        assert err.condition > cset.max_condition


def test_literal_puma_target_is_unreachable(puma_robot):
    """The paper's Ef is out of reach: UnreachableTargetError whose message gives the 1.0 m
    reach and a time within 0.02 s of the first crossing computed by
    paper_paths.check_spherical_reach (1.559 s), and err.t within 0.02 s of it too."""
    ee, base = pp.puma_case()
    cset = ConstraintSet(
        puma_robot, [FrameTask(ee, ("x", "y", "z")), CoordinatePath(["track"], base)]
    )
    t_cross = pp.check_spherical_reach(ee, base, np.linspace(0.0, 2.4, 241)).first_failure_time
    assert t_cross == pytest.approx(1.559, abs=2e-3)
    with pytest.raises(UnreachableTargetError) as info:
        solve_desired_motion(cset, np.array([0.0, 0.0, -math.pi / 2, math.pi / 2]), 2.4, 0.01)
    err = info.value
    msg = str(err)
    assert "reach" in msg and "1.000 m" in msg
    times = [float(s) for s in re.findall(r"t = (\d+\.\d+) s", msg)]
    assert any(abs(t - t_cross) <= 0.02 for t in times), msg
    assert err.t is not None and abs(err.t - t_cross) <= 0.02


# --- DesiredMotion.sample ------------------------------------------------------------------------


def test_sample_at_grid_points_and_clamping(planar_study):
    """At grid times the interpolation returns the stored samples (1e-12); a scalar time gives
    (n_s,) arrays; times outside the grid are clamped to its ends."""
    m = planar_study.motion
    idx = [0, 1, 599, 600, 1234, len(m.t) - 1]
    q, qd, qdd = m.sample(m.t[idx])
    np.testing.assert_allclose(q, m.q[idx], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, m.qdot[idx], rtol=0, atol=1e-10)
    np.testing.assert_allclose(qdd, m.qddot[idx], rtol=0, atol=1e-8)
    qs, qds, qdds = m.sample(4.321)
    assert qs.shape == qds.shape == qdds.shape == (5,)
    q_lo, _, _ = m.sample(-1.0)
    q_hi, _, _ = m.sample(m.t[-1] + 5.0)
    np.testing.assert_allclose(q_lo, m.q[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(q_hi, m.q[-1], rtol=0, atol=1e-12)


def test_sample_between_grid_points_matches_ik(planar_study, planar_paths):
    """Quintic Hermite between samples (h = 5 ms) against the exact closed-form IK at 400 random
    times at least 10 ms from the square's corners (where the cubic law's acceleration jumps):
    q to 1e-9 rad, qdot to 1e-8 rad/s, qddot to 1e-5 rad/s^2 (error ~ h^6, h^5, h^4)."""
    m = planar_study.motion
    ee, base = planar_paths
    ts = np.sort(np.random.default_rng(4).uniform(0.0, 12.0, 400))
    ts = ts[np.min(np.abs(ts[:, None] - CORNERS[None]), axis=1) > 0.01]
    ref = pp.planar_joint_trajectory(ee, base, ts)
    q, qd, qdd = m.sample(ts)
    np.testing.assert_allclose(q, ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, ref.dq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(qdd, ref.ddq, rtol=0, atol=1e-5)


def test_sample_next_to_a_corner_matches_ik(planar_study, planar_paths):
    """On the grid intervals next to each corner, where the cubic law's acceleration jumps, the
    interpolation uses the one-sided accelerations: q to 1e-9 rad, qdot to 1e-8 rad/s, qddot
    to 1e-5 rad/s^2 against the exact IK (measured 3e-12, 1e-9, 7e-7)."""
    m = planar_study.motion
    ee, base = planar_paths
    before = [c - np.array([0.004, 0.0025, 0.001, 1e-6]) for c in CORNERS[1:]]
    after = [c + np.array([1e-6, 0.001, 0.0025, 0.004]) for c in CORNERS[:-1]]
    ts = np.sort(np.concatenate(before + after))
    ref = pp.planar_joint_trajectory(ee, base, ts)
    q, qd, qdd = m.sample(ts)
    np.testing.assert_allclose(q, ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, ref.dq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(qdd, ref.ddq, rtol=0, atol=1e-5)


def test_one_sided_accelerations_at_the_corners(planar_study, planar_paths):
    """qddot_left differs from qddot exactly at the corner times 3, 6, 9 s, where it equals the
    IK reference's left-hand limit (evaluated 1e-9 s before: 1e-7 rad/s^2) and qddot the
    right-hand one (1e-7); the jump is of order 1 rad/s^2."""
    m = planar_study.motion
    ee, base = planar_paths
    jumps = np.flatnonzero(np.any(m.qddot_left != m.qddot, axis=1))
    np.testing.assert_allclose(m.t[jumps], [3.0, 6.0, 9.0], rtol=0, atol=1e-9)
    left = pp.planar_joint_trajectory(ee, base, m.t[jumps] - 1e-9)
    right = pp.planar_joint_trajectory(ee, base, m.t[jumps])
    np.testing.assert_allclose(m.qddot_left[jumps], left.ddq, rtol=0, atol=1e-7)
    np.testing.assert_allclose(m.qddot[jumps], right.ddq, rtol=0, atol=1e-7)
    assert np.max(np.abs(m.qddot_left[jumps] - m.qddot[jumps])) > 0.5


def test_motion_grid_covers_the_whole_duration(curved_case):
    """The desired motion spans exactly [0, duration] (1e-12 s) on a uniform grid no coarser
    than asked, and ends on the target's end point (1e-9 m), even when dt (0.3 s) does not
    divide the duration (4 s)."""
    cset, ee, _, m = curved_case
    coarse = solve_desired_motion(cset, m.q[0], 4.0, 0.3)
    assert coarse.t[0] == 0.0
    assert coarse.t[-1] == pytest.approx(4.0, abs=1e-12)
    assert coarse.dt <= 0.3 + 1e-12
    np.testing.assert_allclose(np.diff(coarse.t), coarse.dt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(coarse.ee[-1, :2], ee.evaluate(4.0)[0], rtol=0, atol=1e-9)


def test_preloaded_targets_are_the_scalar_ones(planar_study):
    """ConstraintSet.preload_targets (the desired-motion solver batches its sample times) gives
    exactly the scalar targets and residuals, and None forgets the preloaded times."""
    cset = planar_study.constraints
    q = planar_study.motion.q[7]
    times = np.linspace(0.0, 12.0, 41)
    times = np.concatenate([times, times[1:] - 1e-9])
    scalar = [cset.targets(float(t)) for t in times]
    res = [cset.position_residual(q, float(t)) for t in times]
    cset.preload_targets(times)
    try:
        assert sum("_preloaded" in c.__dict__ for c in cset.constraints) == 2  # task, base path
        for k, t in enumerate(times):
            for a, b in zip(cset.targets(float(t)), scalar[k], strict=True):
                np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(cset.position_residual(q, float(t)), res[k])
    finally:
        cset.preload_targets(None)
    assert not any("_preloaded" in c.__dict__ for c in cset.constraints)
