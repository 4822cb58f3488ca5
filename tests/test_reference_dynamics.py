"""Pinocchio's dynamics of the robots in robots/ against independent references.

- Planar mobile manipulator: the sympy Lagrangian of tests/reference/planar_lagrangian.py in the
  paper's coordinates q = [x_f, y_f, theta0, theta1, theta2]. Pinocchio's planar joint uses
  q_pin = [x, y, cos, sin, theta1, theta2] and local velocities v_pin = T(q) qdot with
  T = blockdiag(R(theta0)', 1, 1, 1); then a_pin = T qddot + Tdot qdot and tau_paper =
  T' tau_pin. These tests apply T themselves (raw Pinocchio), and again through the lead's
  model layer dlcc_pin.robot when it exists.
- Puma on a linear track: the DH product, mass matrix and hand gravity formula of
  tests/reference/puma_dh.py.

Random states are seeded; every test states its tolerance.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference import planar_lagrangian as lag
    from tests.reference import puma_dh
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference import planar_lagrangian as lag
    from reference import puma_dh

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
PLANAR_FILES = {
    "centroidal": ROBOTS / "planar_mobile_manipulator.urdf",
    "joint": ROBOTS / "planar_mobile_manipulator_joint_inertia.urdf",
}
PUMA = ROBOTS / "puma_linear_track.urdf"
N_STATES = 20
TOL_DYN = 1e-8  # M, bias, torques: absolute, for entries of order 1-100
TOL_KIN = 1e-10  # positions [m], Jacobians

HAS_ROBOT_LAYER = importlib.util.find_spec("dlcc_pin.robot") is not None
needs_layer = pytest.mark.skipif(not HAS_ROBOT_LAYER, reason="dlcc_pin.robot not written yet")


# --- planar: raw Pinocchio with the T(q) conversion ----------------------------------------


def planar_states(seed: int, n: int = N_STATES):
    """n seeded (q, qdot, qddot) in paper coordinates [m, rad, /s, /s^2]."""
    rng = np.random.default_rng(seed)
    lo = np.array([-2.0, -2.0, -np.pi, -3 * np.pi, -np.pi])
    q = rng.uniform(lo, -lo, size=(n, 5))
    qdot = rng.uniform(-4.0, 4.0, size=(n, 5))
    qddot = rng.uniform(-10.0, 10.0, size=(n, 5))
    return list(zip(q, qdot, qddot, strict=True))


def velocity_map(q) -> np.ndarray:
    """T(q) = blockdiag(R(theta0)', 1, 1, 1): v_pin = T qdot_paper."""
    c, s = np.cos(q[2]), np.sin(q[2])
    T = np.eye(5)
    T[:2, :2] = [[c, s], [-s, c]]
    return T


def velocity_map_dot(q, qdot) -> np.ndarray:
    """dT/dt = theta0' dT/dtheta0."""
    c, s = np.cos(q[2]), np.sin(q[2])
    Td = np.zeros((5, 5))
    Td[:2, :2] = qdot[2] * np.array([[-s, c], [-c, -s]])
    return Td


def q_to_pin(q) -> np.ndarray:
    return np.array([q[0], q[1], np.cos(q[2]), np.sin(q[2]), q[3], q[4]])


class PlanarPin:
    """Raw Pinocchio dynamics of a planar URDF mapped to paper coordinates by T(q)."""

    def __init__(self, path: Path, payload_mass: float = 0.0):
        self.model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
        if payload_mass:
            frame = self.model.frames[self.model.getFrameId("ee")]
            point = pin.Inertia(payload_mass, np.zeros(3), np.zeros((3, 3)))
            self.model.inertias[frame.parentJoint] += frame.placement.act(point)
        self.data = self.model.createData()

    def mass_matrix(self, q) -> np.ndarray:
        M = pin.crba(self.model, self.data, q_to_pin(q))
        M = np.triu(M) + np.triu(M, 1).T  # do not depend on which triangle crba fills
        T = velocity_map(q)
        return T.T @ M @ T

    def rnea(self, q, qdot, qddot) -> np.ndarray:
        T = velocity_map(q)
        a_pin = T @ qddot + velocity_map_dot(q, qdot) @ qdot
        tau = pin.rnea(self.model, self.data, q_to_pin(q), T @ qdot, a_pin)
        return T.T @ tau

    def bias(self, q, qdot) -> np.ndarray:
        return self.rnea(q, qdot, np.zeros(5))

    def ee_position(self, q) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q_to_pin(q))
        return self.data.oMf[self.model.getFrameId("ee")].translation.copy()


@pytest.fixture(scope="module", params=list(PLANAR_FILES))
def reading(request) -> str:
    return request.param


def test_planar_joint_velocity_convention():
    """Pinocchio's planar v = [vx, vy, w] is local: d(x, y)/dt = R(theta) (vx, vy). 1e-8.

    Central difference of pin.integrate, step 1e-6 (error ~1e-12).
    """
    model = pin.buildModelFromUrdf(str(PLANAR_FILES["centroidal"]), pin.JointModelPlanar())
    h = 1e-6
    for q, qdot, _ in planar_states(seed=1):
        q_pin, v = q_to_pin(q), velocity_map(q) @ qdot
        rate = (pin.integrate(model, q_pin, h * v) - pin.integrate(model, q_pin, -h * v)) / (2 * h)
        np.testing.assert_allclose(rate[:2], qdot[:2], atol=1e-8, rtol=0)
        heading_rate = np.cos(q[2]) * rate[3] - np.sin(q[2]) * rate[2]
        np.testing.assert_allclose(heading_rate, qdot[2], atol=1e-8, rtol=0)


def test_planar_mass_matrix_matches_lagrangian(reading):
    """T' M_pin T = M_Lagrange(q) at 20 random states, both inertia readings. 1e-8."""
    robot = PlanarPin(PLANAR_FILES[reading])
    for q, _, _ in planar_states(seed=2):
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, lag.mass_matrix(q, reading), atol=TOL_DYN, rtol=0)
        np.testing.assert_allclose(M, M.T, atol=1e-12, rtol=0)


def test_planar_bias_matches_lagrangian(reading):
    """T' (M_pin Tdot qdot + nle_pin) = C + G of the Lagrangian at 20 states. 1e-8."""
    robot = PlanarPin(PLANAR_FILES[reading])
    for q, qdot, _ in planar_states(seed=3):
        np.testing.assert_allclose(
            robot.bias(q, qdot), lag.bias(q, qdot, reading), atol=TOL_DYN, rtol=0
        )


def test_planar_inverse_dynamics_matches_lagrangian(reading):
    """T' rnea(q_pin, T qdot, T qddot + Tdot qdot) = M qddot + C + G at 20 states. 1e-8."""
    robot = PlanarPin(PLANAR_FILES[reading])
    for q, qdot, qddot in planar_states(seed=4):
        expected = lag.mass_matrix(q, reading) @ qddot + lag.bias(q, qdot, reading)
        np.testing.assert_allclose(robot.rnea(q, qdot, qddot), expected, atol=TOL_DYN, rtol=0)


def test_planar_gravity_is_zero():
    """The arm turns about vertical axes: Pinocchio's G(q) = 0 (gravity -9.81 z). 1e-12."""
    robot = PlanarPin(PLANAR_FILES["centroidal"])
    np.testing.assert_allclose(robot.model.gravity.linear, [0, 0, -9.81], atol=1e-15)
    for q, _, _ in planar_states(seed=5):
        tau = pin.computeGeneralizedGravity(robot.model, robot.data, q_to_pin(q))
        np.testing.assert_allclose(tau, 0.0, atol=1e-12, rtol=0)


def test_planar_payload_matches_lagrangian():
    """A 5.04 kg point mass at ee (the paper's DLCC) in both models: M and bias. 1e-8."""
    mass = 5.04
    robot = PlanarPin(PLANAR_FILES["centroidal"], payload_mass=mass)
    for q, qdot, _ in planar_states(seed=6):
        np.testing.assert_allclose(
            robot.mass_matrix(q), lag.mass_matrix(q, payload_mass=mass), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(
            robot.bias(q, qdot), lag.bias(q, qdot, payload_mass=mass), atol=TOL_DYN, rtol=0
        )


def test_planar_ee_position_matches_eq_35():
    """The ee frame is paper Eq. 35 in the plane z = 0 of F. 1e-10 m."""
    robot = PlanarPin(PLANAR_FILES["centroidal"])
    for q, _, _ in planar_states(seed=7):
        p = robot.ee_position(q)
        np.testing.assert_allclose(p[:2], lag.ee_position(q), atol=TOL_KIN, rtol=0)
        np.testing.assert_allclose(p[2], 0.0, atol=TOL_KIN)


def test_planar_no_slip_constraint_in_local_velocities():
    """Eq. 36 in local rates is vy - L0 w = 0 (NOTES): then both wheels move only along x.

    Wheel frames' LOCAL linear velocity y component must vanish. 1e-12 m/s.
    """
    robot = PlanarPin(PLANAR_FILES["centroidal"])
    model, data = robot.model, robot.data
    for q, qdot, _ in planar_states(seed=8):
        v = velocity_map(q) @ qdot
        v[1] = 0.4 * v[2]  # impose vy = L0 w
        # the same velocity satisfies the paper's Eq. 36 in world rates
        qd_paper = velocity_map(q).T @ v
        eq36 = qd_paper[0] * np.sin(q[2]) - qd_paper[1] * np.cos(q[2]) + 0.4 * qd_paper[2]
        np.testing.assert_allclose(eq36, 0.0, atol=1e-12)
        pin.forwardKinematics(model, data, q_to_pin(q), v)
        for wheel in ("wheel_left", "wheel_right"):
            vel = pin.getFrameVelocity(model, data, model.getFrameId(wheel), pin.LOCAL)
            np.testing.assert_allclose(vel.linear[1], 0.0, atol=1e-12)


def test_reference_lagrangian_sanity():
    """Hand checks of the reference itself (exact to 1e-12): total mass and arm block at F.

    M[0, 0] = M[1, 1] = 94 + 2*5 + 5 + 3 = 112 kg; with theta2 = 0 the arm's
    M[4, 4] = I2 + m2 Lc2^2 = 0.25 kg m^2 and M[3, 3] = I1 + m1 Lc1^2 + I2 + m2 (L1 + Lc2)^2.
    """
    q = np.zeros(5)
    M = lag.mass_matrix(q)
    np.testing.assert_allclose([M[0, 0], M[1, 1]], [112.0, 112.0], atol=1e-12)
    np.testing.assert_allclose(M[4, 4], 0.0625 + 3 * 0.25**2, atol=1e-12)
    np.testing.assert_allclose(M[3, 3], 0.416 + 5 * 0.25**2 + 0.0625 + 3 * 0.75**2, atol=1e-12)
    Mj = lag.mass_matrix(q, "joint")
    np.testing.assert_allclose(
        M - Mj, 0.3125 * np.outer([0, 0, 1, 1, 0], [0, 0, 1, 1, 0]), atol=1e-12
    )
    with pytest.raises(ValueError, match="inertia_reading"):
        lag.mass_matrix(q, "about_joint")


# --- planar: through the lead's model layer ----------------------------------------------


@pytest.fixture(scope="module")
def layer_robot():
    from dlcc_pin.robot import load_robot

    return load_robot(PLANAR_FILES["centroidal"], base="planar", ee_frame="ee")


@needs_layer
def test_layer_planar_dynamics_match_lagrangian(layer_robot):
    """robot.mass_matrix / bias / rnea / gravity equal the Lagrangian at 20 states. 1e-8."""
    robot = layer_robot
    assert robot.n == 5
    for q, qdot, qddot in planar_states(seed=11):
        M, b = lag.mass_matrix(q), lag.bias(q, qdot)
        np.testing.assert_allclose(robot.mass_matrix(q), M, atol=TOL_DYN, rtol=0)
        np.testing.assert_allclose(robot.bias(q, qdot), b, atol=TOL_DYN, rtol=0)
        np.testing.assert_allclose(robot.rnea(q, qdot, qddot), M @ qddot + b, atol=TOL_DYN, rtol=0)
        np.testing.assert_allclose(robot.gravity(q), 0.0, atol=1e-12, rtol=0)


@needs_layer
def test_layer_planar_kinematics_match_eq_35(layer_robot):
    """frame_position = Eq. 35 (z = 0), frame_jacobian = dE/dq: 1e-10; Jdot qdot: 1e-9."""
    robot = layer_robot
    for q, qdot, _ in planar_states(seed=12):
        p = robot.frame_position(q)
        assert p.shape == (3,)
        np.testing.assert_allclose(p, [*lag.ee_position(q), 0.0], atol=TOL_KIN, rtol=0)
        J = robot.frame_jacobian(q)
        assert J.shape == (3, 5)
        np.testing.assert_allclose(J[:2], lag.ee_jacobian(q), atol=TOL_KIN, rtol=0)
        np.testing.assert_allclose(J[2], 0.0, atol=TOL_KIN)
        np.testing.assert_allclose(
            robot.frame_acceleration_bias(q, qdot),
            [*lag.ee_acceleration_bias(q, qdot), 0.0],
            atol=1e-9,
            rtol=0,
        )


@needs_layer
def test_layer_planar_coordinate_round_trip(layer_robot):
    """to_pinocchio gives [x, y, cos, sin, th1, th2], T qdot; from_pinocchio inverts. 1e-12."""
    robot = layer_robot
    for q, qdot, _ in planar_states(seed=13):
        q_pin, v_pin = robot.to_pinocchio(q, qdot)
        np.testing.assert_allclose(q_pin, q_to_pin(q), atol=1e-12)
        np.testing.assert_allclose(v_pin, velocity_map(q) @ qdot, atol=1e-12)
        q_back, qdot_back = robot.from_pinocchio(q_pin, v_pin)
        wrapped = np.angle(np.exp(1j * q[2]))  # atan2 returns the heading in (-pi, pi]
        np.testing.assert_allclose(q_back, [q[0], q[1], wrapped, q[3], q[4]], atol=1e-12)
        np.testing.assert_allclose(qdot_back, qdot, atol=1e-12)


@needs_layer
def test_layer_planar_payload_matches_lagrangian(layer_robot):
    """with_payload(5.04) = Lagrangian with a point mass at E; the original is unchanged. 1e-8."""
    robot = layer_robot
    loaded = robot.with_payload(5.04)
    assert loaded.payload_mass == 5.04 and robot.payload_mass == 0.0
    for q, qdot, _ in planar_states(seed=14, n=5):
        np.testing.assert_allclose(
            loaded.mass_matrix(q), lag.mass_matrix(q, payload_mass=5.04), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(
            loaded.bias(q, qdot), lag.bias(q, qdot, payload_mass=5.04), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(robot.mass_matrix(q), lag.mass_matrix(q), atol=TOL_DYN, rtol=0)


@needs_layer
def test_layer_planar_limits_are_the_motor_data(layer_robot):
    """Arm effort/velocity limits are the paper's stall torques and no-load speeds. 1e-12."""
    robot = layer_robot
    np.testing.assert_allclose(robot.effort_limits()[3:], [34.67, 12.21], atol=1e-12)
    np.testing.assert_allclose(robot.velocity_limits()[3:], [5.37, 5.09], atol=1e-12)


# --- Puma on a linear track ------------------------------------------------------------------


def puma_states(seed: int, n: int = N_STATES):
    """n seeded (q, qdot) with q = [x_f, theta1, theta2, theta3] [m, rad] in the limits."""
    rng = np.random.default_rng(seed)
    lo = np.array([-1.0, -np.pi, -np.pi, -np.pi])
    return list(
        zip(rng.uniform(lo, -lo, size=(n, 4)), rng.uniform(-4, 4, size=(n, 4)), strict=True)
    )


@pytest.fixture(scope="module")
def puma():
    model = pin.buildModelFromUrdf(str(PUMA))
    return model, model.createData()


def test_puma_frames_are_the_dh_frames(puma):
    """linkI = DH frame I and ee = origin of frame 3: world placements vs the DH product. 1e-10."""
    model, data = puma
    for q, _ in puma_states(seed=21):
        pin.framesForwardKinematics(model, data, q)
        T = puma_dh.world_transforms(q)
        for i, name in enumerate(("carriage", "link1", "link2", "link3")):
            np.testing.assert_allclose(
                data.oMf[model.getFrameId(name)].homogeneous,
                T[i],
                atol=TOL_KIN,
                rtol=0,
                err_msg=name,
            )
        np.testing.assert_allclose(
            data.oMf[model.getFrameId("ee")].translation,
            puma_dh.ee_position(q[0], q[1:]),
            atol=TOL_KIN,
            rtol=0,
        )


def test_puma_zero_angles_are_dh_zero(puma):
    """At q = 0 the arm is the DH home: E = (a2 + a3, 0, d1) = (1.0, 0, 0.4) m. 1e-12."""
    model, data = puma
    pin.framesForwardKinematics(model, data, np.zeros(4))
    np.testing.assert_allclose(
        data.oMf[model.getFrameId("ee")].translation, [1.0, 0.0, 0.4], atol=1e-12
    )


def test_puma_gravity_matches_hand_formula(puma):
    """computeGeneralizedGravity = hand G(q) (track and joint 1: 0) at 20 states. 1e-8 N m."""
    model, data = puma
    for q, _ in puma_states(seed=22):
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(model, data, q),
            puma_dh.gravity_torques(q),
            atol=TOL_DYN,
            rtol=0,
        )


def test_puma_hand_gravity_is_the_potential_gradient():
    """The hand formula equals dV/dq of the DH potential (central differences, h = 1e-6). 1e-7."""
    h = 1e-6
    for q, _ in puma_states(seed=23, n=5):
        grad = [
            (puma_dh.potential_energy(q + h * e) - puma_dh.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(4)
        ]
        np.testing.assert_allclose(puma_dh.gravity_torques(q), grad, atol=1e-7, rtol=0)


def test_puma_mass_matrix_matches_dh_jacobians(puma):
    """crba = sum m Jv'Jv + Jw' R I R' Jw from the DH frames; symmetric positive definite. 1e-8."""
    model, data = puma
    for q, qdot in puma_states(seed=24):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, puma_dh.mass_matrix(q), atol=TOL_DYN, rtol=0)
        raw = pin.crba(model, data, q)
        np.testing.assert_allclose(raw, raw.T, atol=1e-12, rtol=0)  # the 4.1 binding fills both
        assert np.linalg.eigvalsh(M).min() > 0.0
        # kinetic energy from Pinocchio's own energy routine agrees too
        ke = pin.computeKineticEnergy(model, data, q, qdot)
        np.testing.assert_allclose(
            ke, 0.5 * qdot @ puma_dh.mass_matrix(q) @ qdot, atol=TOL_DYN, rtol=0
        )


def test_puma_unloaded_arm_cannot_hold_e0(puma):
    """NOTES: holding the unloaded arm at E0 = (0.5, 0, -0.1) m exceeds a stall torque.

    Both elbow postures (x_f = 0, theta1 = 0): upper arm horizontal (theta2 = 0,
    theta3 = -90 deg) needs 49.05 N m at joint 2 > 30; forearm horizontal (theta2 = -90 deg,
    theta3 = +90 deg) needs 12.26 N m at joint 3 > 6.67. Static torque = G(q) (Pinocchio);
    positions 1e-12 m, torques vs hand values 1e-8 N m.
    """
    model, data = puma
    e0 = np.array([0.5, 0.0, -0.1])
    stall = np.array([10.0, 30.0, 6.67])
    postures = puma_dh.elbow_postures(e0)
    upper = np.r_[0.0, postures["theta3_negative"]]
    fore = np.r_[0.0, postures["theta3_positive"]]
    np.testing.assert_allclose(upper[1:], [0.0, 0.0, -np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(fore[1:], [0.0, -np.pi / 2, np.pi / 2], atol=1e-12)
    torques = {}
    for name, q in (("upper arm horizontal", upper), ("forearm horizontal", fore)):
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[model.getFrameId("ee")].translation, e0, atol=1e-12)
        torques[name] = pin.computeGeneralizedGravity(model, data, q)[1:]
    report = (
        "; ".join(f"{k}: tau = {np.array2string(v, precision=4)} N m" for k, v in torques.items())
        + f"; stall = {stall} N m"
    )
    g = 9.81
    np.testing.assert_allclose(
        torques["upper arm horizontal"],
        [0, g * (10 * 0.25 + 5 * 0.5), 0],
        atol=TOL_DYN,
        err_msg=report,
    )
    np.testing.assert_allclose(
        torques["forearm horizontal"], [0, g * 5 * 0.25, g * 5 * 0.25], atol=TOL_DYN, err_msg=report
    )
    assert abs(torques["upper arm horizontal"][1]) > stall[1], report
    assert abs(torques["forearm horizontal"][2]) > stall[2], report
    # and in each posture some joint is over its stall torque: no payload is feasible
    for name, tau in torques.items():
        assert np.any(np.abs(tau) > stall), f"{name} feasible? {report}"


@needs_layer
def test_layer_puma_matches_dh_reference():
    """load_robot(puma, base="fixed"): frame_position 1e-10; gravity, M, rnea vs DH 1e-8."""
    from dlcc_pin.robot import load_robot

    robot = load_robot(PUMA, base="fixed", ee_frame="ee")
    assert robot.n == 4
    for q, qddot in puma_states(seed=25, n=5):
        np.testing.assert_allclose(
            robot.frame_position(q), puma_dh.ee_position(q[0], q[1:]), atol=TOL_KIN, rtol=0
        )
        np.testing.assert_allclose(
            robot.gravity(q), puma_dh.gravity_torques(q), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(
            robot.mass_matrix(q), puma_dh.mass_matrix(q), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(
            robot.bias(q, np.zeros(4)), puma_dh.gravity_torques(q), atol=TOL_DYN, rtol=0
        )
        np.testing.assert_allclose(
            robot.rnea(q, np.zeros(4), qddot),
            puma_dh.mass_matrix(q) @ qddot + puma_dh.gravity_torques(q),
            atol=TOL_DYN,
            rtol=0,
        )
