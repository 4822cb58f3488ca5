"""Constraint layer: the rows of the augmented Jacobian J_a (paper Eq. 3-6).

Three kinds of constraint act on the paper coordinates ``q`` (n_s,) of a :class:`RobotModel`:

* :class:`FrameTask` — the end-effector task X(q) = X_d(t): chosen rows of a frame's world
  position (paper Eq. 2-3); rows of J are those of the frame's world Jacobian.
* :class:`CoordinatePath` — extra holonomic constraints X_z = Z(q) = Z_d(t) that fix chosen
  coordinates as functions of time (paper Eq. 5, 37): the base path x_f(t), y_f(t), a track
  position, or a joint locked at a constant.
* :class:`NoSlip` — the differential drive's Pfaffian constraint J_c(q) qdot = 0 (paper Eq. 4,
  36): the wheel axle midpoint G, a distance L0 behind the base frame origin F, has no lateral
  velocity: ``xdot_f sin(theta0) - ydot_f cos(theta0) + L0 thetadot0 = 0``.

Each constraint gives its Jacobian rows J_i(q) (dim, n_s), its drift ``Jdot_i(q, qdot) qdot``
and its right-hand sides: for holonomic ones the target (position, velocity, acceleration) at
time t, for nonholonomic ones zero. :class:`ConstraintSet` stacks them into the square J_a
(paper Eq. 6) and solves Eq. 7-8 for qdot and qddot.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from .errors import ConstraintError, SingularJacobianError
from .fast_paths import fast_path_holds
from .orientation import TASK_AXES, axes_rows, expand_axes, orientation_error
from .registry import Registry
from .robot import RobotModel
from .text import one_line
from .trajectory import Trajectory


class TrajectoryLike(Protocol):
    """Anything with ``dim``, ``duration`` [s] and ``evaluate(t) -> (pos, vel, acc)``."""

    dim: int
    duration: float

    def evaluate(self, t): ...


class Constraint(ABC):
    """A block of rows of the augmented Jacobian."""

    name: str
    kind: str  # "task", "holonomic" or "nonholonomic"
    #: the robot base kind this constraint needs (``None``: any)
    requires_base: str | None = None

    @classmethod
    def from_spec(
        cls, params: Mapping[str, Any], trajectory: TrajectoryLike | None = None
    ) -> Constraint:
        """The constraint a scenario describes: ``params`` are its validated keys (see each
        kind), ``trajectory`` its target path when it has one. Registered kinds implement it."""
        raise ConstraintError(f"{cls.__name__} cannot be built from a scenario (no from_spec)")

    @property
    @abstractmethod
    def dim(self) -> int:
        """Number of scalar equations."""

    @abstractmethod
    def jacobian(self, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        """Rows J_i(q), shape (dim, n_s)."""

    @abstractmethod
    def drift(self, robot: RobotModel, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``Jdot_i(q, qdot) qdot``, shape (dim,)."""

    def value(self, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        """h_i(q) for a holonomic constraint (position level), shape (dim,)."""
        raise NotImplementedError

    def target(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Right-hand sides at time t [s]: (position, velocity, acceleration) targets."""
        z = np.zeros(self.dim)
        return z, z, z

    def velocity_target(self, t: float) -> np.ndarray:
        """The velocity part of :meth:`target` at t [s], shape (dim,) (all the integration of
        paper Eq. 7 asks for; kinds with a trajectory evaluate it without the memo)."""
        return self.target(t)[1]

    def residual(self, robot: RobotModel, q: np.ndarray, t: float) -> np.ndarray:
        """Position-level error h_i(q) - h_i,d(t) of a holonomic constraint, shape (dim,)."""
        return self.value(robot, q) - self.target(t)[0]

    @property
    def holonomic(self) -> bool:
        return self.kind != "nonholonomic"

    def coordinates(self, robot: RobotModel) -> tuple[int, ...] | None:
        """Indices of the coordinates this constraint involves, when known a priori."""
        return None

    def singular_hint(self, robot: RobotModel) -> str | None:
        """Why this constraint may make J_a singular, when it knows (for the error message)."""
        return None

    # The same quantities at many samples at once (the desired motion's samples): each kind
    # may override these with vectorised versions that give, row by row, the numbers of the
    # one-sample methods above bit for bit; these defaults call those methods row by row.

    def targets_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`target` at every one of ``times`` [s]: three arrays (N, dim)."""
        rows = [self.target(float(t)) for t in times]
        return tuple(
            np.array([r[k] for r in rows], dtype=float).reshape(len(times), self.dim)
            for k in range(3)
        )

    def residuals_and_jacobians(
        self, robot: RobotModel, Q: np.ndarray, times: np.ndarray, position_targets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """At every row of ``Q`` (N, n_s) and time of ``times`` [s]: :meth:`residual` (zeros
        for a nonholonomic constraint), shape (N, dim), and :meth:`jacobian`, (N, dim, n_s).
        ``position_targets`` (N, dim) are :meth:`targets_at`'s positions at ``times``."""
        if self.holonomic:
            R = np.array([self.residual(robot, q, float(t)) for q, t in zip(Q, times, strict=True)])
        else:
            R = np.zeros((len(Q), self.dim))
        J = np.array([self.jacobian(robot, q) for q in Q])
        return R.reshape(len(Q), self.dim), J.reshape(len(Q), self.dim, robot.n)

    def drifts(self, robot: RobotModel, Q: np.ndarray, Qdot: np.ndarray) -> np.ndarray:
        """:meth:`drift` at every row of ``(Q, Qdot)``, shape (N, dim)."""
        out = np.array([self.drift(robot, q, qd) for q, qd in zip(Q, Qdot, strict=True)])
        return out.reshape(len(Q), self.dim)


def _memo_target(owner, trajectory: TrajectoryLike, t: float):
    """``trajectory.evaluate(t)`` as three 1-D arrays, remembered for the last few times: the
    desired-motion solver asks for the same time several times (projection, rates,
    accelerations, residuals). The arrays are returned read-only, so a caller cannot alter the
    cache."""
    t = float(t)
    preloaded = owner.__dict__.get("_preloaded")
    if preloaded is not None:
        hit = preloaded.get(t)
        if hit is not None:
            return hit
    memo = owner.__dict__.setdefault("_memo", {})
    hit = memo.get(t)
    if hit is None:
        p, v, a = trajectory.evaluate(t)
        if type(trajectory).evaluate is not Trajectory.evaluate:  # (those are fresh float rows)
            p, v, a = (np.array(x, dtype=float, ndmin=1) for x in (p, v, a))
        hit = (p, v, a)
        for x in hit:
            x.flags.writeable = False
        if len(memo) >= 8:
            memo.clear()
        memo[t] = hit
    return hit


def _preload_targets(owner, trajectory: TrajectoryLike | None, times: np.ndarray | None) -> None:
    """Remember ``trajectory.evaluate`` at every one of ``times`` [s] from ONE batched call
    (rows equal to the scalar calls' values), so that :func:`_memo_target` at those times is a
    look-up; None: forget them."""
    if times is None or trajectory is None:
        owner.__dict__.pop("_preloaded", None)
        return
    times = np.asarray(times, dtype=float)
    p, v, a = _targets_at(trajectory, times, -1)
    for x in (p, v, a):
        x.flags.writeable = False
    owner.__dict__["_preloaded"] = {
        t: (p[k], v[k], a[k]) for k, t in enumerate(times.tolist())
    }


def _targets_at(trajectory: TrajectoryLike, times: np.ndarray, dim: int):
    """``trajectory.evaluate`` at ``times`` [s] in one batched call: three float arrays (N, dim)
    (-1: the trajectory's dimension; the rows :func:`_preload_targets` stores)."""
    times = np.asarray(times, dtype=float)
    return tuple(
        np.array(x, dtype=float).reshape(len(times), dim) for x in trajectory.evaluate(times)
    )


def _constant_targets(values: np.ndarray, n: int):
    """A constant target (a locked coordinate) at n times: three arrays (n, len(values))."""
    zero = np.zeros((n, len(values)))
    return np.tile(values, (n, 1)), zero, zero.copy()


def _as_slice(rows: Sequence[int]) -> slice | list[int]:
    """``rows`` as a slice when they are consecutive and increasing, else the list."""
    rows = list(rows)
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return rows


def _check_trajectory(traj: TrajectoryLike, dim: int, owner: str) -> None:
    tdim = getattr(traj, "dim", None)
    if tdim != dim:
        raise ConstraintError(f"{owner}: trajectory has dim {tdim}, expected {dim}")


class FrameTask(Constraint):
    """End-effector task: chosen rows of a frame's world position and orientation follow a path.

    Position rows (``x``, ``y``, ``z``) are rows of the frame origin's world position; their
    Jacobian rows are the linear rows of the ``LOCAL_WORLD_ALIGNED`` frame Jacobian (paper
    Eq. 2-3). Orientation rows (``rx``, ``ry``, ``rz``) are components of the world-frame
    rotation error e = log3(R R_d') (:mod:`dlcc_pin.orientation`); their Jacobian rows are the
    angular rows of the same Jacobian (world angular velocity), their velocity and acceleration
    targets the world rates omega_d, omegadot_d of the orientation trajectory, and their
    position-level target is e = 0. ``"pose"`` is shorthand for all six.

    Args:
        trajectory: desired positions X_d(t) [m] with ``dim`` = number of position axes
            (``None`` when the task has orientation rows only).
        axes: task rows in order, e.g. ``("x", "y")`` for a planar arm or ``("pose",)``.
        frame: frame name; ``None`` is the robot's end-effector frame.
        orientation: an :class:`~dlcc_pin.orientation.OrientationTrajectory`, required when
            the axes include orientation rows.

    Attributes:
        rows: world position components of the position axes (0, 1, 2), in axis order: what
            the simulation's tracking error and the replay compare (tolerances are in [m]).
        rot_rows: world rotation-vector components of the orientation axes (0, 1, 2).
        spatial_rows: indices of all axes into the 6-vector [linear; angular].
    """

    kind = "task"

    @classmethod
    def from_spec(cls, params, trajectory=None) -> FrameTask:
        """``params``: ``axes`` and optionally ``frame``, ``name``; ``trajectory``: X_d(t)."""
        return cls(trajectory, **params)

    def __init__(
        self,
        trajectory: TrajectoryLike | None,
        axes: Sequence[str] = ("x", "y", "z"),
        frame: str | None = None,
        name: str = "task",
        orientation=None,
    ):
        axes = expand_axes(tuple(axes))
        bad = [a for a in axes if a not in TASK_AXES]
        if bad or not axes or len(set(axes)) != len(axes):
            raise ConstraintError(
                f"{name}: task axes must be distinct names among {', '.join(TASK_AXES)} (or "
                f"'pose'); got {list(axes)}"
            )
        self.axes = tuple(axes)
        self.spatial_rows = axes_rows(self.axes)
        self.rows = [r for r in self.spatial_rows if r < 3]
        self.rot_rows = [r - 3 for r in self.spatial_rows if r >= 3]
        self._pos_slots = [i for i, r in enumerate(self.spatial_rows) if r < 3]
        self._rot_slots = [i for i, r in enumerate(self.spatial_rows) if r >= 3]
        self.frame = frame
        self.trajectory = trajectory
        self.orientation = orientation
        self.name = name
        if self.rows:
            if trajectory is None:
                raise ConstraintError(f"{name}: position axes {self.rows} need a trajectory")
            _check_trajectory(trajectory, len(self.rows), name)
        elif trajectory is not None:
            raise ConstraintError(f"{name}: a position trajectory but no position axes")
        if self.rot_rows and orientation is None:
            raise ConstraintError(
                f"{name}: orientation axes {[a for a in self.axes if a[0] == 'r']} need an "
                "orientation trajectory (a constant orientation or two to interpolate)"
            )
        self._position_only = not self.rot_rows
        # the rows taken from the frame's Jacobian: a slice when they follow each other (a
        # view, not numpy's fancy-index copy)
        self._jacobian_rows = _as_slice(self.rows if self._position_only else self.spatial_rows)

    @property
    def dim(self) -> int:
        return len(self.spatial_rows)

    @property
    def duration(self) -> float:
        """Duration of the task's trajectory [s]."""
        src = self.trajectory if self.trajectory is not None else self.orientation
        return float(src.duration)

    def jacobian(self, robot, q):
        if self._position_only:
            return robot.frame_jacobian(q, self.frame)[self._jacobian_rows]
        return robot.frame_jacobian6(q, self.frame)[self._jacobian_rows]

    def drift(self, robot, q, qdot):
        if self._position_only:
            return robot.frame_acceleration_bias(q, qdot, self.frame)[self.rows]
        return robot.frame_acceleration_bias6(q, qdot, self.frame)[self.spatial_rows]

    def value(self, robot, q):
        """World positions of the position rows [m] (orientation rows: use :meth:`residual`)."""
        return robot.frame_position(q, self.frame)[self.rows]

    def residual(self, robot, q, t):
        """Position error [m] on the position rows, log3(R R_d') [rad] on the orientation rows."""
        if self._position_only:
            return self.value(robot, q) - self.target(t)[0]
        out = np.empty(self.dim)
        M = robot.frame_placement(q, self.frame)
        if self.rows:
            out[self._pos_slots] = M.translation[self.rows] - self.position_target(t)[0]
        R_d = self._orientation_target(t)[0]
        out[self._rot_slots] = orientation_error(M.rotation, R_d)[self.rot_rows]
        return out

    def position_target(self, t: float):
        """(position [m], velocity, acceleration) targets of the position rows at t [s]."""
        if not self.rows:
            z = np.zeros(0)
            return z, z, z
        return _memo_target(self, self.trajectory, t)

    def _orientation_target(self, t):
        t = float(t)
        memo = self.__dict__.setdefault("_rot_memo", {})
        hit = memo.get(t)
        if hit is None:
            hit = self.orientation.evaluate(t)
            if len(memo) >= 8:
                memo.clear()
            memo[t] = hit
        return hit

    def target(self, t):
        if self._position_only:
            return _memo_target(self, self.trajectory, t)
        p, v, a = np.zeros(self.dim), np.zeros(self.dim), np.zeros(self.dim)
        if self.rows:
            pp, pv, pa = self.position_target(t)
            p[self._pos_slots], v[self._pos_slots], a[self._pos_slots] = pp, pv, pa
        _, w, wd = self._orientation_target(t)
        v[self._rot_slots], a[self._rot_slots] = w[self.rot_rows], wd[self.rot_rows]
        return p, v, a

    def desired_orientation(self, t: float) -> np.ndarray:
        """R_d(t) (3 x 3), the rotation the orientation rows' error is measured from."""
        return np.array(self._orientation_target(t)[0])

    def velocity_target(self, t):
        if self._position_only:
            return self.trajectory.evaluate(float(t))[1]
        return self.target(t)[1]

    def targets_at(self, times):
        if self._position_only:
            return _targets_at(self.trajectory, times, self.dim)
        p, v, a = (np.zeros((len(times), self.dim)) for _ in range(3))
        if self.rows:
            pp, pv, pa = _targets_at(self.trajectory, times, len(self.rows))
            p[:, self._pos_slots], v[:, self._pos_slots], a[:, self._pos_slots] = pp, pv, pa
        _, w, wd = self._orientation_targets_at(times)
        v[:, self._rot_slots], a[:, self._rot_slots] = w[:, self.rot_rows], wd[:, self.rot_rows]
        return p, v, a

    def _orientation_targets_at(self, times):
        """``orientation.evaluate`` at ``times`` [s] in one call, (R_d, omega_d, omegadot_d)
        with shapes (N, 3, 3), (N, 3), (N, 3): the rows of the one-time calls."""
        R, w, wd = self.orientation.evaluate(np.asarray(times, dtype=float))
        N = len(times)
        return np.reshape(R, (N, 3, 3)), np.reshape(w, (N, 3)), np.reshape(wd, (N, 3))

    def residuals_and_jacobians(self, robot, Q, times, position_targets):
        if self._position_only:
            P, J = robot.frame_positions_and_jacobians(Q, self.frame)
            return P[:, self.rows] - position_targets, J[:, self.rows]
        P, Rot, J = robot.frame_poses_and_jacobians6(Q, self.frame)
        R = np.empty((len(Q), self.dim))
        if self.rows:
            R[:, self._pos_slots] = P[:, self.rows] - position_targets[:, self._pos_slots]
        R_d = self._orientation_targets_at(times)[0]
        errors = np.array([orientation_error(a, b) for a, b in zip(Rot, R_d, strict=True)])
        R[:, self._rot_slots] = errors[:, self.rot_rows]
        return R, J[:, self.spatial_rows]

    def drifts(self, robot, Q, Qdot):
        if self._position_only:
            return robot.frame_acceleration_biases(Q, Qdot, self.frame)[:, self.rows]
        return robot.frame_acceleration_biases(Q, Qdot, self.frame, spatial=True)[
            :, self.spatial_rows]

    def target_batch(self, times: np.ndarray):
        """Position-row targets at many times: three arrays of shape (len(times), len(rows))."""
        if not self.rows:
            z = np.zeros((len(times), 0))
            return z, z, z
        return _targets_at(self.trajectory, times, len(self.rows))


class CoordinatePath(Constraint):
    """Holonomic constraint fixing coordinates as functions of time, Z(q) = q[idx] = Z_d(t).

    Args:
        coordinates: names of paper coordinates (``"x_f"``, ``"y_f"``, a joint name).
        trajectory: their desired values over time; ``None`` with ``values`` locks them.
        values: constant values [m or rad] (a locked joint).
    """

    kind = "holonomic"

    @classmethod
    def from_spec(cls, params, trajectory=None) -> CoordinatePath:
        """``params``: ``coordinates``, ``name`` and, for a lock, ``values`` (then no
        ``trajectory``)."""
        return cls(trajectory=trajectory, **params)

    def __init__(
        self,
        coordinates: Sequence[str],
        trajectory: TrajectoryLike | None = None,
        values: Sequence[float] | None = None,
        name: str = "base_path",
    ):
        self.names = tuple(coordinates)
        if not self.names:
            raise ConstraintError(f"{name}: needs at least one coordinate")
        if (trajectory is None) == (values is None):
            raise ConstraintError(f"{name}: give either a trajectory or constant values")
        if values is not None:
            values = np.asarray(values, dtype=float).reshape(-1)
            if values.shape != (len(self.names),):
                raise ConstraintError(
                    f"{name}: {len(self.names)} coordinates but {values.size} values"
                )
        else:
            _check_trajectory(trajectory, len(self.names), name)
        self.trajectory = trajectory
        self.values = values
        self.name = name
        self._index_cache: dict[int, list[int]] = {}
        self._rows: dict[int, tuple] = {}  # id(robot) -> (robot, its J rows: independent of q)

    @property
    def dim(self) -> int:
        return len(self.names)

    def _idx(self, robot: RobotModel) -> list[int]:
        key = id(robot)
        if key not in self._index_cache:
            self._index_cache[key] = [robot.index(n) for n in self.names]
        return self._index_cache[key]

    def coordinates(self, robot):
        return tuple(self._idx(robot))

    def jacobian(self, robot, q):
        hit = self._rows.get(id(robot))
        if hit is None or hit[0] is not robot:
            rows = np.zeros((self.dim, robot.n))
            rows[np.arange(self.dim), self._idx(robot)] = 1.0
            hit = self._rows[id(robot)] = (robot, rows)
        return hit[1].copy()

    def drift(self, robot, q, qdot):
        return np.zeros(self.dim)

    def value(self, robot, q):
        return np.asarray(q, dtype=float)[self._idx(robot)]

    def target(self, t):
        if self.values is not None:
            z = np.zeros(self.dim)
            return self.values.copy(), z, z
        return _memo_target(self, self.trajectory, t)

    def velocity_target(self, t):
        if self.values is not None:
            return np.zeros(self.dim)
        return self.trajectory.evaluate(float(t))[1]

    def targets_at(self, times):
        if self.values is not None:
            return _constant_targets(self.values, len(times))
        return _targets_at(self.trajectory, times, self.dim)

    def residuals_and_jacobians(self, robot, Q, times, position_targets):
        J = np.zeros((len(Q), self.dim, robot.n))
        J[:, np.arange(self.dim), self._idx(robot)] = 1.0
        return Q[:, self._idx(robot)] - position_targets, J

    def drifts(self, robot, Q, Qdot):
        return np.zeros((len(Q), self.dim))


class JointCombination(Constraint):
    """An extra holonomic constraint (paper Eq. 5): a linear combination of coordinates follows
    a prescribed function of time, ``sum_i w_i q_i = z_d(t)``, one row.

    With a single weight 1 it makes one joint follow ``z_d(t)``: the joint is a redundant
    coordinate (q_r), so it still moves and its motor still drives it, with the torque the
    constrained motion needs (the redundant rows of Eq. 11). This is how a 7-joint arm with a
    6-D pose task has its seventh degree of freedom fixed.

    Args:
        weights: coordinate name -> weight [-] (non-zero), e.g. ``{"panda_joint3": 1.0}`` or
            ``{"panda_joint1": 1.0, "theta0": 1.0}`` (the arm's yaw in the world).
        trajectory: z_d(t) [m or rad] of dimension 1 (e.g. a time law between two values), or
        value: a constant z_d [m or rad].
    """

    kind = "holonomic"

    @classmethod
    def from_spec(cls, params, trajectory=None) -> JointCombination:
        """``params``: ``weights`` (or ``joint`` for one joint with weight 1), ``name``, and
        ``value`` for a constant (then no ``trajectory``)."""
        params = dict(params)
        if "joint" in params:
            params["weights"] = {params.pop("joint"): 1.0}
        return cls(trajectory=trajectory, **params)

    def __init__(
        self,
        weights,
        trajectory: TrajectoryLike | None = None,
        value: float | None = None,
        name: str = "joint_path",
    ):
        self.weights = {str(k): float(v) for k, v in dict(weights).items()}
        if not self.weights:
            raise ConstraintError(f"{name}: needs at least one coordinate with a weight")
        zero = [k for k, v in self.weights.items() if not (math.isfinite(v) and v != 0.0)]
        if zero:
            raise ConstraintError(f"{name}: weights must be finite and non-zero: {zero}")
        if (trajectory is None) == (value is None):
            raise ConstraintError(f"{name}: give either a trajectory or a constant value")
        if trajectory is not None:
            _check_trajectory(trajectory, 1, name)
        elif not math.isfinite(float(value)):
            raise ConstraintError(f"{name}: value must be finite, got {value}")
        self.trajectory = trajectory
        self.value_ = None if value is None else float(value)
        self.name = name
        self._rows: dict[int, np.ndarray] = {}

    @property
    def dim(self) -> int:
        return 1

    def _row(self, robot: RobotModel) -> np.ndarray:
        key = id(robot)
        if key not in self._rows:
            row = np.zeros((1, robot.n))
            for k, w in self.weights.items():
                row[0, robot.index(k)] = w
            self._rows[key] = row
        return self._rows[key]

    def coordinates(self, robot):
        return tuple(robot.index(k) for k in self.weights)

    def jacobian(self, robot, q):
        return self._row(robot).copy()

    def drift(self, robot, q, qdot):
        return np.zeros(1)

    def value(self, robot, q):
        return self._row(robot) @ np.asarray(q, dtype=float)

    def target(self, t):
        if self.value_ is not None:
            z = np.zeros(1)
            return np.array([self.value_]), z, z
        return _memo_target(self, self.trajectory, t)

    def velocity_target(self, t):
        if self.value_ is not None:
            return np.zeros(1)
        return self.trajectory.evaluate(float(t))[1]

    def targets_at(self, times):
        if self.value_ is not None:
            return _constant_targets(np.array([self.value_]), len(times))
        return _targets_at(self.trajectory, times, 1)

    def residuals_and_jacobians(self, robot, Q, times, position_targets):
        row = self._row(robot)
        values = np.array([row @ q for q in Q]).reshape(len(Q), 1)  # row @ q as value() has it
        return values - position_targets, np.broadcast_to(row, (len(Q), 1, robot.n)).copy()

    def drifts(self, robot, Q, Qdot):
        return np.zeros((len(Q), 1))


class NoSlip(Constraint):
    """Differential-drive no-lateral-slip constraint (paper Eq. 36), one row.

    With the base frame at F and the axle midpoint G a distance ``L0`` [m] behind F along the
    base's x axis, the lateral velocity of G vanishes:
    ``J_c qdot = xdot_f sin(theta0) - ydot_f cos(theta0) + L0 thetadot0 = 0``
    (in Pinocchio's local planar velocities: ``vy - L0 wz = 0``).
    """

    kind = "nonholonomic"
    requires_base = "planar"

    @classmethod
    def from_spec(cls, params, trajectory=None) -> NoSlip:
        """``params``: ``L0`` [m] (and optionally ``coordinates``, ``name``)."""
        return cls(**params)

    def __init__(
        self,
        L0: float,
        coordinates: Sequence[str] = ("x_f", "y_f", "theta0"),
        name: str = "no_slip",
    ):
        if not (math.isfinite(L0)):
            raise ConstraintError(f"{name}: L0 must be finite, got {L0}")
        self.L0 = float(L0)
        self.names = tuple(coordinates)
        if len(self.names) != 3:
            raise ConstraintError(f"{name}: needs the three base coordinates (x, y, heading)")
        self.name = name

    @property
    def dim(self) -> int:
        return 1

    def coordinates(self, robot):
        cache = self.__dict__.setdefault("_coordinates", {})  # id(robot) -> (robot, indices)
        hit = cache.get(id(robot))
        if hit is None or hit[0] is not robot:
            hit = cache[id(robot)] = (robot, tuple(robot.index(n) for n in self.names))
        return hit[1]

    def jacobian(self, robot, q):
        ix, iy, ith = self.coordinates(robot)
        J = np.zeros((1, robot.n))
        th = q[ith]
        J[0, ix], J[0, iy], J[0, ith] = math.sin(th), -math.cos(th), self.L0
        return J

    def drift(self, robot, q, qdot):
        ix, iy, ith = self.coordinates(robot)
        th, w = q[ith], qdot[ith]
        return np.array([w * (qdot[ix] * math.cos(th) + qdot[iy] * math.sin(th))])

    def singular_hint(self, robot):
        if self.L0 != 0.0:
            return None
        return (
            f"{self.name}: with L0 = 0 (the axle at the base frame F) the no-slip row does not "
            f"involve the heading {self.names[2]!r}, so it cannot fix it: prescribe the heading "
            f"too (a base path on {self.names[2]!r}) or give the true, non-zero L0"
        )

    def residual(self, robot: RobotModel, q: np.ndarray, qdot: np.ndarray) -> float:
        """J_c(q) qdot [m/s]: zero when the constraint holds."""
        return float(self.jacobian(robot, q)[0] @ qdot)

    def targets_at(self, times):
        return _constant_targets(np.zeros(1), len(times))

    def residuals_and_jacobians(self, robot, Q, times, position_targets):
        ix, iy, ith = self.coordinates(robot)
        J = np.zeros((len(Q), 1, robot.n))
        th = Q[:, ith]
        J[:, 0, ix], J[:, 0, iy], J[:, 0, ith] = np.sin(th), -np.cos(th), self.L0
        return np.zeros((len(Q), 1)), J

    def drifts(self, robot, Q, Qdot):
        ix, iy, ith = self.coordinates(robot)
        th, w = Q[:, ith], Qdot[:, ith]
        return (w * (Qdot[:, ix] * np.cos(th) + Qdot[:, iy] * np.sin(th)))[:, None]


#: the stacked or leaner methods of a constraint and the one-sample methods they mirror
_MIRRORS = {
    "targets_at": ("target",),
    "velocity_target": ("target",),
    "residuals_and_jacobians": ("residual", "value", "jacobian"),
    "drifts": ("drift",),
}


def _fast(c: Constraint, name: str):
    """``c``'s method ``name`` (see :data:`_MIRRORS`), or :class:`Constraint`'s generic one
    when a subclass overrides a mirrored method below it
    (:func:`~dlcc_pin.fast_paths.fast_path_holds`)."""
    if fast_path_holds(type(c), name, _MIRRORS[name], Constraint):
        return getattr(c, name)
    return getattr(Constraint, name).__get__(c)


class ConstraintSet:
    """The augmented system ``J_a qdot = [Xdot_d, Zdot_d, 0]`` (paper Eq. 6-8).

    Args:
        robot: the robot (payload does not matter: the constraints are kinematic).
        constraints: task, holonomic and nonholonomic constraints; their dimensions must add up
            to n_s so that J_a is square.
        max_condition: largest accepted condition number of J_a before it is called singular.
    """

    def __init__(
        self, robot: RobotModel, constraints: Sequence[Constraint], max_condition: float = 1e8
    ):
        self.robot = robot
        self.constraints = tuple(constraints)
        self.max_condition = float(max_condition)
        total = sum(c.dim for c in self.constraints)
        if total != robot.n:
            dims = ", ".join(f"{c.name}: {c.dim}" for c in self.constraints)
            raise ConstraintError(
                f"the constraints give {total} equations ({dims}) but the robot has n_s = "
                f"{robot.n} coordinates ({', '.join(robot.coordinate_names)}); J_a must be "
                "square: add or remove constraints (a base path, a locked joint)"
            )
        names = [c.name for c in self.constraints]
        if len(set(names)) != len(names):
            raise ConstraintError(f"constraint names must be distinct, got {names}")
        self.row_owner: list[str] = []
        self._slices: list[slice] = []  # the rows of each constraint in J_a
        for c in self.constraints:
            self._slices.append(slice(len(self.row_owner), len(self.row_owner) + c.dim))
            self.row_owner += [c.name] * c.dim
        # each constraint's velocity_target (or the generic one, see _fast) with its rows,
        # resolved once: velocity_targets is the desired-motion integrator's right-hand side
        self._velocity_targets = [
            (_fast(c, "velocity_target"), rows)
            for c, rows in zip(self.constraints, self._slices, strict=True)
        ]

    def free_coordinates(self) -> tuple[int, ...]:
        """Indices of the coordinates no extra or nonholonomic constraint involves (the arm's):
        the default non-redundant coordinates q_nr."""
        used: set[int] = set()
        for c in self.constraints:
            if c.kind != "task":
                used |= set(c.coordinates(self.robot) or ())
        return tuple(i for i in range(self.robot.n) if i not in used)

    @property
    def holonomic(self) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if c.holonomic)

    @property
    def nonholonomic(self) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if not c.holonomic)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The augmented Jacobian J_a(q), shape (n_s, n_s) (paper Eq. 6)."""
        n = self.robot.n
        J = np.empty((n, n))
        for c, rows in zip(self.constraints, self._slices, strict=True):
            J[rows] = c.jacobian(self.robot, q)
        return J

    def drift(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``Jdot_a qdot``, shape (n_s,)."""
        return np.concatenate([c.drift(self.robot, q, qdot) for c in self.constraints])

    def preload_targets(self, times: np.ndarray | None) -> None:
        """Evaluate every constraint's target trajectory at all of ``times`` [s] in one batched
        call each and remember the values (the same numbers as the scalar calls), so that
        :meth:`targets` and :meth:`position_residual` at those times are look-ups (the
        desired-motion solver asks for every sample time several times); None: forget them."""
        for c in self.constraints:
            _preload_targets(c, getattr(c, "trajectory", None), times)

    def targets(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked right-hand sides at time t: positions (holonomic rows; 0 elsewhere),
        velocities ``[Xdot_d, Zdot_d, 0]`` and accelerations ``[Xddot_d, Zddot_d, 0]``."""
        out = np.empty((3, self.robot.n))
        for c, rows in zip(self.constraints, self._slices, strict=True):
            p, v, a = c.target(t)
            out[0, rows], out[1, rows], out[2, rows] = p, v, a
        return out[0], out[1], out[2]

    def velocity_targets(self, t: float) -> np.ndarray:
        """``[Xdot_d, Zdot_d, 0]`` at time t [s] (:meth:`targets`' velocities), shape (n_s,)."""
        out = np.empty(self.robot.n)
        for velocity_target, rows in self._velocity_targets:
            out[rows] = velocity_target(t)
        return out

    def position_residual(self, q: np.ndarray, t: float) -> np.ndarray:
        """h(q) - h_d(t) on the holonomic rows, 0 on the nonholonomic rows, shape (n_s,)."""
        out = []
        for c in self.constraints:
            if c.holonomic:
                out.append(c.residual(self.robot, q, t))
            else:
                out.append(np.zeros(c.dim))
        return np.concatenate(out)

    def velocity_residual(self, q: np.ndarray, qdot: np.ndarray, t: float) -> np.ndarray:
        """``J_a qdot - [Xdot_d, Zdot_d, 0]``, shape (n_s,)."""
        return self.jacobian(q) @ qdot - self.targets(t)[1]

    def check_condition(self, J: np.ndarray, q: np.ndarray, t: float | None) -> float:
        """Condition number of J_a; raise :class:`SingularJacobianError` when too large."""
        s = np.linalg.svd(J, compute_uv=False)
        cond = math.inf if s[-1] <= 0.0 else float(s[0] / s[-1])
        if not cond <= self.max_condition:
            U, _, _ = np.linalg.svd(J)
            weights = np.abs(U[:, -1])
            involved = sorted({self.row_owner[i] for i in np.flatnonzero(weights > 0.3)})
            when = f" at t = {t:.4f} s" if t is not None else ""
            hints = [
                h
                for c in self.constraints
                if c.name in involved and (h := c.singular_hint(self.robot)) is not None
            ]
            raise SingularJacobianError(
                f"augmented Jacobian J_a is singular{when} (condition {cond:.3g} > "
                f"{self.max_condition:.3g}); constraints involved: {', '.join(involved)}; "
                f"q = {one_line(q)}"
                + "".join(f"; {h}" for h in hints),
                t=t,
                q=np.array(q),
                condition=cond,
            )
        return cond

    # -- the same at many samples (the desired motion's), row by row the numbers above --------

    def targets_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`targets` at every one of ``times`` [s]: three arrays (N, n_s), one batched
        trajectory evaluation per constraint."""
        parts = [_fast(c, "targets_at")(times) for c in self.constraints]
        return tuple(np.concatenate([p[k] for p in parts], axis=1) for k in range(3))

    def residuals_and_jacobians(
        self, Q: np.ndarray, times: np.ndarray, position_targets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`position_residual` (N, n_s) and :meth:`jacobian` (N, n_s, n_s) at every row
        of ``Q`` (N, n_s) and time of ``times`` [s], from one kinematics pass per row and
        constraint; ``position_targets`` (N, n_s) are :meth:`targets_at`'s positions."""
        R = np.empty(Q.shape)
        J = np.empty((len(Q), self.robot.n, self.robot.n))
        for c, rows in zip(self.constraints, self._slices, strict=True):
            R[:, rows], J[:, rows] = _fast(c, "residuals_and_jacobians")(
                self.robot, Q, times, position_targets[:, rows]
            )
        return R, J

    def drifts(self, Q: np.ndarray, Qdot: np.ndarray) -> np.ndarray:
        """:meth:`drift` at every row of ``(Q, Qdot)`` (N, n_s): shape (N, n_s)."""
        return np.concatenate(
            [_fast(c, "drifts")(self.robot, Q, Qdot) for c in self.constraints], axis=1
        )

    def conditions(self, J: np.ndarray) -> np.ndarray:
        """The condition number :meth:`check_condition` computes, of every matrix of ``J``
        (N, n_s, n_s), without raising: shape (N,) (inf for a singular one)."""
        s = np.linalg.svd(J, compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(s[:, -1] <= 0.0, math.inf, s[:, 0] / s[:, -1])

    def velocities(self, q: np.ndarray, t: float) -> np.ndarray:
        """qdot = J_a^-1 [Xdot_d, Zdot_d, 0] (paper Eq. 7)."""
        return np.linalg.solve(self.jacobian(q), self.velocity_targets(t))

    def accelerations(self, q: np.ndarray, qdot: np.ndarray, t: float) -> np.ndarray:
        """qddot = J_a^-1 ([Xddot_d, Zddot_d, 0] - Jdot_a qdot) (paper Eq. 8)."""
        return np.linalg.solve(self.jacobian(q), self.targets(t)[2] - self.drift(q, qdot))


#: constraint kinds a scenario can build, name -> class with ``from_spec(params, trajectory)``.
#: Nonholonomic kinds are the valid values of ``[redundancy] nonholonomic`` (besides "none").
CONSTRAINT_KINDS: Registry[type[Constraint]] = Registry("constraint kind")
CONSTRAINT_KINDS.register("frame_task", FrameTask)
CONSTRAINT_KINDS.register("coordinate_path", CoordinatePath)
CONSTRAINT_KINDS.register("joint_path", JointCombination)
CONSTRAINT_KINDS.register("differential_drive", NoSlip)


def nonholonomic_kinds() -> tuple[str, ...]:
    """The registered nonholonomic constraint kinds (``[redundancy] nonholonomic`` values)."""
    return CONSTRAINT_KINDS.names(lambda c: c.kind == "nonholonomic")


__all__ = [
    "CONSTRAINT_KINDS",
    "Constraint",
    "ConstraintSet",
    "CoordinatePath",
    "FrameTask",
    "JointCombination",
    "NoSlip",
    "TrajectoryLike",
    "nonholonomic_kinds",
]
