"""Linear-quadratic design at an equilibrium: the finite-difference linearisation and the LQR.

One copy of each rule, used by the LQR tracking controller (:mod:`~dlcc_pin.controllers`) and by
the GHJB solver (:mod:`~dlcc_pin.ghjb`) for its initial controller (paper Fig. 3: the LQ design
gives the admissible ``u^(0)``) and for the gain of its final controller.

Finite differences
------------------
Central differences ``(F(x + h e_a) - F(x - h e_a)) / 2h`` have a truncation error
``h^2 |F'''| / 6`` and a rounding error ``~eps |F| / h``; the sum is smallest near
``h = (3 eps)^(1/3) ~ 1e-5`` times the scale of the state (eps = 2.2e-16 the float64
round-off). :data:`FD_RELATIVE_STEP` = 6e-6 (= eps^(1/3)) times a per-state scale is the one step
rule of the package: the half width of the Galerkin box for the GHJB, 1 (one radian, metre,
radian per second or metre per second of tracking error) for the LQR of the error dynamics.
The Jacobian error is then ~1e-10 relative for smooth models (tests/test_reduced.py compares with
Pinocchio's analytic RNEA derivatives).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import NotStabilizingError, ShapeError
from .text import one_line

__all__ = ["FD_RELATIVE_STEP", "central_jacobian", "check_stabilizable", "lqr_gain", "riccati"]

FD_RELATIVE_STEP = 6.0e-6
"""Central-difference step relative to the scale of each state (eps^(1/3), module docstring)."""


def central_jacobian(
    fun: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    scale: np.ndarray | float = 1.0,
) -> np.ndarray:
    """Jacobian ``dF/dx`` at ``x0`` (n,) by central differences: array (k, n).

    ``fun(X) -> (P, k)`` is *batched*: it receives the 2n points ``x0 +- h_a e_a`` at once
    (rows ``x0 + h_a e_a`` first, then ``x0 - h_a e_a``). The step in state a is
    ``h_a = FD_RELATIVE_STEP * scale_a`` (module docstring).
    """
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    h = FD_RELATIVE_STEP * np.broadcast_to(np.asarray(scale, dtype=float), (n,))
    D = np.diag(h)
    F = np.asarray(fun(np.vstack([x0 + D, x0 - D])), dtype=float)
    if F.ndim != 2 or F.shape[0] != 2 * n:
        raise ShapeError("central_jacobian: fun(X) with X (2n, n)", f"({2 * n}, k)", F.shape)
    return (F[:n] - F[n:]).T / (2.0 * h[None, :])


def check_stabilizable(A: np.ndarray, B: np.ndarray) -> None:
    """PBH test: every eigenvalue of A with Re >= 0 must be controllable through B.

    Raises :class:`~dlcc_pin.errors.NotStabilizingError` (with the open-loop ``eigenvalues``).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    eig = np.linalg.eigvals(A)
    scale = max(1.0, float(np.abs(np.hstack([A, B])).max()))
    for lam in eig[eig.real >= 0.0]:
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B.astype(complex)]), compute_uv=False)
        if sv[-1] <= 1e-9 * scale:
            raise NotStabilizingError(
                f"(A, B) of the linearisation at the origin is not stabilisable: the eigenvalue "
                f"{lam:.6g} of A is uncontrollable (PBH rank test), so no controller, and no "
                "LQR initial controller, stabilises the origin; open-loop eigenvalues "
                f"{one_line(eig, None)}",
                eigenvalues=eig,
            )


def riccati(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The stabilising solution P of ``A'P + P A - P B R^-1 B' P + Q = 0``
    (``scipy.linalg.solve_continuous_are``), read back from the disk cache
    (:mod:`dlcc_pin.cache`, kind ``"riccati"``) when these very arrays were solved before: the
    key is their bytes, shapes and the versions (scipy's included), so a hit is the solve's own
    result, bit for bit. A warm ``dlcc check`` then never imports scipy.linalg (~0.2 s). A
    failing solve raises as scipy does and is never stored."""
    arrays = [np.ascontiguousarray(np.atleast_2d(a), dtype=float) for a in (A, B, Q, R)]

    def solve() -> dict[str, np.ndarray]:
        import scipy.linalg  # here, not at import: `import dlcc_pin` stays light

        return {"P": scipy.linalg.solve_continuous_are(*arrays)}

    from . import cache

    parts = (cache.scipy_version(), *(repr(a.shape).encode() + a.tobytes() for a in arrays))
    return cache.cached_arrays("riccati", parts, ("P",), solve)["P"]


def lqr_gain(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time LQR of ``x' = A x + B u`` with cost ``integral(x'Qx + u'Ru) dt``.

    Returns ``(K, P)``: the gain ``K = R^-1 B' P`` (m, n) of ``u = -K x`` and the symmetric
    stabilising solution P of the algebraic Riccati equation
    ``A'P + P A - P B R^-1 B' P + Q = 0`` (:func:`riccati`: ``scipy.linalg.solve_continuous_are``,
    disk-cached).

    Raises :class:`~dlcc_pin.errors.NotStabilizingError` if (A, B) is not stabilisable, the
    Riccati equation has no stabilising solution (e.g. (Q, A) not detectable), or ``A - B K`` is
    not Hurwitz; ``eigenvalues`` holds the offending eigenvalues.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    check_stabilizable(A, B)
    try:
        P = riccati(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NotStabilizingError(
            f"no stabilising LQR solution for this linearisation ({exc}); is (Q, A) detectable?",
            eigenvalues=np.linalg.eigvals(A),
        ) from exc
    K = np.linalg.solve(R, B.T @ P)
    eig = np.linalg.eigvals(A - B @ K)
    if not np.all(eig.real < 0.0):
        raise NotStabilizingError(
            f"LQR closed loop is not Hurwitz: eigenvalues {np.round(eig, 4)}", eigenvalues=eig
        )
    return K, 0.5 * (P + P.T)
