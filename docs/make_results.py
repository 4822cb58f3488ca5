"""Regenerate the tables of docs/results.md: the DLCC under every open choice of the paper.

    python docs/make_results.py [--quick] > docs/results_tables.md

Only calls the library (:func:`dlcc_pin.sweep.sweep`); prints markdown. About 10-15 minutes on
2 cores (``--quick``: the planar controller rows only). The planar rows lead with the default,
the controller designed once before the search (the paper's flow); the payload-aware option
has its own table.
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
    """The planar rows: designed once (the default, the paper's flow) first, then the same
    choices with the payload-aware option."""
    once = "designed once"
    v: dict[str, dict] = {
        f"GHJB, {once} for the empty robot (default, the paper's flow)": {},
        "GHJB, payload-aware option: redesigned for every payload tried": {
            "payload_aware": True},
        f"GHJB, {once}, scheduled: 13 designs, t = 0, 1, ..., 12 s": {
            "design_times": tuple(float(t) for t in range(13))},
        f"LQR (the GHJB's initial controller), {once}": {"controller": "lqr"},
        f"computed torque, kp = 400 1/s^2, {once}": {"controller": "computed_torque"},
    }
    if quick:
        return v
    eq44 = ((-3 * math.pi, 3 * math.pi), (0.1, 3.0), (-4.0, 4.0), (-4.0, 4.0))
    v.update({
        "GHJB feedback only (Eq. 19, 33), law at the actual configuration": {
            "feedforward": False},
        "GHJB feedback only (Eq. 19, 33), law as designed (input_matrix = design)": {
            "feedforward": False, "input_matrix": "design"},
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
        "GHJB on the paper's Eq. 44 box, shifted to the initial configuration": {
            "domain": eq44, "domain_frame": "absolute"},
        "GHJB on the paper's Eq. 44 box read as error bounds": {"domain": eq44},
    })
    for name, params in planar_square_variants().items():
        if name == "default":
            continue
        v[f"trajectory: {name}"] = {"trajectory": params}
    return v


def planar_aware_variants() -> dict[str, dict]:
    """The payload-aware option's own rows (the earlier default)."""
    aware = {"payload_aware": True}
    return {
        "GHJB, payload-aware": aware,
        "GHJB, payload-aware, scheduled: 13 designs": {
            **aware, "design_times": tuple(float(t) for t in range(13))},
        "LQR, payload-aware": {**aware, "controller": "lqr"},
        "computed torque, payload-aware": {**aware, "controller": "computed_torque"},
        "strict torque, payload-aware": {**aware, "strict_torque": True},
        "alpha = 0.002 m, payload-aware": {**aware, "tolerance": 0.002},
        "alpha = 0.02 m, payload-aware": {**aware, "tolerance": 0.02},
        "GHJB basis degrees (2, 4), payload-aware": {**aware, "basis_degrees": (2, 4)},
        "GHJB error box +-0.2 rad, +-1 rad/s, payload-aware": {
            **aware, "domain": ((-0.2, 0.2),) * 2 + ((-1.0, 1.0),) * 2},
        "GHJB error box +-0.2 rad, +-1 rad/s, degrees (2, 4), payload-aware": {
            **aware, "domain": ((-0.2, 0.2),) * 2 + ((-1.0, 1.0),) * 2,
            "basis_degrees": (2, 4)},
    }


def puma_variants() -> dict[str, dict]:
    return {
        "GHJB, payload-aware (the scenario's setting: gravity, see its [controller])": {},
        "GHJB, designed once for the empty robot (the package default)": {
            "payload_aware": False},
        "LQR": {"controller": "lqr"},
        "computed torque": {"controller": "computed_torque"},
        "strict torque": {"strict_torque": True},
        "alpha = 0.005 m": {"tolerance": 0.005},
        "alpha = 0.005 m, designed once": {"tolerance": 0.005, "payload_aware": False},
        "upper-arm-horizontal elbow posture at E0": {
            "q0": {"track": 0.0, "joint1": 0.0, "joint2": 0.0, "joint3": -math.pi / 2}},
    }


def gravity_variants() -> dict[str, dict]:
    return {
        "GHJB, payload-aware (the scenario's setting)": {},
        "GHJB, designed once for the empty robot (the package default)": {
            "payload_aware": False},
        "LQR, payload-aware": {"controller": "lqr"},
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
    print("\n### Planar case, payload-aware option (its own rows)\n")
    print(markdown_table(sweep(planar, planar_aware_variants()), paper_kg=planar.paper.get(
        "dlcc_kg")))
    sys.stdout.flush()
    puma = load_scenario(ROOT / "scenarios" / "puma_track.toml")
    print("\n## Puma case, reachable variant (scenarios/puma_track.toml)\n")
    rows = sweep(puma, puma_variants())
    print(markdown_table(rows, paper_kg=puma.paper.get("dlcc_kg")))
    for name, title in (("ur5_rail", "UR5 on a rail"),
                        ("panda_diff_drive", "Panda on a differential drive")):
        sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        print(f"\n## {title} (scenarios/{name}.toml)\n")
        print(markdown_table(sweep(sc, gravity_variants())))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
