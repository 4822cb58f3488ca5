"""Benchmark: the desired-motion solve (paper Eq. 7-8) of every shipped scenario, disk cache off.

    python bench/desired_motion.py [--repeat N] [--scenario FILE ...]

Per scenario, each the best of ``--repeat`` runs (the range is printed too; the machine may be
shared, and the minimum is the least disturbed figure), with the load average:

* ``solve_s`` -- :func:`dlcc_pin.motion.solve_desired_motion` as the scenario calls it (start
  projection, DOP853 integration at rtol 1e-11 / atol 1e-12, every sample projected and
  differentiated);
* ``integrate_s`` -- the DOP853 integration alone, and its right-hand-side evaluations;
* ``samples_s`` -- the pass over the samples after it, all samples at once (what the solve
  runs), beside ``one_by_one_s``, the sample-by-sample loop it replaced (still the reference
  and the error path), and their ratio; both give the same arrays bit for bit
  (tests/test_motion_batched.py).

A scenario whose motion is refused (puma_track_paper: its target leaves the reach) prints the
refusal and its time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from dlcc_search import best  # noqa: E402

from dlcc_pin import build_study, load_scenario  # noqa: E402
from dlcc_pin import cache as disk_cache  # noqa: E402
from dlcc_pin import motion as motion_module  # noqa: E402
from dlcc_pin.errors import DlccError  # noqa: E402


def bench(path: Path, repeat: int) -> str:
    sc = load_scenario(path)
    t0 = time.perf_counter()
    try:
        study = build_study(sc)
    except DlccError as exc:
        first = str(exc).split(";")[0]
        took = time.perf_counter() - t0
        return f"{sc.name}: refused in {took:.3f} s ({type(exc).__name__}: {first})"
    cset, motion = study.constraints, study.motion
    q0, duration, dt = motion.q_guess, study.task.duration, sc.spec.dlcc.motion_dt
    solve_min, solve_max, _ = best(
        lambda: motion_module.solve_desired_motion(cset, q0, duration, dt), repeat
    )
    opts = motion_module.MotionOptions()
    q_start = motion_module.project(cset, q0, 0.0, tol=opts.tol)
    counted = []
    jacobian = cset.jacobian

    def counting(q):
        counted.append(1)
        return jacobian(q)

    cset.jacobian = counting  # rhs and its singularity event each ask once per call
    try:
        integ_min, integ_max, sol = best(
            lambda: motion_module._integrate(cset, q_start, motion.t, duration, opts), repeat
        )
    finally:
        del cset.jacobian
    evaluations = len(counted) // repeat
    times = motion.t
    cset.preload_targets(np.concatenate([times, times[1:] - 1e-9]))
    try:
        once_min, _, _ = best(
            lambda: motion_module._samples_at_once(cset, sol.y, times, opts.tol), repeat
        )
        loop_min, _, _ = best(
            lambda: motion_module._samples_one_by_one(cset, sol.y, times, opts.tol), repeat
        )
    finally:
        cset.preload_targets(None)
    return (
        f"{sc.name}: solve_s {solve_min:.3f} (max {solve_max:.3f}) | integrate_s {integ_min:.3f}"
        f" (max {integ_max:.3f}; {evaluations} Jacobians in rhs and event) | samples_s "
        f"{once_min:.3f}, one_by_one_s {loop_min:.3f} ({loop_min / once_min:.1f}x) | "
        f"{len(times)} samples, n_s = {cset.robot.n}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="*", default=sorted((ROOT / "scenarios").glob("*.toml")))
    ap.add_argument("--repeat", type=int, default=5, help="timings are the best of N runs")
    args = ap.parse_args()
    disk_cache.configure(enabled=False)
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    for path in args.scenario:
        print(bench(Path(path), args.repeat), flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
