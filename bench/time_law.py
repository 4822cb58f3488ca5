"""Benchmark: the planar payload optimisation of issue 22, timed.

    python bench/time_law.py [--payload KG] [--knots K]

Runs ``dlcc optimize scenarios/planar_square.toml --payload KG`` (default 5.04 kg, the paper's
figure) through the library into a fresh folder and prints

* the command's summary: the certified DLCC (a normal search of the written scenario), the
  cycle time before and after, the searches, simulations and evaluations;
* ``payload_optimisation_s: W`` (wall) and ``payload_optimisation_cpu_s: C`` (this process'
  CPU time): the issue asks for under 5 minutes on the 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from dlcc_pin.optimize import OptimizeOptions, optimize_time_law

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payload", type=float, default=5.04)
    ap.add_argument("--knots", type=int, default=4)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    out = Path(tempfile.mkdtemp(prefix="bench_time_law_")) / "out"
    wall, cpu = time.perf_counter(), time.process_time()
    result = optimize_time_law(
        ROOT / "scenarios" / "planar_square.toml",
        out,
        OptimizeOptions(knots=args.knots, payload_kg=args.payload),
        progress=False,
    )
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    for line in result.summary_lines():
        print(line)
    print(f"payload_optimisation_s: {wall:.1f}")
    print(f"payload_optimisation_cpu_s: {cpu:.1f}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
