"""Robust DLCC (``dlcc robust``): the payload that stays feasible under the ``[uncertainty]`` box.

The controller is designed **once, on the nominal model**, in the scenario's design mode
(designed once: the nominal controller for every plant; identified: the nominal feedback, the
feed-forward with the mass each plant's holding torques give through the nominal model;
payload-aware: redesigned for each payload on the nominal model, not on the plant); the plant
varies over the box of :class:`~dlcc_pin.uncertainty.UncertaintyBox` (link masses and
inertias, the ``q_nr`` motors' stall torques and no-load speeds, the payload's centre-of-mass
offset). :class:`PlantProblem` is the scenario's :class:`~dlcc_pin.dlcc.DlccProblem` on one
plant: the plant's robot and motors, the nominal controller. Reported (:func:`robust_dlcc`):

* the **nominal** DLCC;
* the **open-loop corners** (:func:`open_loop_corners`): the exact open-loop bound is affine
  in the link parameters (RNEA is linear in the inertias) and monotone in each motor factor, so
  its minimum over the box is at a vertex, found in closed form for every ``q_nr`` joint
  without listing the 2^k vertices (the payload offset is taken at the corners of its box: its
  first moment enters linearly, its rotational inertia, of order |c|^2, only there);
* the **worst case found** (closed loop): the DLCC at those joints' worst open-loop corners,
  and at the plant an adversarial search finds (maximising the run's margin at the worst
  corner's DLCC: moves between vertices, then Powell's method inside the box); a worst case
  *found*, not a guarantee;
* the **sampled** figure: the largest payload feasible for all of N plants drawn uniformly in
  the box, N = ceil(ln(delta) / ln(1 - epsilon)) (459 for 1 % / 1 %): P(a plant drawn the same
  way fails at it) <= epsilon with confidence 1 - delta (each plant's DLCC found by its own
  search, assuming feasibility is monotone in the payload for each plant as the search does);
* the worst plant's parameters, its limiting constraint, a histogram of the per-plant DLCC and
  a Meshcat replay of its full-load run.

**Each plant's search** reuses the nominal bracket: it searches ``[0.75, 1.25] x`` the nominal
DLCC (on the scenario's payload grid, 10 grid steps wider above), and only when the plant is
infeasible at the lower end or reaches the upper end does it search below or above it. Plants
run on the maps engines (:class:`~dlcc_pin.maps.SerialEngine`, or
:class:`~dlcc_pin.dask_backend.DaskEngine` worker processes): a task is the scenario's table
and one plant's parameters; each worker builds the study and designs the nominal controller
once (deterministic: the same controller in every process), then runs its plants.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .dlcc import MARGIN_CAP, DlccProblem, DlccResult, find_dlcc, open_loop_bound
from .errors import (
    ControllerError,
    DlccError,
    NoFeasiblePayloadError,
    ScenarioError,
    SimulationError,
)
from .uncertainty import (
    PlantParameters,
    UncertaintyBox,
    UncertaintySpec,
    build_plant,
    epsilon_for,
    perturbed_motors,
    perturbed_robot,
)

#: files ``dlcc robust`` writes (those of an earlier run are replaced or removed)
ROBUST_FILES = ("result.json", "robust.md", "plants.csv", "histogram.png", "replay.html")

#: each plant's first search range, as fractions of the nominal DLCC
BRACKET = (0.75, 1.25)

#: default number of closed-loop runs of the adversarial search
ADVERSARIAL_EVALUATIONS = 60


# --- one plant --------------------------------------------------------------------------------


#: payload-aware designs on the nominal model, by nominal problem and payload [kg]
_AWARE_DESIGNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class PlantProblem(DlccProblem):
    """The nominal problem's checks and controller on a perturbed plant.

    Its plant (``empty``, ``motors``) is the perturbed robot and motor envelope, so its runs,
    its open-loop, hold and static bounds are the plant's; :meth:`controller_for` is the
    nominal problem's design (see the module docstring)."""

    def __init__(self, nominal: DlccProblem, robot, motors):
        super().__init__(nominal.empty.with_robot(robot), nominal.task, motors,
                         nominal.controller_factory, **nominal.settings())
        self.nominal = nominal

    def controller_for(self, plant):
        """The nominal design: the controller designed once (or with the payload identified
        through the nominal model) for every plant; payload-aware: redesigned for the
        payload on the nominal model (kept per payload)."""
        nominal = self.nominal
        if not nominal.payload_aware:
            return nominal.controller_for(plant)
        mass = float(plant.robot.payload_mass)
        designs = _AWARE_DESIGNS.setdefault(nominal, {})
        if mass not in designs:
            if len(designs) > 64:
                designs.clear()
            model = nominal.empty.with_robot(nominal.empty.robot.with_payload(mass))
            designs[mass] = nominal.controller_factory(nominal._design_model(model))
        return designs[mass]


def plant_problem(nominal: DlccProblem, p: PlantParameters) -> PlantProblem:
    """The :class:`PlantProblem` of plant ``p`` on the nominal problem."""
    robot, motors = build_plant(nominal.empty.robot, nominal.motors, p)
    return PlantProblem(nominal, robot, motors)


@dataclass(frozen=True)
class PlantOutcome:
    """One plant's DLCC search: ``dlcc_kg`` (None: not even the smallest payload is feasible,
    ``error`` says why), ``next_infeasible_kg``, the ``limiting`` violation (a dict), the
    open-loop and hold bounds [kg], ``simulations`` and ``elapsed_s``."""

    x: tuple[float, ...]
    dlcc_kg: float | None
    next_infeasible_kg: float | None = None
    limiting: dict | None = None
    open_loop_bound_kg: float | None = None
    hold_bound_kg: float | None = None
    simulations: int = 0
    elapsed_s: float = 0.0
    error: str | None = None
    capped: bool = False

    @property
    def constraint(self) -> str:
        """The limiting constraint in words (``tracking (elbow_joint) at t = 1.99 s``)."""
        if self.limiting is None:
            return self.error or ("capped at m_max" if self.capped else "-")
        lim = self.limiting
        joint = f" ({lim['joint']})" if lim.get("joint") else ""
        return f"{lim['constraint']}{joint} at t = {lim['time_s']:.3f} s"


def _grid(m_min: float, precision: float, k: int) -> float:
    return round(m_min + k * precision, 10)


def plant_search(problem: DlccProblem, nominal_kg: float, settings: Mapping[str, Any],
                 *, keep: bool = False) -> tuple[PlantOutcome, DlccResult | None]:
    """One plant's DLCC on the scenario's grid (``settings``: ``precision``, ``method``,
    ``m_min``, ``m_max`` [kg]), starting from the nominal bracket (module docstring); the
    :class:`DlccResult` too when ``keep``."""
    t0 = time.perf_counter()
    p, m0, m_max = settings["precision"], settings["m_min"], settings["m_max"]
    k_cap = math.floor((m_max - m0) / p + 1e-9)
    k_lo = max(0, math.floor((BRACKET[0] * nominal_kg - m0) / p + 1e-9))
    k_hi = min(k_cap, max(k_lo + 10, math.ceil((BRACKET[1] * nominal_kg - m0) / p) + 10))
    ranges = [(k_lo, k_hi)]
    sims, result, err = 0, None, None
    while ranges:
        lo, hi = ranges.pop()
        try:
            result = find_dlcc(problem, precision=p, method=settings["method"],
                               m_min=_grid(m0, p, lo), m_max=_grid(m0, p, hi), progress=False)
        except NoFeasiblePayloadError as exc:
            sims += 1
            if lo > 0:
                ranges.append((0, lo))
                continue
            err = str(exc)
            break
        sims += result.simulations
        if result.capped and hi < k_cap:
            ranges.append((hi, k_cap))
            continue
        break
    x = ()
    if err is not None or result is None:
        return PlantOutcome(x, None, simulations=sims, elapsed_s=time.perf_counter() - t0,
                            error=err or "no search"), None
    lim = result.limiting
    hold = result.hold
    out = PlantOutcome(
        x,
        result.dlcc_kg,
        result.next_infeasible_kg,
        None if lim is None else lim.to_dict(),
        result.open_loop.mass_kg if math.isfinite(result.open_loop.mass_kg) else None,
        hold.mass_kg if hold is not None and hold.bounded else None,
        sims,
        time.perf_counter() - t0,
        capped=result.capped,
    )
    return out, (result if keep else None)


# --- the tasks a worker runs -------------------------------------------------------------------

_STUDIES: dict = {}  # (scenario key) -> (study, box): one per worker process


def _study_of(table: dict, source: str | None):
    """The study and the box of a scenario table (built once per process)."""
    from .scenario import Scenario, build_study
    from .spec import canonical_json

    key = (canonical_json(table), source)
    if key not in _STUDIES:
        sc = Scenario.from_table(table, source=source)
        study = build_study(sc)
        box = UncertaintyBox.build(sc.spec.uncertainty, study.robot, study.empty.nonredundant,
                                   source)
        _STUDIES.clear()
        _STUDIES[key] = (study, box)
    return _STUDIES[key]


def _search_settings(sc) -> dict:
    dl = sc.spec.dlcc
    return {"precision": dl.precision, "method": dl.method, "m_min": dl.m_min,
            "m_max": dl.m_max}


def evaluate_plant(table: dict, source: str | None, x: Sequence[float],
                   nominal_kg: float) -> PlantOutcome:
    """A task of the engines: the DLCC of the plant at parameter values ``x`` of the scenario
    given as its ``table`` (``Scenario.to_table()``) with an ``[uncertainty]`` table."""
    study, box = _study_of(table, source)
    problem = plant_problem(study.problem, box.plant(x))
    out, _ = plant_search(problem, nominal_kg, _search_settings(study.scenario))
    return replace(out, x=tuple(float(v) for v in x))


# --- open-loop corners -------------------------------------------------------------------------


@dataclass(frozen=True)
class JointCorner:
    """The vertex of the box that minimises one ``q_nr`` joint's open-loop bound: ``x`` (the
    parameter values), the bound there [kg], when [s] and on which side of the envelope
    (``"upper"``: tau_max, ``"lower"``: tau_min)."""

    joint: str
    bound_kg: float
    time: float | None
    side: str | None
    x: tuple[float, ...]


@dataclass(frozen=True)
class OpenLoopCorners:
    """The open-loop bound over the box (the ``q_nr`` motors, paper Eq. 32): ``bound_kg``, the
    minimum over its 2^k vertices, and each joint's worst vertex (``joints``)."""

    bound_kg: float
    joints: tuple[JointCorner, ...]

    def worst(self) -> JointCorner:
        return min(self.joints, key=lambda c: c.bound_kg)


def _feedforward(empty, robot, t: np.ndarray) -> np.ndarray:
    return empty.with_robot(robot).feedforward(t)


def open_loop_corners(nominal: DlccProblem, box: UncertaintyBox) -> OpenLoopCorners:
    """The exact open-loop bound's minimum over the vertices of ``box``, per ``q_nr`` joint,
    in closed form (module docstring): tau = T0 + sum_p (x_p - 1) S_p + m tau1(c) with S_p the
    torque of link parameter p (computed with that factor doubled), the envelope's bounds taken
    at the worst of each motor's four (stall, no-load) corners, tau1 at the corners of the offset
    box; the bound of a sample is (tau_max - tau0) / tau1 (or the lower side's), its numerator
    least and its denominator largest at a vertex found by the signs."""
    empty, motors = nominal.empty, nominal.motors
    robot = empty.robot
    ob = open_loop_bound(empty, motors)
    t, T0 = ob.t, ob.tau0
    qd = empty.desired_state(t)[0][:, empty.m:]
    names = box.names
    lo_x, hi_x = box.low, box.high
    inertial = [i for i, n in enumerate(names) if n.split(":")[0] in ("mass", "inertia")]
    S = {}
    for i in inertial:
        kind, link = names[i].split(":", 1)
        doubled = perturbed_robot(robot, **{kind: {link: 2.0}})
        S[i] = _feedforward(empty, doubled, t) - T0
    d_up = sum((np.maximum((lo_x[i] - 1) * S[i], (hi_x[i] - 1) * S[i]) for i in inertial),
               np.zeros_like(T0))
    d_dn = sum((np.minimum((lo_x[i] - 1) * S[i], (hi_x[i] - 1) * S[i]) for i in inertial),
               np.zeros_like(T0))
    tau0_max, tau0_min = T0 + d_up, T0 + d_dn
    # motors: the four (stall, no-load) corners of every joint at once
    index = {n: i for i, n in enumerate(names)}

    def factors(kind: str, side: int) -> np.ndarray:
        out = np.ones(len(box.joints))
        for j, joint in enumerate(box.joints):
            i = index.get(f"{kind}:{joint}")
            if i is not None:
                out[j] = (lo_x[i], hi_x[i])[side]
        return out

    combos = [(a, b) for a in (0, 1) for b in (0, 1)]
    limits = [perturbed_motors(motors, factors("stall_torque", a),
                               factors("no_load_speed", b)).limits(qd) for a, b in combos]
    his = np.stack([h for _, h in limits])  # (4, T, m)
    los = np.stack([lo for lo, _ in limits])
    hi_min, hi_arg = his.min(axis=0), his.argmin(axis=0)
    lo_max, lo_arg = los.max(axis=0), los.argmax(axis=0)
    # the payload per kg at the corners of the offset box
    axes = [(lo, hi) if hi > lo else (lo,) for lo, hi in box.spec.payload_offset]
    offsets = [np.array([a, b, c]) for a in axes[0] for b in axes[1] for c in axes[2]]
    base = robot.with_payload(0.0)
    tau1 = [(_feedforward(empty, base.with_payload(1.0, offset=c), t) - T0) if np.any(c)
            else ob.tau1 for c in offsets]
    corners = []
    for j, joint in enumerate(box.joints):
        best = (math.inf, None, None, None)  # bound, sample, offset corner, side
        empty_ok = np.all(tau0_max[:, j] <= hi_min[:, j] + 1e-9) and np.all(
            tau0_min[:, j] >= lo_max[:, j] - 1e-9)
        if not empty_ok:
            over = np.maximum(tau0_max[:, j] - hi_min[:, j], lo_max[:, j] - tau0_min[:, j])
            k = int(np.argmax(over))
            side = "upper" if tau0_max[k, j] - hi_min[k, j] >= lo_max[k, j] - tau0_min[k, j] \
                else "lower"
            best = (0.0, k, 0, side)
        else:
            for ci, t1 in enumerate(tau1):
                col = t1[:, j]
                with np.errstate(divide="ignore", invalid="ignore"):
                    up = np.where(col > 0, (hi_min[:, j] - tau0_max[:, j]) / col,
                                  np.where(col < 0, (tau0_min[:, j] - lo_max[:, j]) / -col,
                                           np.inf))
                k = int(np.argmin(up))
                if up[k] < best[0]:
                    best = (float(max(up[k], 0.0)), k, ci, "upper" if col[k] > 0 else "lower")
        bound, k, ci, side = best
        if k is None:
            corners.append(JointCorner(joint, math.inf, None, None, tuple(box.nominal)))
            continue
        corners.append(JointCorner(joint, bound, float(t[k]), side, _vertex(
            box, j, k, side, S, hi_arg if side == "upper" else lo_arg, combos, offsets[ci])))
    return OpenLoopCorners(min((c.bound_kg for c in corners), default=math.inf), tuple(corners))


def _vertex(box: UncertaintyBox, j: int, k: int, side: str, S: dict, arg: np.ndarray,
            combos, offset) -> tuple[float, ...]:
    """The vertex behind joint j's bound at sample k: each link parameter at the end that
    raises (upper side) or lowers (lower side) the torque, joint j's motor at its worst
    corner, the other motors at their low ends, the offset corner."""
    x = np.array(box.low, dtype=float)
    a, b = combos[int(arg[k, j])]
    for i, name in enumerate(box.names):
        kind, what = name.split(":", 1)
        if i in S:
            raise_torque = S[i][k, j] >= 0.0
            x[i] = box.high[i] if raise_torque == (side == "upper") else box.low[i]
        elif kind in ("stall_torque", "no_load_speed") and what == box.joints[j]:
            x[i] = (box.low[i], box.high[i])[a if kind == "stall_torque" else b]
        elif kind == "payload_offset":
            x[i] = offset["xyz".index(what)]
    return tuple(float(v) for v in x)


# --- the adversarial search -------------------------------------------------------------------


def _margin(nominal: DlccProblem, box: UncertaintyBox, x: np.ndarray, mass: float) -> float:
    """The run's margin (largest ratio of a checked quantity to its limit, capped at
    :data:`MARGIN_CAP`) of the plant at ``x`` carrying ``mass`` [kg], and the hold bound's
    (the binding joint's torque at rest against its limit): > 1 is infeasible."""
    problem = plant_problem(nominal, box.plant(np.clip(x, box.low, box.high)))
    hold = problem.hold_bound()
    held = 0.0
    if hold.bounded:
        if mass > hold.mass_kg:
            return MARGIN_CAP
        held = hold.torque(mass) / hold.limit if hold.limit else 0.0
    try:
        run = problem.simulate(mass, margin_cap=MARGIN_CAP)
    except (ControllerError, SimulationError):
        return MARGIN_CAP
    margin = max(float(run.margin), held)
    return min(margin, MARGIN_CAP) if math.isfinite(margin) else MARGIN_CAP


@dataclass(frozen=True)
class AdversarialResult:
    """The adversarial search's best plant at ``payload_kg``: its ``x``, its ``margin`` (> 1:
    the plant fails there), the closed-loop runs it took, its start and the start's margin."""

    x: tuple[float, ...]
    margin: float
    payload_kg: float
    evaluations: int
    start: tuple[float, ...]
    start_margin: float


def adversarial_search(nominal: DlccProblem, box: UncertaintyBox, start: Sequence[float],
                       mass: float, evaluations: int = ADVERSARIAL_EVALUATIONS,
                       bar=None) -> AdversarialResult:
    """Maximise the run's margin at ``mass`` [kg] over the box from ``start``, in at most
    ``evaluations`` closed-loop runs: first over the vertices (each parameter moved to its
    other end in turn, a move kept when it raises the margin, until a sweep keeps none), then,
    with the runs left, Powell's method (``scipy.optimize.minimize``, bounded) inside the box
    from the best vertex."""
    from scipy.optimize import minimize

    span = np.where(box.high > box.low, box.high - box.low, 1.0)
    seen: dict[tuple, float] = {}

    def margin(x: np.ndarray) -> float:
        x = np.clip(np.asarray(x, dtype=float), box.low, box.high)
        key = tuple(float(v) for v in np.round(x, 12))
        if key not in seen:
            if len(seen) >= evaluations:
                return -math.inf  # the budget is spent
            seen[key] = _margin(nominal, box, x, mass)
            if bar is not None:
                bar.update(1)
        return seen[key]

    x = np.asarray(start, dtype=float)
    m0 = best = margin(x)
    improved = True
    while improved and len(seen) < evaluations and box.size:
        improved = False
        for i in range(box.size):
            trial = x.copy()
            trial[i] = box.low[i] if trial[i] > 0.5 * (box.low[i] + box.high[i]) else box.high[i]
            m = margin(trial)
            if m > best:
                x, best, improved = trial, m, True
    left = evaluations - len(seen)
    if box.size and left > 1:
        minimize(lambda u: -max(margin(box.low + u * span), -MARGIN_CAP),
                 (x - box.low) / span, method="Powell", bounds=[(0.0, 1.0)] * box.size,
                 options={"maxfev": left, "xtol": 1e-3, "ftol": 1e-4})
    key = max(seen, key=seen.get)
    return AdversarialResult(key, seen[key], float(mass), len(seen),
                             tuple(float(v) for v in start), m0)


# --- the whole study ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantFigure:
    """A plant named in the report: where it came from (``"corner:JOINT"``,
    ``"adversarial"``, ``"sample:I"``), its parameters and its search."""

    origin: str
    parameters: PlantParameters
    outcome: PlantOutcome

    def to_dict(self) -> dict:
        o = self.outcome
        return {
            "origin": self.origin,
            "dlcc_kg": o.dlcc_kg,
            "next_infeasible_kg": o.next_infeasible_kg,
            "limiting": o.limiting,
            "limited_by": o.constraint,
            "open_loop_bound_kg": o.open_loop_bound_kg,
            "hold_bound_kg": o.hold_bound_kg,
            "simulations": o.simulations,
            "error": o.error,
            "parameters": self.parameters.to_dict(),
            "x": list(o.x),
        }


@dataclass
class RobustResult:
    """What :func:`robust_dlcc` found (see the module docstring); ``worst_run`` is the worst
    plant's full search (its full-load run for the replay), ``paths`` the files written."""

    scenario: str
    scenario_file: str | None
    spec: UncertaintySpec
    box: UncertaintyBox
    nominal: DlccResult
    open_loop: OpenLoopCorners
    corner_open_loop_kg: list[float]
    corners: list[PlantFigure]
    adversarial: AdversarialResult | None
    adversarial_plant: PlantFigure | None
    samples: list[PlantFigure]
    delta: float
    epsilon: float
    worst: PlantFigure | None
    worst_run: DlccResult | None
    worst_robot: Any
    engine: str
    wall_s: float
    task: Any = None
    paths: dict = field(default_factory=dict)

    @property
    def worst_found(self) -> PlantFigure | None:
        """The corner or adversarial plant with the smallest DLCC."""
        found = [p for p in (*self.corners, self.adversarial_plant) if p is not None]
        return _smallest(found)

    @property
    def sampled_kg(self) -> float | None:
        """The largest payload feasible for all the sampled plants (None: one carries none)."""
        if not self.samples:
            return None
        values = [s.outcome.dlcc_kg for s in self.samples]
        return None if any(v is None for v in values) else min(values)

    @property
    def guarantee(self) -> str:
        n = len(self.samples)
        return (f"all {n} plants drawn uniformly in the box carry it: P(a plant drawn the same "
                f"way fails) <= {self.epsilon:.4g} with confidence {1 - self.delta:.4g} "
                f"(N = {n} >= ln(delta) / ln(1 - epsilon))")


def _smallest(plants: Sequence[PlantFigure]) -> PlantFigure | None:
    if not plants:
        return None
    return min(plants, key=lambda p: -math.inf if p.outcome.dlcc_kg is None
               else p.outcome.dlcc_kg)


@dataclass(frozen=True)
class RobustOptions:
    """How :func:`robust_dlcc` runs: ``samples`` (None: N of the table's epsilon and delta;
    then epsilon follows from N and delta), ``adversarial_evaluations`` (closed-loop runs of
    the adversarial search, 0: none), ``progress`` (bars), ``replay`` (the worst plant's
    Meshcat page)."""

    samples: int | None = None
    adversarial_evaluations: int = ADVERSARIAL_EVALUATIONS
    progress: bool = True
    replay: bool = True

    def __post_init__(self) -> None:
        if self.samples is not None and (isinstance(self.samples, bool)
                                         or int(self.samples) != self.samples
                                         or self.samples < 1):
            raise DlccError(f"--samples must be an integer >= 1, found {self.samples!r}")
        if self.adversarial_evaluations < 0:
            raise DlccError("adversarial_evaluations must be >= 0, found "
                            f"{self.adversarial_evaluations}")


def robust_dlcc(scenario, engine=None, options: RobustOptions | None = None,
                log: Callable[[str], None] | None = None) -> RobustResult:
    """The robust DLCC of ``scenario`` (a path or a :class:`~dlcc_pin.scenario.Scenario` with
    an ``[uncertainty]`` table) on ``engine`` (default: this process; see the module
    docstring)."""
    from .maps import SerialEngine
    from .scenario import Scenario, build_study, load_scenario

    opts = options or RobustOptions()
    t_start = time.perf_counter()
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    spec = sc.spec.uncertainty
    if spec is None:
        raise ScenarioError("the scenario has no [uncertainty] table: add one to state the "
                            "intervals (docs/scenario.md, [uncertainty])", "uncertainty",
                            sc.source)
    say = log or (lambda line: None)
    study = build_study(sc)
    box = UncertaintyBox.build(spec, study.robot, study.empty.nonredundant, sc.source)
    if spec.friction > 0.0:
        say(f"note: [uncertainty] friction = {spec.friction:g} is recorded, not used: every "
            "plant keeps the nominal joint friction in this version")
    nominal = study.search(progress=opts.progress)
    settings = _search_settings(sc)
    say(f"nominal DLCC {nominal.dlcc_kg:.2f} kg; {box.size} uncertain parameters")
    ol = open_loop_corners(study.problem, box)
    candidates: dict[tuple, str] = {}
    for c in ol.joints:
        if math.isfinite(c.bound_kg):
            candidates.setdefault(c.x, f"corner:{c.joint}")
    corner_ol = [
        _finite_or_none(open_loop_bound(
            *_plant_parts(study.problem, box, x), joint_motors=study.problem.joint_motors
        ).mass_kg) for x in candidates
    ]
    n = opts.samples if opts.samples is not None else spec.samples
    epsilon = spec.epsilon if opts.samples is None else epsilon_for(n, spec.delta)
    xs = box.sample(n)
    table = sc.to_table()
    tasks = [(i, (table, sc.source, list(x), nominal.dlcc_kg))
             for i, x in enumerate([*candidates, *map(tuple, xs)])]
    engine = SerialEngine() if engine is None else engine
    outcomes: dict[int, PlantOutcome] = {}
    bar = _bar(opts.progress, len(tasks), "plants")
    _STUDIES[(_canonical(table), sc.source)] = (study, box)  # the serial engine reuses it
    try:
        with engine as eng:
            for i, outcome in eng.run(evaluate_plant, tasks):
                if not isinstance(outcome, PlantOutcome):
                    raise DlccError(f"plant {i} failed ({outcome.kind}): {outcome.message}")
                outcomes[i] = outcome
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"{outcome.dlcc_kg} kg")
    finally:
        if bar is not None:
            bar.close()
    origins = list(candidates.values())
    corners = [PlantFigure(o, box.plant(x), outcomes[i])
               for i, (x, o) in enumerate(zip(candidates, origins, strict=True))]
    samples = [PlantFigure(f"sample:{i}", box.plant(x), outcomes[len(corners) + i])
               for i, x in enumerate(xs)]
    adv, adv_plant = None, None
    worst_corner = _smallest(corners)
    if opts.adversarial_evaluations > 0 and worst_corner is not None and box.size:
        target = worst_corner.outcome.dlcc_kg or settings["m_min"]
        abar = _bar(opts.progress, opts.adversarial_evaluations, "adversarial runs")
        try:
            adv = adversarial_search(study.problem, box, worst_corner.outcome.x, target,
                                     opts.adversarial_evaluations, abar)
        finally:
            if abar is not None:
                abar.close()
        outcome = evaluate_plant(table, sc.source, adv.x, nominal.dlcc_kg)
        adv_plant = PlantFigure("adversarial", box.plant(adv.x), outcome)
        say(f"adversarial search: margin {adv.margin:.4g} at {target:.2f} kg after "
            f"{adv.evaluations} runs; DLCC there {outcome.dlcc_kg} kg")
    everyone = [*corners, *([adv_plant] if adv_plant else []), *samples]
    worst = _smallest(everyone)
    worst_run, worst_robot = None, None
    if worst is not None and worst.outcome.dlcc_kg is not None:
        problem = plant_problem(study.problem, worst.parameters)
        _, worst_run = plant_search(problem, nominal.dlcc_kg, settings, keep=True)
        worst_robot = problem.empty.robot
    return RobustResult(
        sc.name, sc.source, spec, box, nominal, ol, corner_ol, corners, adv, adv_plant,
        samples, spec.delta, epsilon, worst, worst_run, worst_robot,
        getattr(engine, "description", "serial"), time.perf_counter() - t_start, study.task,
    )


def _canonical(table: dict) -> str:
    from .spec import canonical_json

    return canonical_json(table)


def _plant_parts(nominal: DlccProblem, box: UncertaintyBox, x):
    robot, motors = build_plant(nominal.empty.robot, nominal.motors, box.plant(x))
    return nominal.empty.with_robot(robot), motors


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _bar(enabled: bool, total: int, unit: str):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="robust DLCC", unit=unit.split()[-1], leave=False)


# --- the files ---------------------------------------------------------------------------------


def _kg(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f} kg"


def json_content(r: RobustResult) -> dict:
    """``result.json``: every figure, the box, the plants (module docstring)."""
    from ._version import __version__

    nom = r.nominal
    wf = r.worst_found
    return {
        "scenario": r.scenario,
        "scenario_file": r.scenario_file,
        "uncertainty": {**r.spec.to_table(), **r.box.to_dict(),
                        "friction_note": "recorded, not used: every plant keeps the nominal "
                                         "joint friction"},
        "controller": nom.controller.get("design", None),
        "controller_description": nom.controller.get("design_description"),
        "nominal": {
            "dlcc_kg": nom.dlcc_kg,
            "next_infeasible_kg": nom.next_infeasible_kg,
            "limiting": None if nom.limiting is None else nom.limiting.to_dict(),
            "open_loop_bound_kg": _finite_or_none(nom.open_loop.mass_kg),
            "simulations": nom.simulations,
        },
        "open_loop_corners": {
            "bound_kg": _finite_or_none(r.open_loop.bound_kg),
            "note": "the exact open-loop bound's minimum over the box's vertices for the q_nr "
                    "motors (closed form); the payload offset at its box's corners",
            "joints": [{"joint": c.joint, "bound_kg": _finite_or_none(c.bound_kg),
                        "time_s": c.time, "side": c.side,
                        "parameters": r.box.plant(c.x).to_dict()} for c in r.open_loop.joints],
            "candidates_open_loop_bound_kg": r.corner_open_loop_kg,
        },
        "corners": [c.to_dict() for c in r.corners],
        "adversarial": None if r.adversarial is None else {
            "payload_kg": r.adversarial.payload_kg,
            "margin": r.adversarial.margin,
            "start_margin": r.adversarial.start_margin,
            "evaluations": r.adversarial.evaluations,
            "plant": r.adversarial_plant.to_dict(),
        },
        "worst_found": None if wf is None else {
            **wf.to_dict(),
            "note": "the smallest DLCC at the corners and the adversarial plant: a worst case "
                    "found, not a guarantee",
        },
        "sampled": {
            "dlcc_kg": r.sampled_kg,
            "samples": len(r.samples),
            "epsilon": r.epsilon,
            "delta": r.delta,
            "seed": r.spec.seed,
            "guarantee": r.guarantee,
            "binding": None if not r.samples else _smallest(r.samples).to_dict(),
        },
        "worst_plant": None if r.worst is None else r.worst.to_dict(),
        "plants": [s.to_dict() for s in r.samples],
        "engine": r.engine,
        "wall_s": r.wall_s,
        "version": __version__,
    }


def markdown_text(r: RobustResult) -> str:
    """``robust.md``: the figures beside the nominal one, the worst plant."""
    wf, worst = r.worst_found, r.worst
    lines = [
        f"# Robust DLCC: {r.scenario}",
        "",
        f"{r.box.size} uncertain parameters; controller {r.nominal.controller.get('design')}"
        " on the nominal model.",
        "",
        "| figure | DLCC | limited by |",
        "| --- | ---: | --- |",
        f"| nominal | {_kg(r.nominal.dlcc_kg)} | "
        f"{r.nominal.limiting if r.nominal.limiting else '-'} |",
        "| open-loop bound, worst corner (q_nr motors) | "
        f"{_kg(_finite_or_none(r.open_loop.bound_kg))} | "
        f"{r.open_loop.worst().joint if r.open_loop.joints else '-'} |",
    ]
    for c in r.corners:
        lines.append(f"| closed loop at {c.origin} | {_kg(c.outcome.dlcc_kg)} | "
                     f"{c.outcome.constraint} |")
    if r.adversarial_plant is not None:
        a = r.adversarial
        lines.append(f"| adversarial (margin {a.margin:.4g} at {a.payload_kg:.2f} kg, "
                     f"{a.evaluations} runs) | {_kg(r.adversarial_plant.outcome.dlcc_kg)} | "
                     f"{r.adversarial_plant.outcome.constraint} |")
    if wf is not None:
        lines.append(f"| **worst found** (not a guarantee) | **{_kg(wf.outcome.dlcc_kg)}** | "
                     f"{wf.outcome.constraint} ({wf.origin}) |")
    lines.append(f"| **sampled** (N = {len(r.samples)}, epsilon {r.epsilon:.3g}, delta "
                 f"{r.delta:.3g}) | **{_kg(r.sampled_kg)}** | "
                 + (_smallest(r.samples).outcome.constraint if r.samples else "-") + " |")
    lines += ["", f"Sampled: {r.guarantee}.", ""]
    if worst is not None:
        lines += [f"Worst plant ({worst.origin}): DLCC {_kg(worst.outcome.dlcc_kg)}, limited by "
                  f"{worst.outcome.constraint}; parameters:", "", "```json",
                  json.dumps(worst.parameters.to_dict(), indent=1), "```", ""]
    lines.append(f"{len(r.samples) + len(r.corners)} plant searches on {r.engine}, "
                 f"{r.wall_s:.1f} s.")
    return "\n".join(lines) + "\n"


def csv_text(r: RobustResult) -> str:
    """``plants.csv``: one line per plant (corners, adversarial, samples)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["origin", "dlcc_kg", "next_infeasible_kg", "limited_by", "simulations",
                *r.box.names])
    plants = [*r.corners, *([r.adversarial_plant] if r.adversarial_plant else []), *r.samples]
    for p in plants:
        o = p.outcome
        w.writerow([p.origin, "" if o.dlcc_kg is None else o.dlcc_kg,
                    "" if o.next_infeasible_kg is None else o.next_infeasible_kg,
                    o.constraint, o.simulations, *o.x])
    return buf.getvalue()


def plot_histogram(r: RobustResult):
    """The per-plant DLCC of the sampled plants, with the nominal, worst-found and sampled
    figures as lines."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.0), layout="constrained")
    ax = fig.add_subplot()
    values = [s.outcome.dlcc_kg for s in r.samples if s.outcome.dlcc_kg is not None]
    if values:
        # bins on the payload grid (whole grid steps each, at most about 40 bins)
        p = r.nominal.precision_kg
        step = p * max(1, math.ceil((max(values) - min(values)) / p / 40))
        edges = np.arange(min(values) - 0.5 * p, max(values) + step, step)
        ax.hist(values, bins=edges, color="tab:blue", alpha=0.8)
    ax.axvline(r.nominal.dlcc_kg, color="k", lw=1.2, label=f"nominal {r.nominal.dlcc_kg:.2f} kg")
    wf = r.worst_found
    if wf is not None and wf.outcome.dlcc_kg is not None:
        ax.axvline(wf.outcome.dlcc_kg, color="tab:red", ls="--",
                   label=f"worst found {wf.outcome.dlcc_kg:.2f} kg")
    if r.sampled_kg is not None:
        ax.axvline(r.sampled_kg, color="tab:green", ls=":",
                   label=f"sampled {r.sampled_kg:.2f} kg (N = {len(r.samples)})")
    ax.set_xlabel("per-plant DLCC [kg]")
    ax.set_ylabel("plants")
    ax.set_title(f"{r.scenario}: DLCC of {len(r.samples)} sampled plants", fontsize=10)
    ax.legend(fontsize=8)
    return fig


def write_robust(result: RobustResult, out_dir: str | Path, *, figure: bool = True,
                 replay: bool = True) -> dict:
    """``result.json``, ``robust.md``, ``plants.csv``, ``histogram.png`` and (``replay``, when
    the worst plant was searched) ``replay.html`` of the worst plant's full-load run, written
    together, whole or not at all. Returns the final paths by file name."""
    from .outputs import OutputFolder, file_manifest, writing

    with OutputFolder(out_dir, owned=ROBUST_FILES) as folder, writing(folder.out):
        folder.path("robust.md").write_text(markdown_text(result), encoding="utf-8")
        folder.path("plants.csv").write_text(csv_text(result), encoding="utf-8")
        if figure:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            fig = plot_histogram(result)
            FigureCanvasAgg(fig)
            fig.savefig(folder.path("histogram.png"), format="png", dpi=110)
        if replay and result.worst_run is not None and result.worst_robot is not None:
            try:
                from .replay import write_replay_html

                write_replay_html(result.worst_robot, result.worst_run,
                                  folder.path("replay.html"), task=result.task)
            except (ImportError, DlccError):
                pass  # the replay is an extra: the figures stand without it
        names = sorted(p.name for p in folder.staging.iterdir())
        content = json_content(result)
        content["files"] = file_manifest(folder.staging, names)
        folder.path("result.json").write_text(json.dumps(content, indent=2) + "\n",
                                              encoding="utf-8")
        return folder.commit()


__all__ = [
    "ADVERSARIAL_EVALUATIONS",
    "BRACKET",
    "ROBUST_FILES",
    "AdversarialResult",
    "JointCorner",
    "OpenLoopCorners",
    "PlantFigure",
    "PlantOutcome",
    "PlantProblem",
    "RobustOptions",
    "RobustResult",
    "adversarial_search",
    "csv_text",
    "evaluate_plant",
    "json_content",
    "markdown_text",
    "open_loop_corners",
    "plant_problem",
    "plant_search",
    "plot_histogram",
    "robust_dlcc",
    "write_robust",
]
