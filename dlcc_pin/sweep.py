"""Sweeps: the DLCC of a scenario under several variants of its open choices.

A variant is a mapping of :class:`~dlcc_pin.scenario.Scenario` fields (the flat names of
:data:`~dlcc_pin.scenario.FLAT_FIELDS`, or ``"table.key"``) to new values, plus the shortcut
``trajectory`` (parameters merged into the task trajectory and, when it has the same type, the
base path: e.g. ``{"direction": "ccw"}`` for the planar square). A variant reuses a desired
motion already solved in the sweep exactly when its :meth:`~dlcc_pin.scenario.Scenario.motion_spec`
is equal (same robot, task, redundancy resolution and motion grid), so a variant of ``L0``, the
ee frame or the base path gets its own motion while one of the tolerance or the controller does
not pay for it again. A variant whose search fails (no feasible payload, a controller that
cannot be designed) gives a row with the error instead of stopping the sweep.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass

from .errors import DlccError
from .motion import DesiredMotion
from .scenario import Scenario, build_study
from .spec import MotionSpec, TrajectorySpec


@dataclass(frozen=True)
class SweepRow:
    """One variant's outcome (masses in kg, times in s)."""

    name: str
    overrides: dict
    dlcc_kg: float | None
    next_infeasible_kg: float | None
    open_loop_bound_kg: float | None
    limiting: str | None
    simulations: int
    elapsed_s: float
    max_tracking_error_m: float | None = None
    saturated_fraction: float | None = None
    error: str | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def apply_variant(sc: Scenario, overrides: Mapping) -> Scenario:
    """The scenario with a variant's overrides (see the module docstring)."""
    changes = dict(overrides)
    traj = changes.pop("trajectory", None)
    if traj:
        task = sc.task_trajectory
        changes["task_trajectory"] = TrajectorySpec(task.type, {**task.params, **traj})
        if sc.base_path is not None and sc.base_path.type == task.type:
            changes["base_path"] = TrajectorySpec(task.type, {**sc.base_path.params, **traj})
    return sc.with_overrides(**changes)


def sweep(
    sc: Scenario,
    variants: Mapping[str, Mapping],
    *,
    progress: bool = True,
    motions: MutableMapping[MotionSpec, DesiredMotion] | None = None,
) -> list[SweepRow]:
    """Run the DLCC search for every variant; returns one row each, in order.

    ``motions`` holds the desired motions solved so far by motion spec (pass a dict to share
    them between sweeps or to look at them afterwards); a variant reuses one only when its
    motion spec is equal.
    """
    rows: list[SweepRow] = []
    motions = {} if motions is None else motions
    items = list(variants.items())
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(items), desc="DLCC sweep", unit="variant")
    try:
        for name, overrides in items:
            t0 = time.perf_counter()
            try:
                variant = apply_variant(sc, overrides)
                key = variant.motion_spec()
                study = build_study(variant, motion=motions.get(key))
                motions.setdefault(key, study.motion)
                res = study.search(progress=False)
                rows.append(
                    SweepRow(
                        name,
                        dict(overrides),
                        res.dlcc_kg,
                        res.next_infeasible_kg,
                        res.open_loop.mass_kg,
                        None if res.limiting is None else str(res.limiting),
                        res.simulations,
                        time.perf_counter() - t0,
                        res.full_load.max_tracking_error,
                        res.full_load.saturated,
                    )
                )
            except DlccError as exc:
                rows.append(
                    SweepRow(
                        name,
                        dict(overrides),
                        None,
                        None,
                        None,
                        None,
                        0,
                        time.perf_counter() - t0,
                        error=str(exc),
                    )
                )
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(name)
    finally:
        if bar is not None:
            bar.close()
    return rows


def markdown_table(rows: list[SweepRow], *, paper_kg: float | None = None) -> str:
    """The rows as a markdown table."""
    head = "| variant | DLCC [kg] | open-loop bound [kg] | limited by | sims | time [s] |"
    lines = [head, "| --- | ---: | ---: | --- | ---: | ---: |"]
    for r in rows:
        if r.error is not None:
            lines.append(
                f"| {r.name} | - | - | {r.error.replace('|', '/')} | 0 | {r.elapsed_s:.1f} |"
            )
            continue
        bound = "inf" if r.open_loop_bound_kg == float("inf") else f"{r.open_loop_bound_kg:.2f}"
        lines.append(
            f"| {r.name} | {r.dlcc_kg:.2f} | {bound} | {r.limiting or '-'} | "
            f"{r.simulations} | {r.elapsed_s:.1f} |"
        )
    if paper_kg is not None:
        lines.append(f"| paper | {paper_kg:g} | | | | |")
    return "\n".join(lines)


__all__ = ["SweepRow", "apply_variant", "markdown_table", "sweep"]
