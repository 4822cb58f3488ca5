"""Galerkin basis functions for the value function, paper Eq. 21: ``J_N(x) = sum_j c_j phi_j(x)``.

A basis is any object with ``n_states``, ``size`` (N), ``names`` and two vectorised methods

    values(X)    -> Phi,  shape (P, N):     Phi[p, j]     = phi_j(X[p])
    gradients(X) -> dPhi, shape (P, N, n):  dPhi[p, j, a] = d phi_j / d x_a (X[p])

(the :class:`Basis` protocol). :class:`MonomialBasis` (built by :func:`monomial_basis`) is the
paper's polynomial basis (Eq. 43, 45); :class:`CustomBasis` wraps user-supplied callables.

Ordering of the monomials
-------------------------
Within one total degree the default order is *lexicographic in the variable indices*, as in the
paper's Eq. 45 (and ``itertools.combinations_with_replacement``): for degree 2 and n = 4,

    x1^2, x1*x2, x1*x3, x1*x4, x2^2, x2*x3, x2*x4, x3^2, x3*x4, x4^2.

``order="colex"`` gives the order of the paper's Eq. 43 (graded by the last variable):
``x1^2, x1*x2, x2^2, x1*x3, x2*x3, x3^2, x1*x4, ...``. Degrees come in increasing order.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from .errors import ProblemDefinitionError, ShapeError

__all__ = ["Basis", "CustomBasis", "MonomialBasis", "monomial_basis"]


@runtime_checkable
class Basis(Protocol):
    """What the GHJB solver needs from a basis (paper Eq. 21)."""

    @property
    def n_states(self) -> int:
        """Number of states n."""
        ...

    @property
    def size(self) -> int:
        """Number of basis functions N."""
        ...

    @property
    def names(self) -> tuple[str, ...]:
        """Human-readable name of each basis function."""
        ...

    def values(self, X: np.ndarray) -> np.ndarray:
        """Basis values at points ``X`` (P, n): array (P, N)."""
        ...

    def gradients(self, X: np.ndarray) -> np.ndarray:
        """Basis gradients at points ``X`` (P, n): array (P, N, n)."""
        ...


def _as_points(X: np.ndarray, n: int) -> np.ndarray:
    """Points as a float array (P, n); a single state (n,) becomes (1, n)."""
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != n:
        raise ShapeError("X", f"(P, {n})", X.shape)
    return X


def _monomial_name(exponent: Sequence[int]) -> str:
    parts = []
    for i, e in enumerate(exponent):
        if e == 1:
            parts.append(f"x{i + 1}")
        elif e > 1:
            parts.append(f"x{i + 1}^{e}")
    return "*".join(parts) if parts else "1"


@dataclass(frozen=True, eq=False)
class MonomialBasis:
    """Monomials ``phi_j(x) = prod_a x_a^E[j, a]`` (paper Eq. 43, 45).

    ``exponents`` is the read-only integer matrix E (N, n); ``names`` reads ``"x1^2"``,
    ``"x1*x2"``, ... Evaluation is vectorised over points through a table of powers
    ``x_a^p, p = 0..max_degree`` and integer indexing, so it costs O(P N n) with no Python loop.
    """

    exponents: np.ndarray
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        E = np.array(self.exponents, dtype=np.int64)  # always a private copy
        if E.ndim != 2 or E.shape[0] == 0 or E.shape[1] == 0:
            raise ShapeError("exponents", "(N, n) with N, n >= 1", E.shape)
        if np.any(E < 0):
            raise ProblemDefinitionError("must be non-negative integers", "exponents", E)
        E.setflags(write=False)
        object.__setattr__(self, "exponents", E)
        names = tuple(self.names) if self.names else tuple(_monomial_name(e) for e in E)
        if len(names) != E.shape[0]:
            raise ShapeError("names", (E.shape[0],), (len(names),))
        object.__setattr__(self, "names", names)
        # gradient bookkeeping: d/dx_a x^e = e_a x^(e - 1_a); only pairs (j, a) with e_a > 0
        rows, cols = np.nonzero(E)
        rows.setflags(write=False)
        cols.setflags(write=False)
        dexp = E[rows].copy()
        dexp[np.arange(rows.size), cols] -= 1
        uniq, inverse = np.unique(dexp, axis=0, return_inverse=True)
        object.__setattr__(self, "_d_rows", rows)
        object.__setattr__(self, "_d_cols", cols)
        object.__setattr__(self, "_d_factor", E[rows, cols].astype(float))
        object.__setattr__(self, "_d_exponents", uniq)
        object.__setattr__(self, "_d_index", np.asarray(inverse).reshape(-1))

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.exponents.shape[1])

    @property
    def size(self) -> int:
        """Number of basis functions N."""
        return int(self.exponents.shape[0])

    @property
    def degrees(self) -> np.ndarray:
        """Total degree of each monomial, (N,)."""
        return self.exponents.sum(axis=1)

    @property
    def max_degree(self) -> int:
        """Largest total degree."""
        return int(self.degrees.max())

    @property
    def max_partial_degree(self) -> int:
        """Largest exponent of one variable in one monomial (for tensor quadrature)."""
        return int(self.exponents.max())

    @property
    def is_quadratic(self) -> bool:
        """True when every monomial has total degree 2 (then V(x) = x' P x)."""
        return bool(np.all(self.degrees == 2))

    def _powers(self, X: np.ndarray) -> np.ndarray:
        """Table ``T[k, a, p] = X[p, a]**k`` for k = 0..max exponent, shape (K+1, n, P): one
        row per (power, variable), contiguous over the points."""
        K = max(self.max_partial_degree, 1)
        Xt = np.ascontiguousarray(X.T)
        T = np.empty((K + 1, *Xt.shape))
        T[0] = 1.0
        for k in range(1, K + 1):
            T[k] = T[k - 1] * Xt
        return T

    def _monomials(self, T: np.ndarray, E: np.ndarray) -> np.ndarray:
        """Monomials with exponent rows ``E`` from a power table ``T``: (P, len(E)), C-ordered.

        One pass per variable, multiplying only the monomials whose exponent of that variable
        is non-zero: O(P nnz(E)) instead of O(P len(E) n); the products run on rows that are
        contiguous over the points and the result is transposed once at the end.
        """
        out = np.ones((E.shape[0], T.shape[2]))
        for a in range(E.shape[1]):
            j = np.nonzero(E[:, a])[0]
            if j.size:
                out[j] *= T[E[j, a], a]
        return np.ascontiguousarray(out.T)

    def values(self, X: np.ndarray) -> np.ndarray:
        """``Phi[p, j] = prod_a X[p, a]^E[j, a]``, shape (P, N)."""
        X = _as_points(X, self.n_states)
        return self._monomials(self._powers(X), self.exponents)

    def gradients(self, X: np.ndarray) -> np.ndarray:
        """``dPhi[p, j, a] = E[j, a] X[p]^(E[j] - 1_a)``, shape (P, N, n).

        Only the non-zero entries are computed (:meth:`gradient_entries`) and scattered (a
        quadratic basis in 14 states has 196 non-zeros out of 1470).
        """
        values, rows, cols = self.gradient_entries(X)
        out = np.zeros((values.shape[0], self.size, self.n_states))
        out[:, rows, cols] = values
        return out

    def gradient_entries(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The structural non-zeros of :meth:`gradients`: ``(values (P, nnz), j (nnz,),
        a (nnz,))`` with ``gradients(X)[:, j, a] == values`` (the same numbers) and every other
        entry zero; the pairs (j, a) are ordered by j, then a (read-only). The distinct
        derivative monomials are evaluated once."""
        X = _as_points(X, self.n_states)
        D = self._monomials(self._powers(X), self._d_exponents)  # (P, n_distinct)
        return D[:, self._d_index] * self._d_factor, self._d_rows, self._d_cols

    def gradient_polynomial(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``grad V`` of ``V = sum_j c_j phi_j`` as a polynomial: ``grad V(x) = C @ m(x)``.

        Returns the exponents D (K, n) of the distinct derivative monomials ``m_k(x) = x^D[k]``
        and the coefficient matrix C (n, K). For a quadratic basis D is the identity (m(x) = x)
        up to row order and ``C = 2 P`` in that order.
        """
        c = np.asarray(c, dtype=float).reshape(-1)
        if c.shape != (self.size,):
            raise ShapeError("c", (self.size,), c.shape)
        C = np.zeros((self.n_states, self._d_exponents.shape[0]))
        np.add.at(C, (self._d_cols, self._d_index), c[self._d_rows] * self._d_factor)
        return self._d_exponents.copy(), C

    def __repr__(self) -> str:
        return f"MonomialBasis(n_states={self.n_states}, size={self.size}, names={self.names!r})"

    def __len__(self) -> int:
        return self.size


def monomial_basis(
    n_states: int,
    degrees: Iterable[int] = (2,),
    *,
    order: Literal["lex", "colex"] = "lex",
) -> MonomialBasis:
    """All monomials in ``n_states`` variables whose total degree is in ``degrees``.

    ``order="lex"`` (default) is the paper's Eq. 45 order: ``x1^2, x1*x2, ..., x1*xn, x2^2, ...``;
    ``order="colex"`` is Eq. 43's (graded by the last variable): ``x1^2, x1*x2, x2^2, x1*x3, ...``.
    Degrees are taken in increasing order. ``monomial_basis(4, (2,))`` has 10 terms,
    ``monomial_basis(4, (2, 4))`` 45, ``monomial_basis(14, (2,))`` 105.

    Degree 0 (a constant) is refused: its gradient vanishes and makes the Galerkin matrix singular,
    and V(0) = 0 anyway. Degree 1 is allowed but only makes sense if the value function is not
    minimal at the origin.
    """
    n_states = int(n_states)
    if n_states < 1:
        raise ProblemDefinitionError(f"must be >= 1, found {n_states}", "n_states", n_states)
    degs = sorted({int(d) for d in degrees})
    if not degs:
        raise ProblemDefinitionError("is empty", "degrees", degs)
    if degs[0] < 1:
        raise ProblemDefinitionError(
            f"must be >= 1 (a constant has zero gradient), found {degs}", "degrees", degs
        )
    rows: list[np.ndarray] = []
    for d in degs:
        combos = list(itertools.combinations_with_replacement(range(n_states), d))
        if order == "colex":
            combos.sort(key=lambda c: tuple(reversed(c)))
        elif order != "lex":
            raise ProblemDefinitionError(
                f"must be 'lex' or 'colex', found {order!r}", "order", order
            )
        for c in combos:
            rows.append(np.bincount(np.asarray(c, dtype=np.int64), minlength=n_states))
    return MonomialBasis(np.array(rows, dtype=np.int64))


@dataclass(frozen=True, eq=False)
class CustomBasis:
    """A basis from user callables (paper Eq. 21 with any smooth phi_j).

    ``values_fn(X)`` maps points (P, n) to (P, N) and ``gradients_fn(X)`` to (P, N, n); both are
    called with a private copy of the points. ``names`` defaults to ``phi1, ..., phiN``;
    ``max_degree`` (largest total degree, if the functions are polynomials) lets the solver choose
    an exact tensor Gauss rule; None means "not polynomial" (4 Gauss nodes per state then).
    """

    n_states: int
    values_fn: Callable[[np.ndarray], np.ndarray]
    gradients_fn: Callable[[np.ndarray], np.ndarray]
    names: tuple[str, ...] = field(default=())
    max_degree: int | None = None

    def __post_init__(self) -> None:
        n = int(self.n_states)
        object.__setattr__(self, "n_states", n)
        probe = np.asarray(self.values_fn(np.zeros((1, n))), dtype=float)
        if probe.ndim != 2 or probe.shape[0] != 1:
            raise ShapeError("CustomBasis.values_fn(X (1, n))", "(1, N)", probe.shape)
        N = probe.shape[1]
        names = tuple(self.names) if self.names else tuple(f"phi{j + 1}" for j in range(N))
        if len(names) != N:
            raise ShapeError("names", (N,), (len(names),))
        object.__setattr__(self, "names", names)

    @property
    def size(self) -> int:
        """Number of basis functions N."""
        return len(self.names)

    def values(self, X: np.ndarray) -> np.ndarray:
        """Basis values (P, N)."""
        X = _as_points(X, self.n_states).copy()
        out = np.asarray(self.values_fn(X), dtype=float)
        expected = (X.shape[0], self.size)
        if out.shape != expected:
            raise ShapeError("CustomBasis.values_fn(X)", expected, out.shape)
        return out

    def gradients(self, X: np.ndarray) -> np.ndarray:
        """Basis gradients (P, N, n)."""
        X = _as_points(X, self.n_states).copy()
        out = np.asarray(self.gradients_fn(X), dtype=float)
        expected = (X.shape[0], self.size, self.n_states)
        if out.shape != expected:
            raise ShapeError("CustomBasis.gradients_fn(X)", expected, out.shape)
        return out
