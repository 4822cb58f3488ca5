"""Orientation targets on SO(3) for the orientation rows of a frame task (paper Eq. 2-3, 6-8).

An orientation trajectory gives, at time t [s], the desired rotation R_d(t) of a frame (3 x 3,
world from frame), its angular velocity omega_d(t) [rad/s] and angular acceleration
omegadot_d(t) [rad/s^2], both expressed in the **world** frame. World-frame angular rates are
what the angular rows of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian give (they coincide
with the ``WORLD`` angular rows; the linear rows of ``LOCAL_WORLD_ALIGNED`` are the velocity of
the frame's origin, which the position rows need, so one Jacobian serves both).

* :class:`ConstantOrientation`: R_d(t) = R for all t.
* :class:`OrientationInterpolation`: the geodesic R_d(t) = R0 exp(s(t/T) log(R0' R1)) with the
  same time laws as positions (:func:`dlcc_pin.trajectory.time_law`). With u = log(R0' R1),
  dR_d/dt = R_d [u]x s'/T, so the body rate is u s'/T and the world rate
  omega_d = R_d u s'/T = R0 u s'/T (exp(s u) u = u): a constant direction, and
  omegadot_d = R0 u s''/T^2.

The orientation error of the task rows is the world-frame rotation vector
e = log3(R R_d') (zero when R = R_d). With R perturbed as exp(dtheta) R (dtheta = J_omega dq,
world), e moves by ``Jlog3(E) E' dtheta`` (E = R R_d'); this is :func:`orientation_error_jacobian`.
On the constraint manifold (e = 0) that matrix is the identity, so the augmented Jacobian uses
the plain angular rows J_omega with the targets omega_d, omegadot_d (Eq. 7-8).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, ScenarioError
from .trajectory import LawSpec, TimeLaw, _as_duration, evaluate_held, time_law

FloatArray = NDArray[np.float64]


#: Default ``[dlcc] orientation_tolerance`` [rad] (about 0.57 deg): the angle the task frame may
#: turn away from its desired orientation. With a hand-held payload 0.5 m beyond the wrist it
#: moves a point there by 5 mm, the order of the position tolerances of the shipped scenarios.
DEFAULT_ORIENTATION_TOLERANCE = 0.01


def check_orientation_tolerance(value: float, field: str = "orientation_tolerance") -> float:
    """``value`` [rad] as a float if it is an orientation tolerance: finite, > 0 and at most pi
    (the angle of a rotation never exceeds pi, so a larger bound could never fail). Raises
    :class:`~dlcc_pin.errors.ParameterError` otherwise."""
    ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
    beta = float(value) if ok else math.nan
    if not (math.isfinite(beta) and 0.0 < beta <= math.pi):
        raise ParameterError(
            f"must be a finite angle in (0, pi] rad, got {value!r}", field, value
        )
    return beta


def rotation_matrix(value: Any, name: str = "orientation") -> FloatArray:
    """A rotation matrix from a scenario value.

    Accepts a 3 x 3 nested list (a rotation matrix, orthonormal with det +1 to 1e-6) or a
    list of three roll-pitch-yaw angles [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``, Pinocchio's
    ``rpy.rpyToMatrix``). Raises :class:`~dlcc_pin.errors.ScenarioError` otherwise.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else np.array([])
    if arr.shape == (3,) and np.all(np.isfinite(arr)):
        return np.asarray(pin.rpy.rpyToMatrix(*arr), dtype=float)
    if arr.shape == (3, 3) and np.all(np.isfinite(arr)):
        if np.max(np.abs(arr.T @ arr - np.eye(3))) > 1e-6 or np.linalg.det(arr) < 0:
            raise ScenarioError(
                f"a 3x3 orientation must be a rotation matrix (R'R = I, det R = +1), found "
                f"{arr.tolist()}",
                field=name,
            )
        # re-orthonormalise to machine precision (the projection to the nearest rotation)
        U, _, Vt = np.linalg.svd(arr)
        return U @ Vt
    raise ScenarioError(
        f"must be [roll, pitch, yaw] [rad] or a 3x3 rotation matrix, found {value!r}", field=name
    )


def orientation_error(R: ArrayLike, R_d: ArrayLike) -> FloatArray:
    """World-frame rotation error e = log3(R R_d') [rad], shape (3,)."""
    return np.asarray(pin.log3(np.asarray(R) @ np.asarray(R_d).T), dtype=float)


def orientation_angle(R: ArrayLike, R_d: ArrayLike, rows: Sequence[int] = (0, 1, 2)) -> float:
    """The orientation error [rad] the closed loop checks (``[dlcc] orientation_tolerance``):
    the length of components ``rows`` of e = log3(R R_d'); with all three, the angle of the
    rotation between R and R_d, |log3(R_d' R)| (e and log3(R_d' R) are conjugate)."""
    return orientation_angle_from_transpose(np.asarray(R), np.asarray(R_d).T, rows)


def orientation_angle_from_transpose(
    R: FloatArray, R_d_T: FloatArray, rows: Sequence[int] = (0, 1, 2)
) -> float:
    """:func:`orientation_angle` from the transposed desired rotation ``R_d_T`` = R_d' (an
    array), for a loop that computes R_d' once per target: the length of components ``rows``
    of e = log3(R R_d') [rad]."""
    e = pin.log3(R @ R_d_T)
    return math.sqrt(sum(e.item(r) ** 2 for r in rows))


def orientation_error_jacobian(R: ArrayLike, R_d: ArrayLike, J_omega: ArrayLike) -> FloatArray:
    """d e / d q for e = log3(R R_d') with the world angular Jacobian ``J_omega`` (3, n).

    ``Jlog3(E) E' J_omega`` with E = R R_d' (a left perturbation exp(dtheta) E = E exp(E'
    dtheta), and Pinocchio's ``Jlog3`` is the right-perturbation derivative of log3).
    """
    E = np.asarray(R) @ np.asarray(R_d).T
    return pin.Jlog3(E) @ E.T @ np.asarray(J_omega)


class OrientationTrajectory(ABC):
    """Desired orientation over ``[0, duration]`` [s]; held at rest outside it."""

    @property
    @abstractmethod
    def duration(self) -> float:
        """Total duration [s]."""

    @abstractmethod
    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(R (n,3,3), omega (n,3), omegadot (n,3))`` for times in range."""

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(R_d, omega_d [rad/s], omegadot_d [rad/s^2])`` at ``t`` [s] (world frame).

        Scalar t: shapes (3, 3), (3,), (3,); 1-D t of length n: (n, 3, 3), (n, 3), (n, 3).
        """
        return evaluate_held(self._evaluate, self.duration, t)

    @property
    def start(self) -> FloatArray:
        """R_d(0), shape (3, 3)."""
        return self.evaluate(0.0)[0]


@dataclass(frozen=True)
class ConstantOrientation(OrientationTrajectory):
    """Hold the rotation ``R`` (3 x 3, or [roll, pitch, yaw] [rad]) for ``T`` [s]."""

    R: Any
    T: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", rotation_matrix(self.R, "orientation"))
        object.__setattr__(self, "T", _as_duration(self.T, "duration"))

    @property
    def duration(self) -> float:
        return float(self.T)

    def _evaluate(self, t):
        n = t.shape[0]
        return np.broadcast_to(self.R, (n, 3, 3)).copy(), np.zeros((n, 3)), np.zeros((n, 3))


@dataclass(frozen=True)
class OrientationInterpolation(OrientationTrajectory):
    """Geodesic R0 -> R1 on SO(3): ``R(t) = R0 exp(s(t/T) log(R0' R1))`` with a time law.

    ``R0``, ``R1``: 3 x 3 rotations or [roll, pitch, yaw] [rad]; the rotation between them
    must be less than pi (the geodesic is unique). World rates: omega = R0 u s'/T,
    omegadot = R0 u s''/T^2 with u = log3(R0' R1).
    """

    R0: Any
    R1: Any
    T: float
    law: LawSpec = "quintic"

    def __post_init__(self) -> None:
        R0 = rotation_matrix(self.R0, "start_orientation")
        R1 = rotation_matrix(self.R1, "end_orientation")
        u = np.asarray(pin.log3(R0.T @ R1), dtype=float)
        if np.linalg.norm(u) > math.pi - 1e-6:
            raise ScenarioError(
                f"the rotation from the start to the end orientation is "
                f"{math.degrees(np.linalg.norm(u)):.1f} deg; it must be below 180 deg (the "
                "geodesic between them is not unique)",
                field="end_orientation",
            )
        object.__setattr__(self, "R0", R0)
        object.__setattr__(self, "R1", R1)
        object.__setattr__(self, "T", _as_duration(self.T, "duration"))
        object.__setattr__(self, "law", time_law(self.law))
        object.__setattr__(self, "_u", u)

    @property
    def duration(self) -> float:
        return float(self.T)

    def _evaluate(self, t):
        assert isinstance(self.law, TimeLaw)
        T = float(self.T)
        s, ds, dds = self.law.evaluate(t / T)
        u = self._u
        R = np.array([self.R0 @ pin.exp3(si * u) for si in s])
        axis = self.R0 @ u
        return R, (ds / T)[:, None] * axis, (dds / T**2)[:, None] * axis


def orientation_trajectory(
    duration: float,
    orientation: Any = None,
    start_orientation: Any = None,
    end_orientation: Any = None,
    time_law: LawSpec = "quintic",
) -> OrientationTrajectory:
    """Build the orientation target of a task from scenario values.

    Either ``orientation`` (constant) or both ``start_orientation`` and ``end_orientation``
    (interpolated with ``time_law`` over ``duration`` [s]).
    """
    if orientation is not None:
        if start_orientation is not None or end_orientation is not None:
            raise ScenarioError(
                "give either orientation (constant) or start_orientation and "
                "end_orientation (interpolated), not both",
                field="orientation",
            )
        return ConstantOrientation(orientation, duration)
    if start_orientation is None or end_orientation is None:
        missing = "start_orientation" if start_orientation is None else "end_orientation"
        raise ScenarioError(
            f"missing {missing}: orientation rows need orientation = [roll, pitch, yaw] or "
            "both start_orientation and end_orientation",
            field=missing,
        )
    return OrientationInterpolation(start_orientation, end_orientation, duration, time_law)


def axes_rows(axes: Sequence[str]) -> list[int]:
    """Indices into the 6-vector [linear x, y, z; angular x, y, z] of task axis names."""
    return [TASK_AXES.index(a) for a in axes]


#: Task axis names in the order of a 6-D frame velocity (``LOCAL_WORLD_ALIGNED``).
TASK_AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")


def expand_axes(axes: Sequence[str]) -> tuple[str, ...]:
    """``axes`` with the shorthands expanded: ``"pose"`` -> x, y, z, rx, ry, rz;
    ``"position"`` -> x, y, z; ``"orientation"`` -> rx, ry, rz."""
    out: list[str] = []
    for a in axes:
        if a == "pose":
            out += list(TASK_AXES)
        elif a == "position":
            out += ["x", "y", "z"]
        elif a == "orientation":
            out += ["rx", "ry", "rz"]
        else:
            out.append(a)
    return tuple(out)


__all__ = [
    "DEFAULT_ORIENTATION_TOLERANCE",
    "TASK_AXES",
    "ConstantOrientation",
    "OrientationInterpolation",
    "OrientationTrajectory",
    "axes_rows",
    "check_orientation_tolerance",
    "expand_axes",
    "orientation_angle",
    "orientation_angle_from_transpose",
    "orientation_error",
    "orientation_error_jacobian",
    "orientation_trajectory",
    "rotation_matrix",
]
