"""Closed-loop simulation of the reduced model with motor saturation (paper Eq. 31-33).

The non-redundant state ``x = [q_nr, qdot_nr]`` is integrated with classical fourth-order
Runge-Kutta at a fixed step ``dt``; the redundant coordinates follow the desired motion (their
constraints). The controller is evaluated at every Runge-Kutta stage (a continuous-time feedback)
and its command is clipped to the DC-motor envelope at the stage's joint rates (Eq. 33).

At every step the run is checked against

* the tracking tolerance ``||X_d(t) - X(q(t))|| <= alpha`` on the task coordinates (Eq. 31);
* optionally (``strict_torque``) the commanded torque staying inside the envelope (Eq. 32).

``stop_on_violation`` ends the run at the first violation (what a payload search needs);
a non-finite state raises :class:`SimulationError` with the time and state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .constraints import FrameTask
from .controllers import Controller
from .errors import ParameterError, ShapeError, SimulationError
from .lqr import central_jacobian
from .motor import MotorEnvelope
from .reduced import ReducedModel


@dataclass(frozen=True)
class Violation:
    """The first constraint a run violates.

    Attributes:
        constraint: ``"tracking"`` (Eq. 31), ``"torque"`` (Eq. 32: strict mode, or a
            redundant or locked joint's motor overloaded, see :mod:`dlcc_pin.actuators`),
            ``"position"`` (a URDF position limit left), ``"diverged"``, or ``"design"`` (the
            controller could not be designed for this payload; no run, ``detail`` says why).
        time: when [s].
        value: tracking error [m] or torque [N m] at that time.
        limit: the tolerance [m] or torque limit [N m].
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
        unit = {"tracking": "m", "position": "rad or m"}.get(self.constraint, "N m")
        if self.detail:
            j += f" [{self.detail}]"
        return (
            f"{self.constraint}{j} at t = {self.time:.3f} s: {self.value:.4g} {unit} "
            f"vs limit {self.limit:.4g} {unit}"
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
        tracking_error: ||X_d - X|| over the task coordinates [m], (K,).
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

    @property
    def max_tracking_error(self) -> float:
        return float(np.max(self.tracking_error))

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
            **self._joint_arrays(),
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


def simulate(
    plant: ReducedModel,
    controller: Controller,
    motors: MotorEnvelope,
    task: FrameTask,
    *,
    tolerance: float,
    dt: float | str = "auto",
    dt_max: float = 0.0025,
    safety: float = 2.0,
    duration: float | None = None,
    x0: np.ndarray | None = None,
    strict_torque: bool = False,
    stop_on_violation: bool = True,
    divergence_error: float = 1.0,
) -> SimulationResult:
    """Simulate the closed loop along the plant's desired motion.

    Args:
        plant: reduced model of the robot with its payload.
        controller: the tracking controller (its design model may differ from the plant).
        motors: envelope of the m non-redundant joints (Eq. 32-33).
        task: the end-effector task (its rows define the error of Eq. 31).
        tolerance: alpha [m] of Eq. 31.
        dt: Runge-Kutta step [s], or ``"auto"``: the largest step <= ``dt_max`` with
            ``max |lambda| dt <= safety`` over the closed loop's linearisation along the motion
            (:func:`stable_step`; RK4 is stable up to |lambda| dt = 2.78 on the real axis).
        dt_max: largest step for ``"auto"`` [s].
        safety: bound on ``max |lambda| dt`` for ``"auto"``.
        duration: simulated time [s] (default: the desired motion's).
        x0: initial state (default: the desired state at t = 0).
        strict_torque: also count a command outside the envelope as a violation.
        stop_on_violation: stop at the first violation.
        divergence_error: a tracking error above this [m] stops the run even when
            ``stop_on_violation`` is False (the run is meaningless past it).
    """
    m = plant.m
    if motors.size != m:
        raise ShapeError("motor envelope", (m,), (motors.size,))
    if not tolerance > 0:
        raise ParameterError(f"must be > 0 m, got {tolerance}", "tolerance", tolerance)
    T_end = plant.motion.duration if duration is None else float(duration)
    if dt == "auto":
        dt = stable_step(plant, controller, T_end, dt_max=dt_max, safety=safety)
    dt = float(dt)
    if not dt > 0:
        raise ParameterError(f"time step must be > 0 s or 'auto', got {dt}", "dt", dt)
    n_steps = max(1, math.ceil(T_end / dt - 1e-9))
    dt = T_end / n_steps  # a whole number of steps that ends exactly at the end
    half = np.linspace(0.0, n_steps * dt, 2 * n_steps + 1)  # step and mid-step times
    # the last stage of a step samples the desired motion just before the step's end, so that a
    # jump of the desired acceleration at a grid time (a corner) is seen from the left there
    n_half = len(half)
    stage_times = np.concatenate([half, half[2::2] - 1e-10])
    q_d_all, qd_d_all, qdd_d_all = plant.motion.sample(stage_times)
    controller.prepare(stage_times, plant)
    idx_nr = plant.idx_nr
    robot = plant.robot
    rows = task.rows
    ee_des_all = task.target_batch(half[::2])[0]

    x = plant.desired_state(0.0)[0] if x0 is None else np.array(x0, dtype=float)
    if x.shape != (2 * m,):
        raise ShapeError("x0", (2 * m,), x.shape)

    K = n_steps + 1
    rec_x = np.empty((K, 2 * m))
    rec_tau = np.empty((K, m))
    rec_cmd = np.empty((K, m))
    rec_q = np.empty((K, robot.n))
    rec_v = np.empty((K, robot.n))
    rec_ee = np.empty((K, 3))
    rec_err = np.empty(K)
    rec_base = np.empty((K, len(plant.idx_r)))
    sat_steps = 0
    violation: Violation | None = None
    last_saturated_joint: str | None = None

    def stage(j: int, xs: np.ndarray):
        """Derivative at half-grid index j; also returns command, applied torque and terms."""
        terms = plant.terms_from(xs, q_d_all[j], qd_d_all[j], qdd_d_all[j])
        u = controller.command(j, xs, terms)
        tau = motors.clip(u, xs[m:])
        acc = terms.acceleration(tau)
        return np.concatenate([xs[m:], acc]), u, tau, terms, acc

    k_done = 0
    for k in range(K):
        j = 2 * k
        t = half[j]
        if not np.all(np.isfinite(x)):
            raise SimulationError(
                f"non-finite state at t = {t:.4f} s: x = {x}", t=float(t), state=x.copy()
            )
        k1, u, tau, terms, acc = stage(j, x)
        q, qd = terms.q, terms.qdot
        ee = robot.frame_position(q, task.frame)
        err = float(np.linalg.norm(ee[rows] - ee_des_all[k]))
        rec_x[k], rec_cmd[k], rec_tau[k] = x, u, tau
        rec_q[k], rec_v[k], rec_ee[k], rec_err[k] = q, qd, ee, err
        rec_base[k] = terms.base_forces(acc)
        clipped = np.abs(u - tau) > 1e-12
        if np.any(clipped):
            sat_steps += 1
            last_saturated_joint = motors.names[int(np.argmax(np.abs(u - tau)))]
        k_done = k + 1
        if violation is None:
            if err > tolerance:
                violation = Violation(
                    "tracking", float(t), err, float(tolerance), last_saturated_joint
                )
            elif strict_torque and np.any(clipped):
                violation = _torque_violation(motors, u, tau, x[m:], float(t))
        if violation is not None and stop_on_violation:
            break
        if err > divergence_error:
            violation = violation or Violation("diverged", float(t), err, divergence_error)
            break
        if k == K - 1:
            break
        k2 = stage(j + 1, x + 0.5 * dt * k1)[0]
        k3 = stage(j + 1, x + 0.5 * dt * k2)[0]
        k4 = stage(n_half + k, x + dt * k3)[0]
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if strict_torque and violation is None and np.all(np.isfinite(x)):
            # the command just before t_k+1 too: where the desired acceleration jumps at a grid
            # time (a corner), the left-hand limit is the one that can leave the envelope
            _, u_l, tau_l, _, _ = stage(n_half + k, x)
            if np.any(np.abs(u_l - tau_l) > 1e-12):
                violation = _torque_violation(motors, u_l, tau_l, x[m:], float(half[j + 2]))
                if stop_on_violation:
                    k_done = k + 1
                    break

    sl = slice(0, k_done)
    t_rec = half[::2][sl]
    lo, hi = motors.limits(rec_x[sl, m:])
    return SimulationResult(
        t=t_rec,
        x=rec_x[sl],
        q=rec_q[sl],
        v=rec_v[sl],
        q_des=q_d_all[:n_half:2][sl],
        v_des=qd_d_all[:n_half:2][sl],
        tau=rec_tau[sl],
        tau_cmd=rec_cmd[sl],
        tau_min=lo,
        tau_max=hi,
        ee=rec_ee[sl],
        ee_des=_desired_ee(robot, task, q_d_all[:n_half:2][sl], ee_des_all[sl]),
        tracking_error=rec_err[sl],
        base_forces=rec_base[sl],
        payload_kg=robot.payload_mass,
        feasible=violation is None,
        violation=violation,
        completed=k_done == K,
        saturated=sat_steps / max(k_done, 1),
        controller=controller.describe(),
        coordinate_names=robot.coordinate_names,
        joint_names=tuple(robot.coordinate_names[i] for i in idx_nr),
        tolerance_m=float(tolerance),
    )


def _torque_violation(
    motors: MotorEnvelope, u: np.ndarray, tau: np.ndarray, qdot: np.ndarray, t: float
) -> Violation:
    """The strict-torque violation of a clipped command: the joint clipped most, its command and
    the limit it crossed [N m] at time t [s]."""
    i = int(np.argmax(np.abs(u - tau)))
    lo, hi = motors.limits(qdot)
    lim = hi[i] if u[i] > hi[i] else lo[i]
    return Violation("torque", t, float(u[i]), float(lim), motors.names[i])


def closed_loop_eigenvalues(plant: ReducedModel, controller: Controller, times) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian d(xdot)/dx at the desired state, without
    torque saturation, at each of ``times`` [s]: array (len(times), 2m) [1/s].

    The controller is prepared on ``times`` (call :meth:`Controller.prepare` again before a
    simulation). Central differences with the package's one step rule
    (:func:`~dlcc_pin.lqr.central_jacobian`: 6e-6 rad, m, rad/s or m/s per state).
    """
    times = np.asarray(times, dtype=float)
    controller.prepare(times, plant)
    q_d, qd_d, qdd_d = plant.motion.sample(times)
    x_d = plant.desired_state(times)[0]
    m = plant.m
    out = np.empty((len(times), 2 * m), dtype=complex)
    for j in range(len(times)):

        def rhs(X, j=j):
            rows = []
            for x in X:
                terms = plant.terms_from(x, q_d[j], qd_d[j], qdd_d[j])
                u = controller.command(j, x, terms)
                rows.append(np.concatenate([x[m:], terms.acceleration(u)]))
            return np.array(rows)

        out[j] = np.linalg.eigvals(central_jacobian(rhs, x_d[j]))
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
    lam = closed_loop_eigenvalues(plant, controller, np.linspace(0.0, duration, probes))
    fastest = float(np.max(np.abs(lam)))
    dt = dt_max if fastest * dt_max <= safety else safety / fastest
    h = plant.motion.dt
    if abs(duration / h - round(duration / h)) < 1e-9:
        # a whole number of steps per desired-motion interval: the grid times (where a desired
        # acceleration may jump, e.g. at a corner) are step boundaries, never inside a step
        return h / math.ceil(h / dt - 1e-9)
    n = max(1, math.ceil(duration / dt - 1e-9))
    return duration / n


def _desired_ee(robot, task: FrameTask, q_des: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World positions of the desired end-effector: forward kinematics of q_des, with the task
    rows set to the task's target (they agree to the desired motion's residual, < 1e-9 m)."""
    out = np.array([robot.frame_position(q, task.frame) for q in q_des])
    out[:, task.rows] = target
    return out


__all__ = ["SimulationResult", "Violation", "simulate"]
