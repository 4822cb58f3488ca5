"""Scenario specs: one frozen dataclass per TOML table, its fields named as the table's keys.

``[scenario]`` -> :class:`MetaSpec`, ``[robot]`` -> :class:`RobotSpec`, ``[task]`` (with
``[task.trajectory]``) -> :class:`TaskSpec`, ``[redundancy]`` (with ``base_path``) ->
:class:`RedundancySpec`, ``[motors]`` -> :class:`MotorsSpec`, ``[controller]`` ->
:class:`ControllerSpec`, ``[dlcc]`` -> :class:`DlccSpec`, ``[paper]`` -> a :class:`Table`,
the optional ``[base_drive]`` -> :class:`BaseDriveSpec`; the whole file ->
:class:`ScenarioSpec`. Each spec reads and validates its own table in ``from_table`` (every
error names the field: ``[dlcc.tolerance] must be > 0 [m], found -1``), so each rule lives
once, and :meth:`Spec.to_table` writes it back (overrides are applied to that table and parsed
again, with the same rules and messages).

Specs compare by value and hash; :meth:`Spec.content_hash` is the sha256 of a canonical JSON of
the table (keys sorted, integers written as floats), stable across runs and machines.
:class:`MotionSpec` is the part of a scenario that shapes the desired motion.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .constraints import nonholonomic_kinds
from .controllers import ANTI_WINDUP_SCHEMES, CONTROLLERS, INTEGRAL_STARTS
from .dlcc import DESIGN_MODES, SEARCH_METHODS
from .errors import DlccError, ScenarioError, ShapeError, SizeLimitError
from .ghjb_controller import INPUT_MATRIX_MODES
from .limits import check_search_size
from .orientation import DEFAULT_ORIENTATION_TOLERANCE, TASK_AXES, expand_axes
from .robot import AXIS_VECTORS, BASE_TYPES
from .text import quote
from .trajectory import TRAJECTORY_KINDS

#: world axes a position task can follow (``[task] axes``)
POSITION_AXES = TASK_AXES[:3]


# --- plain values: canonical JSON and a frozen table ----------------------------------------


def plain(value: Any) -> Any:
    """``value`` as plain TOML-like data: specs and tables as dicts, tuples as lists."""
    if isinstance(value, Spec):
        return value.to_table()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _canonical(value: Any) -> Any:
    value = plain(value)
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_canonical(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def canonical_json(value: Any) -> str:
    """A canonical JSON text of ``value`` (keys sorted, no spaces, integers as floats, other
    values such as TOML dates as their text): equal values give equal texts."""
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"), default=str)


def content_hash(value: Any) -> str:
    """sha256 (hex) of :func:`canonical_json`: a stable name for a value's content."""
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()


class Table(Mapping):
    """A read-only, hashable table (``locked_joints``, trajectory parameters, ``[paper]``);
    equal when their canonical JSON is."""

    __slots__ = ("_data", "_key")

    def __init__(self, data: Mapping | None = None):
        self._data = {str(k): plain(v) for k, v in (data or {}).items()}
        self._key = canonical_json(self._data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(self._key)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Table):
            return self._key == other._key
        return isinstance(other, Mapping) and self._key == canonical_json(other)

    def __repr__(self) -> str:
        return f"Table({self._data!r})"


# --- a small validating reader --------------------------------------------------------------


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


class TableReader:
    """A TOML table with its dotted path, for messages; tracks which keys were read so that
    :meth:`finish` refuses the others (typos)."""

    def __init__(self, data: Any, path: str, source: str | None):
        if not isinstance(data, Mapping):
            raise ScenarioError(f"must be a table, found {type(data).__name__}", path, source)
        self.data = dict(data)
        self.path = path
        self.source = source
        self.used: set[str] = set()

    def _field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, self._field(key), self.source)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def _absent(self, key: str, required: bool, what: str) -> bool:
        """True (and the key marked as read) when ``key`` is absent and not required."""
        if key in self.data:
            return False
        if required:
            raise self.error(key, what)
        self.used.add(key)
        return True

    def table(self, key: str, required: bool = False) -> TableReader:
        if self._absent(key, required, "missing table"):
            return TableReader({}, self._field(key), self.source)
        self.used.add(key)
        return TableReader(self.data[key], self._field(key), self.source)

    def string(
        self,
        key: str,
        default: str | None = None,
        choices: Sequence[str] | None = None,
        required: bool = False,
    ) -> str | None:
        """A string, one of ``choices`` when given."""
        if self._absent(key, required, "missing"):
            return default
        value = self.raw(key)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, found {quote(value)}")
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}; found {quote(value)}")
        return value

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        required: bool = False,
        positive: bool = False,
        nonneg: bool = False,
        unit: str = "",
    ) -> float | None:
        """A finite number (not a boolean) in ``unit``, > 0 or >= 0 when asked."""
        u = _unit(unit)
        if self._absent(key, required, f"missing (a number{u})"):
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number{u}, found {quote(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, f"must be finite{u}, found {value}")
        if positive and not value > 0:
            raise self.error(key, f"must be > 0{u}, found {value:g}")
        if nonneg and value < 0:
            raise self.error(key, f"must be >= 0{u}, found {value:g}")
        return value

    def integer(self, key: str, default: int, *, minimum: int = 0) -> int:
        if self._absent(key, False, ""):
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, found {quote(value)}")
        if value < minimum:
            raise self.error(key, f"must be >= {minimum}, found {value}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        if self._absent(key, False, ""):
            return default
        value = self.raw(key)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, found {quote(value)}")
        return value

    def numbers(
        self,
        key: str,
        default: tuple[float, ...] | None = None,
        *,
        length: int | None = None,
        required: bool = False,
        positive: bool = False,
    ) -> tuple[float, ...] | None:
        """A list of finite numbers (of ``length`` entries, each > 0 when asked)."""
        if self._absent(key, required, "missing (a list of numbers)"):
            return default
        value = self.raw(key)
        if not isinstance(value, (list, tuple)) or not all(_is_number(v) for v in value):
            raise self.error(key, f"must be a list of numbers, found {quote(value)}")
        if length is not None and len(value) != length:
            raise self.error(key, f"must have {length} entries, found {len(value)}")
        out = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in out):
            raise self.error(key, f"must be finite, found {quote(value)}")
        if positive and not all(v > 0 for v in out):
            raise self.error(key, f"entries must be > 0, found {quote(value)}")
        return out

    def strings(self, key: str, default=(), *, required: bool = False) -> tuple[str, ...]:
        if self._absent(key, required, "missing (a list of strings)"):
            return tuple(default)
        value = self.raw(key)
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise self.error(key, f"must be a list of strings, found {quote(value)}")
        return tuple(value)

    def number_table(self, key: str) -> Table:
        """A table of numbers (``locked_joints``, ``initial_configuration``, ``lock``)."""
        sub = self.table(key)
        out = {k: sub.number(k) for k in list(sub.data)}
        sub.finish()
        return Table(out)

    def finish(self, optional: tuple[str, ...] = ()) -> None:
        """Reject keys that were never read (typos); ``optional`` names keys that are only read
        when present, so that the hint lists them too."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            valid = sorted(self.used | set(optional))
            raise self.error(
                unknown[0], f"unknown key; valid keys here: {', '.join(valid) or '(none)'}"
            )


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# --- specs ----------------------------------------------------------------------------------


class Spec:
    """Base of the table specs: :meth:`to_table` (the TOML table again, defaults written out),
    :meth:`canonical_json` and :meth:`content_hash`."""

    def to_table(self) -> dict[str, Any]:
        """The spec as a TOML-like table (``None`` values left out)."""
        out = {}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if value is not None and f.metadata.get("table", True):
                out[f.name] = plain(value)
        return out

    def canonical_json(self) -> str:
        return canonical_json(self.to_table())

    def content_hash(self) -> str:
        """sha256 (hex) of the canonical JSON of :meth:`to_table`."""
        return content_hash(self.to_table())


@dataclass(frozen=True)
class TrajectorySpec(Spec):
    """A trajectory table: ``type`` (a registered kind, :data:`TRAJECTORY_KINDS`) and its
    parameters, checked when built; ``field`` is where it sits (``task.trajectory``)."""

    type: str
    params: Table
    field: str = field(default="", compare=False, metadata={"table": False})

    def __post_init__(self) -> None:
        if not isinstance(self.params, Table):
            object.__setattr__(self, "params", Table(self.params))

    @classmethod
    def from_table(cls, t: TableReader) -> TrajectorySpec:
        kind = t.string("type", required=True, choices=TRAJECTORY_KINDS.names())
        return cls(kind, Table({k: v for k, v in t.data.items() if k != "type"}), t.path)

    def to_table(self) -> dict[str, Any]:
        return {"type": self.type, **plain(self.params)}


@dataclass(frozen=True)
class MetaSpec(Spec):
    """``[scenario]``: ``name`` (default: the file name) and a free ``description``."""

    name: str
    description: str = ""

    @classmethod
    def from_table(cls, t: TableReader, default_name: str) -> MetaSpec:
        out = cls(t.string("name", default_name), t.string("description", ""))
        t.finish()
        return out


@dataclass(frozen=True)
class RobotSpec(Spec):
    """``[robot]``: the model source, its base and end-effector frame, locked joints and the
    initial guess of the desired motion (values in rad or m)."""

    urdf: str
    base: str = "planar"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    ee_frame: str = "ee"
    locked_joints: Table = field(default_factory=Table)
    initial_configuration: Table = field(default_factory=Table)
    free_joints: tuple[str, ...] = ()
    mount: Table | None = None
    base_body: Table | None = None
    #: mesh references may leave the robot's folders (None = false, left out of the table)
    allow_outside_meshes: bool | None = None

    @classmethod
    def from_table(cls, t: TableReader, base_dir: str | Path | None = None) -> RobotSpec:
        urdf = t.string("urdf", required=True)
        urdf = str(Path(urdf).expanduser()) if urdf.startswith("~") else urdf
        if base_dir is not None and not urdf.startswith("erd:"):
            candidate = Path(base_dir) / urdf
            if candidate.exists() or "/" in urdf or urdf.endswith((".urdf", ".xacro")):
                urdf = str(candidate)
        base = t.string("base", "planar", choices=BASE_TYPES)
        axis_raw = t.raw("axis", "x")
        if isinstance(axis_raw, str):
            if axis_raw not in AXIS_VECTORS:
                valid = ", ".join(AXIS_VECTORS)
                raise t.error("axis", f"must be {valid} or a 3-vector, found {axis_raw!r}")
            axis = AXIS_VECTORS[axis_raw]
        else:
            axis = t.numbers("axis", length=3)
        out = cls(
            urdf,
            base,
            tuple(axis),
            t.string("ee_frame", "ee"),
            t.number_table("locked_joints"),
            t.number_table("initial_configuration"),
            t.strings("free_joints", ()),
            _mount(t) if t.has("mount") else None,
            _base_body(t, base) if t.has("base_body") else None,
            t.boolean("allow_outside_meshes", False) or None,
        )
        t.finish(optional=("mount", "base_body"))
        return out

    def load(self):
        """The :class:`~dlcc_pin.robot.RobotModel` this table describes."""
        from .robot import Mounting, base_body_inertia, load_robot, mount_placement

        body = self.base_body
        mounting = Mounting(
            mount=None if self.mount is None else mount_placement(**self.mount),
            base_inertia=None if body is None else base_body_inertia(**body),
            free_joints=self.free_joints or None,
            initial=dict(self.initial_configuration),
        )
        return load_robot(
            self.urdf,
            base=self.base,
            axis=self.axis,
            ee_frame=self.ee_frame,
            locked_joints=dict(self.locked_joints) or None,
            mounting=mounting,
            allow_outside_meshes=bool(self.allow_outside_meshes),
        )


def _mount(t: TableReader) -> Table:
    """``mount = { xyz = [m], rpy = [rad] }``: the URDF root link's placement on the base."""
    sub = t.table("mount")
    out = Table({
        "xyz": sub.numbers("xyz", (0.0, 0.0, 0.0), length=3),
        "rpy": sub.numbers("rpy", (0.0, 0.0, 0.0), length=3),
    })
    sub.finish()
    return out


def _base_body(t: TableReader, base: str) -> Table:
    """``base_body = { mass = kg, com = [m], inertia = [ixx, iyy, izz] kg m^2 }``."""
    if base == "fixed":
        raise t.error("base_body", "needs a moving base (base = 'planar' or 'prismatic')")
    sub = t.table("base_body")
    out = Table({
        "mass": sub.number("mass", required=True, nonneg=True, unit="kg"),
        "com": sub.numbers("com", (0.0, 0.0, 0.0), length=3),
        "inertia": sub.numbers("inertia", (0.0, 0.0, 0.0), length=3),
    })
    if any(v < 0 for v in out["inertia"]):
        raise sub.error("inertia", f"must be >= 0 [kg m^2], found {list(out['inertia'])}")
    sub.finish()
    return out


@dataclass(frozen=True)
class TaskSpec(Spec):
    """``[task]``: the world axes of the end-effector task, the non-redundant joints ``q_nr``
    (empty: the default) and the task trajectory X_d(t), optionally stretched in time by
    ``time_scale`` (with the base path: payload against cycle time) and moved in the world by
    ``offset`` [m] (placement maps).

    ``time_scale`` 1 and an all-zero ``offset`` are stored as ``None`` (no change), so that they
    leave the table, its hash and the motion spec as without them.
    """

    axes: tuple[str, ...]
    trajectory: TrajectorySpec | None
    joints: tuple[str, ...] = ()
    time_scale: float | None = None
    offset: tuple[float, ...] | None = None
    orientation: Table | None = None
    start_tolerance: float = 1e-3

    @classmethod
    def from_table(cls, t: TableReader) -> TaskSpec:
        axes = t.strings("axes", POSITION_AXES)
        full = expand_axes(axes)
        bad = [a for a in full if a not in TASK_AXES] if full else ["(empty)"]
        if bad or len(set(full)) != len(full):
            valid = ", ".join(TASK_AXES)
            raise t.error(
                "axes", f"must be distinct names among {valid} (or 'pose'); found {list(axes)}"
            )
        position = [a for a in full if a in POSITION_AXES]
        has_rotation = len(position) < len(full)
        trajectory = (
            TrajectorySpec.from_table(t.table("trajectory", required=True))
            if position or t.has("trajectory")
            else None
        )
        if has_rotation and not t.has("orientation"):
            raise t.error("orientation", "missing: orientation axes need a [task.orientation]")
        if t.has("orientation") and not has_rotation:
            raise t.error("orientation", "given, but the axes have no orientation row")
        orientation = _orientation(t, trajectory) if has_rotation else None
        scale = t.number("time_scale", 1.0, positive=True)
        offset = t.numbers("offset", None)
        if offset is not None and len(offset) != len(position):
            raise t.error(
                "offset",
                f"must have one entry per task axis ({', '.join(position)}) [m], found "
                f"{len(offset)}: {list(offset)}",
            )
        out = cls(
            axes,
            trajectory,
            t.strings("joints", ()),
            None if scale == 1.0 else scale,
            None if offset is None or not any(offset) else tuple(offset),
            orientation,
            t.number("start_tolerance", 1e-3, positive=True, unit="m"),
        )
        t.finish(optional=("trajectory", "orientation"))
        return out


_ORIENTATION_KEYS = ("value", "start", "end", "turn", "time_law", "duration")


def _rotation_value(sub: TableReader, key: str):
    """A rotation: [roll, pitch, yaw] [rad], a 3x3 matrix, or "initial" (the frame at the
    initial configuration); checked for shape here, for orthonormality when built."""
    value = sub.raw(key)
    if value == "initial" and key in ("value", "start"):
        return value
    arr = np.asarray(value, dtype=object)
    ok = arr.shape in ((3,), (3, 3)) and all(_is_number(v) for v in arr.ravel())
    if not ok:
        extra = ' or "initial"' if key in ("value", "start") else ""
        raise sub.error(
            key, f"must be [roll, pitch, yaw] [rad] or a 3x3 rotation matrix{extra}, "
            f"found {value!r}"
        )
    return value


def _orientation(t: TableReader, trajectory: TrajectorySpec | None) -> Table:
    """``[task.orientation]``: ``value`` (constant), or ``start`` and ``end`` / ``turn``
    (the SO(3) geodesic with ``time_law``); ``duration`` [s] only without a position
    trajectory (otherwise that trajectory's)."""
    sub = t.table("orientation")
    out: dict[str, Any] = {}
    if sub.has("value"):
        for k in ("start", "end", "turn"):
            if sub.has(k):
                raise sub.error(k, "give either value (constant) or start and end/turn")
        out["value"] = _rotation_value(sub, "value")
    else:
        if not sub.has("start"):
            raise sub.error("start", "missing: give value (constant) or start and end/turn")
        out["start"] = _rotation_value(sub, "start")
        if sub.has("end") == sub.has("turn"):
            raise sub.error("end", "give exactly one of end (an orientation) or turn (a "
                            "rotation in the start frame)")
        key = "end" if sub.has("end") else "turn"
        out[key] = _rotation_value(sub, key)
        out["time_law"] = sub.raw("time_law", "quintic")
    if trajectory is None:
        out["duration"] = sub.number("duration", required=True, positive=True, unit="s")
    sub.finish(optional=_ORIENTATION_KEYS)
    return Table(out)


def _joint_paths(t: TableReader) -> tuple[Table, ...]:
    """``[[redundancy.joint_path]]``: extra constraints sum_i w_i q_i = z_d(t) (paper Eq. 5):
    ``joint`` (weight 1) or ``weights``, and ``value`` or ``start``, ``end``, ``time_law``."""
    raw = t.raw("joint_path", [])
    if isinstance(raw, Mapping):
        raw = [raw]
    if not isinstance(raw, list):
        raise t.error("joint_path", f"must be an array of tables, found {raw!r}")
    out = []
    for i, item in enumerate(raw):
        sub = TableReader(item, f"{t._field('joint_path')}[{i}]", t.source)
        row: dict[str, Any] = {}
        if sub.has("joint") == sub.has("weights"):
            raise sub.error("joint", "give exactly one of joint (a name) or weights (a table)")
        if sub.has("joint"):
            row["weights"] = {sub.string("joint"): 1.0}
        else:
            weights = sub.number_table("weights")
            if not weights or any(v == 0 for v in weights.values()):
                raise sub.error("weights", f"must be non-zero numbers, found {dict(weights)}")
            row["weights"] = dict(weights)
        if sub.has("value"):
            for k in ("start", "end", "time_law"):
                if sub.has(k):
                    raise sub.error(k, "give either value (constant) or start and end")
            row["value"] = sub.number("value", unit="rad or m")
        else:
            row["start"] = sub.number("start", required=True, unit="rad or m")
            row["end"] = sub.number("end", required=True, unit="rad or m")
            row["time_law"] = sub.raw("time_law", "quintic")
        row["name"] = sub.string("name", f"joint_path{i + 1}" if len(raw) > 1 else "joint_path")
        sub.finish()
        out.append(Table(row))
    return tuple(out)


@dataclass(frozen=True)
class RedundancySpec(Spec):
    """``[redundancy]``: the constraints beyond the task (paper Eq. 4-5): a nonholonomic kind
    with its ``L0`` [m], coordinates driven along ``base_path``, coordinates held by ``lock``."""

    nonholonomic: str = "none"
    L0: float = 0.0
    base_coordinates: tuple[str, ...] = ()
    base_path: TrajectorySpec | None = None
    lock: Table = field(default_factory=Table)
    joint_path: tuple[Table, ...] = ()

    @classmethod
    def from_table(cls, t: TableReader) -> RedundancySpec:
        nonhol = t.string("nonholonomic", "none", choices=("none", *nonholonomic_kinds()))
        # L0 = 0 (the axle at F) is accepted: J_a is then regular only when the heading is
        # prescribed too; a singular J_a is refused with the reason when the motion is solved
        L0 = t.number("L0", 0.0, unit="m")
        if nonhol != "none" and not t.has("L0"):
            raise t.error("L0", "missing: the differential drive needs L0 [m] (axle to point F)")
        coords = t.strings("base_coordinates", ())
        path = TrajectorySpec.from_table(t.table("base_path")) if t.has("base_path") else None
        if path is not None and not coords:
            raise t.error("base_coordinates", "missing: which coordinates the base_path drives")
        if coords and path is None:
            raise t.error("base_path", "missing: base_coordinates are given but no base_path")
        out = cls(nonhol, L0, coords, path, t.number_table("lock"), _joint_paths(t))
        t.finish(optional=("base_path", "joint_path"))
        return out


@dataclass(frozen=True)
class MotorsSpec(Spec):
    """``[motors]``: DC-motor data of the ``q_nr`` joints (paper Eq. 32), or none (the URDF's
    limits); ``gear_ratio`` N turns motor-side data into joint-side ones.

    ``peak_torque`` (optional, with ``stall_torque``): tau_p per ``q_nr`` joint [N m], motor side
    like the stall torque, > 0; it caps the envelope at +-tau_p (None: the paper's Eq. 32 alone;
    URDF motors take their effort as the peak). ``torque_fraction`` (optional): f in (0, 1], one
    number for every checked motor or a list with one per ``q_nr`` joint; the envelope's stall
    and peak torques are multiplied by f (the no-load speed kept), None meaning 1.
    """

    stall_torque: tuple[float, ...] | None = None
    no_load_speed: tuple[float, ...] | None = None
    gear_ratio: float = 1.0
    joint_motors: Table = field(default_factory=Table)
    unactuated: tuple[str, ...] = ()
    peak_torque: tuple[float, ...] | None = None
    torque_fraction: float | tuple[float, ...] | None = None
    #: joint friction (dlcc_pin.friction): "urdf" (its <dynamics>, zero where absent) or
    #: "none"; viscous_friction / coulomb_friction override it by joint name
    friction: str = "urdf"
    viscous_friction: Table = field(default_factory=Table)
    coulomb_friction: Table = field(default_factory=Table)
    friction_smoothing: float = 0.01
    friction_feedforward: bool = True
    #: reflected rotor inertia per joint name [kg m^2 or kg] (Pinocchio's armature)
    armature: Table = field(default_factory=Table)

    @classmethod
    def from_table(cls, t: TableReader) -> MotorsSpec:
        stall = t.numbers("stall_torque", positive=True)
        speed = t.numbers("no_load_speed", positive=True)
        peak = t.numbers("peak_torque", positive=True)
        fraction = _torque_fraction(t)
        gear = t.number("gear_ratio", 1.0, positive=True)
        sub = t.table("joint_motors")
        joint_motors = Table({
            k: sub.numbers(k, length=2, positive=True) for k in list(sub.data)
        })
        sub.finish()
        unactuated = t.strings("unactuated", ())
        friction = (
            t.string("friction", "urdf", choices=("urdf", "none")),
            _joint_coefficients(t, "viscous_friction"),
            _joint_coefficients(t, "coulomb_friction"),
            t.number("friction_smoothing", 0.01, positive=True, unit="rad/s or m/s"),
            t.boolean("friction_feedforward", True),
            _joint_coefficients(t, "armature"),
        )
        t.finish()
        if (stall is None) != (speed is None):
            raise ScenarioError(
                "give both stall_torque and no_load_speed, or neither (URDF limits)",
                t.path,
                t.source,
            )
        if stall is not None and len(stall) != len(speed):
            raise ScenarioError(
                f"stall_torque has {len(stall)} entries, no_load_speed {len(speed)}",
                t.path,
                t.source,
            )
        if peak is not None and stall is None:
            raise t.error(
                "peak_torque",
                "needs stall_torque and no_load_speed: with the URDF limits the peak torque is "
                "the URDF effort (a maximum); lower it with torque_fraction",
            )
        if peak is not None and len(peak) != len(stall):
            raise t.error(
                "peak_torque",
                f"must have one entry per motor, as stall_torque ({len(stall)}), found "
                f"{len(peak)}",
            )
        return cls(stall, speed, gear, joint_motors, unactuated, peak, fraction, *friction)


def _joint_coefficients(t: TableReader, key: str) -> Table:
    """``[motors] viscous_friction`` / ``coulomb_friction`` / ``armature``: joint name ->
    coefficient >= 0 [N m s/rad or N s/m; N m or N; kg m^2 or kg]."""
    table = t.number_table(key)
    for name, value in table.items():
        if not (math.isfinite(value) and value >= 0.0):
            raise t.error(key, f"{name}: must be a finite number >= 0, found {value:g}")
    return table


def _torque_fraction(t: TableReader) -> float | tuple[float, ...] | None:
    """``[motors] torque_fraction``: a number in (0, 1] or a list of them (one per ``q_nr``
    joint, its length checked where the joints are known); None when absent."""
    key = "torque_fraction"
    if not t.has(key):
        t.used.add(key)
        return None
    raw = t.raw(key)
    listed = isinstance(raw, (list, tuple))
    values = t.numbers(key) if listed else (t.number(key),)
    if listed and not values:
        raise t.error(key, "must be a number in (0, 1] or a non-empty list of them, found []")
    bad = [v for v in values if not 0.0 < v <= 1.0]
    if bad:
        raise t.error(
            key,
            f"must be in (0, 1] (a fraction of the motor's torque), found {bad[0]:g}",
        )
    return values if listed else values[0]


#: range of a weight Q or R given as a number, and largest entry of a list or matrix (beyond it
#: the Riccati equation and the eigenvalue checks overflow)
WEIGHT_RANGE = (1e-12, 1e12)


def _weight(t: TableReader, key: str, default: float | None, *, definite: bool):
    """Q or R: ``"auto"`` (None: scaled by Bryson's rule, :mod:`dlcc_pin.weights`), a number
    > 0, a list (the diagonal) or a symmetric matrix (rows as tuples); positive definite when
    ``definite`` (R: the control cost must be invertible), else positive semi-definite (Q)."""
    if not t.has(key):
        t.used.add(key)
        return default
    value = t.raw(key)
    if value == "auto":
        return None
    if _is_number(value):
        if not (math.isfinite(value) and value > 0):
            raise t.error(key, f"must be > 0, found {value}")
        if not WEIGHT_RANGE[0] <= value <= WEIGHT_RANGE[1]:
            low, high = WEIGHT_RANGE
            raise t.error(key, f"must be in [{low:g}, {high:g}], found {value:g}")
        return float(value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim not in (1, 2) or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise t.error(key, f"must be a number, a list (diagonal) or a matrix, found {quote(value)}")
    if np.max(np.abs(arr)) > WEIGHT_RANGE[1]:
        raise t.error(
            key, f"entries must be at most {WEIGHT_RANGE[1]:g} in size, found {quote(value)}"
        )
    if arr.ndim == 2 and (arr.shape[0] != arr.shape[1] or not np.allclose(arr, arr.T)):
        raise t.error(key, f"must be a symmetric square matrix, found {quote(value)}")
    eig = arr if arr.ndim == 1 else np.linalg.eigvalsh(arr)
    scale = float(np.max(np.abs(eig)))
    if definite and not np.min(eig) > 1e-12 * scale:
        raise t.error(
            key,
            f"must be positive definite (a singular {key} has no inverse in the control law); "
            f"eigenvalues {', '.join(f'{e:.3g}' for e in np.sort(eig))}",
        )
    if not definite and (np.min(eig) < -1e-12 * scale or not scale > 0):
        raise t.error(
            key,
            f"must be positive semi-definite and not zero; eigenvalues "
            f"{', '.join(f'{e:.3g}' for e in np.sort(eig))}",
        )
    return tuple(float(v) for v in arr) if arr.ndim == 1 else tuple(map(tuple, arr.tolist()))


def _domain(t: TableReader):
    if not t.has("domain"):
        return None
    raw = t.raw("domain")
    if raw == "motion":  # measured from the LQR start's closed loop (dlcc_pin.scenario)
        return raw
    if not isinstance(raw, (list, tuple)) or not all(
        isinstance(r, (list, tuple)) and len(r) == 2 and all(_is_number(v) for v in r)
        for r in raw
    ):
        raise t.error("domain", f"must be \"motion\" or a list of [low, high] pairs, found "
                      f"{quote(raw)}")
    domain = tuple((float(a), float(b)) for a, b in raw)
    if not all(math.isfinite(v) for pair in domain for v in pair):
        raise t.error("domain", f"must be finite, found {quote(raw)}")
    if any(not a < b for a, b in domain):
        raise t.error("domain", f"each pair needs low < high, found {quote(raw)}")
    return domain


#: ``[controller]`` keys every type reads: its type, the design mode, the feed-forward and the
#: integral action (``Controller.spec_keys`` adds a type's own)
CONTROLLER_COMMON_KEYS = frozenset({
    "type", "payload_aware", "design", "identification_error", "feedforward", "integral",
    "integral_time", "integral_start", "anti_windup",
})


def controller_keys(kind: str) -> set[str]:
    """The ``[controller]`` keys of the registered type ``kind``: the common ones, its
    ``spec_keys`` and its ``extra_keys``."""
    cls = CONTROLLERS.get(kind)
    return (set(CONTROLLER_COMMON_KEYS) | set(getattr(cls, "spec_keys", ()))
            | set(getattr(cls, "extra_keys", {})))


def _controller_extra(t: TableReader, cls) -> Table:
    """A registered controller's own keys (``extra_keys``: name -> default), each of its
    default's kind (a number, a boolean, a string or a list) when given."""
    out = {}
    for key, default in dict(getattr(cls, "extra_keys", {})).items():
        if not t.has(key):
            t.used.add(key)
            out[key] = default
            continue
        value = t.raw(key)
        kinds = ((bool, "a boolean") if isinstance(default, bool) else
                 ((int, float), "a number") if _is_number(default) else
                 (str, "a string") if isinstance(default, str) else
                 ((list, tuple), "a list") if isinstance(default, (list, tuple)) else
                 (object, "a value"))
        if not isinstance(value, kinds[0]) or (kinds[1] == "a number" and isinstance(value, bool)):
            raise t.error(key, f"must be {kinds[1]} (default {default!r}), found {quote(value)}")
        out[key] = value
    return Table(out)


@dataclass(frozen=True)
class ControllerSpec(Spec):
    """``[controller]``: the type (a registered controller, :data:`CONTROLLERS`) and the keys
    of every type (each registered class reads the ones it uses in ``from_spec``)."""

    type: str = "ghjb"
    #: None (the file gives none, or "auto"): scaled by Bryson's rule (dlcc_pin.weights)
    Q: Any = None
    R: Any = None
    basis_degrees: tuple[int, ...] = (2,)
    #: None: the default box; "motion": the LQR start's measured error envelope (x margin)
    domain: tuple[tuple[float, float], ...] | str | None = None
    domain_frame: str = "error"
    tol: float = 1e-2
    max_iter: int = 50
    quadrature: str = "auto"
    design_times: tuple[float, ...] = (0.0,)
    payload_aware: bool = False
    feedforward: bool = True
    input_matrix: str = "auto"
    kp: float = 400.0
    kd: float | None = None
    integral: bool = True
    integral_time: float | None = None
    integral_start: str = "settled"
    anti_windup: str = "clamp"
    design: str = "once"
    identification_error: float = 0.0
    quadrature_check: bool = True
    quadrature_tol: float = 1e-2
    quadrature_max_nodes: int = 2**17
    recover: bool = True
    domain_margin: float = 3.0
    #: the chosen type's own keys (its ``extra_keys``), name -> value
    extra: Table = field(default_factory=Table)

    @classmethod
    def from_table(cls, t: TableReader) -> ControllerSpec:
        kind = t.string("type", "ghjb", choices=CONTROLLERS.names())
        extra = _controller_extra(t, CONTROLLERS.get(kind))
        Q, R = _weight(t, "Q", None, definite=False), _weight(t, "R", None, definite=True)
        raw_degrees = t.numbers("basis_degrees", (2.0,))
        if any(d != int(d) for d in raw_degrees):
            raise t.error("basis_degrees", f"must be integers, found {list(raw_degrees)}")
        degrees = tuple(int(d) for d in raw_degrees)
        if not degrees or any(d < 1 for d in degrees):
            raise t.error("basis_degrees", f"must be positive integers, found {list(degrees)}")
        out = cls(
            kind,
            Q,
            R,
            degrees,
            _domain(t),
            t.string("domain_frame", "error", choices=("error", "absolute")),
            t.number("tol", 1e-2, positive=True),
            t.integer("max_iter", 50, minimum=1),
            t.string("quadrature", "auto", choices=("auto", "gauss", "sparse", "sobol")),
            t.numbers("design_times", (0.0,)),
            t.boolean("payload_aware", False),
            t.boolean("feedforward", True),
            t.string("input_matrix", "auto", choices=("auto", *INPUT_MATRIX_MODES)),
            t.number("kp", 400.0, positive=True, unit="1/s^2"),
            t.number("kd", None, positive=True, unit="1/s"),
            t.boolean("integral", True),
            t.number("integral_time", None, positive=True, unit="s"),
            t.string("integral_start", "settled", choices=INTEGRAL_STARTS),
            t.string("anti_windup", "clamp", choices=ANTI_WINDUP_SCHEMES),
            t.string("design", "once", choices=DESIGN_MODES),
            t.number("identification_error", 0.0),
            t.boolean("quadrature_check", True),
            t.number("quadrature_tol", 1e-2, positive=True),
            t.integer("quadrature_max_nodes", 2**17, minimum=1),
            t.boolean("recover", True),
            t.number("domain_margin", 3.0, positive=True),
        )
        t.finish(optional=("domain",))
        own = controller_keys(kind)
        foreign = [k for k in t.data if k not in own]
        if foreign:
            raise t.error(
                foreign[0],
                f"{kind} does not read this key (another controller type's); the keys of "
                f"{kind}: {', '.join(sorted(own))}",
            )
        out = replace(out, extra=extra)
        out._check(t)
        return out

    def to_table(self) -> dict[str, Any]:
        """The table of this type's keys only (the common ones, its ``spec_keys`` and its
        own ``extra`` keys, flattened), so that another type's defaults do not enter the
        content hash."""
        out = super().to_table()
        keep = controller_keys(self.type) if self.type in CONTROLLERS else set(out)
        table = {k: v for k, v in out.items() if k in keep and k != "extra"}
        table.update(plain(dict(self.extra)))
        return table

    def _check(self, t: TableReader) -> None:
        """The rules between keys of the table."""
        if self.design == "identified" and self.payload_aware:
            raise t.error(
                "design",
                "'identified' designs the feedback once and identifies the payload for the "
                "feed-forward; payload_aware = true redesigns everything for the exact payload: "
                "choose one",
            )
        if not -1.0 < self.identification_error <= 10.0 or not math.isfinite(
            self.identification_error
        ):
            raise t.error(
                "identification_error",
                f"must be a relative error in (-1, 10], found {self.identification_error}",
            )
        if not self.design_times:
            raise t.error("design_times", "must list at least one time [s]")
        if not self.feedforward and not CONTROLLERS.get(self.type).optional_feedforward:
            uses = ", ".join(CONTROLLERS.names(lambda c: c.optional_feedforward))
            raise t.error(
                "feedforward",
                f"{self.type} always includes the inverse dynamics; feedforward = false "
                f"applies to {uses}",
            )
        if self.input_matrix == "design" and len(self.design_times) != 1:
            raise t.error(
                "input_matrix",
                "'design' evaluates the GHJB law on the frozen model of one design time; "
                f"design_times lists {len(self.design_times)}",
            )
        if self.domain_frame == "absolute" and self.domain == "motion":
            raise t.error(
                "domain_frame",
                "'absolute' needs a box of absolute states; \"motion\" measures a box of errors",
            )
        if self.domain_frame == "absolute" and self.domain is None:
            raise t.error(
                "domain_frame",
                "'absolute' needs an explicit domain (the default box is a box of errors)",
            )


@dataclass(frozen=True)
class DlccSpec(Spec):
    """``[dlcc]``: the tolerance alpha [m] (paper Eq. 31), the orientation tolerance [rad] of a
    task with orientation rows, the payload search [kg] and the time grids [s] of the
    simulation and of the desired motion.

    ``orientation_tolerance`` is stored as None when the file does not give it (the default
    :data:`~dlcc_pin.orientation.DEFAULT_ORIENTATION_TOLERANCE` applies; tables and hashes of
    scenarios without it are unchanged); :attr:`orientation_tolerance_rad` is the value used.
    """

    tolerance: float
    precision: float = 0.01
    method: str = "bisection"
    m_min: float = 0.0
    m_max: float = 200.0
    strict_torque: bool = False
    dt: float | str = "auto"
    dt_max: float = 0.0025
    motion_dt: float = 0.005
    monotone_check: int = 0
    orientation_tolerance: float | None = None

    @property
    def orientation_tolerance_rad(self) -> float:
        """The orientation tolerance in use [rad] (the default when not given)."""
        if self.orientation_tolerance is None:
            return DEFAULT_ORIENTATION_TOLERANCE
        return self.orientation_tolerance

    @classmethod
    def from_table(cls, t: TableReader) -> DlccSpec:
        tolerance = t.number("tolerance", required=True, positive=True, unit="m")
        precision = t.number("precision", 0.01, positive=True, unit="kg")
        method = t.string("method", "bisection", choices=SEARCH_METHODS)
        m_min = t.number("m_min", 0.0, nonneg=True, unit="kg")
        m_max = t.number("m_max", 200.0, positive=True, unit="kg")
        if m_max <= m_min:
            raise t.error("m_max", f"must exceed m_min = {m_min:g} kg, found {m_max:g}")
        strict = t.boolean("strict_torque", False)
        if t.has("dt") and t.data["dt"] == "auto":
            t.used.add("dt")
            dt = "auto"
        else:
            dt = t.number("dt", None, positive=True, unit="s") or "auto"
        out = cls(
            tolerance,
            precision,
            method,
            m_min,
            m_max,
            strict,
            dt,
            t.number("dt_max", 0.0025, positive=True, unit="s"),
            t.number("motion_dt", 0.005, positive=True, unit="s"),
            t.integer("monotone_check", 0, minimum=0),
            _orientation_tolerance(t),
        )
        t.finish(optional=("dt",))
        try:  # the size of the search, before anything runs (dlcc_pin.limits)
            check_search_size(precision, m_min, m_max, method, out.monotone_check)
        except SizeLimitError as exc:
            raise t.error(exc.field, str(exc)) from None
        return out


def _orientation_tolerance(t: TableReader) -> float | None:
    """``[dlcc] orientation_tolerance`` [rad]: finite, > 0, at most pi (None when absent)."""
    value = t.number("orientation_tolerance", None, positive=True, unit="rad")
    if value is not None and value > math.pi:
        raise t.error(
            "orientation_tolerance",
            f"must be at most pi rad (the angle of a rotation never exceeds it), found {value:g}",
        )
    return value


def _paper(top: TableReader) -> Table:
    paper = top.raw("paper", {})
    if not isinstance(paper, Mapping):
        raise top.error("paper", "must be a table of reference values")
    if "dlcc_kg" in paper and not (
        _is_number(paper["dlcc_kg"]) and math.isfinite(paper["dlcc_kg"]) and paper["dlcc_kg"] >= 0
    ):
        found = paper["dlcc_kg"]
        raise top.error("paper.dlcc_kg", f"must be a finite number >= 0 [kg], found {quote(found)}")
    return Table(paper)


#: the keys of ``[base_drive]`` by base: a differential drive's wheels, a rail's drive
_WHEEL_MOTOR_KEYS = ("stall_torque", "no_load_speed", "gear_ratio", "peak_torque")
_WHEEL_KEYS = ("wheel_radius", "track_width", *_WHEEL_MOTOR_KEYS, "wheel_left", "wheel_right")
_RAIL_KEYS = ("force_limit", "stall_force", "no_load_speed")


@dataclass(frozen=True)
class BaseDriveSpec(Spec):
    """``[base_drive]``: the base's own drive (:class:`~dlcc_pin.actuators.BaseDrive`).

    A differential drive (``[robot] base = "planar"`` with ``[redundancy] nonholonomic =
    "differential_drive"``): ``wheel_radius`` and ``track_width`` [m] and the wheel motors'
    motor-side ``stall_torque`` [N m], ``no_load_speed`` [rad/s], ``gear_ratio`` (default 1) and
    optional ``peak_torque`` [N m], for both wheels, overridden per wheel by the tables
    ``wheel_left`` / ``wheel_right`` (the same four keys). A rail (``base = "prismatic"``):
    ``force_limit`` [N], and/or the force-speed line ``stall_force`` [N], ``no_load_speed``
    [m/s]. The table is named ``base_drive`` because ``[robot] base`` is already the base's
    type. Absent keys are None (left out of the table and its hash).
    """

    wheel_radius: float | None = None
    track_width: float | None = None
    stall_torque: float | None = None
    no_load_speed: float | None = None
    gear_ratio: float | None = None
    peak_torque: float | None = None
    wheel_left: Table | None = None
    wheel_right: Table | None = None
    force_limit: float | None = None
    stall_force: float | None = None

    @classmethod
    def from_table(cls, t: TableReader, base: str, nonholonomic: str) -> BaseDriveSpec:
        """Read ``[base_drive]`` for a robot with base ``base`` and nonholonomic kind
        ``nonholonomic`` (the keys of the other base kind are refused with the reason)."""
        if base == "fixed":
            raise ScenarioError(
                "a fixed base has no drive: [base_drive] needs base = 'planar' (a differential "
                "drive) or 'prismatic' (a rail)", t.path, t.source)
        wheels = base == "planar"
        mine, other = (_WHEEL_KEYS, _RAIL_KEYS) if wheels else (_RAIL_KEYS, _WHEEL_KEYS)
        for key in t.data:
            if key in other and key not in mine:
                what = ("a rail's key (base = 'prismatic')" if wheels else
                        "a differential drive's key (base = 'planar')")
                raise t.error(key, f"is {what}; this {base} base takes {', '.join(mine)}")
        if wheels:
            values = {k: t.number(k, positive=True, unit=u) for k, u in (
                ("wheel_radius", "m"), ("track_width", "m"), ("stall_torque", "N m"),
                ("no_load_speed", "rad/s"), ("gear_ratio", ""), ("peak_torque", "N m"))}
            for w in ("wheel_left", "wheel_right"):
                values[w] = _wheel_motor(t, w) if t.has(w) else None
            t.finish(optional=("wheel_left", "wheel_right"))
            out = cls(**values)
            out._check_wheels(t, nonholonomic)
        else:
            values = {k: t.number(k, positive=True, unit=u) for k, u in (
                ("force_limit", "N"), ("stall_force", "N"), ("no_load_speed", "m/s"))}
            t.finish()
            out = cls(**values)
            if (out.stall_force is None) != (out.no_load_speed is None):
                key = "no_load_speed" if out.no_load_speed is None else "stall_force"
                raise t.error(key, "missing: a rail's force-speed line needs both stall_force "
                              "[N] and no_load_speed [m/s]")
            if out.force_limit is None and out.stall_force is None:
                raise t.error("force_limit", "missing: a rail's drive needs force_limit [N] "
                              "(or stall_force [N] and no_load_speed [m/s])")
        return out

    def _check_wheels(self, t: TableReader, nonholonomic: str) -> None:
        if nonholonomic != "differential_drive":
            raise ScenarioError(
                "wheels need [redundancy] nonholonomic = 'differential_drive' (the no-slip "
                "constraint with L0): without it the planar base has no wheels to carry its "
                "forces", t.path, t.source)
        for key, unit in (("wheel_radius", "m"), ("track_width", "m")):
            if getattr(self, key) is None:
                raise t.error(key, f"missing (a number [{unit}])")
        for w in ("wheel_left", "wheel_right"):
            motor = self.wheel_motor(w)
            for key, unit in (("stall_torque", "N m"), ("no_load_speed", "rad/s")):
                if motor[key] is None:
                    raise t.error(key, f"missing: the wheel motors' {key} [{unit}] (motor side; "
                                  f"here for both wheels, or in [{t.path}.{w}])")

    def wheel_motor(self, wheel: str) -> dict[str, float | None]:
        """A wheel's motor-side data (``wheel_left`` / ``wheel_right`` over the shared keys;
        ``gear_ratio`` 1 when not given)."""
        own = getattr(self, wheel) or {}
        out = {k: own.get(k, getattr(self, k)) for k in _WHEEL_MOTOR_KEYS}
        out["gear_ratio"] = 1.0 if out["gear_ratio"] is None else out["gear_ratio"]
        return out

    def build(self, L0: float):
        """The :class:`~dlcc_pin.actuators.BaseDrive` (``L0`` [m]: ``[redundancy] L0``)."""
        from .actuators import WHEELS, BaseDrive

        if self.wheel_radius is None:
            return BaseDrive.rail(self.force_limit, self.stall_force, self.no_load_speed)
        motors = {}
        for w in WHEELS:
            m = self.wheel_motor(w)
            motors[w] = tuple(m[k] for k in _WHEEL_MOTOR_KEYS)
        return BaseDrive.differential(self.wheel_radius, self.track_width, L0, motors)


def _wheel_motor(t: TableReader, wheel: str) -> Table:
    """``[base_drive.wheel_left]`` / ``wheel_right``: one wheel's motor keys."""
    sub = t.table(wheel)
    out = {k: sub.number(k, positive=True, unit=u) for k, u in (
        ("stall_torque", "N m"), ("no_load_speed", "rad/s"), ("gear_ratio", ""),
        ("peak_torque", "N m"))}
    sub.finish()
    return Table({k: v for k, v in out.items() if v is not None})


@dataclass(frozen=True)
class MotionSpec(Spec):
    """Everything that shapes the desired motion (paper Eq. 3-8): the robot table (model,
    base, frame, locked joints, initial guess), the task table (axes, trajectory), the
    redundancy table (base path, locks, nonholonomic kind and L0) and the grid step
    ``motion_dt`` [s]. A key added to one of these tables is part of it automatically. Two
    scenarios with equal motion specs have the same desired motion."""

    robot: RobotSpec
    task: TaskSpec
    redundancy: RedundancySpec
    motion_dt: float


@dataclass(frozen=True)
class ScenarioSpec(Spec):
    """A whole scenario file: one spec per table (see the module docstring)."""

    scenario: MetaSpec
    robot: RobotSpec
    task: TaskSpec
    redundancy: RedundancySpec
    motors: MotorsSpec
    controller: ControllerSpec
    dlcc: DlccSpec
    paper: Table = field(default_factory=Table)
    base_drive: BaseDriveSpec | None = None
    #: the optional ``[uncertainty]`` (a :class:`dlcc_pin.uncertainty.UncertaintySpec`)
    uncertainty: Spec | None = None

    @classmethod
    def from_table(
        cls, data: Mapping, source: str | None = None, base_dir: str | Path | None = None
    ) -> ScenarioSpec:
        """Validate a scenario given as a dictionary (the TOML's content); relative robot
        files are relative to ``base_dir``."""
        top = TableReader(data, "", source)
        name = Path(source).stem if source else "scenario"
        out = cls(
            MetaSpec.from_table(top.table("scenario"), name),
            RobotSpec.from_table(top.table("robot", required=True), base_dir),
            TaskSpec.from_table(top.table("task", required=True)),
            RedundancySpec.from_table(top.table("redundancy")),
            MotorsSpec.from_table(top.table("motors")),
            ControllerSpec.from_table(top.table("controller")),
            DlccSpec.from_table(top.table("dlcc")),
            _paper(top),
        )
        if top.has("base_drive"):  # after [robot] and [redundancy]: its keys depend on them
            drive = BaseDriveSpec.from_table(
                top.table("base_drive"), out.robot.base, out.redundancy.nonholonomic)
            out = replace(out, base_drive=drive)
        if top.has("uncertainty"):  # its module reads this one's TableReader: found at run time
            table = importlib.import_module("dlcc_pin.uncertainty").UncertaintySpec
            out = replace(out, uncertainty=table.from_table(top.table("uncertainty")))
        top.finish(optional=("base_drive", "uncertainty"))
        return out

    def motion_spec(self) -> MotionSpec:
        """The part of the scenario that shapes the desired motion (:class:`MotionSpec`)."""
        return MotionSpec(self.robot, self.task, self.redundancy, self.dlcc.motion_dt)


# --- building a trajectory from its spec ----------------------------------------------------

_NUMBER_PARAMS = {"duration", "side", "base_travel", "ee_corner_radius", "corner_radius"}
_POINT_PARAMS = {"start", "end", "E0", "Ef", "base_goal"}
_LIST_PARAMS = {"durations"}


def _check_parameter_types(spec: TrajectorySpec, source: str | None) -> None:
    """Name the parameter when a trajectory parameter has the wrong type."""
    for key, value in spec.params.items():
        where = f"{spec.field}.{key}"
        if key in _NUMBER_PARAMS and not _is_number(value):
            raise ScenarioError(f"must be a number, found {quote(value)}", where, source)
        if key in _POINT_PARAMS | _LIST_PARAMS and not (
            isinstance(value, list) and value and all(_is_number(v) for v in value)
        ):
            raise ScenarioError(f"must be a list of numbers, found {quote(value)}", where, source)
        if key == "waypoints" and not (
            isinstance(value, list)
            and len(value) >= 2
            and all(isinstance(w, list) and all(_is_number(v) for v in w) for w in value)
        ):
            raise ScenarioError(
                f"must be a list of at least two points (lists of numbers), found {quote(value)}",
                where,
                source,
            )


def build_trajectory(
    spec: TrajectorySpec, source: str | None, dim: int | None = None, part: str = "ee"
):
    """Build a trajectory from its spec (the registered kind's ``from_spec``); wraps every
    parameter error with the field name (the scenario's key, not the class's argument)."""
    kind = TRAJECTORY_KINDS.get(spec.type, f"{spec.field}.type", source)
    keys = {arg: key for key, arg in getattr(kind, "scenario_keys", {}).items()}
    _check_parameter_types(spec, source)
    bad = f"bad parameters for a {spec.type} trajectory"
    try:
        traj = kind.from_spec(dict(spec.params), part)
    except KeyError as exc:
        raise ScenarioError(
            f"missing parameter {exc.args[0]!r} for a {spec.type} trajectory", spec.field, source
        ) from exc
    except (TypeError, ValueError) as exc:
        if isinstance(exc, DlccError):
            raise _trajectory_error(exc, spec, keys, source) from exc
        raise ScenarioError(f"{bad}: {exc}", spec.field, source) from exc
    except DlccError as exc:
        raise _trajectory_error(exc, spec, keys, source) from exc
    if dim is not None and traj.dim != dim:
        raise ScenarioError(
            f"trajectory has {traj.dim} coordinates, expected {dim}", spec.field, source
        )
    return traj


def _trajectory_error(exc: DlccError, spec: TrajectorySpec, keys: dict, source) -> ScenarioError:
    """A package error of a trajectory class, placed at the scenario key it comes from."""
    if isinstance(exc, ScenarioError):
        inner = keys.get(exc.field, exc.field)
        where = f"{spec.field}.{inner}" if inner else spec.field
        return ScenarioError(exc.message, where, source)
    if isinstance(exc, ShapeError):
        inner = keys.get(exc.name, exc.name)
        return ScenarioError(
            f"expected shape {exc.expected}, found {exc.found}", f"{spec.field}.{inner}", source
        )
    return ScenarioError(str(exc), spec.field, source)


__all__ = [
    "POSITION_AXES",
    "BaseDriveSpec",
    "ControllerSpec",
    "DlccSpec",
    "MetaSpec",
    "MotionSpec",
    "MotorsSpec",
    "RedundancySpec",
    "RobotSpec",
    "ScenarioSpec",
    "Spec",
    "Table",
    "TableReader",
    "TaskSpec",
    "TrajectorySpec",
    "build_trajectory",
    "canonical_json",
    "content_hash",
    "plain",
]
