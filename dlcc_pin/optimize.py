"""The time law that carries the most (``dlcc optimize``).

The DLCC depends as much on how a path is timed as on the robot. This module replaces the
scenario's time laws (the end-effector trajectory's and, where the scenario has one, the base
path's) with :class:`~dlcc_pin.trajectory.SplineLaw` laws of ``K`` knots each and optimises the
knots, for one of two questions:

* **maximise** (default): at the scenario's own cycle time, the laws with the largest
  closed-loop DLCC in the scenario's design mode;
* **payload** ``M``: the shortest cycle (``[task] time_scale``, which stretches the task and the
  base path together) at which some laws carry ``M`` kg, and those laws.

Parameters: each law's knots are its relative speeds ``ds/dtau`` at ``K`` equally spaced interior
times; the optimiser works on ``y = log(v_i / v_1)``, ``i = 2..K`` (``K - 1`` free numbers per
law: the law does not depend on a common factor, and the logarithm keeps every speed > 0, so
every point tried is a monotone rest-to-rest law), boxed to ``|y| <= 3`` (speed ratios within
e^3 = 20). The knots written are scaled to be ``ds/dtau`` itself.

Stages (maximise):

1. **open-loop bound** (no simulation: :meth:`~dlcc_pin.dlcc.DlccProblem.open_loop_bound`, the
   exact payload the motors drive along the desired motion with perfect tracking): Nelder-Mead
   from the scenario's own laws (sampled at the knots), a cheap start for stage 2;
2. **closed-loop DLCC**: Nelder-Mead on the DLCC itself, each evaluation a normal DLCC search
   (:meth:`~dlcc_pin.scenario.Study.search`, every motor, the hold check and the tolerance
   applied) on a coarser payload grid, its answer interpolated between its two grid neighbours
   on the limiting margin (one more simulation when the search stopped the infeasible
   neighbour at its violation), so that the optimiser sees a continuous function; from the
   stage-1 optimum, from the scenario's own laws, and from the best named law
   (:data:`NAMED_LAWS`, sampled at the knots) when it beats both. A DLCC within a grid step
   of the hold bound (the start and end poses at rest, which no time law changes) ends it.

Payload ``M``: alternately (a) for fixed laws, the shortest time scale at which the margin at
``M`` kg (one simulation: the largest ratio of a checked quantity to its limit, <= 1 when ``M``
is feasible) is <= 1, by Brent's method (:func:`scipy.optimize.brentq`) on ``margin - 1``; (b)
at that scale, Nelder-Mead on the knots to lower the margin; until the scale stops shrinking.

Certification: the answer is a normal DLCC search (the scenario's own precision, both grid
neighbours verified) of the scenario written to ``optimized.toml``, read back from its text; with
``M``, also of the same laws at the next shorter scale tried (which must carry less than ``M``).
Every optimum is **local**: Nelder-Mead from the starts ``result.json`` lists, nothing more.

Outputs (``DIR``): ``evaluations.jsonl`` (every finished evaluation, one JSON line each, flushed
and fsynced: a killed optimisation restarts from them; a key hashes the scenario text, the
laws, the scale, the question and the version), then, written together whole or not at all
(:class:`~dlcc_pin.outputs.OutputFolder`), ``optimized.toml``, ``result.json`` and
``time_law.png``. The folder is locked for the whole run (one process writes it at a time).
"""

from __future__ import annotations

import copy
import inspect
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import cache
from .errors import ControllerError, DlccError, NoFeasiblePayloadError, ScenarioError
from .maps import PointStore
from .trajectory import MAX_SPLINE_KNOTS, SplineLaw, time_law

#: what ``dlcc optimize`` writes at the end (beside its store :data:`STORE_NAME`)
OPTIMIZE_FILES = ("optimized.toml", "result.json", "time_law.png")
#: the append-only store of finished evaluations inside the output folder
STORE_NAME = "evaluations.jsonl"
#: the named rest-to-rest laws the optimised one is compared with (``named=True``)
NAMED_LAWS = ("cubic", "quintic", "septic", "trapezoidal", "cycloidal", "harmonic")
#: the box on the optimiser's log speed ratios (|y| <= this: ratios within e^3 = 20)
LOG_RATIO_BOUND = 3.0
#: the objective of an evaluation that could not be computed (unreachable motion, failed
#: design): worse than any real value of every objective
PENALTY = 1.0e3
#: the margin cap of the extra simulations (as the DLCC search's root finding uses it)
MARGIN_CAP = 3.0


def _version() -> str:
    from ._version import __version__

    return __version__


# --- options ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class OptimizeOptions:
    """What to optimise and how hard (validated on creation; errors name the CLI option).

    Attributes:
        knots: knots per time law (>= 1; K - 1 free numbers each).
        payload_kg: None: maximise the DLCC at the scenario's cycle time; a mass [kg] > 0: the
            shortest cycle time that carries it.
        precision_kg: the payload grid [kg] of the searches during the optimisation (None: five
            times the scenario's ``[dlcc] precision``); the certification uses the scenario's own.
        bound_evaluations: stage-1 budget (None: 30 per free number).
        dlcc_evaluations: stage-2 budget per start, and in payload mode per round (None: 10 per
            free number).
        rounds: payload mode: the most alternations of (scale, laws).
        cycle_rtol: payload mode: the relative resolution of the time scale [-].
        workers: forked processes per DLCC search (``SearchOptions.workers``; 0: none).
        named: also search the DLCC of each named law of :data:`NAMED_LAWS` (every law of the
            scenario set to it) at the answer's cycle time, for comparison.
        zero_end_acceleration: the spline laws start and end with ``d2s/dtau2 = 0`` (False:
            PCHIP's own end slopes, an acceleration jump at rest as the cubic law has).
    """

    knots: int = 4
    payload_kg: float | None = None
    precision_kg: float | None = None
    bound_evaluations: int | None = None
    dlcc_evaluations: int | None = None
    rounds: int = 4
    cycle_rtol: float = 1e-3
    workers: int = 0
    named: bool = False
    zero_end_acceleration: bool = True

    def __post_init__(self) -> None:
        k = self.knots
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_SPLINE_KNOTS:
            raise ScenarioError(
                f"must be an integer from 1 to {MAX_SPLINE_KNOTS}, found {k!r}", "--knots"
            )
        m = self.payload_kg
        if m is not None and not (_is_number(m) and math.isfinite(m) and m > 0):
            raise ScenarioError(f"must be a payload > 0 kg, found {m!r}", "--payload")
        p = self.precision_kg
        if p is not None and not (_is_number(p) and math.isfinite(p) and p > 0):
            raise ScenarioError(f"must be > 0 kg, found {p!r}", "precision_kg")
        for name in ("bound_evaluations", "dlcc_evaluations"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
                raise ScenarioError(f"must be an integer >= 0, found {v!r}", name)
        if isinstance(self.rounds, bool) or not isinstance(self.rounds, int) or self.rounds < 1:
            raise ScenarioError(f"must be an integer >= 1, found {self.rounds!r}", "rounds")
        if not (_is_number(self.cycle_rtol) and 0 < self.cycle_rtol < 0.5):
            raise ScenarioError(f"must be in (0, 0.5), found {self.cycle_rtol!r}", "cycle_rtol")
        w = self.workers
        if isinstance(w, bool) or not isinstance(w, int) or w < 0:
            raise ScenarioError(f"must be an integer >= 0, found {w!r}", "--workers")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# --- where the time laws sit in a scenario -----------------------------------------------------

#: the time-law key of each part ("ee": the task trajectory, "base": the base path) of the
#: trajectory kinds whose table does not list its keys (the paper's two cases)
_PAPER_LAW_KEYS = {
    "planar_square": {"ee": "ee_time_law", "base": "base_time_law"},
    "puma_line": {"ee": "time_law", "base": "time_law"},
}


@dataclass(frozen=True)
class LawSlot:
    """One time law of the scenario that the optimisation replaces.

    Attributes:
        part: ``"ee"`` (the task trajectory) or ``"base"`` (the base path).
        table: the TOML table holding it, e.g. ``("task", "trajectory")``.
        key: its key there (``time_law``, ``ee_time_law``, ``base_time_law``).
        original: the scenario's value (a name, a table, or a list for a polyline), or the
            kind's default when the key is absent.
        mirrors: other tables of the same paper kind that carry the same key (the planar
            square's task and base-path tables both list both laws): written the same.
    """

    part: str
    table: tuple[str, ...]
    key: str
    original: Any
    mirrors: tuple[tuple[str, ...], ...] = ()

    @property
    def label(self) -> str:
        return f"[{'.'.join(self.table)}] {self.key}"


def _law_key(kind: str, part: str) -> tuple[str, Any]:
    """(key, default law) of a trajectory kind's time law for ``part``."""
    from .trajectory import TRAJECTORY_KINDS

    if kind in _PAPER_LAW_KEYS:
        from . import paper_paths

        key = _PAPER_LAW_KEYS[kind][part]
        fn = paper_paths.planar_square_case if kind == "planar_square" else paper_paths.puma_case
        return key, inspect.signature(fn).parameters[key].default
    cls = TRAJECTORY_KINDS.get(kind)
    keys = getattr(cls, "scenario_keys", {})
    if "time_law" not in keys:
        raise ScenarioError(
            f"a {kind} trajectory has no time law that dlcc optimize can set "
            f"(kinds with one: {', '.join(sorted(_law_kinds()))})"
        )
    default = cls.__dataclass_fields__[keys["time_law"]].default  # type: ignore[union-attr]
    return "time_law", default


def _law_kinds() -> list[str]:
    from .trajectory import TRAJECTORY_KINDS

    out = list(_PAPER_LAW_KEYS)
    for name in TRAJECTORY_KINDS.names():
        keys = getattr(TRAJECTORY_KINDS.get(name), "scenario_keys", {})
        if name not in out and "time_law" in keys:
            out.append(name)
    return out


def law_slots(data: Mapping) -> tuple[LawSlot, ...]:
    """The time laws of a scenario's TOML content: the task trajectory's, then the base
    path's when there is one. Raises :class:`ScenarioError` for a trajectory kind without a
    time law."""
    places = [("ee", ("task", "trajectory"))]
    if isinstance(data.get("redundancy"), Mapping) and "base_path" in data["redundancy"]:
        places.append(("base", ("redundancy", "base_path")))
    tables = {t: _sub(data, t) for _, t in places}
    slots = []
    for part, where in places:
        table = tables[where]
        kind = table.get("type")
        key, default = _law_key(kind, part)
        mirrors = tuple(
            other
            for other, t in tables.items()
            if other != where and kind in _PAPER_LAW_KEYS and t.get("type") == kind
        )
        slots.append(LawSlot(part, where, key, table.get(key, default), mirrors))
    return tuple(slots)


def _sub(data: Mapping, path: Sequence[str]) -> dict:
    out = data
    for k in path:
        out = out[k]
    return out  # type: ignore[return-value]


def _first_law(value: Any):
    """The time law a slot's value gives (the first of a polyline's list)."""
    if isinstance(value, list):
        value = value[0]
    return time_law(value)


# --- the parameters ------------------------------------------------------------------------------


def laws_from_vector(y: np.ndarray, n_slots: int, knots: int,
                     zero_end_acceleration: bool = True) -> tuple[SplineLaw, ...]:
    """The spline laws of the optimiser's vector ``y`` (``n_slots * (knots - 1)`` log speed
    ratios), each with its knots scaled to be ``ds/dtau`` at the knot times."""
    y = np.asarray(y, dtype=float).reshape(n_slots, knots - 1)
    out = []
    for row in y:
        raw = np.exp(np.concatenate([[0.0], np.clip(row, -LOG_RATIO_BOUND, LOG_RATIO_BOUND)]))
        law = SplineLaw(tuple(float(v) for v in raw), zero_end_acceleration=zero_end_acceleration)
        area = law.area
        out.append(SplineLaw(tuple(float(v) for v in raw / area),
                             zero_end_acceleration=zero_end_acceleration))
    return tuple(out)


def vector_from_laws(laws: Sequence[SplineLaw]) -> np.ndarray:
    """The optimiser's vector of spline laws (their log speed ratios to the first knot)."""
    rows = []
    for law in laws:
        k = np.maximum(np.asarray(law.knots, dtype=float), 1e-9)
        rows.append(np.clip(np.log(k[1:] / k[0]), -LOG_RATIO_BOUND, LOG_RATIO_BOUND))
    return np.concatenate(rows) if rows else np.zeros(0)


# --- evaluations and their store ---------------------------------------------------------------


@dataclass(frozen=True)
class Evaluation:
    """One objective evaluation (a row of ``evaluations.jsonl``; masses in kg, times in s).

    Attributes:
        key: the identity (scenario text, kind, laws, scale, question, version).
        kind: ``"bound"`` (open-loop bound), ``"dlcc"`` (a DLCC search) or ``"margin"`` (one
            simulation at the asked payload).
        knots: each law's knots; time_scale: the ``[task] time_scale`` [-].
        value: the objective, larger is better (the bound [kg], the interpolated DLCC [kg],
            or ``1 - margin`` [-]); ``-PENALTY`` when it could not be computed (``error``).
        dlcc_kg, bound_kg, margin: what was measured (None where not).
        searches, simulations: the DLCC searches and closed-loop simulations it took.
    """

    key: str
    kind: str
    knots: list
    time_scale: float
    value: float
    dlcc_kg: float | None = None
    bound_kg: float | None = None
    margin: float | None = None
    searches: int = 0
    simulations: int = 0
    elapsed_s: float = 0.0
    error: str | None = None

    def to_dict(self) -> dict:
        from .report import jsonable

        return jsonable(asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping) -> Evaluation:
        names = cls.__dataclass_fields__
        row = {k: v for k, v in data.items() if k in names}
        for k in ("value", "time_scale"):
            row[k] = float(row[k])
        return cls(**row)


class EvaluationStore(PointStore):
    """``evaluations.jsonl``: the maps' append-only store (:class:`~dlcc_pin.maps.PointStore`:
    one line per row, flushed and fsynced, a torn last line cut off) holding
    :class:`Evaluation` rows."""

    def load_rows(self) -> dict[str, Evaluation]:
        """Every complete row by key (a later row of a key replaces an earlier one)."""
        rows: dict[str, Evaluation] = {}
        if not self.path.exists():
            return rows
        for line in self.path.read_bytes().split(b"\n"):
            if not line.strip():
                continue
            try:
                row = Evaluation.from_dict(json.loads(line))
            except (ValueError, TypeError, KeyError):
                continue
            rows[row.key] = row
        return rows


def _interpolated_dlcc(res, problem) -> tuple[float, int]:
    """The search's DLCC refined between its two grid neighbours: linear interpolation of the
    limiting margin (<= 1 at the feasible one, > 1 at the infeasible one) to 1. Returns
    (kg, extra simulations): one when the search stopped the infeasible neighbour at its
    violation (its margin then only a lower bound), which is run again to the end."""
    lo, hi = res.dlcc_kg, res.next_infeasible_kg
    run_hi = res.limiting_run
    if hi is None or run_hi is None or not run_hi.margins:
        return float(lo), 0  # capped, above the hold bound, or a failed design
    name = max(run_hi.margins, key=run_hi.margins.get)
    extra = 0
    if not run_hi.completed:
        run_hi = problem.simulate(hi, margin_cap=MARGIN_CAP)
        extra = 1
    m_lo = res.full_load.margins.get(name, math.nan)
    m_hi = run_hi.margins.get(name, math.nan)
    if not (math.isfinite(m_lo) and math.isfinite(m_hi)) or m_hi <= m_lo:
        return float(lo), extra
    frac = min(max((1.0 - m_lo) / (m_hi - m_lo), 0.0), 1.0)
    return float(lo + frac * (hi - lo)), extra


# --- the optimisation ----------------------------------------------------------------------------


@dataclass(frozen=True)
class OptimizeResult:
    """A finished optimisation: ``content`` is ``result.json``'s content, ``toml`` the
    optimised scenario's text, ``certified`` the certifying search
    (:class:`~dlcc_pin.dlcc.DlccResult`), ``paths`` the files written."""

    content: dict
    toml: str
    certified: Any
    laws: tuple[SplineLaw, ...]
    time_scale: float
    paths: dict[str, Path] = field(default_factory=dict)

    @property
    def dlcc_kg(self) -> float:
        """The certified DLCC of the written scenario [kg]."""
        return float(self.certified.dlcc_kg)

    def summary_lines(self) -> list[str]:
        """What ``dlcc optimize`` prints: the DLCC and bounds before and after, the cycle, the
        named laws when asked, the counts."""
        c = self.content
        lines = [
            f"DLCC {c['dlcc_before_kg']:.2f} kg with the scenario's laws -> "
            f"{c['dlcc_after_kg']:.2f} kg with the optimised ones (certified: a normal search "
            "of optimized.toml)",
            f"cycle time {c['cycle_time_before_s']:.4g} s -> {c['cycle_time_after_s']:.4g} s; "
            f"open-loop bound {c['open_loop_bound_before_kg']:.2f} -> "
            f"{c['open_loop_bound_after_kg']:.2f} kg",
        ]
        if c["question"] == "payload":
            sh = c.get("shorter_cycle_same_laws") or {}
            yes = "carry" if c.get("carries_payload") else "do NOT carry"
            lines.append(
                f"{c['payload_kg']:g} kg: the optimised laws {yes} it at "
                f"{c['cycle_time_after_s']:.4g} s; at "
                f"{sh.get('cycle_time_s', math.nan):.4g} s they carry "
                + ("nothing" if sh.get("dlcc_kg") is None else f"{sh['dlcc_kg']:.2f} kg")
            )
        for row in c.get("named_laws", []):
            kg = "-" if row["dlcc_kg"] is None else f"{row['dlcc_kg']:.2f} kg"
            lines.append(f"  named law {row['law']:<11} {kg}" + (
                f" ({row['error'][:90]})" if row.get("error") else ""))
        e = c["evaluations"]
        lines.append(
            f"{e['total']} evaluations ({e['computed']} computed, {e['reused']} reused), "
            f"{c['searches']} searches, {c['simulations']} simulations; the optimum is local"
        )
        return lines


class _AtTheHoldBound(Exception):
    """A DLCC evaluation reached the hold bound: the optimisation of the DLCC is over."""


class _Run:
    """The state of one optimisation: the scenario, its law slots, the store, the counters."""

    def __init__(self, path: Path, options: OptimizeOptions, store: EvaluationStore,
                 progress: bool, log: Callable[[str], None] | None):
        from .maps import robot_files_digest, scenario_from_text
        from .scenario import tomllib

        self.path, self.opts, self.store, self.log = path, options, store, log
        self.text = path.read_text(encoding="utf-8")
        self.source, self.base_dir = str(path), str(path.resolve().parent)
        self.scenario = scenario_from_text(self.text, self.source, self.base_dir)
        self.data = tomllib.loads(self.text)
        self.slots = law_slots(self.data)
        self.scale0 = float(self.scenario.time_scale or 1.0)
        self.precision = (
            options.precision_kg
            if options.precision_kg is not None
            else 5.0 * float(self.scenario.precision)
        )
        self.digest = robot_files_digest(self.scenario)
        from .scenario import build_study

        hold = build_study(self.scenario).problem.hold_bound()  # no time law changes it
        self.hold_kg = hold.mass_kg if hold.bounded and hold.feasible_at_zero else math.inf
        self.hold = hold
        self.known = store.load_rows()
        self.reused = 0
        self.computed = 0
        self.used: dict[str, Evaluation] = {}
        self.bar = _bar(progress)

    # the variants
    def laws(self, y: np.ndarray) -> tuple[SplineLaw, ...]:
        """The spline laws of the optimiser's vector ``y``."""
        return laws_from_vector(y, len(self.slots), self.opts.knots,
                                self.opts.zero_end_acceleration)

    @property
    def dim(self) -> int:
        return len(self.slots) * (self.opts.knots - 1)

    def data_for(self, laws: Sequence[Any], scale: float) -> dict:
        """The scenario's TOML content with ``laws`` (laws or raw values) in its slots and
        ``time_scale``."""
        data = copy.deepcopy(self.data)
        for slot, law in zip(self.slots, laws, strict=True):
            value = law.to_table() if isinstance(law, SplineLaw) else _law_value(law)
            for where in (slot.table, *slot.mirrors):
                _sub(data, where)[slot.key] = copy.deepcopy(value)
        if scale != self.scale0 or "time_scale" in data.get("task", {}):
            data.setdefault("task", {})["time_scale"] = float(scale)
        return data

    def scenario_for(self, laws: Sequence[Any], scale: float):
        from .scenario import Scenario

        return Scenario.from_table(self.data_for(laws, scale), source=self.source,
                                   base_dir=self.base_dir)

    def key(self, kind: str, laws: Sequence[Any], scale: float) -> str:
        from .spec import content_hash

        return content_hash({
            "scenario": self.text,
            "kind": kind,
            "laws": [law.to_table() if isinstance(law, SplineLaw) else _law_value(law)
                     for law in laws],
            "time_scale": float(scale),
            "precision": self.precision if kind == "dlcc" else None,
            "payload": self.opts.payload_kg if kind == "margin" else None,
            "workers": None,
            "version": _version(),
            "robot_files": self.digest,
        })[:20]

    # one evaluation
    def evaluate(self, kind: str, laws: Sequence[Any], scale: float) -> Evaluation:
        key = self.key(kind, laws, scale)
        row = self.known.get(key)
        if row is not None and row.key not in self.used:
            self.reused += 1
        if row is None:
            row = self._compute(key, kind, laws, scale)
            self.store.append(row)
            self.known[key] = row
            self.computed += 1
        self.used[key] = row
        if self.bar is not None:
            self.bar.update(1)
        return row

    def _compute(self, key: str, kind: str, laws: Sequence[Any], scale: float) -> Evaluation:
        from .scenario import build_study

        t0 = time.perf_counter()
        knots = [list(law.knots) if isinstance(law, SplineLaw) else _law_value(law)
                 for law in laws]

        def row(value: float, **kw) -> Evaluation:
            return Evaluation(key, kind, knots, float(scale), float(value),
                              elapsed_s=time.perf_counter() - t0, **kw)

        try:
            with cache.disabled():  # one motion per law tried: not worth keeping on disk
                study = build_study(self.scenario_for(laws, scale))
        except DlccError as exc:  # an unreachable motion, a singular J_a, ...
            return row(-PENALTY, error=str(exc))
        problem = study.problem
        if kind == "bound":
            b = problem.open_loop_bound()
            if not b.feasible_at_zero:
                w = b.worst_excess
                value = -w.excess / w.stall_torque if w is not None else -1.0
                return row(value, bound_kg=0.0)
            mass = min(b.mass_kg, float(self.scenario.m_max))
            return row(mass, bound_kg=b.mass_kg)
        if kind == "margin":
            try:
                run = problem.simulate(float(self.opts.payload_kg), margin_cap=MARGIN_CAP)
            except DlccError as exc:
                return row(-PENALTY, error=str(exc), simulations=1)
            margin = run.margin if math.isfinite(run.margin) else PENALTY
            return row(1.0 - margin, margin=margin, simulations=1)
        try:
            res = study.search(progress=False, precision=self.precision,
                               workers=self.opts.workers)
        except NoFeasiblePayloadError as exc:
            try:
                run = problem.simulate(float(self.scenario.m_min), margin_cap=MARGIN_CAP)
                value = 1.0 - run.margin if math.isfinite(run.margin) else -PENALTY
            except DlccError:
                value = -PENALTY
            return row(max(value, -PENALTY), error=str(exc), searches=1, simulations=1)
        except ControllerError as exc:
            return row(-PENALTY, error=str(exc), searches=1)
        value, extra = _interpolated_dlcc(res, problem)
        return row(value, dlcc_kg=res.dlcc_kg, bound_kg=res.open_loop.mass_kg,
                   searches=1, simulations=res.simulations + extra)

    # the optimisers
    def maximise(self, kind: str, y0: np.ndarray, budget: int, scale: float,
                 step: float, stage: str) -> tuple[np.ndarray, float, int]:
        """Nelder-Mead on ``kind``'s value from ``y0`` within ``budget`` evaluations; returns
        (best y, its value, evaluations made). The best point seen is kept, not only the
        simplex's. A DLCC at the hold bound ends it (no law carries more)."""
        best = [np.array(y0, dtype=float), -math.inf]
        count = [0]

        def f(y: np.ndarray) -> float:
            count[0] += 1
            laws = self.laws(y)
            v = self.evaluate(kind, laws, scale).value
            if v > best[1]:
                best[0], best[1] = np.array(y, dtype=float), v
            if self.bar is not None:
                self.bar.set_postfix_str(f"{stage}: best {best[1]:.4g}")
            if kind == "dlcc" and v > self.hold_kg - self.precision:
                raise _AtTheHoldBound  # within a grid step of what any law can carry: stop
            return -v

        try:
            if self.dim == 0 or budget <= 0:
                f(np.asarray(y0, dtype=float))
                return best[0], best[1], count[0]
            self._nelder_mead(f, y0, budget, step)
        except _AtTheHoldBound:
            pass
        return best[0], best[1], count[0]

    def _nelder_mead(self, f, y0: np.ndarray, budget: int, step: float) -> None:
        from scipy.optimize import minimize

        y0 = np.clip(np.asarray(y0, dtype=float), -LOG_RATIO_BOUND, LOG_RATIO_BOUND)
        simplex = [y0]
        for i in range(self.dim):
            e = y0.copy()
            e[i] = e[i] + step if e[i] + step <= LOG_RATIO_BOUND else e[i] - step
            simplex.append(e)
        minimize(
            f,
            y0,
            method="Nelder-Mead",
            bounds=[(-LOG_RATIO_BOUND, LOG_RATIO_BOUND)] * self.dim,
            options={"maxfev": budget, "initial_simplex": np.array(simplex),
                     "xatol": 1e-3, "fatol": 1e-6},
        )

    def budget(self, given: int | None, per_dim: int) -> int:
        return given if given is not None else per_dim * max(self.dim, 1)


def _law_value(value: Any) -> Any:
    """A slot's value as a scenario holds it (a spline law as its table)."""
    if isinstance(value, SplineLaw):
        return value.to_table()
    return copy.deepcopy(value)


def _bar(enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(desc="time-law optimisation", unit="eval", leave=False)


def optimize_time_law(
    scenario: str | Path,
    out_dir: str | Path,
    options: OptimizeOptions | None = None,
    *,
    progress: bool = True,
    figure: bool = True,
    log: Callable[[str], None] | None = None,
) -> OptimizeResult:
    """Optimise the scenario's time laws (module docstring) and write ``out_dir``.

    Raises:
        ScenarioError: an unknown scenario file, a bad option, a trajectory without a time
            law, a payload above what the motors hold at rest.
        NoFeasiblePayloadError: the certifying search finds no feasible payload.
    """
    from .outputs import check_output_folder, exclusive_folder

    opts = options or OptimizeOptions()
    path = Path(scenario)
    if not path.is_file():
        raise ScenarioError(f"scenario file not found: {path}")
    out = check_output_folder(out_dir, (*OPTIMIZE_FILES, STORE_NAME))
    t0 = time.perf_counter()
    with exclusive_folder(out, "dlcc optimize"), EvaluationStore(out / STORE_NAME) as store:
        run = _Run(path, opts, store, progress, log)
        try:
            if opts.payload_kg is None:
                answer = _maximise(run)
            else:
                answer = _shortest_cycle(run)
            result = _certify_and_write(run, answer, out, figure, time.perf_counter() - t0)
        finally:
            if run.bar is not None:
                run.bar.close()
    return result


def _own_start(run: _Run) -> np.ndarray:
    """The optimiser's vector of the scenario's own laws sampled at the knots."""
    laws = [SplineLaw.sampled(_first_law(s.original), run.opts.knots,
                              zero_end_acceleration=run.opts.zero_end_acceleration)
            for s in run.slots]
    return vector_from_laws(laws)


def _say(run: _Run, text: str) -> None:
    if run.log is not None:
        run.log(text)


def _maximise(run: _Run) -> dict:
    opts = run.opts
    own = _own_start(run)
    n = len(run.slots)
    if run.bar is not None:
        run.bar.total = run.budget(opts.bound_evaluations, 30) + 3 * run.budget(
            opts.dlcc_evaluations, 10) + len(NAMED_LAWS) + 3
    y1, v1, c1 = run.maximise("bound", own, run.budget(opts.bound_evaluations, 30),
                              run.scale0, 0.3, "stage 1 open-loop bound")
    own_bound = run.evaluate("bound", run.laws(own), run.scale0).value
    _say(run, f"stage 1: open-loop bound {own_bound:.4g} -> {v1:.4g} kg ({c1} evaluations)")
    starts = [("stage-1 optimum (open-loop bound)", y1), ("the scenario's own laws, sampled", own)]
    if np.allclose(y1, own):
        starts = starts[1:]
    # a third start: the best named law (every law of the scenario set to it), sampled at the
    # knots, when its DLCC beats both starts
    values = [run.evaluate("dlcc", run.laws(y), run.scale0).value
              for _, y in starts]
    named = []
    for name in NAMED_LAWS:
        law = SplineLaw.sampled(name, opts.knots,
                                zero_end_acceleration=opts.zero_end_acceleration)
        y = vector_from_laws([law] * n)
        named.append((run.evaluate("dlcc", run.laws(y),
                                   run.scale0).value, name, y))
    top = max(named, key=lambda t: t[0])
    if top[0] > max(values):
        starts.append((f"the best named law ({top[1]}) for every law, sampled", top[2]))
    best_y, best_v, stage2 = own, -math.inf, []
    for name, y0 in starts:
        start_v = run.evaluate("dlcc", run.laws(y0), run.scale0).value
        y, v, c = run.maximise("dlcc", y0, run.budget(opts.dlcc_evaluations, 10), run.scale0,
                               0.15, f"stage 2 from {name.split(' ')[0]}")
        _say(run, f"stage 2 from {name}: DLCC {start_v:.4g} -> {v:.4g} kg ({c} evaluations)")
        stage2.append({"start": name, "knots": _knots(y0, run), "start_value_kg": start_v,
                       "best_value_kg": v, "best_knots": _knots(y, run), "evaluations": c})
        if v > best_v:
            best_y, best_v = y, v
    if best_v <= -PENALTY:
        raise NoFeasiblePayloadError(
            f"none of the {len(run.used)} spline laws tried gives a reachable motion with a "
            f"feasible payload ({_last_error(run)}); try more --knots")
    return {
        "question": "maximise payload",
        "laws": run.laws(best_y),
        "time_scale": run.scale0,
        "stages": [
            {"stage": 1, "objective": "open-loop bound [kg] (no simulation)", "start":
             "the scenario's own laws, sampled", "start_value_kg": own_bound, "best_value_kg": v1,
             "best_knots": _knots(y1, run), "evaluations": c1},
            *({"stage": 2, "objective": "closed-loop DLCC [kg], interpolated between the "
               "search's grid neighbours", **s} for s in stage2),
        ],
    }


def _last_error(run: _Run) -> str:
    """The error of the last evaluation that had one (for a message)."""
    errors = [e.error for e in run.used.values() if e.error]
    return errors[-1] if errors else "no error recorded"


def _knots(y: np.ndarray, run: _Run) -> list[list[float]]:
    return [list(law.knots) for law in run.laws(y)]


def _shortest_cycle(run: _Run) -> dict:
    """Payload mode: alternately the shortest feasible scale of fixed laws (Brent on the
    margin at the payload) and the laws that lower the margin at that scale."""
    opts = run.opts
    m = float(opts.payload_kg)
    _check_hold(run, m)
    per_round = run.budget(opts.dlcc_evaluations, 10)
    if run.bar is not None:
        run.bar.total = run.budget(opts.bound_evaluations, 30) + opts.rounds * (per_round + 12)
    own = _own_start(run)
    y1, v1, c1 = run.maximise("bound", own, run.budget(opts.bound_evaluations, 30),
                              run.scale0, 0.3, "stage 1 open-loop bound")

    def margin(y: np.ndarray, s: float) -> float:
        e = run.evaluate("margin", run.laws(y), float(s))
        return 1.0 - e.value

    starts = {"the scenario's own laws, sampled": own, "stage-1 optimum (open-loop bound)": y1}
    ranked = sorted(starts.items(), key=lambda kv: margin(kv[1], run.scale0))
    start_name, y = ranked[0]
    s_feas = _feasible_scale(run, y, margin)
    history = []
    for rnd in range(opts.rounds):
        s_feas, s_inf = _root_scale(run, y, s_feas, margin)  # (a) the laws' shortest scale
        history.append({"round": rnd + 1, "time_scale": s_feas, "knots": _knots(y, run),
                        "shorter_infeasible_scale": s_inf})
        _say(run, f"round {rnd + 1}: {m:g} kg carried at time scale {s_feas:.6g}, not at "
                  f"{s_inf:.6g}")
        if rnd + 1 == opts.rounds:
            break
        # (b) laws that carry m at the shorter scale, if the optimiser finds any
        y_new, v, _ = run.maximise("margin", y, per_round, s_inf, 0.15,
                                   f"round {rnd + 1}: margin at {m:g} kg")
        if v < 0.0:
            break
        y, s_feas = y_new, s_inf
    return {
        "question": "payload",
        "laws": run.laws(y),
        "time_scale": s_feas,
        "shorter_time_scale": history[-1]["shorter_infeasible_scale"],
        "stages": [
            {"stage": 1, "objective": "open-loop bound [kg] (no simulation)",
             "best_value_kg": v1, "best_knots": _knots(y1, run), "evaluations": c1},
            {"stage": 2, "objective": f"margin at {m:g} kg (one simulation), Brent on the time "
             "scale, Nelder-Mead on the knots", "start": start_name, "rounds": history},
        ],
    }


def _scales(run: _Run, kind: str, y: np.ndarray) -> list[float]:
    """The time scales evaluated so far for the laws of ``y`` (this run's evaluations)."""
    laws = run.laws(y)
    knots = [list(law.knots) for law in laws]
    return sorted({e.time_scale for e in run.used.values() if e.kind == kind and e.knots == knots})


def _root_scale(run: _Run, y: np.ndarray, s_feas: float, margin) -> tuple[float, float]:
    """(shortest scale found at which the laws of ``y`` carry the payload, the longest scale
    below it found not to): a shorter, infeasible scale brackets the root (x 0.85 steps),
    then Brent's method on ``margin - 1`` narrows it to ``cycle_rtol``."""
    from scipy.optimize import brentq

    s_lo = s_feas
    for _ in range(30):
        s_lo *= 0.85
        if margin(y, s_lo) > 1.0:
            break
    else:
        raise ScenarioError(f"{run.opts.payload_kg:g} kg is carried even at time scale "
                            f"{s_lo:.3g}: no shortest cycle found", "--payload")
    brentq(lambda s: margin(y, s) - 1.0, s_lo, s_feas, xtol=run.opts.cycle_rtol * s_feas)
    scales = _scales(run, "margin", y)
    feasible = [s for s in scales if margin(y, s) <= 1.0]
    best = min(feasible)
    shorter = max(s for s in scales if s < best and margin(y, s) > 1.0)
    return best, shorter


def _feasible_scale(run: _Run, y: np.ndarray, margin) -> float:
    """A time scale at which the laws of ``y`` carry the payload: the scenario's, else longer
    ones (x 1.25) up to 8 times it."""
    s = run.scale0
    while margin(y, s) > 1.0:
        s *= 1.25
        if s > 8.0 * run.scale0:
            raise ScenarioError(
                f"{run.opts.payload_kg:g} kg is not carried even at 8 times the scenario's cycle "
                "time with the laws tried", "--payload")
    return s


def _check_hold(run: _Run, m: float) -> None:
    """A payload above the hold bound (at rest at the start and end poses: no time law changes
    it) is refused before any optimisation."""
    hold = run.hold
    if hold.bounded and hold.mass_kg < m:
        raise ScenarioError(
            f"{m:g} kg is above the hold bound {hold.mass_kg:.2f} kg ({hold.where()}): the motors "
            "cannot hold it at rest, whatever the time law", "--payload")


# --- certification and files -------------------------------------------------------------------


def _certify_and_write(run: _Run, answer: dict, out: Path, figure: bool, wall: float):
    from .maps import scenario_from_text
    from .outputs import OutputFolder, writing
    from .scenario import build_study

    opts = run.opts
    laws, scale = answer["laws"], float(answer["time_scale"])
    data = run.data_for(laws, scale)
    _relocate_robot(data, run, out)
    text = _header(run, answer) + toml_text(data)
    written = scenario_from_text(text, str(out / "optimized.toml"), str(out))
    study = build_study(written)
    bar = run.bar is not None
    certified = study.search(progress=bar, workers=opts.workers)
    before_study = build_study(run.scenario)
    before = before_study.search(progress=bar, workers=opts.workers)
    content: dict[str, Any] = {
        "scenario": run.scenario.name,
        "scenario_file": str(run.path.resolve()),
        "question": answer["question"],
        "payload_kg": opts.payload_kg,
        "knots_per_law": opts.knots,
        "laws": [
            {"part": s.part, "where": s.label, "before": _law_value(s.original),
             "after": law.to_table()}
            for s, law in zip(run.slots, laws, strict=True)
        ],
        "time_scale_before": run.scale0,
        "time_scale_after": scale,
        "cycle_time_before_s": before_study.task.duration,
        "cycle_time_after_s": study.task.duration,
        "dlcc_before_kg": before.dlcc_kg,
        "dlcc_after_kg": certified.dlcc_kg,
        "open_loop_bound_before_kg": before.open_loop.mass_kg,
        "open_loop_bound_after_kg": certified.open_loop.mass_kg,
        "limiting_after": None if certified.limiting is None else str(certified.limiting),
        "certified": {
            "how": "a normal DLCC search of optimized.toml read back from its text (the "
            "scenario's own precision, both grid neighbours simulated)",
            "dlcc_kg": certified.dlcc_kg,
            "next_infeasible_kg": certified.next_infeasible_kg,
            "precision_kg": certified.precision_kg,
            "simulations": certified.simulations,
            "hold_bound_kg": None if certified.hold is None or not certified.hold.bounded
            else certified.hold.mass_kg,
        },
        "stages": answer["stages"],
        "optimum": "local: Nelder-Mead from the starts listed in 'stages'; a better law may "
        "exist elsewhere",
        "search_precision_kg": run.precision,
    }
    extra_searches, extra_sims = 2, certified.simulations + before.simulations
    if answer["question"] == "payload":
        s_inf = answer.get("shorter_time_scale")
        shorter = None
        if s_inf is not None:
            sc_inf = scenario_from_text(
                _header(run, answer) + toml_text(_relocated(run.data_for(laws, s_inf), run, out)),
                str(out / "optimized.toml"), str(out))
            st_inf = build_study(sc_inf)
            try:
                r_inf = st_inf.search(progress=bar, workers=opts.workers)
                shorter = {"time_scale": s_inf, "cycle_time_s": st_inf.task.duration,
                           "dlcc_kg": r_inf.dlcc_kg}
                extra_sims += r_inf.simulations
            except NoFeasiblePayloadError as exc:
                shorter = {"time_scale": s_inf, "cycle_time_s": st_inf.task.duration,
                           "dlcc_kg": None, "error": str(exc)}
            extra_searches += 1
        content["shorter_cycle_same_laws"] = shorter
        content["carries_payload"] = certified.dlcc_kg >= float(opts.payload_kg) - 1e-9
    if opts.named:
        content["named_laws"] = _named_laws(run, scale, bar)
        extra_searches += len(NAMED_LAWS)
        extra_sims += sum(r.get("simulations", 0) for r in content["named_laws"])
    used = list(run.used.values())
    content["evaluations"] = {"total": len(used), "computed": run.computed,
                              "reused": run.reused}
    content["searches"] = sum(e.searches for e in used) + extra_searches
    content["simulations"] = sum(e.simulations for e in used) + extra_sims
    content["wall_s"] = wall + 0.0
    content["version"] = _version()
    with OutputFolder(out, owned=OPTIMIZE_FILES) as folder, writing(folder.out):
        folder.path("optimized.toml").write_text(text, encoding="utf-8")
        if figure:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            fig = plot_time_laws(run, laws, certified)
            FigureCanvasAgg(fig)
            fig.savefig(folder.path("time_law.png"), format="png", dpi=110)
        from .report import jsonable

        folder.path("result.json").write_text(
            json.dumps(jsonable(content), indent=2) + "\n", encoding="utf-8")
        paths = folder.commit()
    return OptimizeResult(content, text, certified, tuple(laws), scale, paths)


def _named_laws(run: _Run, scale: float, bar: bool) -> list[dict]:
    """The DLCC of every law of the scenario set to each named law, at ``scale``."""
    from .scenario import build_study

    rows = []
    for name in NAMED_LAWS:
        try:
            study = build_study(run.scenario_for([name] * len(run.slots), scale))
            res = study.search(progress=bar, workers=run.opts.workers)
            rows.append({"law": name, "dlcc_kg": res.dlcc_kg,
                         "open_loop_bound_kg": res.open_loop.mass_kg,
                         "simulations": res.simulations})
        except DlccError as exc:
            rows.append({"law": name, "dlcc_kg": None, "error": str(exc)})
    return rows


def _relocate_robot(data: dict, run: _Run, out: Path) -> None:
    """A robot file given by a relative path, made relative to the output folder."""
    urdf = data.get("robot", {}).get("urdf")
    resolved = run.scenario.spec.robot.urdf
    if isinstance(urdf, str) and urdf != resolved and Path(resolved).exists():
        import os

        data["robot"]["urdf"] = os.path.relpath(Path(resolved).resolve(), out.resolve())


def _relocated(data: dict, run: _Run, out: Path) -> dict:
    _relocate_robot(data, run, out)
    return data


def _header(run: _Run, answer: dict) -> str:
    what = ("the largest closed-loop DLCC at the scenario's cycle time"
            if answer["question"] == "maximise payload"
            else f"the shortest cycle carrying {run.opts.payload_kg:g} kg")
    return (f"# Written by dlcc optimize ({_version()}) from {run.path.name}: the time laws of\n"
            f"# {what} (spline laws, {run.opts.knots} knots each; a local optimum).\n"
            "# `dlcc run` on this file reproduces result.json's dlcc_after_kg.\n\n")


def plot_time_laws(run: _Run, laws: Sequence[SplineLaw], certified):
    """s, ds/dtau and d2s/dtau2 of the optimised laws against the named ones, and the
    full-load torques of the certified search."""
    from matplotlib.figure import Figure

    tau = np.linspace(0.0, 1.0, 401)
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    titles = ("s(tau)", "ds/dtau", "d2s/dtau2")
    for name in NAMED_LAWS:
        vals = time_law(name).evaluate(tau)
        for ax, v in zip(axes[:3], vals, strict=True):
            ax.plot(tau, v, lw=0.8, color="0.6", alpha=0.8)
            if ax is axes[1]:
                ax.text(0.5, float(v[200]), name, fontsize=7, color="0.4", ha="center")
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i, (slot, law) in enumerate(zip(run.slots, laws, strict=True)):
        vals = law.evaluate(tau)
        for ax, v in zip(axes[:3], vals, strict=True):
            ax.plot(tau, v, lw=2.0, color=colours[i % 3], label=f"optimised ({slot.part})")
        own = _first_law(slot.original)
        for ax, v in zip(axes[:3], own.evaluate(tau), strict=True):
            ax.plot(tau, v, lw=1.2, ls="--", color=colours[i % 3],
                    label=f"scenario's {own.name} ({slot.part})")
        axes[1].plot(law.knot_times, law.knots, "o", color=colours[i % 3], ms=4)
    for ax, title in zip(axes[:3], titles, strict=True):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("tau [-]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    run_ = certified.full_load
    ax = axes[3]
    for j, name in enumerate(run_.joint_names):
        line = ax.plot(run_.t, run_.tau[:, j], lw=1.0, label=name)[0]
        ax.plot(run_.t, run_.tau_max[:, j], lw=0.6, ls=":", color=line.get_color())
        ax.plot(run_.t, run_.tau_min[:, j], lw=0.6, ls=":", color=line.get_color())
    ax.set_title(f"torques at full load ({certified.dlcc_kg:.2f} kg), envelope dotted",
                 fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("N m")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


# --- TOML text ---------------------------------------------------------------------------------


def toml_text(data: Mapping) -> str:
    """A TOML document of ``data`` (the content of a scenario file), written by tomli-w:
    floats with ``repr`` (read back bit for bit), nested tables as ``[a.b]`` headers. Values
    TOML cannot hold raise :class:`~dlcc_pin.errors.ScenarioError`."""
    import tomli_w

    try:
        return tomli_w.dumps(_plain_toml(data))
    except TypeError as exc:
        raise ScenarioError(f"cannot write the scenario as TOML: {exc}") from exc


def _plain_toml(value: Any) -> Any:
    """``value`` with tuples as lists and mappings as dicts (what tomli-w writes)."""
    if isinstance(value, Mapping):
        return {str(k): _plain_toml(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_toml(v) for v in value]
    return value


__all__ = [
    "NAMED_LAWS",
    "OPTIMIZE_FILES",
    "STORE_NAME",
    "Evaluation",
    "EvaluationStore",
    "LawSlot",
    "OptimizeOptions",
    "OptimizeResult",
    "law_slots",
    "laws_from_vector",
    "optimize_time_law",
    "plot_time_laws",
    "toml_text",
    "vector_from_laws",
]
