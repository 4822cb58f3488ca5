"""Runs read back from a ``dlcc run`` output folder, without simulating again.

A run file (``full_load.npz``, ``no_load.npz``, ``limiting_run.npz``, written by
:func:`dlcc_pin.report.save_run`) holds the array fields of
:class:`~dlcc_pin.simulate.SimulationResult` plus its names, payload and tolerance. The list of
arrays read here is taken from ``SimulationResult``'s own fields (:func:`run_array_names`), so a
field added to the simulation result is read back without a second list to keep in step.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReplayInputError

RUNS = ("full_load", "no_load")
"""The two runs of a DLCC search that the replay draws (file stems in a ``dlcc run`` folder)."""


def run_array_names() -> tuple[str, ...]:
    """Names of the array fields of :class:`~dlcc_pin.simulate.SimulationResult` (in its order):
    what a run file holds besides its names, payload and tolerance."""
    from ..simulate import SimulationResult

    hints = typing.get_type_hints(SimulationResult)
    return tuple(
        f.name for f in dataclasses.fields(SimulationResult) if hints[f.name] is np.ndarray
    )


@dataclass(frozen=True, eq=False)
class RecordedRun:
    """A run read back from a ``.npz`` file of ``dlcc run`` (see :mod:`dlcc_pin.report`).

    Every array field of :class:`~dlcc_pin.simulate.SimulationResult` (:func:`run_array_names`:
    times ``t`` [s], coordinates ``q`` [m, rad] and rates, torques and the motor envelope [N m],
    end-effector positions ``ee`` [m], tracking error [m], ...) is an attribute, as on the
    simulation result, so the replay and the plots read either.

    Attributes:
        arrays: the run's arrays by name.
        payload_kg: payload carried [kg].
        tolerance_m: tracking tolerance [m] (NaN when the file does not say).
        coordinate_names, joint_names: names of the columns of ``q`` and of ``tau``.
        violation: the run's first violation (for the limiting run), else None.
    """

    arrays: Mapping[str, np.ndarray]
    payload_kg: float
    tolerance_m: float = math.nan
    coordinate_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    violation: Any = None

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays")
        if arrays is not None and name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__} has no field {name!r}")

    @property
    def feasible(self) -> bool:
        return self.violation is None

    @property
    def max_tracking_error(self) -> float:
        return float(np.max(self.arrays["tracking_error"]))

    @classmethod
    def from_npz(cls, path: str | Path, violation: Any = None) -> RecordedRun:
        """Read a run written by :func:`dlcc_pin.report.save_run`."""
        path = Path(path)
        try:
            with np.load(path) as d:
                arrays = {k: np.array(d[k]) for k in d.files}
        except (OSError, ValueError) as exc:
            raise ReplayInputError(f"cannot read run file {path}: {exc}", path) from exc
        names = run_array_names()
        missing = [k for k in (*names, "payload_kg") if k not in arrays]
        if missing:
            raise ReplayInputError(
                f"run file {path} lacks {', '.join(missing)}: not written by `dlcc run`?", path
            )
        return cls(
            arrays={k: arrays[k] for k in names},
            payload_kg=float(arrays["payload_kg"]),
            tolerance_m=float(arrays.get("tolerance_m", np.nan)),
            coordinate_names=tuple(str(s) for s in arrays.get("coordinate_names", ())),
            joint_names=tuple(str(s) for s in arrays.get("joint_names", ())),
            violation=violation,
        )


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


def _violation_from_dict(d: dict | None):
    if not d:
        return None
    from ..simulate import Violation

    return Violation(
        str(d.get("constraint")),
        float(d.get("time_s", math.nan)),
        float(d.get("value", math.nan)),
        float(d.get("limit", math.nan)),
        d.get("joint"),
    )


def load_replay_dir(directory: str | Path):
    """Rebuild ``(robot, RecordedResult)`` from a ``dlcc run`` output folder.

    The robot comes from ``result.json``'s ``scenario_file`` (``load_scenario`` +
    ``load_robot``, with visuals); the runs from ``full_load.npz``, ``no_load.npz`` (and
    ``limiting_run.npz``). Nothing is simulated again.

    Raises:
        ReplayInputError: the folder, ``result.json``, the scenario file or a run file is missing
            or does not match the robot.
    """
    from ..scenario import load_scenario

    d = Path(directory)
    if not d.is_dir():
        raise ReplayInputError(f"{d} is not a folder (give the output folder of `dlcc run`)", d)
    rj = d / "result.json"
    if not rj.is_file():
        raise ReplayInputError(f"{d} has no result.json: is it an output folder of `dlcc run`?", rj)
    try:
        info = json.loads(rj.read_text())
    except (OSError, ValueError) as exc:
        raise ReplayInputError(f"cannot read {rj}: {exc}", rj) from exc
    sc_file = info.get("scenario_file")
    if not sc_file:
        raise ReplayInputError(f"{rj} names no scenario_file, so the robot cannot be rebuilt", rj)
    if not Path(sc_file).is_file():
        raise ReplayInputError(
            f"{rj} names the scenario file {sc_file}, which does not exist (moved?)", sc_file
        )
    for name in RUNS:
        if not (d / f"{name}.npz").is_file():
            raise ReplayInputError(f"{d} has no {name}.npz (written by `dlcc run`)", d / name)
    sc = load_scenario(sc_file)
    robot = sc.spec.robot.load()
    full = RecordedRun.from_npz(d / "full_load.npz")
    no = RecordedRun.from_npz(d / "no_load.npz")
    lim_path = d / "limiting_run.npz"
    lim = (
        RecordedRun.from_npz(lim_path, violation=_violation_from_dict(info.get("limiting")))
        if lim_path.is_file()
        else None
    )
    for name, run in (("full_load", full), ("no_load", no), ("limiting_run", lim)):
        if run is not None and run.q.shape[1:] != (robot.n,):
            raise ReplayInputError(
                f"{name}.npz holds {run.q.shape[1:]} coordinates per sample but the robot of "
                f"{sc_file} has {robot.n} ({', '.join(robot.coordinate_names)}): the scenario "
                "changed since the run",
                d / f"{name}.npz",
            )
    dlcc = info.get("dlcc_kg")
    return robot, RecordedResult(
        full, no, lim, float(dlcc if dlcc is not None else full.payload_kg), info
    )
