"""Successive Galerkin approximation of the GHJB equation (dlcc_pin.ghjb, paper Eq. 16-30).

Every problem here has an independent reference: a closed-form value function (Nevistic-Primbs,
a manufactured problem), scipy's Riccati solver (linear-quadratic problems), or a second
quadrature rule. Tolerances are stated with each assertion.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from dlcc_pin.basis import CustomBasis, MonomialBasis, monomial_basis
from dlcc_pin.errors import (
    ControllerError,
    DivergenceError,
    GalerkinError,
    NotStabilizingError,
    ProblemDefinitionError,
    ShapeError,
    SingularGalerkinError,
)
from dlcc_pin.ghjb import GhjbOptions, GhjbProblem, GhjbSolution, solve_ghjb
from dlcc_pin.lqr import lqr_gain
from dlcc_pin.quadrature import QuadratureSpec

try:
    from tests.reference.pendulum_chain import pendulum_chain
except ImportError:  # pragma: no cover - run from inside tests/
    from reference.pendulum_chain import pendulum_chain

RNG = np.random.default_rng(20240611)

_QUADRATURE_KEYS = {
    "quadrature": "kind",
    "nodes_per_dim": "nodes_per_dim",
    "n_points": "n_points",
    "seed": "seed",
    "sparse_level": "level",
}
_PROBLEM_KEYS = ("running_cost", "f_batch", "g_batch")


def solve(f, g, Q, R, basis, domain, u0=None, *, u0_batch=None, **kw) -> GhjbSolution:
    """problem -> solve -> solution, with the keywords sorted into the problem, the quadrature
    spec and the options."""
    problem = GhjbProblem(
        f, g, Q, R, basis, domain, **{k: kw.pop(k) for k in _PROBLEM_KEYS if k in kw}
    )
    quad = QuadratureSpec(
        **{_QUADRATURE_KEYS[k]: kw.pop(k) for k in list(kw) if k in _QUADRATURE_KEYS}
    )
    return solve_ghjb(problem, u0, u0_batch=u0_batch, quadrature=quad, options=GhjbOptions(**kw))


# --- reference problems ---------------------------------------------------------------------


def np_f(x: np.ndarray) -> np.ndarray:
    """Nevistic-Primbs drift: x1' = -x1 + x2, x2' = -x1/2 - x2/2 (1 - (cos 2x1 + 2)^2)."""
    c = np.cos(2.0 * x[0]) + 2.0
    return np.array([-x[0] + x[1], -0.5 * x[0] - 0.5 * x[1] * (1.0 - c**2)])


def np_g(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0], [np.cos(2.0 * x[0]) + 2.0]])


def np_f_batch(X: np.ndarray) -> np.ndarray:
    c = np.cos(2.0 * X[:, 0]) + 2.0
    return np.stack([-X[:, 0] + X[:, 1], -0.5 * X[:, 0] - 0.5 * X[:, 1] * (1.0 - c**2)], axis=1)


def np_g_batch(X: np.ndarray) -> np.ndarray:
    G = np.zeros((X.shape[0], 2, 1))
    G[:, 1, 0] = np.cos(2.0 * X[:, 0]) + 2.0
    return G


def np_exact_value(X: np.ndarray) -> np.ndarray:
    return 0.5 * X[:, 0] ** 2 + X[:, 1] ** 2


def np_exact_control(X: np.ndarray) -> np.ndarray:
    return (-(np.cos(2.0 * X[:, 0]) + 2.0) * X[:, 1])[:, None]


NP_BOX = [(-1.0, 1.0), (-1.0, 1.0)]


def np_solve(**kw) -> GhjbSolution:
    kw.setdefault("tol", 1e-10)
    return solve(
        np_f,
        np_g,
        np.eye(2),
        1.0,
        kw.pop("basis", monomial_basis(2, (2,))),
        kw.pop("domain", NP_BOX),
        **kw,
    )


def chain_solve(degrees=(2,), **kw) -> GhjbSolution:
    """The two-link pendulum chain (4 states) with Q = I4, R = 0.01 I2 and a monomial basis of
    ``degrees``: the GHJB's standard nonlinear test problem here."""
    f, g, fb, gb, box = pendulum_chain(2)
    basis = monomial_basis(4, degrees)
    return solve(f, g, np.eye(4), 0.01 * np.eye(2), basis, box, f_batch=fb, g_batch=gb, **kw)


# --- basis -------------------------------------------------------------------------------------


def test_monomial_basis_order_names_and_sizes() -> None:
    b = monomial_basis(4, (2,))
    # paper Eq. 45 order (lexicographic in the variable indices)
    assert b.names == (
        "x1^2",
        "x1*x2",
        "x1*x3",
        "x1*x4",
        "x2^2",
        "x2*x3",
        "x2*x4",
        "x3^2",
        "x3*x4",
        "x4^2",
    )
    # paper Eq. 43 order
    assert monomial_basis(4, (2,), order="colex").names == (
        "x1^2",
        "x1*x2",
        "x2^2",
        "x1*x3",
        "x2*x3",
        "x3^2",
        "x1*x4",
        "x2*x4",
        "x3*x4",
        "x4^2",
    )
    np.testing.assert_array_equal(b.exponents[1], [1, 1, 0, 0])
    assert isinstance(b, MonomialBasis) and b.size == 10 and b.is_quadratic
    b24 = monomial_basis(4, (4, 2))
    assert b24.size == 10 + 35 and b24.names[:10] == b.names and b24.names[10] == "x1^4"
    assert not b24.is_quadratic and b24.max_degree == 4
    assert monomial_basis(14, (2,)).size == 105
    assert monomial_basis(6, (2,)).size == 21
    with pytest.raises(ProblemDefinitionError, match="degrees"):
        monomial_basis(2, (0, 2))
    with pytest.raises(ValueError):  # read-only exponents
        b.exponents[0, 0] = 3


def test_monomial_values_and_gradients_match_finite_differences() -> None:
    b = monomial_basis(3, (1, 2, 4))
    X = RNG.uniform(-1.5, 1.5, size=(7, 3))
    Phi = b.values(X)
    x = X[2]
    assert Phi[2, b.names.index("x1*x2^2*x3")] == pytest.approx(x[0] * x[1] ** 2 * x[2])
    h = 1e-6
    fd = np.stack(
        [(b.values(X + h * e) - b.values(X - h * e)) / (2 * h) for e in np.eye(3)], axis=2
    )
    np.testing.assert_allclose(b.gradients(X), fd, atol=1e-7)  # central FD, h = 1e-6
    c = RNG.normal(size=b.size)
    D, C = b.gradient_polynomial(c)
    # grad V = C m_D(x), with m_D the monomials of exponents D
    mD = np.prod(X[:, None, :] ** D[None, :, :], axis=2)
    np.testing.assert_allclose(mD @ C.T, np.einsum("pka,k->pa", b.gradients(X), c), atol=1e-12)


def test_monomial_values_are_the_products_and_gradient_entries_the_nonzeros() -> None:
    """values(X) are the monomials' own products (exactly, contiguous); gradient_entries(X)
    are the non-zeros of gradients(X), the same numbers, at the pairs (j, a) with E[j, a] > 0."""
    b = monomial_basis(3, (1, 2, 5))
    X = RNG.uniform(-1.5, 1.5, size=(9, 3))
    X[4] = 0.0
    Phi = b.values(X)
    assert Phi.flags["C_CONTIGUOUS"]
    j = b.names.index("x1*x2^2*x3^2")
    np.testing.assert_array_equal(Phi[:, j], X[:, 0] * (X[:, 1] * X[:, 1]) * (X[:, 2] * X[:, 2]))
    values, rows, cols = b.gradient_entries(X)
    dPhi = b.gradients(X)
    np.testing.assert_array_equal(np.column_stack([rows, cols]), np.argwhere(b.exponents > 0))
    np.testing.assert_array_equal(dPhi[:, rows, cols], values)
    mask = np.ones(dPhi.shape[1:], dtype=bool)
    mask[rows, cols] = False
    assert not dPhi[:, mask].any()


def test_galerkin_arrays_of_a_monomial_basis_equal_those_of_its_dense_twin() -> None:
    """galerkin_system builds dPsiT from the monomial basis's non-zeros; a CustomBasis with the
    same values and dense gradients (no gradient_entries) gives the same arrays bit for bit."""
    from dlcc_pin.ghjb import galerkin_system

    f, g, fb, gb, box = pendulum_chain(2)
    mono = monomial_basis(4, (2, 4))
    twin = CustomBasis(4, mono.values, mono.gradients, max_degree=4)
    systems = []
    for basis in (mono, twin):
        problem = GhjbProblem(f, g, np.eye(4), 0.01 * np.eye(2), basis, box, f_batch=fb,
                              g_batch=gb)
        rule = QuadratureSpec(nodes_per_dim=4).rule(problem.low, problem.high, 4)
        systems.append(galerkin_system(problem, rule))
    for name in ("Psi", "dPsiT", "PsiW", "A_f", "b_l", "s"):
        np.testing.assert_array_equal(getattr(systems[0], name), getattr(systems[1], name))


@pytest.mark.parametrize("n, degrees", [(12, (2,)), (10, (2, 3))])
def test_galerkin_products_on_the_nonzeros_are_the_dense_einsum(n, degrees) -> None:
    """Where dPsiT is mostly zeros its product W = sum_a dPsiT[:, a, :] V[:, a] runs on the
    non-zeros state by state: bit for bit einsum("qak,qa->qk") on the dense array (the same
    sums in the same order), also with three-variable monomials (three terms per k)."""
    from dlcc_pin.ghjb import _state_blocks

    basis = monomial_basis(n, degrees)
    X = RNG.uniform(-0.3, 0.3, size=(300, n))
    X[7] = 0.0
    values, rows, cols = basis.gradient_entries(X)
    values = values / RNG.uniform(0.5, 2.0, size=basis.size)[rows]
    dense = np.zeros((300, n, basis.size))
    dense[:, cols, rows] = values
    blocks = _state_blocks(values, rows, cols, n, basis.size)
    assert blocks is not None
    V = RNG.normal(size=(300, n))
    np.testing.assert_array_equal(blocks.along(V), np.einsum("qak,qa->qk", dense, V))
    assert _state_blocks(*monomial_basis(4, (2,)).gradient_entries(X[:, :4]), 4, 10) is None


def test_custom_basis_checks_shapes() -> None:
    cb = CustomBasis(2, lambda X: X**2, lambda X: np.stack([np.diag(2 * x) for x in X]))
    assert cb.size == 2 and cb.names == ("phi1", "phi2")
    assert cb.gradients(np.ones((3, 2))).shape == (3, 2, 2)
    bad = CustomBasis(2, lambda X: X**2, lambda X: np.zeros((X.shape[0], 2)))
    with pytest.raises(ShapeError, match=r"expected shape \(3, 2, 2\), found \(3, 2\)"):
        bad.gradients(np.ones((3, 2)))


# --- 1. Nevistic-Primbs: known nonlinear optimum ----------------------------------------------


def test_nevistic_primbs_linearisation_and_lqr() -> None:
    sol = np_solve()
    A, B = sol.problem.linearization()
    eig = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(eig, [(3 - np.sqrt(23)) / 2, (3 + np.sqrt(23)) / 2], atol=1e-8)
    K, P = lqr_gain(A, B, np.eye(2), np.eye(1))
    np.testing.assert_allclose(P, np.diag([0.5, 1.0]), atol=1e-8)  # exact Riccati solution
    np.testing.assert_allclose(sol.initial_gain, K, atol=1e-12)
    np.testing.assert_allclose(K, [[0.0, 3.0]], atol=1e-8)


@pytest.mark.parametrize("quadrature", ["gauss", "sobol"])
def test_nevistic_primbs_quadratic_basis_converges_to_exact(quadrature: str) -> None:
    sol = np_solve(quadrature=quadrature)
    assert sol.converged and 2 <= sol.iterations <= 8  # "a handful"
    np.testing.assert_allclose(sol.coefficients, [0.5, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(sol.quadratic_matrix(), np.diag([0.5, 1.0]), atol=1e-6)
    X = RNG.uniform(-1, 1, size=(50, 2))
    np.testing.assert_allclose(sol.values(X), np_exact_value(X), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(sol.controls(X), np_exact_control(X), rtol=1e-6, atol=1e-9)
    for x in X[:5]:
        assert sol.value(x) == pytest.approx(np_exact_value(x[None])[0], rel=1e-6)
        np.testing.assert_allclose(sol.control(x), np_exact_control(x[None])[0], atol=1e-6)
    # the HJB residual of the exact solution vanishes (to round-off)
    assert sol.residual_max < 1e-8 and np.abs(sol.hjb_residual(X)).max() < 1e-8


def test_nevistic_primbs_quartic_terms_stay_zero() -> None:
    basis = monomial_basis(2, (2, 4))
    sol = np_solve(basis=basis, f_batch=np_f_batch, g_batch=np_g_batch)
    assert sol.converged
    np.testing.assert_allclose(sol.coefficients[:3], [0.5, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(sol.coefficients[3:], 0.0, atol=1e-6)
    with pytest.raises(ControllerError, match="quadratic"):
        sol.quadratic_matrix()
    np.testing.assert_allclose(sol.quadratic_matrix(strict=False), np.diag([0.5, 1]), atol=1e-6)
    # the paper's G tensor (Eq. 29) gives the same iterates as the node assembly
    tensor = np_solve(basis=basis, f_batch=np_f_batch, g_batch=np_g_batch, assembly="tensor")
    assert tensor.iterations == sol.iterations
    np.testing.assert_allclose(tensor.history, sol.history, atol=1e-10)


def test_default_gauss_rule_is_exact_for_polynomial_models() -> None:
    """f of degree 5 and g R^-1 g' of degree 4 (model_degree 4): 5 nodes per state are exact."""

    def f(x: np.ndarray) -> np.ndarray:
        return np.array([x[1], -x[0] - x[0] ** 3 + 0.1 * x[0] ** 5 - x[1]])

    def g(x: np.ndarray) -> np.ndarray:
        return np.array([[0.0], [1.0 + x[0] ** 2]])

    def run(**kw) -> np.ndarray:
        return solve(
            f, g, np.eye(2), 1.0, monomial_basis(2, (2,)), [(-1.0, 1.0)] * 2, tol=1e-13, **kw
        ).history

    default = run()
    assert default.shape[1] == 3
    fine = run(nodes_per_dim=9)
    np.testing.assert_allclose(default, fine, rtol=0, atol=1e-12)  # same iterates
    coarse = run(nodes_per_dim=4)  # one node fewer is not exact any more
    assert np.abs(coarse[-1] - fine[-1]).max() > 1e-8
    np.testing.assert_allclose(run(quadrature="sparse"), fine, rtol=0, atol=1e-12)


# --- 2. linear-quadratic: Riccati ------------------------------------------------------------


def _lq(A, B, Q, R, domain, **kw) -> GhjbSolution:
    return solve(
        lambda x: A @ x,
        lambda x: B,
        Q,
        R,
        monomial_basis(A.shape[0], (2,)),
        domain,
        tol=1e-12,
        **kw,
    )


@pytest.mark.parametrize("u0", ["lqr", "gain"])
def test_double_integrators_match_riccati(u0: str) -> None:
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    Q, R = np.eye(4), 1e-4 * np.eye(2)
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K0 = None if u0 == "lqr" else np.array([[10.0, 5.0, 0.0, 0.0], [0.0, 0.0, 10.0, 5.0]])
    box = [(-1.0, 1.0), (-2.0, 2.0), (-0.5, 1.5), (-3.0, 1.0)]  # not centred on the origin
    sol = _lq(A, B, Q, R, box, u0=K0, f_batch=lambda X: X @ A.T)
    assert sol.converged and sol.iterations >= 1
    # relative 1e-8 in the max norm (observed ~1e-14)
    assert np.abs(sol.quadratic_matrix() - P).max() <= 1e-8 * np.abs(P).max()
    K = np.linalg.solve(R, B.T @ P)
    np.testing.assert_allclose(sol.linear_gain(), K, rtol=1e-6, atol=1e-6 * np.abs(K).max())
    assert np.abs(K).max() > 99  # gains about 100, as in the paper's planar case


def test_lq_with_every_quadrature_matches_riccati() -> None:
    """The LQ fixed point is in the span, so any rule with a nonsingular A gives it exactly."""
    A = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0], [1.0], [0.5]])
    Q, R = np.eye(3), np.array([[0.1]])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    box = [(-1.0, 2.0), (-1.0, 1.0), (-0.3, 0.7)]
    for quadrature in ("gauss", "sparse", "sobol"):
        sol = _lq(A, B, Q, R, box, quadrature=quadrature)
        assert sol.quadrature == quadrature
        assert np.abs(sol.quadratic_matrix() - P).max() <= 1e-8 * np.abs(P).max()


def test_random_linear_system_matches_riccati() -> None:
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3))
    B = rng.normal(size=(3, 1))
    C = rng.normal(size=(3, 3))
    Q = C.T @ C + 0.1 * np.eye(3)
    R = np.array([[2.0]])
    assert np.linalg.eigvals(A).real.max() > 0  # open loop unstable
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    sol = _lq(A, B, Q, R, [(-1.0, 2.0), (-1.0, 1.0), (-0.3, 0.7)])
    assert np.abs(sol.quadratic_matrix() - P).max() <= 1e-8 * np.abs(P).max()


# --- 3. manufactured nonlinear problem --------------------------------------------------------

ALPHA, RW = 0.5, 0.5
C_STAR = np.array([0.5, 0.2, 1.0, 0.25, 0.0, 0.1, 0.0, 0.0])  # basis (2, 4) in lex order


def _grad_v(X: np.ndarray) -> np.ndarray:
    """grad of V = x1^2/2 + x1 x2/5 + x2^2 + x1^4/4 + x1^2 x2^2/10."""
    x1, x2 = X[..., 0], X[..., 1]
    return np.stack(
        [x1 + 0.2 * x2 + x1**3 + 0.2 * x1 * x2**2, 0.2 * x1 + 2.0 * x2 + 0.2 * x1**2 * x2], axis=-1
    )


def _man_f(x: np.ndarray) -> np.ndarray:
    """f = (S(x) - alpha I) grad V, S skew: grad V' f = -alpha |grad V|^2."""
    d = _grad_v(x)
    s = 1.0 + 0.5 * np.sin(x[0])
    return np.array([s * d[1] - ALPHA * d[0], -s * d[0] - ALPHA * d[1]])


def _man_g(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0], [1.0 + 0.5 * np.cos(x[0])]])


def _man_cost(X: np.ndarray) -> np.ndarray:
    """l = -grad V.f + 1/4 grad V' g R^-1 g' grad V > 0 for x != 0."""
    d = _grad_v(X)
    gd = (1.0 + 0.5 * np.cos(X[:, 0])) * d[:, 1]
    return ALPHA * (d**2).sum(axis=1) + 0.25 * gd**2 / RW


def test_manufactured_problem_recovers_value_function() -> None:
    P = np.array([[0.5, 0.1], [0.1, 1.0]])
    M0 = np.array([[0.0, 0.0], [0.0, 1.5**2 / RW]])
    Q_lin = 4 * ALPHA * P @ P + P @ M0 @ P  # l(x) = x' Q_lin x + O(|x|^4), for the LQR u0
    box = [(-1.5, 1.5), (-1.0, 2.0)]
    sol = solve(
        _man_f, _man_g, Q_lin, RW, monomial_basis(2, (2, 4)), box, running_cost=_man_cost, tol=1e-10
    )
    assert sol.converged
    np.testing.assert_allclose(sol.coefficients, C_STAR, atol=1e-8)
    X = RNG.uniform([-1.5, -1.0], [1.5, 2.0], size=(20, 2))
    u_star = -0.5 / RW * (1.0 + 0.5 * np.cos(X[:, 0])) * _grad_v(X)[:, 1]
    np.testing.assert_allclose(sol.controls(X)[:, 0], u_star, atol=1e-8)
    assert np.abs(sol.hjb_residual(X)).max() < 1e-8


def test_negative_running_cost_is_refused() -> None:
    with pytest.raises(ProblemDefinitionError, match="running_cost"):
        np_solve(running_cost=lambda X: X[:, 0] ** 2 - X[:, 1] ** 2)


# --- 4. convergence behaviour ---------------------------------------------------------------------


def test_cost_non_increasing_and_history_recorded() -> None:
    sol = chain_solve(tol=1e-9)
    assert sol.converged and sol.iterations > 0
    assert sol.history.shape == (sol.iterations + 1, 10)
    np.testing.assert_array_equal(sol.history[-1], sol.coefficients)
    assert sol.step_norms[-1] <= 1e-9 and sol.step_norms.shape == (sol.iterations,)
    # mean of V over the box does not increase (tolerance 1e-9 relative)
    assert np.all(np.diff(sol.costs) <= 1e-9 * np.abs(sol.costs[:-1]))
    # from a poor (but stabilising) start the pointwise value decreases too
    K = np.array([[20.0, 8.0, 0.0, 0.0], [0.0, 0.0, 20.0, 8.0]])
    poor = chain_solve(u0=K, tol=1e-9)
    V = np.array([sol.basis.values(sol.rule.nodes) @ c for c in poor.history])
    assert np.all(np.diff(poor.costs) <= 1e-9 * np.abs(poor.costs[:-1]))
    assert np.all(V[1:] <= V[:-1] + 1e-9 * np.abs(V[:-1]).max())
    np.testing.assert_allclose(poor.coefficients, sol.coefficients, rtol=1e-7, atol=1e-9)
    assert sol.closed_loop_eigenvalues.real.max() < 0


def test_warm_start_and_callable_u0() -> None:
    sol = np_solve()
    warm = np_solve(u0=sol)
    assert warm.iterations == 1
    np.testing.assert_allclose(warm.coefficients, sol.coefficients, atol=1e-10)
    # continuation: a design on a small box starts the one on a larger box (same optimum)
    small = np_solve(domain=[(-0.3, 0.3), (-0.2, 0.2)])
    grown = np_solve(u0=small, domain=[(-1.2, 1.2), (-1.5, 1.5)])
    assert grown.converged and grown.initial_gain is None
    np.testing.assert_allclose(grown.coefficients, [0.5, 0.0, 1.0], atol=1e-6)
    calls = {"single": 0}

    def u0(x: np.ndarray) -> np.ndarray:
        calls["single"] += 1
        return np.array([-3.0 * x[1]])

    by_callable = np_solve(u0=u0)
    assert calls["single"] > 0 and by_callable.initial_gain is None
    np.testing.assert_allclose(by_callable.coefficients, [0.5, 0.0, 1.0], atol=1e-6)
    batched = np_solve(u0_batch=lambda X: -3.0 * X[:, 1:2])
    np.testing.assert_allclose(batched.history, by_callable.history, atol=1e-12)


def test_batched_model_is_used_instead_of_single_calls() -> None:
    def no_single(x: np.ndarray) -> np.ndarray:
        raise AssertionError("single-state call although a batch function was given")

    sol = solve(
        no_single,
        no_single,
        np.eye(2),
        1.0,
        monomial_basis(2, (2,)),
        NP_BOX,
        f_batch=np_f_batch,
        g_batch=np_g_batch,
        tol=1e-10,
    )
    np.testing.assert_allclose(sol.coefficients, [0.5, 0.0, 1.0], atol=1e-6)


def test_solution_evaluation_paths_agree() -> None:
    g = pendulum_chain(2)[1]
    for degrees, p in [((2,), 4), ((2, 4), 6)]:
        sol = chain_solve(degrees, tol=1e-8, nodes_per_dim=p)
        X = RNG.uniform(-1, 1, size=(6, 4))
        ctl = sol.controller()
        Rinv = np.linalg.inv(sol.problem.R)
        for x in X:
            # paper Eq. 28: u = -1/2 R^-1 g' grad V, written out
            u_ref = -0.5 * Rinv @ g(x).T @ sol.gradient(x)
            np.testing.assert_allclose(sol.control(x), u_ref, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(ctl(x), u_ref, rtol=1e-12, atol=1e-12)
            h = 1e-6
            fd = [(sol.value(x + h * e) - sol.value(x - h * e)) / (2 * h) for e in np.eye(4)]
            np.testing.assert_allclose(sol.gradient(x), fd, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(sol.controls(X), [sol.control(x) for x in X], atol=1e-12)
        np.testing.assert_allclose(sol.values(X), [sol.value(x) for x in X], atol=1e-12)
        np.testing.assert_allclose(sol.gradients(X), [sol.gradient(x) for x in X], atol=1e-12)
        if degrees == (2,):
            P = sol.quadratic_matrix()
            np.testing.assert_allclose(P, P.T)
            np.testing.assert_allclose([x @ P @ x for x in X], sol.values(X), atol=1e-12)


def test_no_aliasing_of_caller_arrays() -> None:
    Q = np.eye(2)
    box = np.array(NP_BOX)
    sol = solve(np_f, np_g, Q, 1.0, monomial_basis(2, (2,)), box, tol=1e-10)
    Q[0, 0] = 100.0
    box[0, 0] = -50.0
    assert sol.problem.Q[0, 0] == 1.0 and sol.problem.low[0] == -1.0
    with pytest.raises(ValueError):
        sol.coefficients[0] = 3.0
    with pytest.raises(AttributeError):
        sol.converged = False  # type: ignore[misc]


# --- 5. errors ---------------------------------------------------------------------------------


def test_non_stabilising_u0() -> None:
    with pytest.raises(NotStabilizingError) as info:
        np_solve(u0=np.zeros((1, 2)))
    assert info.value.eigenvalues.real.max() == pytest.approx((3 + np.sqrt(23)) / 2, rel=1e-6)
    with pytest.raises(NotStabilizingError):
        np_solve(u0=lambda x: np.array([0.0]))


def test_not_stabilisable_pair() -> None:
    with pytest.raises(NotStabilizingError, match="not stabilisable"):
        solve(
            lambda x: np.array([x[0], -x[1]]),
            lambda x: np.array([[0.0], [1.0]]),
            np.eye(2),
            1.0,
            monomial_basis(2, (2,)),
            NP_BOX,
        )


def test_nan_in_f_names_the_state() -> None:
    def f(x: np.ndarray) -> np.ndarray:
        return np.array([np.nan, 0.0]) if x[0] > 0.5 else np_f(x)

    with pytest.raises(GalerkinError, match=r"f returned a non-finite value at x = \[") as info:
        solve(f, np_g, np.eye(2), 1.0, monomial_basis(2, (2,)), NP_BOX)
    assert info.value.state[0] > 0.5
    assert info.value.problem is not None


def test_shape_errors_say_expected_and_found() -> None:
    basis = monomial_basis(2, (2,))
    with pytest.raises(ShapeError, match=r"Q: expected shape \(2, 2\), found \(3, 3\)"):
        solve(np_f, np_g, np.eye(3), 1.0, basis, NP_BOX)
    with pytest.raises(ShapeError, match=r"expected shape \(2, 1\), found \(2,\)"):
        solve(np_f, lambda x: np.array([0.0, 1.0]), np.eye(2), 1.0, basis, NP_BOX)
    with pytest.raises(ShapeError, match=r"domain: expected shape \(2, 2\), found \(3, 2\)"):
        solve(np_f, np_g, np.eye(2), 1.0, basis, [*NP_BOX, (-1.0, 1.0)])
    with pytest.raises(ShapeError, match=r"u0 \(gain K of u = -K x\): expected shape \(1, 2\)"):
        np_solve(u0=np.array([0.0, 3.0]))
    with pytest.raises(ShapeError, match=r"f_batch"):
        np_solve(f_batch=lambda X: X[:, :1])


def test_weight_matrix_checks() -> None:
    basis = monomial_basis(2, (2,))
    with pytest.raises(ProblemDefinitionError, match="symmetric"):
        solve(np_f, np_g, np.array([[1.0, 0.5], [0.0, 1.0]]), 1.0, basis, NP_BOX)
    with pytest.raises(ProblemDefinitionError, match="positive semi-definite"):
        solve(np_f, np_g, np.diag([1.0, -1.0]), 1.0, basis, NP_BOX)
    with pytest.raises(ProblemDefinitionError, match="positive definite"):
        solve(np_f, np_g, np.eye(2), 0.0, basis, NP_BOX)
    with pytest.raises(ProblemDefinitionError, match="equilibrium"):
        solve(lambda x: np_f(x) + 1.0, np_g, np.eye(2), 1.0, basis, NP_BOX)


def test_duplicate_basis_functions_are_singular() -> None:
    def values(X: np.ndarray) -> np.ndarray:
        return np.stack([X[:, 0] ** 2, X[:, 0] ** 2, X[:, 1] ** 2], axis=1)

    def gradients(X: np.ndarray) -> np.ndarray:
        G = np.zeros((X.shape[0], 3, 2))
        G[:, 0, 0] = G[:, 1, 0] = 2 * X[:, 0]
        G[:, 2, 1] = 2 * X[:, 1]
        return G

    basis = CustomBasis(2, values, gradients, names=("x1^2", "x1^2 again", "x2^2"))
    with pytest.raises(SingularGalerkinError, match="cond") as info:
        solve(np_f, np_g, np.eye(2), 1.0, basis, NP_BOX)
    assert info.value.condition > 1e12 and info.value.iteration == 0
    assert "x1^2" in str(info.value)


def test_inadmissible_box_diverges() -> None:
    """x' = x + 2 x^3: the LQR (k = 1 + sqrt 2) stabilises only |x| < 0.84, the box is [-1, 1]."""
    with pytest.raises(DivergenceError, match="not admissible") as info:
        solve(
            lambda x: x + 2 * x**3,
            lambda x: np.array([[1.0]]),
            np.eye(1),
            1.0,
            monomial_basis(1, (2,)),
            [(-1.0, 1.0)],
        )
    assert info.value.history.shape == (1, 1) and info.value.history[0, 0] < 0
    ok = solve(
        lambda x: x + 2 * x**3,
        lambda x: np.array([[1.0]]),
        np.eye(1),
        1.0,
        monomial_basis(1, (2,)),
        [(-0.5, 0.5)],
    )
    assert ok.converged and ok.coefficients[0] > 1 + np.sqrt(2) - 1e-9


def test_max_iter_raises_with_history_or_reports() -> None:
    with pytest.raises(DivergenceError, match="max_iter") as info:
        np_solve(max_iter=1, tol=1e-14)
    assert info.value.history.shape == (2, 3)
    sol = np_solve(max_iter=1, tol=1e-14, raise_on_failure=False)
    assert not sol.converged and "max_iter" in sol.message and sol.iterations == 1


# --- 6. the answer does not depend on the quadrature ------------------------------------------


def test_gauss_and_sobol_agree_on_four_state_problem() -> None:
    gauss = chain_solve(tol=1e-10, quadrature="gauss", nodes_per_dim=8)
    sobol = chain_solve(tol=1e-10, quadrature="sobol", n_points=2**14, seed=1)
    assert (gauss.quadrature, gauss.n_nodes, sobol.quadrature, sobol.n_nodes) == (
        "gauss",
        8**4,
        "sobol",
        2**14,
    )
    scale = np.abs(gauss.coefficients).max()
    # refined rules: 5e-4 relative in the max norm (observed ~1e-4)
    assert np.abs(gauss.coefficients - sobol.coefficients).max() <= 5e-4 * scale
    X = RNG.uniform([-1, -2, -1, -2], [1, 2, 1, 2], size=(200, 4))
    np.testing.assert_allclose(sobol.values(X), gauss.values(X), rtol=2e-3, atol=1e-3)
    # default rules (gauss 5^4 nodes, sobol 2^13): 1e-2 relative (observed ~2e-3)
    d_gauss = chain_solve(tol=1e-10, quadrature="gauss")
    d_sobol = chain_solve(tol=1e-10, quadrature="sobol")
    assert d_gauss.n_nodes == 625 and d_sobol.n_nodes == 2**13
    assert np.abs(d_gauss.coefficients - gauss.coefficients).max() <= 1e-2 * scale
    assert np.abs(d_sobol.coefficients - gauss.coefficients).max() <= 1e-2 * scale


# --- 7. the solution checks itself; options validate -------------------------------------------


def test_solution_residual_and_is_converged() -> None:
    sol = np_solve()
    # residual() recomputes from the coefficients alone: equal to the solve's own figure
    assert sol.residual() == pytest.approx(sol.residual_relative, rel=1e-9, abs=1e-15)
    X = RNG.uniform(-1, 1, size=(30, 2))
    assert sol.residual(X) < 1e-8  # the exact value function is in the span
    assert sol.is_converged() and sol.is_converged(residual_rtol=1e-8)
    assert sol.value_min.shape == (sol.iterations + 1,) and sol.value_min.min() >= -1e-12
    chain = chain_solve(tol=1e-8)
    r = chain.residual()
    assert r == pytest.approx(chain.residual_relative, rel=1e-9)
    assert chain.is_converged(residual_rtol=2 * r) and not chain.is_converged(residual_rtol=r / 2)
    stopped = np_solve(max_iter=1, tol=1e-14, raise_on_failure=False)
    assert not stopped.is_converged()


def test_options_and_specs_validate() -> None:
    with pytest.raises(ProblemDefinitionError, match=r"\[tol\]"):
        GhjbOptions(tol=0.0)
    with pytest.raises(ProblemDefinitionError, match=r"\[max_iter\]"):
        GhjbOptions(max_iter=0)
    with pytest.raises(ProblemDefinitionError, match="'nodes' or 'tensor'"):
        GhjbOptions(assembly="dense")  # type: ignore[arg-type]
    with pytest.raises(ProblemDefinitionError, match="auto, gauss, sparse, sobol"):
        QuadratureSpec(kind="simpson")  # type: ignore[arg-type]
    with pytest.raises(ProblemDefinitionError, match=r"\[nodes_per_dim\]"):
        QuadratureSpec(nodes_per_dim=0)
    problem = GhjbProblem(np_f, np_g, np.eye(2), 1.0, monomial_basis(2, (2,)), NP_BOX)
    with pytest.raises(ProblemDefinitionError, match="must be a GhjbOptions"):
        solve_ghjb(problem, options={"tol": 1e-6})  # type: ignore[arg-type]
    with pytest.raises(ProblemDefinitionError, match="must be a GhjbProblem"):
        solve_ghjb((np_f, np_g))  # type: ignore[arg-type]
    with pytest.raises(ProblemDefinitionError, match=r"\[basis\]"):
        GhjbProblem(np_f, np_g, np.eye(2), 1.0, [(2,)], NP_BOX)  # type: ignore[arg-type]
    with pytest.warns(UserWarning, match="does not contain the origin"):
        GhjbProblem(np_f, np_g, np.eye(2), 1.0, monomial_basis(2, (2,)), [(0.1, 1.0), (-1, 1)])


# --- 8. closed form: the GHJB controller of a linear plant is the LQR --------------------------

_M1, _M2, _COS = 3.0, 1.25, 0.6  # carriage, slider [kg]; cosine between the two slide axes


def _two_slides_urdf(folder) -> str:
    """Two prismatic joints in the horizontal plane, the second slide at an angle to the first:
    M = [[m1 + m2, m2 c], [m2 c, m2]] is constant and gravity does no work, so the error dynamics
    is exactly linear, e'' = M^-1 du."""
    inertia = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    limit = '<limit effort="100" velocity="2" lower="-1" upper="1"/>'
    text = f"""<robot name="two_slides">
  <link name="base"/>
  <link name="carriage"><inertial><mass value="{_M1}"/>{inertia}</inertial></link>
  <link name="slider"><inertial><mass value="{_M2}"/>{inertia}</inertial></link>
  <link name="ee"/>
  <joint name="jx" type="prismatic"><parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/>{limit}</joint>
  <joint name="jy" type="prismatic"><parent link="carriage"/><child link="slider"/>
    <axis xyz="{_COS} {np.sqrt(1 - _COS**2)} 0"/>{limit}</joint>
  <joint name="tool" type="fixed"><parent link="slider"/><child link="ee"/></joint>
</robot>
"""
    path = folder / "two_slides.urdf"
    path.write_text(text)
    return str(path)


def test_ghjb_controller_equals_lqr_on_a_linear_plant(tmp_path) -> None:
    """Quadratic basis, linear plant: the GHJB command is the Riccati LQR's, -R^-1 B'P e, at
    random states and times (1e-9 relative: the fixed point is in the span, so the Galerkin
    error is round-off), and the feed-forward is M qddot_d."""
    from dlcc_pin.constraints import ConstraintSet, FrameTask
    from dlcc_pin.controllers import LqrController
    from dlcc_pin.ghjb_controller import GhjbController, GhjbDesignOptions
    from dlcc_pin.motion import solve_desired_motion
    from dlcc_pin.reduced import ReducedModel
    from dlcc_pin.robot import load_robot
    from dlcc_pin.trajectory import StraightLine

    robot = load_robot(_two_slides_urdf(tmp_path), base="fixed", ee_frame="ee")
    cset = ConstraintSet(robot, [FrameTask(StraightLine((0.0, 0.0), (0.3, -0.2), 1.0), ("x", "y"))])
    motion = solve_desired_motion(cset, np.zeros(2), 1.0, 0.05)
    plant = ReducedModel(robot, motion, ["jx", "jy"], cset)
    Q, R = np.diag([1.0, 2.0, 0.5, 0.3]), np.diag([1e-2, 3e-2])
    ghjb = GhjbController(plant, Q, R, GhjbDesignOptions(design_times=(0.0, 0.6)))
    lqr = LqrController(plant, Q, R, design_times=(0.0,))
    # the reference, from the masses alone
    M = np.array([[_M1 + _M2, _M2 * _COS], [_M2 * _COS, _M2]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    B = np.vstack([np.zeros((2, 2)), np.linalg.inv(M)])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    assert all(s.converged for s in ghjb.solutions)
    ghjb.prepare(motion.t, plant)
    lqr.prepare(motion.t, plant)
    x_d = np.concatenate([motion.q, motion.qdot], axis=1)
    half = np.array([0.05, 0.05, 0.5, 0.5])  # the default error box
    for k in RNG.integers(0, len(motion.t), 8):
        e = RNG.uniform(-1.0, 1.0, 4) * half
        u_ff = M @ motion.qddot[k]
        np.testing.assert_allclose(ghjb.command(k, x_d[k]), u_ff, rtol=0, atol=1e-9)
        du = ghjb.command(k, x_d[k] + e) - u_ff
        scale = np.abs(K @ e).max()
        np.testing.assert_allclose(du, -K @ e, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(lqr.command(k, x_d[k] + e) - u_ff, -K @ e, atol=1e-7 * scale)


# --- the quadrature check (converge_quadrature) ------------------------------------------------


def test_policy_evaluation_in_chunks_is_the_iterations_last_solve() -> None:
    """The check's own evaluation, on the design's rule, gives the design's coefficients."""
    from dlcc_pin.ghjb import _policy_coefficients

    sol = chain_solve(tol=1e-8, quadrature="sobol", n_points=2**10)
    c = _policy_coefficients(sol.problem, sol.history[-2], None, sol.rule, 1e12, chunk=100)
    assert np.abs(c - sol.coefficients).max() <= 1e-9 * np.abs(sol.coefficients).max()


def test_an_exact_rule_is_converged_against_its_coarser_neighbour() -> None:
    """A linear-quadratic problem on the default Gauss rule (exact): the coarser rule gives
    the same coefficients, the design is kept bit for bit, and it is the Riccati solution."""
    from dlcc_pin.ghjb import converge_quadrature

    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    sol = _lq(A, B, np.eye(2), 0.1 * np.eye(1), [(-1.0, 1.0), (-2.0, 2.0)])
    kept, check = converge_quadrature(sol)
    assert kept is sol and check.converged and check.how == "coarser"
    assert check.nodes[0] == sol.n_nodes and check.nodes[1] < sol.n_nodes
    assert check.difference < 1e-10
    P = scipy.linalg.solve_continuous_are(A, B, np.eye(2), 0.1 * np.eye(1))
    assert np.abs(kept.quadratic_matrix() - P).max() <= 1e-8 * np.abs(P).max()


def test_a_coarse_sobol_rule_is_refined_until_two_rules_agree() -> None:
    """The pendulum chain on 64 Sobol points: the check refines (more nodes, a new design)
    until the last comparison is within tol; the refined coefficients are closer to those of
    a fine Gauss rule (the reference) than the coarse ones were."""
    from dlcc_pin.ghjb import converge_quadrature

    coarse = chain_solve(tol=1e-8, quadrature="sobol", n_points=2**6)
    fine = chain_solve(tol=1e-8, quadrature="gauss", nodes_per_dim=7)
    refined, check = converge_quadrature(coarse, tol=1e-3)
    assert check.converged and check.how == "finer" and check.difference <= 1e-3
    assert check.used_nodes > coarse.n_nodes and refined is not coarse
    assert check.differences[0] > 1e-3  # the 64-point design was not converged

    def err(s):
        return np.abs(s.coefficients - fine.coefficients).max() / np.abs(fine.coefficients).max()

    assert err(refined) < 0.5 * err(coarse)


def test_a_spent_budget_is_reported_not_hidden() -> None:
    from dlcc_pin.ghjb import converge_quadrature

    coarse = chain_solve(tol=1e-8, quadrature="sobol", n_points=2**6)
    _, check = converge_quadrature(coarse, tol=1e-12, max_nodes=2**8)
    assert not check.converged and "beyond the budget" in check.note
    assert "NOT converged" in check.summary()
    assert check.to_dict()["converged"] is False
