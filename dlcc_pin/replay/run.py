"""Runs read back from a ``dlcc run`` output folder, without simulating again.

A run file (``full_load.npz``, ``no_load.npz``, ``limiting_run.npz``, written by
:func:`dlcc_pin.report.save_run`) holds the array fields of
:class:`~dlcc_pin.simulate.SimulationResult` plus its names, payload and tolerance. The list of
arrays read here is taken from ``SimulationResult``'s own fields (:func:`run_array_names`), so a
field added to the simulation result is read back without a second list to keep in step.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReplayInputError

RUNS = ("full_load", "no_load")
"""The two runs of a DLCC search that the replay draws (file stems in a ``dlcc run`` folder)."""


_NO_DEFAULT = object()
_DRAWN = ("q", "ee", "ee_des")  # what the replay draws: must be finite


@dataclass(frozen=True)
class _StoredFields:
    """SimulationResult's fields that a run file holds, by kind."""

    arrays: tuple[str, ...]  # np.ndarray: always written
    optional_arrays: tuple[str, ...]  # np.ndarray | None: written when recorded
    name_lists: tuple[str, ...]  # tuple[str, ...] (| None)
    defaults: dict  # what a file without an optional array or a name list reads as


@functools.cache
def _stored_fields() -> _StoredFields:
    """Read SimulationResult's fields and their types (see :class:`_StoredFields`)."""
    from ..simulate import SimulationResult

    hints = typing.get_type_hints(SimulationResult)
    kinds: dict[str, list[str]] = {"arrays": [], "optional_arrays": [], "name_lists": []}
    defaults = {}
    for f in dataclasses.fields(SimulationResult):
        hint = hints[f.name]
        union = isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union
        parts = set(typing.get_args(hint)) - {type(None)} if union else {hint}
        if hint is np.ndarray:
            kinds["arrays"].append(f.name)
        elif parts == {np.ndarray}:
            kinds["optional_arrays"].append(f.name)
        elif parts == {tuple[str, ...]}:
            kinds["name_lists"].append(f.name)
        else:
            continue
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = f.default
    return _StoredFields(**{k: tuple(v) for k, v in kinds.items()}, defaults=defaults)


def run_array_names() -> tuple[str, ...]:
    """Names of the array fields of :class:`~dlcc_pin.simulate.SimulationResult` (in its order):
    the arrays every run file holds besides its names, payload and tolerance."""
    return _stored_fields().arrays


def _not_finite(path: str | Path, name: str, a: np.ndarray, t: np.ndarray) -> ReplayInputError:
    bad = np.flatnonzero(~np.all(np.isfinite(a.reshape(len(a), -1)), axis=1))
    return ReplayInputError(
        f"{path}: {name}: not finite at {len(bad)} sample(s), the first at t = {t[bad[0]]:.4g} s "
        f"(sample {bad[0]})",
        path,
    )


def check_run_arrays(
    path: str | Path, arrays: Mapping[str, np.ndarray], n: int | None = None
) -> None:
    """Refuse a run whose arrays do not describe one run: ``t`` [s] a non-empty, finite,
    non-decreasing 1-D array; every array with one row per time sample; ``q`` (with ``n``
    coordinates, when given), ``ee`` and ``ee_des`` (3 columns) finite.

    Raises:
        ReplayInputError: naming ``path`` (the file, or the run), the array and what is wrong.
    """
    t = np.asarray(arrays["t"])
    if t.ndim != 1 or t.size == 0 or not np.issubdtype(t.dtype, np.number):
        raise ReplayInputError(
            f"{path}: t: expected a non-empty 1-D array of times, found "
            f"shape {t.shape} ({t.dtype})",
            path,
        )
    if not np.all(np.isfinite(t)):
        raise _not_finite(path, "t", t, np.arange(t.size, dtype=float))
    if np.any(np.diff(t) < 0):
        k = int(np.flatnonzero(np.diff(t) < 0)[0])
        raise ReplayInputError(
            f"{path}: t: goes back in time at sample {k + 1} ({t[k]:.6g} s then {t[k + 1]:.6g} s)",
            path,
        )
    for name, a in arrays.items():
        a = np.asarray(a)
        if a.ndim == 0 or a.shape[0] != t.size:
            rows = "a scalar" if a.ndim == 0 else f"{a.shape[0]} samples"
            raise ReplayInputError(
                f"{path}: {name}: {rows} (shape {a.shape}) but t has {t.size} time samples: the "
                "arrays do not belong to one run",
                path,
            )
    shapes = {"q": (t.size, n) if n is not None else None, "ee": (t.size, 3), "ee_des": (t.size, 3)}
    for name in _DRAWN:
        a = np.asarray(arrays[name])
        want = shapes[name]
        if (want is not None and a.shape != want) or a.ndim != 2:
            raise ReplayInputError(
                f"{path}: {name}: shape {a.shape}, expected {want or '(K, n)'}", path
            )
        if not np.issubdtype(a.dtype, np.number):
            raise ReplayInputError(f"{path}: {name}: not numbers ({a.dtype})", path)
        if not np.all(np.isfinite(a)):
            raise _not_finite(path, name, a, t)


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every member of an ``.npz`` file (any damage to the file: one ReplayInputError)."""
    try:
        with open(path, "rb") as fh:  # closed however np.load fails
            d = np.load(fh, allow_pickle=False)
            if isinstance(d, np.ndarray):  # a .npy file: one array, no context manager
                arrays = None
            else:
                with d:
                    arrays = {k: np.array(d[k]) for k in d.files}
    except Exception as exc:  # zipfile, zlib, OSError, ValueError, EOFError...: a damaged file
        detail = str(exc).strip() or type(exc).__name__
        raise ReplayInputError(
            f"{path}: cannot read the run file ({type(exc).__name__}: {detail}): truncated or "
            "not written by `dlcc run`",
            path,
        ) from exc
    if arrays is None:
        raise ReplayInputError(f"{path}: a single .npy array, not an .npz archive", path)
    return arrays


@dataclass(frozen=True, eq=False)
class RecordedRun:
    """A run read back from a ``.npz`` file of ``dlcc run`` (see :mod:`dlcc_pin.report`).

    Every field of :class:`~dlcc_pin.simulate.SimulationResult` that a run file holds is an
    attribute, as on the simulation result, so the replay and the plots read either: the arrays
    (:func:`run_array_names`: times ``t`` [s], coordinates ``q`` [m, rad] and rates, torques and
    the motor envelope [N m], end-effector positions ``ee`` [m], tracking error [m], ...), the
    arrays recorded only for some robots and the name lists (their SimulationResult default when
    the file has none).

    Attributes:
        arrays: the run's arrays by name.
        payload_kg: payload carried [kg].
        tolerance_m: tracking tolerance [m] (NaN when the file does not say).
        names: the name lists by field (``coordinate_names``, ``joint_names``, ...).
        violation: the run's first violation (for the limiting run), else None.
        run_id: the id of the ``dlcc run`` that wrote the file (None in older files).
    """

    arrays: Mapping[str, np.ndarray]
    payload_kg: float
    tolerance_m: float = math.nan
    names: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    violation: Any = None
    run_id: str | None = None

    def __getattr__(self, name: str):
        d = self.__dict__
        for store in (d.get("arrays", {}), d.get("names", {})):
            if name in store:
                return store[name]
        default = _stored_fields().defaults.get(name, _NO_DEFAULT)
        if default is not _NO_DEFAULT:
            return default
        raise AttributeError(f"{type(self).__name__} has no field {name!r}")

    @property
    def feasible(self) -> bool:
        return self.violation is None

    @property
    def max_tracking_error(self) -> float:
        return float(np.max(self.arrays["tracking_error"]))

    @classmethod
    def from_npz(cls, path: str | Path, violation: Any = None, n: int | None = None) -> RecordedRun:
        """Read a run written by :func:`dlcc_pin.report.save_run` and check it
        (:func:`check_run_arrays`; ``n``: the robot's number of coordinates, when known).

        Raises:
            ReplayInputError: the file is damaged, lacks a field or its arrays disagree.
        """
        path = Path(path)
        raw = _read_npz(path)
        fields = _stored_fields()
        missing = [k for k in (*fields.arrays, "payload_kg") if k not in raw]
        if missing:
            raise ReplayInputError(
                f"{path}: lacks {', '.join(missing)}: not written by this version of `dlcc run`",
                path,
            )
        payload = _scalar(path, raw, "payload_kg")
        if not (math.isfinite(payload) and payload >= 0):
            raise ReplayInputError(f"{path}: payload_kg: must be finite and >= 0, got {payload}")
        arrays = {k: raw[k] for k in (*fields.arrays, *fields.optional_arrays) if k in raw}
        names = {
            k: tuple(str(s) for s in np.atleast_1d(raw[k])) for k in fields.name_lists if k in raw
        }
        check_run_arrays(path, arrays, n)
        tol = _scalar(path, raw, "tolerance_m") if "tolerance_m" in raw else math.nan
        run_id = str(raw["run_id"]) if "run_id" in raw and raw["run_id"].size == 1 else None
        return cls(arrays, payload, tol, names, violation, run_id)


def _scalar(path: Path, raw: Mapping[str, np.ndarray], name: str) -> float:
    a = raw[name]
    if a.size != 1 or a.dtype.kind not in "fiub":
        raise ReplayInputError(
            f"{path}: {name}: expected one number, found shape {a.shape} ({a.dtype})", path
        )
    return float(a.reshape(()))


@dataclass(frozen=True, eq=False)
class RecordedResult:
    """A DLCC result read back from a ``dlcc run`` folder: the runs and ``result.json``.

    Attributes:
        full_load, no_load: the runs at the DLCC and at ``m_min``.
        limiting_run: the first infeasible run (stopped at its violation), if saved.
        dlcc_kg: the DLCC [kg].
        info: the content of ``result.json``.
    """

    full_load: RecordedRun
    no_load: RecordedRun
    limiting_run: RecordedRun | None
    dlcc_kg: float
    info: dict

    @property
    def tracking_tolerance_m(self) -> float:
        return float(self.info.get("tracking_tolerance_m") or self.full_load.tolerance_m)


def _violation_from_dict(d: Any, where: Path):
    if not d:
        return None
    from ..simulate import Violation

    try:
        return Violation(
            str(d["constraint"]),
            float(d.get("time_s", math.nan)),
            float(d.get("value", math.nan)),
            float(d.get("limit", math.nan)),
            None if d.get("joint") is None else str(d.get("joint")),
        )
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise ReplayInputError(
            f"{where}: limiting: expected an object with constraint, time_s, value, limit "
            f"({type(exc).__name__}: {exc})",
            where,
        ) from exc


def _read_info(d: Path) -> dict:
    """``result.json`` of a run folder, with the keys the replay reads checked."""
    if not d.is_dir():
        raise ReplayInputError(f"{d} is not a folder (give the output folder of `dlcc run`)", d)
    rj = d / "result.json"
    if not rj.is_file():
        raise ReplayInputError(f"{d} has no result.json: is it an output folder of `dlcc run`?", rj)
    try:
        info = json.loads(rj.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError included
        raise ReplayInputError(f"{rj}: cannot read it as JSON: {exc}", rj) from exc
    if not isinstance(info, dict):
        raise ReplayInputError(
            f"{rj}: expected a JSON object (written by `dlcc run`), found a {type(info).__name__}",
            rj,
        )
    sc_file = info.get("scenario_file")
    if not sc_file:
        raise ReplayInputError(f"{rj} names no scenario_file, so the robot cannot be rebuilt", rj)
    if not isinstance(sc_file, str):
        raise ReplayInputError(f"{rj}: scenario_file: expected a path, found {sc_file!r}", rj)
    if not Path(sc_file).is_file():
        raise ReplayInputError(
            f"{rj} names the scenario file {sc_file}, which does not exist (moved?)", sc_file
        )
    dlcc = info.get("dlcc_kg")
    if dlcc is not None and not (
        isinstance(dlcc, int | float) and not isinstance(dlcc, bool) and math.isfinite(dlcc)
    ):
        raise ReplayInputError(f"{rj}: dlcc_kg: expected a finite number, found {dlcc!r}", rj)
    return info


def _read_runs(d: Path, info: dict) -> dict[str, RecordedRun | None]:
    """The runs of a folder by name (``limiting_run`` None when not saved), each checked."""
    for name in RUNS:
        if not (d / f"{name}.npz").is_file():
            raise ReplayInputError(f"{d} has no {name}.npz (written by `dlcc run`)", d / name)
    runs: dict[str, RecordedRun | None] = {n: RecordedRun.from_npz(d / f"{n}.npz") for n in RUNS}
    lim_path = d / "limiting_run.npz"
    runs["limiting_run"] = (
        RecordedRun.from_npz(
            lim_path, _violation_from_dict(info.get("limiting"), d / "result.json")
        )
        if lim_path.is_file()
        else None
    )
    run_id = info.get("run_id")
    for name, run in runs.items():
        if run is not None and run_id is not None and run.run_id not in (None, run_id):
            raise ReplayInputError(
                f"{d / (name + '.npz')}: written by run {run.run_id}, but result.json is run "
                f"{run_id}: the folder mixes two runs (rerun `dlcc run`)",
                d / f"{name}.npz",
            )
    return runs


def load_replay_dir(directory: str | Path):
    """Rebuild ``(robot, RecordedResult)`` from a ``dlcc run`` output folder.

    The robot comes from ``result.json``'s ``scenario_file`` (its ``[robot]`` table, loaded with
    visuals); the runs from ``full_load.npz``, ``no_load.npz`` (and
    ``limiting_run.npz``), each checked (:func:`check_run_arrays`). Nothing is simulated again.

    Raises:
        ReplayInputError: the folder, ``result.json``, the scenario file or a run file is missing,
            damaged (not JSON, not an object, a truncated npz, NaN configurations, arrays of
            different lengths) or does not match the robot.
    """
    from ..scenario import load_scenario

    d = Path(directory)
    info = _read_info(d)
    runs = _read_runs(d, info)
    sc = load_scenario(info["scenario_file"])
    robot = sc.spec.robot.load()
    for name, run in runs.items():
        if run is not None and run.q.shape[1:] != (robot.n,):
            raise ReplayInputError(
                f"{name}.npz holds {run.q.shape[1:]} coordinates per sample but the robot of "
                f"{info['scenario_file']} has {robot.n} ({', '.join(robot.coordinate_names)}): "
                "the scenario changed since the run",
                d / f"{name}.npz",
            )
    full, no = runs["full_load"], runs["no_load"]
    dlcc = info.get("dlcc_kg")
    return robot, RecordedResult(
        full, no, runs["limiting_run"], float(dlcc if dlcc is not None else full.payload_kg), info
    )
