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

The flow is problem -> solve -> solution: a :class:`GhjbProblem` validates itself,
:func:`solve_ghjb` takes it with a :class:`~dlcc_pin.quadrature.QuadratureSpec` and
:class:`GhjbOptions`, builds the :class:`GalerkinSystem` (everything that does not depend on c:
f, g, M, basis values and gradients at the quadrature nodes, A_f, b_l; computed once), iterates,
and returns a :class:`GhjbSolution` that can check itself (:meth:`GhjbSolution.residual`,
:meth:`GhjbSolution.is_converged`). Each iteration is a few dense products over the nodes
(``assembly="nodes"``, O(N_q N (N + n)) flops) or, with ``assembly="tensor"``, two contractions of
the precomputed tensor G (O(N^3) flops per iteration, O(N_q N^2 (N + n)) once). See docs/ghjb.md.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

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
from .lqr import central_jacobian, check_stabilizable, lqr_gain
from .quadrature import QuadratureRule, QuadratureSpec, box_from_domain
from .text import one_line

__all__ = [
    "Basis",
    "CustomBasis",
    "GalerkinSystem",
    "GhjbOptions",
    "GhjbProblem",
    "GhjbSolution",
    "LyapunovCheck",
    "MonomialBasis",
    "QuadratureCheck",
    "QuadratureSpec",
    "coarser_quadrature",
    "converge_quadrature",
    "galerkin_system",
    "monomial_basis",
    "refined_quadrature",
    "solve_ghjb",
]

ArrayFn = Callable[[np.ndarray], np.ndarray]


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
    """The optimal control problem of paper Eq. 16-17 on the box Omega (Eq. 44); validates itself.

    Attributes:
        f, g: ``f(x) -> (n,)``, ``g(x) -> (n, m)`` for one state x (n,) (paper Eq. 16).
        Q, R: state weight (n, n) symmetric PSD, input weight (m, m) symmetric PD (Eq. 17); a
            scalar R is accepted when m = 1. Stored as read-only symmetric copies.
        basis: ``monomial_basis(n, degrees)`` or any :class:`~dlcc_pin.basis.Basis` (Eq. 21).
        domain: the box Omega as n pairs ``(low, high)``; the Galerkin integrals run over it. It
            need not be centred on the origin, but the origin is the equilibrium regulated to
            (a box without it is warned about). ``low``/``high`` are its columns.
        running_cost: batched ``l(X) -> (P,)`` replacing ``x' Q x`` (Q then only shapes the LQR
            u0); must be >= 0 on the box and 0 at the origin (checked on the nodes).
        f_batch, g_batch: batched ``f(X) -> (P, n)``, ``g(X) -> (P, n, m)``, preferred when given.

    Every callable receives a private copy of the points. Raises
    :class:`~dlcc_pin.errors.ShapeError` or :class:`~dlcc_pin.errors.ProblemDefinitionError`
    (shape, symmetry, definiteness, an empty box, a basis that is not one).
    """

    f: ArrayFn
    g: ArrayFn
    Q: np.ndarray
    R: np.ndarray
    basis: Basis
    domain: np.ndarray
    running_cost: ArrayFn | None = None
    f_batch: ArrayFn | None = None
    g_batch: ArrayFn | None = None
    low: np.ndarray = field(init=False, repr=False)
    high: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        basis = self.basis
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
        R = np.array(self.R, dtype=float)
        if R.ndim == 0:
            R = R.reshape(1, 1)
        if R.ndim != 2 or R.shape[0] != R.shape[1]:
            raise ShapeError("R", "(m, m)", R.shape)
        object.__setattr__(self, "Q", _check_matrix("Q", self.Q, n, definite=False))
        object.__setattr__(self, "R", _check_matrix("R", R, R.shape[0], definite=True))
        low, high = box_from_domain(self.domain, n)
        object.__setattr__(self, "domain", _frozen(np.column_stack([low, high])))
        object.__setattr__(self, "low", _frozen(low))
        object.__setattr__(self, "high", _frozen(high))
        if np.any(low > 0.0) or np.any(high < 0.0):
            warnings.warn(
                f"the box {self.domain.tolist()} does not contain the origin, the equilibrium "
                "the controller regulates to",
                stacklevel=3,
            )

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.Q.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.R.shape[0])

    @property
    def half_widths(self) -> np.ndarray:
        """``(high - low) / 2`` per state: the scale of the finite-difference steps."""
        return 0.5 * (self.high - self.low)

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
            raise GalerkinError(
                f"{name} returned a non-finite value at x = {X[p].tolist()} "
                f"(point {p} of {P}, {int(bad.sum())} such points): {out[p].tolist()}",
                problem=self,
                state=X[p].copy(),
            )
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
        """``(A, B)``: Jacobian of f at the origin and ``g(0)``.

        Central differences (:func:`~dlcc_pin.lqr.central_jacobian`) with the step
        ``FD_RELATIVE_STEP * (high_a - low_a) / 2`` in state a.
        """
        A = central_jacobian(self.drift, np.zeros(self.n), self.half_widths)
        B = self.input_matrix(np.zeros((1, self.n)))[0]
        return A, B


@dataclass(frozen=True)
class GhjbOptions:
    """How the successive approximation iterates and when it gives up (validated).

    Attributes:
        tol: stop when ``||c^(i) - c^(i-1)||_inf <= tol * ||c^(i)||_inf`` (relative, max-norm;
            the paper's delta, Fig. 2).
        max_iter: most improvement steps (Galerkin solves after the one for u0).
        assembly: ``"nodes"`` rebuilds A, b from node arrays each iteration; ``"tensor"``
            precomputes the G tensor of Eq. 29 and contracts it (same result, paper's form).
        cond_max: largest accepted 2-norm condition number of the L2-normalised Galerkin matrix.
        divergence_factor, cost_rtol, cost_patience: divergence guards: ``||c^(i)||_inf`` beyond
            ``divergence_factor * ||c^(0)||_inf``, or, in ``cost_patience`` consecutive
            iterations, the mean of V over the box rising by more than ``cost_rtol`` (relative)
            while the step ``||c^(i) - c^(i-1)||`` does not shrink.
        raise_on_failure: if False, divergence, ``max_iter`` and an unstable final
            linearisation return a solution with ``converged=False`` and a ``message`` instead of
            raising.
    """

    tol: float = 1e-6
    max_iter: int = 50
    assembly: Literal["nodes", "tensor"] = "nodes"
    cond_max: float = 1e12
    divergence_factor: float = 1e6
    cost_rtol: float = 1e-6
    cost_patience: int = 3
    raise_on_failure: bool = True

    def __post_init__(self) -> None:
        for name in ("tol", "cond_max", "divergence_factor", "cost_rtol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ProblemDefinitionError(f"must be a finite number > 0, found {v!r}", name, v)
        for name in ("max_iter", "cost_patience"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ProblemDefinitionError(f"must be an integer >= 1, found {v!r}", name, v)
        if self.assembly not in ("nodes", "tensor"):
            raise ProblemDefinitionError(
                f"must be 'nodes' or 'tensor', found {self.assembly!r}", "assembly", self.assembly
            )


# --- admissibility of u0 ----------------------------------------------------------------------


def _check_hurwitz(A: np.ndarray, B: np.ndarray, K: np.ndarray, what: str) -> np.ndarray:
    eig = np.linalg.eigvals(A - B @ K)
    if not np.all(eig.real < 0.0):
        raise NotStabilizingError(
            f"{what} does not stabilise the linearisation at the origin: "
            f"max Re eig(A - B K) = {eig.real.max():.6g} >= 0; eigenvalues of A - B K: "
            f"{one_line(eig)}; open-loop eigenvalues: {one_line(np.linalg.eigvals(A))}",
            eigenvalues=eig,
        )
    return eig


def _gain_of(ufun: ArrayFn, problem: GhjbProblem) -> np.ndarray:
    """``K = -du/dx(0)`` by central differences from a batched controller ``ufun(X) -> (P, m)``."""
    return -central_jacobian(ufun, np.zeros(problem.n), problem.half_widths)


def _controls_at(problem: GhjbProblem, c: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``u = -1/2 R^-1 g' dPhi' c`` at points X (P, n) (paper Eq. 28): array (P, m)."""
    X = np.asarray(X, float)
    if X.ndim == 1:
        X = X[None, :]
    dV = np.einsum("pka,k->pa", problem.basis.gradients(X), c)
    z = np.einsum("pam,pa->pm", problem.input_matrix(X), dV)
    return -0.5 * np.linalg.solve(problem.R, z.T).T


def _initial_controller(
    problem: GhjbProblem,
    u0: Any,
    u0_batch: ArrayFn | None,
    A: np.ndarray,
    B: np.ndarray,
) -> tuple[np.ndarray | None, ArrayFn | None]:
    """``(K0, None)`` for a linear u0 = -K0 x (LQR or given gain), ``(None, u0(X))`` otherwise.

    Every form is checked on the linearisation ``(A, B)``: ``A - B K`` must be Hurwitz, with K
    the gain or, for a callable, ``-du0/dx(0)`` by central differences.
    """
    n, m = problem.n, problem.m
    check_stabilizable(A, B)  # says so before any gain is tried
    if isinstance(u0, GhjbSolution):
        u0_fun: ArrayFn = u0.controls
        _check_hurwitz(A, B, _gain_of(u0_fun, problem), "the warm-start solution's controller u0")
        return None, u0_fun
    if u0 is None and u0_batch is None:
        K0, _ = lqr_gain(A, B, problem.Q, problem.R)
        _check_hurwitz(A, B, K0, "the LQR initial controller")
        return K0, None
    if callable(u0) or u0_batch is not None:
        single = u0 if callable(u0) else None

        def u0_fun(X: np.ndarray) -> np.ndarray:
            return problem._evaluate("u0", single, u0_batch, X, (m,))

        _check_hurwitz(A, B, _gain_of(u0_fun, problem), "the initial controller u0")
        return None, u0_fun
    K0 = np.array(u0, dtype=float)
    if K0.shape != (m, n):
        raise ShapeError("u0 (gain K of u = -K x)", (m, n), K0.shape)
    _check_hurwitz(A, B, K0, "the initial controller u0 = -K x")
    return K0, None


# --- the Galerkin system: everything that does not depend on the coefficients ---------------


@dataclass(frozen=True, eq=False)
class _StateBlocks:
    """The non-zeros of ``dPsiT`` state by state, for the product :meth:`along` when the dense
    array is mostly zeros (a quadratic basis in n states has 2 / (n + 1) of it non-zero): for
    state a, the basis functions ``ks[a]`` whose derivative along x_a is not identically zero
    and those derivatives at the nodes, ``blocks[a]`` (len(ks[a]), q), contiguous over them."""

    ks: tuple[np.ndarray, ...]
    blocks: tuple[np.ndarray, ...]
    N: int

    def along(self, V: np.ndarray) -> np.ndarray:
        """``W[q, k] = sum_a dPsiT[q, a, k] V[q, a]`` (q, N): the sums of
        ``einsum("qak,qa->qk", dPsiT, V)`` in its order (a increasing, from zero) without the
        zero terms, so the same numbers."""
        Vt = np.ascontiguousarray(V.T)
        Wt = np.zeros((self.N, Vt.shape[1]))
        for a, (k, block) in enumerate(zip(self.ks, self.blocks, strict=True)):
            if k.size:
                Wt[k] += block * Vt[a]
        return np.ascontiguousarray(Wt.T)


def _state_blocks(
    values: np.ndarray, rows: np.ndarray, cols: np.ndarray, n: int, N: int
) -> _StateBlocks | None:
    """:class:`_StateBlocks` of the scaled non-zeros ``values`` (q, nnz) at ``(rows = k,
    cols = a)``, or None when the dense einsum is as cheap (it reads n N entries a node, the
    blocks about four per non-zero)."""
    if 4 * rows.size >= n * N:
        return None
    ks, blocks = [], []
    for a in range(n):
        p = np.nonzero(cols == a)[0]
        ks.append(rows[p])
        blocks.append(np.ascontiguousarray(values[:, p].T))
    return _StateBlocks(tuple(ks), tuple(blocks), N)


def _along(dPsiT: np.ndarray, blocks: _StateBlocks | None, V: np.ndarray) -> np.ndarray:
    """``W[q, k] = sum_a dPsiT[q, a, k] V[q, a]`` for V (q, n) at the nodes: (q, N)
    (``einsum("qak,qa->qk")``, or the same sums on the non-zeros only, ``blocks``)."""
    if blocks is None:
        return np.einsum("qak,qa->qk", dPsiT, V)
    return blocks.along(V)


@dataclass(frozen=True, eq=False)
class GalerkinSystem:
    """The Galerkin integrals of paper Eq. 22-29 on a quadrature rule, built by
    :func:`galerkin_system` (arrays shared, not copied; treat them as read-only).

    The basis is L2(Omega)-normalised, ``psi_j = phi_j / s_j`` (the Galerkin matrix of the psi
    is ``S^-1 A S^-1``: same solution, ``c = y / s``, far better conditioned on wide boxes), so
    every method takes and returns coefficients ``y`` of the psi.

    Attributes:
        X, w: nodes (q, n) and weights (q,) of ``rule``; ``w_abs`` the normalised |w| (for norms
            and statistics: a Smolyak rule has some negative weights).
        F, Gx, L, M: f (q, n), g (q, n, m), l (q,) and ``M = g R^-1 g'`` (q, n, n) at the nodes.
        s, Psi, dPsiT: scales (N,), psi (q, N), ``dPsiT[q, a, k] = d psi_k / d x_a`` (q, n, N).
        PsiW: weighted test functions (q, N); ``psi_mean`` their sums (the mean of V is
            ``psi_mean @ y``).
        A_f, b_l: paper Eq. 24 and 26 (N, N), (N,).
        G3: the tensor of paper Eq. 29 (N, N, N) when built for ``assembly="tensor"``, else None.
    """

    problem: GhjbProblem
    rule: QuadratureRule
    X: np.ndarray
    w: np.ndarray
    w_abs: np.ndarray
    F: np.ndarray
    Gx: np.ndarray
    L: np.ndarray
    M: np.ndarray
    s: np.ndarray
    Psi: np.ndarray
    dPsiT: np.ndarray
    PsiW: np.ndarray
    psi_mean: np.ndarray
    A_f: np.ndarray
    b_l: np.ndarray
    G3: np.ndarray | None
    blocks: _StateBlocks | None = None

    def along(self, V: np.ndarray) -> np.ndarray:
        """``W[q, k] = sum_a dPsiT[q, a, k] V[q, a]`` for V (q, n) at the nodes: (q, N)
        (``einsum("qak,qa->qk")``, or the same sums on the non-zeros only, ``blocks``)."""
        return _along(self.dPsiT, self.blocks, V)

    def gradients(self, y: np.ndarray) -> np.ndarray:
        """``grad V`` at the nodes (q, n) for coefficients y of the psi."""
        q, n, N = self.dPsiT.shape
        return (self.dPsiT.reshape(q * n, N) @ y).reshape(q, n)

    def for_control(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` of the GHJB (paper Eq. 20, 22) for a controller with values U (q, m) at the
        nodes: ``A_jk = int psi_j grad psi_k . (f + g u)``, ``b_j = -int (l + u'Ru) psi_j``."""
        closed = self.F + np.einsum("qam,qm->qa", self.Gx, U)
        A = self.PsiW.T @ self.along(closed)
        b = self.b_l - self.PsiW.T @ np.einsum("qm,mr,qr->q", U, self.problem.R, U)
        return A, b

    def improved(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` for the improved controller ``u = -1/2 R^-1 g' grad V`` of the previous
        coefficients y (paper Eq. 23-29: ``A = A_f - 1/2 G y``, ``b = b_l - 1/4 (G y) y``)."""
        if self.G3 is not None:
            Gy = self.G3 @ y  # sum_l y_l G_l  (paper Eq. 29)
            return self.A_f - 0.5 * Gy, self.b_l - 0.25 * (Gy @ y)  # A_f + A_u, B_Q + B_u
        dV = self.gradients(y)  # grad V^(i-1) at the nodes
        MdV = np.einsum("qab,qb->qa", self.M, dV)  # -2 g u^(i)
        A = self.A_f - 0.5 * (self.PsiW.T @ self.along(MdV))
        b = self.b_l - 0.25 * (self.PsiW.T @ np.einsum("qa,qa->q", dV, MdV))
        return A, b

    def mean_value(self, y: np.ndarray) -> float:
        """Mean of V over the box (the cost the iteration should not increase)."""
        return float(self.psi_mean @ y)

    def admissibility(self, y: np.ndarray, iteration: int) -> tuple[float, str]:
        """``(min V at the nodes, failure message or "")``.

        The cost of an admissible controller is positive: a value approximation with a negative
        mean over the box means ``u^(i)`` does not stabilise the whole box.
        """
        V = self.Psi @ y
        mean = float(self.w @ V)
        if mean < -1e-12 * max(1.0, float(self.w_abs @ np.abs(V))):
            who = "u0" if iteration == 0 else f"u^({iteration})"
            return float(V.min()), (
                f"the value approximation V^({iteration}) is negative on average over the box "
                f"(mean {mean:.4g}, min {V.min():.4g}): {who} is not admissible on the "
                f"whole box (its closed loop leaves or is unstable somewhere in it); shrink "
                f"the box, change the weights Q and R (a larger R: lower gains), change u0 or "
                f"enlarge the basis"
            )
        return float(V.min()), ""

    def hjb_residual(self, y: np.ndarray) -> tuple[np.ndarray, float]:
        """HJB residual at the nodes (q,) (paper Eq. 18 with Eq. 19) and the weighted rms of
        ``l + u'Ru`` it is compared with."""
        dV = self.gradients(y)
        quad = np.einsum("qa,qab,qb->q", dV, self.M, dV)
        res = np.einsum("qa,qa->q", dV, self.F) - 0.25 * quad + self.L
        return res, math.sqrt(float(self.w_abs @ (self.L + 0.25 * quad) ** 2))


def _model_at_nodes(
    problem: GhjbProblem, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """f, g and l at the nodes, with the checks that need them: f(0) = 0 (the infinite-horizon
    cost is unbounded otherwise) and a running cost >= 0 on the box and 0 at the origin."""
    n = problem.n
    F = problem.drift(X)  # (q, n)
    Gx = problem.input_matrix(X)  # (q, n, m)
    L = problem.cost(X)  # (q,)
    F0 = problem.drift(np.zeros((1, n)))[0]
    if np.abs(F0).max() > 1e-8 * max(1.0, float(np.abs(F).max())):
        raise ProblemDefinitionError(
            f"the origin is not an equilibrium: f(0) = {F0.tolist()}; the infinite-horizon "
            "cost would be unbounded. Write the dynamics in error coordinates (with the "
            "feed-forward in f)",
            "f",
            F0,
        )
    if problem.running_cost is not None:
        L0 = problem.cost(np.zeros((1, n)))[0]
        scale = max(1.0, float(np.abs(L).max()))
        if L.min() < -1e-10 * scale or abs(L0) > 1e-8 * scale:
            raise ProblemDefinitionError(
                f"must be >= 0 on the box and 0 at the origin: min over the nodes {L.min():.3g}, "
                f"l(0) = {L0:.3g}",
                "running_cost",
                L.min(),
            )
    return F, Gx, L


def _tensor_g(PsiW: np.ndarray, dPsiT: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Paper Eq. 29: ``G3[j, k, l] = int psi_j dpsi_k' M dpsi_l``, summed in node chunks."""
    q, n, N = dPsiT.shape
    G3 = np.zeros((N, N * N))
    chunk = max(1, int(4e6 // max(1, N * N * max(n, 1))))
    for a in range(0, q, chunk):
        sl = slice(a, a + chunk)
        H = M[sl] @ dPsiT[sl]  # (c, n, N)
        W3 = np.swapaxes(dPsiT[sl], 1, 2) @ H  # (c, N, N)
        G3 += PsiW[sl].T @ W3.reshape(W3.shape[0], N * N)
    return G3.reshape(N, N, N)


def galerkin_system(
    problem: GhjbProblem, rule: QuadratureRule, *, tensor: bool = False
) -> GalerkinSystem:
    """Evaluate the model and the (L2-normalised) basis at the nodes of ``rule`` and precompute
    A_f, b_l (paper Eq. 24, 26) and, with ``tensor=True``, G (Eq. 29).

    Raises ProblemDefinitionError (f(0) != 0, a negative running cost), GalerkinError (a
    non-finite model value, ``.state``), ShapeError (basis output) and SingularGalerkinError
    (a basis function that vanishes on every node).
    """
    basis = problem.basis
    n, N, q = problem.n, int(basis.size), rule.size
    X = np.array(rule.nodes)  # private writable copy
    w = np.asarray(rule.weights)
    w_abs = np.abs(w) / np.abs(w).sum()
    F, Gx, L = _model_at_nodes(problem, X)
    Phi = np.asarray(basis.values(X), dtype=float)
    if Phi.shape != (q, N):
        raise ShapeError("basis.values(X)", (q, N), Phi.shape)
    entries = getattr(basis, "gradient_entries", None)
    if entries is None:
        dPhi = np.asarray(basis.gradients(X), dtype=float)
        if dPhi.shape != (q, N, n):
            raise ShapeError("basis.gradients(X)", (q, N, n), dPhi.shape)
    s = np.sqrt(w_abs @ Phi**2)
    dead = np.nonzero(~(s > 1e-300))[0]
    if dead.size:
        names = tuple(basis.names)
        raise SingularGalerkinError(
            f"basis function(s) {[names[k] for k in dead]} vanish on every quadrature node",
            problem=problem,
            iteration=0,
            history=np.empty((0, N)),
        )
    Psi = Phi / s
    blocks = None
    if entries is None:
        dPsiT = np.empty((q, n, N))  # contiguous for BLAS
        np.divide(np.swapaxes(dPhi, 1, 2), s, out=dPsiT)
        del dPhi
    else:  # only the structural non-zeros are divided and written: the same numbers
        values, rows, cols = entries(X)
        values = values / s[rows]
        dPsiT = np.zeros((q, n, N))
        dPsiT.reshape(q, n * N)[:, cols * N + rows] = values
        blocks = _state_blocks(values, rows, cols, n, N)
    PsiW = w[:, None] * Psi
    M = (Gx @ np.linalg.inv(problem.R)) @ np.swapaxes(Gx, 1, 2)  # g R^-1 g', (q, n, n)
    W_f = _along(dPsiT, blocks, F)
    return GalerkinSystem(
        problem=problem,
        rule=rule,
        X=X,
        w=w,
        w_abs=w_abs,
        F=F,
        Gx=Gx,
        L=L,
        M=M,
        s=s,
        Psi=Psi,
        dPsiT=dPsiT,
        PsiW=PsiW,
        psi_mean=PsiW.sum(axis=0),
        A_f=PsiW.T @ W_f,  # paper Eq. 24
        b_l=-(PsiW.T @ L),  # paper Eq. 26 (with the sign of Eq. 22)
        G3=_tensor_g(PsiW, dPsiT, M) if tensor else None,
        blocks=blocks,
    )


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
    value_min : (iterations + 1,) least ``V^(i)`` at the quadrature nodes (admissibility: the
        cost of a controller that stabilises the box is >= 0 there; a negative *mean* stops).
    conditions : (iterations + 1,) 2-norm condition number of the (L2-normalised) Galerkin matrix.
    residual_rms, residual_max : HJB residual (:meth:`hjb_residual`) on the quadrature nodes,
        weighted rms and max |.|; ``residual_relative`` is the rms divided by the rms of
        ``l + u'Ru`` on the nodes.
    closed_loop_eigenvalues : eigenvalues of ``A - B K`` for the final controller's linearisation.
    initial_gain : the gain K of ``u0 = -K x`` (LQR or given), None for a callable u0.
    options : the :class:`GhjbOptions` it was solved with.

    Self-checks: :meth:`residual` recomputes the relative HJB residual from the solution alone,
    at the nodes or at any points; :meth:`is_converged` says whether the iteration stopped on its
    step test with a stabilising linearisation (and, if asked, a small enough residual).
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
    value_min: np.ndarray
    conditions: np.ndarray
    residual_rms: float
    residual_max: float
    residual_relative: float
    closed_loop_eigenvalues: np.ndarray
    initial_gain: np.ndarray | None
    options: GhjbOptions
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
            "value_min",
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

    @property
    def assembly(self) -> str:
        """How the Galerkin matrix was assembled: ``"nodes"`` or ``"tensor"``."""
        return self.options.assembly

    # --- self-checks ---
    def residual(self, X: np.ndarray | None = None) -> float:
        """Relative HJB residual ``rms(r) / rms(l + u'Ru)`` of this solution (paper Eq. 18-19).

        ``r`` is :meth:`hjb_residual`, evaluated from the coefficients, the basis and the problem
        only (not from the Galerkin arrays of the solve). At the quadrature nodes by default
        (|weights|-weighted, equal to ``residual_relative`` to round-off), or equally weighted at
        points X (P, n).
        """
        if X is None:
            X, w = self.rule.nodes, np.abs(self.rule.weights)
        else:
            X = np.atleast_2d(np.asarray(X, dtype=float))
            w = np.ones(X.shape[0])
        w = w / w.sum()
        r = self.hjb_residual(X)
        u = self.controls(X)
        running = self.problem.cost(X) + np.einsum("pm,mr,pr->p", u, self.problem.R, u)
        scale = math.sqrt(float(w @ running**2))
        return math.sqrt(float(w @ r**2)) / scale if scale > 0 else math.inf

    def is_converged(self, residual_rtol: float | None = None) -> bool:
        """True if the iteration met its step test (``options.tol``), the final controller's
        linearisation at the origin is Hurwitz and, when ``residual_rtol`` is given,
        ``residual() <= residual_rtol``."""
        ok = bool(self.converged) and bool(np.all(self.closed_loop_eigenvalues.real < 0.0))
        return ok and (residual_rtol is None or self.residual() <= residual_rtol)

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
        return _gain_of(self.controls, self.problem)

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

    def lyapunov_check(self, X: np.ndarray) -> LyapunovCheck:
        """Check V > 0 and dV/dt < 0 along ``f + g u`` (u this solution's control, Eq. 19) at
        points X (P, n), e.g. an independent Sobol set over the box (:class:`LyapunovCheck`)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.ndim != 2 or X.shape[1] != self.problem.n:
            raise ShapeError("X", ("P", self.problem.n), X.shape)
        p = self.problem
        V = self.values(X)
        closed = p.drift(X) + np.einsum("pam,pm->pa", p.input_matrix(X), self.controls(X))
        Vdot = np.einsum("pa,pa->p", self.gradients(X), closed)
        h = np.maximum(np.abs(p.low), np.abs(p.high))

        def location(mask: np.ndarray) -> np.ndarray:
            if not mask.any():
                return _frozen(np.full(p.n, np.nan))
            return _frozen((np.abs(X[mask]) / h).mean(axis=0))

        away = np.abs(X / h).max(axis=1) > 1e-9  # the origin itself has V = dV/dt = 0
        bad_v, bad_d = (V <= 0.0) & away, (Vdot >= 0.0) & away
        return LyapunovCheck(
            points=_frozen(X),
            values=_frozen(V),
            decrease=_frozen(Vdot),
            nonpositive_fraction=float(bad_v.mean()),
            nondecreasing_fraction=float(bad_d.mean()),
            nonpositive_location=location(bad_v),
            nondecreasing_location=location(bad_d),
            worst_value_point=_frozen(X[int(np.argmin(V))]),
            worst_decrease_point=_frozen(X[int(np.argmax(Vdot))]),
        )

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


@dataclass(frozen=True, eq=False)
class LyapunovCheck:
    """The successive-approximation theory's conditions on Omega, checked at points X.

    If ``u^(i)`` is admissible on the box, its cost ``V^(i)`` is positive definite there and
    is a Lyapunov function of the improved closed loop ``f + g u^(i+1)`` (paper Fig. 1, Eq. 19,
    20): ``V > 0`` and ``dV/dt = grad V . (f + g u) < 0`` away from the origin. A Galerkin
    approximation need not satisfy either; :meth:`GhjbSolution.lyapunov_check` says where not.

    Attributes:
        points: the states checked (P, n).
        values: ``V`` at the points (P,).
        decrease: ``dV/dt`` along the solution's own closed loop ``f + g u`` at the points (P,).
        nonpositive_fraction, nondecreasing_fraction: share of the points with ``V <= 0``, with
            ``dV/dt >= 0`` (the origin itself, where both vanish, never counts).
        nonpositive_location, nondecreasing_location: mean of ``|x_a| / h_a`` over those points
            (h the box's half width per state; 1 = at the faces), NaN where there are none.
        worst_value_point, worst_decrease_point: the point with the least V, the largest dV/dt.
    """

    points: np.ndarray
    values: np.ndarray
    decrease: np.ndarray
    nonpositive_fraction: float
    nondecreasing_fraction: float
    nonpositive_location: np.ndarray
    nondecreasing_location: np.ndarray
    worst_value_point: np.ndarray
    worst_decrease_point: np.ndarray

    @property
    def holds(self) -> bool:
        """V > 0 and dV/dt < 0 at every point checked."""
        return self.nonpositive_fraction == 0.0 and self.nondecreasing_fraction == 0.0


# --- the solver ----------------------------------------------------------------------------------


def _solve_scaled(
    A: np.ndarray,
    b: np.ndarray,
    cond_max: float,
    iteration: int,
    problem: GhjbProblem,
    history: list[np.ndarray],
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
        names = problem.basis.names
        hint = ", ".join(f"{v[k]:+.2f}*{names[k]}" for k in np.argsort(-np.abs(v))[:3])
        raise SingularGalerkinError(
            f"the Galerkin matrix A is singular or ill-conditioned at iteration {iteration}: "
            f"cond(A) = {cond:.3g} > cond_max = {cond_max:.3g}. Near-null combination of basis "
            f"functions: {hint}. Check the basis for duplicate or dependent functions, or "
            f"functions whose gradient vanishes on the box, and that u^(i) stabilises the box.",
            problem=problem,
            iteration=iteration,
            history=np.array(history),
            condition=cond,
        )
    return Vt.T @ ((U.T @ b) / S), cond


@dataclass
class _Iterates:
    """What the iteration records (coefficients c = y / s of the phi)."""

    history: list[np.ndarray] = field(default_factory=list)
    conditions: list[float] = field(default_factory=list)
    costs: list[float] = field(default_factory=list)
    value_min: list[float] = field(default_factory=list)
    steps: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    y: np.ndarray | None = None
    converged: bool = False
    failure: str = ""

    def record(self, system: GalerkinSystem, y: np.ndarray, cond: float, it: int) -> None:
        self.history.append(y / system.s)
        self.conditions.append(cond)
        self.costs.append(system.mean_value(y))
        vmin, self.failure = system.admissibility(y, it)
        self.value_min.append(vmin)
        self.y = y


def _divergence(it: _Iterates, options: GhjbOptions, rises: int, i: int) -> str:
    """Why the iteration stops at iteration i without converging, or "" to go on."""
    c = it.history[-1]
    c0_norm = max(float(np.abs(it.history[0]).max()), 1e-300)
    if float(np.abs(c).max()) > options.divergence_factor * c0_norm:
        return (
            f"coefficients growing: ||c^({i})||_inf = {np.abs(c).max():.3g} > "
            f"{options.divergence_factor:.3g} * ||c^(0)||_inf"
        )
    if rises >= options.cost_patience:
        return (
            f"cost rising: the mean of V over the box rose, with non-contracting "
            f"steps, in {rises} consecutive iterations, to {it.costs[-1]:.6g} at iteration {i}"
        )
    return ""


def _iterate(
    system: GalerkinSystem, A0: np.ndarray, b0: np.ndarray, options: GhjbOptions
) -> _Iterates:
    """Solve for the cost of u0, then improve until the step test, a divergence guard or
    ``max_iter`` (paper Fig. 1-2)."""
    problem = system.problem
    it = _Iterates()
    t0 = time.perf_counter()
    y, cond = _solve_scaled(A0, b0, options.cond_max, 0, problem, it.history)
    it.times.append(time.perf_counter() - t0)
    it.record(system, y, cond, 0)
    rises = 0
    for i in range(1, 0 if it.failure else options.max_iter + 1):
        t0 = time.perf_counter()
        A, b = system.improved(it.y)
        y_new, cond = _solve_scaled(A, b, options.cond_max, i, problem, it.history)
        it.times.append(time.perf_counter() - t0)
        c_new = y_new / system.s
        if not np.all(np.isfinite(c_new)):
            it.failure = f"non-finite coefficients at iteration {i}"
            break
        step = float(np.abs(c_new - it.history[-1]).max()) / max(float(np.abs(c_new).max()), 1e-300)
        # a "bad" iteration: the cost rose AND the step did not contract (a Galerkin sequence
        # converging from below has rising costs but shrinking steps, which is fine)
        cost = system.mean_value(y_new)
        rose = cost > it.costs[-1] + options.cost_rtol * abs(it.costs[-1])
        rises = rises + 1 if (rose and bool(it.steps) and step >= it.steps[-1]) else 0
        it.steps.append(step)
        it.record(system, y_new, cond, i)
        if it.failure:
            break
        if step <= options.tol:
            it.converged = True
            break
        it.failure = _divergence(it, options, rises, i)
        if it.failure:
            break
    if not it.converged and not it.failure:
        last = it.steps[-3:]
        trend = (
            "oscillating or stalled"
            if len(last) >= 2 and last[-1] >= 0.5 * last[0]
            else "still converging"
        )
        it.failure = (
            f"max_iter = {options.max_iter} reached without convergence ({trend}): last "
            f"relative steps {[f'{v:.3g}' for v in last]} > tol = {options.tol:.3g}"
        )
    return it


def _check_arguments(problem: Any, quadrature: Any, options: Any) -> None:
    for name, value, kind in (
        ("problem", problem, GhjbProblem),
        ("quadrature", quadrature, QuadratureSpec),
        ("options", options, GhjbOptions),
    ):
        if not isinstance(value, kind):
            raise ProblemDefinitionError(
                f"must be a {kind.__name__}, found {type(value).__name__}", name, value
            )


def _diagnose(
    system: GalerkinSystem,
    it: _Iterates,
    linearization: tuple[np.ndarray, np.ndarray],
    K0: np.ndarray | None,
    options: GhjbOptions,
    times: tuple[float, float],
) -> GhjbSolution:
    """The solution with its diagnostics: HJB residual on the nodes (paper Eq. 18-19) and the
    eigenvalues of the final controller's linearisation (a GalerkinError if not Hurwitz, unless
    ``options.raise_on_failure`` is False)."""
    problem, rule = system.problem, system.rule
    A_lin, B_lin = linearization
    t_start, precompute_time = times
    hist = np.array(it.history)
    res, scale_l = system.hjb_residual(it.y)
    res_rms = math.sqrt(float(system.w_abs @ res**2))
    c = it.history[-1]
    eig = np.linalg.eigvals(
        A_lin - B_lin @ _gain_of(lambda Z: _controls_at(problem, c, Z), problem)
    )
    if options.raise_on_failure and not np.all(eig.real < 0.0):
        raise GalerkinError(
            f"the final controller does not stabilise the linearisation at the origin: "
            f"max Re eig(A - B K) = {eig.real.max():.6g} >= 0; eigenvalues of A - B K "
            f"{one_line(eig)}; enlarge the basis, shrink the box or change the weights Q and R",
            problem=problem,
            iteration=len(it.history) - 1,
            history=hist,
        )
    return GhjbSolution(
        coefficients=c,
        basis=problem.basis,
        problem=problem,
        rule=rule,
        iterations=len(it.history) - 1,
        history=hist,
        converged=it.converged,
        step_norms=np.array(it.steps),
        costs=np.array(it.costs),
        value_min=np.array(it.value_min),
        conditions=np.array(it.conditions),
        residual_rms=res_rms,
        residual_max=float(np.abs(res).max()),
        residual_relative=res_rms / scale_l if scale_l > 0 else math.inf,
        closed_loop_eigenvalues=eig,
        initial_gain=K0,
        options=options,
        message=it.failure or f"converged in {len(it.history) - 1} iterations",
        precompute_time=precompute_time,
        iteration_times=np.array(it.times),
        total_time=time.perf_counter() - t_start,
    )


_DEFAULT_QUADRATURE = QuadratureSpec()
_DEFAULT_OPTIONS = GhjbOptions()


def solve_ghjb(
    problem: GhjbProblem,
    u0: np.ndarray | ArrayFn | GhjbSolution | None = None,
    *,
    u0_batch: ArrayFn | None = None,
    quadrature: QuadratureSpec = _DEFAULT_QUADRATURE,
    options: GhjbOptions = _DEFAULT_OPTIONS,
) -> GhjbSolution:
    """Successive Galerkin approximation of the HJB equation (paper Eq. 16-30, Fig. 1-2).

    Parameters
    ----------
    problem : the system, cost, basis and box (:class:`GhjbProblem`, validated when built).
    u0 : initial admissible controller: None for the LQR of the linearisation at the origin
        (:func:`~dlcc_pin.lqr.lqr_gain`), a gain K (m, n) for ``u = -K x``, a callable
        ``u0(x) -> (m,)``, or a previous :class:`GhjbSolution` (warm start).
    u0_batch : batched ``u0(X) -> (P, m)``, used instead of a callable u0 when given.
    quadrature : the rule for the Galerkin integrals (:class:`~dlcc_pin.quadrature.
        QuadratureSpec`); by default exact for polynomial integrands when f, g R^-1 g' and l
        exceed the linear-quadratic degrees by at most ``model_degree`` (docs/ghjb.md).
    options : tolerance, iteration limit, assembly and divergence guards (:class:`GhjbOptions`).

    Raises
    ------
    ProblemDefinitionError : arguments of the wrong type; f(0) != 0; a negative running cost.
    NotStabilizingError : u0 (or the LQR) does not make ``A - B K`` Hurwitz, (A, B) not
        stabilisable.
    GalerkinError : non-finite f, g or cost at a node (``.state`` holds it); a final controller
        whose linearisation is not stable.
    SingularGalerkinError : cond(A) > cond_max (``.condition``, ``.iteration``, ``.history``).
    DivergenceError : growing coefficients, rising cost, a value approximation that is negative
        on average over the box (u^(i) not admissible there), or max_iter reached
        (``.history``). With ``options.raise_on_failure=False`` these (and the unstable final
        linearisation) return a solution with ``converged=False`` and a ``message`` instead.
    """
    t_start = time.perf_counter()
    _check_arguments(problem, quadrature, options)
    # linearisation and the initial controller (paper Fig. 3: LQ design for u^(0))
    A_lin, B_lin = problem.linearization()
    K0, u0_fun = _initial_controller(problem, u0, u0_batch, A_lin, B_lin)
    rule = quadrature.rule(problem.low, problem.high, getattr(problem.basis, "max_degree", None))
    system = galerkin_system(problem, rule, tensor=options.assembly == "tensor")
    U0 = u0_fun(system.X) if u0_fun is not None else -system.X @ K0.T  # type: ignore[union-attr]
    A0, b0 = system.for_control(U0)
    precompute_time = time.perf_counter() - t_start
    it = _iterate(system, A0, b0, options)
    hist = np.array(it.history)
    if it.failure and options.raise_on_failure:
        raise DivergenceError(
            f"successive Galerkin approximation failed: {it.failure}; costs (mean V over the "
            f"box) {[f'{v:.6g}' for v in it.costs[-5:]]}",
            problem=problem,
            iteration=len(it.history) - 1,
            history=hist,
        )
    linearization = (A_lin, B_lin)
    return _diagnose(system, it, linearization, K0, options, (t_start, precompute_time))


# --- are the integrals converged? -------------------------------------------------------------

#: Default of :func:`converge_quadrature`: the largest relative change (max-norm) of the last
#: Galerkin solve's coefficients between two rules that counts as converged [-].
QUADRATURE_TOL = 1e-2
#: Default node budget of a rule :func:`converge_quadrature` compares with (evaluated in chunks:
#: time, not memory, grows with it).
QUADRATURE_MAX_NODES = 2**17
#: Memory budget of the node tables of a design solved again on a finer rule [bytes].
QUADRATURE_MAX_BYTES = 2**30


@dataclass(frozen=True)
class QuadratureCheck:
    """Whether a design's Galerkin integrals converged (:func:`converge_quadrature`).

    Attributes:
        nodes: node counts of the rules compared, the design's first, then each one it was
            compared with, in order.
        differences: for each comparison, ``max |c' - c| / max |c|``: the coefficients of the
            design's last Galerkin solve (the same controller evaluated, paper Eq. 20-22) on
            the other rule (c') against the design's own (c) [-].
        tol: the difference that counts as converged [-].
        converged: a comparison within ``tol`` ended the check.
        used_nodes: the nodes of the rule the returned design was solved on.
        how: ``"coarser"`` (within tol of the next coarser rule: an upper estimate of the
            error, the finer rule being the more accurate), ``"finer"`` (within tol of the next
            finer rule), or "" (not converged).
        note: why the refinement stopped short (a budget, an unknown controller), or "".
    """

    nodes: tuple[int, ...]
    differences: tuple[float, ...]
    tol: float
    converged: bool
    used_nodes: int
    how: str = ""
    note: str = ""

    @property
    def difference(self) -> float | None:
        """The last measured difference (None: none measured)."""
        return self.differences[-1] if self.differences else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "nodes": list(self.nodes),
            "differences": list(self.differences),
            "tol": self.tol,
            "converged": self.converged,
            "used_nodes": self.used_nodes,
            "how": self.how,
            "note": self.note,
        }

    def summary(self) -> str:
        """One line for ``dlcc check`` and warnings."""
        diffs = ", ".join(f"{n} nodes: {d:.2g}" for n, d in zip(self.nodes[1:], self.differences,
                                                                 strict=True))
        state = (f"converged ({self.how} rule within {self.tol:g})" if self.converged
                 else f"NOT converged within {self.tol:g}")
        tail = f"; {self.note}" if self.note else ""
        return f"quadrature {state} on {self.used_nodes} nodes [{diffs or 'no comparison'}]{tail}"


def refined_quadrature(rule: QuadratureRule) -> QuadratureSpec:
    """The next finer rule of the same family: Gauss with one node more per state (Sobol at
    the next power of two >= twice the nodes when that tensor grid passes
    :data:`~dlcc_pin.quadrature.MAX_GAUSS_NODES`), Sobol with twice the points (same seed), a
    Smolyak grid one level up."""
    from .quadrature import MAX_GAUSS_NODES

    n = rule.nodes.shape[1]
    if rule.kind == "gauss" and rule.nodes_per_dim is not None:
        p = rule.nodes_per_dim + 1
        if p**n <= MAX_GAUSS_NODES:
            return QuadratureSpec(kind="gauss", nodes_per_dim=p)
        return QuadratureSpec(kind="sobol", n_points=2 ** math.ceil(math.log2(2 * rule.size)))
    if rule.kind == "sparse" and rule.level is not None:
        return QuadratureSpec(kind="sparse", level=rule.level + 1)
    seed = rule.seed if rule.kind == "sobol" else 0
    return QuadratureSpec(kind="sobol", n_points=2 ** math.ceil(math.log2(2 * rule.size)),
                          seed=seed)


def coarser_quadrature(rule: QuadratureRule) -> QuadratureSpec | None:
    """The next coarser rule of the same family (Gauss one node fewer per state, a Smolyak
    grid one level down, Sobol with half the points), None when there is none."""
    if rule.kind == "gauss" and rule.nodes_per_dim is not None and rule.nodes_per_dim > 1:
        return QuadratureSpec(kind="gauss", nodes_per_dim=rule.nodes_per_dim - 1)
    if rule.kind == "sparse" and rule.level is not None and rule.level > 1:
        return QuadratureSpec(kind="sparse", level=rule.level - 1)
    if rule.kind == "sobol" and rule.size >= 2**9:
        return QuadratureSpec(kind="sobol", n_points=2 ** (int(math.log2(rule.size)) - 1),
                              seed=rule.seed)
    return None


def _policy_coefficients(
    problem: GhjbProblem, previous: np.ndarray | None, gain: np.ndarray | None,
    rule: QuadratureRule, cond_max: float, chunk: int = 4096,
) -> np.ndarray:
    """The coefficients (of the phi) of the cost of one controller on ``rule``: the one
    improved from the coefficients ``previous`` (``u = -1/2 R^-1 g' grad V``, paper Eq. 28),
    or ``u = -K x`` for the gain K when ``previous`` is None. The GHJB of paper Eq. 20-22,
    ``A c = b`` with ``A_jk = int phi_j grad phi_k . (f + g u)`` and
    ``b_j = -int (l + u'Ru) phi_j``, summed over the nodes ``chunk`` at a time (memory bounded
    whatever the rule's size), solved L2-normalised as the iteration solves."""
    N = int(problem.basis.size)
    A = np.zeros((N, N))
    b = np.zeros(N)
    ss = np.zeros(N)
    total = float(np.abs(rule.weights).sum())
    for i in range(0, rule.size, chunk):
        X = np.array(rule.nodes[i : i + chunk])
        w = np.asarray(rule.weights[i : i + chunk])
        F, Gx, L = _model_at_nodes(problem, X)
        Phi = np.asarray(problem.basis.values(X), dtype=float)
        dPhi = np.asarray(problem.basis.gradients(X), dtype=float)  # (q, N, n)
        if previous is None:
            U = -X @ np.asarray(gain).T
        else:
            dV = np.einsum("qka,k->qa", dPhi, previous)
            U = -0.5 * np.linalg.solve(problem.R, np.einsum("qam,qa->mq", Gx, dV)).T
        closed = F + np.einsum("qam,qm->qa", Gx, U)
        PhiW = w[:, None] * Phi
        A += PhiW.T @ np.einsum("qka,qa->qk", dPhi, closed)
        b -= PhiW.T @ (L + np.einsum("qm,mr,qr->q", U, problem.R, U))
        ss += (np.abs(w) / total) @ Phi**2
    scale = np.sqrt(ss)
    y, _ = _solve_scaled(A / np.outer(scale, scale), b / scale, cond_max, 0, problem, [])
    return y / scale


def _policy_difference(solution: GhjbSolution, rule: QuadratureRule) -> float | None:
    """``max |c' - c| / max |c|``: the last Galerkin solve of ``solution`` (the cost of the
    controller improved from the previous iterate, or of the LQR start u0 = -K0 x when no
    improvement ran) done again on ``rule``; None when that controller is unknown (a callable
    u0 and no improvement)."""
    c = solution.coefficients
    if solution.iterations >= 1:
        previous, gain = solution.history[-2], None
    elif solution.initial_gain is not None:
        previous, gain = None, np.asarray(solution.initial_gain)
    else:
        return None
    c_new = _policy_coefficients(solution.problem, previous, gain, rule,
                                 solution.options.cond_max)
    return float(np.abs(c_new - c).max()) / max(float(np.abs(c).max()), 1e-300)


def converge_quadrature(
    solution: GhjbSolution,
    *,
    tol: float = QUADRATURE_TOL,
    max_nodes: int = QUADRATURE_MAX_NODES,
    max_bytes: float = QUADRATURE_MAX_BYTES,
) -> tuple[GhjbSolution, QuadratureCheck]:
    """Check a design's integrals, refining until they converge or the budget is spent.

    The design's last Galerkin solve is repeated, for the same controller, on other rules, so
    that the difference in the coefficients is the quadrature's alone (not the iteration's own
    tolerance): first on the next coarser rule (:func:`coarser_quadrature`, cheap; within
    ``tol`` the error of the design's finer rule is smaller still), else on the next finer one
    (:func:`refined_quadrature`, evaluated in chunks, up to ``max_nodes``). Within ``tol`` the
    design is kept as it is (its coefficients, bit for bit); beyond it the design is solved
    again on the finer rule, warm-started from itself (node tables up to ``max_bytes``), and
    that one is checked against the next finer rule in turn. Returns the design to use (the
    last one solved) and the :class:`QuadratureCheck`; a check that did not converge is
    reported, not raised (:class:`~dlcc_pin.ghjb_controller.GhjbController` warns).
    """
    problem = solution.problem
    degree = getattr(problem.basis, "max_degree", None)
    nodes, diffs, note, how = [solution.n_nodes], [], "", ""

    def compare(spec: QuadratureSpec) -> float | None:
        rule = spec.rule(problem.low, problem.high, degree)
        diff = _policy_difference(solution, rule)
        if diff is not None:
            nodes.append(rule.size)
            diffs.append(diff)
        return diff

    coarse = coarser_quadrature(solution.rule)
    first = None if coarse is None else compare(coarse)
    if first is not None and first <= tol:
        how = "coarser"
    elif first is None and coarse is not None:
        note = "the last controller is unknown (a callable u0): not checked"
    else:
        while True:
            spec = refined_quadrature(solution.rule)
            size = spec.rule(problem.low, problem.high, degree).size
            if size > max_nodes:
                note = f"the next finer rule ({size} nodes) is beyond the budget ({max_nodes})"
                break
            diff = compare(spec)
            if diff is None:
                note = "the last controller is unknown (a callable u0): not checked"
                break
            if diff <= tol:
                how = "finer"
                break
            need = size * problem.n * int(problem.basis.size) * 8.0
            if need > max_bytes:
                note = (f"solving again on {size} nodes needs {need / 2**20:.0f} MiB of node "
                        f"tables, beyond the budget ({max_bytes / 2**20:.0f} MiB)")
                break
            try:
                solution = solve_ghjb(problem, solution, quadrature=spec,
                                      options=solution.options)
            except (DivergenceError, GalerkinError) as exc:  # keep the design, say why
                note = f"the design solved again on {size} nodes failed: {exc}"
                break
    return solution, QuadratureCheck(tuple(nodes), tuple(diffs), float(tol), bool(how),
                                     solution.n_nodes, how, note)
