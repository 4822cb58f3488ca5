"""The ladder (``dlcc compare``): one scenario's payload figures from static to closed loop.

A DLCC depends on what the controller is assumed to know. The ladder puts every figure of one
scenario side by side, from the most optimistic bound to the closed-loop designs:

1. the static bound (gravity only, at rest, at every sample of the desired path: the figure of
   MoveIt's ``getMaxPayload`` or Robotics Toolbox's ``paycap``) and the hold bound (the start
   and end poses at rest);
2. the exact open-loop bound (perfect tracking of the desired motion within the motors);
3. the closed-loop DLCC of every design mode (:data:`RUNGS`), for each controller type asked:
   designed once for the empty robot (the paper's flow), with integral action, with an
   identified payload in the feed-forward, and payload-aware (redesigned for the exact mass).

Data flow: :func:`plan_ladder` (the scenario, the controllers, one map point per available
closed-loop rung; a rung whose overrides the scenario refuses is kept as "not available") ->
:func:`run_ladder` (the points on the maps engine, :func:`dlcc_pin.maps.run_map`, stored in
``DIR/points/`` so that a rerun reuses them) -> :func:`ladder_rows` and :func:`quote` ->
``ladder.md``, ``ladder.csv``, ``ladder.json``, ``ladder.png`` in ``DIR``, written together,
whole or not at all (:class:`~dlcc_pin.outputs.OutputFolder`).

The figure to quote (:func:`quote`) is the largest closed-loop DLCC among the realistic designs
(:data:`REALISTIC`: integral action, identified payload), never above the open-loop bound or
the static and hold bounds. The payload-aware DLCC is not quoted: it assumes the controller
knows the exact mass it is handed.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import DlccError, ScenarioError


@dataclass(frozen=True)
class Rung:
    """One closed-loop design mode: its name and the scenario overrides that select it."""

    name: str
    overrides: tuple[tuple[str, Any], ...]

    @property
    def design(self) -> dict:
        return dict(self.overrides)


#: the closed-loop rungs, from the paper's flow to the optimistic payload-aware design
RUNGS = (
    Rung(
        "designed once (paper)",
        (("controller.payload_aware", False), ("controller.integral", False)),
    ),
    Rung(
        "integral action",
        (("controller.payload_aware", False), ("controller.integral", True)),
    ),
    Rung(
        "identified payload",
        (
            ("controller.payload_aware", False),
            ("controller.integral", True),
            ("controller.design", "identified"),
        ),
    ),
    Rung(
        "payload-aware",
        (("controller.payload_aware", True), ("controller.integral", False)),
    ),
)
#: the rungs whose DLCC may be quoted: they do not assume the controller knows the mass
REALISTIC = ("integral action", "identified payload")
#: the bound rows, in ladder order
BOUNDS = ("static bound", "hold bound", "open-loop bound")
#: what ``dlcc compare`` writes into its folder (the map store is in ``points/``)
LADDER_FILES = ("ladder.md", "ladder.csv", "ladder.json", "ladder.png")
POINTS_DIR = "points"
UNBOUNDED_NOTE = "unbounded: gravity does no work on the actuated joints"


@dataclass(frozen=True)
class LadderPlan:
    """What a ladder computes.

    Attributes:
        source: the scenario file; name: the scenario's name.
        controllers: the controller types, in the order asked.
        map: the closed-loop points (:class:`~dlcc_pin.maps.MapPlan`).
        cells: one ``(controller, rung, point index or None, note)`` per closed-loop rung in
            ladder order; the index is into ``map.points``, None for a rung not available
            (``note`` says why).
    """

    source: str
    name: str
    controllers: tuple[str, ...]
    map: Any
    cells: tuple[tuple[str, Rung, int | None, str | None], ...]


def parse_controllers(text: str | Sequence[str] | None, default: str) -> tuple[str, ...]:
    """``"ghjb,lqr"`` (or a list) -> the controller names, checked against the registry.

    Raises:
        ScenarioError: an unknown or repeated name (the message lists the valid ones), or an
            empty list.
    """
    from .controllers import CONTROLLERS

    valid = CONTROLLERS.names()
    if text is None:
        return (default,)
    items = text.split(",") if isinstance(text, str) else list(text)
    names = tuple(n.strip() for n in items)
    if not names or any(not n for n in names):
        raise ScenarioError(
            f"an empty controller name in {text!r}; valid: {', '.join(valid)}", "--controller"
        )
    for n in names:
        if n not in valid:
            raise ScenarioError(
                f"unknown controller {n!r}; valid: {', '.join(valid)}", "--controller"
            )
        if names.count(n) > 1:
            raise ScenarioError(f"the controller {n!r} is listed twice", "--controller")
    return names


def plan_ladder(scenario: str | Path, controllers: str | Sequence[str] | None = None) -> LadderPlan:
    """The ladder's plan: every closed-loop rung of every controller, checked against the
    scenario before any computation (a rung the scenario refuses, e.g. a design mode this
    version does not have, is kept as "not available" with the reason)."""
    from .maps import (
        Axis,
        MapPlan,
        MapPoint,
        _version,
        point_key,
        robot_files_digest,
        scenario_from_text,
    )
    from .sweep import apply_variant

    path = Path(scenario)
    if not path.is_file():
        raise ScenarioError(f"scenario file not found: {path}")
    text = path.read_text()
    source, base_dir = str(path), str(path.resolve().parent)
    sc = scenario_from_text(text, source, base_dir)
    names = parse_controllers(controllers, sc.controller)
    version = _version()
    points, keys, cells = [], [], []
    for ctrl in names:
        for rung in RUNGS:
            overrides = {"controller": ctrl, **rung.design}
            try:
                variant = apply_variant(sc, overrides)
            except ScenarioError as exc:
                where = f"[{exc.field}] " if exc.field else ""
                cells.append((ctrl, rung, None, f"not available: {where}{exc.message}"))
                continue
            cells.append((ctrl, rung, len(points), None))
            points.append(MapPoint(tuple(overrides.items())))
            keys.append(point_key(text, overrides, version, robot_files_digest(variant)))
    fields_ = []
    for p in points:
        for k in p.overrides:
            if k not in fields_:
                fields_.append(k)
    axes = tuple(
        Axis(k, tuple(dict.fromkeys(p.overrides[k] for p in points if k in p.overrides)))
        for k in fields_
    )
    plan = MapPlan(
        text, source, base_dir, axes, tuple(points), tuple(keys), version, sc.paper.get("dlcc_kg")
    )
    return LadderPlan(source, sc.name, names, plan, tuple(cells))


@dataclass(frozen=True)
class LadderRow:
    """One rung of the ladder (masses in kg, times in s).

    Attributes:
        rung: the bound (:data:`BOUNDS`) or design mode (:data:`RUNGS`); kind: ``"bound"`` or
            ``"closed loop"``; controller: its type (None for a bound).
        design: the scenario overrides of the rung (empty for a bound).
        dlcc_kg: the DLCC or bound (``inf``: unbounded; None: not available or failed).
        limiting_constraint, limiting_joint, limiting_time_s: what limits it, where and when.
        simulations, elapsed_s: the closed-loop runs of the search and its wall time.
        note: why there is no figure (not available, an error), or None.
        saturated_fraction: the fraction of the full-load run's steps with a torque clipped
            to its motor's envelope [-] (closed-loop rungs).
    """

    rung: str
    kind: str
    controller: str | None
    design: dict
    dlcc_kg: float | None
    limiting_constraint: str | None = None
    limiting_joint: str | None = None
    limiting_time_s: float | None = None
    simulations: int = 0
    elapsed_s: float = 0.0
    note: str | None = None
    saturated_fraction: float | None = None

    def to_dict(self) -> dict:
        from .report import jsonable

        return jsonable(self.__dict__)


@dataclass(frozen=True)
class Quote:
    """The figure to quote: ``kg`` (None: no realistic design gave one), the row it comes from
    (``rung``, ``controller``, its DLCC ``dlcc_kg``), the bound that caps it (``capped_by``)
    and the sentence that says so (``line``)."""

    kg: float | None
    rung: str | None
    controller: str | None
    dlcc_kg: float | None
    capped_by: str | None
    line: str

    def to_dict(self) -> dict:
        from .report import jsonable

        return jsonable(self.__dict__)


@dataclass(frozen=True)
class LadderResult:
    """A finished ladder: its plan, the rows in ladder order, the quote, the map it ran."""

    plan: LadderPlan
    rows: tuple[LadderRow, ...]
    quote: Quote
    map: Any
    wall_s: float
    paths: dict[str, Path] = field(default_factory=dict)


def _finite_or_none(value) -> float | None:
    return None if value is None else float(value)


def ladder_rows(plan: LadderPlan, points: Sequence) -> tuple[LadderRow, ...]:
    """The ladder's rows from the closed-loop points' results (:class:`PointResult`, in the
    order of ``plan.map.points``): the bounds (from the first point with a result: they do
    not depend on the controller), then every closed-loop rung of every controller."""
    ok = [p for p in points if p.ok]
    src = ok[0] if ok else None

    def bound(name: str, kg, joint, t, missing: str, constraint: str) -> LadderRow:
        if src is None:
            return LadderRow(name, "bound", None, {}, None, note="no closed-loop point ran")
        if kg is None:
            return LadderRow(name, "bound", None, {}, None, note=missing)
        return LadderRow(
            name,
            "bound",
            None,
            {},
            float(kg),
            limiting_constraint=None if math.isinf(kg) else constraint,
            limiting_joint=joint,
            limiting_time_s=_finite_or_none(t),
            note=UNBOUNDED_NOTE if math.isinf(kg) else None,
        )

    g = (lambda k: getattr(src, k, None)) if src is not None else (lambda k: None)
    rows = [
        bound(
            "static bound",
            g("static_bound_kg"),
            g("static_joint"),
            g("static_time_s"),
            "not available: this version does not compute the static bound",
            "torque at rest",
        ),
        bound(
            "hold bound",
            g("hold_bound_kg"),
            g("hold_joint"),
            g("hold_time_s"),
            "not available: this version does not compute the hold bound",
            "torque at rest",
        ),
        bound(
            "open-loop bound",
            g("open_loop_bound_kg"),
            g("open_loop_joint"),
            g("open_loop_time_s"),
            "not available",
            "torque",
        ),
    ]
    for ctrl, rung, index, note in plan.cells:
        if index is None:
            rows.append(LadderRow(rung.name, "closed loop", ctrl, rung.design, None, note=note))
            continue
        p = points[index]
        if not p.ok:
            rows.append(
                LadderRow(
                    rung.name,
                    "closed loop",
                    ctrl,
                    rung.design,
                    None,
                    elapsed_s=p.elapsed_s,
                    note=f"failed ({p.error_kind}): {p.error}",
                )
            )
            continue
        constraint = getattr(p, "limiting_constraint", None)
        if constraint is None and p.limiting:  # a row of an older version: the text's head
            constraint = p.limiting.split(" ", 1)[0]
        joint = p.limiting_joint if p.limiting_joint != constraint else None
        rows.append(
            LadderRow(
                rung.name,
                "closed loop",
                ctrl,
                rung.design,
                float(p.dlcc_kg),
                limiting_constraint=constraint if p.limiting else "none (capped at m_max)",
                limiting_joint=joint,
                limiting_time_s=_finite_or_none(getattr(p, "limiting_time_s", None)),
                simulations=p.simulations,
                elapsed_s=p.elapsed_s,
                saturated_fraction=p.saturated_fraction,
            )
        )
    return tuple(rows)


def quote(rows: Sequence[LadderRow]) -> Quote:
    """The figure to quote: the largest closed-loop DLCC among the :data:`REALISTIC` rungs,
    never above the hold bound (what the motors hold at rest at the start and end poses: a
    payload above it cannot even be picked up; the search already never reports one).

    The open-loop and static bounds are *not* caps: a closed loop may carry more than the
    exact open-loop bound (its torques then saturate and the tracking tolerance absorbs the
    lag; Eq. 31-33 allow it), and a moving arm may pass a pose where it could not hold the
    payload still. The line says so when the quoted figure is above either of them, with the
    full-load run's saturated fraction, so that a user who wants the conservative figure
    sees it.
    """
    candidates = [
        r for r in rows if r.kind == "closed loop" and r.rung in REALISTIC and r.dlcc_kg is not None
    ]
    if not candidates:
        return Quote(
            None,
            None,
            None,
            None,
            None,
            "quote: none - no realistic design (" + ", ".join(REALISTIC) + ") gave a DLCC "
            "here; the designed-once and payload-aware figures are not a payload to promise",
        )
    best = max(candidates, key=lambda r: r.dlcc_kg)  # the first of equals: ladder order
    kg, capped_by = best.dlcc_kg, None
    bounds = {
        r.rung: r.dlcc_kg
        for r in rows
        if r.kind == "bound" and r.dlcc_kg is not None and math.isfinite(r.dlcc_kg)
    }
    hold = bounds.get("hold bound")
    if hold is not None and hold < kg:
        kg, capped_by = hold, "hold bound"
    aware = [r for r in rows if r.rung == "payload-aware" and r.dlcc_kg is not None]
    why = (
        f"quote {kg:.2f} kg: the largest closed-loop DLCC of a realistic design, "
        f"'{best.rung}' with {best.controller} ({best.dlcc_kg:.2f} kg), which does not assume "
        "the controller knows the payload's mass"
    )
    if capped_by:
        why += f", capped at the {capped_by} ({kg:.2f} kg)"
    above = [f"the {name} ({b:.2f} kg)" for name, b in bounds.items()
             if name != "hold bound" and b < kg]
    if above:
        sat = best.saturated_fraction
        how = "" if sat is None else f" on {100 * sat:.1f} % of the full-load run's steps"
        why += (
            f"; above {' and '.join(above)}: the motors saturate{how} and the tracking "
            "tolerance absorbs it (quote the smallest bound for a payload that never saturates)"
        )
    if aware:
        top = max(aware, key=lambda r: r.dlcc_kg)
        why += (
            f"; not the payload-aware {top.dlcc_kg:.2f} kg, which assumes the exact mass is known"
        )
    return Quote(kg, best.rung, best.controller, best.dlcc_kg, capped_by, why)


def engine_for(workers: int | None = None, scheduler: str | None = None, retries: int = 1):
    """The maps engine of ``--workers`` / ``--scheduler`` (as ``dlcc sweep`` chooses it):
    ``workers == 0`` this process, else Dask."""
    if workers is not None and workers < 0:
        raise DlccError(f"--workers must be >= 0, found {workers}")
    if workers == 0:
        from .maps import SerialEngine

        return SerialEngine()
    from .dask_backend import DaskEngine

    return DaskEngine(workers, scheduler, retries=retries)


def run_ladder(
    plan: LadderPlan | str | Path,
    out_dir: str | Path,
    engine=None,
    *,
    controllers: str | Sequence[str] | None = None,
    progress: bool = True,
    figure: bool = True,
    log: Callable[[str], None] | None = None,
) -> LadderResult:
    """Run the ladder's closed-loop points (default engine: this process) with the map store
    in ``out_dir/points/`` (a rerun reuses every point), then write ``ladder.md``,
    ``ladder.csv``, ``ladder.json`` and ``ladder.png`` into ``out_dir``. The folder is locked
    for the whole run (:func:`~dlcc_pin.outputs.exclusive_folder`)."""
    from .maps import SerialEngine, run_map
    from .outputs import check_output_folder, exclusive_folder

    t0 = time.perf_counter()
    if not isinstance(plan, LadderPlan):
        plan = plan_ladder(plan, controllers)
    out = check_output_folder(out_dir, LADDER_FILES)
    with exclusive_folder(out, "dlcc compare"):
        if plan.map.points:
            result = run_map(
                plan.map,
                out / POINTS_DIR,
                SerialEngine() if engine is None else engine,
                progress=progress,
                figure=False,
                log=log,
            )
            points = result.rows
        else:
            result, points = None, ()
        rows = ladder_rows(plan, points)
        ladder = LadderResult(plan, rows, quote(rows), result, time.perf_counter() - t0)
        paths = write_ladder(ladder, out, figure=figure)
    return LadderResult(**{**ladder.__dict__, "paths": paths})


# --- the files ---------------------------------------------------------------------------------


def _kg(value: float | None) -> str:
    if value is None:
        return "-"
    return "unbounded" if math.isinf(value) else f"{value:.2f}"


def _limit(row: LadderRow) -> str:
    if row.dlcc_kg is None or math.isinf(row.dlcc_kg):
        return row.note or "-"
    if row.limiting_constraint is None:
        return "-"
    text = row.limiting_constraint
    if row.limiting_joint:
        text += f" at {row.limiting_joint}"
    if row.limiting_time_s is not None and math.isfinite(row.limiting_time_s):
        text += f", t = {row.limiting_time_s:.2f} s"
    return text


def _design_text(design: dict) -> str:
    return ", ".join(f"{k.split('.', 1)[-1]}={json.dumps(v)}" for k, v in design.items()) or "-"


def markdown_text(result: LadderResult) -> str:
    """The ladder as a markdown table, the quote line and how it was run."""
    lines = [
        f"# DLCC ladder: {result.plan.name}",
        "",
        f"scenario `{result.plan.source}`, controllers: {', '.join(result.plan.controllers)}",
        "",
        "| rung | controller | design | DLCC [kg] | limited by | sims | time [s] |",
        "| --- | --- | --- | ---: | --- | ---: | ---: |",
    ]
    for r in result.rows:
        cells = [
            r.rung,
            r.controller or "-",
            _design_text(r.design),
            _kg(r.dlcc_kg),
            _limit(r),
            str(r.simulations) if r.kind == "closed loop" else "-",
            f"{r.elapsed_s:.1f}" if r.kind == "closed loop" else "-",
        ]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    lines += ["", result.quote.line, ""]
    m = result.map
    if m is not None:
        where = f" on {m.engine}" if m.computed else ""
        lines.append(
            f"{len(m.rows)} closed-loop searches: {m.computed} computed{where}, {m.reused} "
            f"reused, {m.failed} failed; wall time {result.wall_s:.1f} s"
        )
        lines.append("")
    return "\n".join(lines)


CSV_COLUMNS = (
    "rung",
    "kind",
    "controller",
    "design",
    "dlcc_kg",
    "limiting_constraint",
    "limiting_joint",
    "limiting_time_s",
    "simulations",
    "elapsed_s",
    "note",
)


def csv_text(result: LadderResult) -> str:
    """One line per row (:data:`CSV_COLUMNS`; ``design`` as JSON, ``dlcc_kg`` ``inf`` when
    unbounded, empty when there is no figure)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in result.rows:
        d = r.to_dict()
        d["design"] = json.dumps(r.design)
        w.writerow(["" if d[c] is None else d[c] for c in CSV_COLUMNS])
    return buf.getvalue()


def json_content(result: LadderResult) -> dict:
    """The content of ``ladder.json``."""
    from .maps import _version

    return {
        "scenario": result.plan.name,
        "scenario_file": str(Path(result.plan.source).resolve()),
        "controllers": list(result.plan.controllers),
        "rows": [r.to_dict() for r in result.rows],
        "quote": result.quote.to_dict(),
        "engine": None if result.map is None else result.map.engine,
        "wall_s": result.wall_s,
        "version": _version(),
    }


def plot_ladder(result: LadderResult):
    """Horizontal bars, one per row (top: the static bound), the limiting constraint written
    on each; an unbounded bound is a hatched bar to the edge, labelled "unbounded"."""
    from matplotlib.figure import Figure

    rows = result.rows
    finite = [r.dlcc_kg for r in rows if r.dlcc_kg is not None and math.isfinite(r.dlcc_kg)]
    top = max(finite, default=1.0) or 1.0
    edge = 1.25 * top
    fig = Figure(figsize=(9.0, 0.45 * len(rows) + 1.6), layout="constrained")
    ax = fig.add_subplot()
    colours = {"bound": "0.6", "closed loop": "tab:blue"}
    labels = []
    for i, r in enumerate(rows):
        labels.append(r.rung + (f" ({r.controller})" if r.controller else ""))
        quoted = (
            result.quote.rung == r.rung
            and result.quote.controller == r.controller
            and r.kind == "closed loop"
        )
        colour = "tab:green" if quoted else colours[r.kind]
        if r.rung == "payload-aware":
            colour = "tab:orange"
        if r.dlcc_kg is None:
            ax.text(0.01 * edge, i, (r.note or "-")[:70], va="center", fontsize=8, color="0.3")
            continue
        if math.isinf(r.dlcc_kg):
            ax.barh(i, edge, color="white", edgecolor=colour, hatch="//")
            ax.text(0.01 * edge, i, "unbounded", va="center", fontsize=8)
            continue
        ax.barh(i, r.dlcc_kg, color=colour)
        ax.text(
            r.dlcc_kg + 0.01 * edge,
            i,
            f"{r.dlcc_kg:.2f} kg  {_limit(r)}",
            va="center",
            fontsize=8,
        )
    ax.set_yticks(range(len(rows)), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0.0, edge * 1.35)
    ax.set_xlabel("payload [kg]")
    q = result.quote
    ax.set_title(
        f"{result.plan.name}: "
        + (f"quote {q.kg:.2f} kg ({q.rung}, {q.controller})" if q.kg is not None else "no quote"),
        fontsize=10,
    )
    if q.kg is not None:
        ax.axvline(q.kg, color="tab:green", lw=1.0, ls="--")
    return fig


def write_ladder(result: LadderResult, out_dir: str | Path, *, figure: bool = True) -> dict:
    """``ladder.md``, ``ladder.csv``, ``ladder.json`` and (``figure``) ``ladder.png``, written
    together, whole or not at all. Returns the final paths by kind (``"md"``, ...)."""
    from .outputs import OutputFolder, writing

    texts = {
        "md": ("ladder.md", markdown_text(result)),
        "csv": ("ladder.csv", csv_text(result)),
        "json": ("ladder.json", json.dumps(json_content(result), indent=2) + "\n"),
    }
    with OutputFolder(out_dir, owned=LADDER_FILES) as folder, writing(folder.out):
        for name, text in texts.values():
            folder.path(name).write_text(text, encoding="utf-8")
        if figure:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            fig = plot_ladder(result)
            FigureCanvasAgg(fig)
            fig.savefig(folder.path("ladder.png"), format="png", dpi=110)
            texts["png"] = ("ladder.png", "")
        final = folder.commit()
    return {kind: final[name] for kind, (name, _) in texts.items()}


__all__ = [
    "BOUNDS",
    "LADDER_FILES",
    "REALISTIC",
    "RUNGS",
    "LadderPlan",
    "LadderResult",
    "LadderRow",
    "Quote",
    "Rung",
    "csv_text",
    "engine_for",
    "json_content",
    "ladder_rows",
    "markdown_text",
    "parse_controllers",
    "plan_ladder",
    "plot_ladder",
    "quote",
    "run_ladder",
    "write_ladder",
]
