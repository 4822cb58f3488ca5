"""Desired motion q_d(t), qdot_d(t), qddot_d(t) from the augmented system (paper Eq. 7-8).

The velocities solve ``J_a(q) qdot = [Xdot_d, Zdot_d, 0]`` (Eq. 7); integrating them gives q(t).
The holonomic rows (task, base path) are then enforced exactly at every sample by Newton steps on
the same square system, ``J_a dq = -[h(q) - h_d(t); 0]``: the correction itself satisfies the
nonholonomic rows to first order, so it never moves the coordinates those rows determine (the
heading of a differential drive). The nonholonomic rows cannot be projected (they are not
integrable); they hold to the integrator's tolerance in q and to machine precision in qdot,
which is solved from J_a at the corrected q. Accelerations come from Eq. 8.

Between samples, :meth:`DesiredMotion.sample` interpolates with quintic Hermite polynomials
(q, qdot, qddot at both ends), so the simulation can ask for any time.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .constraints import ConstraintSet
from .errors import (
    ConstraintError,
    DlccError,
    JointLimitError,
    ShapeError,
    SingularJacobianError,
    UnreachableTargetError,
)
from .limits import check_motion_size
from .text import one_line

#: samples :func:`_samples_at_once` treats together (its stacked Jacobians take
#: 8 n_s^2 bytes each)
SAMPLES_AT_ONCE = 4096

#: integration budget of the desired motion: right-hand-side evaluations per stored sample up
#: to the time reached, plus 2000 (DOP853 needs about 1.2 per sample on the shipped
#: scenarios); past it the motion is refused instead of hanging
RHS_EVALUATIONS_PER_SAMPLE = 20


class _OverBudget(Exception):
    def __init__(self, t: float, q: np.ndarray, evaluations: int):
        self.t, self.q, self.evaluations = float(t), np.array(q), evaluations


@dataclass(frozen=True)
class DesiredMotion:
    """The desired motion on a uniform time grid, in paper coordinates.

    Attributes:
        t: sample times [s], shape (N,).
        q, qdot, qddot: coordinates and their derivatives, shape (N, n_s).
        ee: world position of the end-effector frame [m], shape (N, 3).
        condition: condition number of J_a at each sample, shape (N,).
        holonomic_residual: max |h(q) - h_d(t)| over the holonomic rows [m or rad], (N,).
        nonholonomic_residual: max |J_c qdot| over the nonholonomic rows [m/s], (N,).
        velocity_residual: max |J_a qdot - rhs| [m/s or rad/s], (N,).
        coordinate_names: names of the n_s coordinates.
        qddot_left: left-hand limits of the accelerations, (N, n_s); they differ from ``qddot``
            (right-hand) where a target's acceleration jumps at a grid time, e.g. at the corners
            of a path with rest-to-rest laws. Interpolation on [t_k, t_k+1] uses ``qddot[k]``
            and ``qddot_left[k+1]``; a jump *between* grid times is not represented, so put
            the junctions of piecewise trajectories on the grid (``dt`` dividing them).
        q_guess: the initial configuration given, before its projection onto the constraints
            (``q[0]`` is the projected one; :attr:`start_move` is how far it moved).
        start_offset_m, start_offset_rad: distance [m] and rotation angle [rad] between the
            task frame at ``q_guess`` and the task's start (position and orientation rows).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    ee: np.ndarray
    condition: np.ndarray
    holonomic_residual: np.ndarray
    nonholonomic_residual: np.ndarray
    velocity_residual: np.ndarray
    coordinate_names: tuple[str, ...] = field(default=())
    qddot_left: np.ndarray | None = None
    q_guess: np.ndarray | None = None
    start_offset_m: float = 0.0
    start_offset_rad: float = 0.0
    # the last few samplings of read-only time arrays (the simulator's stage grids), by identity
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.qddot_left is None:
            object.__setattr__(self, "qddot_left", self.qddot)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def start_move(self) -> float:
        """Largest change of a coordinate by the initial projection [rad or m]."""
        if self.q_guess is None:
            return 0.0
        return float(np.max(np.abs(self.q[0] - self.q_guess), initial=0.0))

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def sample(self, times: np.ndarray | float):
        """Quintic Hermite interpolation of (q, qdot, qddot) at ``times`` [s].

        Returns arrays of shape (len(times), n_s) (or (n_s,) for a scalar time). Times outside
        the grid are clamped to its ends. A read-only ``times`` array (the simulator's stage
        times) is sampled once: later calls with the same array return the same read-only
        arrays.
        """
        frozen = isinstance(times, np.ndarray) and not times.flags.writeable and times.ndim == 1
        if frozen:
            hit = self._memo.get(id(times))
            if hit is not None and hit[0] is times:
                return hit[1]
            out = self._sample(times)
            for a in out:
                a.setflags(write=False)
            if len(self._memo) >= 4:
                self._memo.clear()
            self._memo[id(times)] = (times, out)
            return out
        return self._sample(times)

    def _sample(self, times):
        scalar = np.ndim(times) == 0
        ts = np.clip(np.atleast_1d(np.asarray(times, dtype=float)), self.t[0], self.t[-1])
        h = self.dt
        k = np.clip(np.floor((ts - self.t[0]) / h).astype(int), 0, len(self.t) - 2)
        s = ((ts - self.t[k]) / h)[:, None]
        p0, p1 = self.q[k], self.q[k + 1]
        v0, v1 = self.qdot[k] * h, self.qdot[k + 1] * h
        a0, a1 = self.qddot[k] * h * h, self.qddot_left[k + 1] * h * h
        s2, s3, s4, s5 = s * s, s**3, s**4, s**5
        # quintic Hermite basis (value, first and second derivative) on [0, 1]
        h00 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h10 = s - 6 * s3 + 8 * s4 - 3 * s5
        h20 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5
        h01 = 10 * s3 - 15 * s4 + 6 * s5
        h11 = -4 * s3 + 7 * s4 - 3 * s5
        h21 = 0.5 * s3 - s4 + 0.5 * s5
        d00 = -30 * s2 + 60 * s3 - 30 * s4
        d10 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d20 = s - 4.5 * s2 + 6 * s3 - 2.5 * s4
        d01 = -d00
        d11 = -12 * s2 + 28 * s3 - 15 * s4
        d21 = 1.5 * s2 - 4 * s3 + 2.5 * s4
        e00 = -60 * s + 180 * s2 - 120 * s3
        e10 = -36 * s + 96 * s2 - 60 * s3
        e20 = 1 - 9 * s + 18 * s2 - 10 * s3
        e01 = -e00
        e11 = -24 * s + 84 * s2 - 60 * s3
        e21 = 3 * s - 12 * s2 + 10 * s3
        q = h00 * p0 + h10 * v0 + h20 * a0 + h01 * p1 + h11 * v1 + h21 * a1
        qd = (d00 * p0 + d10 * v0 + d20 * a0 + d01 * p1 + d11 * v1 + d21 * a1) / h
        qdd = (e00 * p0 + e10 * v0 + e20 * a0 + e01 * p1 + e11 * v1 + e21 * a1) / (h * h)
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def max_residuals(self) -> dict[str, float]:
        """Largest constraint residuals along the motion."""
        return {
            "holonomic": float(self.holonomic_residual.max()),
            "nonholonomic": float(self.nonholonomic_residual.max()),
            "velocity": float(self.velocity_residual.max()),
            "max_condition": float(self.condition.max()),
        }


def motion_arrays(motion: DesiredMotion) -> dict[str, np.ndarray]:
    """The motion's fields as arrays (what the disk cache stores; see :func:`motion_from_arrays`).
    A field that is None is left out."""
    out = {}
    for f in dataclasses.fields(motion):
        if f.init:
            value = getattr(motion, f.name)
            if value is not None:
                out[f.name] = np.asarray(value, dtype=str if f.name.endswith("names") else float)
    return out


def motion_from_arrays(arrays: dict[str, np.ndarray]) -> DesiredMotion:
    """The :class:`DesiredMotion` of :func:`motion_arrays` (bit for bit)."""
    kwargs = {}
    for f in dataclasses.fields(DesiredMotion):
        if f.init and f.name in arrays:
            a = arrays[f.name]
            if f.name.endswith("names"):
                kwargs[f.name] = tuple(str(x) for x in a)
            elif a.ndim == 0:
                kwargs[f.name] = float(a)
            else:
                kwargs[f.name] = np.array(a, dtype=float)
    return DesiredMotion(**kwargs)


def cached_motion(cache, key: str, solve: Callable[[], DesiredMotion]) -> DesiredMotion:
    """The desired motion of entry ``key`` of a :class:`~dlcc_pin.cache.DiskCache` (None: no
    cache), solved and stored on a miss."""
    if cache is None:
        return solve()
    names = [f.name for f in dataclasses.fields(DesiredMotion) if f.init]
    hit = cache.load("desired_motion", key, ("t",))
    if hit is not None:
        try:
            with np.load(cache.path("desired_motion", key), allow_pickle=False) as data:
                return motion_from_arrays({n: data[n] for n in names if n in data})
        except Exception:  # unreadable after all: solve again and rewrite it
            cache.path("desired_motion", key).unlink(missing_ok=True)
    motion = solve()
    cache.save("desired_motion", key, motion_arrays(motion))
    return motion


def project(
    cset: ConstraintSet, q: np.ndarray, t: float, *, tol: float = 1e-12, max_iter: int = 25
) -> np.ndarray:
    """Newton-project q onto the holonomic constraints at time t (see the module docstring).

    Raises:
        UnreachableTargetError: Newton does not converge (the target is out of reach).
        SingularJacobianError: J_a is singular on the way.
    """
    q = np.array(q, dtype=float)
    res = cset.position_residual(q, t)
    for _ in range(max_iter):
        if np.max(np.abs(res)) <= tol:
            return q
        J = cset.jacobian(q)
        try:
            cset.check_condition(J, q, t)
        except SingularJacobianError as exc:
            message = reach_diagnosis(cset, [t], q)
            if message is not None:
                raise UnreachableTargetError(message, t=t, q=q) from exc
            raise
        step = np.linalg.solve(J, res)
        # damp huge steps (far from the solution) so Newton stays on the branch
        norm = float(np.linalg.norm(step))
        if norm > 0.5:
            step *= 0.5 / norm
        q -= step
        res = cset.position_residual(q, t)
    if np.max(np.abs(res)) <= max(tol, 1e-10):
        return q
    message = reach_diagnosis(cset, [t], q)
    if message is not None:
        raise UnreachableTargetError(message, t=t, q=q)
    worst = int(np.argmax(np.abs(res)))
    raise UnreachableTargetError(
        f"cannot reach the target of constraint {cset.row_owner[worst]!r} at t = {t:.4f} s: "
        f"residual {np.max(np.abs(res)):.3g} after {max_iter} Newton steps "
        f"(q = {one_line(q)}); the target is probably out of reach",
        t=t,
        distance=float(np.max(np.abs(res))),
        q=q,
    )


def _arm_coordinates(cset: ConstraintSet) -> list[int]:
    """Coordinates no extra or nonholonomic constraint prescribes (the arm's)."""
    return list(cset.free_coordinates())


def reach_diagnosis(
    cset: ConstraintSet, times, q: np.ndarray, *, inner: bool = False
) -> str | None:
    """Say whether a task target lies beyond the arm's reach at some of ``times`` [s].

    The *anchor* is the last joint on the chain to the task frame whose origin the arm
    coordinates cannot move (e.g. a shoulder on the axis of a base rotation); a rigid chain
    reaches at most the sum of the distances between the following joint origins and the frame.
    Prescribed coordinates take their values at each time; other coordinates (a heading, the arm)
    keep those of ``q``; coordinates outside the task rows take the current frame position.
    Returns a message naming the first time out of reach, the distance and the reach, or None.

    ``inner``: also say when the target comes closer to the anchor than the chain can fold (the
    inner workspace boundary: the longest segment less the others). Only for a motion that
    already broke down: rows outside the task keep the frame's current position, so the check
    is a diagnosis there, not a proof.
    """
    import pinocchio as pin

    robot = cset.robot
    arm = _arm_coordinates(cset)
    first = None
    worst = None
    for t in np.atleast_1d(np.asarray(times, dtype=float)):
        qt = np.array(q, dtype=float)
        for c in cset.holonomic:
            if c.kind == "holonomic" and c.coordinates(robot) is not None:
                qt[list(c.coordinates(robot))] = c.target(float(t))[0]
        q_pin, _ = robot.to_pinocchio(qt)
        pin.forwardKinematics(robot.model, robot.data, q_pin)
        pin.updateFramePlacements(robot.model, robot.data)
        pin.computeJointJacobians(robot.model, robot.data, q_pin)
        for c in cset.constraints:
            if c.kind != "task" or not c.rows:
                continue
            fid = robot.frame_id(getattr(c, "frame", None))
            frame_pos = robot.data.oMf[fid].translation.copy()
            target = frame_pos.copy()
            target[c.rows] = c.position_target(float(t))[0]
            chain = [j for j in robot.model.supports[robot.model.frames[fid].parentJoint] if j > 0]
            origins = [robot.data.oMi[j].translation.copy() for j in chain] + [frame_pos]
            anchor = 0
            for i, j in enumerate(chain):
                J = pin.getJointJacobian(
                    robot.model, robot.data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                )[:3]
                J = J @ robot.velocity_map(qt) if robot.base.kind == "planar" else J
                if np.max(np.abs(J[:, arm]), initial=0.0) < 1e-9:
                    anchor = i
            segments = [
                float(np.linalg.norm(origins[k + 1] - origins[k]))
                for k in range(anchor, len(chain))
            ]
            reach = sum(segments)
            fold = max(0.0, 2.0 * max(segments, default=0.0) - reach)
            dist = float(np.linalg.norm(target - origins[anchor]))
            if inner and dist < fold - 1e-9 and first is None:
                return (
                    f"the target of {c.name!r} comes inside the inner workspace boundary at "
                    f"t = {float(t):.4f} s: {one_line(target, 3)} m is {dist:.3f} m from joint "
                    f"{robot.model.names[chain[anchor]]!r}, closer than the arm can fold (at "
                    f"least {fold:.3f} m: its longest segment less the others); the arm folds "
                    f"up there, q = {_named(robot, q)}"
                )
            if dist > reach + 1e-9:
                info = (float(t), dist, reach, robot.model.names[chain[anchor]], c.name, target)
                first = first or info
                if worst is None or dist - reach > worst[1] - worst[2]:
                    worst = info
    if first is None:
        return None
    t0, d0, reach, joint, name, target = first
    msg = (
        f"the target of {name!r} leaves the reach at t = {t0:.4f} s: "
        f"{one_line(target, 3)} m is {d0:.3f} m from joint {joint!r}, "
        f"beyond which the arm reaches at most {reach:.3f} m"
    )
    if worst is not first:
        msg += (
            f"; the farthest target, at t = {worst[0]:.4f} s, is {worst[1]:.3f} m from it "
            f"(out of reach by {worst[1] - worst[2]:.3f} m)"
        )
    return msg


def diagnose_failure(cset: ConstraintSet, t: float, q: np.ndarray, t_end: float, dt: float) -> None:
    """Raise the most telling error for a desired motion that broke down at time t [s].

    An arm that stretches towards an unreachable target makes J_a singular just *before* the
    target leaves the reach, so the reach is checked from t to the end of the motion.
    """
    message = reach_diagnosis(cset, np.arange(t, t_end + 0.5 * dt, dt), q)
    if message is not None:
        message += f" (the desired motion breaks down at t = {t:.4f} s as the arm stretches)"
        raise UnreachableTargetError(message, t=t, q=np.array(q))
    message = reach_diagnosis(cset, np.arange(t, min(t_end, t + 10 * dt) + 0.5 * dt, dt), q,
                              inner=True)
    if message is not None:
        message += f" (the desired motion breaks down at t = {t:.4f} s)"
        raise UnreachableTargetError(message, t=t, q=np.array(q))
    cset.check_condition(cset.jacobian(q), q, t)


def _named(robot, q) -> str:
    """``name = value`` for every paper coordinate of q (rounded)."""
    return ", ".join(
        f"{n} = {float(v):.4g}" for n, v in zip(robot.coordinate_names, q, strict=True)
    )


def _breakdown_message(cset: ConstraintSet, t: float, q, scipy_message: str) -> str:
    """The error of an integration that stopped at t [s] without a clearer diagnosis: when, the
    configuration, where the task frame and its target are, and the usual causes."""
    try:
        J = cset.jacobian(q)
        s = np.linalg.svd(J, compute_uv=False)
        cond = math.inf if s[-1] <= 0.0 else float(s[0] / s[-1])
        cond_text = f"condition {cond:.3g}, refused above {cset.max_condition:.3g}"
    except (np.linalg.LinAlgError, ValueError, DlccError):
        cond_text = "its condition not computable"
    where = ""
    task = next((c for c in cset.constraints if c.kind == "task" and c.rows), None)
    if task is not None:
        try:
            frame = cset.robot.frame_placement(q, getattr(task, "frame", None)).translation
            goal = np.array(frame, dtype=float)
            goal[list(task.rows)] = task.position_target(float(t))[0]
            where = (
                f"; the task frame is at {one_line(frame, 4)} m, its target "
                f"{one_line(goal, 4)} m"
            )
        except (np.linalg.LinAlgError, ValueError, DlccError):
            where = ""
    why = f" (scipy: {scipy_message.strip()})" if scipy_message else ""
    return (
        f"integration of the desired motion stopped at t = {t:.4f} s{why}: the augmented "
        f"Jacobian J_a is (near) singular there ({cond_text}) or the target sits at the edge "
        f"of the arm's reach (stretched out or folded up); q = {_named(cset.robot, q)}{where}. "
        "Move the path away from the workspace boundary (or slow it there), or start on "
        "another branch (initial configuration)"
    )


def start_offsets(cset: ConstraintSet, q: np.ndarray) -> tuple[float, float]:
    """Distance [m] and rotation angle [rad] between the task frame at ``q`` and the task's
    start (t = 0), over the position and the orientation rows of every task."""
    d_m = d_rad = 0.0
    for c in cset.constraints:
        if c.kind != "task":
            continue
        res = c.residual(cset.robot, q, 0.0)
        pos = [i for i, r in enumerate(getattr(c, "spatial_rows", range(c.dim))) if r < 3]
        rot = [i for i in range(c.dim) if i not in pos]
        d_m = max(d_m, float(np.linalg.norm(res[pos])))
        d_rad = max(d_rad, float(np.linalg.norm(res[rot])))
    return d_m, d_rad


def start_offset_message(cset, q0, offset_m: float, offset_rad: float, tol: float) -> str:
    """The refusal of a start too far from the task's start, with the frame's actual pose."""
    task = next(c for c in cset.constraints if c.kind == "task")
    M = cset.robot.frame_placement(q0, getattr(task, "frame", None))
    import pinocchio as pin

    rpy = pin.rpy.matrixToRpy(M.rotation)
    rotates = any(r >= 3 for r in getattr(task, "spatial_rows", ()))
    angle = f" and {offset_rad:.3g} rad" if rotates else ""
    return (
        f"the initial configuration puts the task frame {offset_m * 1e3:.3g} mm{angle} "
        f"from the task's start, more than {tol:g} m{' (or rad)' if rotates else ''} "
        "([task] start_tolerance); it would be "
        "projected onto the constraints silently. At the initial configuration the frame is "
        f"at {one_line(M.translation, 5, ', ')} m, roll-pitch-yaw "
        f"{one_line(rpy, 5, ', ')} rad: start the task there, "
        "correct the initial configuration, or allow the offset (start_tolerance)"
    )


def check_position_limits(robot, times: np.ndarray, q: np.ndarray, *, tol: float = 1e-9) -> None:
    """Refuse a motion that leaves a joint's URDF position limits.

    Args:
        robot: the :class:`~dlcc_pin.robot.RobotModel` (its ``position_limits``).
        times: sample times [s], shape (N,); q: paper coordinates, shape (N, n_s).
        tol: allowance beyond a limit [rad or m] (rounding).

    Raises:
        JointLimitError: naming the joint, the limit, the value and the first time it is left.
    """
    lo, hi = robot.position_limits()
    q = np.atleast_2d(np.asarray(q, dtype=float))
    below = q < lo - tol
    above = q > hi + tol
    bad = below | above
    if not bad.any():
        return
    k = int(np.argmax(bad.any(axis=1)))
    i = int(np.argmax(bad[k]))
    name = robot.coordinate_names[i]
    side, limit = ("lower", lo[i]) if below[k, i] else ("upper", hi[i])
    worst = float(np.max(np.where(below[:, i], lo[i] - q[:, i], np.where(above[:, i],
                                                                        q[:, i] - hi[i], 0.0))))
    raise JointLimitError(
        f"the motion leaves the URDF position limits of joint {name!r}: q = {q[k, i]:.6g} at "
        f"t = {float(times[k]):.4f} s is beyond its {side} limit {limit:.6g} (range "
        f"[{lo[i]:.6g}, {hi[i]:.6g}] rad or m; at most {worst:.3g} beyond it)",
        joint=name,
        side=side,
        limit=float(limit),
        value=float(q[k, i]),
        t=float(times[k]),
    )


@dataclass(frozen=True)
class MotionOptions:
    """How :func:`solve_desired_motion` integrates, projects and checks the motion.

    Attributes:
        rtol, atol: tolerances of the DOP853 integration of Eq. 7.
        tol: Newton tolerance on the holonomic residuals [m or rad].
        check_limits: refuse a motion that leaves a joint's URDF position limits
            (:func:`check_position_limits`).
        start_tolerance: refuse an initial configuration whose task frame is more than this
            far from the task's start [m; and rad for orientation rows] (the projection would
            move it there without a word); None: no check. The offsets and the projection's
            move are in the result (``start_offset_m``, ``start_offset_rad``, ``q_guess``).
    """

    rtol: float = 1e-11
    atol: float = 1e-12
    tol: float = 1e-12
    check_limits: bool = True
    start_tolerance: float | None = None


def solve_desired_motion(
    cset: ConstraintSet,
    q0: np.ndarray,
    duration: float,
    dt: float = 0.005,
    options: MotionOptions | None = None,
    **changes,
) -> DesiredMotion:
    """Integrate paper Eq. 7 from ``q0`` and project every sample (see the module docstring).

    Args:
        cset: the augmented constraint set.
        q0: initial configuration guess [paper coordinates]; projected onto the constraints at
            t = 0 first (so it only needs to pick the branch, e.g. the elbow sign).
        duration: length of the motion [s].
        dt: sample spacing [s] (the grid the result is stored on).
        options: :class:`MotionOptions` (tolerances, limit and start checks); keyword
            ``changes`` (``rtol=``, ``start_tolerance=``, ...) replace some of its fields.

    Raises:
        UnreachableTargetError, SingularJacobianError: with the time and configuration.
        JointLimitError: the motion leaves a URDF position limit (joint, limit, value, time).
        ConstraintError: the start is farther than ``start_tolerance`` from the task's start.
    """
    opts = replace(options or MotionOptions(), **changes)
    if not (duration > 0.0 and dt > 0.0):
        raise ConstraintError(f"duration and dt must be > 0 s, got {duration}, {dt}")
    robot = cset.robot
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (robot.n,):
        raise ShapeError("q0", (robot.n,), q0.shape)
    check_motion_size(duration, dt)
    n_steps = max(1, math.ceil(duration / dt - 1e-9))
    dt = duration / n_steps  # a whole number of steps that ends exactly at the end
    times = np.linspace(0.0, n_steps * dt, n_steps + 1)
    offset_m, offset_rad = start_offsets(cset, q0)
    if opts.start_tolerance is not None and max(offset_m, offset_rad) > opts.start_tolerance:
        raise ConstraintError(
            start_offset_message(cset, q0, offset_m, offset_rad, opts.start_tolerance)
        )
    q_start = project(cset, q0, 0.0, tol=opts.tol)
    sol = _integrate(cset, q_start, times, duration, opts)
    arrays = _samples(cset, sol.y, times, opts.tol)
    if opts.check_limits:
        check_position_limits(robot, times, arrays["q"])
    return DesiredMotion(
        t=times,
        **arrays,
        coordinate_names=robot.coordinate_names,
        q_guess=np.array(q0),
        start_offset_m=offset_m,
        start_offset_rad=offset_rad,
    )


def _integrate(cset: ConstraintSet, q_start, times, duration: float, opts: MotionOptions):
    """DOP853 on Eq. 7 from ``q_start`` over ``times`` (stopping where J_a turns singular),
    with the failures turned into the package's errors."""
    dt = float(times[1] - times[0]) if len(times) > 1 else duration
    log_max_cond = float(np.log(cset.max_condition))
    evaluations = 0

    def rhs(t, q):
        nonlocal evaluations
        evaluations += 1
        # DOP853 shrinking its steps without end (a motion too fast): refuse, do not hang
        if evaluations > RHS_EVALUATIONS_PER_SAMPLE * (t / dt + 1.0) + 2000:
            raise _OverBudget(t, q, evaluations)
        return np.linalg.solve(cset.jacobian(q), cset.velocity_targets(t))

    def singular(t, q):  # crosses zero where cond(J_a) reaches max_condition
        sv = np.linalg.svd(cset.jacobian(q), compute_uv=False)
        return log_max_cond - float(np.log(sv[0] / max(sv[-1], 1e-300)))

    singular.terminal = True
    from scipy.integrate import solve_ivp  # here: a cached motion never needs scipy

    try:
        sol = solve_ivp(
            rhs,
            (0.0, times[-1]),
            q_start,
            method="DOP853",
            t_eval=times,
            rtol=opts.rtol,
            atol=opts.atol,
            events=singular,
        )
    except np.linalg.LinAlgError:
        sol = None
    except _OverBudget as stop:
        for inner in (False, True):  # an arm stretched or folded past its workspace, first
            span = np.arange(stop.t, min(times[-1], stop.t + 10 * dt) + 0.5 * dt, dt)
            message = reach_diagnosis(cset, span, stop.q, inner=inner)
            if message is not None:
                raise UnreachableTargetError(
                    message + f" (the desired motion breaks down at t = {stop.t:.4f} s)",
                    t=float(stop.t),
                    q=np.array(stop.q),
                ) from None
        raise ConstraintError(
            f"the desired motion took {stop.evaluations} integration steps to reach "
            f"t = {stop.t:.6g} s of {duration:g} s, more than {RHS_EVALUATIONS_PER_SAMPLE} per "
            f"{dt:g} s sample: it is too fast to follow (coordinates moving "
            "without bound, e.g. a heading driven through a tiny axle offset L0); "
            f"q = {np.round(stop.q, 6).tolist()}"
        ) from None
    if sol is None or sol.status != 0 or sol.y.shape[1] != len(times):
        if sol is not None and len(sol.t_events[0]):
            t_bad, q_bad = float(sol.t_events[0][0]), sol.y_events[0][0]
        elif sol is not None and sol.y.size:
            t_bad, q_bad = float(sol.t[-1]), sol.y[:, -1]
        else:
            t_bad, q_bad = 0.0, q_start
        diagnose_failure(cset, t_bad, q_bad, float(times[-1]), dt)
        raise SingularJacobianError(
            _breakdown_message(cset, t_bad, q_bad, "" if sol is None else str(sol.message)),
            t=t_bad,
            q=q_bad,
        )
    return sol


def _samples(cset: ConstraintSet, y: np.ndarray, times: np.ndarray, tol: float) -> dict:
    """Every sample projected (Newton), its rates and accelerations from Eq. 7-8 and its
    residuals: the arrays of a :class:`DesiredMotion` by field name.

    The samples are independent of each other: :func:`_samples_at_once` treats them
    :data:`SAMPLES_AT_ONCE` at a time (the same numbers, in memory proportional to the
    samples); where a sample fails there (a target out of reach, a singular J_a, a
    non-finite value), :func:`_samples_one_by_one` runs instead and raises the error of the
    first failing sample, as the sample-by-sample loop always did.
    """
    parts = []
    for start in range(0, len(times), SAMPLES_AT_ONCE):
        rows = slice(start, start + SAMPLES_AT_ONCE)
        part = _samples_at_once(cset, y[:, rows], times[rows], tol, first=start == 0)
        if part is None:
            break
        parts.append(part)
    else:
        return {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    # every target below is at a sample time or just before it: batched once, then looked up
    cset.preload_targets(np.concatenate([times, times[1:] - 1e-9]))
    try:
        return _samples_one_by_one(cset, y, times, tol)
    finally:
        cset.preload_targets(None)


def _nonholonomic_rows(cset: ConstraintSet) -> list[int]:
    """Rows of J_a that belong to nonholonomic constraints."""
    names = {c.name for c in cset.nonholonomic}
    return [i for i, name in enumerate(cset.row_owner) if name in names]


def _samples_at_once(
    cset: ConstraintSet,
    y: np.ndarray,
    times: np.ndarray,
    tol: float,
    max_iter: int = 25,
    *,
    first: bool = True,
) -> dict | None:
    """:func:`_samples_one_by_one` for all samples at once, the same numbers bit for bit: the
    Newton steps of :func:`project` on the samples not yet converged, with one kinematics pass
    per sample and step and stacked solves and SVDs (the same LAPACK calls, matrix by matrix).
    ``first``: ``times[0]`` is the motion's start (no left-hand limit there). None when some
    sample fails (the caller then runs the one-by-one loop for its error)."""
    robot = cset.robot
    Q = np.array(y.T, dtype=float)
    if not np.all(np.isfinite(Q)):
        return None
    target_p, vel, acc = cset.targets_at(times)
    R, J = cset.residuals_and_jacobians(Q, times, target_p)
    active = np.flatnonzero(~(np.max(np.abs(R), axis=1) <= tol))
    try:
        for _ in range(max_iter):
            if not active.size:
                break
            Ja = J[active]
            if not np.all(np.isfinite(Ja)) or not np.all(cset.conditions(Ja) <= cset.max_condition):
                return None
            step = np.linalg.solve(Ja, R[active][..., None])[..., 0]
            # project() damps steps longer than 0.5 with np.linalg.norm: the same on those rows
            for i in np.flatnonzero(np.einsum("ij,ij->i", step, step) > 0.16):
                norm = float(np.linalg.norm(step[i]))
                if norm > 0.5:
                    step[i] *= 0.5 / norm
            Q[active] -= step
            R[active], J[active] = cset.residuals_and_jacobians(
                Q[active], times[active], target_p[active]
            )
            if not (np.all(np.isfinite(R[active])) and np.all(np.isfinite(Q[active]))):
                return None
            active = active[~(np.max(np.abs(R[active]), axis=1) <= tol)]
        if active.size and not np.all(np.max(np.abs(R[active]), axis=1) <= max(tol, 1e-10)):
            return None
        if not np.all(np.isfinite(J)):
            return None
        cond = cset.conditions(J)
        if not np.all(cond <= cset.max_condition):
            return None
        qdot = np.linalg.solve(J, vel[..., None])[..., 0]
        drift = cset.drifts(Q, qdot)
        qddot = np.linalg.solve(J, (acc - drift)[..., None])[..., 0]
        # left-hand limits: the target accelerations just before each time (junctions)
        acc_left = acc.copy()
        left = slice(1 if first else 0, None)
        acc_left[left] = cset.targets_at(times[left] - 1e-9)[2]
        jump = np.flatnonzero(np.max(np.abs(acc_left - acc), axis=1, initial=0.0) > 1e-7)
        qddot_left = qddot.copy()
        if jump.size:
            qddot_left[jump] = np.linalg.solve(
                J[jump], (acc_left[jump] - drift[jump])[..., None]
            )[..., 0]
    except np.linalg.LinAlgError:
        return None
    r = (J @ qdot[..., None])[..., 0] - vel
    nonhol_rows = _nonholonomic_rows(cset)
    return {
        "q": Q,
        "qdot": qdot,
        "qddot": qddot,
        "ee": robot.frame_positions(Q),
        "condition": cond,
        "holonomic_residual": np.max(np.abs(R), axis=1),
        "nonholonomic_residual": (
            np.max(np.abs(r[:, nonhol_rows]), axis=1) if nonhol_rows else np.zeros(len(Q))
        ),
        "velocity_residual": np.max(np.abs(r), axis=1),
        "qddot_left": qddot_left,
    }


def _samples_one_by_one(cset: ConstraintSet, y: np.ndarray, times: np.ndarray, tol: float) -> dict:
    """:func:`_samples` sample by sample (:func:`project`, then Eq. 7-8 and the residuals),
    raising the error of the first sample that fails."""
    robot = cset.robot
    N, n = len(times), robot.n
    q = np.empty((N, n))
    qdot = np.empty((N, n))
    qddot = np.empty((N, n))
    qddot_left = np.empty((N, n))
    ee = np.empty((N, 3))
    cond = np.empty(N)
    hres = np.empty(N)
    nres = np.zeros(N)
    vres = np.empty(N)
    nonhol_rows = _nonholonomic_rows(cset)
    for k, t in enumerate(times):
        qk = project(cset, y[:, k], float(t), tol=tol)
        J = cset.jacobian(qk)
        cond[k] = cset.check_condition(J, qk, float(t))
        _, vel, acc = cset.targets(float(t))
        qd = np.linalg.solve(J, vel)
        drift = cset.drift(qk, qd)
        qdd = np.linalg.solve(J, acc - drift)
        q[k], qdot[k], qddot[k] = qk, qd, qdd
        # left-hand limit: the target acceleration just before t (junctions of pieces)
        acc_left = cset.targets(float(t) - 1e-9)[2] if k > 0 else acc
        jump = np.max(np.abs(acc_left - acc), initial=0.0)
        qddot_left[k] = np.linalg.solve(J, acc_left - drift) if jump > 1e-7 else qdd
        ee[k] = robot.frame_position(qk)
        hres[k] = np.max(np.abs(cset.position_residual(qk, float(t))))
        r = J @ qd - vel
        vres[k] = np.max(np.abs(r))
        if nonhol_rows:
            nres[k] = np.max(np.abs(r[nonhol_rows]))
    if not np.all(np.isfinite(q)):
        bad = int(np.argmax(~np.isfinite(q).all(axis=1)))
        raise SingularJacobianError(
            f"non-finite desired motion at t = {times[bad]:.4f} s", t=float(times[bad])
        )
    return {
        "q": q,
        "qdot": qdot,
        "qddot": qddot,
        "ee": ee,
        "condition": cond,
        "holonomic_residual": hres,
        "nonholonomic_residual": nres,
        "velocity_residual": vres,
        "qddot_left": qddot_left,
    }


__all__ = [
    "DesiredMotion",
    "MotionOptions",
    "cached_motion",
    "check_position_limits",
    "motion_arrays",
    "motion_from_arrays",
    "project",
    "solve_desired_motion",
    "start_offsets",
]
