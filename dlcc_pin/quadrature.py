"""Quadrature rules on a box ``Omega = [l_1, h_1] x ... x [l_n, h_n]`` for the Galerkin integrals.

Every rule returns nodes X (N_q, n) and weights w (N_q,) that sum to one, so that

    integral_Omega F(x) dx  ~=  vol(Omega) * sum_q w_q F(X_q)

(a *mean* over the box). The volume multiplies both sides of the Galerkin system A c = b
(paper Eq. 23, 30) and cancels, so the solver never uses it; it is kept in :attr:`QuadratureRule.
volume` for callers that want true integrals.

Rules
-----
* ``"gauss"``: tensor Gauss-Legendre, ``p`` nodes per dimension; exact for every polynomial whose
  degree in *each* variable is at most ``2p - 1``. ``p**n`` nodes in all.
* ``"sobol"``: scrambled Sobol points (``scipy.stats.qmc.Sobol``) with equal weights, a power of
  two in number (the balance properties of a Sobol net hold for 2^k points only), seeded, so the
  rule is reproducible.
* ``"sparse"``: Smolyak sparse grid built by the combination technique from Gauss-Legendre rules
  with ``i`` nodes at level ``i``; with ``level = k`` it is exact for every polynomial of *total*
  degree at most ``2k + 1`` (Novak and Ritter 1999), with far fewer nodes than the tensor rule in
  many dimensions (14 states: 4 117 nodes for degree 7, 30 745 for degree 9, against 4^14 and
  5^14). Some weights are negative, so the rule is not positive: it is exact on polynomials but
  can amplify the error on rough integrands; it sums to one up to rounding.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import ProblemDefinitionError, ShapeError

__all__ = [
    "MAX_GAUSS_NODES",
    "QUADRATURE_KINDS",
    "QuadratureRule",
    "QuadratureSpec",
    "box_from_domain",
    "galerkin_integrand_degree",
    "gauss_legendre_rule",
    "gauss_nodes_for_degree",
    "make_rule",
    "smolyak_level_for_degree",
    "smolyak_rule",
    "smolyak_size_bound",
    "sobol_rule",
]

MAX_GAUSS_NODES = 20_000
"""``quadrature="auto"`` uses the tensor Gauss rule while it has at most this many nodes."""

MAX_SPARSE_NODES = 25_000
"""Beyond the Gauss budget, ``quadrature="auto"`` takes the Smolyak grid at the level exact for
the integrand degree, or the finest level whose :func:`smolyak_size_bound` is at most this;
Sobol only when level 2 is beyond it. (On the shipped 9-state designs the Smolyak grid at
level 3, 1177 nodes, and level 4 agree to 2e-4 in the coefficients, while 8192 and 65536 Sobol
points differ by 23 %: the errors' boxes are small and the integrands nearly polynomial on
them; docs/ghjb.md.)"""

_HARD_MAX_NODES = 4_000_000

QUADRATURE_KINDS = ("auto", "gauss", "sparse", "sobol")
"""Valid ``kind`` of a :class:`QuadratureSpec` (and of :func:`make_rule`)."""


@dataclass(frozen=True, eq=False)
class QuadratureRule:
    """Nodes (N_q, n) and weights (N_q,) summing to 1 on the box ``[low, high]``."""

    nodes: np.ndarray
    weights: np.ndarray
    low: np.ndarray
    high: np.ndarray
    kind: str
    nodes_per_dim: int | None = None
    seed: int | None = None
    level: int | None = None

    def __post_init__(self) -> None:
        for name in ("nodes", "weights", "low", "high"):
            arr = np.array(getattr(self, name), dtype=float)  # private, read-only copies
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def size(self) -> int:
        """Number of nodes N_q."""
        return int(self.weights.shape[0])

    @property
    def volume(self) -> float:
        """Volume of the box, prod(high - low)."""
        return float(np.prod(self.high - self.low))

    def mean(self, values: np.ndarray) -> np.ndarray:
        """Weighted mean over the nodes along the first axis: ``sum_q w_q values[q]``."""
        return np.tensordot(self.weights, values, axes=(0, 0))

    def integrate(self, values: np.ndarray) -> np.ndarray:
        """Integral over the box: ``vol * sum_q w_q values[q]``."""
        return self.volume * self.mean(values)


def box_from_domain(
    domain: Sequence[Sequence[float]] | np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a box given as ``n`` pairs ``(low, high)``; return copies ``(low, high)``.

    Raises :class:`~dlcc_pin.errors.ShapeError` unless the shape is (n, 2), and
    :class:`~dlcc_pin.errors.ProblemDefinitionError` unless every bound is finite and
    ``low < high``.
    """
    try:
        arr = np.array(domain, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("domain", f"({n}, 2) pairs (low, high)", "ragged or non-numeric") from exc
    if arr.shape != (n, 2):
        raise ShapeError("domain", (n, 2), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise ProblemDefinitionError(f"bounds must be finite, found {arr.tolist()}", "domain", arr)
    bad = np.nonzero(arr[:, 0] >= arr[:, 1])[0]
    if bad.size:
        i = int(bad[0])
        raise ProblemDefinitionError(
            f"state x{i + 1} needs low < high, found ({arr[i, 0]}, {arr[i, 1]})", "domain", arr
        )
    return arr[:, 0].copy(), arr[:, 1].copy()


def gauss_nodes_for_degree(degree: int) -> int:
    """Fewest Gauss-Legendre nodes per dimension exact for per-variable degree ``degree``.

    ``p`` nodes integrate degree ``2p - 1`` exactly, so ``p = ceil((degree + 1) / 2)``.
    """
    return max(1, math.ceil((int(degree) + 1) / 2))


def gauss_legendre_rule(low: np.ndarray, high: np.ndarray, nodes_per_dim: int) -> QuadratureRule:
    """Tensor Gauss-Legendre rule with ``nodes_per_dim`` nodes per state on the box.

    Nodes are ordered with the last state varying fastest. Weights are the products of the 1-D
    weights divided by 2^n, so they sum to one.
    """
    low = np.asarray(low, dtype=float)
    high = np.asarray(high, dtype=float)
    n = low.size
    p = int(nodes_per_dim)
    if p < 1:
        raise ProblemDefinitionError(f"must be >= 1, found {p}", "nodes_per_dim", p)
    total = p**n
    if total > _HARD_MAX_NODES:
        raise ProblemDefinitionError(
            f"a tensor Gauss rule with {p} nodes in each of {n} states has {total} nodes "
            f"(limit {_HARD_MAX_NODES}); use quadrature='sobol'",
            "nodes_per_dim",
            p,
        )
    t, w = np.polynomial.legendre.leggauss(p)  # on [-1, 1], weights sum to 2
    w = w / 2.0
    mid = 0.5 * (low + high)
    half = 0.5 * (high - low)
    grids = np.meshgrid(*([t] * n), indexing="ij")
    T = np.stack([gr.reshape(-1) for gr in grids], axis=1)  # (p^n, n)
    W = np.ones(total)
    for wg in np.meshgrid(*([w] * n), indexing="ij"):
        W *= wg.reshape(-1)
    return QuadratureRule(mid + half * T, W, low, high, "gauss", nodes_per_dim=p)


def sobol_rule(
    low: np.ndarray, high: np.ndarray, n_points: int = 2**13, seed: int | None = 0
) -> QuadratureRule:
    """Scrambled Sobol rule with ``n_points`` (a power of two) equal weights on the box
    (``scipy.stats.qmc.Sobol``'s points, scaled as ``qmc.scale`` does; see :func:`_sobol_unit`)."""
    low = np.asarray(low, dtype=float)
    high = np.asarray(high, dtype=float)
    n_points = int(n_points)
    m = round(math.log2(n_points)) if n_points > 0 else -1
    if n_points < 1 or 2**m != n_points:
        raise ProblemDefinitionError(
            f"must be a power of two for a Sobol rule, found {n_points}", "n_points", n_points
        )
    if n_points > _HARD_MAX_NODES:
        raise ProblemDefinitionError(
            f"{n_points} exceeds the limit {_HARD_MAX_NODES}", "n_points", n_points
        )
    U = _sobol_unit(low.size, m, seed)
    X = U * (high - low) + low  # scipy.stats.qmc.scale's arithmetic
    return QuadratureRule(X, np.full(n_points, 1.0 / n_points), low, high, "sobol", seed=seed)


_SOBOL: dict[tuple[int, int, int], np.ndarray] = {}


def _sobol_unit(d: int, m: int, seed: int | None) -> np.ndarray:
    """``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)``: 2^m points in
    the unit cube, read-only. With a seed they are kept for the process and in the disk cache
    (:mod:`dlcc_pin.cache`, kind ``"sobol"``, keyed by d, m, the seed and the versions, scipy's
    included), so a hit is scipy's own points bit for bit and a warm ``dlcc check`` of a
    design on Sobol nodes never imports scipy.stats (~0.5 s); an entry of the wrong shape or
    outside the cube is not trusted."""

    def compute() -> dict[str, np.ndarray]:
        from scipy.stats import qmc  # here, not at import: `import dlcc_pin` stays light

        return {"U": qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)}

    if seed is None:
        return compute()["U"]
    key = (int(d), int(m), int(seed))
    U = _SOBOL.get(key)
    if U is not None:
        return U
    from . import cache

    U = cache.cached_arrays("sobol", (cache.scipy_version(), repr(key)), ("U",), compute)["U"]
    if U.shape != (2**m, d) or not (np.all(U >= 0.0) and np.all(U < 1.0)):  # not trusted
        U = compute()["U"]
    U = np.array(U, dtype=float)
    U.setflags(write=False)
    _SOBOL[key] = U
    return U


def smolyak_rule(low: np.ndarray, high: np.ndarray, level: int) -> QuadratureRule:
    """Smolyak sparse grid exact for polynomials of total degree ``<= 2 level + 1`` on the box.

    Combination technique: with ``Q_i`` the ``i``-node Gauss-Legendre rule and ``j = i - 1``,

        A(k, n) = sum_{max(0, k-n+1) <= |j| <= k} (-1)^(k-|j|) C(n-1, k-|j|)
                  Q_{j_1+1} x ... x Q_{j_n+1}

    Coinciding nodes (the centre, shared by every odd rule) are merged and their weights summed.
    """
    low = np.asarray(low, dtype=float)
    high = np.asarray(high, dtype=float)
    n = low.size
    k = int(level)
    if k < 0:
        raise ProblemDefinitionError(f"must be >= 0, found {k}", "level", k)
    if math.comb(n + k, k) > 200_000:
        raise ProblemDefinitionError(
            f"a Smolyak grid of level {k} in {n} states combines {math.comb(n + k, k)} tensor "
            "grids; use quadrature='sobol'",
            "level",
            k,
        )
    rules = [np.polynomial.legendre.leggauss(i) for i in range(1, k + 2)]
    nodes: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    for total in range(max(0, k - n + 1), k + 1):
        coef = (-1) ** (k - total) * math.comb(n - 1, k - total)
        for combo in itertools.combinations_with_replacement(range(n), total):
            j = np.bincount(np.asarray(combo, dtype=np.int64), minlength=n)
            active = np.nonzero(j)[0]  # states with more than the 1-node (centre) rule
            grids = np.meshgrid(*[rules[j[a]][0] for a in active], indexing="ij")
            wgrids = np.meshgrid(*[rules[j[a]][1] / 2.0 for a in active], indexing="ij")
            size = grids[0].size if active.size else 1
            T = np.zeros((size, n))
            W = np.full(size, float(coef))
            for a, gr, wg in zip(active, grids, wgrids, strict=True):
                T[:, a] = gr.reshape(-1)
                W *= wg.reshape(-1)
            nodes.append(T)
            weights.append(W)
    T = np.vstack(nodes)
    W = np.concatenate(weights)
    keys, inverse = np.unique(np.round(T, 12), axis=0, return_inverse=True)
    Wm = np.zeros(keys.shape[0])
    np.add.at(Wm, np.asarray(inverse).reshape(-1), W)
    keep = np.abs(Wm) > 1e-14 * np.abs(Wm).max()
    mid = 0.5 * (low + high)
    half = 0.5 * (high - low)
    return QuadratureRule(
        mid + half * keys[keep],
        Wm[keep],
        low,
        high,
        "sparse",
        nodes_per_dim=None,
        seed=None,
        level=k,
    )


def smolyak_size_bound(n: int, level: int) -> int:
    """An upper bound on the nodes of :func:`smolyak_rule` in ``n`` states at ``level``: the
    tensor rules it combines, counted before coinciding nodes merge (sum over |j| = q of
    prod (j_i + 1) is C(q + 2n - 1, q), the x^q coefficient of (1 - x)^(-2n))."""
    return sum(math.comb(q + 2 * n - 1, q) for q in range(max(0, level - n + 1), level + 1))


def smolyak_level_for_degree(degree: int) -> int:
    """Smallest Smolyak level exact for total degree ``degree`` (``2 k + 1 >= degree``)."""
    return max(0, math.ceil((int(degree) - 1) / 2))


def make_rule(
    kind: Literal["auto", "gauss", "sobol", "sparse"],
    low: np.ndarray,
    high: np.ndarray,
    *,
    degree: int | None,
    nodes_per_dim: int | None = None,
    n_points: int | None = None,
    seed: int | None = 0,
    level: int | None = None,
) -> QuadratureRule:
    """Build the rule named by ``kind``.

    ``degree`` is the polynomial degree (per variable for ``"gauss"``, total for ``"sparse"``;
    the solver's bound holds for both) the rule should integrate exactly, None if the basis is not
    polynomial (then 4 Gauss nodes per state, Smolyak level 3). ``"auto"`` takes the tensor Gauss
    rule while it has at most :data:`MAX_GAUSS_NODES` nodes, then the Smolyak grid within
    :data:`MAX_SPARSE_NODES` (see there), Sobol beyond both.
    """
    n = np.asarray(low).size
    p = (
        int(nodes_per_dim)
        if nodes_per_dim is not None
        else (gauss_nodes_for_degree(degree) if degree is not None else 4)
    )
    k = (
        int(level)
        if level is not None
        else (smolyak_level_for_degree(degree) if degree is not None else 3)
    )
    if kind == "auto":
        if p**n <= MAX_GAUSS_NODES:
            kind = "gauss"
        else:  # the Smolyak grid, at the exact level or the finest within the budget
            fits = [j for j in range(k, 1, -1) if smolyak_size_bound(n, j) <= MAX_SPARSE_NODES]
            kind, k = ("sparse", fits[0]) if fits else ("sobol", k)
    if kind == "gauss":
        return gauss_legendre_rule(low, high, p)
    if kind == "sparse":
        return smolyak_rule(low, high, k)
    if kind == "sobol":
        return sobol_rule(low, high, 2**13 if n_points is None else n_points, seed)
    raise ProblemDefinitionError(
        f"must be 'auto', 'gauss', 'sparse' or 'sobol', found {kind!r}", "quadrature", kind
    )


def galerkin_integrand_degree(d: int | None, model_degree: int) -> int | None:
    """Total degree of the Galerkin integrands for a basis of total degree d (None: unknown).

    With r = model_degree >= max(deg f - 1, deg M, deg l - 2) (r = 0: linear f, constant g,
    quadratic l): phi_j dphi_k . f has degree 2d + r, phi_j dphi_k' M dphi_l 3d - 2 + r and
    phi_j l d + 2 + r (paper Eq. 24-29). The total degree bounds the degree in each variable, so
    it serves the tensor Gauss rule (per variable) and the Smolyak grid (total) alike.
    """
    if d is None:
        return None
    r = int(model_degree)
    return max(2 * d + r, 3 * d - 2 + r, d + 2 + r)


def _check_count(name: str, value: int | None, least: int) -> None:
    if value is not None and (
        isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least
    ):
        raise ProblemDefinitionError(
            f"must be an integer >= {least} or None, found {value!r}", name, value
        )


@dataclass(frozen=True)
class QuadratureSpec:
    """Which quadrature rule the Galerkin integrals (paper Eq. 24-29) use on the box.

    Attributes:
        kind: ``"gauss"`` (tensor Gauss-Legendre), ``"sobol"`` (scrambled, ``n_points`` a power
            of two, default 2^13, ``seed``), ``"sparse"`` (Smolyak grid of Gauss rules, exact for
            total degree ``2 level + 1``) or ``"auto"`` (Gauss while it has at most
            :data:`MAX_GAUSS_NODES` nodes, the Smolyak grid within :data:`MAX_SPARSE_NODES`,
            Sobol beyond both).
        nodes_per_dim: Gauss nodes per state; None: exact for the integrand degree below.
        n_points: Sobol points (a power of two); None: 2^13.
        seed: Sobol scrambling seed (None: random, not reproducible).
        level: Smolyak level; None: exact for the integrand degree below.
        model_degree: by how much f, g R^-1 g' and l may exceed the linear-quadratic degrees
            for the default rule to stay exact on them (:func:`galerkin_integrand_degree`).
    """

    kind: Literal["auto", "gauss", "sparse", "sobol"] = "auto"
    nodes_per_dim: int | None = None
    n_points: int | None = None
    seed: int | None = 0
    level: int | None = None
    model_degree: int = 4

    def __post_init__(self) -> None:
        if self.kind not in QUADRATURE_KINDS:
            raise ProblemDefinitionError(
                f"must be one of {', '.join(QUADRATURE_KINDS)}, found {self.kind!r}",
                "quadrature",
                self.kind,
            )
        _check_count("nodes_per_dim", self.nodes_per_dim, 1)
        _check_count("n_points", self.n_points, 1)
        _check_count("level", self.level, 0)
        _check_count("model_degree", self.model_degree, 0)

    def rule(self, low: np.ndarray, high: np.ndarray, basis_degree: int | None) -> QuadratureRule:
        """The rule on the box ``[low, high]`` for a basis of total degree ``basis_degree``
        (None for a non-polynomial basis)."""
        return make_rule(
            self.kind,
            low,
            high,
            degree=galerkin_integrand_degree(basis_degree, self.model_degree),
            nodes_per_dim=self.nodes_per_dim,
            n_points=self.n_points,
            seed=self.seed,
            level=self.level,
        )
