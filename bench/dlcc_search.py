"""Benchmark: the planar DLCC by bisection and by the paper's fixed-increment scan, same code.

    python bench/dlcc_search.py [--scenario FILE] [--scan-span KG] [--full]

Both searches run the same :func:`dlcc_pin.find_dlcc` on the same desired motion and controller
settings; only ``method`` differs. The paper's scan from 0 kg in steps of 0.01 kg needs one
simulation per step (about 4000 for the default planar case, an hour here), so by default the scan
starts ``--scan-span`` kg below the bisection's answer and the time of the full scan from 0 kg is
extrapolated from the measured time per step (printed as such); ``--full`` runs the whole scan.
The last line is ``speedup_vs_linear_increment: <ratio>`` (full-scan time / bisection time).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dlcc_pin import build_study, find_dlcc, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "planar_square.toml"))
    ap.add_argument("--scan-span", type=float, default=0.3,
                    help="start the scan this many kg below the bisection's answer")
    ap.add_argument("--full", action="store_true", help="scan from m_min (the paper's way)")
    args = ap.parse_args()

    sc = load_scenario(args.scenario)
    t0 = time.perf_counter()
    study = build_study(sc)
    t_build = time.perf_counter() - t0
    print(f"scenario {sc.name}: model, constraints and desired motion built in {t_build:.2f} s")

    t0 = time.perf_counter()
    bis = find_dlcc(study.problem, precision=sc.precision, method="bisection", m_min=sc.m_min,
                    m_max=sc.m_max, progress=False)
    t_bis = time.perf_counter() - t0
    print(f"bisection: DLCC {bis.dlcc_kg:.2f} kg, {bis.simulations} simulations, {t_bis:.2f} s "
          f"({t_bis / bis.simulations:.3f} s per simulation)")
    print(f"end to end (build + bisection): {t_build + t_bis:.2f} s")

    start = sc.m_min if args.full else max(sc.m_min, bis.dlcc_kg - args.scan_span)
    start = round(start / sc.precision) * sc.precision
    t0 = time.perf_counter()
    scan = find_dlcc(study.problem, precision=sc.precision, method="scan", m_min=start,
                     m_max=sc.m_max, progress=True)
    t_scan = time.perf_counter() - t0
    steps_full = round((scan.dlcc_kg - sc.m_min) / sc.precision) + 2
    per_step = t_scan / scan.simulations
    t_full = t_scan if args.full else per_step * steps_full
    agree = "agree" if abs(scan.dlcc_kg - bis.dlcc_kg) < 1e-9 else "DISAGREE"
    print(f"scan from {start:.2f} kg: DLCC {scan.dlcc_kg:.2f} kg ({agree} with bisection), "
          f"{scan.simulations} simulations, {t_scan:.2f} s ({per_step:.3f} s per simulation)")
    label = "measured" if args.full else "extrapolated from the measured time per step"
    print(f"scan from {sc.m_min:g} kg (paper): {steps_full} simulations, {t_full:.1f} s ({label})")
    print(f"speedup_vs_linear_increment: {t_full / t_bis:.1f}")


if __name__ == "__main__":
    main()
