"""Regenerate the tables of docs/results.md: the DLCC under every open choice of the paper.

    python docs/make_results.py [--quick] > docs/results_tables.md

Only calls the library (:func:`dlcc_pin.sweep.sweep`); prints markdown. About 5 minutes on
2 cores (``--quick``: the planar controller rows only).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the planar variants are a study tool in tests/reference

from dlcc_pin import load_scenario  # noqa: E402
from dlcc_pin.sweep import markdown_table, sweep  # noqa: E402
from tests.reference.paper_paths import planar_square_variants  # noqa: E402


def planar_variants(quick: bool) -> dict[str, dict]:
    v: dict[str, dict] = {
        "GHJB, payload-aware (default)": {},
        "GHJB, designed once for the empty robot": {"payload_aware": False},
        "GHJB, scheduled: 13 designs, t = 0, 1, ..., 12 s": {
            "design_times": tuple(float(t) for t in range(13))},
        "LQR (the GHJB's initial controller)": {"controller": "lqr"},
        "computed torque, kp = 400 1/s^2": {"controller": "computed_torque"},
    }
    if quick:
        return v
    v.update({
        "GHJB feedback only, no feed-forward (paper, literally)": {"feedforward": False},
        "LQR feedback only, no feed-forward": {"controller": "lqr", "feedforward": False},
        "strict torque: command never leaves the envelope": {"strict_torque": True},
        "alpha = 0.002 m": {"tolerance": 0.002},
        "alpha = 0.005 m": {"tolerance": 0.005},
        "alpha = 0.02 m": {"tolerance": 0.02},
        "I1 read about the joint (I1c = 0.1035)": {
            "robot": str(ROOT / "robots" / "planar_mobile_manipulator_joint_inertia.urdf")},
        "GHJB basis degrees (2, 4): 45 terms": {"basis_degrees": (2, 4)},
        "GHJB error box +-0.2 rad, +-1 rad/s": {
            "domain": ((-0.2, 0.2),) * 2 + ((-1.0, 1.0),) * 2},
        "GHJB on the paper's Eq. 44 box (absolute states)": {
            "domain": ((-3 * math.pi, 3 * math.pi), (0.1, 3.0), (-4.0, 4.0), (-4.0, 4.0)),
            "domain_frame": "absolute"},
    })
    for name, params in planar_square_variants().items():
        if name == "default":
            continue
        v[f"trajectory: {name}"] = {"trajectory": params}
    return v


def puma_variants() -> dict[str, dict]:
    return {
        "GHJB, payload-aware (default)": {},
        "GHJB, designed once for the empty robot": {"payload_aware": False},
        "LQR": {"controller": "lqr"},
        "computed torque": {"controller": "computed_torque"},
        "strict torque": {"strict_torque": True},
        "alpha = 0.005 m": {"tolerance": 0.005},
        "upper-arm-horizontal elbow posture at E0": {
            "q0": {"track": 0.0, "joint1": 0.0, "joint2": 0.0, "joint3": -math.pi / 2}},
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    planar = load_scenario(ROOT / "scenarios" / "planar_square.toml")
    print("## Planar case (scenarios/planar_square.toml)\n")
    rows = sweep(planar, planar_variants(args.quick))
    print(markdown_table(rows, paper_kg=planar.paper.get("dlcc_kg")))
    sys.stdout.flush()
    if args.quick:
        return
    puma = load_scenario(ROOT / "scenarios" / "puma_track.toml")
    print("\n## Puma case, reachable variant (scenarios/puma_track.toml)\n")
    rows = sweep(puma, puma_variants())
    print(markdown_table(rows, paper_kg=puma.paper.get("dlcc_kg")))
    ur5 = load_scenario(ROOT / "scenarios" / "ur5_rail.toml")
    print("\n## UR5 on a rail (scenarios/ur5_rail.toml)\n")
    rows = sweep(ur5, {"GHJB, payload-aware (default)": {}, "LQR": {"controller": "lqr"}})
    print(markdown_table(rows))


if __name__ == "__main__":
    main()
