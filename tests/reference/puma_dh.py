"""Standard Denavit-Hartenberg model of the three-joint Puma on a linear track (paper Table 2).

Coordinates q = [x_f, theta1, theta2, theta3] [m, rad, rad, rad]: x_f is the track position of
DH frame 0 along the world x axis (frame 0 sits at (x_f, 0, 0) with z up), theta_i the DH joint
angles. Link i (DH frame i) follows from frame i-1 by the standard DH product (numpy only)::

    T_{i-1}^i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i).

Link masses, centres of mass and centroidal inertias are given in DH frame i as tabled.
:func:`gravity_torques` is a hand derivation (not sympy) written out in its docstring;
:func:`mass_matrix` builds M = sum_k m_k Jv_k' Jv_k + Jw_k' R_k I_k R_k' Jw_k from the textbook
geometric Jacobians of the DH frames.
"""

from __future__ import annotations

import numpy as np

#: Standard DH parameters (alpha_i [rad], a_i [m], d_i [m]) of joints 1-3, paper Table 2.
DH = ((np.pi / 2, 0.0, 0.4), (0.0, 0.5, 0.0), (0.0, 0.5, 0.0))
#: Link masses [kg], paper Table 2.
MASSES = (12.0, 10.0, 5.0)
#: Centres of mass [m] in DH frames 1, 2, 3, paper Table 2.
COMS = ((0.0, -0.2, 0.0), (-0.25, 0.0, 0.0), (-0.25, 0.0, 0.0))
#: Centroidal inertias [kg m^2] in DH frames 1, 2, 3, paper Table 2.
INERTIAS = (np.diag([0.2, 0.2, 0.0]), np.diag([0.0, 0.2, 0.2]), np.diag([0.0, 0.1, 0.1]))
#: Base (carriage) mass [kg], paper text; it only translates along x.
BASE_MASS = 21.0
#: Gravity [m/s^2] along -z of the world.
G0 = 9.81


def dh_transform(theta: float, alpha: float, a: float, d: float) -> np.ndarray:
    """T = Rz(theta) Tz(d) Tx(a) Rx(alpha), a (4, 4) homogeneous transform [m]."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def frame_transforms(theta) -> list[np.ndarray]:
    """[T_0^0, T_0^1, T_0^2, T_0^3]: DH frames 0-3 in frame 0, each (4, 4) [m]."""
    theta = np.asarray(theta, dtype=float).reshape(3)
    T = [np.eye(4)]
    for th, (alpha, a, d) in zip(theta, DH, strict=True):
        T.append(T[-1] @ dh_transform(th, alpha, a, d))
    return T


def world_transforms(q) -> list[np.ndarray]:
    """DH frames 0-3 in the world for q = [x_f, theta1, theta2, theta3], each (4, 4) [m]."""
    q = np.asarray(q, dtype=float).reshape(4)
    T_w0 = np.eye(4)
    T_w0[0, 3] = q[0]
    return [T_w0 @ T for T in frame_transforms(q[1:])]


def ee_position(x_f: float, theta) -> np.ndarray:
    """World position [m] of the origin of DH frame 3 (the end-effector), shape (3,)."""
    return world_transforms(np.concatenate([[x_f], np.asarray(theta, dtype=float)]))[3][:3, 3]


def com_positions(q) -> np.ndarray:
    """World centres of mass [m] of links 1, 2, 3 (rows) for q = [x_f, theta1..3], (3, 3)."""
    T = world_transforms(q)
    return np.array([T[i + 1][:3, :3] @ np.asarray(COMS[i]) + T[i + 1][:3, 3] for i in range(3)])


def potential_energy(q) -> float:
    """V(q) = g sum_k m_k z_ck [J] of links 1-3 (the carriage moves horizontally)."""
    return float(G0 * np.dot(MASSES, com_positions(q)[:, 2]))


def gravity_torques(q) -> np.ndarray:
    """Gravity torques G(q) = dV/dq [N, N m, N m, N m] for q = [x_f, theta1, theta2, theta3].

    Hand derivation (valid for this DH structure: alpha1 = 90 deg, a1 = 0, alpha2 = alpha3 = 0).
    In frame 0 (z up), with c_i = cos(theta_i), s_23 = sin(theta2 + theta3), ...:
    x1 = (c1, s1, 0), y1 = (0, 0, 1), z1 = (s1, -c1, 0) and o1 = (0, 0, d1); so the vertical
    components are x2 -> s2, y2 -> c2, x3 -> s23, y3 -> c23 and the z axes are horizontal. With
    the centre of mass (cx_k, cy_k, cz_k) of link k in frame k, the heights are

        z_c1 = d1 + cy1,
        z_c2 = d1 + (a2 + cx2) s2 + cy2 c2,
        z_c3 = d1 + a2 s2 + (a3 + cx3) s23 + cy3 c23,

    and G_i = -sum_k m_k g_vec . dp_ck/dq_i = g sum_k m_k dz_ck/dq_i with g_vec = (0, 0, -g):

        G_track = 0,  G_1 = 0,
        G_2 = g [m2 ((a2 + cx2) c2 - cy2 s2) + m3 (a2 c2 + (a3 + cx3) c23 - cy3 s23)],
        G_3 = g m3 ((a3 + cx3) c23 - cy3 s23).
    """
    q = np.asarray(q, dtype=float).reshape(4)
    th2, th3 = q[2], q[3]
    (_, a2, _), (_, a3, _) = DH[1], DH[2]
    _, m2, m3 = MASSES
    (cx2, cy2, _), (cx3, cy3, _) = COMS[1], COMS[2]
    c2, s2 = np.cos(th2), np.sin(th2)
    c23, s23 = np.cos(th2 + th3), np.sin(th2 + th3)
    g3 = G0 * m3 * ((a3 + cx3) * c23 - cy3 * s23)
    g2 = G0 * m2 * ((a2 + cx2) * c2 - cy2 * s2) + G0 * m3 * a2 * c2 + g3
    return np.array([0.0, 0.0, g2, g3])


def mass_matrix(q, carriage_mass: float = BASE_MASS) -> np.ndarray:
    """M(q) [kg, kg m, kg m^2], shape (4, 4), from the DH frames' geometric Jacobians.

    Columns: the track moves every body along world x; revolute joint j turns links k >= j
    about z_{j-1} through o_{j-1}: Jv_k[:, j] = z_{j-1} x (p_ck - o_{j-1}), Jw_k[:, j] = z_{j-1}.
    """
    T = world_transforms(q)
    p_c = com_positions(q)
    M = np.zeros((4, 4))
    M[0, 0] = carriage_mass
    for k in range(3):
        Jv = np.zeros((3, 4))
        Jw = np.zeros((3, 4))
        Jv[0, 0] = 1.0
        for j in range(k + 1):
            z, o = T[j][:3, 2], T[j][:3, 3]
            Jv[:, j + 1] = np.cross(z, p_c[k] - o)
            Jw[:, j + 1] = z
        R = T[k + 1][:3, :3]
        M += MASSES[k] * Jv.T @ Jv + Jw.T @ (R @ INERTIAS[k] @ R.T) @ Jw
    return M


def elbow_postures(target, x_f: float = 0.0) -> dict[str, np.ndarray]:
    """Both elbow inverse-kinematics solutions [rad] placing the DH frame 3 origin at ``target``.

    theta1 = atan2(y, x) (arm facing the target); in the arm plane, with r = horizontal
    distance and s = z - d1: cos(theta3) = (r^2 + s^2 - a2^2 - a3^2) / (2 a2 a3) and
    theta2 = atan2(s, r) - atan2(a3 sin(theta3), a2 + a3 cos(theta3)).
    Returns {"theta3_negative": theta, "theta3_positive": theta}, each shape (3,).
    Raises ValueError when the target is out of reach.
    """
    x, y, z = np.asarray(target, dtype=float).reshape(3) - np.array([x_f, 0.0, 0.0])
    (_, _, d1), (_, a2, _), (_, a3, _) = DH
    th1 = np.arctan2(y, x)
    r, s = np.hypot(x, y), z - d1
    c3 = (r**2 + s**2 - a2**2 - a3**2) / (2 * a2 * a3)
    if abs(c3) > 1.0:
        raise ValueError(
            f"target {target} out of reach: shoulder distance {np.hypot(r, s):.4f} m"
            f" > a2 + a3 = {a2 + a3} m"
        )
    out = {}
    for name, th3 in (("theta3_negative", -np.arccos(c3)), ("theta3_positive", np.arccos(c3))):
        th2 = np.arctan2(s, r) - np.arctan2(a3 * np.sin(th3), a2 + a3 * np.cos(th3))
        out[name] = np.array([th1, th2, th3])
    return out


__all__ = [
    "BASE_MASS",
    "COMS",
    "DH",
    "G0",
    "INERTIAS",
    "MASSES",
    "com_positions",
    "dh_transform",
    "ee_position",
    "elbow_postures",
    "frame_transforms",
    "gravity_torques",
    "mass_matrix",
    "potential_energy",
    "world_transforms",
]
