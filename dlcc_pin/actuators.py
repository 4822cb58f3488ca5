"""Every actuated joint's motor checked: the joints the controller does not command.

The controller commands the non-redundant joints q_nr (paper Eq. 12-15); their torques are
clipped to their motors' envelope (Eq. 32-33). Two other kinds of joint also have motors:

* **redundant joints** — joints among the redundant coordinates q_r, prescribed by an extra
  constraint (paper Eq. 5, e.g. :class:`~dlcc_pin.constraints.JointCombination` or a lock row).
  They move as the constrained motion says, driven by the torque of the redundant rows of
  Eq. 11, ``U_r = M_rn qddot_nr + M_rr qddot_r + C_r + G_r`` with the *actual* qddot_nr;
* **locked joints** — joints removed by Pinocchio's reduced model (``locked_joints``). They do
  not move, but their motors hold them with the torque the full model's inverse dynamics gives
  at them (:meth:`~dlcc_pin.robot.RobotModel.locked_torques`).

Neither can be clipped (the motion is prescribed), so a torque outside its motor's envelope at
the joint's rate is an **overload**: the trial is infeasible, and its violation names the joint.
The base coordinates of the root joint (x_f, y_f, theta0 or a track's x_f) carry *base forces*,
recorded apart and not limited. A simulated motion that leaves a joint's URDF position limits is
infeasible too (violation ``"position"``).

Motor data come from the URDF (:meth:`~dlcc_pin.motor.MotorEnvelope.from_urdf`: effort ->
stall torque, velocity -> no-load speed) unless given per joint; joints without an actuator
(passive joints, free wheels) are declared ``unactuated`` and not checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .motor import MotorEnvelope


def base_coordinates(robot) -> tuple[str, ...]:
    """Names of the root base joint's coordinates (they carry base forces, not joint torques)."""
    kind = robot.base.kind
    if kind == "planar" and robot.coordinate_names[:3] == ("x_f", "y_f", "theta0"):
        return ("x_f", "y_f", "theta0")
    if kind == "prismatic" and robot.coordinate_names[:1] == ("x_f",):
        return ("x_f",)
    return ()


def _envelope(robot, names, motors: Mapping[str, tuple[float, float]], gear_ratio, role):
    if not names:
        return None
    stall, speed = [], []
    eff, vel = robot.effort_limits(), robot.velocity_limits()
    full = getattr(robot, "full_model", None)
    for n in names:
        if n in motors:
            s, w = motors[n]
        elif n in robot.coordinate_names:
            i = robot.index(n)
            s, w = eff[i] * gear_ratio, vel[i] / gear_ratio
        else:  # a locked joint: its limits are in the full model
            jm = full.joints[full.getJointId(n)]
            s = full.effortLimit[jm.idx_v] * gear_ratio
            w = full.velocityLimit[jm.idx_v] / gear_ratio
        if not (math.isfinite(s) and s > 0 and math.isfinite(w) and w > 0):
            raise ModelError(
                f"{role} joint {n!r} has no usable motor data (effort {s}, velocity {w}): give "
                "its stall torque and no-load speed in [motors], or declare it unactuated"
            )
        stall.append(s)
        speed.append(w)
    return MotorEnvelope(np.array(stall), np.array(speed), tuple(names))


@dataclass(frozen=True)
class JointMotors:
    """Motors of the redundant and locked joints (module docstring).

    Attributes:
        redundant: envelope of the actuated redundant joints (None if there are none).
        redundant_columns: their columns in U_r (the order of ``ReducedModel.redundant``).
        locked: envelope of the actuated locked joints (None if none).
        locked_columns: their columns in ``RobotModel.locked_torques`` (``locked_names`` order).
        base_columns: columns of U_r that are base forces (the root base joint's coordinates).
        joint_columns: columns of U_r that are joint torques (actuated or not).
        redundant_joint_names, locked_joint_names: names of all of them (actuated or not).
        unactuated: joints declared without an actuator (not checked).
        position_limits: check the URDF position limits of the simulated motion.
    """

    redundant: MotorEnvelope | None
    redundant_columns: tuple[int, ...]
    locked: MotorEnvelope | None
    locked_columns: tuple[int, ...]
    base_columns: tuple[int, ...]
    joint_columns: tuple[int, ...]
    redundant_joint_names: tuple[str, ...]
    locked_joint_names: tuple[str, ...]
    unactuated: tuple[str, ...] = ()
    position_limits: bool = True
    prismatic: tuple[str, ...] = ()

    @classmethod
    def build(
        cls,
        robot,
        redundant: Sequence[str],
        *,
        motors: Mapping[str, tuple[float, float]] | None = None,
        unactuated: Sequence[str] = (),
        gear_ratio: float = 1.0,
        position_limits: bool = True,
    ) -> JointMotors:
        """The motors of ``robot``'s redundant coordinates ``redundant`` (those that are
        joints) and of its locked joints.

        Args:
            motors: joint name -> (stall torque [N m], no-load speed [rad/s]) at the joint,
                overriding the URDF's effort and velocity.
            unactuated: joints with no actuator (passive, free wheels): recorded, not checked.
            gear_ratio: applied to URDF data as for the controlled joints.
        """
        motors = dict(motors or {})
        known = set(robot.coordinate_names) | set(robot.locked_names)
        unknown = sorted((set(unactuated) | set(motors)) - known)
        if unknown:
            raise ModelError(
                f"unknown joint(s) {', '.join(unknown)} in the motor data; valid: "
                f"{', '.join(sorted(known))}"
            )
        base = set(base_coordinates(robot))
        red = tuple(redundant)
        # a q_nr joint is commanded by the controller: its motor is [motors] stall_torque /
        # no_load_speed (or the URDF); naming it here would be silently ignored
        commanded = sorted((set(unactuated) | set(motors)) - set(red) - set(robot.locked_names))
        if commanded:
            allowed = sorted((set(red) - base) | set(robot.locked_names))
            raise ModelError(
                f"joint(s) {', '.join(commanded)} in joint_motors/unactuated are non-redundant "
                "(commanded by the controller, their motors are [motors] stall_torque and "
                "no_load_speed or the URDF); joint_motors and unactuated name redundant or "
                f"locked joints: {', '.join(allowed) or 'none here'}"
            )
        base_cols = tuple(i for i, n in enumerate(red) if n in base)
        joint_cols = tuple(i for i, n in enumerate(red) if n not in base)
        act_cols = tuple(i for i in joint_cols if red[i] not in unactuated)
        locked = robot.locked_names
        lock_cols = tuple(i for i, n in enumerate(locked) if n not in unactuated)
        return cls(
            redundant=_envelope(robot, [red[i] for i in act_cols], motors, gear_ratio,
                                "redundant"),
            redundant_columns=act_cols,
            locked=_envelope(robot, [locked[i] for i in lock_cols], motors, gear_ratio,
                             "locked"),
            locked_columns=lock_cols,
            base_columns=base_cols,
            joint_columns=joint_cols,
            redundant_joint_names=tuple(red[i] for i in joint_cols),
            locked_joint_names=tuple(locked),
            unactuated=tuple(unactuated),
            position_limits=position_limits,
            prismatic=prismatic_joints(robot, (*red, *locked)),
        )

    def describe(self) -> list[str]:
        """One line per checked joint: its role and envelope (for ``dlcc check``)."""
        lines = []
        for role, env in (("redundant", self.redundant), ("locked", self.locked)):
            if env is None:
                continue
            for n, s, w in zip(env.names, env.stall_torque, env.no_load_speed, strict=True):
                force, speed = ("N", "m/s") if n in self.prismatic else ("N m", "rad/s")
                lines.append(f"{role} joint {n}: stall {s:g} {force}, no-load {w:g} {speed}")
        for n in self.unactuated:
            lines.append(f"unactuated joint {n}: not checked")
        return lines


def prismatic_joints(robot, names) -> tuple[str, ...]:
    """The prismatic joints among ``names`` (their motors are in N and m/s)."""
    model = robot.full_model if robot.full_model is not None else robot.model
    out = []
    for n in names:
        if model.existJointName(n):
            short = model.joints[model.getJointId(n)].shortname()
            if short.startswith("JointModelP") and short != "JointModelPlanar":
                out.append(n)
    return tuple(out)


@dataclass(frozen=True)
class Overload:
    """The first overload of a run: ``constraint`` "torque" or "position", the joint, time
    [s], value and limit [N m or rad/m], and what kind of joint it is (``detail``)."""

    constraint: str
    time: float
    value: float
    limit: float
    joint: str
    detail: str


def first_overload(
    jm: JointMotors,
    robot,
    t: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    U_r: np.ndarray,
    tau_locked: np.ndarray,
    idx_r: Sequence[int],
) -> Overload | None:
    """The earliest overload of a recorded run (module docstring), or None.

    Args:
        t: times [s] (K,); q, qdot: full paper coordinates and rates (K, n_s).
        U_r: forces/torques on the redundant coordinates (K, n_r); tau_locked: holding torques
            of the locked joints (K, n_locked).
        idx_r: indices of the redundant coordinates in q.
    """
    over, _ = _scan_run(jm, robot, t, q, qdot, U_r, tau_locked, idx_r)
    return over


def _scan_run(jm, robot, t, q, qdot, U_r, tau_locked, idx_r):
    """:func:`first_overload` and the margins: per kind ("joint_motors", "position") the
    largest ``1 + excess / scale`` over the run (1 exactly at a limit, < 1 inside), with the
    excess beyond the envelope over the stall torque, beyond a position limit over the range.
    The position margin is only given once a limit is left (> 1): inside, how close the joints
    come to their limits does not grow with the payload, and the DLCC search's root finding
    would extrapolate a flat margin to infinity."""
    found: list[Overload] = []
    margins: dict[str, float] = {}
    tol = 1e-9

    def scan(env, tau, rate, role):
        lo, hi = env.limits(rate)
        if tau.size:
            excess = np.maximum(tau - hi, lo - tau) / env.stall_torque
            margins["joint_motors"] = max(margins.get("joint_motors", -np.inf),
                                          1.0 + float(np.max(excess)))
        bad = (tau > hi + tol) | (tau < lo - tol)
        if not bad.any():
            return
        k = int(np.argmax(bad.any(axis=1)))
        j = int(np.argmax(bad[k]))
        over = tau[k, j] > hi[k, j] + tol
        found.append(Overload("torque", float(t[k]), float(tau[k, j]),
                              float(hi[k, j] if over else lo[k, j]), env.names[j], role))

    if jm.redundant is not None:
        cols = list(jm.redundant_columns)
        rates = np.asarray(qdot)[:, np.asarray(idx_r)[cols]]
        scan(jm.redundant, np.asarray(U_r)[:, cols], rates,
             "redundant joint driven by the constrained motion (paper Eq. 11)")
    if jm.locked is not None:
        cols = list(jm.locked_columns)
        tau = np.asarray(tau_locked)[:, cols]
        scan(jm.locked, tau, np.zeros_like(tau), "locked joint holding torque")
    if jm.position_limits:
        lo, hi = robot.position_limits()
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        if finite.any() and len(q):
            qf = np.asarray(q)[:, finite]
            excess = float(np.max(np.maximum(lo[finite] - qf, qf - hi[finite]) /
                                  (hi - lo)[finite]))
            if excess > 0.0:  # only when left: inside, the distance to a limit says
                margins["position"] = 1.0 + excess  # nothing about the payload
        bad = (q < lo - tol) | (q > hi + tol)
        if bad.any():
            k = int(np.argmax(bad.any(axis=1)))
            i = int(np.argmax(bad[k]))
            limit = lo[i] if q[k, i] < lo[i] else hi[i]
            found.append(Overload("position", float(t[k]), float(q[k, i]), float(limit),
                                  robot.coordinate_names[i], "URDF position limit"))
    return (min(found, key=lambda o: o.time) if found else None), margins


def open_loop_torques(jm: JointMotors, empty, t: np.ndarray):
    """For the open-loop bound: per checked group (redundant, locked), ``(envelope, tau0,
    tau1, rate)`` along the desired motion at times ``t`` [s]: the torques of the empty robot
    and per kg of payload (inverse dynamics is affine in a point payload), (len(t), n), and the
    joints' rates (the locked ones: 0)."""
    q, qd, qdd = empty.motion.sample(np.asarray(t, dtype=float))
    robots = (empty.robot.with_payload(0.0), empty.robot.with_payload(1.0))
    out = []
    if jm.redundant is not None:
        idx = np.asarray(empty.idx_r)[list(jm.redundant_columns)]
        tau = [np.array([r.rnea(a, b, c)[idx] for a, b, c in zip(q, qd, qdd, strict=True)])
               for r in robots]
        out.append((jm.redundant, tau[0], tau[1] - tau[0], qd[:, idx]))
    if jm.locked is not None:
        cols = list(jm.locked_columns)
        tau = [r.locked_torques(q, qd, qdd)[:, cols] for r in robots]
        out.append((jm.locked, tau[0], tau[1] - tau[0], np.zeros_like(tau[0])))
    return out


def check_run(jm: JointMotors, plant, run):
    """A run with its redundant and locked joints' torques recorded and checked, and their
    margins (``"joint_motors"``, ``"position"``: 1 at a limit) added to ``run.margins`` for the
    DLCC search's root finding.

    The forces on the redundant coordinates (``run.base_forces`` as the loop records them, all
    of U_r) are split into ``base_forces`` (the root base joint's coordinates) and
    ``redundant_joint_torques``; the locked joints' holding torques are computed from the full
    model with the run's actual accelerations (qddot_nr = M_nn^-1 (tau - h_n) at each recorded
    step, qddot_r desired); then :func:`first_overload`. An overload earlier than the run's own
    violation (or in a feasible run) becomes the run's violation: constraint ``"torque"`` or
    ``"position"``, the joint named, ``detail`` saying what kind of joint it is.

    Args:
        jm: the motors (:meth:`JointMotors.build`).
        plant: the :class:`~dlcc_pin.reduced.ReducedModel` the run simulated.
        run: its :class:`~dlcc_pin.simulate.SimulationResult`.
    """
    from dataclasses import replace

    from .simulate import Violation

    robot = plant.robot
    K = len(run.t)
    U_r = np.asarray(run.base_forces, dtype=float).reshape(K, len(plant.idx_r))
    n_locked = len(robot.locked_names)
    locked = np.zeros((K, n_locked))
    if n_locked and K:
        q_d, qd_d, qdd_d = plant.motion.sample(run.t)
        qdd = np.array(qdd_d)
        for k in range(K):
            terms = plant.terms_from(run.x[k], q_d[k], qd_d[k], qdd_d[k])
            qdd[k, plant.idx_nr] = terms.acceleration(run.tau[k])
        locked = robot.locked_torques(run.q, run.v, qdd)
    over, margins = _scan_run(jm, robot, run.t, run.q, run.v, U_r, locked, plant.idx_r)
    violation = run.violation
    if over is not None and (violation is None or over.time < violation.time):
        violation = Violation(over.constraint, over.time, over.value, over.limit, over.joint,
                              over.detail)
    base_cols, joint_cols = list(jm.base_columns), list(jm.joint_columns)
    return replace(
        run,
        base_forces=U_r[:, base_cols],
        base_coordinate_names=tuple(plant.redundant[i] for i in base_cols),
        redundant_joint_torques=U_r[:, joint_cols],
        redundant_joint_names=tuple(plant.redundant[i] for i in joint_cols),
        locked_joint_torques=locked,
        locked_joint_names=robot.locked_names,
        feasible=violation is None,
        violation=violation,
        margins={**run.margins, **margins},
    )


__all__ = [
    "JointMotors",
    "Overload",
    "base_coordinates",
    "check_run",
    "first_overload",
    "open_loop_torques",
    "prismatic_joints",
]
