"""Results on disk and on screen: ``result.json``, ``full_load.npz`` / ``no_load.npz``, a table.

The npz files hold the paper's coordinates (for a planar base ``x_f, y_f, theta0`` in the world
frame, then the arm joints; ``v = dq/dt``), the applied and commanded torques, the motor envelope
at the actual joint rates, and world positions of the end-effector, so that anyone can re-check a
run: ``ee`` must equal forward kinematics of ``q``, ``tau`` must lie in ``[tau_min, tau_max]``.
A task with orientation rows adds ``orientation_error`` [rad] (the angle of the task frame's
orientation error at each sample) and its limit ``orientation_tolerance_rad``.
The desired motion itself (``q_des``, ``v_des``, ``ee_des`` on its own grid) is in
``desired_motion.npz``.

``result.json`` gives, beside the exact open-loop bound, the hold bound (``hold_bound_kg``,
``hold_limit``: joint, pose, torque and limit; the payload the motors hold at rest at the start
and end poses, above which the search reports ``"hold"``) and the static bound
(``static_bound_kg``, ``static_limit``: gravity only, at rest, at every sample of the path);
``null`` for an unbounded one (gravity does no work on the actuated joints, the planar case).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .dlcc import DlccResult
from .motion import DesiredMotion
from .outputs import OutputFolder, file_manifest, writing
from .simulate import SimulationResult


def jsonable(value: Any) -> Any:
    """``value`` with numpy arrays and scalars turned into lists and floats; NaN becomes None,
    infinities the strings "inf" / "-inf" (JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else (None if math.isnan(v) else str(v))
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def result_dict(
    result: DlccResult, *, scenario: str | None = None, extra: dict | None = None
) -> dict:
    """The content of ``result.json``."""
    d = result.to_dict()
    d["scenario"] = scenario
    if extra:
        d.update(extra)
    return jsonable(d)


def save_run(run: SimulationResult, path: str | Path, *, run_id: str | None = None) -> Path:
    """Write a run's arrays (see the module docstring) to an ``.npz`` file (with ``run_id``, the
    id of the ``dlcc run`` it belongs to, when given)."""
    path = Path(path)
    arrays = run.arrays()
    np.savez_compressed(
        path,
        **arrays,
        coordinate_names=np.array(run.coordinate_names),
        joint_names=np.array(run.joint_names),
        payload_kg=run.payload_kg,
        tolerance_m=run.tolerance_m,
        **(
            {}
            if run.orientation_error is None
            else {"orientation_tolerance_rad": run.orientation_tolerance_rad}
        ),
        **({} if run_id is None else {"run_id": np.array(run_id)}),
    )
    return path


def save_motion(motion: DesiredMotion, path: str | Path, *, run_id: str | None = None) -> Path:
    """Write the desired motion (``t``, ``q_des``, ``v_des``, ``a_des``, ``ee_des``, residuals)."""
    path = Path(path)
    np.savez_compressed(
        path,
        **({} if run_id is None else {"run_id": np.array(run_id)}),
        t=motion.t,
        q_des=motion.q,
        v_des=motion.qdot,
        a_des=motion.qddot,
        ee_des=motion.ee,
        condition=motion.condition,
        holonomic_residual=motion.holonomic_residual,
        nonholonomic_residual=motion.nonholonomic_residual,
        coordinate_names=np.array(motion.coordinate_names),
    )
    return path


def write_outputs(
    result: DlccResult,
    out_dir: str | Path,
    *,
    motion: DesiredMotion | None = None,
    scenario: str | None = None,
    extra: dict | None = None,
    writers: Sequence[Callable[[Path], dict[str, Path]]] = (),
    run_id: str | None = None,
    processes: int = 1,
) -> dict[str, Path]:
    """Write ``result.json``, ``full_load.npz``, ``no_load.npz`` (and ``limiting_run.npz``,
    ``desired_motion.npz``) into ``out_dir``, whole or not at all (:mod:`dlcc_pin.outputs`);
    returns the final paths by name.

    ``writers`` add files (figures, the replay page): each is called with the temporary folder
    and returns the paths it wrote there by name. ``result.json`` is written last; its
    ``run_id`` is in every npz and its ``files`` lists every file of the run (bytes, SHA-256).
    With ``processes`` > 1 the writers and the npz files are written side by side in forked
    processes (:func:`dlcc_pin.forked.run_tasks`: the writers first, in the order given, so put
    the slowest first; the same files, and a writer's error is raised here); writers must then
    not depend on each other.
    Raises :class:`~dlcc_pin.errors.OutputError` (the folder keeps its previous content) when
    the folder is unusable or a write fails (a full disk).
    """
    from .forked import run_tasks

    with OutputFolder(out_dir, run_id) as folder, writing(folder.out):
        stage = folder.path(".")
        rid = folder.run_id
        runs = {"full_load": result.full_load, "no_load": result.no_load}
        if result.limiting_run is not None:
            runs["limiting_run"] = result.limiting_run
        arrays = [
            lambda name=name, run=run: {name: save_run(run, stage / f"{name}.npz", run_id=rid)}
            for name, run in runs.items()
        ]
        if motion is not None:
            arrays.append(
                lambda: {
                    "desired_motion": save_motion(motion, stage / "desired_motion.npz", run_id=rid)
                }
            )
        files = [lambda writer=writer: writer(stage) for writer in writers]
        if processes > 1:  # the slow writers handed out first; the paths in the usual order
            written = run_tasks([*files, *arrays], processes)
            written = written[len(files) :] + written[: len(files)]
        else:
            written = [task() for task in (*arrays, *files)]
        paths: dict[str, Path] = {}
        for part in written:
            paths.update(part)
        content = result_dict(result, scenario=scenario, extra=extra)
        content["run_id"] = rid
        content["files"] = file_manifest(stage, [p.name for p in paths.values()])
        paths["result"] = stage / "result.json"
        paths["result"].write_text(json.dumps(content, indent=2) + "\n", encoding="utf-8")
        final = folder.commit()
    return {key: final[path.name] for key, path in paths.items()}


def design_phrase(controller: dict) -> str:
    """Which mode produced a DLCC, in words (from the result's controller section)."""
    if controller.get("design") == "payload_aware" or (
        "design" not in controller and controller.get("payload_aware")
    ):
        return "controller redesigned for each payload tried (payload-aware option)"
    m = controller.get("design_payload_kg") or 0.0
    who = f"for {m:g} kg" if m > 0 else "for the empty robot"
    return f"controller designed once {who}, before the search (the paper's flow)"


def controller_line(controller: dict) -> str:
    """The controller's name, feedback form and design mode for the summary."""
    name = str(controller.get("name", "?"))
    parts = [name]
    if controller.get("feedforward") is False:
        parts.append("feedback only")
    aware = controller.get("design") == "payload_aware" or (
        "design" not in controller and controller.get("payload_aware")
    )
    parts.append("payload-aware" if aware else "designed once")
    return ", ".join(parts)


def _orientation_rows(result: DlccResult) -> list[tuple[str, str]]:
    """The summary's orientation lines, for a task with orientation rows only."""
    beta = result.orientation_tolerance_rad
    if beta is None:
        return []
    worst = result.full_load.max_orientation_error
    return [
        ("orientation tolerance", f"{beta:g} rad ({math.degrees(beta):.3g} deg)"),
        ("full-load max angle", f"{worst:.4g} rad ({math.degrees(worst):.3g} deg)"),
    ]


def _rest_rows(result: DlccResult) -> list[tuple[str, str]]:
    """The summary's rest-bound lines: the hold bound (start and end poses at rest; the DLCC
    never exceeds it) and the static bound (gravity only, at rest, every sample of the path),
    when the search computed them."""
    rows = []
    if result.hold is not None:
        rows.append(("hold bound", result.hold.summary()))
    if result.static is not None:
        rows.append(("static bound", result.static.summary()))
    return rows


def _found_by(result: DlccResult) -> str:
    """How the search found its answer, in words (``[dlcc] method`` and what answered)."""
    if result.answered_by == "brent":
        return (
            f"{result.method} search: Brent-style root finding on the margin, "
            "both grid neighbours verified"
        )
    return result.answered_by


def summary_table(result: DlccResult, *, name: str = "", paper_kg: float | None = None) -> str:
    """A plain-text summary of a DLCC search."""
    ol = result.open_loop
    rows = [
        ("scenario", name),
        ("controller", controller_line(result.controller)),
        (
            "DLCC",
            f"{result.dlcc_kg:.2f} kg (precision {result.precision_kg:g} kg), "
            + design_phrase(result.controller)
            + (" [search capped at m_max]" if result.capped else ""),
        ),
        (
            "next infeasible",
            "-" if result.next_infeasible_kg is None else f"{result.next_infeasible_kg:.2f} kg",
        ),
        ("limited by", "-" if result.limiting is None else str(result.limiting)),
        (
            "open-loop bound",
            f"{ol.mass_kg:.3f} kg ({ol.joint} at t = {ol.time:.3f} s)"
            if ol.joint is not None
            else f"{ol.mass_kg} kg",
        ),
        *_rest_rows(result),
        ("tracking tolerance", f"{result.tracking_tolerance_m:g} m"),
        ("full-load max error", f"{result.full_load.max_tracking_error:.4g} m"),
        *_orientation_rows(result),
        ("full-load saturation", f"{100 * result.full_load.saturated:.1f} % of steps"),
        ("simulations", f"{result.simulations} ({_found_by(result)}), {result.elapsed_s:.1f} s"),
    ]
    if paper_kg is not None:
        rows.append(("paper", f"{paper_kg:g} kg"))
    if result.limiting is not None and result.limiting.constraint == "design":
        rows.append(
            (
                "NOTE",
                "limited by the method, not the robot: the controller could not be designed "
                "for the next payload (its motors and tolerance may allow more; try another "
                "[controller] box, basis or type)",
            )
        )
    if result.non_monotone:
        rows.append(
            (
                "NON-MONOTONE",
                ", ".join(f"{m:g}" for m in result.non_monotone) + " kg infeasible below the DLCC",
            )
        )
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


__all__ = [
    "controller_line",
    "design_phrase",
    "jsonable",
    "result_dict",
    "save_motion",
    "save_run",
    "summary_table",
    "write_outputs",
]
