"""The one LQR and the one finite-difference rule of the package (dlcc_pin.lqr).

References: closed-form Riccati solutions, scipy's Riccati residual, analytic Jacobians.
"""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.errors import NotStabilizingError, ShapeError
from dlcc_pin.lqr import FD_RELATIVE_STEP, central_jacobian, lqr_gain


def test_double_integrator_closed_form() -> None:
    """x'' = u, Q = I, R = r. The Riccati equation entry by entry: (1,1) 1 - p12^2 / r = 0,
    (2,2) 2 p12 - p22^2 / r + 1 = 0, (1,2) p11 - p12 p22 / r = 0; K = [p12, p22] / r (1e-12)."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    r = 0.25
    K, P = lqr_gain(A, B, np.eye(2), np.array([[r]]))
    p12 = np.sqrt(r)
    p22 = np.sqrt(r * (1.0 + 2.0 * p12))
    p11 = p12 * p22 / r
    np.testing.assert_allclose(P, [[p11, p12], [p12, p22]], rtol=1e-12)
    np.testing.assert_allclose(K, [[p12 / r, p22 / r]], rtol=1e-12)
    np.testing.assert_array_equal(P, P.T)


def test_random_system_satisfies_riccati_and_is_hurwitz() -> None:
    rng = np.random.default_rng(11)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    Q, R = np.eye(4), np.diag([0.5, 2.0])
    K, P = lqr_gain(A, B, Q, R)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.abs(res).max() < 1e-9 * np.abs(P).max()
    assert np.linalg.eigvals(A - B @ K).real.max() < 0


def test_unstabilisable_pair_is_refused() -> None:
    with pytest.raises(NotStabilizingError, match="not stabilisable") as info:
        lqr_gain(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
    assert 1.0 in np.round(info.value.eigenvalues.real, 12)


def test_central_jacobian_matches_analytic() -> None:
    """F(x) = [sin x1 x2, x1^3 + e^x2, x2 / (1 + x1^2)]: the Jacobian to 1e-9 relative (step
    6e-6 times the scale: truncation ~h^2 |F'''| / 6 ~ 1e-11, rounding ~eps / h ~ 4e-11)."""

    def F(X: np.ndarray) -> np.ndarray:
        x1, x2 = X[:, 0], X[:, 1]
        return np.stack([np.sin(x1 * x2), x1**3 + np.exp(x2), x2 / (1 + x1**2)], axis=1)

    x = np.array([0.7, -0.4])
    x1, x2 = x
    J = np.array(
        [
            [x2 * np.cos(x1 * x2), x1 * np.cos(x1 * x2)],
            [3 * x1**2, np.exp(x2)],
            [-2 * x1 * x2 / (1 + x1**2) ** 2, 1 / (1 + x1**2)],
        ]
    )
    np.testing.assert_allclose(central_jacobian(F, x), J, rtol=0, atol=1e-9)
    # a per-state scale multiplies the step: same Jacobian on a state measured in other units
    np.testing.assert_allclose(central_jacobian(F, x, [0.5, 2.0]), J, rtol=0, atol=1e-9)
    assert FD_RELATIVE_STEP == pytest.approx(np.finfo(float).eps ** (1 / 3), rel=0.02)
    with pytest.raises(ShapeError, match="central_jacobian"):
        central_jacobian(lambda X: X[0], x)


# --- the Riccati solution's disk cache ---------------------------------------------------------


@pytest.fixture
def riccati_folder(tmp_path, monkeypatch):
    from dlcc_pin import cache

    monkeypatch.setenv(cache.ENV_DIR, str(tmp_path))
    monkeypatch.delenv(cache.ENV_OFF, raising=False)
    return tmp_path / "riccati"


def _plant(seed: int = 3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    return A, B, np.eye(4), 0.1 * np.eye(2)


def test_a_cached_riccati_solution_is_scipys_bit_for_bit(riccati_folder) -> None:
    """First call: scipy's solve, stored; second: read back, the same bits; any input changed
    by one ulp misses (a new entry)."""
    import scipy.linalg

    from dlcc_pin.lqr import riccati

    A, B, Q, R = _plant()
    P = riccati(A, B, Q, R)
    np.testing.assert_array_equal(P, scipy.linalg.solve_continuous_are(A, B, Q, R))
    assert len(list(riccati_folder.glob("*.npz"))) == 1
    np.testing.assert_array_equal(riccati(A, B, Q, R), P)
    assert len(list(riccati_folder.glob("*.npz"))) == 1
    R2 = R.copy()
    R2[0, 0] = np.nextafter(R2[0, 0], 1.0)
    riccati(A, B, Q, R2)
    assert len(list(riccati_folder.glob("*.npz"))) == 2


def test_a_corrupt_riccati_entry_is_ignored_and_rewritten(riccati_folder) -> None:
    from dlcc_pin.lqr import riccati

    A, B, Q, R = _plant()
    P = riccati(A, B, Q, R)
    (entry,) = riccati_folder.glob("*.npz")
    entry.write_bytes(b"not an npz")
    np.testing.assert_array_equal(riccati(A, B, Q, R), P)
    assert np.load(entry)["P"].tobytes() == P.tobytes()


def test_a_failing_riccati_solve_is_never_stored(riccati_folder) -> None:
    """An unstabilisable pair raises (NotStabilizingError from lqr_gain) every time, and no
    entry is written."""
    A = np.eye(2)  # unstable and uncontrollable from B = 0
    B = np.zeros((2, 1))
    for _ in range(2):
        with pytest.raises(NotStabilizingError):
            lqr_gain(A, B, np.eye(2), np.eye(1))
    assert not list(riccati_folder.glob("*.npz"))


def test_a_process_answering_from_the_riccati_cache_never_imports_scipy_linalg(
    riccati_folder,
) -> None:
    """A fresh process whose LQR is in the cache gives the same gain without importing
    scipy.linalg (what a warm `dlcc check` saves, ~0.2 s)."""
    from tests.reference.fresh_process import fresh_process_lines

    A, B, Q, R = _plant()
    K, _ = lqr_gain(A, B, Q, R)
    code = (
        "import sys, numpy as np\n"
        "from dlcc_pin.lqr import lqr_gain\n"
        f"A, B = np.array({A.tolist()!r}), np.array({B.tolist()!r})\n"
        "K, _ = lqr_gain(A, B, np.eye(4), 0.1 * np.eye(2))\n"
        "print(K.tobytes().hex())\n"
        "print('scipy.linalg' in sys.modules)\n"
    )
    assert fresh_process_lines(code) == [K.tobytes().hex(), "False"]
