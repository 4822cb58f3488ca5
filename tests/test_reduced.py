"""The reduced model of the non-redundant coordinates (paper Eq. 10-15) on the planar case.

References:

- the full inverse dynamics ``RobotModel.rnea`` (Pinocchio RNEA, not the CRBA + bias path that
  ``ReducedModel`` uses) and the sympy Lagrangian of ``tests/reference/planar_lagrangian.py``
  (no Pinocchio at all) in the paper's coordinates, with the payload as a point mass;
- for the linearised error dynamics, Pinocchio's analytical RNEA derivatives
  (``pin.computeRNEADerivatives``): A = [[0, I], [-M_nn^-1 dtau_nr/dq_nr, -M_nn^-1 dtau_nr/dv_nr]].

Tolerances: 1e-10 N m between two Pinocchio paths (torques of order 1-100 N m, round-off
~1e-13); 1e-8 against the Lagrangian (lambdified sympy, same bound as
tests/test_reference_dynamics.py); see each test for the others.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.controllers import linearize_error_dynamics
from dlcc_pin.errors import ConstraintError, ShapeError
from dlcc_pin.reduced import ReducedModel, small_solve
from tests.reference import paper_paths as pp

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference import planar_lagrangian as lag
except ImportError:  # plain `pytest`: rootdir-less tests/ itself is on sys.path
    from reference import planar_lagrangian as lag

TOL_PIN = 1e-10
TOL_LAG = 1e-8
PAYLOADS = (0.0, 5.0)
NR = [3, 4]  # joint1, joint2
R = [0, 1, 2]  # x_f, y_f, theta0


@pytest.fixture(scope="module", params=PAYLOADS, ids=lambda m: f"{m:g}kg")
def reduced(request, planar_study):
    """The planar reduced model along the scenario's desired motion, empty or with 5 kg."""
    empty = planar_study.empty
    return empty.with_robot(empty.robot.with_payload(request.param))


def random_cases(seed: int, n: int = 6):
    """(t, x, qddot_nr): times in the motion, states around the arm's range, accelerations."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 12.0, n)
    x = np.column_stack(
        [
            rng.uniform(-np.pi, 2 * np.pi, n),
            rng.uniform(0.3, 2.8, n),
            rng.uniform(-4.0, 4.0, (n, 2)),
        ]
    )
    a = rng.uniform(-10.0, 10.0, (n, 2))
    return list(zip(t, x, a, strict=True))


def full_acceleration(model: ReducedModel, t: float, qddot_nr):
    """qddot with the redundant part from the desired motion (sampled at t) and qddot_nr."""
    _, _, qdd = model.motion.sample(t)
    out = qdd.copy()
    out[model.idx_nr] = qddot_nr
    return out


def test_partition(planar_study):
    red = planar_study.empty
    assert red.nonredundant == ("joint1", "joint2")
    assert red.redundant == ("x_f", "y_f", "theta0")
    assert list(red.idx_nr) == NR and list(red.idx_r) == R
    assert red.m == 2 and red.n_x == 4


@pytest.mark.parametrize("case", range(6))
def test_nonredundant_rows_equal_full_inverse_dynamics(reduced, case):
    """M_nn qddot_nr + h_n = rnea(q, qdot, [qddot_r, qddot_nr])[nr] (paper Eq. 12): 1e-10 N m
    against Pinocchio's RNEA, 1e-8 N m against the sympy Lagrangian; the full state takes q_r,
    qdot_r from the desired motion and q_nr, qdot_nr from x."""
    t, x, a = random_cases(20)[case]
    T = reduced.terms(t, x)
    q_d, qd_d, _ = reduced.motion.sample(t)
    np.testing.assert_array_equal(T.q[R], q_d[R])
    np.testing.assert_array_equal(T.qdot[R], qd_d[R])
    np.testing.assert_array_equal(T.q[NR], x[:2])
    np.testing.assert_array_equal(T.qdot[NR], x[2:])
    qdd = full_acceleration(reduced, t, a)
    u = T.M_nn @ a + T.h_n
    np.testing.assert_allclose(u, reduced.robot.rnea(T.q, T.qdot, qdd)[NR], rtol=0, atol=TOL_PIN)
    np.testing.assert_allclose(reduced.inverse_dynamics(t, x, a), u, rtol=0, atol=TOL_PIN)
    mass = reduced.robot.payload_mass
    U_lag = lag.mass_matrix(T.q, payload_mass=mass) @ qdd + lag.bias(T.q, T.qdot, payload_mass=mass)
    np.testing.assert_allclose(u, U_lag[NR], rtol=0, atol=TOL_LAG)
    # base forces: the redundant rows of the same inverse dynamics
    np.testing.assert_allclose(
        T.base_forces(a), reduced.robot.rnea(T.q, T.qdot, qdd)[R], rtol=0, atol=TOL_PIN
    )
    np.testing.assert_allclose(T.base_forces(a), U_lag[R], rtol=0, atol=TOL_LAG)
    # M_nn is the nr block of the mass matrix (CRBA) and of the Lagrangian's
    np.testing.assert_allclose(
        T.M_nn, reduced.robot.mass_matrix(T.q)[np.ix_(NR, NR)], rtol=0, atol=TOL_PIN
    )
    np.testing.assert_allclose(
        T.M_nn, lag.mass_matrix(T.q, payload_mass=mass)[np.ix_(NR, NR)], rtol=0, atol=TOL_LAG
    )


@pytest.mark.parametrize("case", range(4))
def test_state_space_form_is_affine_in_u(reduced, case):
    """xdot = f + g u (paper Eq. 14-15) for two different u, to 1e-10 (relative to |xdot|);
    central difference in u: (xdot(u + du) - xdot(u - du)) / 2 = g du, and the second difference
    vanishes (1e-10); g = [0; M_nn^-1] with M_nn from the Lagrangian (1e-8); the accelerations
    fed back to the inverse dynamics reproduce u (1e-9 N m)."""
    t, x, _ = random_cases(21)[case]
    rng = np.random.default_rng(100 + case)
    f, g = reduced.f_g(t, x)
    assert f.shape == (4,) and g.shape == (4, 2)
    np.testing.assert_array_equal(f[:2], x[2:])
    np.testing.assert_array_equal(g[:2], 0.0)
    T = reduced.terms(t, x)
    mass = reduced.robot.payload_mass
    M_lag = lag.mass_matrix(T.q, payload_mass=mass)[np.ix_(NR, NR)]
    np.testing.assert_allclose(g[2:], np.linalg.inv(M_lag), rtol=0, atol=TOL_LAG)
    for _ in range(2):
        u = rng.uniform(-30.0, 30.0, 2)
        xd = reduced.xdot(t, x, u)
        np.testing.assert_allclose(xd, f + g @ u, rtol=1e-10, atol=1e-10)
        qdd = full_acceleration(reduced, t, xd[2:])
        np.testing.assert_allclose(reduced.robot.rnea(T.q, T.qdot, qdd)[NR], u, rtol=0, atol=1e-9)
    u = rng.uniform(-30.0, 30.0, 2)
    du = rng.uniform(-5.0, 5.0, 2)
    plus, minus, mid = reduced.xdot(t, x, u + du), reduced.xdot(t, x, u - du), reduced.xdot(t, x, u)
    np.testing.assert_allclose((plus - minus) / 2, g @ du, rtol=0, atol=1e-10)
    np.testing.assert_allclose(plus + minus - 2 * mid, 0.0, rtol=0, atol=1e-10)


def test_terms_reject_bad_state(planar_study):
    with pytest.raises(ShapeError, match=r"expected shape \(4,\)"):
        planar_study.empty.terms(0.0, np.zeros(3))


@pytest.mark.parametrize("t_star", [0.0, 1.37, 4.5, 7.77])
def test_error_dynamics_origin_and_linearisation(reduced, t_star):
    """f_e(0) = 0 (1e-10: the feed-forward is the inverse dynamics along the desired motion);
    g_e(0) = [0; M_nn^-1] at the desired state; A = d f_e / d e of linearize_error_dynamics
    equals the analytical one from Pinocchio's RNEA derivatives to 1e-6 (relative to max |A|:
    central differences with eps = 1e-6) and central differences with another step (1e-4,
    truncation ~1e-8 |f'''|) to 1e-5."""
    f_e, g_e, f_batch, g_batch = reduced.error_dynamics(t_star)
    np.testing.assert_allclose(f_e(np.zeros(4)), 0.0, rtol=0, atol=1e-10)
    A, B = linearize_error_dynamics(reduced, t_star)
    q, qd, qdd = reduced.motion.sample(t_star)
    M = reduced.robot.mass_matrix(q)[np.ix_(NR, NR)]
    Minv = np.linalg.inv(M)
    np.testing.assert_allclose(B, np.vstack([np.zeros((2, 2)), Minv]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(g_e(np.zeros(4)), B, rtol=0, atol=0)

    robot = reduced.robot
    q_pin, v_pin = robot.to_pinocchio(q, qd)
    a_pin = robot.acceleration_to_pinocchio(q, qd, qdd)
    data = robot.model.createData()
    pin.computeRNEADerivatives(robot.model, data, q_pin, v_pin, a_pin)
    dq = np.asarray(data.dtau_dq)[np.ix_(NR, NR)]
    dv = np.asarray(data.dtau_dv)[np.ix_(NR, NR)]
    A_ref = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ dq, -Minv @ dv]])
    scale = max(1.0, float(np.max(np.abs(A_ref))))
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-6 * scale)

    eps = 1e-4
    A_fd = np.column_stack([(f_e(eps * e) - f_e(-eps * e)) / (2 * eps) for e in np.eye(4)])
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-5 * scale)

    # the batch callables agree with the pointwise ones
    E = np.random.default_rng(5).uniform(-0.05, 0.05, (3, 4))
    F, G = f_batch(E), g_batch(E)
    for i, e in enumerate(E):
        np.testing.assert_allclose(F[i], f_e(e), rtol=0, atol=1e-12)
        np.testing.assert_allclose(G[i], g_e(e), rtol=0, atol=1e-12)


def test_feedforward_equals_inverse_dynamics_on_grid(planar_study, planar_scenario):
    """feedforward(t_k) at grid times equals rnea of the closed-form IK motion (1e-7 N m: the IK
    accelerations agree with the motion's to ~1e-10, times M ~ 10)."""
    red = planar_study.empty.with_robot(planar_study.robot.with_payload(3.0))
    ee, base = pp.planar_square_case()
    t = planar_study.motion.t[::40]
    ref = pp.planar_joint_trajectory(ee, base, t)
    ff = red.feedforward(t)
    exact = np.array(
        [red.robot.rnea(q, v, a)[NR] for q, v, a in zip(ref.q, ref.dq, ref.ddq, strict=True)]
    )
    np.testing.assert_allclose(ff, exact, rtol=0, atol=1e-7)


def test_feedforward_between_grid_points_before_a_corner(planar_study):
    """feedforward on the last grid interval before each corner, where the desired acceleration
    jumps, against rnea of the exact IK motion with 20 kg: 1e-4 N m (measured 6e-6; before the
    one-sided accelerations it swung by 2.5 N m, joint2 9.52 vs 6.99 N m at t = 2.998 s)."""
    red = planar_study.empty.with_robot(planar_study.robot.with_payload(20.0))
    ee, base = pp.planar_square_case()
    t = np.concatenate([c - np.array([0.004, 0.002, 0.001]) for c in (3.0, 6.0, 9.0)])
    ref = pp.planar_joint_trajectory(ee, base, t)
    exact = np.array(
        [red.robot.rnea(q, v, a)[NR] for q, v, a in zip(ref.q, ref.dq, ref.ddq, strict=True)]
    )
    np.testing.assert_allclose(red.feedforward(t), exact, rtol=0, atol=1e-4)


def test_partition_is_checked(planar_study):
    """q_nr must match the task's size and the other constraints may not act on it."""
    red = planar_study.empty
    cset = planar_study.constraints
    with pytest.raises(ConstraintError, match="task has 2 rows"):
        ReducedModel(red.robot, red.motion, ["joint1"], cset)
    with pytest.raises(ConstraintError, match="involves the non-redundant coordinate"):
        ReducedModel(red.robot, red.motion, ["x_f", "joint2"], cset)
    with pytest.raises(ConstraintError, match="distinct"):
        ReducedModel(red.robot, red.motion, ["joint1", "joint1"])


@pytest.mark.parametrize("n", [1, 2, 3])
def test_small_solve(n):
    """The closed-form 1x1 / 2x2 solves equal numpy's (1e-12)."""
    rng = np.random.default_rng(n)
    A = rng.uniform(-1, 1, (n, n)) + 3 * np.eye(n)
    b = rng.uniform(-1, 1, n)
    np.testing.assert_allclose(small_solve(A, b), np.linalg.solve(A, b), rtol=0, atol=1e-12)
