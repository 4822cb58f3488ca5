"""The DLCC search (paper Figure 3) and the exact open-loop bound.

**Closed loop.** For a payload m the plant is the robot with a point mass m at the end-effector
frame; the controller (and its feed-forward) is designed once, before the search, for the robot
with ``design_payload_kg`` (the empty robot by default; the paper's flow, Figure 3: the
controller is designed off-line, then the payload grows in the plant), or, ``payload_aware``,
again for every payload tried with that payload in its model (an optimistic option: a real
controller does not know the exact mass it is handed);
the run is *feasible* when the tracking error stays within alpha at every step while the applied
torques are clipped to the motor envelope (Eq. 31-33), and, with ``strict_torque``, when the
command never leaves the envelope. The DLCC is the largest feasible payload, found on the grid
``m_min + k * precision``:

* ``method="bisection"``: evaluate m_min (must be feasible), bracket from the open-loop bound
  upwards (doubling while feasible), then bisect on the grid until the feasible and infeasible
  ends are one step apart. Both ends are simulated, so the reported DLCC is verified feasible and
  ``next_infeasible_kg`` verified infeasible.
* ``method="scan"``: the paper's fixed increment: m_min, m_min + precision, ... until the first
  infeasible payload.

**Fewer simulations (root finding).** Feasibility is a yes/no answer, but every run also reports
its *margin* (:attr:`SimulationResult.margin`: the largest ratio of a checked quantity to its
limit, max ||X_d - X|| / alpha and, in strict-torque mode, the command against the envelope),
which is continuous in the payload and crosses 1 where feasibility is lost. With
``root_finding=True`` (the default) the bisection brackets and narrows on ``margin - 1`` on the
payload grid: inverse quadratic interpolation through the three trials nearest the root whose
margin is exact (as in Brent's method), the Illinois variant of regula falsi on the bracket when
fewer are known or the estimate falls outside it, and a bisection step whenever a move between
trials is not less than half the move before the last (Brent's safeguard). Infeasible trials run
on past their violation, up to a margin of ``MARGIN_CAP``, so that their margin is measured too
(a run stopped there gives only a lower bound, used by regula falsi but never interpolated);
once a trial is infeasible, the search follows the margin it exceeds, since another one, a joint
limit the arm leaves as the payload grows, need not increase. It ends, like the bisection, with
a verified feasible grid point and a verified infeasible one a grid step above. Where the margins
are ill-behaved (a trial whose margin disagrees with its verdict, a design failure, margins that
do not increase with the payload) it falls back to plain bisection for the rest of the search.
``DlccResult.found_by`` says which method found the answer and ``simulations`` how many runs it
took. On a monotone problem both give the same grid point: the largest feasible one.

A payload for which the controller cannot be designed (the successive Galerkin iteration
diverges, say) is infeasible for the method: its trial records a ``"design"`` violation with the
reason, and the search goes on. So is a trial whose state goes non-finite (the closed loop blew
up): a ``"diverged"`` violation at that time, ``detail`` saying the state went non-finite.

Bisection assumes feasibility is monotone in the payload (a heavier payload needs more torque on
the same motion). It cannot see a feasible island above an infeasible payload; the scan would stop
at the first infeasible payload too, so both answer the paper's question ("the largest payload
below which every payload is feasible" for the scan). ``monotone_check=k`` simulates k extra
payloads below the answer and reports any infeasible one in ``DlccResult.non_monotone``.

**Open-loop bound.** Along the desired motion the inverse-dynamics torques are affine in the
payload mass, ``tau(t, m) = tau0(t) + m tau1(t)`` (RNEA is linear in the inertias), and the
envelope depends only on the desired joint rates; so the largest m with
``tau_min(t) <= tau(t, m) <= tau_max(t)`` at every sample follows in one pass. It is what the
motors could carry with perfect tracking (no feedback effort).

**Rest bounds.** At rest (zero velocity and acceleration) the torques are gravity on the links
and the payload's weight, affine in the payload too, and a motor gives at most
min(tau_s, tau_p) at zero speed. :func:`hold_bound` takes the start and end poses q_d(0),
q_d(T), where the robot waits before the motion and stops after it: a payload above it is
infeasible whatever the tracking does, so the search records every trial above it as infeasible
without simulating it (``Violation("hold", time=0 or T, joint=..., detail="start pose" or
"end pose")``) and brackets below it; the DLCC is never above it. :func:`static_bound` takes every
sample of the desired path (gravity only: the figure of MoveIt's ``getMaxPayload`` or Robotics
Toolbox's ``paycap``); its poses include the hold bound's, so it is <= the hold bound. It is
reported, not enforced. Both include the q_nr joints' motors and the redundant and locked
joints' ones, and are infinite when gravity does no work on any actuated joint (the paper's
planar arm).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .actuators import (
    audit_arrays,
    check_run,
    drive_summary,
    open_loop_torques,
    prismatic_joints,
)
from .constraints import FrameTask
from .controllers import Controller
from .errors import ControllerError, DlccError, NoFeasiblePayloadError, SimulationError
from .limits import check_search_size
from .motor import MotorEnvelope
from .reduced import ReducedModel
from .simulate import SimulationOptions, SimulationResult, Violation, options_with, simulate

#: the payload search methods of :func:`find_dlcc` (``[dlcc] method``, ``dlcc run --method``)
SEARCH_METHODS = ("bisection", "scan")

ControllerFactory = Callable[[ReducedModel], Controller]


@dataclass(frozen=True)
class EnvelopeExcess:
    """Where the empty robot's inverse-dynamics torque first leaves a motor's envelope (paper
    Eq. 32) along the desired motion: the numbers behind "no payload is feasible".

    Attributes:
        joint: the joint; time: when [s].
        torque: the torque the motion needs there [N m, N for a prismatic joint].
        limit: the envelope's bound it passes at that rate (tau_max when above, tau_min when
            below) [N m or N].
        rate: the joint's desired rate [rad/s or m/s] (0 for a locked joint).
        stall_torque, no_load_speed: the motor's tau_s [N m or N] and omega_nl [rad/s or m/s].
        prismatic: the joint slides (units N and m/s).
        peak_torque: the motor's peak tau_p [N m or N] capping the envelope (inf: none); when
            finite the message gives it, since the limit may be the cap rather than Eq. 32.
    """

    joint: str
    time: float
    torque: float
    limit: float
    rate: float
    stall_torque: float
    no_load_speed: float
    prismatic: bool = False
    peak_torque: float = math.inf

    @property
    def excess(self) -> float:
        """How far beyond the envelope [N m or N], > 0."""
        return abs(self.torque - self.limit)

    def __str__(self) -> str:
        force, speed = ("N", "m/s") if self.prismatic else ("N m", "rad/s")
        side = "at most" if self.torque > self.limit else "at least"
        return (
            f"{self.joint} at t = {self.time:.3f} s needs {self.torque:.4g} {force}, its motor "
            f"gives {side} {self.limit:.4g} {force} at {self.rate:.4g} {speed} "
            f"({self.excess:.4g} {force} beyond; stall {self.stall_torque:.4g} {force}, "
            f"no-load {self.no_load_speed:.4g} {speed}"
            + (f", peak {self.peak_torque:.4g} {force}" if math.isfinite(self.peak_torque) else "")
            + ")"
        )


@dataclass(frozen=True)
class OpenLoopBound:
    """Largest payload the motors can drive along the desired motion with perfect tracking.

    Attributes:
        mass_kg: the bound [kg] (``inf`` when no sample limits it; 0 when even the empty robot
            exceeds its motors, see ``feasible_at_zero``).
        joint: the joint whose torque limit binds.
        time: when [s].
        feasible_at_zero: the empty robot's inverse-dynamics torques fit the envelope.
        tau0, tau1: torques of the empty robot and per kg of payload [N m, N m / kg], (N, m).
        t: sample times [s], (N,).
        excess: when not ``feasible_at_zero``, the torque, limit, rate and motor data at
            (joint, time), the first sample outside (:class:`EnvelopeExcess`); None otherwise.
        worst_excess: likewise at the sample furthest outside (relative to the motor's stall
            torque): by how much the motors fall short.
    """

    mass_kg: float
    joint: str | None
    time: float | None
    feasible_at_zero: bool
    tau0: np.ndarray
    tau1: np.ndarray
    t: np.ndarray
    excess: EnvelopeExcess | None = None
    worst_excess: EnvelopeExcess | None = None

    def to_dict(self) -> dict:
        return {
            "mass_kg": self.mass_kg,
            "joint": self.joint,
            "time_s": self.time,
            "feasible_at_zero": self.feasible_at_zero,
        }

    def infeasible_error(self) -> NoFeasiblePayloadError:
        """The error for a bound that is not ``feasible_at_zero``: where the empty robot first
        leaves the envelope and where it is furthest outside, with the torques, limits, rates
        and motor data (``reason``: :attr:`worst_excess`)."""
        first, worst = self.excess, self.worst_excess
        far = ""
        if worst is not None and (worst.joint, worst.time) != (first.joint, first.time):
            unit = "N" if worst.prismatic else "N m"
            far = (
                f"; furthest outside: {worst.joint} at t = {worst.time:.3f} s, "
                f"{worst.excess:.4g} {unit} beyond ({worst.torque:.4g} {unit} against "
                f"{worst.limit:.4g} {unit})"
            )
        return NoFeasiblePayloadError(
            "the empty robot already exceeds the motor envelope along the desired motion: "
            f"{first}{far}: no payload is feasible",
            reason=worst,
        )


def open_loop_bound(
    empty: ReducedModel,
    motors: MotorEnvelope,
    times: np.ndarray | None = None,
    joint_motors=None,
) -> OpenLoopBound:
    """Exact open-loop DLCC bound (module docstring), from two inverse-dynamics passes; with
    ``joint_motors`` (:class:`~dlcc_pin.actuators.JointMotors`) the redundant and locked
    joints' motors bound it too (their torques are affine in the payload as well)."""
    if empty.robot.payload_mass != 0.0:
        empty = empty.with_robot(empty.robot.with_payload(0.0))
    if times is None:
        # every grid time, from both sides: a target acceleration that jumps at a grid time
        # (a corner) has its largest torque on the left, at the end of the previous piece
        grid = empty.motion.t
        t = np.concatenate([grid, grid[1:] - 1e-10])
    else:
        t = np.asarray(times, dtype=float)
    tau0 = empty.feedforward(t)
    unit = empty.with_robot(empty.robot.with_payload(1.0))
    tau1 = unit.feedforward(t) - tau0
    qd = empty.desired_state(t)[0][:, empty.m :]
    lo, hi = motors.limits(qd)
    groups = [(motors, qd)]
    a0, a1, alo, ahi = tau0, tau1, lo, hi
    if joint_motors is not None:  # the redundant and locked joints' motors too
        for env, e0, e1, rate in open_loop_torques(joint_motors, empty, t):
            elo, ehi = env.limits(rate)
            a0, a1 = np.hstack([a0, e0]), np.hstack([a1, e1])
            alo, ahi = np.hstack([alo, elo]), np.hstack([ahi, ehi])
            groups.append((env, rate))
    names = [n for env, _ in groups for n in env.names]
    ok0 = bool(np.all(a0 <= ahi + 1e-9) & np.all(a0 >= alo - 1e-9))
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(a1 > 0, (ahi - a0) / a1, np.where(a1 < 0, (alo - a0) / a1, np.inf))
    if not ok0:
        over = np.maximum(a0 - ahi, alo - a0)  # > 0 outside the envelope [N m or N]
        stall = np.hstack([env.stall_torque for env, _ in groups])
        no_load = np.hstack([env.no_load_speed for env, _ in groups])
        peak = np.hstack([env.peak_torque for env, _ in groups])
        rates = np.hstack([r for _, r in groups])
        slides = prismatic_joints(empty.robot, names)

        def at(k: int, j: int) -> EnvelopeExcess:
            limit = ahi[k, j] if a0[k, j] > ahi[k, j] else alo[k, j]
            return EnvelopeExcess(names[j], float(t[k]), float(a0[k, j]), float(limit),
                                  float(rates[k, j]), float(stall[j]), float(no_load[j]),
                                  names[j] in slides, float(peak[j]))

        first = at(*np.argwhere(over > 1e-9)[0])
        worst = at(*np.unravel_index(int(np.argmax(over / stall)), over.shape))
        return OpenLoopBound(0.0, first.joint, first.time, False, tau0, tau1, t, first, worst)
    k, j = np.unravel_index(int(np.argmin(up)), up.shape)
    m = float(max(up[k, j], 0.0))
    if not math.isfinite(m):
        return OpenLoopBound(math.inf, None, None, True, tau0, tau1, t)
    return OpenLoopBound(m, names[j], float(t[k]), True, tau0, tau1, t)


#: a torque per kg of payload at rest smaller than this [N m / kg] is taken as zero: gravity does
#: no work on that joint (the paper's planar arm in the horizontal plane: ~1e-16 from rounding)
REST_TORQUE_EPS = 1e-9

#: the poses of the hold bound (:func:`hold_bound`), as ``Violation.detail`` names them
HOLD_POSES = ("start pose", "end pose")


@dataclass(frozen=True)
class RestBound:
    """Largest payload the motors hold at rest at some poses of the desired motion: the static
    torque (gravity on the links and the payload's weight, zero velocity and acceleration)
    within every actuated joint's envelope at zero speed, ``|tau| <= min(tau_s, tau_p)``.

    ``kind`` ``"hold"`` (:func:`hold_bound`): the start and end poses q_d(0), q_d(T), where the
    robot waits before the motion and stops after it; a payload above it is infeasible however
    the motion is tracked (``Violation("hold", ...)``). ``"static"`` (:func:`static_bound`):
    every sample of the desired path, the figure of MoveIt's ``getMaxPayload`` or Robotics
    Toolbox's ``paycap`` (no dynamics); it is <= the hold bound, whose poses it includes.

    Attributes:
        kind: ``"hold"`` or ``"static"``.
        mass_kg: the bound [kg]: ``inf`` when gravity does no work on any actuated joint (no
            pose limits it), 0 when the empty robot cannot be held (``feasible_at_zero``).
        joint: the joint whose motor binds (None when unbounded).
        time: the time of the binding pose on the desired motion [s] (None when unbounded).
        pose: ``"start pose"`` or ``"end pose"`` for the hold bound, None for the static one.
        torque0, torque1: that joint's torque at rest there, of the empty robot [N m or N] and
            per kg of payload [N m / kg or N / kg] (affine: tau = torque0 + m torque1).
        limit: the envelope's bound it reaches at zero speed, +-min(tau_s, tau_p) [N m or N].
        stall_torque, peak_torque: that motor's tau_s and tau_p [N m or N] (tau_p inf: none).
        feasible_at_zero: the empty robot is held at every pose considered; when not, the
            joint, pose and torques are those of the pose furthest outside (relative to the
            motor's torque at rest).
        prismatic: the joint slides (N instead of N m).
    """

    kind: str
    mass_kg: float
    joint: str | None = None
    time: float | None = None
    pose: str | None = None
    torque0: float = 0.0
    torque1: float = 0.0
    limit: float = math.inf
    stall_torque: float = math.inf
    peak_torque: float = math.inf
    feasible_at_zero: bool = True
    prismatic: bool = False

    @property
    def bounded(self) -> bool:
        """Whether some pose limits the payload (``mass_kg`` finite)."""
        return math.isfinite(self.mass_kg)

    def torque(self, mass: float) -> float:
        """The binding joint's torque at rest with a payload of ``mass`` [kg] [N m or N]."""
        return self.torque0 + float(mass) * self.torque1

    def where(self) -> str:
        """The binding joint and pose in words (``"elbow at the start pose, t = 0.000 s"``)."""
        if self.joint is None:
            return "no joint"
        at = f"the {self.pose}, t = {self.time:.3f} s" if self.pose else f"t = {self.time:.3f} s"
        return f"{self.joint} at {at}"

    def violation(self, mass: float) -> Violation:
        """The ``"hold"`` violation of a payload of ``mass`` [kg] above the bound: the binding
        joint's torque at rest against its limit, at the pose's time, ``detail`` the pose."""
        return Violation("hold", float(self.time), self.torque(mass), float(self.limit),
                         self.joint, self.pose)

    def to_dict(self) -> dict:
        """JSON-ready: ``mass_kg`` None when unbounded (gravity does no work)."""
        return {
            "mass_kg": self.mass_kg if self.bounded else None,
            "joint": self.joint,
            "time_s": self.time,
            "pose": self.pose,
            "torque_at_bound": self.torque(self.mass_kg) if self.bounded else None,
            "limit": self.limit if self.joint is not None else None,
            "feasible_at_zero": self.feasible_at_zero,
        }

    def summary(self) -> str:
        """One line for the printed summary."""
        if not self.bounded:
            return "unbounded (gravity does no work on the actuated joints)"
        unit = "N" if self.prismatic else "N m"
        what = "start and end poses" if self.kind == "hold" else "gravity only, every path sample"
        return (
            f"{self.mass_kg:.3f} kg ({self.where()}, {abs(self.limit):.4g} {unit} at rest; "
            f"{what})"
        )

    def infeasible_error(self) -> NoFeasiblePayloadError:
        """The error when the empty robot cannot be held (not ``feasible_at_zero``)."""
        unit = "N" if self.prismatic else "N m"
        peak = f", peak {self.peak_torque:.4g} {unit}" if math.isfinite(self.peak_torque) else ""
        what = "at the start or end pose" if self.kind == "hold" else "along the desired path"
        return NoFeasiblePayloadError(
            f"the empty robot cannot be held at rest {what}: {self.where()} needs "
            f"{self.torque0:.4g} {unit} at rest, its motor gives at most "
            f"{abs(self.limit):.4g} {unit} at zero speed (stall {self.stall_torque:.4g} "
            f"{unit}{peak}): no payload is feasible",
            reason=self.violation(0.0) if self.kind == "hold" else None,
        )


def _rest_torques(empty: ReducedModel, motors: MotorEnvelope, joint_motors, q: np.ndarray):
    """Torques at rest at poses ``q`` (K, n) of every actuated joint: ``(names, tau0, tau1,
    envelopes)`` with tau0, tau1 (K, J) of the empty robot and per kg of payload [N m or N]
    (static torques are linear in the inertias, so affine in a point payload), the q_nr joints
    first, then the redundant and locked joints' motors of ``joint_motors``."""
    zero = np.zeros_like(q)
    robots = (empty.robot.with_payload(0.0), empty.robot.with_payload(1.0))
    full = [r.inverse_dynamics_batch(q, zero, zero) for r in robots]
    cols = [np.asarray(empty.idx_nr)]
    envs = [motors]
    parts = [(full[0][:, cols[0]], full[1][:, cols[0]])]
    if joint_motors is not None:
        if joint_motors.redundant is not None:
            idx = np.asarray(empty.idx_r)[list(joint_motors.redundant_columns)]
            parts.append((full[0][:, idx], full[1][:, idx]))
            envs.append(joint_motors.redundant)
        if joint_motors.locked is not None:
            lc = list(joint_motors.locked_columns)
            locked = [r.locked_torques(q, zero, zero)[:, lc] for r in robots]
            parts.append((locked[0], locked[1]))
            envs.append(joint_motors.locked)
    tau0 = np.hstack([a for a, _ in parts])
    tau1 = np.hstack([b for _, b in parts]) - tau0
    names = [n for env in envs for n in env.names]
    return names, tau0, tau1, envs


def _rest_bound(
    kind: str,
    empty: ReducedModel,
    motors: MotorEnvelope,
    joint_motors,
    rows: np.ndarray,
    poses: tuple[str, ...] | None,
) -> RestBound:
    """The bound over the desired motion's samples ``rows`` (indices into ``empty.motion``):
    the largest m >= 0 with |tau0 + m tau1| <= min(tau_s, tau_p) at each of them, in one pass."""
    if empty.robot.payload_mass != 0.0:
        empty = empty.with_robot(empty.robot.with_payload(0.0))
    motion = empty.motion
    q = np.asarray(motion.q)[rows]
    t = np.asarray(motion.t)[rows]
    names, a0, a1, envs = _rest_torques(empty, motors, joint_motors, q)
    cap = np.hstack([env.rest_torque for env in envs])
    stall = np.hstack([env.stall_torque for env in envs])
    peak = np.hstack([env.peak_torque for env in envs])
    slides = prismatic_joints(empty.robot, names)
    a1 = np.where(np.abs(a1) <= REST_TORQUE_EPS, 0.0, a1)

    def at(k: int, j: int, mass: float, ok: bool) -> RestBound:
        # the side that binds: where the payload pushes the torque (or, for an empty robot not
        # held, the side it is already beyond)
        upper = a1[k, j] > 0.0 if ok else a0[k, j] > 0.0
        return RestBound(kind, mass, names[j], float(t[k]),
                         None if poses is None else poses[k], float(a0[k, j]), float(a1[k, j]),
                         float(cap[j] if upper else -cap[j]), float(stall[j]), float(peak[j]),
                         ok, names[j] in slides)

    over = np.maximum(a0 - cap, -cap - a0)  # > 0: the empty robot is not held [N m or N]
    if np.any(over > 1e-9):
        k, j = np.unravel_index(int(np.argmax(over / cap)), over.shape)
        return at(int(k), int(j), 0.0, False)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(a1 > 0, (cap - a0) / a1, np.where(a1 < 0, (-cap - a0) / a1, np.inf))
    k, j = np.unravel_index(int(np.argmin(up)), up.shape)
    mass = float(max(up[k, j], 0.0))
    if not math.isfinite(mass):
        return RestBound(kind, math.inf)
    return at(int(k), int(j), mass, True)


def hold_bound(empty: ReducedModel, motors: MotorEnvelope, joint_motors=None) -> RestBound:
    """Largest payload [kg] every actuated joint's motor holds at rest at the start and the end
    pose of the desired motion, q_d(0) and q_d(T) (:class:`RestBound`, ``kind="hold"``): the
    q_nr joints (``motors``) and, with ``joint_motors``
    (:class:`~dlcc_pin.actuators.JointMotors`), the redundant and locked joints' motors. Exact:
    torques at rest are affine in the payload mass, so one pass over the two poses."""
    last = len(empty.motion.t) - 1
    return _rest_bound("hold", empty, motors, joint_motors, np.array([0, last]), HOLD_POSES)


def static_bound(empty: ReducedModel, motors: MotorEnvelope, joint_motors=None) -> RestBound:
    """Largest payload [kg] every actuated joint's motor holds at rest (gravity only) at every
    sample of the desired path (:class:`RestBound`, ``kind="static"``; the joints as in
    :func:`hold_bound`): the figure MoveIt's ``getMaxPayload`` or Robotics Toolbox's ``paycap``
    give, without the motion's dynamics. Infinite when gravity does no work on the actuated
    joints (the paper's planar arm in the horizontal plane)."""
    return _rest_bound("static", empty, motors, joint_motors,
                       np.arange(len(empty.motion.t)), None)


@dataclass(frozen=True)
class Trial:
    """One simulated payload."""

    payload_kg: float
    feasible: bool
    violation: Violation | None
    max_tracking_error_m: float
    min_torque_margin_Nm: float
    elapsed_s: float
    margin: float = math.nan

    def to_dict(self) -> dict:
        return {
            "payload_kg": self.payload_kg,
            "feasible": self.feasible,
            "violation": None if self.violation is None else self.violation.to_dict(),
            "max_tracking_error_m": self.max_tracking_error_m,
            "min_torque_margin_Nm": self.min_torque_margin_Nm,
            "margin": self.margin,
            "elapsed_s": self.elapsed_s,
        }


@dataclass(frozen=True)
class DlccResult:
    """Outcome of a DLCC search.

    Attributes:
        dlcc_kg: the largest feasible payload found [kg] (on the precision grid).
        precision_kg: grid step [kg].
        next_infeasible_kg: the smallest infeasible payload simulated above it [kg].
        limiting: the violation at ``next_infeasible_kg`` (constraint, joint, time).
        open_loop: the exact open-loop bound.
        trials: every simulated payload, in order.
        full_load, no_load: the runs at ``dlcc_kg`` and at ``m_min``.
        limiting_run: the run at ``next_infeasible_kg`` (stopped at its violation).
        method: ``"bisection"`` or ``"scan"`` (what was asked for).
        elapsed_s: wall time of the search [s].
        non_monotone: payloads below the DLCC found infeasible by ``monotone_check``.
        found_by: ``"brent"`` (root finding on the margin, Brent-style), ``"bisection"`` or
            ``"scan"``.
        fallback: why root finding gave way to bisection, if it did.
        orientation_tolerance_rad: the orientation tolerance [rad] of a task with orientation
            rows (None for a position-only task).
        hold: the hold bound (:func:`hold_bound`: the start and end poses at rest); the
            search never reports a payload above it. None: not computed.
        static: the static bound (:func:`static_bound`: gravity only, at rest, at every sample
            of the desired path). None: not computed.
    """

    dlcc_kg: float
    precision_kg: float
    next_infeasible_kg: float | None
    limiting: Violation | None
    open_loop: OpenLoopBound
    trials: tuple[Trial, ...]
    full_load: SimulationResult
    no_load: SimulationResult
    limiting_run: SimulationResult | None
    method: str
    elapsed_s: float
    tracking_tolerance_m: float
    controller: dict = field(default_factory=dict)
    non_monotone: tuple[float, ...] = ()
    capped: bool = False
    found_by: str = ""
    fallback: str | None = None
    orientation_tolerance_rad: float | None = None
    hold: RestBound | None = None
    static: RestBound | None = None

    @property
    def simulations(self) -> int:
        return len(self.trials)

    @property
    def answered_by(self) -> str:
        """The method that found the answer: :attr:`found_by`, else the requested method."""
        return self.found_by or self.method

    def to_dict(self) -> dict:
        """The JSON-ready summary (``result.json``)."""
        lim = self.limiting
        out = {
            "dlcc_kg": self.dlcc_kg,
            "precision_kg": self.precision_kg,
            "next_infeasible_kg": self.next_infeasible_kg,
            "open_loop_bound_kg": self.open_loop.mass_kg,
            "open_loop_limit": self.open_loop.to_dict(),
            "limiting": None if lim is None else lim.to_dict(),
            "simulations": self.simulations,
            "elapsed_s": self.elapsed_s,
            "tracking_tolerance_m": self.tracking_tolerance_m,
            "controller": self.controller,
            "method": self.method,
            "search": {
                "found_by": self.answered_by,
                "simulations": self.simulations,
                "fallback": self.fallback,
            },
            "non_monotone_kg": list(self.non_monotone),
            "capped": self.capped,
            "full_load": {
                "max_tracking_error_m": self.full_load.max_tracking_error,
                "saturated_fraction": self.full_load.saturated,
                "min_torque_margin_Nm": float(self.full_load.torque_margin().min()),
            },
            "trials": [t.to_dict() for t in self.trials],
        }
        for key, bound in (("hold", self.hold), ("static", self.static)):
            if bound is not None:  # null: unbounded, gravity does no work on the joints
                out[f"{key}_bound_kg"] = bound.mass_kg if bound.bounded else None
                out[f"{key}_limit"] = bound.to_dict()
        if self.orientation_tolerance_rad is not None:  # position-only files are unchanged
            out["orientation_tolerance_rad"] = self.orientation_tolerance_rad
            out["full_load"]["max_orientation_error_rad"] = self.full_load.max_orientation_error
        drive = drive_summary(self.full_load)  # the base's drive, when [base_drive] gives it
        if drive is not None:
            out["full_load"]["base_drive"] = drive
        return out


#: ``[controller] design``: ``"once"`` (feedback and feed-forward designed once, for the empty
#: robot or ``design_payload_kg``) or ``"identified"`` (the feedback designed once, the
#: feed-forward with the payload identified at rest, :func:`identify_payload`)
DESIGN_MODES = ("once", "identified")


def identify_payload(empty: ReducedModel, plant: ReducedModel, error: float = 0.0) -> float:
    """The payload mass [kg] a robot identifies from its holding torques at the start pose: the
    plant's static torques on the non-redundant joints at q_d(0) (zero rates and
    accelerations, what the motors measure while the robot holds the load still) less the
    empty model's, fitted by least squares to the torque per kilogram of payload (the weight's
    regressor J' g, from the model with 1 kg), times ``1 + error`` (a relative identification
    error). Exact on the nominal model. 0 when gravity does no work on those joints at that
    pose (a horizontal arm): the payload is not identifiable at rest.
    """
    q0 = empty.motion.sample(0.0)[0][None, :]
    zero = np.zeros_like(q0)
    nr = empty.idx_nr

    def static(robot):
        return robot.inverse_dynamics_batch(q0, zero, zero)[0, nr]

    tau_e = static(empty.robot)
    per_kg = static(empty.robot.with_payload(1.0)) - tau_e
    measured = static(plant.robot) - tau_e
    scale = float(per_kg @ per_kg)
    if not scale > 1e-18 * max(1.0, float(tau_e @ tau_e)):
        return 0.0
    return max(0.0, float(per_kg @ measured) / scale * (1.0 + error))


class DlccProblem:
    """Everything a payload trial needs: build the plant, the controller, simulate.

    Args:
        empty: reduced model of the empty robot along the desired motion.
        task: the end-effector task (for Eq. 31).
        motors: motor envelope of the non-redundant joints.
        controller_factory: builds a controller from a design model.
        options: how every trial is simulated
            (:class:`~dlcc_pin.simulate.SimulationOptions`: ``tolerance`` alpha [m],
            ``strict_torque``, ``dt`` [s] or ``"auto"``, ``dt_max`` [s], ...); keyword
            ``changes`` replace some of its fields (``DlccProblem(..., tolerance=0.01)``).
            ``stop_on_violation`` and ``margin_cap`` are set by each trial; its
            ``orientation_tolerance`` [rad] bounds a task's orientation rows.
        payload_aware: design the controller with each trial payload in its model (False, the
            default: designed once, before the search, for ``design_payload_kg``).
        design: ``"once"`` or ``"identified"`` (:data:`DESIGN_MODES`: the feedback designed
            once, the feed-forward with the payload identified at rest,
            :func:`identify_payload`, with the relative ``identification_error``).
        design_payload_kg: payload [kg] in the model of the designed-once controller (the
            scenario's ``m_min`` when larger than 0, else the empty robot).
        joint_motors: motors of the redundant and locked joints
            (:class:`~dlcc_pin.actuators.JointMotors`), checked after every run
            (:func:`~dlcc_pin.actuators.check_run`); None: not checked.
        friction_feedforward: the controllers' models know the plant's joint friction
            (``empty.friction``: in their feed-forward and design); False: they are designed
            on the model without it, the plant keeps it.
    """

    def __init__(
        self,
        empty: ReducedModel,
        task: FrameTask,
        motors: MotorEnvelope,
        controller_factory: ControllerFactory,
        options: SimulationOptions | None = None,
        *,
        payload_aware: bool = False,
        design_payload_kg: float = 0.0,
        joint_motors=None,
        design: str = "once",
        identification_error: float = 0.0,
        friction_feedforward: bool = True,
        **changes,
    ):
        self.options = options_with(SimulationOptions, options, changes)
        self.friction_feedforward = bool(friction_feedforward)
        self.joint_motors = joint_motors
        if empty.robot.payload_mass != 0.0:
            empty = empty.with_robot(empty.robot.with_payload(0.0))
        self.empty = empty
        self.task = task
        self.motors = motors
        self.controller_factory = controller_factory
        self.payload_aware = bool(payload_aware)
        if design not in DESIGN_MODES:
            raise DlccError(f"design must be one of {', '.join(DESIGN_MODES)}, got {design!r}")
        if design == "identified" and self.payload_aware:
            raise DlccError("design 'identified' and payload_aware exclude each other")
        self.design = design
        self.identification_error = float(identification_error)
        self.design_payload_kg = float(design_payload_kg)
        if not (self.design_payload_kg >= 0.0 and math.isfinite(self.design_payload_kg)):
            raise DlccError(f"design_payload_kg must be >= 0 kg, got {design_payload_kg}")
        self._empty_controller: Controller | None = None

    def settings(self) -> dict:
        """This problem's keyword arguments beyond the plant (``options``, the design mode,
        the redundant and locked joints' motors, ``friction_feedforward``): what a problem on
        another plant with the same checks and design is built with
        (``DlccProblem(empty, task, motors, factory, **problem.settings())``)."""
        return {
            "options": self.options,
            "payload_aware": self.payload_aware,
            "design_payload_kg": self.design_payload_kg,
            "joint_motors": self.joint_motors,
            "design": self.design,
            "identification_error": self.identification_error,
            "friction_feedforward": self.friction_feedforward,
        }

    @property
    def tolerance(self) -> float:
        """alpha [m] of Eq. 31."""
        return self.options.tolerance

    @property
    def strict_torque(self) -> bool:
        """A command outside the envelope is a violation too (Eq. 32)."""
        return self.options.strict_torque

    @property
    def dt(self) -> float | str:
        """Simulation step [s] or ``"auto"``."""
        return self.options.dt

    @property
    def dt_max(self) -> float:
        """Largest step for ``"auto"`` [s]."""
        return self.options.dt_max

    @property
    def orientation_tolerance(self) -> float:
        """The largest orientation error [rad] of a task with orientation rows (Eq. 31)."""
        return self.options.orientation_tolerance

    def controller_for(self, plant: ReducedModel) -> Controller:
        """The controller for a run on ``plant``: designed for it (payload-aware) or the one
        designed once for ``design_payload_kg`` (built on first use, then reused)."""
        if self.payload_aware:
            return self.controller_factory(self._design_model(plant))
        if self.design == "identified":
            once = self._designed_once()
            m_id = identify_payload(self.empty, plant, self.identification_error)
            return once.with_feedforward_model(
                self._design_model(self.empty.with_robot(self.empty.robot.with_payload(m_id)))
            )
        return self._designed_once()

    def _design_model(self, model: ReducedModel) -> ReducedModel:
        """``model`` as a controller sees it: without the joint friction unless
        ``friction_feedforward``."""
        if self.friction_feedforward or model.friction is None:
            return model
        return model.with_friction(None)

    def _designed_once(self) -> Controller:
        """The controller designed once for ``design_payload_kg`` (built on first use)."""
        if self._empty_controller is None:
            design = self.empty
            if self.design_payload_kg > 0.0:
                loaded = self.empty.robot.with_payload(self.design_payload_kg)
                design = self.empty.with_robot(loaded)
            self._empty_controller = self.controller_factory(self._design_model(design))
        return self._empty_controller

    def design_mode(self) -> dict:
        """How the controller was designed, for reports: ``design`` is ``"designed_once"`` or
        ``"payload_aware"``, ``design_payload_kg`` the payload in the designed-once model."""
        if self.payload_aware:
            return {
                "payload_aware": True,
                "design": "payload_aware",
                "design_payload_kg": None,
                "design_description": "redesigned for every payload tried, with that payload "
                "in its model",
            }
        if self.design == "identified":
            return {
                "payload_aware": False,
                "design": "identified",
                "design_payload_kg": self.design_payload_kg,
                "identification_error": self.identification_error,
                "design_description": "feedback designed once, before the search, for the "
                "empty robot; feed-forward with the payload identified from the holding "
                f"torques at the start pose (relative error {self.identification_error:g})",
            }
        return {
            "payload_aware": False,
            "design": "designed_once",
            "design_payload_kg": self.design_payload_kg,
            "design_description": "designed once, before the search, for "
            + (
                f"the robot carrying {self.design_payload_kg:g} kg"
                if self.design_payload_kg > 0
                else "the empty robot"
            ),
        }

    def simulate(
        self, mass: float, *, stop_on_violation: bool = True, margin_cap: float | None = None
    ) -> SimulationResult:
        """Closed-loop run with a payload of ``mass`` [kg] (``margin_cap``: see
        :func:`~dlcc_pin.simulate.simulate`)."""
        plant = self.empty.with_robot(self.empty.robot.with_payload(mass))
        ctrl = self.controller_for(plant)
        run = simulate(
            plant,
            ctrl,
            self.motors,
            self.task,
            self.options,
            stop_on_violation=stop_on_violation,
            margin_cap=margin_cap,
        )
        if self.joint_motors is not None:
            run = check_run(self.joint_motors, plant, run)
        return run

    def audited(self, run: SimulationResult) -> SimulationResult:
        """``run`` with the arrays an independent audit needs (:func:`audit_arrays`: the
        accelerations, the task frame's actual and desired rotations, the redundant and
        locked joints' envelopes); for the runs a search keeps, not every trial."""
        from dataclasses import replace

        plant = self.empty.with_robot(self.empty.robot.with_payload(run.payload_kg))
        return replace(run, audit=audit_arrays(self.joint_motors, plant, run, self.task))

    def open_loop_bound(self) -> OpenLoopBound:
        return open_loop_bound(self.empty, self.motors, joint_motors=self.joint_motors)

    def hold_bound(self) -> RestBound:
        """The payload every motor holds at rest at the start and end poses
        (:func:`hold_bound`, the redundant and locked joints' motors included)."""
        return hold_bound(self.empty, self.motors, joint_motors=self.joint_motors)

    def static_bound(self) -> RestBound:
        """Gravity only, at rest, at every sample of the desired path (:func:`static_bound`)."""
        return static_bound(self.empty, self.motors, joint_motors=self.joint_motors)


def _orientation_tolerance(problem) -> float | None:
    """The problem's orientation tolerance [rad] when its task has orientation rows, else None
    (a problem without a task, as in tests, has none)."""
    rows = getattr(getattr(problem, "task", None), "rot_rows", None)
    return problem.orientation_tolerance if rows else None


#: Infeasible root-finding trials run on until their margin reaches this [-]. A higher cap
#: measures more margins exactly (and a censored end divides the bracket by about the cap), a
#: lower one stops infeasible runs sooner. 3 took the fewest simulations over the shipped
#: scenarios in both controller modes (planar, UR5, Puma, Panda on its drive: 69 with 2, 62
#: with 3; on the planar payload-aware search 4 and 8 took 11 and 9 against 3's 8;
#: docs/results.md, "Speed and scaling").
MARGIN_CAP = 3.0


@dataclass(frozen=True)
class SearchOptions:
    """How :func:`find_dlcc` searches the payload grid ``m_min + k * precision`` (validated on
    creation; see the module docstring).

    Attributes:
        precision: grid step [kg] (> 0).
        method: one of :data:`SEARCH_METHODS`.
        m_min, m_max: the search range [kg]; m_min must be feasible.
        monotone_check: simulate this many extra payloads below the answer and report any
            infeasible one (``DlccResult.non_monotone``).
        progress: show a progress bar.
        root_finding: with ``method="bisection"``, narrow the bracket by root finding on the
            trials' margins (Brent-style, Illinois regula falsi as its fallback), falling back
            to bisection where they are ill-behaved; False: plain bisection.
        workers: with root finding, simulate two trial payloads per round (the smallest one
            and the start; then, once the root estimate settles, the grid points on both sides
            of it) in this many forked worker processes (>= 2; 0: one at a time, here). Same
            answer as the serial search; the trials differ. Off where ``fork`` is not
            available or with a single core. The processes are stopped when the search ends.
    """

    precision: float = 0.01
    method: str = "bisection"
    m_min: float = 0.0
    m_max: float = 1000.0
    monotone_check: int = 0
    progress: bool = True
    root_finding: bool = True
    workers: int = 0

    def __post_init__(self) -> None:
        if self.method not in SEARCH_METHODS:
            raise DlccError(
                f"unknown search method {self.method!r}; valid: {', '.join(SEARCH_METHODS)}"
            )
        if not self.precision > 0:
            raise DlccError(f"precision must be > 0 kg, got {self.precision}")
        check_search_size(self.precision, self.m_min, self.m_max, self.method, self.monotone_check)


def find_dlcc(problem: DlccProblem, options: SearchOptions | None = None, **changes) -> DlccResult:
    """Largest feasible payload to ``options.precision`` [kg] (see the module docstring).

    Args:
        problem: the trials' plant, controller and checks.
        options: :class:`SearchOptions`; keyword ``changes`` (``precision=`` [kg],
            ``method=``, ``m_min=``, ``m_max=`` [kg], ``workers=``, ...) replace some of its
            fields (``find_dlcc(problem, precision=0.01)`` is the short form).

    Raises:
        NoFeasiblePayloadError: ``m_min`` itself is infeasible (the message says why).
    """
    opts = options_with(SearchOptions, options, changes)
    search = _Search(problem, opts)
    try:
        lo, hi, found_by, fallback = _search_grid(search)
        non_mono = search.monotone_check(lo)
    finally:
        search.close()
    return search.result(lo, hi, found_by, fallback, non_mono)


class _Search:
    """The trials of one :func:`find_dlcc`: each grid index simulated once (in the worker pool
    when there is one), recorded as a :class:`Trial`, shown on the progress bar."""

    def __init__(self, problem: DlccProblem, opts: SearchOptions):
        self.start = time.perf_counter()
        self.problem, self.opts = problem, opts
        self.bound = problem.open_loop_bound()
        # the rest bounds (a problem without them, as in tests, has none)
        hold, static = getattr(problem, "hold_bound", None), getattr(problem, "static_bound", None)
        self.hold: RestBound | None = hold() if callable(hold) else None
        self.static: RestBound | None = static() if callable(static) else None
        self.top = self._hold_index()
        self.trials: list[Trial] = []
        self.runs: dict[int, SimulationResult] = {}
        self.failed_designs: dict[int, Violation] = {}
        self.held: dict[int, Violation] = {}  # trials above the hold bound (not simulated)
        self.bar = _progress(opts.progress, opts.method)
        self.use_margins = opts.root_finding and opts.method == "bisection"
        self.cap = MARGIN_CAP if self.use_margins else None
        self.pool = _WorkerPool(problem, opts.workers if self.use_margins else 0, self.cap)

    def grid(self, k: int) -> float:
        """The payload [kg] of grid index k."""
        return round(self.opts.m_min + k * self.opts.precision, 10)

    def _hold_index(self) -> int | None:
        """The largest grid index whose payload the hold bound allows (-1: not even m_min;
        None: no hold bound, or an unbounded one)."""
        h = self.hold
        if h is None or not h.bounded:
            return None
        if not h.feasible_at_zero:
            return -1
        return max(-1, math.floor((h.mass_kg - self.opts.m_min) / self.opts.precision + 1e-9))

    def above_hold(self, k: int) -> bool:
        """Grid index k's payload exceeds the hold bound: infeasible without a run."""
        return self.top is not None and k > self.top

    def violation_of(self, k: int) -> Violation | None:
        """The violation of the infeasible trial at grid index k (None: none recorded)."""
        if k in self.runs:
            return self.runs[k].violation
        return self.failed_designs.get(k, self.held.get(k))

    def hold_trial(self, k: int) -> bool:
        """Record grid index k as infeasible by the hold bound (no simulation); False."""
        if k not in self.held:
            mass = self.grid(k)
            v = self.hold.violation(mass)
            self.held[k] = v
            self.trials.append(Trial(mass, False, v, math.nan, math.nan, 0.0))
            self._show(f"{mass:.3f} kg above the hold bound")
        return False

    def run_batch(self, ks: list[int]) -> list[bool]:
        """Simulate the grid indices ks (in the pool, when there is one); their verdicts."""
        todo = [k for k in dict.fromkeys(ks) if k not in self.runs
                and k not in self.failed_designs and not self.above_hold(k)]
        if self.pool.size and len(todo) > 1:
            masses = [self.grid(k) for k in todo]
            for k, (res, elapsed) in zip(todo, self.pool.map(masses), strict=True):
                self.record(k, res, elapsed)
        return [self.run(k) for k in ks]

    def run(self, k: int, margin: bool = True) -> bool:
        """Simulate grid index k (once); ``margin=False``: an infeasible run may stop at its
        violation (its margin will not be used)."""
        if k in self.runs:
            return self.runs[k].feasible
        if k in self.failed_designs:
            return False
        if self.above_hold(k):
            return self.hold_trial(k)
        t0 = time.perf_counter()
        try:
            res = self.problem.simulate(self.grid(k), margin_cap=self.cap if margin else None)
        except (ControllerError, SimulationError) as exc:
            res = exc
        return self.record(k, res, time.perf_counter() - t0)

    def record(self, k: int, res, elapsed: float) -> bool:
        """Keep the run (or the design failure) of grid index k; its verdict."""
        mass = self.grid(k)
        if isinstance(res, ControllerError):
            # the method cannot carry a payload its controller cannot be designed for
            v = Violation("design", 0.0, math.nan, math.nan, None, str(res))
            self.failed_designs[k] = v
            self.trials.append(Trial(mass, False, v, math.nan, math.nan, elapsed))
            self._show(f"{mass:.3f} kg design failed")
            return False
        if isinstance(res, SimulationError):
            # the closed loop blew up before the divergence check saw it: infeasible (a
            # "diverged" trial without a run, kept with the design failures), not the search's end
            limit = getattr(getattr(self.problem, "options", None), "divergence_error", math.nan)
            t = math.nan if res.t is None else float(res.t)
            v = Violation("diverged", t, math.inf, limit, None, f"the state went non-finite: {res}")
            self.failed_designs[k] = v
            self.trials.append(Trial(mass, False, v, math.nan, math.nan, elapsed))
            self._show(f"{mass:.3f} kg diverged (non-finite state)")
            return False
        self.runs[k] = res
        self.trials.append(
            Trial(
                mass,
                res.feasible,
                res.violation,
                res.max_tracking_error,
                float(res.torque_margin().min()),
                elapsed,
                res.margin,
            )
        )
        self._show(f"{mass:.3f} kg {'ok' if res.feasible else 'infeasible'}")
        return res.feasible

    def _show(self, text: str) -> None:
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(text)

    def monotone_check(self, lo: int) -> list[float]:
        """The payloads [kg] below grid index lo (``opts.monotone_check`` of them, evenly
        spread) found infeasible."""
        n = self.opts.monotone_check
        if n <= 0 or lo <= 0:
            return []
        ks = np.unique(np.linspace(0, lo, n + 2)[1:-1].round().astype(int))
        return [self.grid(int(k)) for k in ks if not self.run(int(k))]

    def close(self) -> None:
        self.pool.close()
        if self.bar is not None:
            self.bar.close()

    def result(self, lo: int, hi: int | None, found_by: str, fallback, non_mono) -> DlccResult:
        """The :class:`DlccResult` of a search that ended with lo feasible and hi infeasible
        (None: capped at m_max)."""
        audited = getattr(self.problem, "audited", None) or (lambda run: run)
        full = audited(self.runs[lo])
        limiting_run = self.runs.get(hi) if hi is not None else None
        if limiting_run is not None:
            limiting_run = audited(limiting_run)
        if limiting_run is not None:
            limiting = limiting_run.violation
        else:
            limiting = self.violation_of(hi) if hi is not None else None
        return DlccResult(
            dlcc_kg=self.grid(lo),
            precision_kg=float(self.opts.precision),
            next_infeasible_kg=None if hi is None else self.grid(hi),
            limiting=limiting,
            open_loop=self.bound,
            trials=tuple(self.trials),
            full_load=full,
            no_load=audited(self.runs[0]) if lo else full,
            limiting_run=limiting_run,
            method=self.opts.method,
            elapsed_s=time.perf_counter() - self.start,
            tracking_tolerance_m=self.problem.tolerance,
            orientation_tolerance_rad=_orientation_tolerance(self.problem),
            controller={**full.controller, **_design_mode(self.problem)},
            non_monotone=tuple(non_mono),
            capped=hi is None,
            found_by=found_by,
            fallback=fallback,
            hold=self.hold,
            static=self.static,
        )


def _search_grid(s: _Search) -> tuple[int, int | None, str, str | None]:
    """Run the search's method on the grid: ``(lo, hi, found_by, fallback)``, lo the largest
    feasible index found, hi the infeasible one above it (None: capped at m_max).

    The hold bound caps the bracket: the methods search up to the last grid index it allows
    (``k_top``), and the index above, infeasible by the hold bound, is recorded without a run."""
    opts = s.opts
    k_cap = math.floor((opts.m_max - opts.m_min) / opts.precision + 1e-9)
    k_top = k_cap if s.top is None else min(k_cap, s.top)
    found_by, fallback = opts.method, None
    guess = s.bound.mass_kg if math.isfinite(s.bound.mass_kg) else 1.0
    first = min(max(1, math.ceil((guess * 1.02 - opts.m_min) / opts.precision)), max(k_top, 0))
    if s.pool.size:
        s.run_batch([0, first])
    if not s.run(0):
        v = s.violation_of(0)
        raise NoFeasiblePayloadError(
            f"infeasible already at the smallest payload {opts.m_min:g} kg: {v}", reason=v
        )
    if opts.method == "scan":
        k = 0
        while k < k_cap and s.run(k + 1):  # above the hold bound: infeasible, no run
            k += 1
        return k, (k + 1 if k < k_cap else None), found_by, fallback
    if k_top == 0:  # the hold bound allows m_min only
        lo, hi = 0, None
    elif s.use_margins:
        pair = s.run_batch if s.pool.size else None
        lo, hi, fallback = _root_search(s.run, s.runs, first, k_top, pair)
        found_by = "brent" if fallback is None else "bisection"
    else:
        lo, hi = _bracket(s.run, 0, first, k_top)
    if hi is None and k_top < k_cap:  # reached the hold bound: the next index cannot be held
        hi = lo + 1
        s.run(hi)
    if hi is not None:
        if s.bar is not None:
            s.bar.total = len(s.trials) + max(1, math.ceil(math.log2(max(hi - lo, 1))))
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if s.run(mid):
                lo = mid
            else:
                hi = mid
    return lo, hi, found_by, fallback


def _bracket(run, lo: int, hi: int, k_cap: int) -> tuple[int, int | None]:
    """From a feasible grid index lo, double hi until it is infeasible (None: capped at k_cap)."""
    while run(hi):
        lo = hi
        if hi >= k_cap:
            return lo, None
        hi = min(2 * hi, k_cap)
    return lo, hi


def _root_search(
    run, runs, first: int, k_cap: int, pair=None
) -> tuple[int, int | None, str | None]:
    """Bracket and narrow on ``f(k) = margin(k) - 1`` over grid indices (module docstring).

    ``run(k)`` simulates grid index k (its verdict); ``runs[k]`` its result (absent after a
    design failure). Index 0 is feasible. Returns ``(lo, hi, fallback)``: lo feasible and hi
    infeasible (None when capped at k_cap), one apart unless ``fallback`` says why the rest is
    left to bisection. ``pair(ks)``, when given, simulates several indices at once: once the
    interpolated root moves by less than two grid steps, each step also runs the grid point
    above its candidate (the next candidate when the first is feasible), so the steps are the
    serial ones, made in fewer rounds.
    """
    margins = _Margins(run, runs)
    f_lo = margins.f(0)[1]
    if f_lo is None:
        return (*_bracket(run, 0, first, k_cap), "no usable margin at the smallest payload")
    found = _bracket_margin(margins, f_lo, first, k_cap)
    if len(found) == 3:  # the bracketing ended the search
        return found
    return _narrow(margins, *found, pair)


class _Margins:
    """The trials' margins as the root finding reads them: ``f(k)`` runs grid index k and
    gives ``(feasible, margin - 1, why the margin cannot be used)``."""

    def __init__(self, run, runs):
        self.run, self.runs = run, runs
        self.searched: list[str] = []  # the margin searched on, once an infeasible trial names it

    def f(self, k: int, last: bool = False) -> tuple[bool, float | None, str | None]:
        """``last``: an infeasible verdict ends the search, so that run need not go on for its
        margin."""
        ok = self.run(k, not last)
        res = self.runs.get(k)
        if res is None:
            return ok, None, f"no margin at trial {k} (design failed or state non-finite)"
        if not ok and not self.searched and res.margins:
            # the constraint this payload exceeds (the largest ratio) is the one whose margin
            # crosses 1 at the answer; others (a joint limit that relaxes with the payload,
            # say) need not grow with the payload
            self.searched.append(max(res.margins, key=res.margins.get))
        phi, _ = self.value(k)
        if not math.isfinite(phi) or (phi <= 0.0) != ok:
            return ok, None, (
                f"the margin at trial {k} ({phi + 1.0:.6g}) disagrees with its verdict "
                f"({'feasible' if ok else res.violation})"
            )
        return ok, phi, None

    def value(self, k: int) -> tuple[float, bool]:
        """(margin - 1 of run k on the searched margin, whether it is exact): a run stopped
        before its end (at the cap, or diverged) has only a lower bound, censored at the cap."""
        res = self.runs[k]
        margin = res.margins.get(self.searched[0], math.nan) if self.searched else res.margin
        exact = getattr(res, "completed", True) and margin < MARGIN_CAP
        return min(margin, MARGIN_CAP) - 1.0, exact

    def measured(self) -> list[tuple[int, float]]:
        """The trials whose margin is exact, (grid index, margin - 1)."""
        return [(i, phi) for i in self.runs for phi, exact in [self.value(i)] if exact]


def _bracket_margin(m: _Margins, f_lo: float, first: int, k_cap: int) -> tuple:
    """From the feasible index 0, up to the first infeasible trial: secant extrapolation of
    the margin, at most doubling. ``(lo, f_lo, hi, f_hi)`` (f_lo again on the margin the
    infeasible end exceeds), or a finished ``(lo, hi, fallback)``."""
    lo, k = 0, first
    while True:
        ok, phi, why = m.f(k)
        if why is not None:
            return (*(_bracket(m.run, k, min(2 * k, k_cap), k_cap) if ok else (lo, k)), why)
        if not ok:
            hi, f_hi = k, phi
            break
        prev, lo, f_lo = (lo, f_lo), k, phi
        if lo >= k_cap:
            return lo, None, None
        slope = (f_lo - prev[1]) / (lo - prev[0])
        reach = lo - f_lo / slope if slope > 0 else 2.0 * lo  # no slope: double
        k = min(max(math.ceil(min(reach, 2.0 * lo)), lo + 1), k_cap)
    f_lo = m.f(lo)[1]  # on the margin the infeasible end exceeds
    if f_lo is None:
        return lo, hi, f"no usable {m.searched[0]!r} margin at trial {lo}"
    return lo, f_lo, hi, f_hi


def _narrow(
    m: _Margins, lo: int, f_lo: float, hi: int, f_hi: float, pair
) -> tuple[int, int, str | None]:
    """From the bracket (lo feasible, hi infeasible) to two neighbouring grid indices: the
    estimated root (:func:`_estimate_root`, Illinois-weighted regula falsi as its fallback),
    Brent's shrinking-move safeguard, margins checked to grow with the payload."""
    side, r_last = 0, math.inf
    w_lo, w_hi = f_lo, f_hi  # Illinois-weighted end values
    steps = [math.inf, math.inf]  # the last two moves between trials [grid steps]
    k_last = hi
    while hi - lo > 1:
        # the grid point at or below the estimated root: the answer if the estimate is right
        r = _estimate_root(m.measured(), lo, hi, lo + (hi - lo) * (-w_lo) / (w_hi - w_lo))
        k = min(max(math.floor(r), lo + 1), hi - 1)
        if abs(k - k_last) > steps[-2] / 2:  # Brent's safeguard: moves must shrink
            k = (lo + hi) // 2
        elif pair is not None and k + 1 < hi and abs(r - r_last) < 2.0:
            pair([k, k + 1])  # the estimate has settled: its neighbour decides next
        r_last = r
        steps, k_last = [steps[-1], abs(k - k_last)], k
        ok, phi, why = m.f(k, last=k == lo + 1)
        if why is not None:
            if ok:
                lo = k
            else:
                hi = k
            return lo, hi, why
        if ok:
            if phi < f_lo:
                return k, hi, f"margins do not increase with the payload (trial {k})"
            lo, f_lo, w_lo = k, phi, phi
            w_hi = w_hi / 2 if side == -1 else f_hi  # lo moved twice in a row: Illinois
            side = -1
        else:
            if phi > f_hi:
                return lo, k, f"margins do not increase with the payload (trial {k})"
            hi, f_hi, w_hi = k, phi, phi
            w_lo = w_lo / 2 if side == 1 else f_lo
            side = 1
    return lo, hi, None


def _estimate_root(points: list[tuple[int, float]], lo: int, hi: int, fallback: float) -> float:
    """The payload grid index where ``margin - 1`` is estimated to cross zero inside (lo, hi):
    inverse quadratic interpolation through the three exact trials nearest the root (smallest
    ``|margin - 1|``, as in Brent's method), a secant through two when only two are known,
    ``fallback`` (the Illinois regula falsi on the bracket) when there are fewer or the
    estimate falls outside the bracket."""
    near: list[tuple[int, float]] = []
    for k, phi in sorted(points, key=lambda p: abs(p[1])):
        if all(phi != other for _, other in near):
            near.append((k, phi))
        if len(near) == 3:
            break
    if len(near) == 3:
        (a, fa), (b, fb), (c, fc) = near
        r = (
            a * fb * fc / ((fa - fb) * (fa - fc))
            + b * fa * fc / ((fb - fa) * (fb - fc))
            + c * fa * fb / ((fc - fa) * (fc - fb))
        )
    elif len(near) == 2:
        (a, fa), (b, fb) = near
        r = a - fa * (b - a) / (fb - fa)
    else:
        return fallback
    return r if math.isfinite(r) and lo < r < hi else fallback


def _design_mode(problem) -> dict:
    """The problem's design mode for the result (a problem without one reports none)."""
    mode = getattr(problem, "design_mode", None)
    return mode() if callable(mode) else {}


_WORKER_PROBLEM: list = []  # the problem the forked workers simulate (inherited by fork)


def _simulate_in_worker(args: tuple[float, float | None]):
    """A trial in a worker process: (result, ControllerError or SimulationError, elapsed [s])."""
    mass, cap = args
    t0 = time.perf_counter()
    try:
        res = _WORKER_PROBLEM[0].simulate(mass, margin_cap=cap)
    except (ControllerError, SimulationError) as exc:
        res = exc
    return res, time.perf_counter() - t0


class _WorkerPool:
    """``size`` forked processes that simulate trial payloads of ``problem`` (size 0: none).

    Fork, so that the workers inherit the problem (its controller factory need not pickle);
    only the payloads go out and the results come back. :meth:`close` stops them.
    """

    def __init__(self, problem, workers: int, cap: float | None):
        import multiprocessing

        from .forked import can_fork, usable_cpus

        self.size = 0
        self._pool = None
        self._cap = cap
        if workers >= 2 and usable_cpus() >= 2 and can_fork():
            _WORKER_PROBLEM[:] = [problem]
            self._pool = multiprocessing.get_context("fork").Pool(workers)
            self.size = workers

    def map(self, masses: list[float]) -> list:
        return self._pool.map(_simulate_in_worker, [(m, self._cap) for m in masses])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None
            _WORKER_PROBLEM.clear()
        self.size = 0


def _progress(enabled: bool, method: str):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc=f"DLCC search ({method})", unit="sim", leave=False)


__all__ = [
    "SEARCH_METHODS",
    "DlccProblem",
    "DlccResult",
    "EnvelopeExcess",
    "OpenLoopBound",
    "RestBound",
    "SearchOptions",
    "Trial",
    "find_dlcc",
    "hold_bound",
    "open_loop_bound",
    "static_bound",
]
