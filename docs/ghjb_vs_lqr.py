"""What the GHJB buys over its LQR start, on every shipped scenario (docs/results.md).

    python docs/ghjb_vs_lqr.py > /tmp/ghjb_vs_lqr.md

For each scenario as shipped (its weights, box and integral action) and for the same scenario
with the LQR the GHJB starts from (same Q, R, integral action, feed-forward): the DLCC, and at
one common payload (the smaller of the two DLCCs) the cost the design minimises along the
motion, J = integral(y'Q y + du'R du) dt (y the error [e, z], du the feedback torque), and the
largest tracking error. Only calls the library; a few minutes on 2 cores.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dlcc_pin import load_scenario  # noqa: E402
from dlcc_pin.scenario import build_study  # noqa: E402

NAMES = ("planar_square", "ur5_rail", "puma_track", "panda_diff_drive", "panda_whole_arm")


def cost_along(study, ctrl, run) -> float:
    """J = integral(y'Q y + du'R du) dt along ``run`` (trapezoidal), with the controller's own
    design weights: y = [x - x_d, z], du = the commanded torque less the feed-forward."""
    empty = study.empty
    x_d = empty.desired_state(run.t)[0]
    y = run.x - x_d
    if run.integral is not None:
        y = np.hstack([y, run.integral])
    Q = getattr(ctrl, "Q_design", None)
    if Q is None:
        Q = ctrl.integral.weights(ctrl.Q, empty.m) if ctrl.integral is not None else ctrl.Q
    du = run.tau_cmd - empty.feedforward(run.t)
    rate = np.einsum("ka,ab,kb->k", y, Q, y) + np.einsum("ka,ab,kb->k", du, ctrl.R, du)
    return float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(run.t)))


def main() -> None:
    print("| scenario | controller | DLCC [kg] | limited by | at m [kg] | J along the motion | "
          "max tracking error [mm] |")
    print("| --- | --- | ---: | --- | ---: | ---: | ---: |")
    for name in NAMES:
        sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        studies = {"ghjb": build_study(sc)}
        studies["lqr"] = build_study(sc.with_overrides(controller="lqr"),
                                     motion=studies["ghjb"].motion)
        results = {k: st.search(progress=False) for k, st in studies.items()}
        m = min(r.dlcc_kg for r in results.values())
        for kind, st in studies.items():
            ctrl = st.problem.controller_for(st.empty)
            run = st.problem.simulate(m, stop_on_violation=False)
            J = cost_along(st, ctrl, run)
            lim = results[kind].limiting
            what = "-" if lim is None else f"{lim.constraint} {lim.joint or ''}".strip()
            print(f"| {name} | {kind} | {results[kind].dlcc_kg:.2f} | {what} | {m:.2f} | "
                  f"{J:.4g} | {1e3 * run.max_tracking_error:.3f} |")


if __name__ == "__main__":
    main()
