"""Scenario files (TOML): parse, validate field by field, and build the DLCC problem.

The format is documented in ``docs/scenario.md``; every error names the offending field, e.g.
``scenarios/x.toml: [dlcc.tolerance] must be > 0 [m], found -1``. Relative paths (the URDF) are
relative to the scenario file.

Data flow: :func:`load_scenario` -> :class:`Scenario` (plain validated values) ->
:func:`build_study` -> :class:`Study` (robot, constraints, desired motion, reduced model, motors,
controller factory, :class:`~dlcc_pin.dlcc.DlccProblem`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .constraints import CONSTRAINT_KINDS, ConstraintSet, FrameTask, nonholonomic_kinds
from .controllers import CONTROLLERS, Controller
from .dlcc import SEARCH_METHODS, DlccProblem, DlccResult, find_dlcc
from .errors import DlccError, RobotFileNotFoundError, ScenarioError, ShapeError
from .motion import DesiredMotion, solve_desired_motion
from .motor import MotorEnvelope
from .reduced import ReducedModel
from .robot import BASE_TYPES, RobotModel, load_robot
from .trajectory import TRAJECTORY_KINDS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


# --- a small validating reader --------------------------------------------------------------


class _Table:
    """A TOML table with its dotted path, for messages; tracks which keys were read."""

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

    def table(self, key: str, required: bool = False) -> _Table:
        if key not in self.data:
            if required:
                raise self.error(key, "missing table")
            self.used.add(key)
            return _Table({}, self._field(key), self.source)
        self.used.add(key)
        return _Table(self.data[key], self._field(key), self.source)

    def string(
        self, key: str, default: str | None = None, choices=None, required: bool = False
    ) -> str | None:
        if key not in self.data:
            if required:
                raise self.error(key, "missing")
            self.used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, found {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}; found {value!r}")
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
        if key not in self.data:
            if required:
                raise self.error(key, f"missing (a number{f' [{unit}]' if unit else ''})")
            self.used.add(key)
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(
                key, f"must be a number{f' [{unit}]' if unit else ''}, found {value!r}"
            )
        value = float(value)
        u = f" [{unit}]" if unit else ""
        if not math.isfinite(value):
            raise self.error(key, f"must be finite{u}, found {value}")
        if positive and not value > 0:
            raise self.error(key, f"must be > 0{u}, found {value:g}")
        if nonneg and value < 0:
            raise self.error(key, f"must be >= 0{u}, found {value:g}")
        return value

    def integer(self, key: str, default: int, *, minimum: int = 0) -> int:
        if key not in self.data:
            self.used.add(key)
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, found {value!r}")
        if value < minimum:
            raise self.error(key, f"must be >= {minimum}, found {value}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        if key not in self.data:
            self.used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, found {value!r}")
        return value

    def numbers(
        self,
        key: str,
        default=None,
        *,
        length: int | None = None,
        required: bool = False,
        positive: bool = False,
    ) -> list[float] | None:
        if key not in self.data:
            if required:
                raise self.error(key, "missing (a list of numbers)")
            self.used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise self.error(key, f"must be a list of numbers, found {value!r}")
        if length is not None and len(value) != length:
            raise self.error(key, f"must have {length} entries, found {len(value)}")
        out = [float(v) for v in value]
        if not all(math.isfinite(v) for v in out):
            raise self.error(key, f"must be finite, found {value!r}")
        if positive and not all(v > 0 for v in out):
            raise self.error(key, f"entries must be > 0, found {value!r}")
        return out

    def strings(self, key: str, default=None, *, required: bool = False) -> list[str] | None:
        if key not in self.data:
            if required:
                raise self.error(key, "missing (a list of strings)")
            self.used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(key, f"must be a list of strings, found {value!r}")
        return list(value)

    def finish(self, optional: tuple[str, ...] = ()) -> None:
        """Reject keys that were never read (typos); ``optional`` names keys that are only read
        when present, so that the hint lists them too."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            valid = sorted(self.used | set(optional))
            raise self.error(
                unknown[0], f"unknown key; valid keys here: {', '.join(valid) or '(none)'}"
            )


# --- the validated scenario -----------------------------------------------------------------


@dataclass(frozen=True)
class TrajectorySpec:
    """A trajectory description: ``type`` plus its parameters (validated when built)."""

    type: str
    params: dict
    field: str


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``docs/scenario.md`` for every field)."""

    name: str
    source: str | None
    description: str
    # robot
    robot: str
    base: str
    axis: tuple[float, float, float]
    ee_frame: str
    locked_joints: dict
    q0: dict
    # task and redundancy resolution
    task_axes: tuple[str, ...]
    task_trajectory: TrajectorySpec
    base_path_coordinates: tuple[str, ...]
    base_path: TrajectorySpec | None
    nonholonomic: str
    L0: float
    extra_locks: dict
    nonredundant: tuple[str, ...]
    # motors
    stall_torque: tuple[float, ...] | None
    no_load_speed: tuple[float, ...] | None
    gear_ratio: float
    # controller
    controller: str
    Q: Any
    R: Any
    basis_degrees: tuple[int, ...]
    domain: tuple[tuple[float, float], ...] | None
    domain_frame: str
    ghjb_tol: float
    ghjb_max_iter: int
    quadrature: str
    design_times: tuple[float, ...]
    payload_aware: bool
    feedforward: bool
    kp: float
    kd: float | None
    # DLCC
    tolerance: float
    precision: float
    method: str
    m_min: float
    m_max: float
    strict_torque: bool
    dt: float | str
    dt_max: float
    motion_dt: float
    monotone_check: int
    paper: dict = field(default_factory=dict)
    input_matrix: str = "actual"

    def with_overrides(self, **changes) -> Scenario:
        """A copy with some fields changed (e.g. from the command line)."""
        unknown = set(changes) - set(self.__dataclass_fields__)
        if unknown:
            raise ScenarioError(f"unknown scenario field(s): {', '.join(sorted(unknown))}")
        out = replace(self, **changes)
        out.validate()
        return out

    def validate(self) -> None:
        """Check the value ranges and combinations that parsing checks (for overrides)."""

        def bad(field_name: str, message: str) -> ScenarioError:
            return ScenarioError(message, field_name, self.source)

        for name in (
            "tolerance",
            "precision",
            "m_max",
            "gear_ratio",
            "ghjb_tol",
            "dt_max",
            "motion_dt",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise bad(_FIELD_NAMES.get(name, name), f"must be a number > 0, found {value!r}")
        if not (isinstance(self.dt, str) and self.dt == "auto") and not (
            isinstance(self.dt, (int, float)) and self.dt > 0
        ):
            raise bad("dlcc.dt", f'must be a number > 0 [s] or "auto", found {self.dt!r}')
        if not self.m_min >= 0 or not self.m_max > self.m_min:
            raise bad("dlcc.m_min", f"need 0 <= m_min < m_max, found {self.m_min}, {self.m_max}")
        CONTROLLERS.get(self.controller, "controller.type", self.source)
        if self.method not in SEARCH_METHODS:
            valid = ", ".join(SEARCH_METHODS)
            raise bad("dlcc.method", f"must be one of {valid}; found {self.method!r}")
        if not self.design_times:
            raise bad("controller.design_times", "must list at least one time [s]")
        if not self.feedforward and not CONTROLLERS.get(self.controller).optional_feedforward:
            raise bad(
                "controller.feedforward",
                f"{self.controller} always includes the inverse dynamics; feedforward = false "
                "applies to "
                + ", ".join(CONTROLLERS.names(lambda c: c.optional_feedforward)),
            )
        if self.input_matrix not in ("actual", "design"):
            raise bad(
                "controller.input_matrix",
                f"must be one of actual, design; found {self.input_matrix!r}",
            )
        if self.input_matrix == "design" and len(self.design_times) != 1:
            raise bad(
                "controller.input_matrix",
                "'design' evaluates the GHJB law on the frozen model of one design time; "
                f"design_times lists {len(self.design_times)}",
            )
        if self.domain_frame == "absolute" and self.domain is None:
            raise bad(
                "controller.domain_frame",
                "'absolute' needs an explicit domain (the default box is a box of errors)",
            )
        if "dlcc_kg" in self.paper and (
            isinstance(self.paper["dlcc_kg"], bool)
            or not isinstance(self.paper["dlcc_kg"], (int, float))
        ):
            raise bad("paper.dlcc_kg", f"must be a number [kg], found {self.paper['dlcc_kg']!r}")


_FIELD_NAMES = {
    "tolerance": "dlcc.tolerance",
    "precision": "dlcc.precision",
    "m_max": "dlcc.m_max",
    "gear_ratio": "motors.gear_ratio",
    "ghjb_tol": "controller.tol",
    "dt_max": "dlcc.dt_max",
    "motion_dt": "dlcc.motion_dt",
}


def _prefixed(exc: DlccError, prefix: str) -> DlccError:
    """The same exception (type, attributes and message kept) located at ``prefix`` (printed
    before its message, :meth:`DlccError.located`)."""
    return exc.located(prefix)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (errors name the file and the field)."""
    path = Path(path)
    src = str(path)
    if not path.exists():
        raise ScenarioError(f"scenario file not found: {path}")
    text = path.read_text()
    if not text.strip():
        raise ScenarioError("the scenario file is empty", source=src)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source=src) from exc
    return parse_scenario(data, source=src, base_dir=path.parent)


def parse_scenario(
    data: Mapping, *, source: str | None = None, base_dir: str | Path | None = None
) -> Scenario:
    """Validate a scenario given as a dictionary (the TOML's content)."""
    top = _Table(data, "", source)
    meta = top.table("scenario")
    name = meta.string("name", Path(source).stem if source else "scenario")
    description = meta.string("description", "")
    meta.finish()

    rob = top.table("robot", required=True)
    robot_src = rob.string("urdf", required=True)
    robot_src = str(Path(robot_src).expanduser()) if robot_src.startswith("~") else robot_src
    if base_dir is not None and not robot_src.startswith("erd:"):
        candidate = Path(base_dir) / robot_src
        if candidate.exists() or "/" in robot_src or robot_src.endswith((".urdf", ".xacro")):
            robot_src = str(candidate)
    base = rob.string("base", "planar", choices=BASE_TYPES)
    axis_raw = rob.raw("axis", "x")
    if isinstance(axis_raw, str):
        if axis_raw not in ("x", "y", "z"):
            raise rob.error("axis", f"must be x, y, z or a 3-vector, found {axis_raw!r}")
        axis = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[axis_raw]
    else:
        rob.data["axis"] = axis_raw
        axis = tuple(rob.numbers("axis", length=3))
    ee_frame = rob.string("ee_frame", "ee")
    locked = _number_table(rob, "locked_joints")
    q0 = _number_table(rob, "initial_configuration")
    rob.finish()

    task = top.table("task", required=True)
    axes = tuple(task.strings("axes", ["x", "y", "z"]))
    bad = [a for a in axes if a not in ("x", "y", "z")] if axes else ["(empty)"]
    if bad or len(set(axes)) != len(axes):
        raise task.error("axes", f"must be distinct names among x, y, z; found {list(axes)}")
    task_traj = _trajectory_spec(task.table("trajectory", required=True))
    nonred = tuple(task.strings("joints", []))
    task.finish()

    red = top.table("redundancy")
    nonhol = red.string("nonholonomic", "none", choices=("none", *nonholonomic_kinds()))
    L0 = red.number("L0", 0.0, unit="m")
    if nonhol == "differential_drive" and red.has("L0") and L0 == 0.0:
        raise red.error(
            "L0",
            "must be non-zero: with the axle at F the no-slip row cannot "
            "fix the heading (J_a would be singular)",
        )
    if nonhol == "differential_drive" and not red.has("L0"):
        raise red.error("L0", "missing: the differential drive needs L0 [m] (axle to point F)")
    path_coords = tuple(red.strings("base_coordinates", []))
    base_path = _trajectory_spec(red.table("base_path")) if red.has("base_path") else None
    if base_path is not None and not path_coords:
        raise red.error("base_coordinates", "missing: which coordinates the base_path drives")
    if path_coords and base_path is None:
        raise red.error("base_path", "missing: base_coordinates are given but no base_path")
    extra = _number_table(red, "lock")
    red.finish(optional=("base_path",))

    mot = top.table("motors")
    stall = mot.numbers("stall_torque", positive=True)
    speed = mot.numbers("no_load_speed", positive=True)
    gear = mot.number("gear_ratio", 1.0, positive=True)
    mot.finish()
    if (stall is None) != (speed is None):
        raise ScenarioError(
            "give both stall_torque and no_load_speed, or neither (URDF limits)", "motors", source
        )
    if stall is not None and len(stall) != len(speed):
        raise ScenarioError(
            f"stall_torque has {len(stall)} entries, no_load_speed {len(speed)}", "motors", source
        )

    ctl = top.table("controller")
    controller = ctl.string("type", "ghjb", choices=CONTROLLERS.names())
    Q = _weight(ctl, "Q", 1.0)
    R = _weight(ctl, "R", 1e-4)
    raw_degrees = ctl.numbers("basis_degrees", [2.0])
    if any(d != int(d) for d in raw_degrees):
        raise ctl.error("basis_degrees", f"must be integers, found {raw_degrees}")
    degrees = tuple(int(d) for d in raw_degrees)
    if not degrees or any(d < 1 for d in degrees):
        raise ctl.error("basis_degrees", f"must be positive integers, found {list(degrees)}")
    domain = None
    if ctl.has("domain"):
        raw = ctl.raw("domain")
        if not isinstance(raw, list) or not all(
            isinstance(r, list) and len(r) == 2 and all(isinstance(v, (int, float)) for v in r)
            for r in raw
        ):
            raise ctl.error("domain", f"must be a list of [low, high] pairs, found {raw!r}")
        domain = tuple((float(a), float(b)) for a, b in raw)
        if any(not a < b for a, b in domain):
            raise ctl.error("domain", f"each pair needs low < high, found {raw!r}")
    domain_frame = ctl.string("domain_frame", "error", choices=("error", "absolute"))
    tol = ctl.number("tol", 1e-2, positive=True)
    max_iter = ctl.integer("max_iter", 50, minimum=1)
    quad = ctl.string("quadrature", "auto", choices=("auto", "gauss", "sobol"))
    design_times = tuple(ctl.numbers("design_times", [0.0]))
    aware = ctl.boolean("payload_aware", True)
    feedforward = ctl.boolean("feedforward", True)
    input_matrix = ctl.string("input_matrix", "actual", choices=("actual", "design"))
    kp = ctl.number("kp", 400.0, positive=True, unit="1/s^2")
    kd = ctl.number("kd", None, positive=True, unit="1/s")
    ctl.finish(optional=("domain",))

    dl = top.table("dlcc")
    tolerance = dl.number("tolerance", required=True, positive=True, unit="m")
    precision = dl.number("precision", 0.01, positive=True, unit="kg")
    method = dl.string("method", "bisection", choices=SEARCH_METHODS)
    m_min = dl.number("m_min", 0.0, nonneg=True, unit="kg")
    m_max = dl.number("m_max", 200.0, positive=True, unit="kg")
    if m_max <= m_min:
        raise dl.error("m_max", f"must exceed m_min = {m_min:g} kg, found {m_max:g}")
    strict = dl.boolean("strict_torque", False)
    if dl.has("dt") and dl.data["dt"] == "auto":
        dl.used.add("dt")
        dt = "auto"
    else:
        dt = dl.number("dt", None, positive=True, unit="s") or "auto"
    dt_max = dl.number("dt_max", 0.0025, positive=True, unit="s")
    motion_dt = dl.number("motion_dt", 0.005, positive=True, unit="s")
    mono = dl.integer("monotone_check", 0, minimum=0)
    dl.finish(optional=("dt",))

    paper = top.raw("paper", {})
    if not isinstance(paper, Mapping):
        raise top.error("paper", "must be a table of reference values")
    top.finish()

    sc = Scenario(
        name=name,
        source=source,
        description=description,
        robot=robot_src,
        base=base,
        axis=axis,
        ee_frame=ee_frame,
        locked_joints=locked,
        q0=q0,
        task_axes=axes,
        task_trajectory=task_traj,
        base_path_coordinates=path_coords,
        base_path=base_path,
        nonholonomic=nonhol,
        L0=L0,
        extra_locks=extra,
        nonredundant=nonred,
        stall_torque=None if stall is None else tuple(stall),
        no_load_speed=None if speed is None else tuple(speed),
        gear_ratio=gear,
        controller=controller,
        Q=Q,
        R=R,
        basis_degrees=degrees,
        domain=domain,
        domain_frame=domain_frame,
        ghjb_tol=tol,
        ghjb_max_iter=max_iter,
        quadrature=quad,
        design_times=design_times,
        payload_aware=aware,
        feedforward=feedforward,
        input_matrix=input_matrix,
        kp=kp,
        kd=kd,
        tolerance=tolerance,
        precision=precision,
        method=method,
        m_min=m_min,
        m_max=m_max,
        strict_torque=strict,
        dt=dt,
        dt_max=dt_max,
        motion_dt=motion_dt,
        monotone_check=mono,
        paper=dict(paper),
    )
    sc.validate()
    return sc


def _number_table(t: _Table, key: str) -> dict:
    sub = t.table(key)
    out = {}
    for k in list(sub.data):
        out[k] = sub.number(k)
    sub.finish()
    return out


def _weight(t: _Table, key: str, default: float):
    if not t.has(key):
        t.used.add(key)
        return default
    value = t.raw(key)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not value > 0:
            raise t.error(key, f"must be > 0, found {value}")
        return float(value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise t.error(
            key, f"must be a number, a list (diagonal) or a matrix, found {value!r}"
        ) from None
    if arr.ndim not in (1, 2) or not np.all(np.isfinite(arr)):
        raise t.error(key, f"must be a number, a list (diagonal) or a matrix, found {value!r}")
    return arr.tolist()


def _trajectory_spec(t: _Table) -> TrajectorySpec:
    kind = t.string("type", required=True, choices=TRAJECTORY_KINDS.names())
    params = {k: v for k, v in t.data.items() if k != "type"}
    return TrajectorySpec(kind, params, t.path)


_NUMBER_PARAMS = {"duration", "side", "base_travel", "ee_corner_radius", "corner_radius"}
_POINT_PARAMS = {"start", "end", "E0", "Ef", "base_goal"}
_LIST_PARAMS = {"durations"}


def _check_parameter_types(spec: TrajectorySpec, source: str | None) -> None:
    """Name the parameter when a trajectory parameter has the wrong type."""

    def is_number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    for key, value in spec.params.items():
        where = f"{spec.field}.{key}"
        if key in _NUMBER_PARAMS and not is_number(value):
            raise ScenarioError(f"must be a number, found {value!r}", where, source)
        if key in _POINT_PARAMS | _LIST_PARAMS and not (
            isinstance(value, list) and value and all(is_number(v) for v in value)
        ):
            raise ScenarioError(f"must be a list of numbers, found {value!r}", where, source)
        if key == "waypoints" and not (
            isinstance(value, list)
            and len(value) >= 2
            and all(isinstance(w, list) and all(is_number(v) for v in w) for w in value)
        ):
            raise ScenarioError(
                f"must be a list of at least two points (lists of numbers), found {value!r}",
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
    try:
        traj = kind.from_spec(dict(spec.params), part)
    except KeyError as exc:
        raise ScenarioError(
            f"missing parameter {exc.args[0]!r} for a {spec.type} trajectory", spec.field, source
        ) from exc
    except TypeError as exc:
        raise ScenarioError(
            f"bad parameters for a {spec.type} trajectory: {exc}", spec.field, source
        ) from exc
    except ScenarioError as exc:
        inner = keys.get(exc.field, exc.field)
        where = f"{spec.field}.{inner}" if inner else spec.field
        raise ScenarioError(exc.message, where, source) from exc
    except ShapeError as exc:
        inner = keys.get(exc.name, exc.name)
        raise ScenarioError(
            f"expected shape {exc.expected}, found {exc.found}", f"{spec.field}.{inner}", source
        ) from exc
    except DlccError as exc:
        raise ScenarioError(str(exc), spec.field, source) from exc
    except ValueError as exc:  # e.g. float("abc") on a parameter of the wrong type
        raise ScenarioError(
            f"bad parameters for a {spec.type} trajectory: {exc}", spec.field, source
        ) from exc
    if dim is not None and traj.dim != dim:
        raise ScenarioError(
            f"trajectory has {traj.dim} coordinates, expected {dim}", spec.field, source
        )
    return traj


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
        sc = self.scenario
        kwargs = {
            "precision": sc.precision,
            "method": sc.method,
            "m_min": sc.m_min,
            "m_max": sc.m_max,
            "monotone_check": sc.monotone_check,
        }
        kwargs.update(overrides)
        return find_dlcc(self.problem, progress=progress, **kwargs)


def _controller_factory(sc: Scenario) -> Callable[[ReducedModel], Controller]:
    cls = CONTROLLERS.get(sc.controller, "controller.type", sc.source)
    spec = SimpleNamespace(
        type=sc.controller,
        Q=sc.Q,
        R=sc.R,
        basis_degrees=sc.basis_degrees,
        domain=sc.domain,
        domain_frame=sc.domain_frame,
        tol=sc.ghjb_tol,
        max_iter=sc.ghjb_max_iter,
        quadrature=sc.quadrature,
        design_times=sc.design_times,
        payload_aware=sc.payload_aware,
        feedforward=sc.feedforward,
        input_matrix=sc.input_matrix,
        kp=sc.kp,
        kd=sc.kd,
    )
    return lambda design: cls.from_spec(spec, design)


def build_study(sc: Scenario, *, motion: DesiredMotion | None = None) -> Study:
    """Load the robot, stack the constraints, solve the desired motion, build the problem.

    Raises package errors with the scenario field (robot, frame) or the time and place (an
    unreachable target, a singular J_a).
    """
    try:
        robot = load_robot(
            sc.robot,
            base=sc.base,
            axis=sc.axis,
            ee_frame=sc.ee_frame,
            locked_joints=sc.locked_joints or None,
        )
    except DlccError as exc:
        kind = getattr(exc, "kind", None)
        field = {"frame": "robot.ee_frame", "joint": "robot.locked_joints"}.get(kind, "robot")
        if isinstance(exc, RobotFileNotFoundError):
            field = "robot.urdf"
        _prefixed(exc, f"{sc.source or 'scenario'}: [{field}] ")
        raise
    try:
        return _build(sc, robot, motion)
    except ScenarioError:
        raise
    except DlccError as exc:
        _prefixed(exc, f"{sc.source or 'scenario'}: ")
        raise


def _build(sc: Scenario, robot: RobotModel, motion: DesiredMotion | None) -> Study:
    src = sc.source
    ee_traj = build_trajectory(sc.task_trajectory, src, len(sc.task_axes), "ee")
    task = CONSTRAINT_KINDS.get("frame_task").from_spec({"axes": sc.task_axes}, ee_traj)
    cons = [task]
    if sc.base_path is not None:
        base_traj = build_trajectory(sc.base_path, src, len(sc.base_path_coordinates), "base")
        if abs(base_traj.duration - ee_traj.duration) > 1e-9:
            raise ScenarioError(
                f"lasts {base_traj.duration:g} s but the task trajectory lasts "
                f"{ee_traj.duration:g} s; they must match",
                sc.base_path.field,
                src,
            )
        _check_names(robot, sc.base_path_coordinates, "redundancy.base_coordinates", src)
        params = {"coordinates": sc.base_path_coordinates, "name": "base_path"}
        cons.append(CONSTRAINT_KINDS.get("coordinate_path").from_spec(params, base_traj))
    if sc.extra_locks:
        _check_names(robot, tuple(sc.extra_locks), "redundancy.lock", src)
        params = {
            "coordinates": tuple(sc.extra_locks),
            "values": tuple(sc.extra_locks.values()),
            "name": "locked",
        }
        cons.append(CONSTRAINT_KINDS.get("coordinate_path").from_spec(params))
    if sc.nonholonomic != "none":
        kind = CONSTRAINT_KINDS.get(sc.nonholonomic, "redundancy.nonholonomic", src)
        if kind.requires_base is not None and robot.base.kind != kind.requires_base:
            raise ScenarioError(
                f"a {sc.nonholonomic.replace('_', ' ')} needs robot.base = "
                f"{kind.requires_base!r}",
                "redundancy.nonholonomic",
                src,
            )
        cons.append(kind.from_spec({"L0": sc.L0}))
    cset = ConstraintSet(robot, cons)
    q0 = robot.neutral()
    _check_names(robot, tuple(sc.q0), "robot.initial_configuration", src)
    for k, v in sc.q0.items():
        q0[robot.index(k)] = v
    if motion is None:
        motion = solve_desired_motion(cset, q0, ee_traj.duration, sc.motion_dt)
    nonred = sc.nonredundant or _default_nonredundant(robot, cset)
    _check_names(robot, nonred, "task.joints", src)
    empty = ReducedModel(robot, motion, nonred, cset)
    motors = _motors(sc, robot, empty)
    factory = _controller_factory(sc)
    problem = DlccProblem(
        empty,
        task,
        motors,
        factory,
        tolerance=sc.tolerance,
        payload_aware=sc.payload_aware,
        strict_torque=sc.strict_torque,
        dt=sc.dt,
        dt_max=sc.dt_max,
    )
    return Study(sc, robot, cset, task, motion, empty, motors, factory, problem)


def _check_names(robot: RobotModel, names, field_name: str, source) -> None:
    for n in names:
        if n not in robot.coordinate_names:
            raise ScenarioError(
                f"unknown coordinate {n!r}; valid: {', '.join(robot.coordinate_names)}",
                field_name,
                source,
            )


def _default_nonredundant(robot: RobotModel, cset: ConstraintSet) -> tuple[str, ...]:
    """Coordinates no extra or nonholonomic constraint touches."""
    used: set[int] = set()
    for c in cset.constraints:
        if c.kind != "task":
            coords = c.coordinates(robot)
            if coords:
                used |= set(coords)
    return tuple(n for i, n in enumerate(robot.coordinate_names) if i not in used)


def _motors(sc: Scenario, robot: RobotModel, empty: ReducedModel) -> MotorEnvelope:
    names = empty.nonredundant
    if sc.stall_torque is not None:
        if len(sc.stall_torque) != len(names):
            raise ScenarioError(
                f"{len(sc.stall_torque)} motors given for {len(names)} joints ({', '.join(names)})",
                "motors.stall_torque",
                sc.source,
            )
        return MotorEnvelope.from_gear(
            sc.stall_torque, sc.no_load_speed, sc.gear_ratio, names=names
        )
    eff = robot.effort_limits()[empty.idx_nr]
    vel = robot.velocity_limits()[empty.idx_nr]
    for n, e, v in zip(names, eff, vel, strict=True):
        if not (math.isfinite(e) and e > 0 and math.isfinite(v) and v > 0):
            raise ScenarioError(
                f"joint {n!r} has no usable URDF limits (effort {e}, velocity "
                f"{v}); give [motors] stall_torque and no_load_speed",
                "motors",
                sc.source,
            )
    return MotorEnvelope(eff * sc.gear_ratio, vel / sc.gear_ratio, names)


@dataclass
class CheckReport:
    """Outcome of :func:`check_scenario`: one line per check; ``error`` is the first failure."""

    lines: list[str]
    ok: bool
    error: str | None = None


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
        lines.append(
            f"ok  non-redundant joints {', '.join(study.empty.nonredundant)}; motors "
            f"stall {study.motors.stall_torque.tolist()} N m, no-load "
            f"{study.motors.no_load_speed.tolist()} rad/s"
        )
        ol = study.problem.open_loop_bound()
        if not ol.feasible_at_zero:
            raise DlccError(
                f"the empty robot already exceeds the motor envelope along the "
                f"desired motion ({ol.joint} at t = {ol.time:.3f} s): no payload "
                "is feasible"
            )
        where = (
            f" ({ol.joint} at t = {ol.time:.3f} s)"
            if ol.joint is not None
            else " (no torque limit binds along the motion)"
        )
        lines.append(f"ok  open-loop bound {ol.mass_kg:.3f} kg{where}")
        ctrl = study.controller_factory(study.empty)
        lines.append(f"ok  controller {ctrl.name} designed on the empty robot")
        return CheckReport(lines, True)
    except DlccError as exc:
        return CheckReport(lines, False, str(exc))


__all__ = [
    "CONTROLLERS",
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
