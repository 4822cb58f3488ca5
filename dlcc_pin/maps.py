"""DLCC maps: a grid of scenario variants, one DLCC search per point, kept in an append-only store.

A map answers the questions asked after a first DLCC: *how much can it carry if the cycle is
20 % faster*, *where should the task sit*, *which tolerance can we afford*. Data flow:

``--set`` texts -> :func:`parse_axis` -> :class:`Axis` (a field and its values: a list
``V1,V2,...`` or a range ``START:STOP:N``) -> :func:`plan_map` -> :class:`MapPlan` (the scenario's
text and the grid of :class:`MapPoint`, each with its :func:`point_key`) -> :func:`run_map` on an
engine (:class:`SerialEngine` here, :class:`~dlcc_pin.dask_backend.DaskEngine` for Dask) -> one
:class:`PointResult` per point, appended to ``sweep.jsonl`` by :class:`PointStore` the moment it
arrives -> :func:`write_map_outputs` (``sweep.json``, ``sweep.md``, ``sweep.csv``,
``sweep.png``, written together, whole or not at all).

A worker receives the scenario's *text* and a point's overrides (small, picklable values), never
heavy objects, and builds its own study with :func:`evaluate_point`. A point is identified by
:func:`point_key`, a hash of the scenario text, the point's overrides and the package version: a
rerun into the same folder reuses every stored point with the same key. The key reads the bytes
of the one URDF (or xacro) file the scenario's robot is loaded from (:func:`robot_files_digest`;
an example-robot-data name is resolved to its file), so an edited URDF makes new points; it does
not read the files that one pulls in (meshes, included xacro files, ``package://`` resources):
after editing those, use a new output folder.

Error rows: a point whose search fails (no feasible payload, an unreachable motion) is a
deterministic outcome and is stored and reused (``error_kind = "dlcc"``); a point whose worker
died or raised an unexpected exception (``"worker"``, ``"exception"``) is stored too, so that
nothing is dropped, but computed again on the next run.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .errors import DlccError, ScenarioError

#: error kinds of a :class:`PointResult`; the first is reused on resume, the others recomputed
ERROR_KINDS = ("dlcc", "worker", "exception", "version")
REUSED_ERROR_KINDS = ("dlcc",)

JSONL_NAME = "sweep.jsonl"


def _version() -> str:
    from ._version import __version__

    return __version__


# --- the grid ----------------------------------------------------------------------------------


def parse_value(text: str) -> Any:
    """A command-line value as TOML reads it (number, boolean, list, quoted string); any other
    text is taken as a bare string (``controller=lqr``)."""
    from .scenario import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _split_top_level(text: str) -> list[str]:
    """``text`` split at the commas outside brackets and quotes (``[0, 1],[1, 2]`` -> 2 parts)."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def _tidy(value: float) -> float:
    """A grid value rounded to 12 significant digits (``0.30000000000000004`` -> ``0.3``), so
    that the same range always gives the same keys and readable tables."""
    return float(f"{value:.12g}")


@dataclass(frozen=True)
class Axis:
    """One varied field and its values, in order.

    ``field`` is what the sweep's overrides accept (a scenario field such as ``tolerance``, or
    ``trajectory.KEY`` for a trajectory parameter).
    """

    field: str
    values: tuple

    @property
    def numeric(self) -> bool:
        """Every value is a number (not a boolean): the axis can be drawn to scale."""
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


def parse_axis(text: str) -> Axis:
    """``FIELD=V1,V2,...`` or ``FIELD=START:STOP:N`` (N evenly spaced values, both ends
    included, like ``numpy.linspace``) -> :class:`Axis`.

    Raises:
        ScenarioError: no ``=``, an empty field or value, a malformed range, a repeated value.
    """
    where = f"--set {text}"
    if "=" not in text:
        raise ScenarioError("expects FIELD=V1,V2,... or FIELD=START:STOP:N", where)
    name, raw = (s.strip() for s in text.split("=", 1))
    if not name:
        raise ScenarioError("the field name is empty", where)
    if not raw:
        raise ScenarioError("no value given", where)
    parts = raw.split(":")
    if len(parts) == 3 and not raw.lstrip().startswith(("[", '"', "'")):
        start, stop, count = (parse_value(p.strip()) for p in parts)

        def is_number(v) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        if not (is_number(start) and is_number(stop)):
            raise ScenarioError(
                f"a range needs numbers START:STOP:N, found {parts[0]!r} and {parts[1]!r}", where
            )
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ScenarioError(
                f"N of START:STOP:N must be an integer >= 1, found {parts[2]!r}", where
            )
        if count == 1 and start != stop:
            raise ScenarioError("a range of N = 1 value needs START = STOP", where)
        grid = [_tidy(v) for v in np.linspace(float(start), float(stop), count)]
        if isinstance(start, int) and isinstance(stop, int) and all(v.is_integer() for v in grid):
            values = tuple(int(v) for v in grid)
        else:
            values = tuple(grid)
    else:
        values = tuple(parse_value(p) for p in _split_top_level(raw))
        if any(isinstance(v, str) and not v for v in values):
            raise ScenarioError("an empty value in the list", where)
    seen: list = []
    for v in values:
        if v in seen:
            raise ScenarioError(f"the value {v!r} is listed twice", where)
        seen.append(v)
    return Axis(name, values)


@dataclass(frozen=True)
class MapPoint:
    """One point of a map: the value of each varied field (in the order of the axes)."""

    values: tuple[tuple[str, Any], ...]

    @property
    def overrides(self) -> dict:
        """The point as ``{field: value}``."""
        return dict(self.values)

    @property
    def name(self) -> str:
        """``field=value, ...`` (``as given`` for the scenario itself)."""
        return ", ".join(f"{k}={_show(v)}" for k, v in self.values) or "as given"


def _show(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def grid(axes: Sequence[Axis]) -> list[MapPoint]:
    """Every combination of the axes' values (the last axis varies fastest); no axes give the
    single point ``as given``."""
    names = [a.field for a in axes]
    for n in names:
        if names.count(n) > 1:
            raise ScenarioError(
                "the field is varied twice; give its values in one --set", f"--set {n}"
            )
    combos = itertools.product(*(a.values for a in axes)) if axes else [()]
    return [MapPoint(tuple(zip(names, combo, strict=True))) for combo in combos]


_INDEXED = re.compile(r"^(?P<field>[^\[\]]+)\[(?P<index>\d+)\]$")


def variant_of(overrides: Mapping[str, Any], sc=None) -> dict:
    """A point's flat ``{field: value}`` as :func:`dlcc_pin.sweep.apply_variant` reads it:
    ``trajectory.KEY`` entries gathered into one ``trajectory`` table, and ``FIELD[i]`` entries
    (one component of a vector field, e.g. ``task.offset[0]``) written into the scenario
    ``sc``'s value of ``FIELD`` (zeros for an unset ``task.offset``)."""
    out: dict = {}
    parts: dict[str, dict[int, Any]] = {}
    for key, value in overrides.items():
        m = _INDEXED.match(key)
        if m:
            parts.setdefault(m["field"], {})[int(m["index"])] = value
        elif key.startswith("trajectory."):
            out.setdefault("trajectory", {})[key.split(".", 1)[1]] = value
        else:
            out[key] = value
    for name, entries in parts.items():
        if sc is None:
            raise ScenarioError("a component FIELD[i] needs the scenario", f"--set {name}")
        vector = list(_current_vector(sc, name))
        for i, value in sorted(entries.items()):
            if i >= len(vector):
                raise ScenarioError(
                    f"index {i} out of range: the value has {len(vector)} entries ({vector})",
                    f"--set {name}[{i}]",
                )
            vector[i] = value
        if name.startswith("trajectory."):
            out.setdefault("trajectory", {})[name.split(".", 1)[1]] = vector
        else:
            out[name] = vector
    return out


def _current_vector(sc, name: str) -> list:
    """The scenario's value of the vector field ``name`` (flat name, ``table.key`` or
    ``trajectory.KEY``)."""
    from .scenario import FLAT_FIELDS

    if name.startswith("trajectory."):
        value = sc.task_trajectory.params.get(name.split(".", 1)[1])
    else:
        table, _, key = name.partition(".")
        if name in FLAT_FIELDS:
            table, key = FLAT_FIELDS[name]
        value = sc.to_table().get(table, {}).get(key)
        if value is None and (table, key) == ("task", "offset"):
            value = [0.0] * len(sc.task_axes)
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(
            f"is not a list in the scenario (found {value!r}): no FIELD[i]", f"--set {name}"
        )
    return list(value)


def point_key(
    scenario_text: str,
    overrides: Mapping[str, Any],
    version: str | None = None,
    robot_files: str = "",
) -> str:
    """The identity of a map point: the first 20 hex digits of
    :func:`dlcc_pin.spec.content_hash` (sha256 of a canonical JSON: keys sorted, integers
    written as floats) of the scenario text, the point's overrides, the package version and
    ``robot_files`` (:func:`robot_files_digest` of the point's robot: an edited URDF is a new
    point, never a stale reused one)."""
    from .spec import content_hash

    return content_hash(
        {
            "scenario": scenario_text,
            "overrides": dict(overrides),
            "version": _version() if version is None else version,
            "robot_files": robot_files,
        }
    )[:20]


def robot_files_digest(sc) -> str:
    """sha256 of the bytes of the URDF (or xacro) file a scenario's robot is read from (its
    inertias, limits and geometry shape the DLCC); ``""`` where the source cannot be resolved
    (the build then reports it)."""
    from .cache import files_digest
    from .robot import resolve_robot_source

    try:
        path, _ = resolve_robot_source(sc.robot)
    except DlccError:
        return ""
    return files_digest([path])


# --- the plan ----------------------------------------------------------------------------------


def scenario_from_text(text: str, source: str | None, base_dir: str | None):
    """The :class:`~dlcc_pin.scenario.Scenario` in ``text`` (a TOML document); relative robot
    paths are relative to ``base_dir``, errors name ``source``."""
    from .scenario import parse_scenario, tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML: {exc}", source=source) from exc
    return parse_scenario(data, source=source, base_dir=base_dir)


@dataclass(frozen=True)
class MapPlan:
    """What to compute: the scenario (its text, where it came from) and the grid.

    Attributes:
        scenario_text: the scenario file's content (sent to every worker).
        source: the file name, for messages; base_dir: its folder (robot paths are relative
            to it: workers on other machines need the same files at the same paths).
        axes: the varied fields; points: their grid; keys: :func:`point_key` of each point.
        version: the package version that the keys include.
        paper_kg: the scenario's ``[paper] dlcc_kg`` (a reference line in ``sweep.md``).
    """

    scenario_text: str
    source: str | None
    base_dir: str | None
    axes: tuple[Axis, ...]
    points: tuple[MapPoint, ...]
    keys: tuple[str, ...]
    version: str
    paper_kg: float | None = None

    def task(self, i: int) -> tuple:
        """The arguments of :func:`evaluate_point` for point ``i``."""
        return (
            self.scenario_text,
            self.source,
            self.base_dir,
            self.points[i].overrides,
            self.version,
        )


def plan_map(scenario: str | Path, sets: Iterable[str | Axis] = ()) -> MapPlan:
    """The plan for a scenario file and ``--set`` texts (or axes). Every point's overrides are
    applied to the scenario here, so an unknown field or a bad value is reported before any
    computation starts."""
    from .paths import inspect_path
    from .sweep import apply_variant
    from .text import quote

    path = Path(scenario)
    src = quote(str(path), 200)[1:-1]
    kind, why = inspect_path(path)  # a symlink loop, a name too long: no traceback
    if kind == "missing" and why == "not found":
        raise ScenarioError(f"scenario file not found: {src}")
    if kind != "file" and not (kind == "other" and why and "FIFO" in why):
        raise ScenarioError(why or "is no scenario file", source=src)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot be read: {getattr(exc, 'strerror', None) or exc}",
                            source=src) from exc
    source, base_dir = str(path), str(path.resolve().parent)
    sc = scenario_from_text(text, source, base_dir)
    axes = tuple(a if isinstance(a, Axis) else parse_axis(a) for a in sets)
    points = grid(axes)
    version = _version()
    keys = []
    for p in points:
        try:
            variant = apply_variant(sc, variant_of(p.overrides, sc))
        except ScenarioError as exc:
            raise ScenarioError(f"point {p.name}: {exc.message}", exc.field, exc.source) from exc
        keys.append(point_key(text, p.overrides, version, robot_files_digest(variant)))
    keys = tuple(keys)
    paper = sc.paper.get("dlcc_kg")
    return MapPlan(text, source, base_dir, axes, tuple(points), keys, version, paper)


# --- one point ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointResult:
    """One point's outcome (masses in kg, times in s); a row of ``sweep.jsonl``.

    Attributes:
        key: :func:`point_key`; name: ``field=value, ...``; overrides: ``{field: value}``.
        dlcc_kg, next_infeasible_kg: the DLCC and the smallest infeasible payload above it.
        open_loop_bound_kg: the exact open-loop bound; open_loop_joint: the joint that sets it.
        limiting: the violation at ``next_infeasible_kg`` (text); limiting_joint: its joint
            (the one that saturated last before a tracking violation), else its constraint.
        simulations, elapsed_s: the search's closed-loop runs and the point's wall time.
        error, error_kind: why there is no DLCC (see :data:`ERROR_KINDS`).
        version: the package version that computed it; worker: ``host:pid``.
        limiting_constraint, limiting_time_s: the constraint and time [s] of ``limiting``;
            open_loop_time_s: when the open-loop bound binds [s].
        static_bound_kg, static_joint, static_time_s: the static bound (gravity only, at rest,
            every sample of the path; ``inf``: unbounded), its joint and time [s];
            hold_bound_kg, hold_joint, hold_time_s: the hold bound (start and end poses at
            rest), its joint and time [s]. None: not computed (rows of older versions).
    """

    key: str
    name: str
    overrides: dict
    dlcc_kg: float | None = None
    next_infeasible_kg: float | None = None
    open_loop_bound_kg: float | None = None
    open_loop_joint: str | None = None
    limiting: str | None = None
    limiting_joint: str | None = None
    simulations: int = 0
    elapsed_s: float = 0.0
    max_tracking_error_m: float | None = None
    saturated_fraction: float | None = None
    capped: bool = False
    error: str | None = None
    error_kind: str | None = None
    version: str | None = None
    worker: str | None = None
    limiting_constraint: str | None = None
    limiting_time_s: float | None = None
    open_loop_time_s: float | None = None
    static_bound_kg: float | None = None
    static_joint: str | None = None
    static_time_s: float | None = None
    hold_bound_kg: float | None = None
    hold_joint: str | None = None
    hold_time_s: float | None = None

    def to_dict(self) -> dict:
        from .report import jsonable

        return jsonable({f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def from_dict(cls, data: Mapping) -> PointResult:
        """The inverse of :meth:`to_dict` (``"inf"`` back to ``math.inf``; unknown keys are
        ignored so that older and newer rows read alike)."""
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in data.items() if k in known}
        for k in (*_MASS_FIELDS, "static_bound_kg", "hold_bound_kg"):
            if isinstance(kw.get(k), str):
                kw[k] = float(kw[k])
        return cls(**kw)

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def reusable(self) -> bool:
        """Reused by a rerun: a result, or an error that computing again would repeat."""
        return self.error is None or self.error_kind in REUSED_ERROR_KINDS


_MASS_FIELDS = ("dlcc_kg", "next_infeasible_kg", "open_loop_bound_kg")


def _rest_bounds(res) -> dict:
    """The static and hold bounds of a search (:attr:`~dlcc_pin.dlcc.DlccResult.static`,
    ``hold``) as :class:`PointResult` fields; none where the search did not compute them."""
    out: dict = {}
    static, hold = getattr(res, "static", None), getattr(res, "hold", None)
    if static is not None:
        out.update(
            static_bound_kg=float(static.mass_kg),
            static_joint=static.joint,
            static_time_s=static.time,
        )
    if hold is not None:
        out.update(
            hold_bound_kg=float(hold.mass_kg), hold_joint=hold.joint, hold_time_s=hold.time
        )
    return out


def _worker_id() -> str:
    import socket

    return f"{socket.gethostname()}:{os.getpid()}"


def error_result(
    key: str, overrides: Mapping, kind: str, message: str, elapsed_s: float = 0.0
) -> PointResult:
    """An error row (``kind`` one of :data:`ERROR_KINDS`)."""
    return PointResult(
        key,
        MapPoint(tuple(overrides.items())).name,
        dict(overrides),
        elapsed_s=elapsed_s,
        error=message,
        error_kind=kind,
        version=_version(),
    )


def evaluate_point(
    scenario_text: str,
    source: str | None,
    base_dir: str | None,
    overrides: Mapping[str, Any],
    version: str | None = None,
) -> PointResult:
    """The function a worker runs: build the point's study from the scenario text, search its
    DLCC. A package error (an infeasible empty robot, an unreachable motion, a controller that
    cannot be designed) gives an error row; anything else propagates (the engine retries it).

    ``version`` is the client's package version: a worker running another version refuses the
    point (error kind ``"version"``) instead of mixing results of two codes.
    """
    from .scenario import build_study
    from .sweep import apply_variant

    t0 = time.perf_counter()
    overrides = dict(overrides)
    mine = _version()
    keyed = version or mine  # the version in the client's keys

    def failed(key: str, kind: str, message: str) -> PointResult:
        return error_result(key, overrides, kind, message, time.perf_counter() - t0)

    try:
        base = scenario_from_text(scenario_text, source, base_dir)
        sc = apply_variant(base, variant_of(overrides, base))
    except DlccError as exc:  # no scenario, so no robot file to digest into the key
        return failed(point_key(scenario_text, overrides, keyed), "dlcc", str(exc))
    key = point_key(scenario_text, overrides, keyed, robot_files_digest(sc))
    if version is not None and version != mine:
        message = f"the worker runs dlcc_pin {mine}, the client {version}"
        return error_result(key, overrides, "version", message)  # refused: no time spent
    try:
        res = build_study(sc).search(progress=False)
    except DlccError as exc:
        return failed(key, "dlcc", str(exc))
    lim = res.limiting
    return PointResult(
        key,
        MapPoint(tuple(overrides.items())).name,
        overrides,
        dlcc_kg=res.dlcc_kg,
        next_infeasible_kg=res.next_infeasible_kg,
        open_loop_bound_kg=res.open_loop.mass_kg,
        open_loop_joint=res.open_loop.joint,
        limiting=None if lim is None else str(lim),
        limiting_joint=None if lim is None else (lim.joint or lim.constraint),
        simulations=res.simulations,
        elapsed_s=time.perf_counter() - t0,
        max_tracking_error_m=res.full_load.max_tracking_error,
        saturated_fraction=res.full_load.saturated,
        capped=res.capped,
        version=mine,
        worker=_worker_id(),
        limiting_constraint=None if lim is None else lim.constraint,
        limiting_time_s=None if lim is None else lim.time,
        open_loop_time_s=res.open_loop.time,
        **_rest_bounds(res),
    )


# --- the store ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class StoreContents:
    """What a ``sweep.jsonl`` holds: the last row of each key, and how many lines were not
    complete JSON rows (a torn last line after a killed client, or a hand edit)."""

    rows: dict[str, PointResult]
    ignored_lines: int = 0


class PointStore:
    """The append-only ``sweep.jsonl``: one JSON row per line, each line written whole, flushed
    and fsynced before the next point is counted. A torn last line (the client killed while
    writing) is cut off before the next append, so every line of the file stays complete."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._fh: io.TextIOBase | None = None

    def load(self) -> StoreContents:
        """Every complete row; a later row of the same key replaces an earlier one."""
        rows: dict[str, PointResult] = {}
        ignored = 0
        if not self.path.exists():
            return StoreContents(rows)
        for line in self.path.read_bytes().split(b"\n"):
            if not line.strip():
                continue
            try:
                row = PointResult.from_dict(json.loads(line))
            except (ValueError, TypeError):
                ignored += 1
                continue
            rows[row.key] = row
        return StoreContents(rows, ignored)

    def _repair_tail(self) -> None:
        """Cut the bytes after the last newline (a line that was never finished)."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(self.path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
                fh.flush()
                os.fsync(fh.fileno())

    def __enter__(self) -> PointStore:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair_tail()
        self._fh = open(self.path, "a", encoding="utf-8")  # closed in __exit__
        return self

    def append(self, row: PointResult) -> None:
        """Write ``row`` as one line, flush and fsync it."""
        if self._fh is None:
            raise DlccError("PointStore.append outside its with-block")
        self._fh.write(json.dumps(row.to_dict()) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# --- engines and the run -----------------------------------------------------------------------

PointFunction = Callable[..., PointResult]


@dataclass(frozen=True)
class PointFailure:
    """What an engine reports for a point that gave no row: ``kind`` is ``"worker"`` (its
    worker process died, after the engine's retries) or ``"exception"`` (an unexpected error
    in the point function); ``message`` says which."""

    kind: str
    message: str


class SerialEngine:
    """Every point in this process, one after the other (no Dask): for debugging and for
    machines without worker processes. ``run`` yields ``(index, result or exception)``."""

    description = "serial (this process)"
    workers = 1

    def __enter__(self) -> SerialEngine:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def run(
        self, fn: PointFunction, tasks: Sequence[tuple[int, tuple]]
    ) -> Iterator[tuple[int, PointResult | PointFailure]]:
        for i, args in tasks:
            try:
                yield i, fn(*args)
            except Exception as exc:  # an error row, like a worker's
                yield i, PointFailure("exception", f"{type(exc).__name__}: {exc}")


@dataclass(frozen=True)
class MapResult:
    """A finished map: one row per point in grid order, and what the run did.

    Attributes:
        plan: the plan; rows: its points' results (grid order).
        reused: points taken from ``sweep.jsonl``; computed: points computed by this run;
        failed: rows with an error; ignored_lines: incomplete lines skipped in the store.
        engine: where the points ran; workers: how many worker processes; wall_s: wall time.
        paths: the files written (name -> path).
    """

    plan: MapPlan
    rows: tuple[PointResult, ...]
    reused: int
    computed: int
    failed: int
    ignored_lines: int
    engine: str
    workers: int | None
    wall_s: float
    paths: dict[str, Path] = field(default_factory=dict)


def _as_row(plan: MapPlan, i: int, outcome: PointResult | PointFailure, t0: float) -> PointResult:
    """An engine's outcome for point ``i`` as a row (a failure becomes an error row)."""
    if isinstance(outcome, PointResult):
        return outcome
    return error_result(
        plan.keys[i],
        plan.points[i].overrides,
        outcome.kind,
        outcome.message,
        time.perf_counter() - t0,
    )


def run_map(
    plan: MapPlan,
    out_dir: str | Path,
    engine=None,
    *,
    progress: bool = True,
    point_fn: PointFunction = evaluate_point,
    figure: bool = True,
    log: Callable[[str], None] | None = None,
) -> MapResult:
    """Compute the points of ``plan`` not yet in ``out_dir/sweep.jsonl`` on ``engine``
    (default :class:`SerialEngine`), appending each row the moment it arrives, then write
    the final files (:func:`write_map_outputs`).

    ``point_fn`` is what runs on a worker (default :func:`evaluate_point`, with the arguments of
    :meth:`MapPlan.task`). ``log`` receives one-line notes (how many points were reused). On
    Ctrl-C the store keeps every finished point and the engine is closed; the final files are
    not written (the next run resumes).

    The folder is locked for the whole map (:func:`~dlcc_pin.outputs.exclusive_folder`): a
    second client on the same ``out_dir`` raises :class:`~dlcc_pin.errors.OutputError` before
    it reads or writes anything there, so two clients never interleave ``sweep.jsonl``.
    """
    from .outputs import check_output_folder, exclusive_folder

    t_start = time.perf_counter()
    out = check_output_folder(out_dir, (JSONL_NAME, *MAP_FILES))
    with exclusive_folder(out, "dlcc sweep"):  # one client per store, for the whole map
        engine = SerialEngine() if engine is None else engine
        store = PointStore(out / JSONL_NAME)
        contents = store.load()
        done: dict[int, PointResult] = {}
        todo: list[int] = []
        for i, key in enumerate(plan.keys):
            row = contents.rows.get(key)
            if row is not None and row.reusable:
                done[i] = row
            else:
                todo.append(i)
        reused = len(done)
        note = log or (lambda s: None)
        retried = sum(1 for i in todo if plan.keys[i] in contents.rows)
        if contents.rows or contents.ignored_lines:
            note(
                f"reused {reused} of {len(plan.points)} points from {store.path}"
                + (f"; {retried} stored error rows computed again" if retried else "")
                + (
                    f"; {contents.ignored_lines} incomplete line(s) ignored"
                    if contents.ignored_lines
                    else ""
                )
            )
        failed = sum(1 for r in done.values() if not r.ok)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(plan.points), initial=reused, desc="DLCC map", unit="point")
            bar.set_postfix(failed=failed, reused=reused)
        workers = None
        description = getattr(engine, "description", type(engine).__name__)
        try:
            with store:
                if todo:
                    with engine:
                        description = engine.description
                        workers = engine.workers
                        t0 = time.perf_counter()
                        for i, outcome in engine.run(point_fn, [(i, plan.task(i)) for i in todo]):
                            row = _as_row(plan, i, outcome, t0)
                            store.append(row)
                            done[i] = row
                            failed += not row.ok
                            if bar is not None:
                                bar.update(1)
                                bar.set_postfix(failed=failed, reused=reused)
        finally:
            if bar is not None:
                bar.close()
        rows = tuple(done[i] for i in range(len(plan.points)))
        result = MapResult(
            plan,
            rows,
            reused,
            len(todo),
            failed,
            contents.ignored_lines,
            description,
            workers,
            time.perf_counter() - t_start,
        )
        paths = write_map_outputs(result, out, figure=figure)
        return MapResult(**{**result.__dict__, "paths": paths})


# --- the final files -----------------------------------------------------------------------------


#: the files a map writes at the end (beside the store ``sweep.jsonl``)
MAP_FILES = ("sweep.json", "sweep.md", "sweep.csv", "sweep.png")


CSV_COLUMNS = (
    "dlcc_kg",
    "open_loop_bound_kg",
    "next_infeasible_kg",
    "limiting_joint",
    "open_loop_joint",
    "simulations",
    "elapsed_s",
    "max_tracking_error_m",
    "saturated_fraction",
    "capped",
    "error_kind",
    "error",
    "key",
)


def csv_text(result: MapResult) -> str:
    """One line per point: the varied fields, then :data:`CSV_COLUMNS`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = [a.field for a in result.plan.axes]
    w.writerow([*names, *CSV_COLUMNS])
    for row in result.rows:
        d = row.to_dict()
        vals = [_show(row.overrides.get(n)) for n in names]
        w.writerow([*vals, *("" if d[c] is None else d[c] for c in CSV_COLUMNS)])
    return buf.getvalue()


def markdown_text(result: MapResult) -> str:
    """The table of :func:`dlcc_pin.sweep.markdown_table` and a line saying how it was run."""
    from .sweep import markdown_table

    table = markdown_table(list(result.rows), paper_kg=result.plan.paper_kg)
    where = f" on {result.engine}" if result.computed else ""
    return (
        f"{table}\n\n{len(result.rows)} points: {result.computed} computed{where}, "
        f"{result.reused} reused, {result.failed} failed; wall time {result.wall_s:.1f} s\n"
    )


def write_map_outputs(
    result: MapResult, out_dir: str | Path, *, figure: bool = True
) -> dict[str, Path]:
    """``sweep.json`` (the rows, in grid order), ``sweep.md``, ``sweep.csv`` and, for one or
    two varied fields (with more than one value), ``sweep.png``
    (:func:`dlcc_pin.plots.plot_map`): written together, whole or not at all
    (:class:`~dlcc_pin.outputs.OutputFolder`). Returns the paths by kind (``"json"``, ...)."""
    from .outputs import OutputFolder, writing

    varied = [a for a in result.plan.axes if len(a.values) > 1]
    texts = {
        "json": ("sweep.json", json.dumps([r.to_dict() for r in result.rows], indent=2) + "\n"),
        "md": ("sweep.md", markdown_text(result)),
        "csv": ("sweep.csv", csv_text(result)),
    }
    with OutputFolder(out_dir) as folder, writing(folder.out):
        for name, text in texts.values():
            folder.path(name).write_text(text, encoding="utf-8")
        if figure and 1 <= len(varied) <= 2:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            from .plots import plot_map

            fig = plot_map(result.rows, result.plan.axes)
            FigureCanvasAgg(fig)
            fig.savefig(folder.path("sweep.png"), format="png", dpi=110)
            texts["png"] = ("sweep.png", "")
        final = folder.commit()
    return {kind: final[name] for kind, (name, _) in texts.items()}


__all__ = [
    "ERROR_KINDS",
    "JSONL_NAME",
    "MAP_FILES",
    "Axis",
    "MapPlan",
    "MapPoint",
    "MapResult",
    "PointFailure",
    "PointResult",
    "PointStore",
    "SerialEngine",
    "StoreContents",
    "csv_text",
    "error_result",
    "evaluate_point",
    "grid",
    "markdown_text",
    "parse_axis",
    "parse_value",
    "plan_map",
    "point_key",
    "robot_files_digest",
    "run_map",
    "scenario_from_text",
    "variant_of",
    "write_map_outputs",
]
