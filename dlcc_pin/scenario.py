"""Scenario files (TOML): parse, validate field by field, and build the DLCC problem.

The format is documented in ``docs/scenario.md``; every error names the offending field, e.g.
``scenarios/x.toml: [dlcc.tolerance] must be > 0 [m], found -1``. Relative paths (the URDF) are
relative to the scenario file.

Data flow: :func:`load_scenario` -> :class:`Scenario` (the nested, validated specs of
:mod:`dlcc_pin.spec`, one per TOML table, plus the file name) -> :func:`build_study` ->
:class:`Study` (robot, constraints, desired motion, reduced model, motors, controller factory,
:class:`~dlcc_pin.dlcc.DlccProblem`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import cache
from .actuators import JointMotors
from .constraints import CONSTRAINT_KINDS, ConstraintSet, FrameTask
from .controllers import CONTROLLERS, Controller
from .dlcc import DlccProblem, DlccResult, find_dlcc
from .errors import (
    DlccError,
    ModelError,
    RobotFileNotFoundError,
    ScenarioError,
    SizeLimitError,
)
from .limits import check_motion_size, check_step_count
from .motion import DesiredMotion, cached_motion, solve_desired_motion
from .motor import MotorEnvelope, placeholder_limits
from .orientation import expand_axes, orientation_trajectory, rotation_matrix
from .paths import inspect_path
from .reduced import ReducedModel
from .robot import RobotModel
from .spec import (
    MotionSpec,
    ScenarioSpec,
    TrajectorySpec,
    build_trajectory,
    content_hash,
    plain,
)
from .text import quote
from .trajectory import Shifted, StraightLine, TimeScaled, Trajectory

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


#: the flat names of :class:`Scenario` (read-only accessors, ``with_overrides`` and
#: ``dlcc sweep --set`` keys) -> (TOML table, key)
FLAT_FIELDS: dict[str, tuple[str, str]] = {
    "name": ("scenario", "name"),
    "description": ("scenario", "description"),
    "robot": ("robot", "urdf"),
    "base": ("robot", "base"),
    "axis": ("robot", "axis"),
    "ee_frame": ("robot", "ee_frame"),
    "locked_joints": ("robot", "locked_joints"),
    "q0": ("robot", "initial_configuration"),
    "task_axes": ("task", "axes"),
    "task_trajectory": ("task", "trajectory"),
    "time_scale": ("task", "time_scale"),
    "task_offset": ("task", "offset"),
    "nonredundant": ("task", "joints"),
    "base_path_coordinates": ("redundancy", "base_coordinates"),
    "base_path": ("redundancy", "base_path"),
    "nonholonomic": ("redundancy", "nonholonomic"),
    "L0": ("redundancy", "L0"),
    "extra_locks": ("redundancy", "lock"),
    "stall_torque": ("motors", "stall_torque"),
    "no_load_speed": ("motors", "no_load_speed"),
    "gear_ratio": ("motors", "gear_ratio"),
    "controller": ("controller", "type"),
    "Q": ("controller", "Q"),
    "R": ("controller", "R"),
    "basis_degrees": ("controller", "basis_degrees"),
    "domain": ("controller", "domain"),
    "domain_frame": ("controller", "domain_frame"),
    "ghjb_tol": ("controller", "tol"),
    "ghjb_max_iter": ("controller", "max_iter"),
    "quadrature": ("controller", "quadrature"),
    "design_times": ("controller", "design_times"),
    "payload_aware": ("controller", "payload_aware"),
    "feedforward": ("controller", "feedforward"),
    "input_matrix": ("controller", "input_matrix"),
    "kp": ("controller", "kp"),
    "kd": ("controller", "kd"),
    "tolerance": ("dlcc", "tolerance"),
    "orientation_tolerance": ("dlcc", "orientation_tolerance"),
    "precision": ("dlcc", "precision"),
    "method": ("dlcc", "method"),
    "m_min": ("dlcc", "m_min"),
    "m_max": ("dlcc", "m_max"),
    "strict_torque": ("dlcc", "strict_torque"),
    "dt": ("dlcc", "dt"),
    "dt_max": ("dlcc", "dt_max"),
    "motion_dt": ("dlcc", "motion_dt"),
    "monotone_check": ("dlcc", "monotone_check"),
}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: ``spec`` holds one spec per TOML table (``sc.spec.robot.urdf``,
    ``sc.spec.dlcc.tolerance``, ...) and ``source`` the file it came from (for messages).

    The flat names of :data:`FLAT_FIELDS` (``sc.tolerance``, ``sc.controller`` = the type,
    ``sc.robot`` = the robot source, ...) are read-only accessors, and the names
    :meth:`with_overrides` takes; ``sc.paper`` is the ``[paper]`` table. See
    ``docs/scenario.md`` for every field.
    """

    spec: ScenarioSpec
    source: str | None = None

    @classmethod
    def from_table(
        cls, data: Mapping, *, source: str | None = None, base_dir: str | Path | None = None
    ) -> Scenario:
        """Validate a scenario given as a dictionary (the TOML's content)."""
        try:
            spec = ScenarioSpec.from_table(data, source, base_dir)
        except OSError as exc:  # the spec's one file-system look: is [robot] urdf a file here?
            name = exc.filename if isinstance(exc.filename, str) else ""
            why = inspect_path(name)[1] if name else None
            raise ScenarioError(
                f"robot source {quote(name, 200)} {why or exc.strerror or exc}",
                field="robot.urdf",
                source=source,
            ) from exc
        return cls(spec, source)

    @property
    def paper(self) -> Mapping[str, Any]:
        """The ``[paper]`` table (reference values, e.g. ``dlcc_kg``)."""
        return self.spec.paper

    def to_table(self) -> dict[str, Any]:
        """The scenario as a TOML-like dictionary (every default written out)."""
        return self.spec.to_table()

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (e.g. from the command line), by flat name
        (:data:`FLAT_FIELDS`) or as ``table__key`` / ``"table.key"``; validated by the same
        rules, and with the same messages, as the file."""
        table = self.to_table()
        given = set()
        for name, value in changes.items():
            where, key = _override_path(name)
            given.add((where, key))
            if key is None:  # a whole table
                table[where] = plain(value)
            elif value is None:  # back to the default
                table[where].pop(key, None)
            else:
                table[where][key] = plain(value)
        if ("controller", "type") in given and table["controller"].get("type") in CONTROLLERS:
            # another controller type: the keys of the old type it does not read are dropped
            # (Q and R stay for an LQR, go for computed torque), those given here are kept
            from .spec import controller_keys

            own = controller_keys(table["controller"]["type"])
            table["controller"] = {k: v for k, v in table["controller"].items()
                                   if k in own or ("controller", k) in given}
        return Scenario.from_table(table, source=self.source)

    def motion_spec(self) -> MotionSpec:
        """What shapes the desired motion (:class:`~dlcc_pin.spec.MotionSpec`): equal motion
        specs, equal desired motions (``sweep`` reuses a motion only then)."""
        return self.spec.motion_spec()

    def content_hash(self) -> str:
        """sha256 (hex) of the canonical JSON of the tables that shape the results: every
        table but ``[scenario]`` (name, description) and ``[paper]`` (reference values), and
        not the file's name or place. Equal contents, equal hashes, on any machine."""
        shaping = {k: v for k, v in self.to_table().items() if k not in _NOT_RESULTS}
        return content_hash(shaping)


#: the tables that do not change a result (left out of :meth:`Scenario.content_hash`)
_NOT_RESULTS = ("scenario", "paper")


def _flat_accessor(table: str, key: str) -> property:
    def get(self: Scenario) -> Any:
        return getattr(getattr(self.spec, table), key)

    return property(get, doc=f"``[{table}] {key}`` (read-only; see :meth:`with_overrides`)")


for _flat, (_table, _key) in FLAT_FIELDS.items():
    setattr(Scenario, _flat, _flat_accessor(_table, _key))


def _override_path(name: str) -> tuple[str, str | None]:
    """(table, key) of an override name; key None for a whole table (``paper``)."""
    if name in FLAT_FIELDS:
        return FLAT_FIELDS[name]
    table, sep, key = name.replace("__", ".").partition(".")
    if table in ScenarioSpec.__dataclass_fields__ and bool(sep) == bool(key):
        return table, key or None
    raise ScenarioError(
        f"unknown scenario field(s): {name}; valid: {', '.join(FLAT_FIELDS)}, or TABLE.KEY"
    )


#: the largest scenario file read [bytes]
MAX_SCENARIO_BYTES = 1_000_000


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (errors name the file and the field).

    The file must be a regular file of at most :data:`MAX_SCENARIO_BYTES`, UTF-8 text (TOML's
    encoding) without NUL characters."""
    path = Path(path)
    src = quote(str(path))[1:-1]
    kind, why = inspect_path(path)  # a symlink loop is not "not found", a long name no OSError
    if kind == "missing":
        if why == "not found":
            raise ScenarioError(f"scenario file not found: {src}")
        raise ScenarioError(f"scenario file {why}", source=src)
    if kind == "unusable":
        raise ScenarioError(why, source=src)
    try:
        if kind == "folder":
            raise ScenarioError("is a folder, not a scenario file", source=src)
        size = path.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"is {size:,} bytes; a scenario file is at most {MAX_SCENARIO_BYTES:,}", source=src
            )
        data = path.read_bytes()
    except OSError as exc:  # a name too long, no permission, not a regular file
        raise ScenarioError(f"cannot be read: {exc.strerror or exc}", source=src) from exc
    text = _decode(data, src)
    if not text.strip():
        raise ScenarioError("the scenario file is empty", source=src)
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source=src) from exc
    return Scenario.from_table(table, source=str(path), base_dir=path.parent)


def _decode(data: bytes, src: str) -> str:
    """The text of a scenario file: UTF-8 (a BOM allowed); UTF-16/32 and binary refused."""
    head = data[:8]
    utf16 = len(head) >= 4 and (
        head[1::2] == b"\x00" * len(head[1::2]) or head[::2] == b"\x00" * len(head[::2])
    )
    if data.startswith((b"\xff\xfe", b"\xfe\xff")) or utf16:
        raise ScenarioError(
            "is UTF-16 or UTF-32 encoded; TOML files are UTF-8 (re-save it as UTF-8)", source=src
        )
    if b"\x00" in data:
        raise ScenarioError("is a binary file (it holds NUL bytes), not TOML text", source=src)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"is not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r}); TOML "
            "files are UTF-8",
            source=src,
        ) from exc


def parse_scenario(
    data: Mapping, *, source: str | None = None, base_dir: str | Path | None = None
) -> Scenario:
    """Validate a scenario given as a dictionary (the TOML's content); see `Scenario.from_table`."""
    return Scenario.from_table(data, source=source, base_dir=base_dir)


def _prefixed(exc: DlccError, prefix: str) -> DlccError:
    """The same exception (type, attributes and message kept) located at ``prefix`` (printed
    before its message, :meth:`DlccError.located`)."""
    return exc.located(prefix)


# --- building the study ---------------------------------------------------------------------


@dataclass
class Study:
    """Everything built from a scenario; ``problem`` runs the DLCC search."""

    scenario: Scenario
    robot: RobotModel
    constraints: ConstraintSet
    task: FrameTask
    motion: DesiredMotion
    empty: ReducedModel
    motors: MotorEnvelope
    controller_factory: Callable[[ReducedModel], Controller]
    problem: DlccProblem

    def search(self, *, progress: bool = True, **overrides) -> DlccResult:
        """The DLCC search with the scenario's settings (``precision``, ``method``, ``m_min``,
        ``m_max``, ``monotone_check``); keyword arguments override them."""
        dl = self.scenario.spec.dlcc
        kwargs = {
            "precision": dl.precision,
            "method": dl.method,
            "m_min": dl.m_min,
            "m_max": dl.m_max,
            "monotone_check": dl.monotone_check,
        }
        kwargs.update(overrides)
        return find_dlcc(self.problem, progress=progress, **kwargs)

    def provenance(self) -> dict[str, Any]:
        """What a result was computed from, for ``result.json`` (``"model"``): the resolved
        URDF path and its sha256, gravity [m/s^2], the base, the mount, the locked joints'
        values [rad or m], the payload frame with its parent joint and the payload's offset
        from the frame [m] (a point mass at the frame's origin: zero), every motor's data as
        used (stall [N m or N], no-load speed [rad/s or m/s], peak, +inf for none), the
        base's drive, and the whole scenario with its defaults written out (``L0`` and the
        other constraint parameters are in its ``redundancy`` table)."""
        import hashlib

        robot = self.robot
        src = Path(robot.source) if robot.source is not None else None
        digest = None
        if src is not None and src.is_file():
            digest = hashlib.sha256(src.read_bytes()).hexdigest()
        frame = robot.model.frames[robot.ee_frame_id]
        spec = self.scenario.spec
        mount = spec.robot.mount
        envelopes = {"non_redundant": self.motors}
        jm = self.problem.joint_motors
        if jm is not None:
            envelopes["redundant"] = jm.redundant
            envelopes["locked"] = jm.locked
        motors = {
            role: {
                n: {
                    "stall": float(env.stall_torque[i]),
                    "no_load_speed": float(env.no_load_speed[i]),
                    "peak": float(env.peak_torque[i]),
                }
                for i, n in enumerate(env.names)
            }
            for role, env in envelopes.items()
            if env is not None
        }
        drive = None if jm is None or jm.base_drive is None else jm.base_drive.describe()
        return {
            "urdf": None if src is None else str(src.resolve()),
            "urdf_sha256": digest,
            "gravity_m_s2": [float(v) for v in robot.model.gravity.linear],
            "base": {"kind": robot.base.kind, "axis": list(robot.base.axis)},
            "mount": None if mount is None else dict(mount),
            "locked_joints": dict(robot.locked),
            "payload": {
                "frame": robot.ee_frame,
                "parent_joint": robot.model.names[frame.parentJoint],
                "offset_m": [0.0, 0.0, 0.0],
                "frame_in_parent_m": [float(v) for v in frame.placement.translation],
            },
            "motors": motors,
            "base_drive": drive,
            "scenario": spec.to_table(),
        }


def _controller_factory(
    sc: Scenario, weights=None, box=None, spec=None
) -> Callable[[ReducedModel], Controller]:
    """The scenario's controller for a design model; ``weights`` (a
    :class:`~dlcc_pin.weights.ScaledWeights`) fill the Q or R the scenario leaves to
    Bryson's rule, ``box`` (:func:`_motion_box`) the ``domain = "motion"``, and each controller
    records them (``describe()["weights"]``, ``["domain_source"]``). ``spec``: another
    ``[controller]`` table than the scenario's."""
    spec = sc.spec.controller if spec is None else spec
    cls = CONTROLLERS.get(spec.type, "controller.type", sc.source)
    if weights is not None:
        spec = replace(
            spec,
            Q=weights.Q if spec.Q is None else spec.Q,
            R=weights.R if spec.R is None else spec.R,
        )
    if box is not None:
        spec = replace(spec, domain=tuple(map(tuple, box["domain"])))

    def build(design: ReducedModel) -> Controller:
        ctrl = cls.from_spec(spec, design)
        ctrl.weights = weights
        ctrl.domain_source = box
        return ctrl

    return build


def _motion_box(sc: Scenario, problem: DlccProblem, weights) -> dict | None:
    """``[controller] domain = "motion"``: the Galerkin box from the closed loop of the GHJB's
    LQR start (the same weights, integral action, feed-forward and design mode) along the
    desired motion, at no load and at half the exact open-loop bound: the largest error of
    each of the 2m states [rad, rad/s or m, m/s] over both runs times ``domain_margin`` (the
    integrals' rows follow from the position rows, as for any box of the errors alone), at
    least :data:`MOTION_BOX_FLOOR` and :data:`MOTION_BOX_SPREAD` of the widest state of its
    kind (a state whose error stays near zero). None for another box."""
    spec = sc.spec.controller
    if spec.domain != "motion":
        return None
    lqr = _controller_factory(sc, weights, spec=replace(spec, type="lqr", domain=None))
    probe = _problem(sc, problem.empty, problem.task, problem.motors, problem.joint_motors, lqr)
    bound = problem.open_loop_bound().mass_kg
    payloads = [0.0] + ([0.5 * bound] if math.isfinite(bound) and bound > 0 else [])
    m = problem.empty.m
    envelope = None
    for mass in payloads:
        run = probe.simulate(mass, stop_on_violation=False)
        peak = np.abs(run.x - problem.empty.desired_state(run.t)[0]).max(axis=0)
        envelope = peak if envelope is None else np.maximum(envelope, peak)
    half = np.maximum(spec.domain_margin * envelope, MOTION_BOX_FLOOR)
    for rows in (slice(0, m), slice(m, 2 * m)):  # positions, rates
        # no state of a kind much narrower than the widest of its kind
        half[rows] = np.maximum(half[rows], MOTION_BOX_SPREAD * half[rows].max())
    return {
        "domain": np.column_stack([-half, half]).tolist(),
        "source": "motion",
        "payloads_kg": payloads,
        "envelope": envelope.tolist(),
        "margin": spec.domain_margin,
    }


#: Smallest half-width of a measured Galerkin box [rad, rad/s or m, m/s].
MOTION_BOX_FLOOR = 1e-4
#: A measured box's states of one kind (position or rate errors) are at least this
#: fraction of the widest of their kind: a joint whose error stays near zero would otherwise
#: make the Galerkin matrix singular (its basis functions vanish on the box).
MOTION_BOX_SPREAD = 0.1


def _scaled_weights(sc: Scenario, empty: ReducedModel, task: FrameTask, motors: MotorEnvelope):
    """Bryson's rule for the Q or R the scenario does not give (None when it gives both), with
    R raised to hold the fastest pole under :func:`~dlcc_pin.weights.pole_cap` when R is
    scaled too (:mod:`dlcc_pin.weights`)."""
    from .controllers import DEFAULT_INTEGRAL_TIME, IntegralAction
    from .simulate import SimulationOptions
    from .weights import bryson_weights, cap_fastest_pole, pole_cap

    spec, dl = sc.spec.controller, sc.spec.dlcc
    cls = CONTROLLERS.get(spec.type)
    if (spec.Q is not None and spec.R is not None) or not getattr(cls, "uses_weights", True):
        return None
    orientation = dl.orientation_tolerance_rad if task.rot_rows else None
    weights = bryson_weights(empty, task, motors, dl.tolerance, orientation)
    if spec.Q is not None:
        weights = replace(weights, Q=np.asarray(_as_weight(spec.Q, 2 * empty.m)))
    if spec.R is not None:
        return replace(weights, R=np.asarray(_as_weight(spec.R, empty.m)), source="scaled Q")
    safety = SimulationOptions(tolerance=dl.tolerance).safety
    cap = pole_cap(float(empty.motion.t[-1] - empty.motion.t[0]), dl.dt_max, safety)
    integral = IntegralAction.from_spec(
        spec, getattr(cls, "default_integral_time", DEFAULT_INTEGRAL_TIME)
    )
    weights = cap_fastest_pole(weights, empty, cap, integral)
    if weights.fastest_pole > cap and empty.friction is not None:
        _warn_stiff_friction(sc, empty, weights.fastest_pole)
    return weights


def _warn_stiff_friction(sc: Scenario, empty: ReducedModel, pole: float) -> None:
    """A ``StiffLoopWarning`` when no R slows the loop because the plant itself is stiff: a
    joint's viscous friction b over its inertia M_ii (the URDF's damping on a light link whose
    motor's rotor inertia the URDF does not give)."""
    from .errors import StiffLoopWarning

    T = empty.terms(float(empty.motion.t[0]), empty.desired_state(float(empty.motion.t[0]))[0])
    b = empty.friction.viscous[empty.idx_nr]
    rate = b / np.diag(T.M_nn)
    k = int(np.argmax(rate))
    if not rate[k] > 0.1 * pole:
        return
    name = empty.nonredundant[k]
    _warn(
        sc,
        f"the plant itself has a pole near {pole:.3g} 1/s that no controller weight slows: joint "
        f"{name}'s viscous friction b = {b[k]:g} N m s/rad on an inertia of "
        f"{np.diag(T.M_nn)[k]:.3g} kg m^2 (b / M = {rate[k]:.3g} 1/s; the URDF's <dynamics "
        "damping>, often a simulator's tuning value, on a link without its motor's rotor "
        "inertia). The RK4 step and the GHJB design suffer; give the motor's reflected rotor "
        "inertia ([motors] armature), or if these are not the drive's numbers set [motors] "
        "friction = \"none\" or viscous_friction per joint",
        StiffLoopWarning,
        stacklevel=4,
    )


def _as_weight(value, n: int) -> np.ndarray:
    from .controllers import _as_matrix

    return _as_matrix(value, n, "Q or R")


def build_study(sc: Scenario, *, motion: DesiredMotion | None = None) -> Study:
    """Load the robot, stack the constraints, solve the desired motion, build the problem.

    ``motion`` is a desired motion already solved for an equal :meth:`Scenario.motion_spec`
    (it is then not solved again). Raises package errors with the scenario field (robot,
    frame) or the time and place (an unreachable target, a singular J_a).
    """
    try:
        robot = sc.spec.robot.load()
    except DlccError as exc:
        kind = getattr(exc, "kind", None)
        field = {"frame": "robot.ee_frame", "joint": "robot.locked_joints"}.get(kind, "robot")
        if kind == "joint" and getattr(exc, "name", None) in sc.spec.robot.free_joints:
            field = "robot.free_joints"
        if isinstance(exc, RobotFileNotFoundError):
            field = "robot.urdf"
        _prefixed(exc, f"{sc.source or 'scenario'}: [{field}] ")
        raise
    try:
        study = _build(sc, robot, motion)
        _warn_placeholders(study, sc)
        return study
    except ScenarioError:
        raise
    except DlccError as exc:
        _prefixed(exc, f"{sc.source or 'scenario'}: ")
        raise


def _timed(traj: Trajectory, sc: Scenario) -> Trajectory:
    """``traj`` stretched by ``[task] time_scale`` (the task and the base path together)."""
    scale = sc.spec.task.time_scale
    return traj if scale is None else TimeScaled(traj, scale)


def _orientation_target(sc: Scenario, robot: RobotModel, q0, duration: float):
    """The ``[task.orientation]`` target: "initial" is the frame's rotation at ``q0``."""
    spec = sc.spec.task.orientation
    initial = robot.frame_placement(q0).rotation

    def rot(key):
        value = spec[key]
        return initial if value == "initial" else value

    duration = float(spec.get("duration", duration))
    try:
        if "value" in spec:
            return orientation_trajectory(duration, orientation=rot("value"))
        start = rotation_matrix(rot("start"), "start")
        end = start @ rotation_matrix(spec["turn"], "turn") if "turn" in spec else rot("end")
        return orientation_trajectory(
            duration, start_orientation=start, end_orientation=end, time_law=spec["time_law"]
        )
    except ScenarioError as exc:
        key = exc.field or "orientation"
        raise ScenarioError(exc.message, f"task.orientation.{key}", sc.source) from exc


def _joint_path(sc: Scenario, robot: RobotModel, row, duration: float):
    """One ``[[redundancy.joint_path]]``: a JointCombination (paper Eq. 5)."""
    kind = CONSTRAINT_KINDS.get("joint_path")
    _check_names(robot, tuple(row["weights"]), "redundancy.joint_path", sc.source)
    params = {"weights": dict(row["weights"]), "name": row["name"]}
    if "value" in row:
        return kind.from_spec({**params, "value": row["value"]})
    try:
        law = StraightLine((row["start"],), (row["end"],), duration, row["time_law"])
    except ScenarioError as exc:
        raise ScenarioError(exc.message, "redundancy.joint_path.time_law", sc.source) from exc
    return kind.from_spec(params, law)


def _initial_guess(sc: Scenario, robot: RobotModel) -> np.ndarray:
    """``[robot] initial_configuration`` over the neutral configuration."""
    q0 = robot.neutral()
    guess = dict(sc.spec.robot.initial_configuration)
    if sc.spec.robot.free_joints:  # the locked joints' entries gave their lock values
        guess = {k: v for k, v in guess.items() if k not in robot.locked}
    _check_names(robot, tuple(guess), "robot.initial_configuration", sc.source)
    for k, v in guess.items():
        q0[robot.index(k)] = v
    return q0


def _constraints(sc: Scenario, robot: RobotModel, q0=None) -> tuple[FrameTask, list]:
    """The task and the extra constraints of the scenario, in the rows' order of J_a."""
    src, task_spec, red = sc.source, sc.spec.task, sc.spec.redundancy
    q0 = _initial_guess(sc, robot) if q0 is None else q0
    n_pos = sum(a in ("x", "y", "z") for a in expand_axes(task_spec.axes))
    ee_traj = None
    if task_spec.trajectory is not None:
        ee_traj = _timed(build_trajectory(task_spec.trajectory, src, n_pos, "ee"), sc)
        if task_spec.offset is not None:
            ee_traj = Shifted(ee_traj, task_spec.offset)
    orientation = None
    if task_spec.orientation is not None:
        duration = ee_traj.duration if ee_traj is not None else 0.0
        orientation = _orientation_target(sc, robot, q0, duration)
    task = CONSTRAINT_KINDS.get("frame_task").from_spec(
        {"axes": task_spec.axes, "orientation": orientation}, ee_traj
    )
    if ee_traj is None:
        ee_traj = orientation  # for the durations below
    cons = [task]
    path_kind = CONSTRAINT_KINDS.get("coordinate_path")
    if red.base_path is not None:
        base_traj = _timed(
            build_trajectory(red.base_path, src, len(red.base_coordinates), "base"), sc
        )
        if abs(base_traj.duration - ee_traj.duration) > 1e-9:
            raise ScenarioError(
                f"lasts {base_traj.duration:g} s but the task trajectory lasts "
                f"{ee_traj.duration:g} s; they must match",
                red.base_path.field,
                src,
            )
        _check_names(robot, red.base_coordinates, "redundancy.base_coordinates", src)
        params = {"coordinates": red.base_coordinates, "name": "base_path"}
        cons.append(path_kind.from_spec(params, base_traj))
    if red.lock:
        _check_names(robot, tuple(red.lock), "redundancy.lock", src)
        params = {"coordinates": tuple(red.lock), "values": tuple(red.lock.values())}
        cons.append(path_kind.from_spec({**params, "name": "locked"}))
    for row in red.joint_path:
        cons.append(_joint_path(sc, robot, row, ee_traj.duration))
    if red.nonholonomic != "none":
        kind = CONSTRAINT_KINDS.get(red.nonholonomic, "redundancy.nonholonomic", src)
        if kind.requires_base is not None and robot.base.kind != kind.requires_base:
            raise ScenarioError(
                f"a {red.nonholonomic.replace('_', ' ')} needs robot.base = {kind.requires_base!r}",
                "redundancy.nonholonomic",
                src,
            )
        cons.append(kind.from_spec({"L0": red.L0}))
    return task, cons


#: fewest steps of the simulation and of the desired-motion grid over the motion
MIN_STEPS = 10


def _check_sizes(sc: Scenario, duration: float) -> None:
    """The time steps give at least :data:`MIN_STEPS` steps over the motion; the
    desired-motion samples and the RK4 steps of one simulation are within the limits, checked
    before either is allocated (:mod:`dlcc_pin.limits`)."""
    dl = sc.spec.dlcc
    for key, step in (("dt", dl.dt), ("dt_max", dl.dt_max), ("motion_dt", dl.motion_dt)):
        if step != "auto" and not float(step) <= duration / MIN_STEPS:
            raise ScenarioError(
                f"{step:g} s is more than 1/{MIN_STEPS} of the {duration:g} s motion; it must be "
                f"<= {duration / MIN_STEPS:g} s (at least {MIN_STEPS} steps)",
                f"dlcc.{key}",
                sc.source,
            )
    try:
        check_motion_size(duration, dl.motion_dt, field="motion_dt")
        if dl.dt == "auto":
            check_step_count(duration, dl.dt_max, field="dt_max")
        else:
            check_step_count(duration, float(dl.dt), field="dt")
    except SizeLimitError as exc:
        raise ScenarioError(str(exc), f"dlcc.{exc.field}", sc.source) from None


def _build(sc: Scenario, robot: RobotModel, motion: DesiredMotion | None) -> Study:
    src = sc.source
    q0 = _initial_guess(sc, robot)
    task, cons = _constraints(sc, robot, q0)
    _check_sizes(sc, task.duration)
    cset = ConstraintSet(robot, cons)
    disk = cache.active() if motion is None else None
    if motion is None:
        # the desired motion, and below the feed-forward along it, from the disk cache when
        # an equal robot and motion spec were solved before (dlcc_pin.cache)
        motion_key = "" if disk is None else cache.motion_key(sc.spec.motion_spec(), robot, q0)
        motion = cached_motion(
            disk,
            motion_key,
            lambda: solve_desired_motion(
                cset,
                q0,
                task.duration,
                sc.spec.dlcc.motion_dt,
                start_tolerance=_start_tolerance(sc),
            ),
        )
    else:
        _check_given_motion(motion, robot, task.duration, sc.spec.dlcc.motion_dt)
    free = tuple(robot.coordinate_names[i] for i in cset.free_coordinates())
    nonred = sc.spec.task.joints or free
    _check_names(robot, nonred, "task.joints", src)
    _set_armature(sc, robot)
    empty = ReducedModel(robot, motion, nonred, cset, friction=_friction(sc, robot))
    if disk is not None:
        empty.attach_cache(disk, motion_key)
    motors = _motors(sc, robot, empty)
    joint_motors = _joint_motors(sc, robot, empty)
    weights = _scaled_weights(sc, empty, task, motors)
    factory = _controller_factory(sc, weights)
    problem = _problem(sc, empty, task, motors, joint_motors, factory)
    box = _motion_box(sc, problem, weights)
    if box is not None:  # the measured box: the real controller designed on it
        factory = _controller_factory(sc, weights, box)
        problem = _problem(sc, empty, task, motors, joint_motors, factory)
    return Study(sc, robot, cset, task, motion, empty, motors, factory, problem)


def _problem(sc: Scenario, empty, task, motors, joint_motors, factory) -> DlccProblem:
    """The scenario's :class:`~dlcc_pin.dlcc.DlccProblem` with controllers from ``factory``."""
    dl = sc.spec.dlcc
    return DlccProblem(
        empty,
        task,
        motors,
        factory,
        tolerance=dl.tolerance,
        orientation_tolerance=dl.orientation_tolerance_rad,
        payload_aware=sc.spec.controller.payload_aware,
        design=sc.spec.controller.design,
        identification_error=sc.spec.controller.identification_error,
        design_payload_kg=dl.m_min,
        strict_torque=dl.strict_torque,
        dt=dl.dt,
        dt_max=dl.dt_max,
        joint_motors=joint_motors,
        friction_feedforward=sc.spec.motors.friction_feedforward,
    )


def _set_armature(sc: Scenario, robot: RobotModel) -> None:
    """``[motors] armature``: each named joint's reflected rotor inertia [kg m^2 or kg] (the
    motor's rotor inertia times the gear ratio squared) into Pinocchio's ``model.armature``,
    which CRBA and RNEA add to the joint's diagonal: the inertia a URDF leaves out."""
    table = sc.spec.motors.armature
    if not table:
        return
    model, names = robot.model, robot.coordinate_names
    for name, value in table.items():
        if name not in names or not model.existJointName(name):
            raise ScenarioError(
                f"unknown joint {name!r}; valid: "
                f"{', '.join(n for n in names if model.existJointName(n))}",
                "motors.armature",
                sc.source,
            )
        jm = model.joints[model.getJointId(name)]
        model.armature[jm.idx_v : jm.idx_v + jm.nv] = float(value)


def _friction(sc: Scenario, robot: RobotModel):
    """The plant's joint friction (:mod:`dlcc_pin.friction`): the URDF's unless ``[motors]
    friction = "none"``, overridden by ``viscous_friction`` / ``coulomb_friction``."""
    from .friction import JointFriction

    mot = sc.spec.motors
    try:
        return JointFriction.from_robot(
            robot,
            viscous=dict(mot.viscous_friction),
            coulomb=dict(mot.coulomb_friction),
            smoothing=mot.friction_smoothing,
            urdf=mot.friction == "urdf",
        )
    except ModelError as exc:
        raise ScenarioError(str(exc), "motors", sc.source) from exc


def _start_tolerance(sc: Scenario) -> float:
    """``[task] start_tolerance`` [m], widened by the length of ``[task] offset``: an offset
    moves the task away from the initial configuration on purpose."""
    offset = sc.spec.task.offset
    extra = 0.0 if offset is None else float(np.linalg.norm(offset))
    return sc.spec.task.start_tolerance + extra


def _joint_motors(sc: Scenario, robot: RobotModel, empty: ReducedModel) -> JointMotors:
    """The motors of the redundant and locked joints: URDF data unless ``[motors]
    joint_motors`` gives them; ``unactuated`` ones are not checked."""
    mot = sc.spec.motors
    drive = sc.spec.base_drive  # the base's own drive ([base_drive]); None: assumed strong
    try:
        base_drive = None if drive is None else drive.build(sc.spec.redundancy.L0)
        jm = JointMotors.build(
            robot,
            empty.redundant,
            motors={k: tuple(v) for k, v in mot.joint_motors.items()},
            unactuated=mot.unactuated,
            gear_ratio=mot.gear_ratio,
            base_drive=base_drive,
        )
    except ModelError as exc:
        where = "base_drive" if str(exc).startswith("base drive") else "motors"
        raise ScenarioError(str(exc), where, sc.source) from exc
    fraction = mot.torque_fraction
    if isinstance(fraction, float) and fraction != 1.0:  # one number: every checked motor
        jm = replace(
            jm,
            redundant=None if jm.redundant is None else jm.redundant.scaled(fraction),
            locked=None if jm.locked is None else jm.locked.scaled(fraction),
        )
    return jm


def _check_given_motion(motion: DesiredMotion, robot: RobotModel, duration: float, dt: float):
    """A desired motion passed to :func:`build_study` must fit the scenario's robot and task."""
    names = tuple(motion.coordinate_names)
    if names and names != robot.coordinate_names:
        raise ScenarioError(
            f"the given desired motion has coordinates {', '.join(names)} but the robot has "
            f"{', '.join(robot.coordinate_names)}: solve it for this scenario (motion_spec())"
        )
    if abs(motion.duration - duration) > 0.5 * dt:
        raise ScenarioError(
            f"the given desired motion lasts {motion.duration:g} s but the task "
            f"{duration:g} s: solve it for this scenario (motion_spec())"
        )


def _check_names(robot: RobotModel, names, field_name: str, source) -> None:
    for n in names:
        if n not in robot.coordinate_names:
            raise ScenarioError(
                f"unknown coordinate {n!r}; valid: {', '.join(robot.coordinate_names)}",
                field_name,
                source,
            )


def _motors(sc: Scenario, robot: RobotModel, empty: ReducedModel) -> MotorEnvelope:
    """The motor envelope of the q_nr joints: the [motors] data or the URDF limits, through
    the gear ratio (paper Eq. 32); capped at ``peak_torque`` when given (the URDF's effort for
    URDF motors: a maximum, braking included) and scaled by ``torque_fraction``."""
    names, mot = empty.nonredundant, sc.spec.motors
    fraction = mot.torque_fraction
    if isinstance(fraction, tuple) and len(fraction) != len(names):
        raise ScenarioError(
            f"{len(fraction)} torque fractions given for {len(names)} joints "
            f"({', '.join(names)}): give one number, or one per q_nr joint",
            "motors.torque_fraction",
            sc.source,
        )
    if mot.stall_torque is None:
        try:
            env = MotorEnvelope.from_urdf(robot, names, mot.gear_ratio)
        except ModelError as exc:
            raise ScenarioError(str(exc), "motors", sc.source) from exc
    elif len(mot.stall_torque) != len(names):
        raise ScenarioError(
            f"{len(mot.stall_torque)} motors given for {len(names)} joints ({', '.join(names)})",
            "motors.stall_torque",
            sc.source,
        )
    else:
        env = MotorEnvelope.from_gear(
            mot.stall_torque, mot.no_load_speed, mot.gear_ratio, names=names,
            peak_torque=mot.peak_torque,
        )
    return env if fraction is None else env.scaled(fraction)


def _tracked_line(sc: Scenario, task) -> str:
    """What the closed loop checks of a task with orientation rows (Eq. 31 on both kinds)."""
    dl = sc.spec.dlcc
    beta = dl.orientation_tolerance_rad
    given = "" if dl.orientation_tolerance is not None else ", the default"
    pos = [a for a in task.axes if not a.startswith("r")]
    rot = [a for a in task.axes if a.startswith("r")]
    out = "tracked (Eq. 31): " + (
        f"position rows {', '.join(pos)} within {dl.tolerance:g} m ([dlcc] tolerance); "
        if pos
        else ""
    )
    return out + (
        f"orientation rows {', '.join(rot)}: angle of the task frame's orientation error within "
        f"{beta:g} rad = {math.degrees(beta):.3g} deg ([dlcc] orientation_tolerance{given})"
    )


def _named(names, values) -> str:
    return ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, values, strict=True))


@dataclass
class CheckReport:
    """Outcome of :func:`check_scenario`: one line per check; ``error`` is the first failure."""

    lines: list[str]
    ok: bool
    error: str | None = None


def _warn_placeholders(study: Study, sc: Scenario) -> None:
    """One ``warning: ...`` (``errors.UrdfWarning``) when the URDF motors of the checked joints
    look like placeholders (the same effort and velocity on all of them)."""
    if sc.spec.motors.stall_torque is not None:
        return
    message = placeholder_limits(*_urdf_motors(study, sc))
    if message is not None:
        from .errors import UrdfWarning

        _warn(sc, message, UrdfWarning, stacklevel=3)


def _warn(sc: Scenario, message: str, category: type[Warning], stacklevel: int) -> None:
    """One ``warning: <scenario file>: <message>`` (``stacklevel`` counted from the caller)."""
    import warnings

    warnings.warn(f"{sc.source or 'scenario'}: {message}", category, stacklevel=stacklevel + 1)


def _urdf_motors(study: Study, sc: Scenario) -> tuple[list[str], list[float], list[float]]:
    """Names, stall torques [N m] and no-load speeds [rad/s] of every checked joint whose motor
    comes from the URDF: q_nr, then the redundant and locked joints not in ``joint_motors``
    (the placeholder test looks at them all: a UR5's three big joints share 150 N m, its
    wrists have 28 N m)."""
    names = list(study.motors.names)
    effort = list(study.motors.stall_torque)
    speed = list(study.motors.no_load_speed)
    given = set(sc.spec.motors.joint_motors)
    jm = study.problem.joint_motors
    for env in (jm.redundant, jm.locked):
        if env is None:
            continue
        for n, e, v in zip(env.names, env.stall_torque, env.no_load_speed, strict=True):
            if n not in given:
                names.append(n)
                effort.append(float(e))
                speed.append(float(v))
    return names, effort, speed


def check_scenario(sc: Scenario) -> CheckReport:
    """Validate a scenario without searching: the model loads, frames and names exist, the
    trajectory is reachable and J_a well conditioned along it, the motors are defined, and the
    initial controller (the LQR of the linearisation) is admissible. Stops at the first failure
    with one clear line."""
    lines: list[str] = [f"scenario {sc.name} ({sc.source})"]
    try:
        study = build_study(sc)
        r = study.motion.max_residuals()
        lines.append(
            f"ok  robot {study.robot.model.name}: n_s = {study.robot.n} coordinates "
            f"({', '.join(study.robot.coordinate_names)}), ee frame {sc.ee_frame!r}"
        )
        lines.append(
            f"ok  constraints: {', '.join(c.name for c in study.constraints.constraints)}"
            f"; J_a square ({study.robot.n} x {study.robot.n})"
        )
        lines.append(
            f"ok  desired motion over {study.motion.duration:g} s: max cond(J_a) "
            f"{r['max_condition']:.3g}, residuals {r['holonomic']:.2g} (holonomic), "
            f"{r['nonholonomic']:.2g} (nonholonomic)"
        )
        if study.task.rot_rows:
            lines.append(f"ok  {_tracked_line(sc, study.task)}")
        m = study.motion
        lines.append(
            f"ok  initial configuration projected onto the constraints at t = 0: "
            f"{_named(study.robot.coordinate_names, m.q[0])}; it moved by at most "
            f"{m.start_move:.3g} rad or m (task frame {m.start_offset_m * 1e3:.3g} mm, "
            f"{m.start_offset_rad:.3g} rad from the task's start)"
        )
        urdf = sc.spec.motors.stall_torque is None
        lines.append(
            f"ok  non-redundant joints {', '.join(study.empty.nonredundant)}; motors "
            f"stall {study.motors.stall_torque.tolist()} N m, no-load "
            f"{study.motors.no_load_speed.tolist()} rad/s"
            + (
                " (from the URDF: effort -> stall torque, velocity -> no-load speed, so the "
                "available torque reaches zero at the URDF velocity limit)"
                if urdf
                else ""
            )
        )
        for line in study.problem.joint_motors.describe():
            checked = "" if line.endswith("not checked") else " (checked at every step)"
            lines.append(f"ok  {line}{checked}")
        ol = study.problem.open_loop_bound()
        if not ol.feasible_at_zero:
            raise ol.infeasible_error()
        where = (
            f" ({ol.joint} at t = {ol.time:.3f} s)"
            if ol.joint is not None
            else " (no torque limit binds along the motion)"
        )
        lines.append(f"ok  open-loop bound {ol.mass_kg:.3f} kg{where}")
        hold = study.problem.hold_bound()
        if not hold.feasible_at_zero:
            raise hold.infeasible_error()
        lines.append(f"ok  hold bound {hold.summary()}")
        lines.append(f"ok  static bound {study.problem.static_bound().summary()}")
        ctrl = study.controller_factory(study.empty)
        lines.append(f"ok  controller {ctrl.name} designed on the empty robot")
        lines.extend(f"ok    {line}" for line in ctrl.design_report())
        from .simulate import step_choice

        step = step_choice(study.empty, ctrl, study.problem.options)
        lines.append(f"ok  closed loop of the empty robot: {step.describe()}")
        if step.stiff:
            from .errors import StiffLoopWarning

            _warn(sc, step.stiff_message(), StiffLoopWarning, stacklevel=2)
        return CheckReport(lines, True)
    except DlccError as exc:
        return CheckReport(lines, False, str(exc))


__all__ = [
    "CONTROLLERS",
    "FLAT_FIELDS",
    "CheckReport",
    "Scenario",
    "Study",
    "TrajectorySpec",
    "build_study",
    "build_trajectory",
    "check_scenario",
    "load_scenario",
    "parse_scenario",
]
