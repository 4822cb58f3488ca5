r"""Nonlinear optimal feedback by successive Galerkin approximation of the GHJB equation.

The system is control affine (paper Eq. 16) and the cost quadratic in u (Eq. 17)::

    x' = f(x) + g(x) u,        J = integral_0^inf ( l(x) + u' R u ) dt,     l(x) = x' Q x.

Successive approximation (paper Fig. 1): starting from an admissible ``u^(0)``, solve the
*generalised* HJB equation (GHJB, Eq. 20) for the cost of the current controller,

    grad V^(i)' (f + g u^(i)) + l + u^(i)' R u^(i) = 0,                        (Eq. 20)

then improve the controller with Eq. 19 / 28,

    u^(i+1) = -1/2 R^-1 g' grad V^(i).                                       (Eq. 28)

Galerkin projection (Eq. 21-22): with ``V = c' Phi(x)`` and weights ``phi_j`` on the box Omega,

    sum_k [ integral phi_j grad phi_k . (f + g u) dx ] c_k = - integral (l + u'Ru) phi_j dx,

i.e. ``A c = b`` (Eq. 23, 30). Eq. 27 of the paper is garbled; the system above is derived
directly from Eq. 20-22. Inserting Eq. 28 with the previous coefficients ``cbar`` and
``M(x) = g R^-1 g'`` gives ``g u = -1/2 M grad V`` and ``u'Ru = 1/4 grad V' M grad V``, so

    A = A_f - 1/2 sum_l cbar_l G_l,       b = b_l - 1/4 sum_l cbar_l G_l cbar,   (Eq. 23-29)
    A_f[j, k]    = integral phi_j grad phi_k . f,                            (Eq. 24)
    b_l[j]       = - integral l phi_j,                                       (Eq. 26, sign fixed)
    G_l[j, k]    = integral phi_j grad phi_k' M grad phi_l.                   (Eq. 29)

Everything that does not depend on ``c`` (f, g, M, basis values and gradients at the quadrature
nodes, A_f, b_l) is computed once. Each iteration is then a few dense products over the nodes
(``assembly="nodes"``, O(N_q N (N + n)) flops) or, with ``assembly="tensor"``, two contractions of
the precomputed tensor G (O(N^3) flops per iteration, O(N_q N^2 (N + n)) once). See docs/ghjb.md.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg

from .basis import Basis, CustomBasis, MonomialBasis, monomial_basis
from .errors import (
    ControllerError,
    DivergenceError,
    GalerkinError,
    NotStabilizingError,
    ProblemDefinitionError,
    ShapeError,
    SingularGalerkinError,
)
from .quadrature import QuadratureRule, box_from_domain, make_rule

__all__ = [
    "Basis",
    "CustomBasis",
    "GhjbProblem",
    "GhjbSolution",
    "MonomialBasis",
    "lqr_at_origin",
    "monomial_basis",
    "solve_ghjb",
]

ArrayFn = Callable[[np.ndarray], np.ndarray]

_FD_STEP = 6.0e-6  # central differences: ~ eps^(1/3), times the half-width of the box


# --- the problem -----------------------------------------------------------------------------


def _check_matrix(name: str, M: Any, n: int, *, definite: bool) -> np.ndarray:
    """Copy of a symmetric weight matrix (n, n); PSD (Q) or PD (R) checked."""
    A = np.array(M, dtype=float)
    if A.ndim == 0 and n == 1:
        A = A.reshape(1, 1)
    if A.shape != (n, n):
        raise ShapeError(name, (n, n), A.shape)
    if not np.all(np.isfinite(A)):
        raise ProblemDefinitionError("has non-finite entries", name, A)
    scale = max(1.0, float(np.abs(A).max()))
    asym = float(np.abs(A - A.T).max())
    if asym > 1e-10 * scale:
        raise ProblemDefinitionError(
            f"must be symmetric, max |{name} - {name}'| = {asym:.3g}", name, A
        )
    A = 0.5 * (A + A.T)
    lam = np.linalg.eigvalsh(A)
    if definite and lam[0] <= 0.0:
        raise ProblemDefinitionError(f"must be positive definite, eigenvalues {lam}", name, A)
    if not definite and lam[0] < -1e-10 * scale:
        raise ProblemDefinitionError(f"must be positive semi-definite, eigenvalues {lam}", name, A)
    A.setflags(write=False)
    return A


def _frozen(a: Any, dtype: Any = float) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class GhjbProblem:
    """The optimal control problem of paper Eq. 16-17 on the box ``[low, high]``.

    ``f(x) -> (n,)`` and ``g(x) -> (n, m)`` take one state; the optional ``f_batch(X) -> (P, n)``
    and ``g_batch(X) -> (P, n, m)`` take many at once and are preferred when given.
    ``running_cost(X) -> (P,)`` (batched) replaces ``l(x) = x' Q x`` when given; Q is then used
    only for the LQR initial controller. Every callable receives a private copy of the points.
    """

    f: ArrayFn
    g: ArrayFn
    Q: np.ndarray
    R: np.ndarray
    basis: Basis
    low: np.ndarray
    high: np.ndarray
    running_cost: ArrayFn | None = None
    f_batch: ArrayFn | None = None
    g_batch: ArrayFn | None = None

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.Q.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.R.shape[0])

    def _evaluate(
        self,
        name: str,
        single: ArrayFn | None,
        batch: ArrayFn | None,
        X: np.ndarray,
        tail: tuple[int, ...],
    ) -> np.ndarray:
        P = X.shape[0]
        if batch is not None:
            out = np.array(batch(X.copy()), dtype=float)
            if out.shape != (P, *tail):
                raise ShapeError(f"{name}_batch(X) with X {X.shape}", (P, *tail), out.shape)
        else:
            assert single is not None
            out = np.empty((P, *tail))
            for p in range(P):
                v = np.asarray(single(X[p].copy()), dtype=float)
                if v.shape != tail:
                    raise ShapeError(f"{name}(x)", tail, v.shape)
                out[p] = v
        bad = ~np.isfinite(out.reshape(P, -1)).all(axis=1)
        if bad.any():
            p = int(np.argmax(bad))
            exc = GalerkinError(
                f"{name} returned a non-finite value at x = {X[p].tolist()} "
                f"(point {p} of {P}, {int(bad.sum())} such points): {out[p].tolist()}",
                problem=self,
            )
            exc.state = X[p].copy()  # type: ignore[attr-defined]
            raise exc
        return out

    def drift(self, X: np.ndarray) -> np.ndarray:
        """``f`` at points X (P, n): array (P, n)."""
        return self._evaluate("f", self.f, self.f_batch, np.asarray(X, float), (self.n,))

    def input_matrix(self, X: np.ndarray) -> np.ndarray:
        """``g`` at points X (P, n): array (P, n, m)."""
        return self._evaluate("g", self.g, self.g_batch, np.asarray(X, float), (self.n, self.m))

    def cost(self, X: np.ndarray) -> np.ndarray:
        """Running state cost ``l`` at points X (P, n): ``x' Q x`` or ``running_cost(X)``."""
        X = np.asarray(X, float)
        if self.running_cost is None:
            return np.einsum("pa,ab,pb->p", X, self.Q, X)
        return self._evaluate("running_cost", None, self.running_cost, X, ())

    def linearization(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)``: Jacobian of f at the origin (central differences) and ``g(0)``.

        The step in state a is ``6e-6 * (high_a - low_a) / 2``.
        """
        n = self.n
        h = _FD_STEP * 0.5 * (self.high - self.low)
        X = np.vstack([np.diag(h), -np.diag(h), np.zeros((1, n))])
        F = self.drift(X)
        A = (F[:n] - F[n : 2 * n]).T / (2.0 * h[None, :])
        B = self.input_matrix(np.zeros((1, n)))[0]
        return A, B


# --- LQR and admissibility of u0 ---------------------------------------------------------------


def _check_stabilizable(A: np.ndarray, B: np.ndarray) -> None:
    """PBH test: every eigenvalue with Re >= 0 must be controllable."""
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    scale = max(1.0, float(np.abs(np.hstack([A, B])).max()))
    for lam in eig[eig.real >= 0.0]:
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B.astype(complex)]), compute_uv=False)
        if sv[-1] <= 1e-9 * scale:
            raise NotStabilizingError(
                f"(A, B) of the linearisation at the origin is not stabilisable: the eigenvalue "
                f"{lam:.6g} of A is uncontrollable (PBH rank test), so no controller, and no "
                f"LQR initial controller, stabilises the origin; open-loop eigenvalues {eig}",
                eigenvalues=eig,
            )


def lqr_at_origin(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """LQR gain ``K = R^-1 B' P`` and Riccati solution P for ``(A, B, Q, R)``.

    Raises :class:`~dlcc_pin.errors.NotStabilizingError` if (A, B) is not stabilisable or the
    Riccati equation has no stabilising solution (e.g. (Q, A) not detectable).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    _check_stabilizable(A, B)
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NotStabilizingError(
            f"the LQR design at the origin failed ({exc}); is (Q, A) detectable?",
            eigenvalues=np.linalg.eigvals(A),
        ) from exc
    K = np.linalg.solve(R, B.T @ P)
    return K, 0.5 * (P + P.T)


def _check_hurwitz(A: np.ndarray, B: np.ndarray, K: np.ndarray, what: str) -> np.ndarray:
    eig = np.linalg.eigvals(A - B @ K)
    if not np.all(eig.real < 0.0):
        raise NotStabilizingError(
            f"{what} does not stabilise the linearisation at the origin: "
            f"max Re eig(A - B K) = {eig.real.max():.6g} >= 0; eigenvalues of A - B K: {eig}; "
            f"open-loop eigenvalues: {np.linalg.eigvals(A)}",
            eigenvalues=eig,
        )
    return eig


def _fd_gain(ufun: ArrayFn, n: int, h: np.ndarray) -> np.ndarray:
    """``K = -du/dx(0)`` by central differences from a batched controller ``ufun(X) -> (P, m)``."""
    X = np.vstack([np.diag(h), -np.diag(h)])
    U = np.asarray(ufun(X), float)
    return -((U[:n] - U[n:]).T / (2.0 * h[None, :]))


def _controls_at(problem: GhjbProblem, c: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``u = -1/2 R^-1 g' dPhi' c`` at points X (P, n) (paper Eq. 28): array (P, m)."""
    X = np.asarray(X, float)
    if X.ndim == 1:
        X = X[None, :]
    dV = np.einsum("pka,k->pa", problem.basis.gradients(X), c)
    z = np.einsum("pam,pa->pm", problem.input_matrix(X), dV)
    return -0.5 * np.linalg.solve(problem.R, z.T).T


# --- the solution --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GhjbSolution:
    """Result of :func:`solve_ghjb`: ``V(x) = sum_j c_j phi_j(x)`` and ``u = -1/2 R^-1 g' grad V``.

    Attributes
    ----------
    coefficients : (N,) final c.
    history : (iterations + 1, N); row 0 is the cost of ``u0``, row i that of ``u^(i)``.
    step_norms : (iterations,) ``||c^(i) - c^(i-1)||_inf / ||c^(i)||_inf``, the stopping test.
    costs : (iterations + 1,) mean of ``V^(i)`` over the box (should not increase).
    conditions : (iterations + 1,) 2-norm condition number of the (L2-normalised) Galerkin matrix.
    residual_rms, residual_max : HJB residual (:meth:`hjb_residual`) on the quadrature nodes,
        weighted rms and max |.|; ``residual_relative`` is the rms divided by the rms of
        ``l + u'Ru`` on the nodes.
    closed_loop_eigenvalues : eigenvalues of ``A - B K`` for the final controller's linearisation.
    initial_gain : the gain K of ``u0 = -K x`` (LQR or given), None for a callable u0.
    """

    coefficients: np.ndarray
    basis: Basis
    problem: GhjbProblem
    rule: QuadratureRule
    iterations: int
    history: np.ndarray
    converged: bool
    step_norms: np.ndarray
    costs: np.ndarray
    conditions: np.ndarray
    residual_rms: float
    residual_max: float
    residual_relative: float
    closed_loop_eigenvalues: np.ndarray
    initial_gain: np.ndarray | None
    assembly: str
    message: str
    precompute_time: float
    iteration_times: np.ndarray
    total_time: float
    _fast: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in (
            "coefficients",
            "history",
            "step_norms",
            "costs",
            "conditions",
            "iteration_times",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(
            self, "closed_loop_eigenvalues", _frozen(self.closed_loop_eigenvalues, complex)
        )
        if self.initial_gain is not None:
            object.__setattr__(self, "initial_gain", _frozen(self.initial_gain))
        object.__setattr__(self, "_fast", self._build_fast())

    # --- basic facts ---
    @property
    def n_nodes(self) -> int:
        """Number of quadrature nodes."""
        return self.rule.size

    @property
    def quadrature(self) -> str:
        """Kind of quadrature rule used: ``"gauss"``, ``"sparse"`` or ``"sobol"``."""
        return self.rule.kind

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the basis functions, in coefficient order."""
        return tuple(self.basis.names)

    # --- fast single-state evaluation ---
    def _build_fast(self) -> dict[str, Any]:
        Rinv = np.linalg.inv(self.problem.R)
        fast: dict[str, Any] = {"m_half_Rinv": -0.5 * Rinv, "m_Rinv": -Rinv}
        b = self.basis
        if isinstance(b, MonomialBasis):
            # x^E for one state: a power table T[a, k] = x_a^k (one numpy call), then a flat
            # gather T.ravel()[a * (K + 1) + E[j, a]] and a product over a
            D, C = b.gradient_polynomial(self.coefficients)
            K = max(b.max_partial_degree, 1)
            cols = np.arange(b.n_states)[None, :] * (K + 1)
            fast["powers"] = np.arange(K + 1, dtype=float)
            fast["value_index"] = cols + b.exponents
            fast["grad_index"] = cols + D
            fast["C"] = C
            if b.is_quadratic:
                fast["P"] = self.quadratic_matrix()
        return fast

    def quadratic_matrix(self, strict: bool = True) -> np.ndarray:
        """Symmetric P (n, n) with ``V(x) = x' P x`` for a quadratic monomial basis.

        ``P[a, a] = c(x_a^2)`` and ``P[a, b] = P[b, a] = c(x_a x_b) / 2``. With ``strict=False``
        a mixed-degree monomial basis returns the quadratic part (the Hessian of V at 0 over 2);
        otherwise a non-quadratic or non-monomial basis raises ControllerError.
        """
        b = self.basis
        if not isinstance(b, MonomialBasis) or (strict and not b.is_quadratic):
            raise ControllerError(
                "quadratic_matrix() needs a purely quadratic monomial basis "
                f"(found {type(b).__name__} with terms {list(b.names)[:6]}...); pass strict=False "
                "for the quadratic part of a monomial basis"
            )
        n = b.n_states
        P = np.zeros((n, n))
        for c, e in zip(self.coefficients, b.exponents, strict=True):
            if e.sum() != 2:
                continue
            idx = np.nonzero(e)[0]
            if idx.size == 1:
                P[idx[0], idx[0]] += c
            else:
                P[idx[0], idx[1]] += 0.5 * c
                P[idx[1], idx[0]] += 0.5 * c
        return P

    def linear_gain(self) -> np.ndarray:
        """Gain K (m, n) of the controller's linearisation at the origin, ``u ~ -K x``."""
        h = _FD_STEP * 0.5 * (self.problem.high - self.problem.low)
        return _fd_gain(self.controls, self.problem.n, h)

    def value(self, x: np.ndarray) -> float:
        """``V(x) = sum_j c_j phi_j(x)`` (paper Eq. 21) for one state x (n,)."""
        x = np.asarray(x, dtype=float)
        fast = self._fast
        if "P" in fast:
            return float(x @ fast["P"] @ x)
        if "value_index" in fast:
            T = np.power.outer(x, fast["powers"]).ravel()
            return float(self.coefficients @ T[fast["value_index"]].prod(axis=1))
        return float(self.values(x[None, :])[0])

    def values(self, X: np.ndarray) -> np.ndarray:
        """``V`` at points X (P, n): array (P,)."""
        return self.basis.values(np.asarray(X, float)) @ self.coefficients

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """``grad V(x) = dPhi(x)' c`` for one state x (n,): array (n,)."""
        x = np.asarray(x, dtype=float)
        fast = self._fast
        if "P" in fast:
            return 2.0 * (fast["P"] @ x)
        if "C" in fast:
            T = np.power.outer(x, fast["powers"]).ravel()
            return fast["C"] @ T[fast["grad_index"]].prod(axis=1)
        return self.gradients(x[None, :])[0]

    def gradients(self, X: np.ndarray) -> np.ndarray:
        """``grad V`` at points X (P, n): array (P, n)."""
        return np.einsum("pka,k->pa", self.basis.gradients(np.asarray(X, float)), self.coefficients)

    def control(self, x: np.ndarray) -> np.ndarray:
        """``u(x) = -1/2 R^-1 g(x)' grad V(x)`` (paper Eq. 28) for one state: array (m,).

        For a quadratic basis this is ``-R^-1 g(x)' P x``. Costs one call of the single-state
        ``g`` plus a few small products (about 3 us on top of g); see also :meth:`controller`.
        """
        x = np.asarray(x, dtype=float)
        fast = self._fast
        G = np.asarray(self.problem.g(x), dtype=float)
        if "P" in fast:
            return fast["m_Rinv"] @ (G.T @ (fast["P"] @ x))
        return fast["m_half_Rinv"] @ (G.T @ self.gradient(x))

    def controller(self) -> Callable[[np.ndarray], np.ndarray]:
        """A standalone function ``x -> u`` equal to :meth:`control`, with everything bound
        locally (the fastest form for a simulation loop)."""
        g = self.problem.g
        fast = self._fast
        if "P" in fast:
            P = fast["P"].copy()
            mR = fast["m_Rinv"].copy()

            def u_quadratic(x: np.ndarray) -> np.ndarray:
                x = np.asarray(x, dtype=float)
                return mR @ (np.asarray(g(x), dtype=float).T @ (P @ x))

            return u_quadratic
        mhR = fast["m_half_Rinv"].copy()
        grad = self.gradient

        def u_general(x: np.ndarray) -> np.ndarray:
            x = np.asarray(x, dtype=float)
            return mhR @ (np.asarray(g(x), dtype=float).T @ grad(x))

        return u_general

    def controls(self, X: np.ndarray) -> np.ndarray:
        """``u`` at points X (P, n): array (P, m); uses ``g_batch`` when the problem has one."""
        return _controls_at(self.problem, self.coefficients, X)

    def hjb_residual(self, X: np.ndarray) -> np.ndarray:
        """HJB residual (paper Eq. 18 with Eq. 19 inserted) at points X (P, n): array (P,).

            r(x) = grad V' f - 1/4 grad V' g R^-1 g' grad V + l(x)

        zero for the exact value function; ``l = x'Qx`` or the problem's running cost.
        """
        X = np.asarray(X, float)
        if X.ndim == 1:
            X = X[None, :]
        p = self.problem
        dV = self.gradients(X)
        z = np.einsum("pam,pa->pm", p.input_matrix(X), dV)
        Rinv = -2.0 * self._fast["m_half_Rinv"]
        return (
            np.einsum("pa,pa->p", dV, p.drift(X))
            - 0.25 * np.einsum("pm,mr,pr->p", z, Rinv, z)
            + p.cost(X)
        )


# --- the solver ----------------------------------------------------------------------------------


def _initial_controller(
    problem: GhjbProblem,
    u0: Any,
    u0_batch: ArrayFn | None,
    A: np.ndarray,
    B: np.ndarray,
    h: np.ndarray,
) -> tuple[np.ndarray | None, ArrayFn | None]:
    """``(K0, None)`` for a linear u0 = -K0 x (LQR or given gain), ``(None, u0(X))`` otherwise.

    Every form is checked on the linearisation ``(A, B)``: ``A - B K`` must be Hurwitz, with K
    the gain or, for a callable, ``-du0/dx(0)`` by central differences.
    """
    n, m = problem.n, problem.m
    _check_stabilizable(A, B)  # says so before any gain is tried
    if isinstance(u0, GhjbSolution):
        u0_fun: ArrayFn = u0.controls
        _check_hurwitz(A, B, _fd_gain(u0_fun, n, h), "the warm-start solution's controller u0")
        return None, u0_fun
    if u0 is None and u0_batch is None:
        K0, _ = lqr_at_origin(A, B, problem.Q, problem.R)
        _check_hurwitz(A, B, K0, "the LQR initial controller")
        return K0, None
    if callable(u0) or u0_batch is not None:
        single = u0 if callable(u0) else None

        def u0_fun(X: np.ndarray) -> np.ndarray:
            return problem._evaluate("u0", single, u0_batch, X, (m,))

        _check_hurwitz(A, B, _fd_gain(u0_fun, n, h), "the initial controller u0")
        return None, u0_fun
    K0 = np.array(u0, dtype=float)
    if K0.shape != (m, n):
        raise ShapeError("u0 (gain K of u = -K x)", (m, n), K0.shape)
    _check_hurwitz(A, B, K0, "the initial controller u0 = -K x")
    return K0, None


def _integrand_degree(d: int | None, model_degree: int) -> int | None:
    """Total degree of the Galerkin integrands for a basis of total degree d (None: unknown).

    With r = model_degree >= max(deg f - 1, deg M, deg l - 2) (r = 0: linear f, constant g,
    quadratic l): phi_j dphi_k . f has degree 2d + r, phi_j dphi_k' M dphi_l 3d - 2 + r and
    phi_j l d + 2 + r. The total degree bounds the degree in each variable, so it serves the
    tensor Gauss rule (per variable) and the Smolyak grid (total) alike.
    """
    if d is None:
        return None
    r = int(model_degree)
    return max(2 * d + r, 3 * d - 2 + r, d + 2 + r)


def _solve_scaled(
    A: np.ndarray,
    b: np.ndarray,
    cond_max: float,
    iteration: int,
    problem: GhjbProblem,
    history: list[np.ndarray],
    names: Sequence[str],
    rule: QuadratureRule,
) -> tuple[np.ndarray, float]:
    """Solve ``A y = b`` by SVD; raise SingularGalerkinError if cond(A) > cond_max."""
    try:
        U, S, Vt = np.linalg.svd(A)
    except np.linalg.LinAlgError as exc:
        raise SingularGalerkinError(
            f"SVD of the Galerkin matrix failed at iteration {iteration}",
            problem=problem,
            iteration=iteration,
            history=np.array(history),
        ) from exc
    cond = float(S[0] / S[-1]) if S[-1] > 0 else math.inf
    if not cond <= cond_max:
        v = Vt[-1]
        top = np.argsort(-np.abs(v))[:3]
        hint = ", ".join(f"{v[k]:+.2f}*{names[k]}" for k in top)
        exc = SingularGalerkinError(
            f"the Galerkin matrix A is singular or ill-conditioned at iteration {iteration}: "
            f"cond(A) = {cond:.3g} > cond_max = {cond_max:.3g}. Near-null combination of basis "
            f"functions: {hint}. Check the basis for duplicate or dependent functions, or "
            f"functions whose gradient vanishes on the box, and that u^(i) stabilises the box.",
            problem=problem,
            iteration=iteration,
            history=np.array(history),
        )
        exc.condition = cond  # type: ignore[attr-defined]
        raise exc
    return Vt.T @ ((U.T @ b) / S), cond


def solve_ghjb(
    f: ArrayFn,
    g: ArrayFn,
    Q: np.ndarray,
    R: np.ndarray,
    basis: Basis,
    domain: Sequence[Sequence[float]] | np.ndarray,
    u0: np.ndarray | ArrayFn | GhjbSolution | None = None,
    *,
    tol: float = 1e-6,
    max_iter: int = 50,
    quadrature: Literal["auto", "gauss", "sparse", "sobol"] = "auto",
    nodes_per_dim: int | None = None,
    n_points: int | None = None,
    seed: int | None = 0,
    sparse_level: int | None = None,
    model_degree: int = 4,
    f_batch: ArrayFn | None = None,
    g_batch: ArrayFn | None = None,
    u0_batch: ArrayFn | None = None,
    running_cost: ArrayFn | None = None,
    assembly: Literal["nodes", "tensor"] = "nodes",
    cond_max: float = 1e12,
    divergence_factor: float = 1e6,
    cost_rtol: float = 1e-6,
    cost_patience: int = 3,
    check_equilibrium: bool = True,
    raise_on_failure: bool = True,
) -> GhjbSolution:
    """Successive Galerkin approximation of the HJB equation (paper Eq. 16-30, Fig. 1-2).

    Parameters
    ----------
    f, g : ``f(x) -> (n,)``, ``g(x) -> (n, m)`` for one state x (n,) (paper Eq. 16).
    Q, R : state weight (n, n) symmetric PSD, input weight (m, m) symmetric PD (Eq. 17); a scalar
        R is accepted when m = 1.
    basis : ``monomial_basis(n, degrees)`` or any :class:`~dlcc_pin.basis.Basis` (Eq. 21).
    domain : box Omega as n pairs ``(low, high)`` (Eq. 44); the Galerkin integrals run over it.
        It need not be centred on the origin, but the origin is the equilibrium regulated to.
    u0 : initial admissible controller: None for the LQR of the linearisation at the origin,
        a gain K (m, n) for ``u = -K x``, a callable ``u0(x) -> (m,)`` (with ``u0_batch(X) ->
        (P, m)`` for speed), or a previous :class:`GhjbSolution` (warm start).
    tol : stop when ``||c^(i) - c^(i-1)||_inf <= tol * ||c^(i)||_inf`` (relative, max-norm).
    max_iter : most improvement steps (Galerkin solves after the one for u0).
    quadrature : ``"gauss"`` (tensor Gauss-Legendre), ``"sobol"`` (scrambled, ``n_points`` a
        power of two, default 2^13, ``seed``), ``"sparse"`` (Smolyak grid of Gauss rules, exact
        for total degree ``2 sparse_level + 1``) or ``"auto"`` (Gauss while it has <= 20 000
        nodes, Sobol otherwise).
    nodes_per_dim, sparse_level : Gauss nodes per state, Smolyak level; by default exact for
        polynomial integrands when f, g R^-1 g' and l exceed the linear-quadratic degrees by at
        most ``model_degree`` (docs/ghjb.md): degree D = max(2d, 3d - 2, d + 2) + model_degree
        for a basis of degree d, p = ceil((D + 1) / 2) nodes, level ceil((D - 1) / 2).
    f_batch, g_batch : batched ``f(X) -> (P, n)``, ``g(X) -> (P, n, m)``, used when given.
    running_cost : batched ``l(X) -> (P,)`` replacing ``x' Q x`` (Q then only shapes the LQR u0);
        must be >= 0 on the box and 0 at the origin.
    assembly : ``"nodes"`` (default) rebuilds A, b from node arrays each iteration; ``"tensor"``
        precomputes the G tensor of Eq. 29 and contracts it (same result, paper's form).
    cond_max : largest accepted 2-norm condition number of the L2-normalised Galerkin matrix.
    divergence_factor, cost_rtol, cost_patience : divergence tests: ``||c^(i)||_inf`` beyond
        ``divergence_factor * ||c^(0)||_inf``, or, in ``cost_patience`` consecutive iterations,
        the mean of V over the box rising by more than ``cost_rtol`` (relative) while the step
        ``||c^(i) - c^(i-1)||`` does not shrink.
    check_equilibrium : require ``f(0) = 0`` (the cost is infinite otherwise).
    raise_on_failure : if False, divergence and ``max_iter`` return a solution with
        ``converged=False`` and a ``message`` instead of raising DivergenceError.

    Raises
    ------
    ShapeError, ProblemDefinitionError : bad inputs (shape, symmetry, definiteness, box).
    NotStabilizingError : u0 (or the LQR) does not make ``A - B K`` Hurwitz, (A, B) not
        stabilisable.
    GalerkinError : non-finite f, g or cost at a node (``.state`` holds it); a final controller
        whose linearisation is not stable.
    SingularGalerkinError : cond(A) > cond_max (``.condition``, ``.iteration``, ``.history``).
    DivergenceError : growing coefficients, rising cost, a value approximation that is negative
        on average over the box (u^(i) not admissible there), or max_iter reached
        (``.history``).
    """
    t_start = time.perf_counter()
    if isinstance(basis, (list, tuple)) or not (
        hasattr(basis, "values") and hasattr(basis, "gradients")
    ):
        raise ProblemDefinitionError(
            "must be a Basis (values(X), gradients(X), n_states, size, names), e.g. "
            "monomial_basis(n, (2,))",
            "basis",
            type(basis).__name__,
        )
    n = int(basis.n_states)
    N = int(basis.size)
    names = tuple(basis.names)
    R_arr = np.array(R, dtype=float)
    if R_arr.ndim == 0:
        R_arr = R_arr.reshape(1, 1)
    if R_arr.ndim != 2 or R_arr.shape[0] != R_arr.shape[1]:
        raise ShapeError("R", "(m, m)", R_arr.shape)
    m = R_arr.shape[0]
    Qm = _check_matrix("Q", Q, n, definite=False)
    Rm = _check_matrix("R", R_arr, m, definite=True)
    low, high = box_from_domain(domain, n)
    if not (tol > 0 and math.isfinite(tol)):
        raise ProblemDefinitionError(f"must be > 0, found {tol}", "tol", tol)
    if int(max_iter) < 1:
        raise ProblemDefinitionError(f"must be >= 1, found {max_iter}", "max_iter", max_iter)
    if assembly not in ("nodes", "tensor"):
        raise ProblemDefinitionError(
            f"must be 'nodes' or 'tensor', found {assembly!r}", "assembly", assembly
        )
    if np.any(low > 0.0) or np.any(high < 0.0):
        warnings.warn(
            f"the box {np.column_stack([low, high]).tolist()} does not contain the "
            "origin, the equilibrium the controller regulates to",
            stacklevel=2,
        )
    problem = GhjbProblem(
        f, g, Qm, Rm, basis, _frozen(low), _frozen(high), running_cost, f_batch, g_batch
    )

    # --- linearisation and the initial controller (paper Fig. 3: LQ design for u^(0)) ---
    A_lin, B_lin = problem.linearization()
    h = _FD_STEP * 0.5 * (high - low)
    K0, u0_fun = _initial_controller(problem, u0, u0_batch, A_lin, B_lin, h)

    # --- quadrature and everything that does not depend on c ---
    degree = _integrand_degree(getattr(basis, "max_degree", None), model_degree)
    rule = make_rule(
        quadrature,
        low,
        high,
        degree=degree,
        nodes_per_dim=nodes_per_dim,
        n_points=n_points,
        seed=seed,
        level=sparse_level,
    )
    X = np.array(rule.nodes)  # private writable copy
    w = np.asarray(rule.weights)
    # positive weights for norms and statistics (a Smolyak rule has some negative weights)
    w_abs = np.abs(w) / np.abs(w).sum()
    F = problem.drift(X)  # (q, n)
    Gx = problem.input_matrix(X)  # (q, n, m)
    L = problem.cost(X)  # (q,)
    if check_equilibrium:
        F0 = problem.drift(np.zeros((1, n)))[0]
        if np.abs(F0).max() > 1e-8 * max(1.0, float(np.abs(F).max())):
            raise ProblemDefinitionError(
                f"the origin is not an equilibrium: f(0) = {F0.tolist()}; the infinite-horizon "
                "cost would be unbounded. Write the dynamics in error coordinates (with the "
                "feed-forward in f) or pass check_equilibrium=False",
                "f",
                F0,
            )
    if running_cost is not None:
        L0 = problem.cost(np.zeros((1, n)))[0]
        scale = max(1.0, float(np.abs(L).max()))
        if L.min() < -1e-10 * scale or abs(L0) > 1e-8 * scale:
            raise ProblemDefinitionError(
                f"must be >= 0 on the box and 0 at the origin: min over the nodes {L.min():.3g}, "
                f"l(0) = {L0:.3g}",
                "running_cost",
                L.min(),
            )
    Phi = np.asarray(basis.values(X), dtype=float)
    dPhi = np.asarray(basis.gradients(X), dtype=float)
    if Phi.shape != (rule.size, N):
        raise ShapeError("basis.values(X)", (rule.size, N), Phi.shape)
    if dPhi.shape != (rule.size, N, n):
        raise ShapeError("basis.gradients(X)", (rule.size, N, n), dPhi.shape)
    # L2(Omega)-normalise the basis, psi_j = phi_j / s_j: the Galerkin matrix of the psi is
    # S^-1 A S^-1 (same solution, c = y / s) and far better conditioned on wide boxes.
    s = np.sqrt(w_abs @ Phi**2)
    dead = np.nonzero(~(s > 1e-300))[0]
    if dead.size:
        raise SingularGalerkinError(
            f"basis function(s) {[names[k] for k in dead]} vanish on every quadrature node",
            problem=problem,
            iteration=0,
            history=np.empty((0, N)),
        )
    Psi = Phi / s
    q = rule.size
    dPsiT = np.empty((q, n, N))  # dPsiT[q, a, k] = d psi_k / d x_a, contiguous for BLAS
    np.divide(np.swapaxes(dPhi, 1, 2), s, out=dPsiT)
    del dPhi

    def grad_at_nodes(yv: np.ndarray) -> np.ndarray:  # grad V at the nodes, (q, n)
        return (dPsiT.reshape(q * n, N) @ yv).reshape(q, n)

    PsiW = w[:, None] * Psi  # (q, N) weighted test functions
    psi_mean = PsiW.sum(axis=0)  # mean of psi_j over the box: cost J = psi_mean @ y
    Rinv = np.linalg.inv(Rm)
    GR = Gx @ Rinv  # (q, n, m)
    M = GR @ np.swapaxes(Gx, 1, 2)  # g R^-1 g', (q, n, n)
    A_f = PsiW.T @ np.einsum("qak,qa->qk", dPsiT, F)  # paper Eq. 24
    b_l = -(PsiW.T @ L)  # paper Eq. 26 (with the sign of Eq. 22)
    G3 = None
    if assembly == "tensor":  # paper Eq. 29: G3[j, k, l] = int psi_j dpsi_k' M dpsi_l
        G3 = np.zeros((N, N * N))
        chunk = max(1, int(4e6 // max(1, N * N * max(n, 1))))
        for a in range(0, rule.size, chunk):
            sl = slice(a, a + chunk)
            H = M[sl] @ dPsiT[sl]  # (c, n, N)
            W3 = np.swapaxes(dPsiT[sl], 1, 2) @ H  # (c, N, N)
            G3 += PsiW[sl].T @ W3.reshape(W3.shape[0], N * N)
        G3 = G3.reshape(N, N, N)

    # --- iteration 0: the cost of u0 ---
    if u0_fun is not None:
        U0 = u0_fun(X)
    else:
        assert K0 is not None
        U0 = -X @ K0.T
    closed = F + np.einsum("qam,qm->qa", Gx, U0)
    A0 = PsiW.T @ np.einsum("qak,qa->qk", dPsiT, closed)
    b0 = b_l - PsiW.T @ np.einsum("qm,mr,qr->q", U0, Rm, U0)
    precompute_time = time.perf_counter() - t_start

    history: list[np.ndarray] = []
    conditions: list[float] = []
    costs: list[float] = []
    steps: list[float] = []
    iter_times: list[float] = []
    t0 = time.perf_counter()
    y, cond = _solve_scaled(A0, b0, cond_max, 0, problem, history, names, rule)
    iter_times.append(time.perf_counter() - t0)
    history.append(y / s)
    conditions.append(cond)
    costs.append(float(psi_mean @ y))
    c0_norm = max(float(np.abs(history[0]).max()), 1e-300)

    def negative_value(yv: np.ndarray, it: int) -> str:
        # the cost of an admissible controller is positive: a value approximation with a
        # negative mean over the box means u^(i) does not stabilise the whole box
        V = Psi @ yv
        mean = float(w @ V)
        if mean < -1e-12 * max(1.0, float(w_abs @ np.abs(V))):
            who = "u0" if it == 0 else f"u^({it})"
            return (
                f"the value approximation V^({it}) is negative on average over the box "
                f"(mean {mean:.4g}, min {V.min():.4g}): {who} is not admissible on the "
                f"whole box (its closed loop leaves or is unstable somewhere in it); shrink "
                f"the box, change u0 or enlarge the basis"
            )
        return ""

    converged = False
    failure = negative_value(y, 0)
    rises = 0
    for it in range(1, 0 if failure else int(max_iter) + 1):
        t0 = time.perf_counter()
        if G3 is not None:
            Gy = G3 @ y  # sum_l y_l G_l  (paper Eq. 29)
            A = A_f - 0.5 * Gy  # A_f + A_u
            b = b_l - 0.25 * (Gy @ y)  # B_Q + B_u
        else:
            dV = grad_at_nodes(y)  # grad V^(i-1) at the nodes
            MdV = np.einsum("qab,qb->qa", M, dV)  # -2 g u^(i)
            A = A_f - 0.5 * (PsiW.T @ np.einsum("qak,qa->qk", dPsiT, MdV))
            b = b_l - 0.25 * (PsiW.T @ np.einsum("qa,qa->q", dV, MdV))
        y_new, cond = _solve_scaled(A, b, cond_max, it, problem, history, names, rule)
        iter_times.append(time.perf_counter() - t0)
        c_new = y_new / s
        if not np.all(np.isfinite(c_new)):
            failure = f"non-finite coefficients at iteration {it}"
            break
        step = float(np.abs(c_new - history[-1]).max()) / max(float(np.abs(c_new).max()), 1e-300)
        cost = float(psi_mean @ y_new)
        # a "bad" iteration: the cost rose AND the step did not contract (a Galerkin sequence
        # converging from below has rising costs but shrinking steps, which is fine)
        rose = cost > costs[-1] + cost_rtol * abs(costs[-1])
        bad = rose and bool(steps) and step >= steps[-1]
        rises = rises + 1 if bad else 0
        history.append(c_new)
        conditions.append(cond)
        costs.append(cost)
        steps.append(step)
        y = y_new
        failure = negative_value(y, it)
        if failure:
            break
        if step <= tol:
            converged = True
            break
        if float(np.abs(c_new).max()) > divergence_factor * c0_norm:
            failure = (
                f"coefficients growing: ||c^({it})||_inf = {np.abs(c_new).max():.3g} > "
                f"{divergence_factor:.3g} * ||c^(0)||_inf"
            )
            break
        if rises >= cost_patience:
            failure = (
                f"cost rising: the mean of V over the box rose, with non-contracting "
                f"steps, in {rises} consecutive iterations, to {cost:.6g} at iteration "
                f"{it}"
            )
            break
    hist = np.array(history)
    if not converged and not failure:
        last = steps[-3:]
        trend = (
            "oscillating or stalled"
            if len(last) >= 2 and last[-1] >= 0.5 * last[0]
            else "still converging"
        )
        failure = (
            f"max_iter = {max_iter} reached without convergence ({trend}): last relative "
            f"steps {[f'{v:.3g}' for v in last]} > tol = {tol:.3g}"
        )
    if failure and raise_on_failure:
        raise DivergenceError(
            f"successive Galerkin approximation failed: {failure}; costs (mean V over the box) "
            f"{[f'{v:.6g}' for v in costs[-5:]]}",
            problem=problem,
            iteration=len(history) - 1,
            history=hist,
        )

    # --- diagnostics on the nodes ---
    c = history[-1]
    dV = grad_at_nodes(y)
    quad = np.einsum("qa,qab,qb->q", dV, M, dV)
    res = np.einsum("qa,qa->q", dV, F) - 0.25 * quad + L
    scale_l = math.sqrt(float(w_abs @ (L + 0.25 * quad) ** 2))
    res_rms = math.sqrt(float(w_abs @ res**2))
    K_fin = _fd_gain(lambda Z: _controls_at(problem, c, Z), n, h)
    eig = np.linalg.eigvals(A_lin - B_lin @ K_fin)
    if raise_on_failure and not np.all(eig.real < 0.0):
        raise GalerkinError(
            f"the final controller does not stabilise the linearisation at the origin: "
            f"eigenvalues of A - B K {eig}; enlarge the basis or shrink the box",
            problem=problem,
            iteration=len(history) - 1,
            history=hist,
        )
    return GhjbSolution(
        coefficients=c,
        basis=basis,
        problem=problem,
        rule=rule,
        iterations=len(history) - 1,
        history=hist,
        converged=converged,
        step_norms=np.array(steps),
        costs=np.array(costs),
        conditions=np.array(conditions),
        residual_rms=res_rms,
        residual_max=float(np.abs(res).max()),
        residual_relative=res_rms / scale_l if scale_l > 0 else math.inf,
        closed_loop_eigenvalues=eig,
        initial_gain=K0,
        assembly=assembly,
        message=failure or f"converged in {len(history) - 1} iterations",
        precompute_time=precompute_time,
        iteration_times=np.array(iter_times),
        total_time=time.perf_counter() - t_start,
    )
