"""What the GHJB buys over its LQR start, on every shipped scenario (docs/results.md).

    python docs/ghjb_vs_lqr.py > /tmp/ghjb_vs_lqr.md

For each scenario as shipped, and each recipe of docs/scenario.md ("Recipes: more robots": TIAGo
on its own drive, a UR10 with a 6-D pose task, a 7-joint URDF on a rail) as written there,
with its weights, box and integral action, and for the same scenario
with the LQR the GHJB starts from (same Q, R, integral action, feed-forward): the DLCC, and at
one common payload (the smaller of the two DLCCs) the cost the design minimises along the
motion, J = integral(y'Q y + du'R du) dt (y the error [e, z], du the feedback torque), and the
largest tracking error. Only calls the library; a few minutes on 2 cores.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dlcc_pin import load_scenario  # noqa: E402
from dlcc_pin.scenario import build_study  # noqa: E402

NAMES = ("planar_square", "ur5_rail", "puma_track", "panda_diff_drive", "panda_whole_arm")


def scenario_files(folder: Path) -> list[tuple[str, Path]]:
    """The shipped scenarios, then the docs' recipes written into ``folder``."""
    out = [(name, ROOT / "scenarios" / f"{name}.toml") for name in NAMES]
    doc = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    arm7 = (ROOT / "tests" / "data" / "arm7.urdf").as_posix()
    for i, text in enumerate(re.findall(r"```toml recipe\n(.*?)```", doc, flags=re.S)):
        name = re.search(r'urdf = "([^"]+)"', text).group(1).split("/")[-1].split(".")[0]
        path = folder / f"recipe_{i}_{name}.toml"
        path.write_text(text.replace('"../tests/data/arm7.urdf"', f'"{arm7}"'), encoding="utf-8")
        out.append((f"recipe: {name}", path))
    return out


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
    folder = Path(tempfile.mkdtemp(prefix="dlcc_recipes_"))
    for name, path in scenario_files(folder):
        sc = load_scenario(path)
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
