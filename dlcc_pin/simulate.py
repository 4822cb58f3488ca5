"""Closed-loop simulation of the reduced model with motor saturation (paper Eq. 31-33).

The non-redundant state ``x = [q_nr, qdot_nr]`` is integrated with classical fourth-order
Runge-Kutta at a fixed step ``dt``; the redundant coordinates follow the desired motion (their
constraints). The controller is evaluated at every Runge-Kutta stage (a continuous-time feedback)
and its command is clipped to the DC-motor envelope at the stage's joint rates (Eq. 33).

At every step the run is checked against

* the tracking tolerance ``||X_d(t) - X(q(t))|| <= alpha`` on the task's position rows (Eq. 31);
* for a task with orientation rows, the orientation tolerance: the angle of the task frame's
  orientation error, ``|log3(R_d(t)' R(q(t)))| <= beta`` [rad] (Eq. 31 for those rows; the
  length of those rows of the rotation vector when the task has only some of them);
* optionally (``strict_torque``) the commanded torque staying inside the envelope (Eq. 32).

``stop_on_violation`` ends the run at the first violation (what a payload search needs);
a non-finite state raises :class:`SimulationError` with the time and state. Each run also reports
continuous *margins* (largest ratio of each checked quantity to its limit), which the DLCC search
root-finds on.

**How the loop stays cheap.** What depends neither on the payload nor on the state is computed
once per motion and step size (:class:`StageGrid`, cached on the reduced model and shared by its
payload copies): the desired motion at every stage time, in Pinocchio's coordinates, with the
redundant accelerations folded into the acceleration handed to RNEA, so that one ``crba`` and
one ``rnea`` per stage give M_nn and h_n of paper Eq. 12 directly. The controller hands over its
prepared law (:class:`~dlcc_pin.controllers.FeedbackLaw`: feed-forward, gain schedule), and the
stage works on Python floats (a closed form for two joints, the paper's planar case). A law
without explicit form, or non-redundant coordinates inside a planar joint, take the numpy path
through ``ReducedModel.terms_from`` and ``Controller.command`` (same results, slower). The plain
loop the fast one is tested against lives in tests/reference/closed_loop.py.

Threads: runs may go side by side in threads on shared models and one designed controller, and
give the serial results bit for bit (tests/test_threads.py): every run writes only its own
workspace, a ``pin.Data`` per thread (:attr:`~dlcc_pin.robot.RobotModel.data`), the stage
grid's scratch rows copied per run (:meth:`StageSamples.for_run`) and a prepared copy of the
controller (:meth:`~dlcc_pin.controllers.Controller.prepared`); the caller's controller is not
changed.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, replace
from operator import mul

import numpy as np
import pinocchio as pin

from .constraints import FrameTask
from .controllers import Controller, FeedbackLaw
from .errors import ParameterError, ShapeError, SimulationError
from .limits import check_step_count
from .lqr import central_jacobian
from .motor import MotorEnvelope
from .orientation import (
    DEFAULT_ORIENTATION_TOLERANCE,
    check_orientation_tolerance,
    orientation_angle_from_transpose,
)
from .reduced import ReducedModel
from .text import distinct_numbers


@dataclass(frozen=True)
class Violation:
    """The first constraint a run violates.

    Attributes:
        constraint: ``"tracking"`` (Eq. 31, position rows), ``"orientation"`` (Eq. 31 on the
            orientation rows: the angle of the task frame's orientation error), ``"torque"``
            (Eq. 32: strict mode, or a redundant or locked joint's motor overloaded, see
            :mod:`dlcc_pin.actuators`),
            ``"position"`` (a URDF position limit left), ``"diverged"``, ``"design"`` (the
            controller could not be designed for this payload; no run, ``detail`` says why),
            or ``"hold"`` (a motor cannot hold the payload at rest at the start or end pose:
            no run; ``detail`` ``"start pose"`` / ``"end pose"``, ``time`` 0 or T).
        time: when [s].
        value: tracking error [m], orientation error [rad] or torque [N m] at that time.
        limit: the tolerance [m], the orientation tolerance [rad] or torque limit [N m].
        joint: the joint whose torque left the envelope (or saturated last before a tracking
            violation), if any.
    """

    constraint: str
    time: float
    value: float
    limit: float
    joint: str | None = None
    detail: str | None = None

    def to_dict(self) -> dict:
        return {
            "constraint": self.constraint,
            "time_s": self.time,
            "value": self.value,
            "limit": self.limit,
            "joint": self.joint,
            "detail": self.detail,
        }

    def __str__(self) -> str:
        if self.constraint == "design":
            return f"controller design failed: {self.detail}"
        j = f" ({self.joint})" if self.joint else ""
        unit = {"tracking": "m", "diverged": "m", "orientation": "rad", "position": "rad or m"}
        unit = "N" if self.joint == "rail_drive" else unit.get(self.constraint, "N m")
        if self.detail:
            j += f" [{self.detail}]"
        value, limit = distinct_numbers(self.value, self.limit)
        return (
            f"{self.constraint}{j} at t = {self.time:.3f} s: {value} {unit} "
            f"vs limit {limit} {unit}"
        )


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run, sampled at every step (all arrays share the first axis).

    Attributes:
        t: times [s], (K,).
        x: reduced state [q_nr, qdot_nr], (K, 2m).
        q, v: full paper coordinates and their rates, (K, n_s).
        q_des, v_des: desired full coordinates and rates, (K, n_s).
        tau, tau_cmd: applied (clipped) and commanded joint torques [N m], (K, m).
        tau_min, tau_max: motor envelope at the actual joint rates [N m], (K, m).
        ee, ee_des: actual and desired world position of the end-effector [m], (K, 3).
        tracking_error: ||X_d - X|| over the task's position rows [m], (K,).
        orientation_error: the orientation error over the task's orientation rows [rad], (K,)
            (the angle |log3(R_d' R)| with all three rows), or None for a position-only task.
        orientation_tolerance_rad: its limit [rad] (nan for a position-only task).
        integral: the controller's integral states z = integral(q_nr - q_nr,d) dt [rad s or
            m s], (K, m), or None without integral action.
        audit: the arrays an audit needs beyond the loop's (accelerations, rotations, the
            redundant and locked joints' envelopes: :func:`dlcc_pin.actuators.audit_arrays`),
            added to the runs a search keeps; None for the others.
        base_drive: the base drive's arrays (wheel or rail torques, speeds and envelopes,
            the no-slip reaction; :func:`dlcc_pin.actuators.drive_arrays`), or None without
            ``[base_drive]``.
        base_forces: U_r, forces on the redundant coordinates [N, N m], (K, n_r); with the
            joints' motors checked (:func:`dlcc_pin.actuators.check_run`) only the root base
            joint's coordinates (``base_coordinate_names``), the redundant joints' torques
            being in ``redundant_joint_torques``.
        redundant_joint_torques: torques [N m] of the redundant joints (prescribed by extra
            constraints, driven by Eq. 11), (K, len(redundant_joint_names)), or None.
        locked_joint_torques: holding torques [N m] of the joints locked by the reduced model,
            (K, len(locked_joint_names)), or None.
        payload_kg: payload carried [kg].
        feasible: no violation over the run.
        violation: the first violation (None when feasible).
        completed: the run reached the final time (False when stopped at a violation).
        saturated: fraction of steps with at least one torque clipped.
        margins: each checked constraint's largest ratio to its limit over the simulated time
            (<= 1 when it holds): ``"tracking"`` max ||X_d - X|| / alpha, ``"orientation"``
            (orientation rows only) max angle / orientation tolerance, and in strict-torque
            mode ``"torque"`` 1 + max (distance of the command outside the envelope - 1e-12) /
            tau_s (negative distances inside). Continuous in the payload, unlike ``feasible``:
            what the DLCC root-finder searches on. Over the simulated part only (a run stopped
            at its violation gives a lower bound; see ``margin_cap``).
    """

    t: np.ndarray
    x: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_des: np.ndarray
    v_des: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    ee: np.ndarray
    ee_des: np.ndarray
    tracking_error: np.ndarray
    base_forces: np.ndarray
    payload_kg: float
    feasible: bool
    violation: Violation | None
    completed: bool
    saturated: float
    controller: dict = field(default_factory=dict)
    coordinate_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    tolerance_m: float = float("nan")
    redundant_joint_torques: np.ndarray | None = None
    locked_joint_torques: np.ndarray | None = None
    base_coordinate_names: tuple[str, ...] | None = None
    redundant_joint_names: tuple[str, ...] = ()
    locked_joint_names: tuple[str, ...] = ()
    margins: dict = field(default_factory=dict)
    audit: dict | None = None
    orientation_error: np.ndarray | None = None
    orientation_tolerance_rad: float = float("nan")
    integral: np.ndarray | None = None
    base_drive: dict | None = None

    @property
    def margin(self) -> float:
        """The largest of :attr:`margins` (<= 1 when feasible), nan when none was measured."""
        return max(self.margins.values()) if self.margins else math.nan

    @property
    def max_tracking_error(self) -> float:
        return float(np.max(self.tracking_error))

    @property
    def max_orientation_error(self) -> float:
        """Largest orientation error [rad] (nan for a position-only task)."""
        if self.orientation_error is None or not len(self.orientation_error):
            return math.nan
        return float(np.max(self.orientation_error))

    def torque_margin(self) -> np.ndarray:
        """min(tau - tau_min, tau_max - tau) of the applied torques [N m], (K, m)."""
        return np.minimum(self.tau - self.tau_min, self.tau_max - self.tau)

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded arrays by name (what ``full_load.npz`` holds)."""
        return {
            "t": self.t,
            "q": self.q,
            "v": self.v,
            "q_des": self.q_des,
            "v_des": self.v_des,
            "tau": self.tau,
            "tau_cmd": self.tau_cmd,
            "tau_min": self.tau_min,
            "tau_max": self.tau_max,
            "ee": self.ee,
            "ee_des": self.ee_des,
            "tracking_error": self.tracking_error,
            "base_forces": self.base_forces,
            "x": self.x,
            **({} if self.integral is None else {"integral": self.integral}),
            **(self.base_drive or {}),
            **self._joint_arrays(),
            **(self.audit or {}),
            **({} if self.orientation_error is None else
               {"orientation_error": self.orientation_error}),
        }

    def _joint_arrays(self) -> dict[str, np.ndarray]:
        """The redundant and locked joints' torques with their names, when recorded."""
        out: dict[str, np.ndarray] = {}
        if self.base_coordinate_names is not None:
            out["base_coordinate_names"] = np.array(self.base_coordinate_names, dtype=str)
        for key in ("redundant_joint", "locked_joint"):
            tau = getattr(self, f"{key}_torques")
            if tau is not None:
                out[f"{key}_torques"] = tau
                out[f"{key}_names"] = np.array(getattr(self, f"{key}_names"), dtype=str)
        return out


@dataclass(frozen=True)
class SimulationOptions:
    """How :func:`simulate` integrates a run and what it checks (validated on creation).

    Attributes:
        tolerance: alpha [m] of Eq. 31 on the task's position rows (required, > 0).
        dt: Runge-Kutta step [s], or ``"auto"``: the largest step <= ``dt_max`` with
            ``max |lambda| dt <= safety`` over the closed loop's linearisation along the motion
            (:func:`stable_step`; RK4 is stable up to |lambda| dt = 2.78 on the real axis).
        dt_max: largest step for ``"auto"`` [s].
        safety: bound on ``max |lambda| dt`` for ``"auto"`` [-].
        duration: simulated time [s] (None: the desired motion's).
        strict_torque: also count a command outside the envelope as a violation (Eq. 32).
        stop_on_violation: stop at the first violation.
        divergence_error: a tracking error above this [m] stops the run even when
            ``stop_on_violation`` is False (the run is meaningless past it).
        margin_cap: with ``stop_on_violation``, go on past the first violation to measure the
            margins (:attr:`SimulationResult.margins`) until one reaches ``margin_cap`` [-] or
            the run ends; the recorded arrays still end at the first violation, exactly as a
            run that stopped there (what the DLCC root-finder needs). None: stop there.
        orientation_tolerance: the largest orientation error [rad] of a task with orientation
            rows: the angle |log3(R_d' R)| of the task frame's rotation R from the desired R_d
            (over the orientation rows, :meth:`StepTargets.orientation_angle`); Eq. 31 for
            those rows. None (stored as the value): the default
            :data:`~dlcc_pin.orientation.DEFAULT_ORIENTATION_TOLERANCE`. Ignored by a
            position-only task.
    """

    tolerance: float | None = None
    dt: float | str = "auto"
    dt_max: float = 0.0025
    safety: float = 2.0
    duration: float | None = None
    strict_torque: bool = False
    stop_on_violation: bool = True
    divergence_error: float = 1.0
    margin_cap: float | None = None
    orientation_tolerance: float | None = None

    def __post_init__(self) -> None:
        beta = self.orientation_tolerance
        beta = check_orientation_tolerance(DEFAULT_ORIENTATION_TOLERANCE if beta is None else beta)
        object.__setattr__(self, "orientation_tolerance", beta)
        tol = self.tolerance
        if tol is None or not _positive(tol):
            raise ParameterError(f"must be > 0 m, got {tol}", "tolerance", tol)
        object.__setattr__(self, "tolerance", float(tol))
        if self.dt != "auto":
            if isinstance(self.dt, str) or not _positive(self.dt):
                raise ParameterError(
                    f"time step must be > 0 s or 'auto', got {self.dt}", "dt", self.dt
                )
            object.__setattr__(self, "dt", float(self.dt))
        for name, unit in (("dt_max", "s"), ("safety", ""), ("divergence_error", "m")):
            value = getattr(self, name)
            if not _positive(value):
                raise ParameterError(f"must be > 0 {unit}".rstrip() + f", got {value}", name, value)
            object.__setattr__(self, name, float(value))
        for name, unit in (("duration", "s"), ("margin_cap", "")):
            value = getattr(self, name)
            if value is not None:
                if not _positive(value):
                    raise ParameterError(
                        f"must be > 0 {unit}".rstrip() + f" or None, got {value}", name, value
                    )
                object.__setattr__(self, name, float(value))


def _positive(value) -> bool:
    """A real number > 0 (inf allowed, nan and non-numbers not)."""
    try:
        return float(value) > 0.0
    except (TypeError, ValueError):
        return False


def options_with(cls, options, changes: dict):
    """``options`` (an instance of the frozen options dataclass ``cls``, or None for its
    defaults) with the fields named in ``changes`` replaced; an unknown name is refused with
    the valid ones listed."""
    valid = [f.name for f in fields(cls)]
    unknown = sorted(set(changes) - set(valid))
    if unknown:
        raise ParameterError(
            f"unknown option {unknown[0]!r} of {cls.__name__}; valid: {', '.join(valid)}",
            unknown[0],
            changes[unknown[0]],
        )
    if options is None:
        return cls(**changes)
    if not isinstance(options, cls):
        raise ParameterError(
            f"must be a {cls.__name__}, got {type(options).__name__}", "options", options
        )
    return replace(options, **changes) if changes else options


def simulate(
    plant: ReducedModel,
    controller: Controller,
    motors: MotorEnvelope,
    task: FrameTask,
    options: SimulationOptions | None = None,
    *,
    x0: np.ndarray | None = None,
    **changes,
) -> SimulationResult:
    """Simulate the closed loop along the plant's desired motion (paper Eq. 31-33).

    Args:
        plant: reduced model of the robot with its payload.
        controller: the tracking controller (its design model may differ from the plant).
        motors: envelope of the m non-redundant joints (Eq. 32-33).
        task: the end-effector task (its rows define the error of Eq. 31).
        options: :class:`SimulationOptions`; keyword ``changes`` (``tolerance=`` [m],
            ``dt=`` [s], ``strict_torque=``, ``margin_cap=``, ...) replace some of its fields
            (``simulate(plant, ctrl, motors, task, tolerance=0.01)`` is the short form).
        x0: initial state [q_nr, qdot_nr] (default: the desired state at t = 0).

    The same run through the plain loop (numpy per stage through ``ReducedModel.terms_from``
    and ``Controller.command``, nothing precomputed; the reference this loop is tested against,
    to 1e-12): :func:`dlcc_pin.reference_loop.reference_simulate`.
    """
    opts = options_with(SimulationOptions, options, changes)
    with _gc_paused():  # the step grid, the loop and the result make many lists, no cycles
        run = _prepare(plant, controller, motors, task, opts, x0)
        return _result(run, _integrate(run))


@dataclass
class _Run:
    """What a run's loop works from, prepared by :func:`_prepare`."""

    plant: ReducedModel
    controller: Controller
    motors: MotorEnvelope
    grid: StageGrid
    targets: StepTargets
    fast: bool
    stage: object  # stage(j, x) of _stage_function
    step_record: object  # record(k, ctx, acc) of _step_recorder
    x: list  # the initial state
    opts: SimulationOptions  # the run's options (tolerance, orientation_tolerance, ...)


@dataclass
class _Recording:
    """The lists a run's loop recorded at every kept step, its verdict and its margins."""

    xs: list
    us: list
    taus: list
    ees: list
    errs: list
    bases: list
    sats: list
    violation: Violation | None
    margins: dict
    completed: bool
    angs: list | None = None  # orientation errors [rad] (None: a position-only task)


def _prepare(
    plant: ReducedModel,
    controller: Controller,
    motors: MotorEnvelope,
    task: FrameTask,
    opts: SimulationOptions,
    x0,
) -> _Run:
    """Check the inputs, choose the step, fetch the stage grid, prepare the controller on it
    and build the stage and step-recording functions."""
    m = plant.m
    if motors.size != m:
        raise ShapeError("motor envelope", (m,), (motors.size,))
    T_end = plant.motion.duration if opts.duration is None else opts.duration
    dt = opts.dt
    if dt == "auto":
        dt = stable_step(plant, controller, T_end, dt_max=opts.dt_max, safety=opts.safety)
    check_step_count(T_end, dt)
    n_steps = max(1, math.ceil(T_end / dt - 1e-9))
    grid = stage_grid(plant, n_steps, T_end).for_run()  # this run's own scratch rows
    controller = controller.prepared(grid.stage_times, plant)  # a copy: the caller's untouched
    targets = grid.task_targets(task)

    law = controller.feedback_law()
    n_int = plant.m if law.integral is not None else 0
    if x0 is None:
        x = grid.x_d0.copy()
    else:
        x0 = np.array(x0, dtype=float)
        if x0.shape not in ((2 * m,), (2 * m + n_int,)):
            raise ShapeError("x0", (2 * m + n_int,), x0.shape)
        x = x0.tolist()
    fast = grid.fast and law.kind != "generic"
    stage = _stage_function(plant, controller, law, motors, grid, fast)
    if len(x) < 2 * m + n_int:  # the integrator's start (IntegralAction.start)
        x += _integral_start(plant, law, stage, grid, x)
    step_record = _step_recorder(plant, task, grid, targets, fast)
    return _Run(plant, controller, motors, grid, targets, fast, stage, step_record, x, opts)


def _integrate(run: _Run) -> _Recording:
    """The RK4 loop: record every step, check it (Eq. 31-32), measure the margins (with the
    cyclic garbage collector paused by :func:`simulate`)."""
    m = run.plant.m
    motors, grid, stage, step_record, x = run.motors, run.grid, run.stage, run.step_record, run.x
    opts = run.opts
    strict_torque, stop_on_violation = opts.strict_torque, opts.stop_on_violation
    divergence_error, margin_cap = opts.divergence_error, opts.margin_cap
    ts, slope, names = motors.stall_torque.tolist(), motors.slope.tolist(), motors.names
    pk = motors.peak_torque.tolist()
    half, n_half, dt = grid.half, grid.n_half, grid.dt
    K = grid.n_steps + 1
    h2, h6 = 0.5 * dt, dt / 6.0
    alpha, beta, targets = opts.tolerance, opts.orientation_tolerance, run.targets
    cap = math.inf if margin_cap is None or not stop_on_violation else float(margin_cap)
    rows: list[tuple] = []  # per step: x, u, tau, ee, error, angle (0 with no rotation rows),
    # U_r, clipped
    oriented = targets.orientation_angle is not None
    violation: Violation | None = None
    k_cut: int | None = None  # recorded steps kept when the run goes on for its margins
    last_saturated_joint: str | None = None
    max_err = 0.0
    max_ang = 0.0
    max_torque = -math.inf  # largest (excess over the envelope - 1e-12) / tau_s, strict mode

    for k in range(K):
        j = 2 * k
        t = half[j]
        if not math.isfinite(sum(x)):
            raise _non_finite(t, x)
        k1, u, tau, acc, ctx = stage(j, x)
        ee, err, ang, base = step_record(k, ctx, acc)
        clipped = u != tau and (joint := _clipped_joint(u, tau, names)) is not None
        if clipped:
            last_saturated_joint = joint
        rows.append((x, u, tau, ee, err, ang, base, clipped))
        if err > max_err:
            max_err = err
        if ang > max_ang:
            max_ang = ang
        if strict_torque:
            max_torque = max(max_torque, _torque_excess(u, x, ts, slope, pk))
        if violation is None:
            if err > alpha:
                violation = Violation("tracking", float(t), err, alpha, last_saturated_joint)
            elif ang > beta:
                violation = Violation(
                    "orientation", float(t), ang, beta, last_saturated_joint
                )
            elif strict_torque and clipped:
                violation = _torque_violation(
                    motors, np.array(u), np.array(tau), x[m : 2 * m], float(t)
                )
            if violation is not None:
                k_cut = k + 1
        if violation is not None and stop_on_violation:
            if max(max_err / alpha, max_ang / beta, 1.0 + max_torque) >= cap or \
                    cap == math.inf:
                break
        if err > divergence_error:
            violation = violation or Violation("diverged", float(t), err, divergence_error)
            k_cut = k_cut or k + 1
            break
        if k == K - 1:
            break
        k2 = stage(j + 1, x, h2, k1)[0]  # at x + h2 k1
        k3 = stage(j + 1, x, h2, k2)[0]
        k4 = stage(n_half + k, x, dt, k3)[0]
        x = [
            a + h6 * (b + 2.0 * c + 2.0 * d + e)
            for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
        ]
        if strict_torque and math.isfinite(sum(x)):
            # the command just before t_k+1 too: where the desired acceleration jumps at a grid
            # time (a corner), the left-hand limit is the one that can leave the envelope
            _, u_l, tau_l, _, _ = stage(n_half + k, x)
            max_torque = max(max_torque, _torque_excess(u_l, x, ts, slope, pk))
            if violation is None and u_l != tau_l:
                if max(abs(a - b) for a, b in zip(u_l, tau_l, strict=True)) > _CLIP_TOL:
                    violation = _torque_violation(
                        motors, np.array(u_l), np.array(tau_l), x[m : 2 * m], float(half[j + 2])
                    )
                    k_cut = k + 1
                    if stop_on_violation and (1.0 + max_torque >= cap or cap == math.inf):
                        break

    k_done = len(rows)
    k_keep = k_cut if (violation is not None and stop_on_violation and k_cut) else k_done
    margins = {"tracking": max_err / alpha}
    if oriented:
        margins["orientation"] = max_ang / beta
    if strict_torque:
        margins["torque"] = 1.0 + max_torque
    xs, us, taus, ees, errs, angs, bases, sats = map(list, zip(*rows[:k_keep], strict=True))
    return _Recording(
        xs, us, taus, ees, errs, bases, sats, violation, margins, completed=k_keep == K,
        angs=angs if oriented else None,
    )


_CLIP_TOL = 1e-12  # [N m]: a command farther than this from the envelope counts as clipped


def _torque_excess(u: list, xs: list, ts: list, slope: list, pk: list) -> float:
    """The largest distance of the command u outside the envelope (capped at the peaks pk) at
    the state xs, less :data:`_CLIP_TOL`, over the stall torque [-] (negative inside;
    strict-torque margin)."""
    m = len(u)
    worst = -math.inf
    for i in range(m):
        shift = slope[i] * xs[m + i]
        lo, hi = max(-ts[i] - shift, -pk[i]), min(ts[i] - shift, pk[i])
        worst = max(worst, (max(u[i] - hi, lo - u[i]) - _CLIP_TOL) / ts[i])
    return worst


def _clipped_joint(u: list, tau: list, names) -> str | None:
    """The joint whose command u was clipped most (to tau), if by more than :data:`_CLIP_TOL`."""
    gaps = [abs(a - b) for a, b in zip(u, tau, strict=True)]
    worst = max(gaps)
    return names[gaps.index(worst)] if worst > _CLIP_TOL else None


def _non_finite(t: float, x: list) -> SimulationError:
    """The error of a state that left the finite numbers at time t [s]."""
    return SimulationError(
        f"non-finite state at t = {t:.4f} s: x = {np.array(x)}", t=float(t), state=np.array(x)
    )


@contextmanager
def _gc_paused():
    """Pause the cyclic garbage collector: the loop allocates many small lists and no reference
    cycles, and the collector would walk every recorded list again and again."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _torque_violation(
    motors: MotorEnvelope, u: np.ndarray, tau: np.ndarray, qdot, t: float
) -> Violation:
    """The strict-torque violation of a clipped command: the joint clipped most, its command and
    the limit it crossed [N m] at time t [s]."""
    i = int(np.argmax(np.abs(u - tau)))
    lo, hi = motors.limits(qdot)
    lim = hi[i] if u[i] > hi[i] else lo[i]
    return Violation("torque", t, float(u[i]), float(lim), motors.names[i])


def _result(run: _Run, rec: _Recording) -> SimulationResult:
    """Assemble the recorded lists of the kept steps into a SimulationResult."""
    plant, grid = run.plant, run.grid
    m = plant.m
    K = len(rec.xs)
    idx_nr = plant.idx_nr
    robot = plant.robot
    XZ = np.array(rec.xs, dtype=float).reshape(K, -1)
    X = XZ[:, : 2 * m]
    steps = slice(0, 2 * K, 2)
    q_des, v_des = grid.q_d[steps].copy(), grid.qd_d[steps].copy()
    q, v = q_des.copy(), v_des.copy()
    q[:, idx_nr] = X[:, :m]
    v[:, idx_nr] = X[:, m:]
    lo, hi = run.motors.limits(X[:, m:])
    base = np.array(rec.bases, dtype=float).reshape(K, len(plant.idx_r))
    if run.fast:
        base = grid.base_forces_to_paper(base, K)
    return SimulationResult(
        t=grid.half[steps],
        x=X,
        q=q,
        v=v,
        q_des=q_des,
        v_des=v_des,
        tau=np.array(rec.taus, dtype=float).reshape(K, m),
        tau_cmd=np.array(rec.us, dtype=float).reshape(K, m),
        tau_min=lo,
        tau_max=hi,
        ee=np.array(rec.ees, dtype=float).reshape(K, 3),
        ee_des=run.targets.desired_ee[:K],
        tracking_error=np.array(rec.errs, dtype=float),
        base_forces=base,
        payload_kg=robot.payload_mass,
        feasible=rec.violation is None,
        violation=rec.violation,
        completed=rec.completed,
        saturated=sum(rec.sats) / max(K, 1),
        controller=run.controller.describe(),
        coordinate_names=robot.coordinate_names,
        joint_names=tuple(robot.coordinate_names[i] for i in idx_nr),
        tolerance_m=float(run.opts.tolerance),
        margins=rec.margins,
        orientation_error=None if rec.angs is None else np.array(rec.angs, dtype=float),
        orientation_tolerance_rad=math.nan if rec.angs is None else run.opts.orientation_tolerance,
        integral=XZ[:, 2 * m :].copy() if XZ.shape[1] > 2 * m else None,
    )


def _integral_start(plant: ReducedModel, law: FeedbackLaw, stage, grid, x: list) -> list:
    """z(0) of a law with integral action: zeros (``start = "zero"``), or ``"settled"``: the
    integral at which the command at t = 0, at the state x (the desired one by default), equals
    the plant's inverse dynamics there, ``M_nn qddot_nr,d(0) + h_n``. The command is affine in z
    there (every law's integral term is), so z(0) solves ``u(0) + J_z z = u_req`` with J_z's
    columns from the stage itself at unit integrals (no clipping enters: the command is read
    before the envelope)."""
    m = plant.m
    if law.integral.start == "zero":
        return [0.0] * m
    q_d, qd_d, qdd_d = grid.q_d[0], grid.qd_d[0], grid.qdd_d[0]
    T = plant.terms_from(np.array(x), q_d, qd_d, qdd_d)
    u_req = T.M_nn @ grid.qdd_nr_array[0] + T.h_n
    u0 = np.array(stage(0, x + [0.0] * m)[1])
    J = np.empty((m, m))
    for i in range(m):
        unit = [0.0] * m
        unit[i] = 1.0
        J[:, i] = np.array(stage(0, x + unit)[1]) - u0
    try:
        return np.linalg.solve(J, u_req - u0).tolist()
    except np.linalg.LinAlgError as exc:
        raise SimulationError(
            f"the integral action cannot settle at t = 0: its gain on the integral states is "
            f"singular ({exc}); start it with integral_start = 'zero'",
            t=0.0,
            state=np.array(x),
        ) from exc

# --- what does not depend on the payload or the state, once per motion and step -----------------


class StageSamples:
    """The desired motion at given stage times in the forms a stage reads (payload- and
    state-independent, computed once).

    Attributes:
        stage_times: the times [s]; q_d, qd_d, qdd_d: desired motion there, (S, n_s).
        x_d: the desired non-redundant state there, rows as lists (``x_d_array``: the array).
        qdd_nr: the desired non-redundant accelerations there, rows as lists
            (``qdd_nr_array``: the array).
        fast: the non-redundant coordinates are plain Pinocchio coordinates (not part of a
            planar joint), so a stage only writes them into the precomputed Pinocchio vectors:
        qp_rows, vp_rows: Pinocchio q and v at each stage time, the redundant entries from the
            desired motion; scratch rows: a stage writes its state into the non-redundant
            entries (all of them, every time) instead of copying the row;
        w_rows: ``T qddot_r + Tdot qdot``: the Pinocchio acceleration whose RNEA gives
            ``h_n = M_nr qddot_r + C_n + G_n`` (paper Eq. 12) on the non-redundant rows.
    """

    def __init__(self, plant: ReducedModel, stage_times: np.ndarray):
        self.stage_times = stage_times
        self.q_d, self.qd_d, self.qdd_d = plant.motion.sample(stage_times)
        robot = plant.robot
        idx_nr = plant.idx_nr
        self.x_d_array = np.concatenate([self.q_d[:, idx_nr], self.qd_d[:, idx_nr]], axis=1)
        self.x_d = self.x_d_array.tolist()
        self.qdd_nr_array = self.qdd_d[:, idx_nr]
        self.qdd_nr = self.qdd_nr_array.tolist()
        self.slots = [robot.pinocchio_slots(int(i)) for i in idx_nr]
        self.fast = all(kind != "planar" for kind, _ in self.slots)
        if self.fast:
            qdd_r = self.qdd_d.copy()
            qdd_r[:, idx_nr] = 0.0
            qp, vp, w = robot.to_pinocchio_batch(self.q_d, self.qd_d, qdd_r)
            self._qp, self._vp = qp, vp  # templates of the scratch rows (for_run copies them)
            self.qp_rows, self.vp_rows, self.w_rows = list(qp), list(vp), list(w)
        self._robot = robot
        self._idx_r = plant.idx_r
        self._laws: dict = {}

    def for_run(self) -> StageSamples:
        """This grid with scratch rows of its own (``qp_rows``, ``vp_rows``: a stage writes the
        non-redundant entries of its row), the rest shared: what one run uses, so that runs
        on the same motion may go side by side in threads."""
        if not self.fast:
            return self
        import copy

        out = copy.copy(self)
        out.qp_rows, out.vp_rows = list(self._qp.copy()), list(self._vp.copy())
        return out

    def law_lists(self, law: FeedbackLaw) -> tuple:
        """(u_ff rows, the constant gain or None, gain rows or None) of a gain-type law as
        lists, converted once per law content (a controller designed once serves every
        trial, prepared again on these times after each auto-step probe)."""
        u_ff, gain = law.u_ff, law.gain
        key = (u_ff.shape, gain.shape, hash(u_ff.tobytes()), hash(gain.tobytes()))
        hit = self._laws.get(key)
        if hit is None or not (np.array_equal(hit[0], u_ff) and np.array_equal(hit[1], gain)):
            const = bool(np.all(gain == gain[:1]))
            lists = (u_ff.tolist(), gain[0].tolist(), None if const else gain.tolist())
            if len(self._laws) >= 8:
                self._laws.clear()
            hit = self._laws[key] = (u_ff.copy(), gain.copy(), lists)
        return hit[2]


class StageGrid(StageSamples):
    """The :class:`StageSamples` of a run with ``n_steps`` steps, computed once per motion and
    step (it depends neither on the payload nor on the state).

    Stage times (index j): the step and mid-step times ``half`` (``2 n_steps + 1``), then, for
    the last stage of each step, the step's end approached from the left (``t_k+1 - 1e-10``: a
    desired acceleration that jumps at a corner is seen from the left there).

    Attributes:
        dt: step [s]; n_steps; half: step and mid-step times [s]; n_half = len(half).
    """

    def __init__(self, plant: ReducedModel, n_steps: int, duration: float):
        self.n_steps = n_steps
        self.dt = duration / n_steps  # a whole number of steps that ends exactly at the end
        self.half = np.linspace(0.0, n_steps * self.dt, 2 * n_steps + 1)
        self.n_half = len(self.half)
        stage_times = np.concatenate([self.half, self.half[2::2] - 1e-10])
        stage_times.setflags(write=False)  # sampled once (DesiredMotion.sample's memo)
        super().__init__(plant, stage_times)
        self.x_d0 = list(self.x_d[0])
        self._targets: dict[int, tuple[FrameTask, StepTargets]] = {}

    def task_targets(self, task: FrameTask) -> StepTargets:
        """The task's targets at the step times (cached per task object)."""
        hit = self._targets.get(id(task))
        if hit is None or hit[0] is not task:
            steps = slice(0, self.n_half, 2)
            qp = None  # not the scratch qp_rows: their non-redundant entries are a run's
            if self.fast:
                at = (self.q_d[steps], self.qd_d[steps], self.qdd_d[steps])
                qp = self._robot.to_pinocchio_batch(*at)[0]
            targets = StepTargets(self._robot, task, self.half[steps], self.q_d[steps], qp)
            hit = (task, targets)
            self._targets[id(task)] = hit
        return hit[1]

    def base_forces_to_paper(self, base_pin: np.ndarray, K: int) -> np.ndarray:
        """U_r from Pinocchio's joint torques (rows of the redundant coordinates, first K steps)
        to paper coordinates: ``tau = T' tau_pin`` on the planar joints' rows."""
        robot = self._robot
        if not robot._planar:
            return base_pin
        full = np.zeros((K, robot.n))
        full[:, self._idx_r] = base_pin
        q = self.q_d[0 : 2 * K : 2]
        for _, _, iv, _ in robot._planar:
            c, s = np.cos(q[:, iv + 2]), np.sin(q[:, iv + 2])
            vx, vy = full[:, iv].copy(), full[:, iv + 1].copy()
            full[:, iv], full[:, iv + 1] = c * vx - s * vy, s * vx + c * vy
        return full[:, self._idx_r]


class StepTargets:
    """A task's targets at the step times: the task rows (lists, for the loop) and the desired
    end-effector position (forward kinematics of the desired motion with the task rows set to
    the target; they agree to the desired motion's residual, < 1e-9 m)."""

    def __init__(self, robot, task: FrameTask, times: np.ndarray, q_des: np.ndarray, q_pin=None):
        target = task.target_batch(times)[0]
        self.rows = list(task.rows)
        self.rows_target = target.tolist()
        if q_pin is None:
            ee = np.array([robot.frame_position(q, task.frame) for q in q_des])
        else:  # the same forward kinematics on the Pinocchio vectors already at hand
            model, data, fid = robot.model, robot.data, robot.frame_id(task.frame)
            ee = np.empty((len(q_pin), 3))
            for k, q in enumerate(q_pin):
                pin.forwardKinematics(model, data, q)
                ee[k] = pin.updateFramePlacement(model, data, fid).translation
        ee[:, task.rows] = target
        self.desired_ee = ee
        self.rot_rows = list(task.rot_rows)
        #: ``orientation_angle(k, R)`` [rad], or None for a task without orientation rows
        self.orientation_angle = None
        if self.rot_rows:
            R_d = np.asarray(task.orientation.evaluate(np.asarray(times, dtype=float))[0])
            self._R_d_T = [np.ascontiguousarray(R.T) for R in R_d.reshape(-1, 3, 3)]
            self.orientation_angle = self._angle

    def _angle(self, k: int, R: np.ndarray) -> float:
        """The orientation error at step k of a frame rotation R (world from frame): the length
        of the task's orientation rows of e = log3(R R_d(t_k)') [rad] (the rotation vector the
        task's rows drive to zero, :func:`dlcc_pin.orientation.orientation_error`). With all
        three rows it is the angle of the rotation between R and R_d, |log3(R_d' R)|
        (:func:`~dlcc_pin.orientation.orientation_angle`, with R_d' computed once)."""
        return orientation_angle_from_transpose(R, self._R_d_T[k], self.rot_rows)


def stage_grid(plant: ReducedModel, n_steps: int, duration: float) -> StageGrid:
    """The :class:`StageGrid` of ``plant``'s motion for ``n_steps`` steps over ``duration`` [s],
    cached on the reduced model (shared by its payload copies, see ``with_robot``)."""
    key = (n_steps, float(duration))
    cache = plant._grid_cache
    grid = cache.get(key)
    if grid is None:
        if len(cache) >= 8:  # a few step sizes per study; keep memory bounded
            cache.clear()
        grid = cache[key] = StageGrid(plant, n_steps, duration)
    return grid


# --- one Runge-Kutta stage ----------------------------------------------------------------------


def _stage_function(
    plant: ReducedModel,
    controller: Controller,
    law: FeedbackLaw,
    motors: MotorEnvelope | None,
    grid: StageSamples,
    fast: bool,
):
    """``stage(j, x, h=0, d=None) -> (xdot, u, tau, qddot_nr, ctx)`` at stage index j and state
    x (lists of floats), or at ``x + h d`` when the Runge-Kutta increment d is given (the sum
    made inside, on scalars where the stage is written out): the command u of the controller,
    the applied torque tau (Eq. 33) and the derivative (Eq. 14-15). ``ctx`` is what the step's
    recording needs (Pinocchio q and v).

    On the fast path (``grid.fast``) a stage makes one ``crba`` and one ``rnea`` on the plant
    (plus the design model's, when the controller's differs and its law needs them) and
    otherwise works on Python floats for two and three joints (written out: cheaper than
    numpy's per-call cost), on numpy arrays and LAPACK solves above (:func:`_stage_many`).
    """
    m = plant.m
    n = 2 * m
    if motors is None:  # no envelope: the command is applied as it is
        ts, slope, pk = [math.inf] * m, [0.0] * m, [math.inf] * m
    else:
        ts, slope = motors.stall_torque.tolist(), motors.slope.tolist()
        pk = motors.peak_torque.tolist()  # +inf where no peak: the caps below never bite
    shared = controller.design.robot is plant.robot
    needs = "" if shared else law.needs
    # joint friction of the plant (tau_f added to its bias) and of the controller's model:
    # [(k, b, f_c)] over the non-redundant joints, None without (dlcc_pin.friction)
    fr = None if plant.friction is None else plant.friction.terms(plant.idx_nr)
    fr_vs = 1.0 if plant.friction is None else 1.0 / plant.friction.smoothing

    if not fast:
        return _generic_stage(plant, controller, motors, grid)
    if law.x_d.shape != (len(grid.x_d), n) or law.x_d[0].tolist() != grid.x_d[0]:
        raise SimulationError("the controller was prepared on other times than this run's")

    model, data = plant.robot.model, plant.robot.data
    dmodel, ddata = controller.design.robot.model, controller.design.robot.data
    QP, VP, W = grid.qp_rows, grid.vp_rows, grid.w_rows
    pv = [int(i) for i in plant.idx_nr]  # Pinocchio v index = paper index off planar joints
    same = [(i, iq) for i, (kind, iq) in enumerate(grid.slots) if kind == "same"]
    angle = [(i, iq) for i, (kind, iq) in enumerate(grid.slots) if kind == "angle"]
    vel = [(m + i, p) for i, p in enumerate(pv)]
    nv = plant.robot.model.nv  # crba fills the upper triangle: M_nn read from there, flat
    flat = np.array([min(a, b) * nv + max(a, b) for a in pv for b in pv], dtype=int)
    crba, rnea = pin.crba, pin.rnea
    cos, sin = math.cos, math.sin

    kind = law.kind
    dfr, dfr_vs = None, 1.0
    if kind == "computed_torque":  # its model terms: the feed-forward model's (identified)
        ffm = controller.feedforward_model
        shared = ffm.robot is plant.robot and ffm.friction is plant.friction
        needs = "" if shared else law.needs
        dmodel = ffm.robot.model
        ddata = ffm.robot.data
        if not shared and ffm.friction is not None:  # its own h with its own friction
            dfr, dfr_vs = ffm.friction.terms(ffm.idx_nr), 1.0 / ffm.friction.smoothing
    ctx = _StageContext(
        m=m, law=law, grid=grid, kind=kind, needs=needs, model=model, data=data, dmodel=dmodel,
        ddata=ddata, QP=QP, VP=VP, W=W, pv=pv, same=same, angle=angle, vel=vel, flat=flat,
        ts=ts, slope=slope, pk=pk, fr=fr, fr_vs=fr_vs, dfr=dfr, dfr_vs=dfr_vs,
        crba=crba, rnea=rnea, cos=cos, sin=sin,
    )
    if m not in (2, 3) or angle or law.integral is not None or law.frozen_qp is not None:
        return _stage_many(ctx)  # numpy on the law's own arrays
    ctx.XD = grid.x_d  # the controller's desired state: the same motion at the same times
    if kind in ("gain", "inertia_gain"):
        ctx.UFF, ctx.G0, ctx.G = grid.law_lists(law)
        ctx.Rinv = None if law.Rinv is None else law.Rinv.tolist()
    else:  # computed torque
        ctx.QDD = grid.qdd_nr
        ctx.kp, ctx.kd = law.kp.tolist(), law.kd.tolist()
    return (_stage_two if m == 2 else _stage_three)(ctx)


@dataclass
class _StageContext:
    """What :func:`_stage_function` hands the written-out stages (:func:`_stage_two`,
    :func:`_stage_three`, :func:`_stage_many`): the law, the plant's and the controller's
    Pinocchio model and data, the run's scratch rows (``QP``, ``VP``) and accelerations
    (``W``), the index maps (``pv``: the non-redundant joints' v entries, ``same`` / ``angle``
    their q slots, ``vel`` the state's rate entries, ``flat`` M_nn's upper triangle), the motor
    envelope (``ts`` stall, ``slope`` stall / no-load, ``pk`` peak), the friction terms of the
    plant (``fr``) and of the controller's model (``dfr``) with their 1 / v_s; for the two- and
    three-joint stages the law as lists (``XD``, ``UFF``, ``G0``, ``G``, ``Rinv``, ``QDD``,
    ``kp``, ``kd``)."""

    m: int
    law: FeedbackLaw
    grid: StageSamples
    kind: str
    needs: str
    model: pin.Model
    data: pin.Data
    dmodel: pin.Model
    ddata: pin.Data
    QP: list
    VP: list
    W: list
    pv: list
    same: list
    angle: list
    vel: list
    flat: np.ndarray
    ts: list
    slope: list
    pk: list
    fr: list | None
    fr_vs: float
    dfr: list | None
    dfr_vs: float
    crba: Callable
    rnea: Callable
    cos: Callable
    sin: Callable
    XD: list | None = None
    UFF: list | None = None
    G0: list | None = None
    G: list | None = None
    Rinv: list | None = None
    QDD: list | None = None
    kp: list | None = None
    kd: list | None = None


def _stage_two(env: _StageContext):
    """The stage of :func:`_stage_function` written out for two non-redundant joints (the
    paper's planar case), on scalars: the same arithmetic in the same order."""
    QP, VP, W, XD = env.QP, env.VP, env.W, env.XD
    model, data, dmodel, ddata = env.model, env.data, env.dmodel, env.ddata
    crba, rnea = env.crba, env.rnea
    (_, s0), (_, s1) = env.same
    p0, p1 = env.pv
    a00, a01, a11 = (p0, p0), (min(p0, p1), max(p0, p1)), (p1, p1)
    ts0, ts1 = env.ts
    sl0, sl1 = env.slope
    pk0, pk1 = env.pk
    nk0, nk1 = -pk0, -pk1
    kind, needs = env.kind, env.needs
    fric, dfric = _friction_adder(env.fr, env.fr_vs), _friction_adder(env.dfr, env.dfr_vs)
    if kind in ("gain", "inertia_gain"):
        UFF, G0, G = env.UFF, env.G0, env.G
        Rinv = env.Rinv
        (r00, r01), (r10, r11) = Rinv if Rinv is not None else ((1.0, 0.0), (0.0, 1.0))
    else:
        QDD, (kp0, kp1), (kd0, kd1) = env.QDD, env.kp, env.kd

    def stage(j, x, h=0.0, d=None):
        x0, x1, x2, x3 = x
        if d is not None:
            d0, d1, d2, d3 = d
            x0, x1, x2, x3 = x0 + h * d0, x1 + h * d1, x2 + h * d2, x3 + h * d3
        qp = QP[j]  # scratch row: every non-redundant entry is written
        qp[s0] = x0
        qp[s1] = x1
        vp = VP[j]
        vp[p0] = x2
        vp[p1] = x3
        Mp = crba(model, data, qp)
        hp = rnea(model, data, qp, vp, W[j])
        m00, m01, m11 = Mp.item(a00), Mp.item(a01), Mp.item(a11)
        h0, h1 = hp.item(p0), hp.item(p1)
        if fric is not None:  # joint friction opposes the motion (dlcc_pin.friction)
            h0, h1 = fric([h0, h1], (x2, x3))
        xd = XD[j]
        e0, e1, e2, e3 = x0 - xd[0], x1 - xd[1], x2 - xd[2], x3 - xd[3]
        if kind == "computed_torque":
            if needs:
                Md = crba(dmodel, ddata, qp)
                d00, d01, d11 = Md.item(a00), Md.item(a01), Md.item(a11)
                hd = rnea(dmodel, ddata, qp, vp, W[j])
                g0, g1 = hd.item(p0), hd.item(p1)
                if dfric is not None:
                    g0, g1 = dfric([g0, g1], (x2, x3))
            else:
                d00, d01, d11, g0, g1 = m00, m01, m11, h0, h1
            qdd = QDD[j]
            b0 = qdd[0] - kp0 * e0 - kd0 * e2
            b1 = qdd[1] - kp1 * e1 - kd1 * e3
            u0 = d00 * b0 + d01 * b1 + g0
            u1 = d01 * b0 + d11 * b1 + g1
        else:
            k0, k1 = G0 if G is None else G[j]
            c0 = k0[0] * e0 + k0[1] * e1 + k0[2] * e2 + k0[3] * e3
            c1 = k1[0] * e0 + k1[1] * e1 + k1[2] * e2 + k1[3] * e3
            uff = UFF[j]
            if kind == "gain":
                u0, u1 = uff[0] - c0, uff[1] - c1
            else:
                if needs:
                    Md = crba(dmodel, ddata, qp)
                    d00, d01, d11 = Md.item(a00), Md.item(a01), Md.item(a11)
                else:
                    d00, d01, d11 = m00, m01, m11
                det = d00 * d11 - d01 * d01
                y0 = (d11 * c0 - d01 * c1) / det
                y1 = (d00 * c1 - d01 * c0) / det
                u0 = uff[0] - (r00 * y0 + r01 * y1)
                u1 = uff[1] - (r10 * y0 + r11 * y1)
        sh = sl0 * x2
        hi = ts0 - sh
        lo = -ts0 - sh
        if hi > pk0:  # the drive's peak torque (never with pk0 = inf)
            hi = pk0
        if lo < nk0:
            lo = nk0
        t0 = hi if u0 > hi else (lo if u0 < lo else u0)
        sh = sl1 * x3
        hi = ts1 - sh
        lo = -ts1 - sh
        if hi > pk1:
            hi = pk1
        if lo < nk1:
            lo = nk1
        t1 = hi if u1 > hi else (lo if u1 < lo else u1)
        b0, b1 = t0 - h0, t1 - h1
        det = m00 * m11 - m01 * m01
        acc = [(m11 * b0 - m01 * b1) / det, (m00 * b1 - m01 * b0) / det]
        return [x2, x3, *acc], [u0, u1], [t0, t1], acc, (qp, vp, j, Mp, hp)

    return stage


def _generic_stage(plant, controller, motors, grid):
    """The stage through :meth:`ReducedModel.terms_from` and :meth:`Controller.command` (numpy):
    for non-redundant coordinates inside a planar joint and for laws with no explicit form."""
    m = plant.m
    n = 2 * m
    q_d, qd_d, qdd_d = grid.q_d, grid.qd_d, grid.qdd_d
    integral = controller.integral
    clamp = integral is not None and integral.anti_windup == "clamp"
    XD = grid.x_d_array

    def stage(j, x, h=0.0, d=None):
        if d is not None:
            x = [a + h * b for a, b in zip(x, d, strict=True)]
        xs = np.array(x)
        terms = plant.terms_from(xs[:n], q_d[j], qd_d[j], qdd_d[j])
        u = controller.command(j, xs, terms)
        tau = u if motors is None else motors.clip(u, xs[m:n])
        acc = terms.acceleration(tau)
        xdot = x[m:n] + acc.tolist()
        if integral is not None:  # as _stage_many
            e_q = xs[:m] - XD[j][:m]
            xdot += (np.where(u != tau, 0.0, e_q) if clamp else e_q).tolist()
        return xdot, u.tolist(), tau.tolist(), acc, terms

    return stage


def _stage_three(env: _StageContext):
    """The stage of :func:`_stage_function` written out for three non-redundant joints (an arm
    on a track or a base, the Puma and UR5 scenarios), on scalars; 3 x 3 solves by the
    cofactors of the symmetric M (Cramer's rule)."""
    QP, VP, W, XD = env.QP, env.VP, env.W, env.XD
    model, data, dmodel, ddata = env.model, env.data, env.dmodel, env.ddata
    crba, rnea = env.crba, env.rnea
    (_, s0), (_, s1), (_, s2) = env.same
    p0, p1, p2 = env.pv

    def ix(a, b):
        return (min(a, b), max(a, b))

    i00, i01, i02, i11, i12, i22 = ix(p0, p0), ix(p0, p1), ix(p0, p2), ix(p1, p1), ix(p1, p2), \
        ix(p2, p2)
    (ts0, ts1, ts2), (sl0, sl1, sl2), (pk0, pk1, pk2) = env.ts, env.slope, env.pk
    kind, needs = env.kind, env.needs
    fric, dfric = _friction_adder(env.fr, env.fr_vs), _friction_adder(env.dfr, env.dfr_vs)
    if kind in ("gain", "inertia_gain"):
        UFF, G0, G = env.UFF, env.G0, env.G
        Rinv = env.Rinv if env.Rinv is not None else ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    else:
        QDD, (kp0, kp1, kp2), (kd0, kd1, kd2) = env.QDD, env.kp, env.kd

    def read(M):
        return M.item(i00), M.item(i01), M.item(i02), M.item(i11), M.item(i12), M.item(i22)

    def solve(a, b, c, e, f, i, r0, r1, r2):  # symmetric [[a b c] [b e f] [c f i]]
        A0, A1, A2 = e * i - f * f, f * c - b * i, b * f - e * c
        det = a * A0 + b * A1 + c * A2
        return (
            (r0 * A0 + r1 * (c * f - b * i) + r2 * (b * f - c * e)) / det,
            (r0 * A1 + r1 * (a * i - c * c) + r2 * (c * b - a * f)) / det,
            (r0 * A2 + r1 * (b * c - a * f) + r2 * (a * e - b * b)) / det,
        )

    def clip(u, ts, shift, pk):
        hi, lo = ts - shift, -ts - shift
        if hi > pk:  # the drive's peak torque (never with pk = inf)
            hi = pk
        if lo < -pk:
            lo = -pk
        return hi if u > hi else (lo if u < lo else u)

    def stage(j, x, h=0.0, d=None):
        x0, x1, x2, x3, x4, x5 = x
        if d is not None:
            d0, d1, d2, d3, d4, d5 = d
            x0, x1, x2 = x0 + h * d0, x1 + h * d1, x2 + h * d2
            x3, x4, x5 = x3 + h * d3, x4 + h * d4, x5 + h * d5
        qp = QP[j]  # scratch row: every non-redundant entry is written
        qp[s0], qp[s1], qp[s2] = x0, x1, x2
        vp = VP[j]
        vp[p0], vp[p1], vp[p2] = x3, x4, x5
        Mp = crba(model, data, qp)
        hp = rnea(model, data, qp, vp, W[j])
        M = read(Mp)
        h0, h1, h2 = hp.item(p0), hp.item(p1), hp.item(p2)
        if fric is not None:  # joint friction opposes the motion (dlcc_pin.friction)
            h0, h1, h2 = fric([h0, h1, h2], (x3, x4, x5))
        xd = XD[j]
        e = (x0 - xd[0], x1 - xd[1], x2 - xd[2], x3 - xd[3], x4 - xd[4], x5 - xd[5])
        if kind == "computed_torque":
            if needs:
                D = read(crba(dmodel, ddata, qp))
                hd = rnea(dmodel, ddata, qp, vp, W[j])
                g0, g1, g2 = hd.item(p0), hd.item(p1), hd.item(p2)
                if dfric is not None:
                    g0, g1, g2 = dfric([g0, g1, g2], (x3, x4, x5))
            else:
                D, g0, g1, g2 = M, h0, h1, h2
            qdd = QDD[j]
            b0 = qdd[0] - kp0 * e[0] - kd0 * e[3]
            b1 = qdd[1] - kp1 * e[1] - kd1 * e[4]
            b2 = qdd[2] - kp2 * e[2] - kd2 * e[5]
            d00, d01, d02, d11, d12, d22 = D
            u0 = d00 * b0 + d01 * b1 + d02 * b2 + g0
            u1 = d01 * b0 + d11 * b1 + d12 * b2 + g1
            u2 = d02 * b0 + d12 * b1 + d22 * b2 + g2
        else:
            k0, k1, k2 = G0 if G is None else G[j]
            c0 = sum(map(mul, k0, e))
            c1 = sum(map(mul, k1, e))
            c2 = sum(map(mul, k2, e))
            uff = UFF[j]
            if kind == "gain":
                u0, u1, u2 = uff[0] - c0, uff[1] - c1, uff[2] - c2
            else:
                D = read(crba(dmodel, ddata, qp)) if needs else M
                y0, y1, y2 = solve(*D, c0, c1, c2)
                (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = Rinv
                u0 = uff[0] - (r00 * y0 + r01 * y1 + r02 * y2)
                u1 = uff[1] - (r10 * y0 + r11 * y1 + r12 * y2)
                u2 = uff[2] - (r20 * y0 + r21 * y1 + r22 * y2)
        t0, t1, t2 = (
            clip(u0, ts0, sl0 * x3, pk0), clip(u1, ts1, sl1 * x4, pk1), clip(u2, ts2, sl2 * x5, pk2)
        )
        acc = list(solve(*M, t0 - h0, t1 - h1, t2 - h2))
        return [x3, x4, x5, *acc], [u0, u1, u2], [t0, t1, t2], acc, (qp, vp, j, Mp, hp)

    return stage


def _stage_many(env: _StageContext):
    """The stage of :func:`_stage_function` for four or more non-redundant joints (whole arms)
    and the cases not written out (one joint, or a continuous joint among the non-redundant
    ones): the state stays a list (the loop's), the products run in numpy on the controller's
    prepared arrays and the two solves (M_nn of the design model and of the plant) by LAPACK's
    Cholesky (M_nn is a principal block of the mass matrix: symmetric positive definite); above
    three joints that beats scalar loops.

    With integral action (``law.integral``) it is the stage of every m: the state is
    ``[q_nr, qdot_nr, z]``, the gains act on ``y = [e, z]`` (computed torque adds ``- ki z`` to
    its acceleration) and ``zdot = e_q``, held at 0 for a clipped joint under
    ``anti_windup = "clamp"``."""
    from scipy.linalg.lapack import dposv

    m, law, grid = env.m, env.law, env.grid
    n = 2 * m
    integral = law.integral
    clamp = integral is not None and integral.anti_windup == "clamp"
    QP, VP, W = env.QP, env.VP, env.W
    model, data, dmodel, ddata = env.model, env.data, env.dmodel, env.ddata
    crba, rnea, cos, sin = env.crba, env.rnea, env.cos, env.sin
    same, angle, vel, flat, pv = env.same, env.angle, env.vel, env.flat, env.pv
    kind, needs = env.kind, env.needs
    fric = None if env.fr is None else _friction_vector(env.fr, m, env.fr_vs)
    dfric = None if env.dfr is None else _friction_vector(env.dfr, m, env.dfr_vs)
    XD = grid.x_d_array  # the same desired states as the lists of the other stages
    ts, slope, pk = np.array(env.ts), np.array(env.slope), np.array(env.pk)
    if kind in ("gain", "inertia_gain"):
        UFF, gain = law.u_ff, law.gain
        G0 = gain[0] if np.all(gain == gain[:1]) else None  # a constant gain: one matrix
        Rinv = np.asarray(law.Rinv) if kind == "inertia_gain" else None
        frozen = law.frozen_qp is not None
        if frozen:  # the frozen design model's q (a scratch copy) and state at t*
            qf, xf = law.frozen_qp.copy(), law.frozen_x
    else:
        QDD = grid.qdd_nr_array  # the same accelerations as the lists of the other stages
        kp, kd = np.asarray(law.kp), np.asarray(law.kd)
        ki = None if integral is None else np.asarray(law.ki)

    def stage(j, x, h=0.0, d=None):
        if d is not None:
            x = [a + h * b for a, b in zip(x, d, strict=True)]
        qp = QP[j]  # scratch row: every non-redundant entry is written
        for i, iq in same:
            qp[iq] = x[i]
        for i, iq in angle:
            qp[iq], qp[iq + 1] = cos(x[i]), sin(x[i])
        vp = VP[j]
        for i, p in vel:
            vp[p] = x[i]
        Mp = crba(model, data, qp)
        hp = rnea(model, data, qp, vp, W[j])
        M = Mp.take(flat).reshape(m, m)
        hn = hp.take(pv)
        xa = np.array(x)
        if fric is not None:  # joint friction opposes the motion (dlcc_pin.friction)
            hn = hn + fric(xa[m:n])
        e = xa[:n] - XD[j]
        if kind == "computed_torque":
            if needs:
                Md = crba(dmodel, ddata, qp).take(flat).reshape(m, m)
                hd = rnea(dmodel, ddata, qp, vp, W[j]).take(pv)
                if dfric is not None:
                    hd = hd + dfric(xa[m:n])
            else:
                Md, hd = M, hn
            a = QDD[j] - kp * e[:m] - kd * e[m:]
            if integral is not None:
                a = a - ki * xa[n:]
            u = Md @ a + hd
        else:
            y = e if integral is None else np.concatenate((e, xa[n:]))
            c = (gain[j] if G0 is None else G0) @ y
            if kind == "gain":
                u = UFF[j] - c
            elif frozen:  # M_nn of the frozen design model at x_d(t*) + e
                for i, iq in same:
                    qf[iq] = xf[i] + e[i]
                for i, iq in angle:
                    qf[iq], qf[iq + 1] = cos(xf[i] + e[i]), sin(xf[i] + e[i])
                Md = crba(dmodel, ddata, qf).take(flat).reshape(m, m)
                u = UFF[j] - Rinv @ spd_solve(Md, c)
            else:
                Md = crba(dmodel, ddata, qp).take(flat).reshape(m, m) if needs else M
                u = UFF[j] - Rinv @ spd_solve(Md, c)
        shift = slope * xa[m:n]
        lo, hi = np.maximum(-ts - shift, -pk), np.minimum(ts - shift, pk)  # Eq. 32, the peak
        tau = np.minimum(np.maximum(u, lo), hi)  # Eq. 33
        acc = spd_solve(M, tau - hn).tolist()
        xdot = x[m:n] + acc
        if integral is not None:
            zdot = np.where(u != tau, 0.0, e[:m]) if clamp else e[:m]
            xdot += zdot.tolist()
        return xdot, u.tolist(), tau.tolist(), acc, (qp, vp, j, Mp, hp)

    def spd_solve(A, b):  # numpy's general solve (and its error) if not positive definite
        _, y, info = dposv(A, b)
        return y if info == 0 else np.linalg.solve(A, b)

    return stage


def _friction_adder(terms: list[tuple[int, float, float]] | None, vs_inv: float):
    """``add(h, v) -> h``, the friction of the written-out stages: ``h[k] += b v[k] + f_c
    tanh(v[k] / v_s)`` for the terms ``[(k, b, f_c)]``
    (:meth:`~dlcc_pin.friction.JointFriction.terms`) on the list ``h``, on scalars; None
    without terms."""
    if terms is None:
        return None
    tanh = math.tanh

    def add(h: list, v) -> list:
        for k, b, c in terms:
            h[k] += b * v[k] + c * tanh(v[k] * vs_inv)
        return h

    return add


def _friction_vector(terms: list[tuple[int, float, float]], m: int, vs_inv: float):
    """``tau_f(v)`` over the m non-redundant rates from the stages' friction terms
    ``[(k, b, f_c)]`` (:meth:`~dlcc_pin.friction.JointFriction.terms`), in numpy."""
    b = np.zeros(m)
    c = np.zeros(m)
    for k, bk, ck in terms:
        b[k], c[k] = bk, ck
    return lambda v: b * v + c * np.tanh(v * vs_inv)


def _distance(rows: list[int]):
    """``err(ee, target) = sqrt(sum((ee[r] - target[i])**2))`` over the task's position rows
    (Eq. 31) [m], written out for the usual two and three rows (the same sum, in order)."""
    sqrt = math.sqrt
    if len(rows) == 2:
        r0, r1 = rows
        return lambda ee, tk: sqrt((ee[r0] - tk[0]) ** 2 + (ee[r1] - tk[1]) ** 2)
    if len(rows) == 3:
        r0, r1, r2 = rows
        return lambda ee, tk: sqrt(
            (ee[r0] - tk[0]) ** 2 + (ee[r1] - tk[1]) ** 2 + (ee[r2] - tk[2]) ** 2
        )
    pairs = list(enumerate(rows))
    return lambda ee, tk: sqrt(sum((ee[r] - tk[i]) ** 2 for i, r in pairs))


def _base_forces(W: list, pv: list[int], pr: list[int], model, data):
    """``base(ctx, qddot_nr) -> U_r``: the forces on the redundant coordinates at a step's first
    stage (``ctx = (qp, vp, j, Mp, hp)``, that stage's Pinocchio q, v, stage index, crba and
    rnea) [N, N m]. RNEA is affine in the acceleration, and the step's acceleration differs
    from the stage's ``W[j]`` only on the non-redundant rows (0 in W), by qddot_nr: so
    ``U_r = h_r + M_rn qddot_nr`` from the stage's own crba (upper triangle) and rnea, written
    out for two and three non-redundant joints; above that a second rnea is cheaper."""

    def ix(a: int, b: int) -> tuple[int, int]:
        return (min(a, b), max(a, b))

    if len(pv) == 2:
        c0, c1 = pv
        two = [(p, ix(p, c0), ix(p, c1)) for p in pr]

        def base_two(ctx, acc):
            Mp, hp = ctx[3], ctx[4]
            a0, a1 = acc
            return [hp.item(p) + Mp.item(i0) * a0 + Mp.item(i1) * a1 for p, i0, i1 in two]

        return base_two
    if len(pv) == 3:
        c0, c1, c2 = pv
        three = [(p, ix(p, c0), ix(p, c1), ix(p, c2)) for p in pr]

        def base_three(ctx, acc):
            Mp, hp = ctx[3], ctx[4]
            a0, a1, a2 = acc
            return [
                hp.item(p) + Mp.item(i0) * a0 + Mp.item(i1) * a1 + Mp.item(i2) * a2
                for p, i0, i1, i2 in three
            ]

        return base_three
    rnea = pin.rnea

    def base_rnea(ctx, acc):
        qp, vp, j = ctx[0], ctx[1], ctx[2]
        a = W[j].copy()
        for i, p in enumerate(pv):
            a[p] = acc[i]
        U = rnea(model, data, qp, vp, a)
        return [U.item(p) for p in pr]

    return base_rnea


def _step_recorder(
    plant: ReducedModel, task: FrameTask, grid: StageGrid, targets: StepTargets, fast: bool
):
    """``record(k, ctx, qddot_nr) -> (ee, error, angle, U_r)`` at step k from its first stage:
    the frame position [m], the tracking error ||X_d - X|| over the task's position rows
    (Eq. 31) [m], the orientation error over its orientation rows [rad] (0 without any; see
    :meth:`StepTargets.orientation_angle`) and the forces on the redundant coordinates
    (Pinocchio's frame on the fast path; see :meth:`StageGrid.base_forces_to_paper`)."""
    robot = plant.robot
    rows, target = targets.rows, targets.rows_target
    angle = targets.orientation_angle
    err_of = _distance(rows)
    if not fast:

        def record_generic(k, terms, acc):
            M = robot.frame_placement(terms.q, task.frame)
            ee = M.translation.tolist()
            ang = angle(k, M.rotation) if angle is not None else 0.0
            return ee, err_of(ee, target[k]), ang, terms.base_forces(acc).tolist()

        return record_generic

    model, data = robot.model, robot.data
    fid = robot.frame_id(task.frame)
    pv = [int(i) for i in plant.idx_nr]
    pr = [int(i) for i in plant.idx_r]
    fk, place = pin.forwardKinematics, pin.updateFramePlacement

    base_of = _base_forces(grid.w_rows, pv, pr, model, data)
    fric = None if plant.friction is None else _friction_adder(
        plant.friction.terms(plant.idx_r), 1.0 / plant.friction.smoothing)
    if fric is not None:  # the prescribed joints' friction at their rates (Pinocchio's = paper's)
        plain = base_of

        def base_of(ctx, acc):
            vp = ctx[1]
            return fric(plain(ctx, acc), [vp.item(p) for p in pr])

    def record(k, ctx, acc):
        fk(model, data, ctx[0])
        M = place(model, data, fid)
        ee = M.translation.tolist()
        err = err_of(ee, target[k])
        ang = angle(k, M.rotation) if angle is not None else 0.0
        return ee, err, ang, base_of(ctx, acc)

    return record


def closed_loop_eigenvalues(plant: ReducedModel, controller: Controller, times) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian d(xdot)/dx at the desired state, without
    torque saturation, at each of ``times`` [s]: array (len(times), 2m) [1/s].

    A copy of the controller is prepared on ``times`` (:meth:`Controller.prepared`; the one
    given is not changed). Central differences with the package's one step rule
    (:func:`~dlcc_pin.lqr.central_jacobian`: 6e-6 rad, m, rad/s or m/s per state), through the
    simulator's own stage (no motor envelope).
    """
    times = np.array(times, dtype=float)
    times.setflags(write=False)
    controller = controller.prepared(times, plant)  # a copy: the caller's untouched
    samples = StageSamples(plant, times)
    law = controller.feedback_law()
    stage = _stage_function(
        plant, controller, law, None, samples, samples.fast and law.kind != "generic"
    )
    m = plant.m
    n_int = m if law.integral is not None else 0
    out = np.empty((len(times), 2 * m + n_int), dtype=complex)
    for j in range(len(times)):

        def rhs(X, j=j):
            return np.array([stage(j, x)[0] for x in X.tolist()])

        jac = central_jacobian(rhs, np.concatenate([samples.x_d[j], np.zeros(n_int)]))
        if not np.isfinite(jac).all():  # eigvals would raise numpy's LinAlgError
            raise SimulationError(
                f"non-finite state derivative at t = {times[j]:.4f} s on the desired state "
                f"x_d = {np.array(samples.x_d[j])}: the controller's law or the dynamics "
                "returned a non-finite value (the closed loop's linearisation is not finite)",
                t=float(times[j]),
                state=np.array(samples.x_d[j]),
            )
        out[j] = np.linalg.eigvals(jac)
    return out


def stable_step(
    plant: ReducedModel,
    controller: Controller,
    duration: float,
    *,
    dt_max: float = 0.0025,
    safety: float = 2.0,
    probes: int = 49,
) -> float:
    """Largest RK4 step [s] <= ``dt_max`` that keeps ``|lambda| dt <= safety`` for the fastest
    closed-loop eigenvalue found at ``probes`` times along the motion, rounded down so that it
    divides the desired motion's grid step (or, failing that, the duration).

    High-gain feedback (R = 1e-4 gives gains ~100 N m/rad) whose input matrix is M_nn(q)^-1, as
    the GHJB law's is, has a fast pole that grows as the arm folds; a fixed step that is stable
    at one configuration can make RK4 diverge (or, with torque clipping, chatter) at another.
    """
    fastest = _fastest_pole(plant, controller, duration, probes)
    dt, by = _auto_step(plant, duration, fastest, dt_max, safety)
    if by == "pole":
        _check_pole_steps(controller, duration, dt, fastest, safety)
    return dt


def _fastest_pole(plant, controller, duration: float, probes: int = 49) -> float:
    """max |lambda| [1/s] of the closed loop at ``probes`` times along [0, duration]."""
    lam = closed_loop_eigenvalues(plant, controller, np.linspace(0.0, duration, probes))
    return float(np.max(np.abs(lam)))


def _levers(controller: Controller) -> tuple[str, str]:
    """(the setting, what slows the closed loop's fastest pole): named after the controller's
    own gains or weights."""
    name = getattr(controller, "name", "")
    if name == "computed_torque":
        kp, kd = float(np.max(controller.kp)), float(np.max(controller.kd))
        return "kp", (
            f"lower [controller] kp (now {kp:g} 1/s^2: the error poles sit near sqrt(kp) = "
            f"{math.sqrt(kp):.3g} 1/s) and kd (now {kd:g} 1/s)"
        )
    weights = (
        "a larger [controller] R or smaller position weights in Q (the gains grow as sqrt(Q / R))"
    )
    if name == "lqr":
        return "R", weights
    if name == "ghjb":
        return "R", weights + " or a narrower [controller] domain"
    return "dt_max", f"lower the feedback gains of the controller {name!r}"


def _check_pole_steps(controller, duration: float, dt: float, fastest: float, safety: float):
    """Refuse (:class:`SizeLimitError`, named after the controller's lever) a step set by the
    fastest pole that takes more RK4 steps than :data:`~dlcc_pin.limits.MAX_RK4_STEPS`."""
    from .errors import SizeLimitError
    from .limits import MAX_RK4_STEPS

    steps = duration / dt
    if steps <= MAX_RK4_STEPS:
        return
    key, lever = _levers(controller)
    raise SizeLimitError(
        f"the closed loop's fastest pole is {fastest:.3g} 1/s: RK4 stays stable only with "
        f"|lambda| dt <= {safety:g}, dt = {dt:.3g} s, {steps:.3g} steps per {duration:g} s "
        f"simulation, beyond the limit of {MAX_RK4_STEPS:,} (a pole up to "
        f"{safety * MAX_RK4_STEPS / duration:.3g} 1/s fits); {lever}",
        key,
        steps,
        MAX_RK4_STEPS,
    )


def _auto_step(plant, duration: float, fastest: float, dt_max: float, safety: float):
    """(the :func:`stable_step` for a fastest pole [1/s], "pole" or "dt_max": which bound set
    it)."""
    by_pole = fastest * dt_max > safety
    dt = safety / fastest if by_pole else dt_max
    h = plant.motion.dt
    if abs(duration / h - round(duration / h)) < 1e-9:
        # a whole number of steps per desired-motion interval: the grid times (where a desired
        # acceleration may jump, e.g. at a corner) are step boundaries, never inside a step
        dt = h / math.ceil(h / dt - 1e-9)
    else:
        dt = duration / max(1, math.ceil(duration / dt - 1e-9))
    return dt, ("pole" if by_pole else "dt_max")


@dataclass(frozen=True)
class StepChoice:
    """The RK4 step a closed-loop run takes and what set it (:func:`step_choice`).

    Attributes:
        dt: the step [s].
        steps: RK4 steps per run (duration / dt, rounded up).
        duration: the simulated time [s].
        fastest_pole: max |lambda| [1/s] of the closed loop's linearisation at 49 times
            along the motion (:func:`closed_loop_eigenvalues`).
        set_by: ``"pole"`` (dt = safety / fastest_pole, rounded down to divide the motion's
            grid step), ``"dt_max"`` (the pole allows more) or ``"dt"`` (a fixed step).
        safety: the bound on |lambda| dt [-]; dt_max: the largest automatic step [s].
        lever: what slows the fastest pole, in the controller's own settings (``kp`` for
            computed torque, ``R`` and ``Q`` for LQR and GHJB).
    """

    dt: float
    steps: int
    duration: float
    fastest_pole: float
    set_by: str
    safety: float
    dt_max: float
    lever: str = ""

    #: a loop is stiff when a pole set a step this many times finer than dt_max ...
    STIFF_RATIO = 10.0
    #: ... and a run takes at least this many steps (seconds of simulation each)
    STIFF_STEPS = 50_000

    @property
    def stiff(self) -> bool:
        """The fastest pole set a step more than :attr:`STIFF_RATIO` times finer than
        ``dt_max`` and a run takes :attr:`STIFF_STEPS` steps or more: high feedback gain on a
        light joint, usually."""
        return (self.set_by == "pole" and self.dt * self.STIFF_RATIO < self.dt_max
                and self.steps >= self.STIFF_STEPS)

    def stiff_message(self) -> str:
        """The warning of a stiff loop: what it costs and what usually slows the pole."""
        return (
            f"the closed loop is stiff: its fastest pole, {self.fastest_pole:.3g} 1/s, needs RK4 "
            f"steps of {self.dt:.3g} s, {self.dt_max / self.dt:.0f} times finer than dt_max = "
            f"{self.dt_max:g} s, so every simulation of the search takes {self.steps} steps; "
            "the usual cause is a high feedback gain on a light joint: "
            + (self.lever or "a larger [controller] R, smaller position weights in Q or, for "
               "the GHJB, a narrower domain")
            + " slows it (docs/scenario.md, \"Recipes: more robots\")"
        )

    def describe(self) -> str:
        """One line for ``dlcc check``."""
        head = f"RK4 step dt = {self.dt:.4g} s, {self.steps} steps per {self.duration:g} s run"
        product = f"|lambda| dt = {self.fastest_pole * self.dt:.3g}"
        if self.set_by == "pole":
            return (f"{head}, set by the fastest closed-loop pole {self.fastest_pole:.4g} 1/s "
                    f"({product} <= safety {self.safety:g})")
        why = (f"set by dt_max = {self.dt_max:g} s" if self.set_by == "dt_max"
               else "fixed by [dlcc] dt")
        return f"{head}, {why} (fastest closed-loop pole {self.fastest_pole:.4g} 1/s, {product})"


def step_choice(
    plant: ReducedModel, controller: Controller, options: SimulationOptions
) -> StepChoice:
    """The step :func:`simulate` takes for ``plant`` and ``controller`` under ``options``
    (``dt = "auto"``: :func:`stable_step`), with the fastest closed-loop pole and the bound
    that set it. Prepares the controller on the probe times (as :func:`stable_step` does)."""
    duration = plant.motion.duration if options.duration is None else options.duration
    fastest = _fastest_pole(plant, controller, duration)
    if options.dt == "auto":
        dt, by = _auto_step(plant, duration, fastest, options.dt_max, options.safety)
        if by == "pole":
            _check_pole_steps(controller, duration, dt, fastest, options.safety)
    else:
        dt, by = float(options.dt), "dt"
    steps = max(1, math.ceil(duration / dt - 1e-9))
    return StepChoice(
        dt, steps, duration, fastest, by, options.safety, options.dt_max, _levers(controller)[1]
    )


__all__ = [
    "SimulationResult",
    "StageGrid",
    "StageSamples",
    "StepChoice",
    "Violation",
    "closed_loop_eigenvalues",
    "simulate",
    "stable_step",
    "stage_grid",
    "step_choice",
]
