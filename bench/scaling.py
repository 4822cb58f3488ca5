"""Benchmark: how a simulation and a DLCC search scale with the number of non-redundant joints
and with the motion's duration (the table of docs/results.md, "Speed and scaling").

    python bench/scaling.py [--repeat N] [--skip-search NAME ...]

Joints: the shipped scenarios with 2 (planar_square), 3 (ur5_rail, puma_track) and 6
(panda_whole_arm) non-redundant joints, each in its own controller mode. Duration: the planar
case with ``task.time_scale`` 0.5, 1 and 2 (6, 12 and 24 s). Per row: the simulator's cost per
Runge-Kutta stage and the bare Pinocchio calls it makes (bench/dlcc_search.py's measure), one
full-length run at half the open-loop bound, and a warm search (desired motion from the disk
cache) with its number of simulations. Best of ``--repeat``; the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from dlcc_search import best, stage_ratio  # noqa: E402

from dlcc_pin import NoFeasiblePayloadError, build_study, load_scenario  # noqa: E402


def row(label: str, sc, repeat: int, search: bool) -> str:
    study = build_study(sc)  # fills the cache: the search below is warm
    problem = study.problem
    mass = round(0.5 * min(problem.open_loop_bound().mass_kg, 50.0), 2)
    us, us_bare, ratio = stage_ratio(study, mass, repeat)
    t_sim, _, run = best(lambda: problem.simulate(mass, stop_on_violation=False), repeat)
    cells = [label, str(study.empty.m), str(study.robot.n), f"{run.t[-1]:g}", str(len(run.t) - 1),
             f"{us:.1f}", f"{us_bare:.2f}", f"{ratio:.1f}", f"{t_sim:.2f}"]
    if search:
        t0 = time.perf_counter()
        try:
            res = build_study(sc).search(progress=False)
            found = (str(res.simulations), f"{res.dlcc_kg:.2f}")
        except NoFeasiblePayloadError:
            found = ("1", "none: 0 kg infeasible")
        cells += [f"{time.perf_counter() - t0:.1f}", *found]
    else:
        cells += ["-", "-", "-"]
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--skip-search", nargs="*", default=[], help="scenarios to time per run only")
    ap.add_argument("--cases", choices=("all", "joints", "duration"), default="all")
    args = ap.parse_args()
    folder = tempfile.mkdtemp(prefix="dlcc_scaling_cache_")
    os.environ["DLCC_PIN_CACHE_DIR"] = folder
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    head = ("| case | m | n_s | T [s] | steps | stage [us] | Pinocchio [us] | ratio | "
            "one run [s] | warm search [s] | sims | DLCC [kg] |")
    print(head)
    print("|" + " --- |" * 12)
    scen = ROOT / "scenarios"
    names = ("planar_square", "ur5_rail", "puma_track", "panda_whole_arm")
    for name in names if args.cases in ("all", "joints") else ():
        path = scen / f"{name}.toml"
        if path.exists():
            sc = load_scenario(path)
            mode = "payload-aware" if sc.payload_aware else "designed once"
            print(row(f"{name} ({mode})", sc, args.repeat, name not in args.skip_search),
                  flush=True)
    planar = load_scenario(scen / "planar_square.toml")
    for scale in (0.5, 2.0) if args.cases in ("all", "duration") else ():
        sc = planar.with_overrides(**{"task.time_scale": scale})
        print(row(f"planar_square, time_scale {scale:g}", sc, args.repeat, True), flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
