"""A reference control-affine system for the GHJB solver's tests and benchmark (not shipped).

:func:`pendulum_chain` is a nonlinear benchmark of any even state dimension: ``k`` coupled
inverted pendulums with damping and a state-dependent input matrix (states ``q_i, v_i``
interleaved), so that ``n = 2k`` and the design cost can be measured for n = 4, 6, 14, ....
"""

from __future__ import annotations

import numpy as np


def pendulum_chain(k: int):
    """``(f, g, f_batch, g_batch, domain)`` of ``k`` coupled inverted pendulums (n = 2k):
    ``q_i'' = sin q_i - 0.5 (L q)_i - 0.1 q_i' + sum_j g_ij(q) u_j`` with L the chain Laplacian,
    ``g_ii = 1 / (1 + 0.5 sin^2 q_i)`` and ``g_i,i+1 = 0.2 cos(q_i - q_i+1)``; the box is
    ``|q_i| <= 1 rad, |v_i| <= 2 rad/s``."""
    n = 2 * k

    def f_batch(X: np.ndarray) -> np.ndarray:
        q, v = X[:, 0::2], X[:, 1::2]
        lap = 2.0 * q
        lap[:, 1:] -= q[:, :-1]
        lap[:, :-1] -= q[:, 1:]
        lap[:, 0] -= q[:, 0]
        lap[:, -1] -= q[:, -1]
        out = np.empty_like(X)
        out[:, 0::2] = v
        out[:, 1::2] = np.sin(q) - 0.5 * lap - 0.1 * v
        return out

    def g_batch(X: np.ndarray) -> np.ndarray:
        q = X[:, 0::2]
        G = np.zeros((X.shape[0], n, k))
        i = np.arange(k)
        G[:, 2 * i + 1, i] = 1.0 / (1.0 + 0.5 * np.sin(q) ** 2)
        if k > 1:
            G[:, 2 * i[:-1] + 1, i[1:]] = 0.2 * np.cos(q[:, :-1] - q[:, 1:])
        return G

    return (
        (lambda x: f_batch(x[None])[0]),
        (lambda x: g_batch(x[None])[0]),
        f_batch,
        g_batch,
        [(-1.0, 1.0), (-2.0, 2.0)] * k,
    )


__all__ = ["pendulum_chain"]
