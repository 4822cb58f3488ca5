"""Reach study of the paper's planar case over the choices the paper leaves open.

Runs :func:`tests.reference.paper_paths.check_planar_reach` (a study tool kept outside the
package) on every combination of direction, end-effector timing and law, base timing and law
(1152 variants, about 35 s on one core) and prints markdown (pasted into docs/trajectories.md).

    /work/venv/bin/python docs/planar_reach_study.py          # grids, passing variants, Puma
    /work/venv/bin/python docs/planar_reach_study.py --all    # one row per variant
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the study tools live in tests/

from dlcc_pin.trajectory import TimeLaw, time_law
from tests.reference.paper_paths import (
    PLANAR_DURATION,
    PUMA_PAPER_EF,
    PUMA_REACHABLE_EF,
    check_planar_reach,
    check_spherical_reach,
    planar_joint_trajectory,
    planar_square_case,
    planar_square_variants,
    puma_case,
)

TIMES = np.linspace(0.0, PLANAR_DURATION, 2401)  # 5 ms
LAWS: dict[str, TimeLaw] = {
    "linear": time_law("linear"),
    "cubic": time_law("cubic"),
    "quintic": time_law("quintic"),
    "septic": time_law("septic"),
    "trap(1/4)": time_law("trapezoidal", accel_fraction=0.25),
    "trap(1/2)": time_law("trapezoidal", accel_fraction=0.5),
    "cycloidal": time_law("cycloidal"),
    "harmonic": time_law("harmonic"),
}
# (label, ee_timing, corner radius [m])
EE_TIMINGS = [("per_side", "per_side", 0.0), ("global", "global", 0.0),
              ("global r=0.1", "global", 0.1)]
BASE_TIMINGS = ["two_legs", "four_legs", "global"]


@dataclass(frozen=True)
class Row:
    direction: str
    ee_timing: str
    ee_law: str
    base_timing: str
    base_law: str
    dirac: bool
    in_reach: bool
    box: bool
    rates: bool
    ok: bool
    d_min: float
    d_max: float
    th2_min: float
    th2_max: float
    th1_abs: float
    dth1: float
    dth2: float
    t_out: float | None
    t_fail: float | None

    @property
    def key(self) -> tuple[str, str, str, str]:
        return self.ee_timing, self.ee_law, self.base_timing, self.base_law

    @property
    def margin(self) -> float:
        """Smallest margin to the theta2 box [rad] and to the rate box [rad/s] / 4."""
        return min(self.th2_min - 0.1, 3.0 - self.th2_max, (4.0 - max(self.dth1, self.dth2)) / 4)


def run_variant(direction: str, ee_label: str, ee_timing: str, radius: float, ee_law: str,
                base_timing: str, base_law: str) -> Row:
    ee, base = planar_square_case(direction, LAWS[ee_law], ee_timing, LAWS[base_law],
                                  base_timing, ee_corner_radius=radius)
    rep = check_planar_reach(ee, base, TIMES)
    dirac = max(ee.max_velocity_jump(), base.max_velocity_jump()) > 1e-6
    return Row(direction, ee_label, ee_law, base_timing, base_law, dirac, rep.in_reach,
               rep.within_theta2_bounds, rep.rates_within_bound, rep.ok, rep.min_distance,
               rep.max_distance, rep.min_theta2, rep.max_theta2, rep.max_abs_theta1,
               rep.max_abs_dtheta1, rep.max_abs_dtheta2, rep.first_out_of_reach_time,
               rep.first_failure_time)


def all_rows() -> list[Row]:
    return [run_variant(direction, label, timing, radius, ee_law, base_timing, base_law)
            for direction, (label, timing, radius), ee_law, base_timing, base_law
            in itertools.product(("cw", "ccw"), EE_TIMINGS, LAWS, BASE_TIMINGS, LAWS)]


def _f(x: float | None, fmt: str = ".3f") -> str:
    if x is None:
        return "-"
    if math.isnan(x):
        return "n/a"
    return format(x, fmt)


HEADER = ("| dir | EE timing | EE law | base timing | base law | Dirac | in reach | theta2 box "
          "| rates <= 4 | min/max abs(EE-F) [m] | min/max theta2 [rad] | max abs th1' [rad/s] "
          "| max abs th2' [rad/s] | max abs th1 [rad] | out of reach at [s] | first failure [s] |")


def _row(r: Row) -> str:
    yes = {True: "yes", False: "no"}
    return (f"| {r.direction} | {r.ee_timing} | {r.ee_law} | {r.base_timing} | {r.base_law} "
            f"| {yes[r.dirac]} | {yes[r.in_reach]} | {yes[r.box]} | {yes[r.rates]} "
            f"| {_f(r.d_min)} / {_f(r.d_max)} | {_f(r.th2_min)} / {_f(r.th2_max)} "
            f"| {_f(r.dth1, '.2f')} | {_f(r.dth2, '.2f')} | {_f(r.th1_abs, '.2f')} "
            f"| {_f(r.t_out, '.2f')} | {_f(r.t_fail, '.2f')} |")


def print_table(rows: list[Row]) -> None:
    print(HEADER)
    print("|" + "---|" * (HEADER.count("|") - 1))
    for r in rows:
        print(_row(r))


def _cell(cw: Row, ccw: Row) -> str:
    """Compact status: OK (max joint rate), or what fails first, at t (cw | ccw) [s]."""
    if cw.ok:
        return f"**OK** {max(cw.dth1, cw.dth2):.2f}" + (" D" if cw.dirac else "")
    if cw.box:
        return f"rate {max(cw.dth1, cw.dth2):.2f}" + (" D" if cw.dirac else "")
    if cw.in_reach:
        what = "th2<0.1" if cw.th2_min < 0.1 else "th2>3"
    else:
        what = "out" if cw.d_max > 1.0 else "F"
    return f"{what} {_f(cw.t_fail, '.2f')}/{_f(ccw.t_fail, '.2f')}" + (" D" if cw.dirac else "")


def print_grids(rows: list[Row]) -> None:
    by_key = {(r.direction, *r.key): r for r in rows}
    for (label, _, _), base_timing in itertools.product(EE_TIMINGS, BASE_TIMINGS):
        print(f"\n**EE {label}, base {base_timing}** (rows: EE law, columns: base law)\n")
        print("| EE \\ base | " + " | ".join(LAWS) + " |")
        print("|---|" + "---|" * len(LAWS))
        for ee_law in LAWS:
            cells = [_cell(by_key["cw", label, ee_law, base_timing, b],
                           by_key["ccw", label, ee_law, base_timing, b]) for b in LAWS]
            print(f"| {ee_law} | " + " | ".join(cells) + " |")


def print_variants() -> None:
    print("| variant | kwargs | min/max abs(EE-F) [m] | min/max theta2 [rad] "
          "| max abs th1', th2' [rad/s] | max abs th1'', th2'' [rad/s^2] | theta1 at end [rad] |")
    print("|---|---|---|---|---|---|---|")
    for name, kwargs in planar_square_variants().items():
        ee, base = planar_square_case(**kwargs)
        rep = check_planar_reach(ee, base, TIMES)
        path = planar_joint_trajectory(ee, base, TIMES)
        dd = np.max(np.abs(path.ddq[:, 3:]), axis=0)
        kw = ", ".join(f"{k}={v!r}" for k, v in kwargs.items()) or "(defaults)"
        print(f"| {name} | {kw} | {rep.min_distance:.3f} / {rep.max_distance:.3f} "
              f"| {rep.min_theta2:.3f} / {rep.max_theta2:.3f} "
              f"| {rep.max_abs_dtheta1:.2f}, {rep.max_abs_dtheta2:.2f} "
              f"| {dd[0]:.2f}, {dd[1]:.2f} | {path.q[-1, 3]:.3f} |")


def puma_summary() -> None:
    times = np.linspace(0.0, 2.4, 2401)
    print("| case | Ef [m] | max distance [m] (at t [s]) | min distance [m] | end distance [m] "
          "| first failure [s] | min distance to joint-1 axis [m] |")
    print("|---|---|---|---|---|---|---|")
    for label, ef in (("paper", PUMA_PAPER_EF), ("reachable", PUMA_REACHABLE_EF)):
        ee, base = puma_case(Ef=ef)
        rep = check_spherical_reach(ee, base, times)
        print(f"| {label} | {ef} | {rep.max_distance:.4f} ({rep.time_of_max_distance:.2f}) "
              f"| {rep.min_distance:.4f} | {rep.end_distance:.4f} "
              f"| {_f(rep.first_failure_time, '.3f')} | {rep.min_axis_distance:.3f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--all", action="store_true", help="print every variant")
    args = parser.parse_args()
    rows = all_rows()
    print(f"{len(rows)} variants: {sum(r.in_reach for r in rows)} in reach, "
          f"{sum(r.box for r in rows)} with theta2 in [0.1, 3], {sum(r.ok for r in rows)} also "
          f"with rates <= 4 rad/s and abs(theta1) <= 3 pi, "
          f"{sum(r.ok and not r.dirac for r in rows)} of them without Dirac accelerations.")
    cw = {r.key: r for r in rows if r.direction == "cw"}
    same = all(
        np.allclose([r.d_min, r.d_max, r.th2_min, r.th2_max, r.dth1, r.dth2],
                    [cw[r.key].d_min, cw[r.key].d_max, cw[r.key].th2_min, cw[r.key].th2_max,
                     cw[r.key].dth1, cw[r.key].dth2], atol=2e-3, equal_nan=True)
        for r in rows if r.direction == "ccw" and not r.dirac)
    print(f"ccw gives the same min/max as cw (to 2e-3) in every variant without Dirac "
          f"accelerations (ccw is cw reversed in time): {same}\n")
    if args.all:
        print_table(rows)
        return
    print("### Status grids\n")
    print("Cell: **OK** with the largest joint rate [rad/s]; `rate x` = in reach, theta2 in "
          "[0.1, 3] but a joint rate x > 4 rad/s; `th2<0.1` / `th2>3` / `out` (abs(EE-F) > 1 m) "
          "/ `F` (crosses the shoulder) with the first failure time [s] cw/ccw; `D` = Dirac "
          "acceleration (velocity jump).")
    print_grids(rows)
    print("\n### Passing variants without Dirac accelerations, largest margin first (cw; ccw "
          "identical)\n")
    print_table(sorted((r for r in rows if r.ok and not r.dirac and r.direction == "cw"),
                       key=lambda r: -r.margin))
    print("\n### Reference rows: NOTES.md facts\n")
    print_table([r for r in rows if r.ee_timing == "per_side" and r.base_timing == "two_legs"
                 and (r.ee_law, r.base_law) in (("quintic", "quintic"), ("linear", "linear"))])
    print("\n### planar_square_variants()\n")
    print_variants()
    print("\n### Puma\n")
    puma_summary()


if __name__ == "__main__":
    main()
