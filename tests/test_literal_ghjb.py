"""The literal GHJB feedback (paper Eq. 19, 33) and the theory's checks (docs/results.md,
"The literal GHJB feedback"; study script docs/literal_ghjb_study.py).

References: closed-form value functions (Nevistic-Primbs; the cubic system x' = x + 2x^3 + u
with V = p x^2, whose decrease region is |x| < sqrt((p - 1) / 2)); the error model's own
callables (g_e of ReducedModel.error_dynamics) for the law as designed; the LQR of the same
linearisation for the feedback-only payload.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.basis import monomial_basis
from dlcc_pin.errors import ProblemDefinitionError, ScenarioError, ShapeError
from dlcc_pin.ghjb import GhjbOptions, GhjbProblem, solve_ghjb
from dlcc_pin.ghjb_controller import GhjbController, GhjbDesignOptions
from dlcc_pin.quadrature import QuadratureSpec

RNG = np.random.default_rng(7)


def _np_problem(box=((-1.0, 1.0), (-1.0, 1.0))):
    """Nevistic-Primbs: V* = 0.5 x1^2 + x2^2, u* = -(cos 2x1 + 2) x2 (tests/test_ghjb.py)."""

    def f(x):
        c = np.cos(2 * x[0]) + 2
        return np.array([-x[0] + x[1], -0.5 * x[0] - 0.5 * x[1] * (1 - c**2)])

    def g(x):
        return np.array([[0.0], [np.cos(2 * x[0]) + 2]])

    return GhjbProblem(f, g, np.eye(2), np.eye(1), monomial_basis(2, (2,)), box)


def _cubic_solution(half_width: float):
    problem = GhjbProblem(
        lambda x: x + 2 * x**3,
        lambda x: np.array([[1.0]]),
        np.eye(1),
        np.eye(1),
        monomial_basis(1, (2,)),
        [(-half_width, half_width)],
    )
    return solve_ghjb(problem, options=GhjbOptions(tol=1e-10))


# --- the Lyapunov check ------------------------------------------------------------------------


def test_lyapunov_check_holds_for_the_exact_value_function() -> None:
    sol = solve_ghjb(_np_problem(), options=GhjbOptions(tol=1e-10))
    X = RNG.uniform(-1, 1, size=(500, 2))
    chk = sol.lyapunov_check(X)
    assert chk.holds and chk.nonpositive_fraction == 0.0 and chk.nondecreasing_fraction == 0.0
    # dV/dt along f + g u* equals -(x'x + u*^2) for the exact solution (HJB, Eq. 18-19)
    u = -(np.cos(2 * X[:, 0]) + 2) * X[:, 1]
    np.testing.assert_allclose(chk.decrease, -(X**2).sum(axis=1) - u**2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(chk.values, 0.5 * X[:, 0] ** 2 + X[:, 1] ** 2, rtol=1e-6)
    assert np.all(np.isnan(chk.nonpositive_location))


def test_lyapunov_check_finds_the_analytic_region_where_v_stops_decreasing() -> None:
    """x' = x + 2x^3 + u, V = p x^2, u = -p x: dV/dt = 2p x^2 (1 - p + 2x^2) >= 0 exactly
    where x^2 >= (p - 1)/2; designed on [-0.5, 0.5] (admissible, p = 3.04), checked on
    [-1.5, 1.5]."""
    sol = _cubic_solution(0.5)
    p = float(sol.coefficients[0])
    X = np.linspace(-1.5, 1.5, 2001)[:, None]  # includes the origin (never counted)
    chk = sol.lyapunov_check(X)
    expected = (X[:, 0] ** 2 >= (p - 1.0) / 2.0) & (X[:, 0] != 0.0)
    np.testing.assert_array_equal((chk.decrease >= 0.0) & (X[:, 0] != 0.0), expected)
    assert chk.decrease[1000] == 0.0 and chk.values[1000] == 0.0
    assert chk.nondecreasing_fraction == pytest.approx(expected.mean(), abs=1e-12)
    assert chk.nonpositive_fraction == 0.0 and not chk.holds
    # the bad points: |x| from r = sqrt((p - 1)/2) = 1.01 to 1.5; the location is in units of
    # the design box's half width 0.5
    r = math.sqrt((p - 1) / 2)
    assert 1.0 < r < 1.5 and 0.1 < expected.mean() < 0.5
    assert chk.nondecreasing_location[0] == pytest.approx((1.5 + r) / 2 / 0.5, abs=5e-3)
    assert abs(chk.worst_decrease_point[0]) == pytest.approx(1.5)
    with pytest.raises(ShapeError):
        sol.lyapunov_check(np.zeros((3, 2)))


# --- the planar case ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def literal(planar_scenario, planar_study):
    """The planar study, feedback only, designed once for the empty robot, GHJB controller."""
    from dlcc_pin.scenario import build_study

    sc = planar_scenario.with_overrides(feedforward=False, payload_aware=False)
    return build_study(sc, motion=planar_study.motion)


def _design(model, box, degrees, payload=0.0):
    if payload:
        model = model.with_robot(model.robot.with_payload(payload))
    f, g, fb, gb = model.error_dynamics(0.0)
    problem = GhjbProblem(
        f, g, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, degrees), box,
        f_batch=fb, g_batch=gb,
    )
    opts = GhjbOptions(tol=1e-2, raise_on_failure=False)
    return solve_ghjb(problem, quadrature=QuadratureSpec(), options=opts)


def _box(hp, hv):
    return [(-hp, hp)] * 2 + [(-hv, hv)] * 2


def test_design_law_is_minus_half_rinv_ge_grad_v(literal) -> None:
    """input_matrix='design': du = -1/2 R^-1 g_e(e)' grad V(e) with g_e of the frozen error model
    (ReducedModel.error_dynamics at t* = 0), at any time along the motion; 'actual' differs
    from it away from the design configuration and agrees at t = 0."""
    model = literal.empty
    opts = GhjbDesignOptions(feedforward=False, input_matrix="design")
    design = GhjbController(model, 1.0, 1e-4, opts)
    actual = GhjbController(model, 1.0, 1e-4, GhjbDesignOptions(feedforward=False))
    times = np.linspace(0.0, 12.0, 49)
    for c in (design, actual):
        c.prepare(times)
    g_e = model.error_dynamics(0.0)[1]
    sol = design.solutions[0]
    x_d = model.desired_state(times)[0]
    for k in (0, 8, 20):
        e = RNG.uniform(-0.02, 0.02, 4)
        ref = -0.5 * np.linalg.solve(design.R, g_e(e).T @ sol.gradient(e))
        np.testing.assert_allclose(design.command(k, x_d[k] + e), ref, rtol=1e-9, atol=1e-9)
        same = np.allclose(actual.command(k, x_d[k] + e), ref, rtol=1e-6)
        assert same == (k == 0), k  # theta2 = pi/2 at t = 0 only (t = 2 s: 0.56 rad)
    assert design.describe()["input_matrix"] == "design"


def test_design_law_needs_one_design_time() -> None:
    with pytest.raises(ProblemDefinitionError, match="one design time"):
        GhjbDesignOptions(input_matrix="design", design_times=(0.0, 1.0))
    with pytest.raises(ProblemDefinitionError, match="actual, design"):
        GhjbDesignOptions(input_matrix="plant")


def test_design_law_with_a_schedule_is_a_scenario_error(planar_scenario) -> None:
    with pytest.raises(ScenarioError, match=r"controller\.input_matrix"):
        planar_scenario.with_overrides(input_matrix="design", design_times=(0.0, 6.0))


def test_feedback_only_law_as_designed_carries_the_lqr_payload(literal) -> None:
    """The shipped (actual-configuration) law leaves the 1 cm tube at 0 kg (t = 2.16 s); the law
    as designed stays within it at 2.68 kg, the LQR start's feedback-only DLCC, over the first
    7 s of the motion (the LQR binds at t = 6.5 s; the full search is in docs/results.md)."""
    import dataclasses

    from dlcc_pin.reduced import ReducedModel
    from dlcc_pin.scenario import build_study

    shipped = literal.problem.simulate(0.0)
    assert not shipped.feasible and shipped.violation.constraint == "tracking"
    assert shipped.violation.time < 3.0
    m = literal.motion
    n = round(7.0 / m.dt) + 1
    fields = ("t", "q", "qdot", "qddot", "qddot_left", "ee", "condition")
    fields += ("holonomic_residual", "nonholonomic_residual", "velocity_residual")
    short = dataclasses.replace(m, **{f: getattr(m, f)[:n] for f in fields})
    study = build_study(literal.scenario.with_overrides(input_matrix="design"), motion=m)
    problem = study.problem
    problem.empty = ReducedModel(literal.robot, short, ("joint1", "joint2"))
    as_designed = problem.simulate(2.68)
    assert as_designed.t[-1] == pytest.approx(7.0)
    assert as_designed.feasible and as_designed.completed
    assert as_designed.max_tracking_error < 0.01


def test_quartic_terms_make_the_payload_aware_design_converge_on_the_wider_box(literal) -> None:
    """+-0.2 rad, +-1 rad/s at 3.46 kg (the payload-aware row's failure): the quadratic basis
    oscillates to max_iter; with the quartic terms it converges, V > 0 and dV/dt < 0 at 4096
    independent points."""
    from scipy.stats import qmc

    box = _box(0.2, 1.0)
    quad = _design(literal.empty, box, (2,), payload=3.46)
    assert not quad.converged and "max_iter" in quad.message
    quart = _design(literal.empty, box, (2, 4), payload=3.46)
    assert quart.converged and quart.iterations <= 5
    X = qmc.scale(qmc.Sobol(4, seed=1).random(4096), [b[0] for b in box], [b[1] for b in box])
    assert quart.lyapunov_check(X).holds


def test_wide_box_quadratic_design_loses_positivity(literal) -> None:
    """+-0.5 rad, +-2 rad/s, empty robot: the quadratic iterate V^(1) is negative on average
    (u^(1) not admissible on the box), the quartic design converges."""
    quad = _design(literal.empty, _box(0.5, 2.0), (2,))
    assert not quad.converged and "negative on average" in quad.message
    quart = _design(literal.empty, _box(0.5, 2.0), (2, 4))
    assert quart.converged


# --- the claims of docs/results.md, "The literal GHJB feedback", sections 3 and 5 ------------

EQ44 = [(-3 * math.pi, 3 * math.pi), (0.1, 3.0), (-4.0, 4.0), (-4.0, 4.0)]


def _check_set(box):
    from scipy.stats import qmc

    lo, hi = [b[0] for b in box], [b[1] for b in box]
    return qmc.scale(qmc.Sobol(4, seed=1).random(4096), lo, hi)


def test_gauss_and_sobol_agree_on_the_wider_box(literal) -> None:
    """+-0.2 rad, +-1 rad/s, empty robot: Gauss 5^4 and Sobol 2^13 give the same iteration count
    and coefficients within 1 % (the quadrature is not the lever)."""
    model = literal.empty
    f, g, fb, gb = model.error_dynamics(0.0)
    box = _box(0.2, 1.0)
    problem = GhjbProblem(f, g, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, (2,)), box,
                          f_batch=fb, g_batch=gb)
    opts = GhjbOptions(tol=1e-2)
    gauss = solve_ghjb(problem, quadrature=QuadratureSpec(kind="gauss"), options=opts)
    sobol = solve_ghjb(problem, quadrature=QuadratureSpec(kind="sobol"), options=opts)
    assert gauss.is_converged() and sobol.is_converged()
    assert gauss.iterations == sobol.iterations
    scale = np.abs(gauss.coefficients).max()
    assert np.abs(gauss.coefficients - sobol.coefficients).max() < 1e-2 * scale


def test_continuation_with_the_quadratic_basis_fails_where_a_direct_design_converges(
    literal,
) -> None:
    """Growing the box from the default towards +-1/+-4 in 6 steps, the warm-started quadratic
    design fails at the first step (+-0.21/+-1.08) while a direct design on +-0.2/+-1 converges:
    continuation is no lever here."""
    model = literal.empty
    f, g, fb, gb = model.error_dynamics(0.0)
    basis = monomial_basis(4, (2,))

    def problem(box):
        return GhjbProblem(f, g, np.eye(4), 1e-4 * np.eye(2), basis, box, f_batch=fb,
                           g_batch=gb)

    opts = GhjbOptions(tol=1e-2, raise_on_failure=False)
    start = solve_ghjb(problem(_box(0.05, 0.5)), options=opts)
    assert start.is_converged()
    hp, hv = 0.05 + (1.0 - 0.05) / 6, 0.5 + (4.0 - 0.5) / 6
    warm = solve_ghjb(problem(_box(hp, hv)), start, options=opts)
    assert not warm.converged and "negative on average" in warm.message
    assert solve_ghjb(problem(_box(0.2, 1.0)), options=opts).is_converged()


def test_an_initial_controller_admissible_on_the_whole_box_does_not_help(literal) -> None:
    """+-1 rad, +-4 rad/s: the feedback-linearising u0 (closed loop e_v' = -M0^-1 K e, linear and
    stable everywhere, same linearisation as the LQR) still ends with a V^(i) negative on average:
    the improved controller, not u0, loses admissibility."""
    from dlcc_pin.controllers import linearize_error_dynamics
    from dlcc_pin.lqr import lqr_gain

    model = literal.empty
    f, g, fb, gb = model.error_dynamics(0.0)
    A, B = linearize_error_dynamics(model, 0.0)
    K = lqr_gain(A, B, np.eye(4), 1e-4 * np.eye(2))[0]
    Kacc = B[2:] @ K

    def u0(E):
        F, G = fb(E), gb(E)
        acc = -(E @ Kacc.T) - F[:, 2:]
        return np.linalg.solve(G[:, 2:, :], acc[..., None])[..., 0]

    E = RNG.uniform(-1, 1, (20, 4)) * [1.0, 1.0, 4.0, 4.0]  # the closed loop of u0 is linear
    closed = fb(E) + np.einsum("pam,pm->pa", gb(E), u0(E))
    np.testing.assert_allclose(closed[:, 2:], -(E @ Kacc.T), rtol=1e-8, atol=1e-8)
    problem = GhjbProblem(f, g, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, (2,)),
                          _box(1.0, 4.0), f_batch=fb, g_batch=gb)
    sol = solve_ghjb(problem, u0_batch=u0, options=GhjbOptions(tol=1e-2, raise_on_failure=False))
    assert sol.costs[0] > 0  # the cost of u0 itself is positive on average
    assert not sol.converged and "negative on average" in sol.message


def test_eq44_as_stated_meets_the_step_test_without_a_lyapunov_function(literal) -> None:
    """The paper's Eq. 44 box on the absolute state regulated to x = 0 (theta2 = 0 outside the
    box): the quadratic design meets delta = 1e-2, but V <= 0 on over 10 % of the box and the
    law's linearisation at its own origin is not Hurwitz; shifted to the initial configuration
    it fails outright."""
    model = literal.empty
    f_e, g_e, fb_e, gb_e = model.error_dynamics(0.0)
    f, g, fb, gb = model.state_dynamics(0.0)
    x_d, xdot_d = model.desired_state(0.0)
    u_ff = model.feedforward(np.array([0.0]))[0]
    # the absolute model against the error model: f(x) = f_e(x - x_d) - g u_ff + xdot_d
    X = RNG.uniform(-1, 1, (5, 4)) + x_d
    ref = fb_e(X - x_d) - np.einsum("qam,m->qa", gb_e(X - x_d), u_ff) + xdot_d
    np.testing.assert_allclose(fb(X), ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(gb(X), gb_e(X - x_d), rtol=1e-12)
    np.testing.assert_allclose(f(np.zeros(4)), 0.0, atol=1e-9)  # an equilibrium (at rest)
    with pytest.warns(UserWarning, match="does not contain the origin"):
        problem = GhjbProblem(f, g, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, (2,)), EQ44,
                              f_batch=fb, g_batch=gb)
    opts = GhjbOptions(tol=1e-2, raise_on_failure=False)
    sol = solve_ghjb(problem, options=opts)
    assert sol.converged and not sol.is_converged()
    assert np.any(sol.closed_loop_eigenvalues.real >= 0)
    assert sol.lyapunov_check(_check_set(EQ44)).nonpositive_fraction > 0.1
    shifted = np.array(EQ44) - x_d[:, None]
    problem = GhjbProblem(f_e, g_e, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, (2,)),
                          shifted, f_batch=fb_e, g_batch=gb_e)
    sol = solve_ghjb(problem, options=opts)
    assert not sol.converged and "negative on average" in sol.message
