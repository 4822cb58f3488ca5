"""The plain closed loop, the package's reference the fast simulator (dlcc_pin.simulate) is
checked against: :func:`reference_simulate`, with the arguments of ``simulate``.

It is the simulator as it was before the fast loop (numpy per stage, ``ReducedModel.terms_from``
and ``Controller.command`` at every Runge-Kutta stage, no cached Pinocchio vectors): the same
equations (paper Eq. 14-15, 31-33) with nothing precomputed beyond the desired samples, so a
difference between the two shows a bug in the fast one's bookkeeping. It records the same
SimulationResult (without margins).

Integral action (a controller with ``integral``): the state is ``[q_nr, qdot_nr, z]`` with
``zdot = q_nr - q_nr,d`` (0 for a joint whose command is clipped under ``anti_windup =
"clamp"``); a settled start finds z(0) with scipy's root finder on the controller's own
``command`` (not the library's linear solve through the stage).
"""

from __future__ import annotations

import math

import numpy as np

from .constraints import FrameTask
from .controllers import Controller
from .errors import ShapeError, SimulationError
from .motor import MotorEnvelope
from .orientation import DEFAULT_ORIENTATION_TOLERANCE
from .reduced import ReducedModel
from .simulate import (
    SimulationResult,
    Violation,
    _torque_violation,
    stable_step,
)


def reference_simulate(
    plant: ReducedModel,
    controller: Controller,
    motors: MotorEnvelope,
    task: FrameTask,
    *,
    tolerance: float,
    orientation_tolerance: float = DEFAULT_ORIENTATION_TOLERANCE,
    dt: float | str = "auto",
    dt_max: float = 0.0025,
    safety: float = 2.0,
    duration: float | None = None,
    x0: np.ndarray | None = None,
    strict_torque: bool = False,
    stop_on_violation: bool = True,
    divergence_error: float = 1.0,
) -> SimulationResult:
    """The closed loop of :func:`dlcc_pin.simulate.simulate` (same arguments, no margins). The
    orientation error of a task with orientation rows is the length of the orientation rows of
    ``FrameTask.residual`` (log3(R R_d') there) at each step."""
    m = plant.m
    if motors.size != m:
        raise ShapeError("motor envelope", (m,), (motors.size,))
    if not tolerance > 0:
        raise SimulationError(f"tracking tolerance must be > 0 m, got {tolerance}")
    T_end = plant.motion.duration if duration is None else float(duration)
    if dt == "auto":
        dt = stable_step(plant, controller, T_end, dt_max=dt_max, safety=safety)
    dt = float(dt)
    if not dt > 0:
        raise SimulationError(f"time step must be > 0 s or 'auto', got {dt}")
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
    integral = controller.integral
    n = 2 * m
    x_d_nr = np.concatenate([q_d_all[:, idx_nr], qd_d_all[:, idx_nr]], axis=1)
    if integral is not None:
        x = np.concatenate([x, _settled(plant, controller, x, q_d_all, qd_d_all, qdd_d_all)])

    K = n_steps + 1
    rec_x = np.empty((K, len(x)))
    rec_tau = np.empty((K, m))
    rec_cmd = np.empty((K, m))
    rec_q = np.empty((K, robot.n))
    rec_v = np.empty((K, robot.n))
    rec_ee = np.empty((K, 3))
    rec_err = np.empty(K)
    rec_base = np.empty((K, len(plant.idx_r)))
    rot_slots = [i for i, a in enumerate(task.axes) if a.startswith("r")]
    rec_ang = np.zeros(K)
    sat_steps = 0
    violation: Violation | None = None
    last_saturated_joint: str | None = None

    def stage(j: int, xs: np.ndarray):
        """Derivative at half-grid index j; also returns command, applied torque and terms."""
        terms = plant.terms_from(xs[:n], q_d_all[j], qd_d_all[j], qdd_d_all[j])
        u = controller.command(j, xs, terms)
        tau = motors.clip(u, xs[m:n])
        acc = terms.acceleration(tau)
        out = [xs[m:n], acc]
        if integral is not None:
            e_q = xs[:m] - x_d_nr[j, :m]
            if integral.anti_windup == "clamp":
                e_q = np.where(u != tau, 0.0, e_q)
            out.append(e_q)
        return np.concatenate(out), u, tau, terms, acc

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
        if rot_slots:
            rec_ang[k] = np.linalg.norm(task.residual(robot, q, float(t))[rot_slots])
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
            elif rec_ang[k] > orientation_tolerance:
                violation = Violation(
                    "orientation", float(t), float(rec_ang[k]), orientation_tolerance,
                    last_saturated_joint,
                )
            elif strict_torque and np.any(clipped):
                violation = _torque_violation(motors, u, tau, x[m:n], float(t))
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
                violation = _torque_violation(motors, u_l, tau_l, x[m:n], float(half[j + 2]))
                if stop_on_violation:
                    k_done = k + 1
                    break

    sl = slice(0, k_done)
    t_rec = half[::2][sl]
    lo, hi = motors.limits(rec_x[sl, m:n])
    return SimulationResult(
        t=t_rec,
        x=rec_x[sl, :n],
        integral=rec_x[sl, n:] if integral is not None else None,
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
        orientation_error=rec_ang[sl] if rot_slots else None,
        orientation_tolerance_rad=orientation_tolerance if rot_slots else math.nan,
    )


def _settled(plant, controller, x, q_d_all, qd_d_all, qdd_d_all) -> np.ndarray:
    """z(0) of the integral action: zeros, or (settled) the root of ``command(0, [x, z]) =
    M_nn qddot_nr,d(0) + h_n`` found by scipy's hybrid root finder."""
    from scipy.optimize import fsolve

    m = plant.m
    if controller.integral.start == "zero":
        return np.zeros(m)
    terms = plant.terms_from(x, q_d_all[0], qd_d_all[0], qdd_d_all[0])
    need = terms.M_nn @ qdd_d_all[0][plant.idx_nr] + terms.h_n

    def residual(z):
        return controller.command(0, np.concatenate([x, z]), terms) - need

    z, _info, _ok, msg = fsolve(residual, np.zeros(m), full_output=True, xtol=1e-14)
    if np.max(np.abs(residual(z))) > 1e-9 * max(1.0, np.max(np.abs(need))):
        raise SimulationError(f"reference: the integral could not settle: {msg}")
    return z


def _desired_ee(robot, task: FrameTask, q_des: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World positions of the desired end-effector: forward kinematics of q_des, with the task
    rows set to the task's target (they agree to the desired motion's residual, < 1e-9 m)."""
    out = np.array([robot.frame_position(q, task.frame) for q in q_des])
    out[:, task.rows] = target
    return out


__all__ = ["reference_simulate"]
