"""The DLCC search (paper Figure 3) and the open-loop bound, on the planar case (LQR, coarse).

``planar_result`` is a real bisection (precision 2 kg). Its bookkeeping is checked against its
own trials; the scan is run on the same problem from just below the answer (same payload grid,
so the same simulations decide); the open-loop bound is recomputed independently: a robot with
the payload (``with_payload``), ``rnea`` at every sample of the desired motion, and the motor
envelope of paper Eq. 32 from the scenario's numbers.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from dlcc_pin.dlcc import DlccProblem, OpenLoopBound, SearchOptions, find_dlcc, open_loop_bound
from dlcc_pin.errors import DlccError, NoFeasiblePayloadError
from dlcc_pin.motor import MotorEnvelope
from dlcc_pin.reduced import ReducedModel
from dlcc_pin.report import result_dict
from dlcc_pin.scenario import build_study
from dlcc_pin.simulate import Violation

NR = [3, 4]


@pytest.fixture(scope="module")
def lqr_study(planar_scenario, planar_study):
    """The problem planar_result was searched on (LQR, payload-aware, the scenario's alpha)."""
    sc = planar_scenario.with_overrides(controller="lqr", payload_aware=True)
    return build_study(sc, motion=planar_study.motion)


@pytest.fixture(scope="module")
def short_problem(lqr_study):
    """The first 0.6 s of the planar motion (runs of ~0.1 s) for the search logic: LQR,
    payload-aware, alpha = 1 cm, dt = 2 ms."""
    m = lqr_study.motion
    n = 121
    fields = ("t", "q", "qdot", "qddot", "ee", "condition")
    fields += ("holonomic_residual", "nonholonomic_residual", "velocity_residual")
    short = dataclasses.replace(m, **{f: getattr(m, f)[:n] for f in fields})
    assert short.duration == pytest.approx(0.6)
    empty = ReducedModel(lqr_study.robot, short, ("joint1", "joint2"))
    return DlccProblem(
        empty,
        lqr_study.task,
        lqr_study.motors,
        lqr_study.controller_factory,
        tolerance=0.01,
        payload_aware=True,
        dt=0.002,
    )


def envelope_violation(robot, motion, mass, stall, no_load):
    """Largest excess [N m] of the inverse-dynamics torques over paper Eq. 32 along the motion,
    at every grid time with both one-sided accelerations (``qddot`` and ``qddot_left``: at a
    corner of the square the end of the previous side decelerates hardest). Returns the excess,
    the grid index, the joint (and, as a fourth item, the accelerations that bind)."""
    loaded = robot.with_payload(mass)
    slope = stall / no_load
    hi = stall - slope * motion.qdot[:, NR]
    lo = -stall - slope * motion.qdot[:, NR]
    worst = None
    for acc in (motion.qddot, motion.qddot_left):
        tau = np.array(
            [loaded.rnea(q, v, a)[NR] for q, v, a in zip(motion.q, motion.qdot, acc, strict=True)]
        )
        excess = np.maximum(tau - hi, lo - tau)
        k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
        if worst is None or excess[k, j] > worst[0]:
            worst = (float(excess[k, j]), int(k), int(j), acc)
    return worst


# --- bookkeeping of a real search ---------------------------------------------------------------


def test_bookkeeping(planar_result):
    """dlcc_kg was simulated and feasible, next_infeasible_kg simulated and infeasible, one
    precision apart (1e-9 kg); the stored runs and the limiting violation are theirs."""
    r = planar_result
    trials = {round(t.payload_kg, 9): t for t in r.trials}
    assert r.method == "bisection" and r.precision_kg == 2.0
    assert trials[round(r.dlcc_kg, 9)].feasible
    assert r.next_infeasible_kg is not None
    assert not trials[round(r.next_infeasible_kg, 9)].feasible
    assert r.next_infeasible_kg - r.dlcc_kg == pytest.approx(r.precision_kg, abs=1e-9)
    assert r.simulations == len(r.trials) == len(trials)  # no payload simulated twice
    assert r.full_load.payload_kg == r.dlcc_kg and r.full_load.feasible
    assert r.no_load.payload_kg == 0.0 and r.no_load.feasible
    assert r.limiting_run.payload_kg == r.next_infeasible_kg
    assert r.limiting == r.limiting_run.violation
    assert isinstance(r.limiting, Violation) and r.limiting.constraint in ("tracking", "torque")
    assert r.limiting.joint in (None, "joint1", "joint2")
    assert 0.0 < r.limiting.time <= 12.0
    # every feasible payload lies below every infeasible one (monotone on what was simulated)
    ok = [t.payload_kg for t in r.trials if t.feasible]
    bad = [t.payload_kg for t in r.trials if not t.feasible]
    assert max(ok) == r.dlcc_kg and min(bad) == r.next_infeasible_kg
    # payloads on the grid m_min + k * precision
    for t in r.trials:
        assert t.payload_kg / r.precision_kg == pytest.approx(round(t.payload_kg / r.precision_kg))
    assert not r.capped and r.non_monotone == ()


def test_result_json_ready(planar_result):
    d = result_dict(planar_result, scenario="planar_square")
    text = json.dumps(d)
    back = json.loads(text)
    for key in (
        "dlcc_kg",
        "precision_kg",
        "open_loop_bound_kg",
        "limiting",
        "next_infeasible_kg",
        "simulations",
        "elapsed_s",
        "tracking_tolerance_m",
        "controller",
    ):
        assert key in back, key
    assert back["dlcc_kg"] == planar_result.dlcc_kg
    assert back["limiting"]["constraint"] == planar_result.limiting.constraint
    assert back["controller"]["name"] == "lqr"
    assert len(back["trials"]) == planar_result.simulations


def test_scan_agrees_with_bisection(planar_result, lqr_study):
    """The paper's fixed-increment scan from one step below the bisection's answer finds the
    same DLCC and the same first infeasible payload (the scan's stepping over several feasible
    payloads is exercised on the short motion below)."""
    r = planar_result
    scan = find_dlcc(
        lqr_study.problem,
        precision=r.precision_kg,
        method="scan",
        m_min=r.dlcc_kg - r.precision_kg,
        progress=False,
    )
    assert scan.method == "scan"
    assert scan.dlcc_kg == pytest.approx(r.dlcc_kg, abs=1e-9)
    assert scan.next_infeasible_kg == pytest.approx(r.next_infeasible_kg, abs=1e-9)
    assert [t.payload_kg for t in scan.trials] == pytest.approx(
        [r.dlcc_kg + k * r.precision_kg for k in (-1, 0, 1)]
    )
    assert scan.limiting.constraint == r.limiting.constraint
    assert scan.limiting.time == pytest.approx(r.limiting.time, abs=1e-9)


# --- open-loop bound ------------------------------------------------------------------------------


def test_open_loop_bound_recomputed(planar_result, planar_study, planar_scenario):
    """With payload = bound, the inverse-dynamics torques along the desired motion stay in the
    envelope (max excess <= 1e-9 N m, binding at the reported joint and time); with bound +
    0.01 kg they leave it by about 0.01 kg times the binding torque per kg (within 10 %)."""
    bound = planar_result.open_loop
    assert bound.feasible_at_zero and math.isfinite(bound.mass_kg) and bound.mass_kg > 0
    stall = np.array(planar_scenario.stall_torque)
    no_load = np.array(planar_scenario.no_load_speed)
    robot, motion = planar_study.robot, planar_study.motion
    at, k, j, _ = envelope_violation(robot, motion, bound.mass_kg, stall, no_load)
    assert at <= 1e-9
    assert at >= -1e-6  # binding: the envelope is touched
    assert ("joint1", "joint2")[j] == bound.joint
    assert motion.t[k] == pytest.approx(bound.time, abs=1e-9)
    above, k2, j2, acc = envelope_violation(robot, motion, bound.mass_kg + 0.01, stall, no_load)
    per_kg = abs(
        robot.with_payload(1.0).rnea(motion.q[k2], motion.qdot[k2], acc[k2])[NR[j2]]
        - robot.rnea(motion.q[k2], motion.qdot[k2], acc[k2])[NR[j2]]
    )
    assert above > 0.0
    assert above == pytest.approx(0.01 * per_kg, rel=0.1)
    # empty robot: inside with a margin
    zero, _, _, _ = envelope_violation(robot, motion, 0.0, stall, no_load)
    assert zero < -1.0


def test_open_loop_torques_affine_in_payload(planar_result, planar_study):
    """tau0 + m tau1 equals rnea of the robot with m = 3.7 kg at every 50th sample (1e-9 N m)."""
    b = planar_result.open_loop
    robot, motion = planar_study.robot, planar_study.motion
    loaded = robot.with_payload(3.7)
    for k in range(0, len(motion.t), 50):
        tau = loaded.rnea(motion.q[k], motion.qdot[k], motion.qddot[k])[NR]
        np.testing.assert_allclose(b.tau0[k] + 3.7 * b.tau1[k], tau, rtol=0, atol=1e-9)


# --- strict torque, infeasible, bad arguments -----------------------------------------------------


def test_no_feasible_payload(lqr_study):
    """Even m_min = 100 kg is infeasible: NoFeasiblePayloadError naming the payload, with the
    violation attached."""
    with pytest.raises(NoFeasiblePayloadError) as info:
        find_dlcc(lqr_study.problem, precision=1.0, m_min=100.0, m_max=200.0, progress=False)
    err = info.value
    assert "100" in str(err)
    assert isinstance(err.reason, Violation)
    assert err.reason.constraint == "tracking"
    assert err.reason.value > lqr_study.problem.tolerance
    assert isinstance(err, RuntimeError)


def test_bad_search_arguments(lqr_study):
    with pytest.raises(DlccError, match="bisection, scan"):
        find_dlcc(lqr_study.problem, method="golden", progress=False)
    with pytest.raises(DlccError, match="precision must be > 0"):
        find_dlcc(lqr_study.problem, precision=0.0, progress=False)
    with pytest.raises(DlccError, match="valid: precision, method, m_min"):
        find_dlcc(lqr_study.problem, precission=0.1, progress=False)
    with pytest.raises(DlccError, match="m_max"):
        SearchOptions(m_min=2.0, m_max=1.0)  # validated on creation, before any trial


def test_search_options_and_keywords_are_the_same_search(short_problem):
    opts = SearchOptions(precision=1.0, m_max=50.0, progress=False)
    a = find_dlcc(short_problem, opts)
    b = find_dlcc(short_problem, precision=1.0, m_max=50.0, progress=False)
    assert (a.dlcc_kg, a.simulations, a.found_by) == (b.dlcc_kg, b.simulations, b.found_by)
    assert [t.payload_kg for t in a.trials] == [t.payload_kg for t in b.trials]


# --- search logic on a short motion ---------------------------------------------------------------


@pytest.fixture(scope="module")
def short_bisection(short_problem):
    return find_dlcc(short_problem, precision=1.0, progress=False)


def test_short_bisection_and_scan_agree(short_problem, short_bisection):
    """Bisection at 1 kg and the scan from 3 kg below its answer agree; every simulated payload
    up to the DLCC is feasible and every one above infeasible (monotone on the samples)."""
    bis = short_bisection
    scan = find_dlcc(
        short_problem, precision=1.0, method="scan", m_min=bis.dlcc_kg - 3.0, progress=False
    )
    assert scan.dlcc_kg == pytest.approx(bis.dlcc_kg, abs=1e-9)
    assert scan.next_infeasible_kg == pytest.approx(bis.next_infeasible_kg, abs=1e-9)
    assert bis.next_infeasible_kg - bis.dlcc_kg == pytest.approx(1.0, abs=1e-9)
    for t in bis.trials + scan.trials:
        assert t.feasible == (t.payload_kg <= bis.dlcc_kg + 1e-9), t
    # the closed loop (torques clipped) carries at least what the open-loop bound allows
    assert bis.dlcc_kg + 1.0 > bis.open_loop.mass_kg


def test_strict_torque_dlcc_not_above_clipped(short_problem, short_bisection):
    """Counting a command outside the envelope as a violation (strict_torque) can only lower
    the DLCC: strict <= clipped, and strict <= the open-loop bound (the command contains the
    feed-forward); its limiting constraint is the torque, and its full-load run is never
    clipped."""
    base = short_problem
    strict = DlccProblem(
        base.empty,
        base.task,
        base.motors,
        base.controller_factory,
        tolerance=base.tolerance,
        payload_aware=True,
        strict_torque=True,
        dt=0.002,
    )
    res = find_dlcc(strict, precision=1.0, progress=False)
    assert res.dlcc_kg <= short_bisection.dlcc_kg
    assert res.dlcc_kg <= short_bisection.open_loop.mass_kg
    assert res.limiting is not None and res.limiting.constraint == "torque"
    assert res.limiting.joint in ("joint1", "joint2")
    assert abs(res.limiting.value) > abs(res.limiting.limit)
    assert res.full_load.saturated == 0.0
    np.testing.assert_array_equal(res.full_load.tau, res.full_load.tau_cmd)


def test_search_capped_at_m_max(short_problem):
    """m_max below the answer: the search stops at m_max, says capped, has no infeasible end;
    monotone_check simulates payloads strictly between m_min and the answer."""
    r = find_dlcc(short_problem, precision=2.5, m_max=10.0, monotone_check=3, progress=False)
    assert r.capped and r.dlcc_kg == pytest.approx(10.0)
    assert r.next_infeasible_kg is None and r.limiting is None and r.limiting_run is None
    payloads = sorted(t.payload_kg for t in r.trials)
    assert payloads == pytest.approx([0.0, 2.5, 5.0, 7.5, 10.0])
    assert r.non_monotone == ()
    assert r.to_dict()["capped"] is True


def test_payload_unaware_designs_once(short_problem, lqr_study):
    """payload_aware=False: one controller, designed on the empty robot, for every payload."""
    p = DlccProblem(
        short_problem.empty,
        short_problem.task,
        short_problem.motors,
        lqr_study.controller_factory,
        tolerance=0.01,
        payload_aware=False,
        dt=0.002,
    )
    plant = p.empty.with_robot(p.empty.robot.with_payload(7.0))
    c1 = p.controller_for(plant)
    c2 = p.controller_for(p.empty)
    assert c1 is c2 and c1.design.robot.payload_mass == 0.0
    aware = short_problem.controller_for(plant)
    assert aware.design.robot.payload_mass == 7.0
    assert p.design_mode()["design"] == "designed_once"
    assert short_problem.design_mode() == {
        "payload_aware": True,
        "design": "payload_aware",
        "design_payload_kg": None,
        "design_description": "redesigned for every payload tried, with that payload in its model",
    }


def test_designed_once_is_the_default_and_reported(short_problem, lqr_study):
    """DlccProblem designs once by default (the paper's flow), for design_payload_kg when > 0;
    the result's controller section and the summary say which mode gave the answer."""
    from dlcc_pin.report import summary_table

    args = (short_problem.empty, short_problem.task, short_problem.motors)
    p = DlccProblem(*args, lqr_study.controller_factory, tolerance=0.01, dt=0.002,
                    design_payload_kg=2.0)
    assert not p.payload_aware
    c = p.controller_for(p.empty)
    assert c.design.robot.payload_mass == 2.0 and p.controller_for(p.empty) is c
    r = find_dlcc(p, precision=5.0, m_max=5.0, progress=False)
    assert r.controller["design"] == "designed_once" and r.controller["payload_aware"] is False
    assert r.controller["design_payload_kg"] == 2.0
    assert r.to_dict()["controller"]["design"] == "designed_once"
    text = summary_table(r, name="short")
    assert "designed once for 2 kg, before the search" in text
    assert "lqr, designed once" in text
    aware = find_dlcc(short_problem, precision=5.0, m_max=5.0, progress=False)
    assert aware.controller["design"] == "payload_aware"
    assert "redesigned for each payload tried" in summary_table(aware)
    with pytest.raises(DlccError, match="design_payload_kg"):
        DlccProblem(*args, lqr_study.controller_factory, tolerance=0.01, design_payload_kg=-1.0)


def test_open_loop_bound_infeasible_at_zero(short_problem):
    """Motors of 0.1 N m cannot even move the empty arm: bound 0, feasible_at_zero False, and the
    reported (joint, time) is a sample whose empty-robot torque is really outside (recomputed
    with rnea)."""
    weak = MotorEnvelope([0.1, 0.1], [5.0, 5.0], ("joint1", "joint2"))
    b = open_loop_bound(short_problem.empty, weak)
    assert not b.feasible_at_zero and b.mass_kg == 0.0
    m = short_problem.empty.motion
    k = int(np.argmin(np.abs(m.t - b.time)))
    j = ("joint1", "joint2").index(b.joint)
    tau = short_problem.empty.robot.rnea(m.q[k], m.qdot[k], m.qddot[k])[NR[j]]
    lo, hi = weak.limits(m.qdot[k, NR])
    assert tau > hi[j] or tau < lo[j]


def test_no_feasible_payload_with_a_tiny_tolerance(short_problem):
    """alpha = 1e-12 m is below the integrator's error even for the empty robot:
    NoFeasiblePayloadError at m_min = 0 with the tracking violation attached."""
    p = DlccProblem(
        short_problem.empty,
        short_problem.task,
        short_problem.motors,
        short_problem.controller_factory,
        tolerance=1e-12,
        dt=0.002,
    )
    with pytest.raises(NoFeasiblePayloadError, match="smallest payload 0 kg") as info:
        find_dlcc(p, precision=1.0, progress=False)
    reason = info.value.reason
    assert reason.constraint == "tracking" and reason.value > 1e-12 and reason.limit == 1e-12


def test_open_loop_bound_holds_at_the_corners(planar_result, planar_study, planar_scenario):
    """At payload = bound, the exact inverse dynamics (closed-form IK) at the left-hand limits of
    the corners (t = 3, 6, 9, 12 s minus 1e-9 s) stay in the envelope of Eq. 32 (1e-7 N m: the
    torque changes by ~10 N m/s there, so 1e-9 s away from the limit it moves by ~1e-8 N m)."""
    from tests.reference import paper_paths as pp

    ee, base = pp.planar_square_case()
    ts = np.array([3.0, 6.0, 9.0, 12.0]) - 1e-9
    ref = pp.planar_joint_trajectory(ee, base, ts)
    robot = planar_study.robot.with_payload(planar_result.open_loop.mass_kg)
    stall = np.array(planar_scenario.stall_torque)
    slope = stall / np.array(planar_scenario.no_load_speed)
    for q, v, a in zip(ref.q, ref.dq, ref.ddq, strict=True):
        tau = robot.rnea(q, v, a)[NR]
        assert np.all(tau <= stall - slope * v[NR] + 1e-7)
        assert np.all(tau >= -stall - slope * v[NR] - 1e-7)


# --- root finding on the margin -------------------------------------------------------------------


def test_root_finding_equals_bisection_on_the_short_motion(short_problem, short_bisection):
    """Root finding (the default) and plain bisection give the same grid point at 0.1 kg, both
    ends verified, root finding with fewer simulations; every trial's margin is <= 1 exactly
    when it is feasible, and grows with the payload."""
    fast = find_dlcc(short_problem, precision=0.1, progress=False)
    plain = find_dlcc(short_problem, precision=0.1, progress=False, root_finding=False)
    assert fast.found_by == "brent" and fast.fallback is None
    assert plain.found_by == "bisection"
    assert fast.dlcc_kg == pytest.approx(plain.dlcc_kg, abs=1e-9)
    assert fast.next_infeasible_kg == pytest.approx(plain.next_infeasible_kg, abs=1e-9)
    assert fast.full_load.feasible and not fast.limiting_run.feasible
    assert fast.simulations < plain.simulations
    trials = sorted(fast.trials, key=lambda t: t.payload_kg)
    for t in trials:
        assert (t.margin <= 1.0) == t.feasible, t
    margins = [t.margin for t in trials if t.feasible]
    assert margins == sorted(margins)
    d = fast.to_dict()["search"]
    assert d == {"found_by": "brent", "simulations": fast.simulations, "fallback": None}
    # the limiting run is recorded up to its first violation, as a stopped run would be
    run = fast.limiting_run
    assert run.tracking_error[-1] > run.tolerance_m and not run.completed
    assert np.all(run.tracking_error[:-1] <= run.tolerance_m)


class _SyntheticRun:
    """What find_dlcc reads from a run, for a margin given as a function of the payload."""

    def __init__(self, mass, margin, feasible):
        self.payload_kg = mass
        self.feasible = feasible
        self.margin = margin
        self.margins = {"tracking": margin}
        self.violation = None if feasible else Violation("tracking", 1.0, margin, 1.0)
        self.max_tracking_error = margin
        self.controller = {}
        self.saturated = 0.0

    def torque_margin(self):
        return np.array([1.0])


class _SyntheticProblem:
    """A DLCC problem with a known margin curve: feasible iff margin(m) <= 1 (or ``verdict``)."""

    tolerance = 1.0

    def __init__(self, margin, verdict=None, bound=10.0):
        self.margin, self.verdict, self.bound, self.calls = margin, verdict, bound, []

    def open_loop_bound(self):
        return OpenLoopBound(self.bound, "j", 0.0, True, np.zeros((1, 1)), np.zeros((1, 1)),
                             np.zeros(1))

    def simulate(self, mass, *, stop_on_violation=True, margin_cap=None):
        self.calls.append(mass)
        g = self.margin(mass)
        ok = g <= 1.0 if self.verdict is None else self.verdict(mass)
        return _SyntheticRun(mass, min(g, margin_cap) if (margin_cap and not ok) else g, ok)


@pytest.mark.parametrize(
    "margin",
    [
        lambda m: 0.2 + 0.05 * m,  # linear, root 16 kg
        lambda m: 0.1 + 1e-3 * m**3,  # convex, root 9.655 kg
        lambda m: 0.9 * math.tanh(m / 20.0) + 0.5 * (m > 12.34),  # a jump at 12.34 kg
    ],
    ids=["linear", "convex", "jump"],
)
def test_root_finding_finds_the_largest_feasible_grid_point(margin):
    """On monotone margins root finding ends on the same (largest feasible) grid point as a
    brute-force scan of the grid, with the next point verified infeasible."""
    prob = _SyntheticProblem(margin)
    res = find_dlcc(prob, precision=0.01, progress=False)
    grid = np.round(np.arange(0, 100, 0.01), 10)
    best = max(m for m in grid if margin(m) <= 1.0)
    assert res.dlcc_kg == pytest.approx(best, abs=1e-9)
    assert res.next_infeasible_kg == pytest.approx(best + 0.01, abs=1e-9)
    assert res.found_by == "brent"
    plain = find_dlcc(_SyntheticProblem(margin), precision=0.01, progress=False,
                      root_finding=False)
    assert plain.dlcc_kg == pytest.approx(best, abs=1e-9)
    assert res.simulations <= plain.simulations


def test_root_finding_falls_back_to_bisection_on_ill_behaved_margins():
    """Margins that fall with the payload, or disagree with the verdict, hand the rest of the
    search to bisection (said in found_by / fallback), which still brackets the answer."""
    falling = _SyntheticProblem(lambda m: 0.5 - 0.02 * m if m < 25.0 else 1.5)
    res = find_dlcc(falling, precision=0.01, progress=False)
    assert res.found_by == "bisection" and "do not increase" in res.fallback
    assert res.to_dict()["search"]["fallback"] == res.fallback
    assert res.dlcc_kg == pytest.approx(24.99, abs=1e-9)
    assert res.next_infeasible_kg == pytest.approx(25.0, abs=1e-9)
    liar = _SyntheticProblem(lambda m: 0.1 * m, verdict=lambda m: m <= 7.0)
    res = find_dlcc(liar, precision=0.01, progress=False)
    assert res.found_by == "bisection" and "disagrees with its verdict" in res.fallback
    assert res.dlcc_kg == pytest.approx(7.0, abs=1e-9)
    assert res.next_infeasible_kg == pytest.approx(7.01, abs=1e-9)


def test_worker_processes_give_the_serial_answer(short_problem):
    """Two forked workers: the same DLCC, limiting payload and verdicts as the serial search
    (its trials are a superset: the grid point above each candidate is run alongside), and the
    workers are gone afterwards."""
    import multiprocessing
    import os

    if (os.cpu_count() or 1) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("needs two cores and fork")
    serial = find_dlcc(short_problem, precision=0.1, progress=False)
    parallel = find_dlcc(short_problem, precision=0.1, progress=False, workers=2)
    assert parallel.dlcc_kg == serial.dlcc_kg
    assert parallel.next_infeasible_kg == serial.next_infeasible_kg
    assert parallel.found_by == serial.found_by == "brent"
    verdicts = {t.payload_kg: t.feasible for t in parallel.trials}
    for t in serial.trials:
        assert verdicts[t.payload_kg] == t.feasible
    np.testing.assert_array_equal(parallel.full_load.x, serial.full_load.x)
    assert multiprocessing.active_children() == []


def test_root_finding_searches_the_margin_the_infeasible_end_exceeds():
    """A second margin that falls with the payload (a joint limit the arm leaves as it sags,
    always <= 1) does not derail root finding: it searches the margin the first infeasible
    trial exceeds (tracking here) and finds the scan's grid point."""

    class TwoMargins(_SyntheticProblem):
        def simulate(self, mass, *, stop_on_violation=True, margin_cap=None):
            run = super().simulate(mass, margin_cap=margin_cap)
            run.margins = {"tracking": run.margin, "position": 0.93 - 0.001 * mass}
            run.margin = max(run.margins.values())
            return run

    prob = TwoMargins(lambda m: 0.01 + 0.004 * m**2)  # tracking crosses 1 at 15.73 kg
    res = find_dlcc(prob, precision=0.01, progress=False)
    assert res.found_by == "brent", res.fallback
    assert res.dlcc_kg == pytest.approx(15.73, abs=1e-9)
    assert res.simulations <= 10
