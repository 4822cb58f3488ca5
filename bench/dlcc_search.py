"""Benchmark: the cost of a simulation stage, of a whole DLCC search cold and warm, and the gain
over the paper's fixed-increment scan, all measured in this run.

    python bench/dlcc_search.py [--scenario FILE] [--repeat N] [--scan-span KG] [--full]

Printed, in order:

* ``stage_ratio_vs_pinocchio: X`` -- the simulator's wall time per Runge-Kutta stage (a full
  closed-loop run at the scenario's DLCC, divided by its stages) over the bare Pinocchio calls
  that stage makes on that model (``crba`` + ``rnea``, plus a quarter of the step's frame
  placement and base-force ``rnea``), timed here in a tight loop on the same arrays;
* ``end_to_end_s: Y`` -- cold: a fresh cache folder, build (robot, desired motion) + DLCC
  search, in the scenario's own controller mode; ``end_to_end_warm_s: Z`` the same again (the
  desired motion and feed-forward from the disk cache). The same pair for both controller modes
  (``[designed_once]``, ``[payload_aware]``) with the simulation counts;
* the warm search again with two worker processes (``find_dlcc(workers=2)``) and its gain;
* ``speedup_vs_linear_increment: R`` last -- the full scan's time (extrapolated from a scan
  started ``--scan-span`` kg below the answer, or measured with ``--full``) over the search's.

Each timing is the best of ``--repeat`` runs (the range is printed too): the machine may be
shared, and the minimum is the least disturbed figure.
"""

from __future__ import annotations

import argparse
import importlib
import os
import tempfile
import time
from pathlib import Path

import pinocchio as pin

from dlcc_pin import build_study, find_dlcc, load_scenario

ROOT = Path(__file__).resolve().parents[1]
simulate_module = importlib.import_module("dlcc_pin.simulate")


def best(fn, repeat: int):
    """(min, max, last result) of ``repeat`` timed calls of fn."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), max(times), out


def stage_ratio(study, mass: float, repeat: int) -> tuple[float, float, float]:
    """(simulator us per stage, bare Pinocchio us per stage, ratio) at ``mass`` [kg]."""
    problem = study.problem
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(mass))
    ctrl = problem.controller_for(plant)
    dt = simulate_module.stable_step(plant, ctrl, plant.motion.duration, dt_max=problem.dt_max)
    kw = dict(tolerance=problem.tolerance, dt=dt, strict_torque=problem.strict_torque,
              stop_on_violation=False)
    simulate_module.simulate(plant, ctrl, problem.motors, problem.task, **kw)  # grid built
    t_run, _, run = best(
        lambda: simulate_module.simulate(plant, ctrl, problem.motors, problem.task, **kw), repeat
    )
    per_step = 4 + (1 if problem.strict_torque else 0)
    stages = per_step * (len(run.t) - 1) + 1
    grid = simulate_module.stage_grid(plant, len(run.t) - 1, plant.motion.duration)
    model, data = plant.robot.model, plant.robot.data
    fid = plant.robot.frame_id(problem.task.frame)
    design = ctrl.design.robot
    law = ctrl.prepared(grid.stage_times, plant).feedback_law()  # what the run evaluated
    extra_crba = design is not plant.robot and law.needs
    qs, vs, ws = grid.qp_rows, grid.vp_rows, grid.w_rows
    n = min(len(qs), 4000)

    def bare():
        for j in range(n):
            q, v, w = qs[j], vs[j], ws[j]
            pin.crba(model, data, q)
            pin.rnea(model, data, q, v, w)
            if extra_crba:
                pin.crba(design.model, design.data, q)
            if j % per_step == 0:  # once a step: the frame placement and the base forces
                pin.forwardKinematics(model, data, q)
                pin.updateFramePlacement(model, data, fid)
                pin.rnea(model, data, q, v, w)

    t_bare = best(bare, repeat)[0] / n
    t_stage = t_run / stages
    return t_stage * 1e6, t_bare * 1e6, t_stage / t_bare


def end_to_end(sc, repeat: int):
    """Cold (fresh cache folder) and warm build + search: ((min, max) cold, (min, max) warm,
    result)."""
    cold, warm, res = [], [], None
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="dlcc_bench_cache_") as folder:
            os.environ["DLCC_PIN_CACHE_DIR"] = folder
            for bucket in (cold, warm):
                t0 = time.perf_counter()
                study = build_study(sc)
                res = study.search(progress=False)
                bucket.append(time.perf_counter() - t0)
    os.environ.pop("DLCC_PIN_CACHE_DIR", None)
    return (min(cold), max(cold)), (min(warm), max(warm)), res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "planar_square.toml"))
    ap.add_argument("--repeat", type=int, default=3, help="timings are the best of N runs")
    ap.add_argument("--scan-span", type=float, default=0.3,
                    help="start the scan this many kg below the search's answer")
    ap.add_argument("--full", action="store_true", help="scan from m_min (the paper's way)")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    sc = load_scenario(args.scenario)
    own = "payload_aware" if sc.payload_aware else "designed_once"
    results = {}
    for mode in ("designed_once", "payload_aware"):
        variant = sc.with_overrides(payload_aware=mode == "payload_aware")
        (c0, c1), (w0, w1), res = end_to_end(variant, args.repeat)
        results[mode] = (c0, w0, res)
        print(f"[{mode}] DLCC {res.dlcc_kg:.2f} kg, {res.simulations} simulations "
              f"(found by {res.found_by}), cold {c0:.2f}-{c1:.2f} s, warm {w0:.2f}-{w1:.2f} s")
    c0, w0, res = results[own]
    study = build_study(sc)
    us, us_bare, ratio = stage_ratio(study, res.dlcc_kg, args.repeat)
    print(f"stage: {us:.2f} us per Runge-Kutta stage, bare Pinocchio calls {us_bare:.2f} us "
          f"({study.robot.n} coordinates, {study.empty.m} non-redundant)")
    print(f"stage_ratio_vs_pinocchio: {ratio:.2f}")
    print(f"end_to_end_s: {c0:.2f}")
    print(f"end_to_end_warm_s: {w0:.2f}")
    for mode, (c, w, r) in results.items():
        print(f"end_to_end_s[{mode}]: {c:.2f}  end_to_end_warm_s[{mode}]: {w:.2f}  "
              f"simulations[{mode}]: {r.simulations}")

    t_serial, _, r1 = best(lambda: study.search(progress=False), args.repeat)
    t_par, _, r2 = best(lambda: study.search(progress=False, workers=2), args.repeat)
    same = "same answer" if (r1.dlcc_kg, r1.next_infeasible_kg) == (
        r2.dlcc_kg, r2.next_infeasible_kg) else "DIFFERENT ANSWER"
    print(f"search with 2 worker processes: {t_par:.2f} s vs serial {t_serial:.2f} s "
          f"(gain x{t_serial / t_par:.2f}, {r2.simulations} vs {r1.simulations} simulations, "
          f"{same})")
    t_search = t_serial
    start = sc.m_min if args.full else max(sc.m_min, res.dlcc_kg - args.scan_span)
    start = round(start / sc.precision) * sc.precision
    t0 = time.perf_counter()
    m_max = min(sc.m_max, res.dlcc_kg + 1.0)  # the scan stops at the first infeasible payload
    scan = find_dlcc(study.problem, precision=sc.precision, method="scan", m_min=start,
                     m_max=m_max, progress=False)
    t_scan = time.perf_counter() - t0
    steps_full = round((scan.dlcc_kg - sc.m_min) / sc.precision) + 2
    per_step = t_scan / scan.simulations
    t_full = t_scan if args.full else per_step * steps_full
    agree = "agree" if abs(scan.dlcc_kg - res.dlcc_kg) < 1e-9 else "DISAGREE"
    label = "measured" if args.full else "extrapolated from the measured time per step"
    print(f"scan from {start:.2f} kg: DLCC {scan.dlcc_kg:.2f} kg ({agree}), "
          f"{scan.simulations} simulations, {per_step:.3f} s per simulation; from "
          f"{sc.m_min:g} kg (paper): {steps_full} simulations, {t_full:.1f} s ({label})")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print(f"speedup_vs_linear_increment: {t_full / t_search:.1f}")


if __name__ == "__main__":
    main()
