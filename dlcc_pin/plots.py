"""Figures of a DLCC result, after the paper's Figures 5-22 (matplotlib, object-oriented API).

Every function returns a ``matplotlib.figure.Figure`` built without pyplot (no global state: the
figures are not registered with any backend; display one in a notebook as a cell's value or with
``IPython.display.display``, save it with ``fig.savefig``). :func:`save_figures` writes PNGs with
the Agg canvas, so it works headless.

============================  ===========================================  =====================
figure                        what it shows                                paper
============================  ===========================================  =====================
:func:`plot_ee_paths`         desired and actual end-effector paths, no    Fig. 5 (planar),
                              load and full load, and the base path        Fig. 12 (spatial)
:func:`plot_joints`           positions and rates of the non-redundant     Fig. 7-8, 17-22
                              joints vs time (desired dashed)
:func:`plot_torques`          applied and commanded torques with the       Fig. 9-10, 14-16
                              speed-dependent motor limits tau_min/tau_max
:func:`plot_tracking_error`   ||X_d - X|| vs time with the tolerance alpha Fig. 13
:func:`plot_search`           payloads tried, feasible or not, with their  (the search of
                              max tracking error and torque margin         Fig. 3)
:func:`plot_map`              DLCC and open-loop bound against one varied  (maps,
                              field, or a heatmap over two with the        ``dlcc sweep``)
                              limiting joints marked
============================  ===========================================  =====================

The functions read runs by duck typing: a :class:`~dlcc_pin.simulate.SimulationResult` or a run
read back from disk (:class:`dlcc_pin.replay.RecordedRun`) both work. A run that stopped early
(the limiting run of a search) is drawn up to where it stopped, with its violation marked.

Lines carry a ``gid`` (``"desired"``, ``"tau_max"``, ``"tolerance"``...) so that scripts and tests
can find them: ``[l for l in ax.lines if l.get_gid() == "tolerance"]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .errors import ParameterError, ShapeError

_FULL = "tab:red"
_NO = "tab:blue"
_LIMIT = "tab:purple"
_DESIRED = "black"
_BASE = "tab:gray"
_PLANAR_TOL = 1e-6  # [m]: a path whose z varies less than this is drawn in the XY plane


# --- helpers ----------------------------------------------------------------------------------


def _names(run) -> tuple[tuple[str, ...], tuple[str, ...]]:
    return tuple(run.coordinate_names), tuple(run.joint_names)


def _joint_columns(run) -> list[tuple[str, int]]:
    """(name, column in q) of the non-redundant joints (all coordinates if names are missing)."""
    coords, joints = _names(run)
    q = np.asarray(run.q)
    if joints and coords:
        return [(j, coords.index(j)) for j in joints if j in coords]
    if coords:
        return list(zip(coords, range(q.shape[1]), strict=False))
    return [(f"q{i}", i) for i in range(q.shape[1])]


def _base_xy(run) -> np.ndarray | None:
    """World (x_f, y_f) of a planar base along the run [m], or None."""
    coords, _ = _names(run)
    if coords[:2] == ("x_f", "y_f"):
        return np.asarray(run.q, dtype=float)[:, :2]
    return None


def _mark_violation(ax, run, y=None) -> None:
    v = getattr(run, "violation", None)
    if v is None or not np.isfinite(getattr(v, "time", np.nan)):
        return
    ax.axvline(v.time, color=_LIMIT, lw=0.8, ls=":", gid="violation")
    if y is not None:
        ax.plot([v.time], [y], "x", color=_LIMIT, ms=8, gid="violation_point")


def _run_label(name: str, run) -> str:
    return f"{name} ({float(run.payload_kg):g} kg)"


def _stopped(run, reference=None) -> bool:
    """The run ended before the reference run did (it stopped at a violation)."""
    if reference is None:
        return getattr(run, "violation", None) is not None
    return float(np.asarray(run.t)[-1]) < float(np.asarray(reference.t)[-1]) - 1e-9


# --- figures ----------------------------------------------------------------------------------


def plot_ee_paths(result, motion=None) -> Figure:
    """Desired and actual end-effector paths for no load and full load (paper Fig. 5 / 12).

    A path in a horizontal plane (planar case) is drawn in the XY plane with the base point's
    path (x_f, y_f) of a planar base; a spatial path is drawn in 3-D with its XY, XZ and YZ
    projections. ``motion`` (a :class:`~dlcc_pin.motion.DesiredMotion`) draws the desired path
    over the whole motion; otherwise the full-load run's ``ee_des`` is used. Units: [m].
    """
    full, no = result.full_load, result.no_load
    desired = np.asarray(motion.ee if motion is not None else full.ee_des, dtype=float)
    runs = [("no load", no, _NO, "no_load"), ("full load", full, _FULL, "full_load")]
    z_all = np.concatenate([desired[:, 2], *(np.asarray(r.ee)[:, 2] for _, r, _, _ in runs)])
    planar = float(np.ptp(z_all)) < _PLANAR_TOL
    fig = Figure(figsize=(7.0, 6.0) if planar else (10.0, 8.5), layout="constrained")
    if planar:
        ax = fig.add_subplot(1, 1, 1)
        ax.plot(
            desired[:, 0],
            desired[:, 1],
            "--",
            color=_DESIRED,
            lw=1.2,
            label="desired",
            gid="desired",
        )
        for label, run, color, gid in runs:
            ee = np.asarray(run.ee)
            ax.plot(ee[:, 0], ee[:, 1], color=color, lw=1.0, label=_run_label(label, run), gid=gid)
        base = _base_xy(full)
        if base is not None:
            if motion is not None and tuple(motion.coordinate_names[:2]) == ("x_f", "y_f"):
                bd = np.asarray(motion.q)[:, :2]
                ax.plot(
                    bd[:, 0],
                    bd[:, 1],
                    ":",
                    color=_BASE,
                    lw=1.0,
                    label="base, desired",
                    gid="base_desired",
                )
            ax.plot(
                base[:, 0],
                base[:, 1],
                "-.",
                color=_BASE,
                lw=1.2,
                label="base point F (full load)",
                gid="base",
            )
        ax.plot(desired[:1, 0], desired[:1, 1], "o", color=_DESIRED, ms=5, gid="start")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        ax.set_title("End-effector paths, no load and full load (paper Fig. 5)")
        return fig
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(
        desired[:, 0],
        desired[:, 1],
        desired[:, 2],
        "--",
        color=_DESIRED,
        label="desired",
        gid="desired",
    )
    for label, run, color, gid in runs:
        ee = np.asarray(run.ee)
        ax3.plot(ee[:, 0], ee[:, 1], ee[:, 2], color=color, label=_run_label(label, run), gid=gid)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.legend(loc="upper left", fontsize="small")
    ax3.set_title("End-effector paths (paper Fig. 12)")
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2)), start=2):
        ax = fig.add_subplot(2, 2, k)
        ax.plot(desired[:, i], desired[:, j], "--", color=_DESIRED, lw=1.2, gid="desired")
        for _label, run, color, gid in runs:
            ee = np.asarray(run.ee)
            ax.plot(ee[:, i], ee[:, j], color=color, lw=1.0, gid=gid)
        ax.set_xlabel(f"{'xyz'[i]} [m]")
        ax.set_ylabel(f"{'xyz'[j]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{'xyz'[i]}{'xyz'[j]} projection", fontsize="medium")
    return fig


def plot_joints(run, *, desired: bool = True, title: str | None = None) -> Figure:
    """Positions [rad] and rates [rad/s] of the non-redundant joints vs time [s] (paper Fig. 7-8,
    17-22); the desired motion dashed (``desired``). Line gids: ``q:NAME``, ``q_des:NAME``,
    ``v:NAME``, ``v_des:NAME``."""
    t = np.asarray(run.t)
    q, v = np.asarray(run.q), np.asarray(run.v)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax_q, ax_v = fig.subplots(2, 1, sharex=True)
    for k, (name, col) in enumerate(_joint_columns(run)):
        color = f"C{k}"
        ax_q.plot(t, q[:, col], color=color, lw=1.2, label=name, gid=f"q:{name}")
        ax_v.plot(t, v[:, col], color=color, lw=1.2, label=name, gid=f"v:{name}")
        if desired:
            td = t
            ax_q.plot(
                td, np.asarray(run.q_des)[:, col], "--", color=color, lw=0.8, gid=f"q_des:{name}"
            )
            ax_v.plot(
                td, np.asarray(run.v_des)[:, col], "--", color=color, lw=0.8, gid=f"v_des:{name}"
            )
    for ax in (ax_q, ax_v):
        _mark_violation(ax, run)
        ax.grid(True, alpha=0.3)
    ax_q.set_ylabel("joint position [rad]")
    ax_v.set_ylabel("joint rate [rad/s]")
    ax_v.set_xlabel("time [s]")
    ax_q.legend(
        loc="best", fontsize="small", title="solid: actual, dashed: desired", title_fontsize="small"
    )
    stop = " - stopped at the violation" if _stopped(run) else ""
    ax_q.set_title(
        title
        or f"Joint positions and rates, payload {float(run.payload_kg):g} kg{stop} (paper Fig. 7-8)"
    )
    return fig


def plot_torques(run, *, title: str | None = None) -> Figure:
    """Applied (clipped) and commanded torques [N m] of each non-redundant joint vs time [s],
    with the speed-dependent motor limits ``tau_min``/``tau_max`` at the actual joint rates
    (paper Fig. 9-10, 14-16). Line gids: ``tau``, ``tau_cmd``, ``tau_min``, ``tau_max``."""
    t = np.asarray(run.t)
    tau, cmd = np.asarray(run.tau), np.asarray(run.tau_cmd)
    lo, hi = np.asarray(run.tau_min), np.asarray(run.tau_max)
    names = [n for n, _ in _joint_columns(run)]
    m = tau.shape[1]
    if len(names) != m:
        names = [f"joint {i + 1}" for i in range(m)]
    fig = Figure(figsize=(8.0, 2.4 * m + 0.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(m, 1, sharex=True, squeeze=False)[:, 0])
    for i, ax in enumerate(axes):
        ax.fill_between(t, lo[:, i], hi[:, i], color="0.9", lw=0, gid="envelope")
        ax.plot(t, hi[:, i], "--", color="0.35", lw=0.9, label="motor limits", gid="tau_max")
        ax.plot(t, lo[:, i], "--", color="0.35", lw=0.9, gid="tau_min")
        ax.plot(
            t, cmd[:, i], color="tab:orange", lw=0.7, alpha=0.8, label="commanded", gid="tau_cmd"
        )
        ax.plot(t, tau[:, i], color="tab:blue", lw=1.2, label="applied", gid="tau")
        _mark_violation(ax, run)
        span = np.concatenate([tau[:, i], lo[:, i], hi[:, i]])
        span = span[np.isfinite(span)]
        if span.size:
            pad = 0.08 * max(float(np.ptp(span)), 1e-9)
            ax.set_ylim(float(span.min()) - pad, float(span.max()) + pad)
        ax.set_ylabel(f"{names[i]} torque [N m]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1].set_xlabel("time [s]")
    stop = " - stopped at the violation" if _stopped(run) else ""
    axes[0].set_title(
        title or f"Joint torques, payload {float(run.payload_kg):g} kg{stop} (paper Fig. 9-10)"
    )
    return fig


def plot_tracking_error(
    runs, labels: Sequence[str] | None = None, *, tolerance_m: float | None = None
) -> Figure:
    """Tracking error ||X_d - X|| [mm] vs time [s] of one run or several, with the tolerance alpha
    (paper Fig. 13, Eq. 31). A run that stopped early is marked at its violation. Line gids:
    ``error:LABEL``, ``tolerance``."""
    if not isinstance(runs, (list, tuple)):
        runs = [runs]
    if labels is None:
        labels = [f"payload {float(r.payload_kg):g} kg" for r in runs]
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    tol = tolerance_m
    for k, (run, label) in enumerate(zip(runs, labels, strict=True)):
        err = 1e3 * np.asarray(run.tracking_error, dtype=float)
        style = "-" if k < 2 else "--"  # a third run (the limiting one) dashed, to see both
        ax.plot(run.t, err, style, color=f"C{k}", lw=1.1, label=label, gid=f"error:{label}")
        if getattr(run, "violation", None) is not None:
            _mark_violation(ax, run, y=float(err[-1]))
        if tol is None and np.isfinite(getattr(run, "tolerance_m", np.nan)):
            tol = float(run.tolerance_m)
    if tol is not None:
        ax.axhline(
            1e3 * tol,
            color="black",
            ls="--",
            lw=1.0,
            label=f"tolerance {1e3 * tol:g} mm",
            gid="tolerance",
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [mm]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title("End-effector tracking error (paper Fig. 13)")
    return fig


def _trials(result) -> dict[str, np.ndarray]:
    """Payload [kg], feasibility, max tracking error [m] and min torque margin [N m] per trial."""
    rows: list[tuple[float, bool, float, float]] = []
    trials = getattr(result, "trials", None)
    if trials is None and hasattr(result, "info"):
        trials = result.info.get("trials", [])

    def number(value) -> float:
        try:
            return float(value) if value is not None else np.nan
        except (TypeError, ValueError):  # "inf" strings of result.json are fine, others not
            return np.nan

    for tr in trials or ():
        if isinstance(tr, dict):
            rows.append(
                (
                    number(tr["payload_kg"]),
                    bool(tr["feasible"]),
                    number(tr.get("max_tracking_error_m")),
                    number(tr.get("min_torque_margin_Nm")),
                )
            )
        else:
            rows.append(
                (
                    float(tr.payload_kg),
                    bool(tr.feasible),
                    float(tr.max_tracking_error_m),
                    float(tr.min_torque_margin_Nm),
                )
            )
    a = np.array(rows, dtype=float).reshape(-1, 4)
    return {
        "payload": a[:, 0],
        "feasible": a[:, 1].astype(bool),
        "error": a[:, 2],
        "margin": a[:, 3],
    }


def _open_loop_kg(result) -> float | None:
    ol = getattr(result, "open_loop", None)
    if ol is not None:
        return float(ol.mass_kg)
    info = getattr(result, "info", None) or {}
    value = info.get("open_loop_bound_kg")
    try:
        return float(value) if value is not None else None
    except (TypeError, ValueError):
        return None


def plot_search(result) -> Figure:
    """The DLCC search: each payload tried [kg] in order, feasible (green) or not (red), and its
    max tracking error [mm] and min torque margin [N m], with the DLCC, the open-loop bound and
    the tolerance. Line gids: ``feasible``, ``infeasible``, ``dlcc``, ``open_loop``,
    ``tolerance``, ``max_error``, ``margin``."""
    tr = _trials(result)
    order = np.arange(1, tr["payload"].size + 1)
    ok = tr["feasible"]
    fig = Figure(figsize=(8.0, 6.5), layout="constrained")
    ax_s, ax_e = fig.subplots(2, 1, sharex=True)
    ax_s.plot(tr["payload"], order, color="0.7", lw=0.8, gid="order")
    ax_s.plot(
        tr["payload"][ok], order[ok], "o", color="tab:green", label="feasible", gid="feasible"
    )
    ax_s.plot(
        tr["payload"][~ok],
        order[~ok],
        "x",
        color="tab:red",
        ms=8,
        label="infeasible",
        gid="infeasible",
    )
    ax_s.set_ylabel("trial number")
    ax_s.invert_yaxis()
    dlcc = float(result.dlcc_kg)
    bound = _open_loop_kg(result)
    for ax in (ax_s, ax_e):
        ax.axvline(dlcc, color="tab:green", lw=1.0, ls="--", gid="dlcc", label=f"DLCC {dlcc:g} kg")
        if bound is not None and np.isfinite(bound):
            ax.axvline(
                bound,
                color="tab:blue",
                lw=1.0,
                ls=":",
                gid="open_loop",
                label=f"open-loop bound {bound:.3g} kg",
            )
        ax.grid(True, alpha=0.3)
    ax_s.legend(loc="best", fontsize="small")
    ax_s.set_title(f"DLCC search: {tr['payload'].size} payloads simulated")
    ax_e.plot(
        tr["payload"],
        1e3 * tr["error"],
        "s",
        color="tab:orange",
        ms=5,
        label="max tracking error",
        gid="max_error",
    )
    tol = getattr(result, "tracking_tolerance_m", None)
    if tol is not None and np.isfinite(tol):
        ax_e.axhline(
            1e3 * float(tol),
            color="black",
            ls="--",
            lw=1.0,
            gid="tolerance",
            label=f"tolerance {1e3 * float(tol):g} mm",
        )
    ax_e.set_ylabel("max tracking error [mm]")
    ax_e.set_xlabel("payload [kg]")
    ax_m = ax_e.twinx()
    ax_m.plot(
        tr["payload"],
        tr["margin"],
        "^",
        color="tab:purple",
        ms=5,
        label="min torque margin",
        gid="margin",
    )
    ax_m.set_ylabel("min torque margin [N m]")
    handles = ax_e.get_legend_handles_labels()
    more = ax_m.get_legend_handles_labels()
    ax_e.legend(handles[0] + more[0], handles[1] + more[1], loc="best", fontsize="small")
    return fig


def figure_names(result) -> list[str]:
    """The figures :func:`save_figures` writes for ``result``, in its order (file stems):
    ``torques_limiting`` only when the result has a limiting run."""
    names = ["paths", "joints", "joints_no_load", "torques", "torques_no_load"]
    names += ["tracking_error", "search"]
    if getattr(result, "limiting_run", None) is not None:
        names.append("torques_limiting")
    return names


def save_figures(
    result,
    out_dir: str | Path,
    motion=None,
    *,
    dpi: int = 110,
    names: Sequence[str] | None = None,
) -> dict[str, Path]:
    """Write the figures of a DLCC result as PNGs into ``out_dir`` (Agg canvas: headless).

    Files: ``paths.png``, ``joints.png`` / ``joints_no_load.png``, ``torques.png`` /
    ``torques_no_load.png`` (and ``torques_limiting.png`` for the first infeasible run),
    ``tracking_error.png`` (no load, full load and the limiting run), ``search.png``; ``names``
    writes only those of :func:`figure_names` (each figure is built only when written).
    Returns the paths by name (``"figure_paths"``, ...).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full, no = result.full_load, result.no_load
    lim = getattr(result, "limiting_run", None)
    known = figure_names(result)
    if names is None:
        names = known
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ParameterError(
            f"no figure {unknown[0]!r} for this result; figures: {', '.join(known)}",
            "names",
            unknown[0],
        )

    def tracking_error() -> Figure:
        err_runs: list[Any] = [no, full]
        err_labels = [_run_label("no load", no), _run_label("full load", full)]
        if lim is not None:
            err_runs.append(lim)
            err_labels.append(_run_label("first infeasible", lim))
        return plot_tracking_error(err_runs, err_labels)

    makers = {
        "paths": lambda: plot_ee_paths(result, motion),
        "joints": lambda: plot_joints(full),
        "joints_no_load": lambda: plot_joints(no),
        "torques": lambda: plot_torques(full),
        "torques_no_load": lambda: plot_torques(no),
        "tracking_error": tracking_error,
        "search": lambda: plot_search(result),
        "torques_limiting": lambda: plot_torques(lim),
    }
    paths: dict[str, Path] = {}
    for name in names:
        path = out / f"{name}.png"
        _write_png(makers[name](), path, dpi)
        paths[f"figure_{name}"] = path
    return paths


def _write_png(fig: Figure, path: Path, dpi: float) -> None:
    """``fig.savefig(path, dpi=dpi)`` in one drawing pass, the same bytes.

    With a layout engine, ``savefig`` draws twice: once with drawing disabled, to run the layout,
    then again to render with the layout switched off. Drawing the canvas once at ``dpi`` runs
    the layout from the same state at the start of that draw and renders right after it, and the
    rendered buffer is written as ``savefig``'s Agg PNG writer does (``image.imsave``): the PNG is
    byte-identical (checked on the figures of every shipped scenario) for ~20 % less time.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    imsave(path, canvas.buffer_rgba(), format="png", origin="upper", dpi=dpi)


# --- maps (dlcc sweep) -------------------------------------------------------------------------

_MAP_MARKERS = "o^sDvP*Xh<>p"


def _axis_positions(axis) -> tuple[np.ndarray, list[str] | None]:
    """Where an axis's values sit: the values themselves when numeric, else 0, 1, 2... with the
    values as tick labels."""
    if axis.numeric:
        return np.asarray(axis.values, dtype=float), None
    return np.arange(len(axis.values), dtype=float), [str(v) for v in axis.values]


def _finite(value) -> float:
    return float(value) if value is not None and math.isfinite(float(value)) else np.nan


def plot_map(rows: Sequence[Any], axes: Sequence[Any]) -> Figure:
    """A DLCC map (``dlcc sweep``): for one varied field, the DLCC and the open-loop bound
    against it [kg]; for two, a heatmap of the DLCC (first field across, second up) with each
    point's limiting joint marked (one marker per joint, legend). Points without a DLCC (error
    rows) are crosses (``gid="error"``); lines and images carry ``gid="dlcc"`` and
    ``"open_loop"``, the joint markers ``"limiting:JOINT"``.

    ``rows`` are :class:`~dlcc_pin.maps.PointResult` in grid order (the last axis fastest),
    ``axes`` the :class:`~dlcc_pin.maps.Axis` list of the map; an axis of one value is a fixed
    setting (named in the title), not a dimension.
    """
    full_shape = tuple(len(a.values) for a in axes)
    if len(rows) != int(np.prod(full_shape)):
        raise ShapeError(
            f"rows for a grid of {' x '.join(map(str, full_shape))} points",
            (int(np.prod(full_shape)),),
            (len(rows),),
        )
    fixed = [f"{a.field}={a.values[0]}" for a in axes if len(a.values) == 1]
    axes = [a for a in axes if len(a.values) > 1]  # a field set to one value is no dimension
    if not 1 <= len(axes) <= 2:
        raise ParameterError(
            f"a map figure shows one or two varied fields, found {len(axes)}", "axes", len(axes)
        )
    shape = tuple(len(a.values) for a in axes)
    dlcc = np.array([_finite(r.dlcc_kg) for r in rows]).reshape(shape)
    bound = np.array([_finite(r.open_loop_bound_kg) for r in rows]).reshape(shape)
    failed = np.array([r.error is not None for r in rows]).reshape(shape)
    joints = np.array([r.limiting_joint or "-" for r in rows], dtype=object).reshape(shape)
    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    if len(axes) == 1:
        x, labels = _axis_positions(axes[0])
        ax.plot(x, dlcc, "o-", color=_FULL, label="DLCC", gid="dlcc")
        ax.plot(x, bound, "s--", color=_LIMIT, label="open-loop bound", gid="open_loop")
        if failed.any():
            ax.plot(
                x[failed],
                np.zeros(int(failed.sum())),
                "kx",
                ms=9,
                label="no DLCC (error)",
                gid="error",
            )
        for xi, yi, j in zip(x, dlcc, joints, strict=True):
            if np.isfinite(yi):
                ax.annotate(
                    j,
                    (xi, yi),
                    textcoords="offset points",
                    xytext=(0, 6),
                    ha="center",
                    fontsize="x-small",
                )
        if labels:
            ax.set_xticks(x, labels)
        ax.set_xlabel(axes[0].field)
        ax.set_ylabel("payload [kg]")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        ax.set_title(f"DLCC against {axes[0].field}" + _fixed_note(fixed))
        return fig
    xa, ya = axes
    x, xlabels = _axis_positions(xa)
    y, ylabels = _axis_positions(ya)
    from matplotlib import colormaps

    cmap = colormaps["viridis"].with_extremes(bad="lightgray")
    image = np.ma.masked_invalid(dlcc.T)  # rows of the image: the second field
    mesh = ax.pcolormesh(_edges(x), _edges(y), image, cmap=cmap, shading="flat", gid="dlcc")
    fig.colorbar(mesh, ax=ax, label="DLCC [kg]")
    names = sorted({j for j, f in zip(joints.ravel(), failed.ravel(), strict=True) if not f})
    for k, name in enumerate(names):
        sel = (joints == name) & ~failed
        ix, iy = np.nonzero(sel)
        ax.scatter(
            x[ix],
            y[iy],
            marker=_MAP_MARKERS[k % len(_MAP_MARKERS)],
            s=36,
            facecolors="white",
            edgecolors="black",
            label=f"limited by {name}",
            gid=f"limiting:{name}",
        )
    if failed.any():
        ix, iy = np.nonzero(failed)
        ax.scatter(
            x[ix], y[iy], marker="x", s=50, color="red", label="no DLCC (error)", gid="error"
        )
    if xlabels:
        ax.set_xticks(x, xlabels)
    if ylabels:
        ax.set_yticks(y, ylabels)
    ax.set_xlabel(xa.field)
    ax.set_ylabel(ya.field)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.15), ncol=3, fontsize="small")
    ax.set_title(f"DLCC over {xa.field} and {ya.field}" + _fixed_note(fixed))
    return fig


def _fixed_note(fixed: list[str]) -> str:
    return f"\n({', '.join(fixed)})" if fixed else ""


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around the centres (half way between neighbours; unit cells for one value)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[1:] + c[:-1]) / 2
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


__all__ = [
    "figure_names",
    "plot_ee_paths",
    "plot_joints",
    "plot_map",
    "plot_search",
    "plot_torques",
    "plot_tracking_error",
    "save_figures",
]
