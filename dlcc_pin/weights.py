"""Scaled default weights Q and R of the LQR and GHJB designs (Bryson's rule), and a cap on
the closed loop's fastest pole.

A scenario without ``[controller] Q`` / ``R`` gets weights from its own numbers, so that the
same defaults mean the same design on a Puma and on a hobby arm (a fixed ``R = 1e-4`` on a
0.3 N m wrist is not the design it is on a 150 N m shoulder):

* **position errors**: ``Q_qi = 1 / e_i^2`` with ``e_i`` the tracking tolerance mapped to joint
  i, ``alpha / max_t |J_p,i(t)|`` (``J_p,i`` the task frame's position Jacobian column of the
  joint along the desired motion, m per rad or per m) and, with orientation rows, at most
  ``beta / max_t |J_w,i(t)|``; capped at :data:`MAX_POSITION_SCALE` (a joint that barely moves
  the task frame);
* **rate errors**: ``Q_vi = 1 / w_i^2`` with ``w_i`` the joint's no-load speed [rad/s or m/s];
* **inputs**: ``R_i = 1 / tau_i^2`` with ``tau_i`` the motor's torque at rest, min(stall, peak)
  [N m or N];
* the integral states (integral action) weigh ``Q_qi / T_i^2``
  (:meth:`~dlcc_pin.controllers.IntegralAction.weights`).

Bryson's rule makes each term of the cost 1 at its largest acceptable value. For a decoupled
joint of inertia M the LQR then has the natural frequency ``sqrt(tau_i / (M e_i))``: stiff where
the motor is strong against a light link. :func:`cap_fastest_pole` raises R (softer, lower
gains) until the linearised closed loop's fastest pole is at most a cap tied to the RK4 step
budget (:func:`pole_cap`), so that no default design makes a stiff loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

#: Largest position scale e_i [rad or m]: the default Galerkin box's position half-width.
MAX_POSITION_SCALE = 0.05
#: Desired-motion samples over which the Jacobian columns are taken.
JACOBIAN_SAMPLES = 16
#: Steps per run that :func:`pole_cap` budgets (a run of T seconds at dt >= T / this).
STEP_BUDGET = 20_000
#: Fraction of RK4's stability bound the capped pole keeps [-] (the nonlinear loop's poles
#: along the motion differ from the linearisation at t = 0).
POLE_CAP_MARGIN = 0.5


@dataclass(frozen=True)
class ScaledWeights:
    """The weights of a design and where they came from.

    Attributes:
        Q: (2m, 2m) weight on [e_q, e_v]; R: (m, m) weight on the input.
        position_scale, rate_scale, torque_scale: the e_i [rad or m], w_i [rad/s or m/s] and
            tau_i [N m or N] of Bryson's rule, (m,) each.
        source: ``"scaled"`` (Bryson's rule) or ``"scenario"`` (the values given).
        softened: the factor R was multiplied by to meet the pole cap (1: not needed).
        fastest_pole: the largest |eigenvalue| of the linearised closed loop at t = 0 with
            these weights [1/s]; pole_cap: the cap it was held to [1/s] (inf: none).
    """

    Q: np.ndarray
    R: np.ndarray
    position_scale: np.ndarray
    rate_scale: np.ndarray
    torque_scale: np.ndarray
    source: str = "scaled"
    softened: float = 1.0
    fastest_pole: float = math.nan
    pole_cap: float = math.inf

    def describe(self) -> dict:
        return {
            "source": self.source,
            "Q_diagonal": np.diag(self.Q).tolist(),
            "R_diagonal": np.diag(self.R).tolist(),
            "position_scale": self.position_scale.tolist(),
            "rate_scale": self.rate_scale.tolist(),
            "torque_scale": self.torque_scale.tolist(),
            "softened": self.softened,
            "fastest_pole_per_s": self.fastest_pole,
            "pole_cap_per_s": self.pole_cap,
        }

    def summary(self) -> str:
        """One line for ``dlcc check``."""
        soft = (f", R raised x{self.softened:.3g} to hold the fastest pole at "
                f"{self.fastest_pole:.4g} <= {self.pole_cap:.4g} 1/s" if self.softened > 1.0
                else f", fastest pole {self.fastest_pole:.4g} 1/s (cap {self.pole_cap:.4g})")
        return (
            "weights scaled by Bryson's rule: position errors within "
            f"{_fmt(self.position_scale)} rad or m (the tolerance at each joint), rates within "
            f"{_fmt(self.rate_scale)} rad/s or m/s (no-load speeds), inputs within "
            f"{_fmt(self.torque_scale)} N m or N (torques at rest){soft}"
        )


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"


def task_scales(empty, task, tolerance: float, orientation_tolerance: float | None) -> np.ndarray:
    """e_i [rad or m] per non-redundant joint: the tolerance alpha (and, with orientation rows,
    beta) over the largest norm of the joint's task Jacobian column along the desired motion,
    at most :data:`MAX_POSITION_SCALE`."""
    robot = empty.robot
    motion = empty.motion
    t = np.linspace(motion.t[0], motion.t[-1], JACOBIAN_SAMPLES)
    q = motion.sample(t)[0]
    frame = getattr(task, "frame", None)
    rows = list(getattr(task, "rows", range(3)))  # the task's position rows (x, y, z: 0-2)
    rot = list(getattr(task, "rot_rows", ()))  # its orientation rows (0-2 of the angular part)
    nr = list(empty.idx_nr)
    jp = np.zeros(len(nr))
    jw = np.zeros(len(nr))
    for qk in q:
        J = robot.frame_jacobian6(qk, frame)[:, nr]  # (6, m): linear rows first
        if rows:
            jp = np.maximum(jp, np.linalg.norm(J[rows], axis=0))
        if rot:
            jw = np.maximum(jw, np.linalg.norm(J[[3 + r for r in rot]], axis=0))
    scale = np.full(len(nr), MAX_POSITION_SCALE)
    with np.errstate(divide="ignore"):
        if rows:
            scale = np.minimum(scale, np.where(jp > 0, tolerance / jp, np.inf))
        if rot and orientation_tolerance is not None:
            scale = np.minimum(scale, np.where(jw > 0, orientation_tolerance / jw, np.inf))
    return scale


def bryson_weights(empty, task, motors, tolerance: float,
                   orientation_tolerance: float | None = None) -> ScaledWeights:
    """Q and R of Bryson's rule (module docstring) for the empty robot's reduced model
    ``empty``, its frame ``task``, its motors (:class:`~dlcc_pin.motor.MotorEnvelope`) and the
    tolerances [m, rad]."""
    e = task_scales(empty, task, tolerance, orientation_tolerance)
    w = np.asarray(motors.no_load_speed, dtype=float)
    tau = np.minimum(np.asarray(motors.stall_torque, dtype=float),
                     np.asarray(motors.peak_torque, dtype=float))
    Q = np.diag(np.concatenate([1.0 / e**2, 1.0 / w**2]))
    R = np.diag(1.0 / tau**2)
    return ScaledWeights(Q, R, e, w, tau)


def pole_cap(duration: float, dt_max: float, safety: float) -> float:
    """The fastest pole [1/s] a default design may have: RK4 stays stable up to
    ``|lambda| dt = safety``; at most :data:`STEP_BUDGET` steps a run and a step at least
    ``dt_max / 10`` (what :class:`~dlcc_pin.simulate.StepChoice` calls stiff), with
    :data:`POLE_CAP_MARGIN` of it kept."""
    dt = max(dt_max / 10.0, duration / STEP_BUDGET)
    return POLE_CAP_MARGIN * safety / dt


def fastest_pole(empty, Q: np.ndarray, R: np.ndarray, integral=None) -> float:
    """Largest |eigenvalue| [1/s] of the LQR closed loop of the error dynamics linearised at
    t = 0 (augmented with the integral states when ``integral`` is given); inf when the
    Riccati equation is too ill-conditioned at this R but solvable at a larger one (a loop so
    stiff that its solve fails), and the error when it is not solvable at all."""
    from .controllers import augment_linear, linearize_error_dynamics
    from .errors import NotStabilizingError
    from .lqr import lqr_gain

    A, B = linearize_error_dynamics(empty, float(empty.motion.t[0]))
    Qd = Q
    if integral is not None:
        A, B = augment_linear(A, B)
        Qd = integral.weights(Q, empty.m)
    try:
        K, _ = lqr_gain(A, B, Qd, R)
    except NotStabilizingError:
        lqr_gain(A, B, Qd, R * 1e6)  # raises when no R helps (the pair not stabilisable)
        return math.inf  # ill-conditioned at this R, solvable at a larger one: too stiff
    return float(np.abs(np.linalg.eigvals(A - B @ K)).max())


def cap_fastest_pole(weights: ScaledWeights, empty, cap: float, integral=None,
                     max_rounds: int = 12) -> ScaledWeights:
    """``weights`` with R raised (times ``(pole / cap)^2`` a round, the LQR poles of a double
    integrator scale as R^(-1/4)) until the fastest pole is at most ``cap`` [1/s]."""
    R, factor = weights.R, 1.0
    pole = fastest_pole(empty, weights.Q, R, integral)
    for _ in range(max_rounds):
        if pole <= cap:
            break
        step = 1e4 if math.isinf(pole) else (pole / cap) ** 2
        R, factor = R * step, factor * step
        pole = fastest_pole(empty, weights.Q, R, integral)
    return replace(weights, R=R, softened=factor, fastest_pole=pole, pole_cap=cap)


__all__ = [
    "MAX_POSITION_SCALE",
    "ScaledWeights",
    "bryson_weights",
    "cap_fastest_pole",
    "fastest_pole",
    "pole_cap",
    "task_scales",
]
