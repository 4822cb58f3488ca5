"""Sympy Lagrangian of the planar mobile manipulator, in the paper's coordinates.

Generalised coordinates (paper Eq. 34)::

    q = [x_f, y_f, theta0, theta1, theta2]      [m, m, rad, rad, rad]

with (x_f, y_f) the world position of the arm mount point F, theta0 the base heading from the
world x axis and theta1, theta2 the arm joints. Generalised forces are
[F_x, F_y, T_0, tau_1, tau_2] [N, N, N m, N m, N m] (paper Eq. 38):

    U = M(q) qddot + C(q, qdot) + G(q).

Bodies, all moving in the horizontal plane (gravity along -z does no work, so G = 0):

- base body: mass m_base at F + R(theta0) [base_com_x, 0], centroidal Izz = izz_base;
- two wheels rigidly fixed to the base at F + R(theta0) [-L0, +-b], mass m_wheel each,
  centroidal Izz = izz_wheel (their spin about the axle is not a coordinate and is ignored,
  exactly like the fixed wheel joints of the URDF);
- link 1: mass m1, centre of mass Lc1 along link 1 from F, centroidal Izz = I1c;
- link 2: mass m2, centre of mass Lc2 along link 2 from the elbow, centroidal Izz = I2c;
- an optional payload point mass at the end-effector E (paper Eq. 35).

The kinetic energy is T = sum_k (m_k |p_k'|^2 + Izz_k phi_k'^2) / 2; M = d^2 T / d qdot^2 and the
bias follows from the Christoffel symbols,

    C_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qdot_j qdot_k,      G_i = dV/dq_i,

with V = g sum_k m_k z_k and constant heights z_k. The symbolic derivation keeps every parameter
as a symbol; it runs once (cached) and is lambdified.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields, replace
from functools import lru_cache

import numpy as np
import sympy as sp

#: Number of generalised coordinates n_s of the planar mobile manipulator.
N_S = 5

READINGS = ("centroidal", "joint")


@dataclass(frozen=True)
class PlanarParameters:
    """Inertial and geometric data of paper Table 1 plus the documented choices.

    Lengths [m], masses [kg], moments of inertia [kg m^2] (about the vertical axis through the
    body's own centre of mass), g [m/s^2]. ``base_com_x`` is the base body's centre of mass
    along the base x axis measured from F (choice: 0, i.e. at F; robots/README.md).
    """

    L0: float = 0.4
    b: float = 0.171
    m_base: float = 94.0
    izz_base: float = 6.609
    base_com_x: float = 0.0
    m_wheel: float = 5.0
    izz_wheel: float = 0.131
    L1: float = 0.5
    L2: float = 0.5
    Lc1: float = 0.25
    Lc2: float = 0.25
    m1: float = 5.0
    m2: float = 3.0
    I1c: float = 0.416
    I2c: float = 0.0625
    payload_mass: float = 0.0
    g: float = 9.81

    @classmethod
    def from_table(
        cls, inertia_reading: str = "centroidal", payload_mass: float = 0.0
    ) -> PlanarParameters:
        """Table 1 under an inertia reading, with a payload point mass [kg] at E.

        ``"centroidal"``: I1 = 0.416 and I2 = 0.0625 kg m^2 are centroidal (default).
        ``"joint"``: I1 is about joint 1, so I1c = I1 - m1 Lc1^2 = 0.1035 kg m^2; I2 stays
        centroidal because I2 - m2 Lc2^2 = -0.125 kg m^2 would be negative.
        """
        if inertia_reading not in READINGS:
            raise ValueError(
                f"inertia_reading must be one of {READINGS}, found {inertia_reading!r}"
            )
        p = cls(payload_mass=float(payload_mass))
        if inertia_reading == "joint":
            p = replace(p, I1c=0.416 - p.m1 * p.Lc1**2)
        return p


_PARAMETER_NAMES = tuple(f.name for f in fields(PlanarParameters))


@lru_cache(maxsize=1)
def _derive():
    """Derive M, bias, E, dE/dq and Jdot qdot symbolically; return them lambdified."""
    q = sp.Matrix(sp.symbols("x_f y_f theta0 theta1 theta2", real=True))
    qd = sp.Matrix(sp.symbols("xd_f yd_f thetad0 thetad1 thetad2", real=True))
    par = sp.symbols(" ".join(_PARAMETER_NAMES), real=True)
    P = dict(zip(_PARAMETER_NAMES, par, strict=True))
    x_f, y_f, th0, th1, th2 = q
    F = sp.Matrix([x_f, y_f])

    def rot(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a)], [sp.sin(a), sp.cos(a)]])

    def unit(a):
        return sp.Matrix([sp.cos(a), sp.sin(a)])

    R0 = rot(th0)
    th01 = th0 + th1
    th012 = th0 + th1 + th2
    E = F + P["L1"] * unit(th01) + P["L2"] * unit(th012)  # paper Eq. 35
    # (mass, planar centre of mass, heading of the body, centroidal Izz)
    bodies = [
        (P["m_base"], F + R0 * sp.Matrix([P["base_com_x"], 0]), th0, P["izz_base"]),
        (P["m_wheel"], F + R0 * sp.Matrix([-P["L0"], P["b"]]), th0, P["izz_wheel"]),
        (P["m_wheel"], F + R0 * sp.Matrix([-P["L0"], -P["b"]]), th0, P["izz_wheel"]),
        (P["m1"], F + P["Lc1"] * unit(th01), th01, P["I1c"]),
        (P["m2"], F + P["L1"] * unit(th01) + P["Lc2"] * unit(th012), th012, P["I2c"]),
        (P["payload_mass"], E, th012, 0),
    ]
    T = 0
    V = 0
    for k, (m, p, phi, izz) in enumerate(bodies):
        pdot = p.jacobian(q) * qd
        phidot = (sp.Matrix([phi]).jacobian(q) * qd)[0]
        T += (m * pdot.dot(pdot) + izz * phidot**2) / 2
        # every body moves in a horizontal plane: its height h_k does not depend on q
        V += m * P["g"] * sp.Symbol(f"h_{k}", real=True)
    M = sp.hessian(T, qd)
    M = M.applyfunc(sp.expand)
    dM = [M.diff(q[k]) for k in range(N_S)]
    bias = sp.zeros(N_S, 1)
    for i in range(N_S):
        c = 0
        for j in range(N_S):
            for k in range(N_S):
                c += (dM[k][i, j] - dM[i][j, k] / 2) * qd[j] * qd[k]
        bias[i] = c + sp.diff(V, q[i])
    J_E = E.jacobian(q)
    Jdot_qdot = (J_E * qd).jacobian(q) * qd
    args = (q, par)
    return (
        sp.lambdify(args, M, modules="numpy", cse=True),
        sp.lambdify((q, qd, par), bias, modules="numpy", cse=True),
        sp.lambdify(args, E, modules="numpy", cse=True),
        sp.lambdify(args, J_E, modules="numpy", cse=True),
        sp.lambdify((q, qd, par), Jdot_qdot, modules="numpy", cse=True),
    )


def _params(
    inertia_reading: str, payload_mass: float, params: PlanarParameters | None
) -> tuple[float, ...]:
    if params is None:
        params = PlanarParameters.from_table(inertia_reading, payload_mass)
    return astuple(params)


def _vector(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float).reshape(-1)
    if x.shape != (N_S,):
        raise ValueError(f"{name}: expected shape ({N_S},), found {x.shape}")
    return x


def mass_matrix(
    q,
    inertia_reading: str = "centroidal",
    payload_mass: float = 0.0,
    params: PlanarParameters | None = None,
) -> np.ndarray:
    """M(q) of paper Eq. 38, shape (5, 5) [kg, kg m, kg m^2], q in paper coordinates.

    ``params`` overrides ``inertia_reading`` and ``payload_mass`` [kg] when given.
    """
    f_M = _derive()[0]
    return np.array(
        f_M(_vector(q, "q"), _params(inertia_reading, payload_mass, params)), dtype=float
    )


def bias(
    q,
    qdot,
    inertia_reading: str = "centroidal",
    payload_mass: float = 0.0,
    params: PlanarParameters | None = None,
) -> np.ndarray:
    """C(q, qdot) + G(q) of paper Eq. 38, shape (5,) [N, N, N m, N m, N m]; G = 0 here."""
    f_b = _derive()[1]
    out = f_b(
        _vector(q, "q"), _vector(qdot, "qdot"), _params(inertia_reading, payload_mass, params)
    )
    return np.array(out, dtype=float).reshape(N_S)


def ee_position(q, params: PlanarParameters | None = None) -> np.ndarray:
    """World position (x_e, y_e) [m] of the end-effector E, paper Eq. 35, shape (2,)."""
    f_E = _derive()[2]
    return np.array(f_E(_vector(q, "q"), _params("centroidal", 0.0, params)), dtype=float).reshape(
        2
    )


def ee_jacobian(q, params: PlanarParameters | None = None) -> np.ndarray:
    """d(x_e, y_e)/dq, shape (2, 5) [m/m, m/rad]: the paper's J of Eq. 3 for Eq. 35."""
    f_J = _derive()[3]
    return np.array(f_J(_vector(q, "q"), _params("centroidal", 0.0, params)), dtype=float)


def ee_acceleration_bias(q, qdot, params: PlanarParameters | None = None) -> np.ndarray:
    """Jdot(q, qdot) qdot [m/s^2], shape (2,): E's acceleration at zero qddot (Eq. 35 twice)."""
    f = _derive()[4]
    out = f(_vector(q, "q"), _vector(qdot, "qdot"), _params("centroidal", 0.0, params))
    return np.array(out, dtype=float).reshape(2)


__all__ = [
    "N_S",
    "READINGS",
    "PlanarParameters",
    "bias",
    "ee_acceleration_bias",
    "ee_jacobian",
    "ee_position",
    "mass_matrix",
]
