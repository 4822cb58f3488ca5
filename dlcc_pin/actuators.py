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
recorded apart; they are limited only when the base's drive is given (:class:`BaseDrive`,
scenario table ``[base_drive]``), else the base is assumed strong enough:

* a **differential drive** (paper Eq. 4/36): the world-frame force (Fx, Fy) at F and the moment
  Mz about F on theta0 are carried by the two wheels' forward forces f_l, f_r at
  G -+ (b/2) n (G the axle midpoint, L0 behind F: r_G - r_F = -L0 h, heading
  h = (cos th, sin th), lateral n = (-sin th, cos th), track width b) and the no-slip reaction
  F_lat along n at G: ``f_l + f_r = F = Fx cos th + Fy sin th``,
  ``F_lat = -Fx sin th + Fy cos th`` and, the moment about F,
  ``(b/2)(f_r - f_l) - L0 F_lat = Mz`` (:func:`wheel_forces`). Wheel torques ``radius * f``
  at the wheel, wheel speeds ``(v_G -+ (b/2) thetadot) / radius`` with v_G = v_F . h
  (:func:`wheel_speeds`), each checked against its motor's envelope through its gear;
* a **rail** (prismatic base): the force on x_f against the drive's force limit, or its
  force-speed line.

An overload of the drive is an overload like a joint's (violation ``"torque"``, the wheel or
``rail_drive`` named). A simulated motion that leaves a joint's URDF position limits is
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


#: the wheels of a differential drive, in the order of the recorded columns
WHEELS = ("wheel_left", "wheel_right")
#: the name of a rail's drive (the force on x_f)
RAIL_DRIVE = "rail_drive"
_DRIVE_COORDINATES = {"differential_drive": ("x_f", "y_f", "theta0"), "rail": ("x_f",)}


def wheel_forces(theta, Fx, Fy, Mz, L0: float, track_width: float):
    """The base's generalized forces split on a differential drive (module docstring).

    Args:
        theta: heading theta0 [rad]; Fx, Fy: world-frame force on x_f, y_f [N]; Mz: moment on
            theta0 about F [N m] (all broadcast).
        L0: axle midpoint G behind F along the heading [m]; track_width: wheel distance [m].

    Returns:
        (f_left, f_right, F_lat): the wheels' forward forces at the ground [N] and the no-slip
        reaction along the lateral axis n = (-sin th, cos th) at G [N].
    """
    c, s = np.cos(theta), np.sin(theta)
    forward = Fx * c + Fy * s
    lateral = -Fx * s + Fy * c
    diff = (Mz + L0 * lateral) / (0.5 * track_width)  # f_r - f_l
    return 0.5 * (forward - diff), 0.5 * (forward + diff), lateral


def wheel_speeds(theta, xdot, ydot, thetadot, track_width: float, radius: float):
    """(omega_left, omega_right) [rad/s]: the wheels' spin rates from the base's world-frame
    rates (x_f, y_f [m/s], theta0 [rad/s]); G moves forward at v_F . h (it differs from F's
    velocity only along n)."""
    v = xdot * np.cos(theta) + ydot * np.sin(theta)
    half = 0.5 * track_width * thetadot
    return (v - half) / radius, (v + half) / radius


@dataclass(frozen=True)
class ForceLimit:
    """A constant limit |F| <= ``limit`` at any speed (a rail's drive given by its force limit
    alone); the attributes the checks read from a :class:`~dlcc_pin.motor.MotorEnvelope`."""

    limit: float
    names: tuple[str, ...] = (RAIL_DRIVE,)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.limit) and self.limit > 0):
            raise ModelError(f"a drive's force limit must be finite and > 0 N, got {self.limit}")

    @property
    def stall_torque(self) -> np.ndarray:
        return np.array([float(self.limit)])

    @property
    def peak_torque(self) -> np.ndarray:
        return self.stall_torque

    @property
    def no_load_speed(self) -> np.ndarray:
        return np.array([math.inf])

    @property
    def size(self) -> int:
        return 1

    @property
    def slope(self) -> np.ndarray:
        return np.zeros(1)

    @property
    def rest_torque(self) -> np.ndarray:
        return self.stall_torque

    @property
    def has_peak(self) -> bool:
        return True

    def scaled(self, fraction) -> ForceLimit:
        """The limit times ``fraction`` in (0, 1] (as :meth:`MotorEnvelope.scaled`)."""
        f = float(np.asarray(fraction, dtype=float).reshape(-1)[0])
        if not 0.0 < f <= 1.0:
            raise ModelError(f"torque fraction must be in (0, 1], got {f}")
        return ForceLimit(self.limit * f, self.names)

    def limits(self, qdot) -> tuple[np.ndarray, np.ndarray]:
        shape = np.shape(qdot)
        return np.full(shape, -float(self.limit)), np.full(shape, float(self.limit))


@dataclass(frozen=True)
class BaseDrive:
    """The base's own drive (module docstring): a differential drive's two wheel motors, or a
    rail's force limit. Build with :meth:`differential` or :meth:`rail`.

    Attributes:
        kind: ``"differential_drive"`` or ``"rail"``.
        envelope: at the wheels (N m, rad/s; names :data:`WHEELS`) or the rail (N, m/s; name
            :data:`RAIL_DRIVE`).
        wheel_radius, track_width [m], L0 [m] (G behind F): a differential drive's geometry.
        motors: per wheel the motor-side (stall torque [N m], no-load speed [rad/s], gear
            ratio, peak torque [N m] or None) (for messages).
    """

    kind: str
    envelope: MotorEnvelope | ForceLimit
    wheel_radius: float = math.nan
    track_width: float = math.nan
    L0: float = 0.0
    motors: tuple = ()

    @classmethod
    def differential(cls, wheel_radius: float, track_width: float, L0: float,
                     motors: Mapping[str, Sequence]) -> BaseDrive:
        """A differential drive: ``motors`` maps each of :data:`WHEELS` to its motor-side
        (stall torque [N m], no-load speed [rad/s], gear ratio, peak torque [N m] or None);
        the envelope at the wheel is ``N tau_s``, ``omega_nl / N``, ``N tau_p``."""
        for label, value in (("wheel_radius", wheel_radius), ("track_width", track_width)):
            if not (math.isfinite(value) and value > 0):
                raise ModelError(f"base drive: {label} must be finite and > 0 m, got {value}")
        if not math.isfinite(L0):
            raise ModelError(f"base drive: L0 must be finite, got {L0}")
        missing = [w for w in WHEELS if w not in motors]
        if missing:
            raise ModelError(f"base drive: no motor data for {', '.join(missing)}")
        data = tuple((w, *(None if v is None else float(v) for v in motors[w])) for w in WHEELS)
        for w, stall, speed, gear, peak in data:
            for label, v in (("stall_torque", stall), ("no_load_speed", speed),
                             ("gear_ratio", gear), ("peak_torque", peak)):
                optional = label == "peak_torque"
                if not ((v is None and optional) or (v is not None and math.isfinite(v)
                                                      and v > 0)):
                    raise ModelError(f"base drive: {w} {label} must be finite and > 0, got {v}")
        gear = np.array([d[3] for d in data])
        peak = np.array([math.inf if d[4] is None else d[4] for d in data]) * gear
        env = MotorEnvelope(np.array([d[1] for d in data]) * gear,
                            np.array([d[2] for d in data]) / gear, WHEELS, peak)
        return cls("differential_drive", env, float(wheel_radius), float(track_width),
                   float(L0), data)

    @classmethod
    def rail(cls, force_limit: float | None = None, stall_force: float | None = None,
             no_load_speed: float | None = None) -> BaseDrive:
        """A rail's drive: ``force_limit`` [N] alone (|F| <= it at any speed), or the
        force-speed line ``stall_force`` [N], ``no_load_speed`` [m/s] (paper Eq. 32 for a
        force), capped at ``force_limit`` when given too."""
        if (stall_force is None) != (no_load_speed is None):
            raise ModelError("base drive: give both stall_force and no_load_speed, or neither")
        if stall_force is None:
            if force_limit is None:
                raise ModelError("base drive: give force_limit or stall_force and no_load_speed")
            return cls("rail", ForceLimit(float(force_limit)))
        peak = None if force_limit is None else np.array([float(force_limit)])
        return cls("rail", MotorEnvelope(np.array([float(stall_force)]),
                                         np.array([float(no_load_speed)]), (RAIL_DRIVE,), peak))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.envelope.names)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The base coordinates whose forces it carries."""
        return _DRIVE_COORDINATES[self.kind]

    def loads(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray):
        """``(tau, rate, lateral)`` from the base coordinates' values ``q``, rates ``v`` and
        generalized forces ``forces`` (K, len(coordinates), in that order): the drive's torques
        [N m at the wheels, N at the rail] and speeds [rad/s, m/s], (K, n), and the no-slip
        reaction [N] (K,) (None for a rail)."""
        q, v, U = (np.asarray(a, dtype=float) for a in (q, v, forces))
        if self.kind == "rail":
            return U[:, :1].copy(), v[:, :1].copy(), None
        th = q[:, 2]
        f_l, f_r, lateral = wheel_forces(th, U[:, 0], U[:, 1], U[:, 2], self.L0,
                                         self.track_width)
        w_l, w_r = wheel_speeds(th, v[:, 0], v[:, 1], v[:, 2], self.track_width,
                                self.wheel_radius)
        tau = self.wheel_radius * np.column_stack([f_l, f_r])
        return tau, np.column_stack([w_l, w_r]), lateral

    def describe(self) -> list[str]:
        """One line per wheel (or the rail) for ``dlcc check``."""
        env = self.envelope
        if self.kind == "rail":
            if isinstance(env, ForceLimit):
                return [f"base drive {RAIL_DRIVE}: force limit {env.limit:g} N at any speed"]
            peak = float(env.peak_torque[0])
            cap = f", capped at {peak:g} N" if math.isfinite(peak) else ""
            return [f"base drive {RAIL_DRIVE}: stall {env.stall_torque[0]:g} N, no-load "
                    f"{env.no_load_speed[0]:g} m/s{cap}"]
        lines = []
        for i, (w, stall, speed, gear, peak) in enumerate(self.motors):
            cap = "" if peak is None else f", peak {env.peak_torque[i]:g} N m"
            lines.append(
                f"base drive {w}: radius {self.wheel_radius:g} m, track {self.track_width:g} m, "
                f"L0 {self.L0:g} m; at the wheel stall {env.stall_torque[i]:g} N m, no-load "
                f"{env.no_load_speed[i]:g} rad/s{cap} (motor {stall:g} N m, {speed:g} rad/s, "
                f"gear {gear:g})"
            )
        return lines


def _envelope(robot, names, motors: Mapping[str, tuple[float, float]], gear_ratio, role):
    if not names:
        return None
    stall, speed, peak = [], [], []
    eff, vel = robot.effort_limits(), robot.velocity_limits()
    full = getattr(robot, "full_model", None)
    for n in names:
        if n in motors:
            s, w = motors[n]
            p = math.inf  # [stall, no_load] given: Eq. 32 as given
        elif n in robot.coordinate_names:
            i = robot.index(n)
            s, w = eff[i] * gear_ratio, vel[i] / gear_ratio
            p = s  # the URDF effort is a maximum
        else:  # a locked joint: its limits are in the full model
            jm = full.joints[full.getJointId(n)]
            s = full.effortLimit[jm.idx_v] * gear_ratio
            w = full.velocityLimit[jm.idx_v] / gear_ratio
            p = s
        if not (math.isfinite(s) and s > 0 and math.isfinite(w) and w > 0):
            raise ModelError(
                f"{role} joint {n!r} has no usable motor data (effort {s}, velocity {w}): give "
                "its stall torque and no-load speed in [motors], or declare it unactuated"
            )
        stall.append(s)
        speed.append(w)
        peak.append(p)
    return MotorEnvelope(np.array(stall), np.array(speed), tuple(names), np.array(peak))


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
        base_drive: the base's own drive (:class:`BaseDrive`), checked at every step; None:
            the base is assumed strong enough.
        base_kind: the robot's base kind when its root joint has base coordinates ("planar",
            "prismatic"), else "" (for :meth:`describe`).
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
    base_drive: BaseDrive | None = None
    base_kind: str = ""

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
        base_drive: BaseDrive | None = None,
    ) -> JointMotors:
        """The motors of ``robot``'s redundant coordinates ``redundant`` (those that are
        joints) and of its locked joints.

        Args:
            motors: joint name -> (stall torque [N m], no-load speed [rad/s]) at the joint,
                overriding the URDF's effort and velocity.
            unactuated: joints with no actuator (passive, free wheels): recorded, not checked.
            gear_ratio: applied to URDF data as for the controlled joints.
            base_drive: the base's drive (:class:`BaseDrive`; its kind must match the base and
                the base coordinates must be redundant), or None.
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
        _check_drive(robot, base_drive, red)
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
            base_drive=base_drive,
            base_kind=robot.base.kind if base else "",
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
        if self.base_drive is not None:
            lines.extend(self.base_drive.describe())
        elif self.base_kind:
            keys = ("force_limit [N] (or stall_force and no_load_speed)"
                    if self.base_kind == "prismatic" else
                    "wheel_radius, track_width and the wheel motors' stall_torque, "
                    "no_load_speed, gear_ratio")
            lines.append("base drive: not given, the base is assumed strong enough (give "
                         f"[base_drive] {keys} to check it): not checked")
        return lines


def _check_drive(robot, drive: BaseDrive | None, redundant) -> None:
    """A base drive fits the robot's base, and its coordinates' forces are recorded (they are
    redundant coordinates, not commanded by the controller)."""
    if drive is None:
        return
    need = {"differential_drive": "planar", "rail": "prismatic"}[drive.kind]
    if robot.base.kind != need or base_coordinates(robot) != drive.coordinates:
        what = "a differential drive" if drive.kind == "differential_drive" else "a rail drive"
        raise ModelError(f"base drive: {what} needs a {need} base, the robot's is "
                         f"{robot.base.kind!r}")
    missing = [c for c in drive.coordinates if c not in redundant]
    if missing:
        raise ModelError(
            f"base drive: the base coordinate(s) {', '.join(missing)} are commanded by the "
            "controller ([task] joints), so their forces are not the drive's to check; the "
            "drive is checked when the base coordinates are redundant"
        )


def prismatic_joints(robot, names) -> tuple[str, ...]:
    """The prismatic joints among ``names`` (their motors are in N and m/s)."""
    model = robot.full_model if robot.full_model is not None else robot.model
    out = []
    for n in names:
        if n == RAIL_DRIVE:  # a rail's drive: a force [N] at a speed [m/s]
            out.append(n)
        elif model.existJointName(n):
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
    drive: tuple[np.ndarray, np.ndarray] | None = None,
) -> Overload | None:
    """The earliest overload of a recorded run (module docstring), or None.

    Args:
        t: times [s] (K,); q, qdot: full paper coordinates and rates (K, n_s).
        U_r: forces/torques on the redundant coordinates (K, n_r); tau_locked: holding torques
            of the locked joints (K, n_locked).
        idx_r: indices of the redundant coordinates in q.
        drive: the base drive's torques and speeds (:meth:`BaseDrive.loads`), (K, n) each,
            checked against ``jm.base_drive``'s envelope (None: not checked).
    """
    over, _ = _scan_run(jm, robot, t, q, qdot, U_r, tau_locked, idx_r, drive)
    return over


def _scan_run(jm, robot, t, q, qdot, U_r, tau_locked, idx_r, drive=None):
    """:func:`first_overload` and the margins: per kind ("joint_motors", "base_drive",
    "position") the
    largest ``1 + excess / scale`` over the run (1 exactly at a limit, < 1 inside), with the
    excess beyond the envelope over the stall torque, beyond a position limit over the range.
    The position margin is only given once a limit is left (> 1): inside, how close the joints
    come to their limits does not grow with the payload, and the DLCC search's root finding
    would extrapolate a flat margin to infinity."""
    found: list[Overload] = []
    margins: dict[str, float] = {}
    tol = 1e-9

    def scan(env, tau, rate, role, key="joint_motors"):
        lo, hi = env.limits(rate)
        if tau.size:
            excess = np.maximum(tau - hi, lo - tau) / env.stall_torque
            margins[key] = max(margins.get(key, -np.inf), 1.0 + float(np.max(excess)))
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
    if jm.base_drive is not None and drive is not None:
        bd = jm.base_drive
        role = ("differential-drive wheel torque carrying the base forces (no-slip reaction "
                "apart)" if bd.kind == "differential_drive" else "rail drive force on x_f")
        scan(bd.envelope, np.asarray(drive[0]), np.asarray(drive[1]), role, "base_drive")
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
    """For the open-loop bound: per checked group (redundant, locked, base drive),
    ``(envelope, tau0, tau1, rate)`` along the desired motion at times ``t`` [s]: the torques of
    the empty robot and per kg of payload (inverse dynamics is affine in a point payload, and
    the drive's torques are linear in the base forces at a given configuration), (len(t), n),
    and the joints' rates (the locked ones: 0; the wheels' or the rail's speeds)."""
    q, qd, qdd = empty.motion.sample(np.asarray(t, dtype=float))
    robots = (empty.robot.with_payload(0.0), empty.robot.with_payload(1.0))
    out = []
    full = None
    if jm.redundant is not None or jm.base_drive is not None:
        full = [np.array([r.rnea(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
                for r in robots]
        if empty.friction is not None:  # the prescribed joints' friction, every payload
            tau_f = empty.friction.torque(qd)
            full = [f + tau_f for f in full]
    if jm.redundant is not None:
        idx = np.asarray(empty.idx_r)[list(jm.redundant_columns)]
        tau = [f[:, idx] for f in full]
        out.append((jm.redundant, tau[0], tau[1] - tau[0], qd[:, idx]))
    if jm.locked is not None:
        cols = list(jm.locked_columns)
        tau = [r.locked_torques(q, qd, qdd)[:, cols] for r in robots]
        out.append((jm.locked, tau[0], tau[1] - tau[0], np.zeros_like(tau[0])))
    if jm.base_drive is not None:
        bd = jm.base_drive
        ib = [empty.robot.index(c) for c in bd.coordinates]
        loads = [bd.loads(q[:, ib], qd[:, ib], f[:, ib]) for f in full]
        out.append((bd.envelope, loads[0][0], loads[1][0] - loads[0][0], loads[0][1]))
    return out


def check_run(jm: JointMotors, plant, run):
    """A run with its redundant and locked joints' torques recorded and checked, and their
    margins (``"joint_motors"``, ``"position"``: 1 at a limit) added to ``run.margins`` for the
    DLCC search's root finding.

    The forces on the redundant coordinates (``run.base_forces`` as the loop records them, all
    of U_r) are split into ``base_forces`` (the root base joint's coordinates) and
    ``redundant_joint_torques``; the locked joints' holding torques are computed from the full
    model with the run's actual accelerations (:func:`run_accelerations`); then
    :func:`first_overload`. An overload earlier than the run's own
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
        locked = robot.locked_torques(run.q, run.v, run_accelerations(plant, run))
    drive = _drive_loads(jm, plant, run.q, run.v, U_r)
    over, margins = _scan_run(jm, robot, run.t, run.q, run.v, U_r, locked, plant.idx_r,
                              None if drive is None else drive[:2])
    violation = run.violation
    if over is not None and (violation is None or over.time < violation.time):
        violation = Violation(over.constraint, over.time, over.value, over.limit, over.joint,
                              over.detail)
    base_cols, joint_cols = list(jm.base_columns), list(jm.joint_columns)
    checked = replace(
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
    if drive is None:
        return checked
    return with_base_drive(checked, drive_arrays(jm.base_drive, *drive))


def _drive_loads(jm: JointMotors, plant, q, v, U_r):
    """The base drive's ``(tau, rate, lateral)`` along a run (:meth:`BaseDrive.loads`), or
    None without a drive."""
    bd = jm.base_drive
    if bd is None:
        return None
    robot = plant.robot
    cols = [list(plant.redundant).index(c) for c in bd.coordinates]
    iq = [robot.index(c) for c in bd.coordinates]
    return bd.loads(np.asarray(q)[:, iq], np.asarray(v)[:, iq], np.asarray(U_r)[:, cols])


def drive_arrays(bd: BaseDrive, tau, rate, lateral) -> dict[str, np.ndarray]:
    """The base drive's recorded arrays (what a run file holds, :meth:`BaseDrive.loads`):
    ``base_drive_torques`` [N m at the wheel; N for a rail] and ``base_drive_speeds``
    [rad/s; m/s], (K, n), the envelope there ``base_drive_min`` / ``base_drive_max``, the
    names ``base_drive_names`` (:data:`WHEELS` or :data:`RAIL_DRIVE`), and for a differential
    drive the no-slip reaction ``base_lateral_force`` [N], (K,), along the lateral axis at G."""
    lo, hi = bd.envelope.limits(rate)
    out = {
        "base_drive_torques": np.asarray(tau, dtype=float),
        "base_drive_speeds": np.asarray(rate, dtype=float),
        "base_drive_min": np.asarray(lo, dtype=float),
        "base_drive_max": np.asarray(hi, dtype=float),
        "base_drive_names": np.array(bd.names, dtype=str),
    }
    if lateral is not None:
        out["base_lateral_force"] = np.asarray(lateral, dtype=float)
    return out


def with_base_drive(run, arrays: dict[str, np.ndarray]):
    """``run`` carrying the base drive's arrays (:func:`drive_arrays`) in ``base_drive``."""
    from dataclasses import replace

    return replace(run, base_drive=arrays)


def base_drive_of(run) -> dict[str, np.ndarray] | None:
    """The base drive's arrays recorded on ``run`` (:func:`drive_arrays`), or None."""
    return getattr(run, "base_drive", None)


def drive_summary(run) -> dict | None:
    """For ``result.json``: the base drive's largest load against its limit over ``run``
    (the wheel or rail, time [s], torque [N m, N for a rail], the envelope's bound at that
    speed, the speed, the ratio |tau| / |bound|, and the largest no-slip reaction [N]); None
    without a drive."""
    d = base_drive_of(run)
    if d is None:
        return None
    tau, lo, hi = d["base_drive_torques"], d["base_drive_min"], d["base_drive_max"]
    names = [str(n) for n in d["base_drive_names"]]
    if not tau.size:
        return {"names": names}
    bound = np.where(tau >= 0, hi, lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(bound * np.sign(tau) > 0, np.abs(tau) / np.abs(bound), np.inf)
    ratio = np.where(tau == 0, 0.0, ratio)
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    kmax, jmax = np.unravel_index(int(np.argmax(np.abs(tau))), tau.shape)
    rail = names == [RAIL_DRIVE]
    out = {
        "names": names,
        "unit": "N" if rail else "N m (at the wheel)",
        "max_abs_load": float(abs(tau[kmax, jmax])),
        "max_abs_load_at": names[jmax],
        "largest_load_vs_limit": {
            "name": names[j],
            "time_s": float(run.t[k]),
            "load": float(tau[k, j]),
            "limit": float(bound[k, j]),
            "speed": float(d["base_drive_speeds"][k, j]),
            "ratio": float(ratio[k, j]),
        },
    }
    if "base_lateral_force" in d:
        out["max_abs_lateral_force_N"] = float(np.max(np.abs(d["base_lateral_force"])))
    return out


__all__ = [
    "RAIL_DRIVE",
    "WHEELS",
    "BaseDrive",
    "ForceLimit",
    "JointMotors",
    "Overload",
    "base_coordinates",
    "base_drive_of",
    "check_run",
    "drive_arrays",
    "drive_summary",
    "first_overload",
    "open_loop_torques",
    "prismatic_joints",
    "wheel_forces",
    "wheel_speeds",
    "with_base_drive",
]


def run_accelerations(plant, run) -> np.ndarray:
    """The paper coordinates' accelerations along ``run`` (K, n_s) [rad/s^2 or m/s^2]:
    ``qddot_nr = M_nn^-1 (tau - h_n)`` from the applied torques at each recorded step (the
    plant's joint friction in h_n, as the loop had it), ``qddot_r`` desired (the redundant
    coordinates follow their constraints); one batched CRBA and RNEA per step."""
    qdd = np.array(plant.motion.sample(run.t)[2], dtype=float)
    M, b = plant.robot.mass_matrices_and_biases(run.q, run.v)
    if plant.friction is not None:
        b = b + plant.friction.torque(run.v)
    nr, r = np.asarray(plant.idx_nr), np.asarray(plant.idx_r)
    rhs = np.asarray(run.tau, dtype=float) - b[:, nr]
    if r.size:
        rhs -= np.einsum("kij,kj->ki", M[:, nr][:, :, r], qdd[:, r])
    qdd[:, nr] = np.linalg.solve(M[:, nr][:, :, nr], rhs[:, :, None])[:, :, 0]
    return qdd


def audit_arrays(jm: JointMotors | None, plant, run, task=None) -> dict[str, np.ndarray]:
    """The arrays an independent audit of ``run`` needs beyond what the loop records (for the
    run files, a few runs per search, not in the loop): ``a`` the paper coordinates'
    accelerations (K, n_s) [rad/s^2 or m/s^2] (:func:`run_accelerations`); with orientation rows
    in ``task``, ``R`` and ``R_des`` (K, 3, 3), the task
    frame's actual and desired rotations in the world frame; with ``jm``, the redundant and
    locked joints' envelopes at their recorded rates, ``redundant_joint_min`` /
    ``redundant_joint_max`` and ``locked_joint_min`` / ``locked_joint_max`` [N m or N] (the
    actuated ones, named by ``redundant_motor_names`` / ``locked_motor_names``).
    """
    K = len(run.t)
    out: dict[str, np.ndarray] = {}
    if K == 0:
        return out
    out["a"] = run_accelerations(plant, run)
    if task is not None and getattr(task, "rot_rows", None):
        robot = plant.robot
        out["R"] = np.array([robot.frame_placement(q, task.frame).rotation for q in run.q])
        out["R_des"] = np.asarray(task.orientation.evaluate(np.asarray(run.t))[0]).reshape(
            K, 3, 3
        )
    if jm is None:
        return out
    v = np.asarray(run.v, dtype=float)
    if jm.redundant is not None:
        idx = np.asarray(plant.idx_r)[list(jm.redundant_columns)]
        lo, hi = jm.redundant.limits(v[:, idx])
        out.update(redundant_joint_min=lo, redundant_joint_max=hi,
                   redundant_motor_names=np.array(jm.redundant.names, dtype=str))
    if jm.locked is not None:
        lo, hi = jm.locked.limits(np.zeros((K, len(jm.locked.names))))
        out.update(locked_joint_min=lo, locked_joint_max=hi,
                   locked_motor_names=np.array(jm.locked.names, dtype=str))
    return out
