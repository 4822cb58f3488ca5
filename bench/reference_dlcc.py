"""Benchmark and check: every shipped scenario's DLCC, in both controller modes, found by the fast
simulator and confirmed by the plain reference loop (tests/reference/closed_loop.py) at both ends
of the answer.

    python bench/reference_dlcc.py [SCENARIO ...] [--mode designed_once|payload_aware|both]

For each case it prints the DLCC [kg], the simulations the search took and how it found the
answer, the search's wall time, the plain loop's verdict at the DLCC (must be feasible) and at
the next grid payload (must be infeasible, with the same violation), and the time of one plain
run against the fast one at the DLCC. The suite makes the same check
(tests/test_fast_simulation.py::test_the_reference_loop_confirms_the_dlcc); this script prints
the figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tests.reference

from dlcc_pin import build_study, find_dlcc, load_scenario  # noqa: E402
from tests.reference.closed_loop import reference_ends  # noqa: E402

SHIPPED = sorted(
    p.stem for p in (ROOT / "scenarios").glob("*.toml") if p.stem != "puma_track_paper"
)


def confirm(name: str, aware: bool) -> bool:
    """Search one case, confirm both ends in the plain loop, print one line; whether they agree."""
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml").with_overrides(payload_aware=aware)
    study = build_study(sc)
    t0 = time.perf_counter()
    res = find_dlcc(study.problem, precision=sc.precision, m_max=sc.m_max, progress=False)
    t_search = time.perf_counter() - t0
    t0 = time.perf_counter()
    ends = reference_ends(study.problem, res)
    t_ref = (time.perf_counter() - t0) / len(ends)
    ok = True
    words = []
    for mass, fast, ref in ends:
        expect = mass == res.dlcc_kg
        same = ref.feasible == fast.feasible == expect
        if same and not expect:
            v, w = fast.violation, ref.violation
            same = (v.constraint, v.time, v.joint) == (w.constraint, w.time, w.joint)
        ok &= same
        v = ref.violation
        verdict = "feasible" if ref.feasible else f"{v.constraint} at {v.time:.3f} s"
        words.append(f"{mass:g} kg {verdict}{'' if same else ' (DISAGREES)'}")
    mode = "payload-aware" if aware else "designed once"
    print(f"{name:17s} {mode:13s} DLCC {res.dlcc_kg:6.2f} kg  {res.simulations:2d} sims "
          f"({res.found_by}) {t_search:6.2f} s | plain loop: {'; '.join(words)} "
          f"({t_ref:.2f} s a run) -> {'same DLCC' if ok else 'DIFFERENT'}")
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=SHIPPED)
    ap.add_argument("--mode", choices=["designed_once", "payload_aware", "both"], default="both")
    args = ap.parse_args()
    modes = {"designed_once": [False], "payload_aware": [True], "both": [False, True]}[args.mode]
    results = [confirm(name, aware) for name in args.scenarios for aware in modes]
    print(f"reference_loop_agrees: {sum(results)}/{len(results)}")


if __name__ == "__main__":
    main()
