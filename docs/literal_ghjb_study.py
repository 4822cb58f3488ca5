"""The literal GHJB feedback on the planar case: paper Eq. 19 and 33, no feed-forward.

Prints the markdown of docs/results.md's section "The literal GHJB feedback" (about 6 minutes on
one core). Only calls the library:

    python docs/literal_ghjb_study.py > /tmp/literal_ghjb.md

1. the error envelope of feedback-only tracking with the LQR start (0 kg and its DLCC);
2. why the GHJB row of the sensitivity table fails at 0 kg while its LQR start carries a payload
   (the law is evaluated where its design does not hold);
3. the successive approximation on boxes from the envelope to the paper's Eq. 44 box, with each
   lever (basis degree, quadrature, initial controller, continuation): iterations, HJB residual,
   condition numbers and the admissibility checks V > 0 and dV/dt < 0 on an independent point set;
4. the DLCC of the feedback-only GHJB with the law as designed, per box;
5. the paper's Eq. 44 box: as stated (absolute state, origin outside the box), and shifted.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from dlcc_pin import load_scenario
from dlcc_pin.basis import monomial_basis
from dlcc_pin.controllers import linearize_error_dynamics
from dlcc_pin.errors import DlccError
from dlcc_pin.ghjb import GhjbOptions, GhjbProblem, solve_ghjb
from dlcc_pin.lqr import lqr_gain
from dlcc_pin.quadrature import QuadratureSpec
from dlcc_pin.scenario import build_study

ROOT = Path(__file__).resolve().parents[1]
STATES = ("e_theta1 [rad]", "e_theta2 [rad]", "e_dot1 [rad/s]", "e_dot2 [rad/s]")
SC = load_scenario(ROOT / "scenarios" / "planar_square.toml")
#: the feedback-only, designed-once reading of Eq. 19 / 33 (the GHJB's LQR start: controller lqr)
LITERAL = {"feedforward": False, "payload_aware": False}
_MOTION = {}


def study(**overrides):
    """The planar study with overrides (the desired motion solved once and reused)."""
    st = build_study(SC.with_overrides(**{**LITERAL, **overrides}), motion=_MOTION.get("m"))
    _MOTION["m"] = st.motion
    return st


def box_of(half_widths) -> np.ndarray:
    h = np.asarray(half_widths, dtype=float)
    return np.column_stack([-h, h])


def errors_of(st, run) -> np.ndarray:
    """Tracking error e = x - x_d(t) of a run, (K, 4)."""
    x_d = st.empty.desired_state(run.t)[0]
    return run.x - x_d


def md_table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def fmt(v, spec=".3g"):
    return "-" if v is None else format(v, spec)


# --- 1. the envelope ---------------------------------------------------------------------------


def envelope_section():
    print("### 1. Error envelope of feedback-only tracking (LQR start, designed once)\n")
    lqr = study(controller="lqr")
    res = lqr.search(progress=False)
    m_lqr = res.dlcc_kg
    runs = {m: lqr.problem.simulate(m, stop_on_violation=False) for m in (0.0, m_lqr)}
    ghjb = study(controller="ghjb")
    g0 = ghjb.problem.simulate(0.0, stop_on_violation=False)
    env = {k: np.abs(errors_of(lqr, r)).max(axis=0) for k, r in runs.items()}
    genv = np.abs(errors_of(ghjb, g0)).max(axis=0)
    box = np.abs(np.asarray(ghjb.problem.controller_for(ghjb.empty).domain)[:, 1])
    rows = []
    for i, name in enumerate(STATES):
        rows.append([name, f"{env[0.0][i]:.4f}", f"{env[m_lqr][i]:.4f}", f"{genv[i]:.4f}",
                     f"{box[i]:g}"])
    print(md_table(["state", "LQR, 0 kg", f"LQR, {m_lqr:.2f} kg (its DLCC)",
                    "GHJB as shipped, 0 kg", "default Galerkin box (half width)"], rows))
    print(f"\nLQR feedback only: DLCC {m_lqr:.2f} kg, limited by {res.limiting}. Max tracking "
          f"error {runs[0.0].max_tracking_error * 1e3:.2f} mm at 0 kg, "
          f"{runs[m_lqr].max_tracking_error * 1e3:.2f} mm at {m_lqr:.2f} kg; the GHJB as shipped "
          f"at 0 kg: {g0.max_tracking_error * 1e3:.2f} mm, first violation {g0.violation}.\n")
    return lqr, ghjb, m_lqr, 2.0 * env[m_lqr]


# --- 2. why the shipped law fails ----------------------------------------------------------------


def law_section(ghjb, m_lqr):
    print("### 2. Where the shipped feedback-only GHJB law leaves its design\n")
    ctrl = ghjb.problem.controller_for(ghjb.empty)
    sol = ctrl.solutions[0]
    P = sol.quadratic_matrix()
    R = np.asarray(ctrl.R)
    x_d0 = ghjb.empty.desired_state(0.0)[0]
    t = np.linspace(0.0, 12.0, 2401)
    x_d = ghjb.empty.desired_state(t)[0]
    g0 = ghjb.problem.simulate(0.0, stop_on_violation=True)
    tv = g0.violation.time
    k = int(np.argmin(np.abs(t - tv)))

    def gain(x):
        """K(x) = R^-1 M_nn(x)^-1 P_v: the shipped law du = -K(x) e at configuration x."""
        q_d, qd_d, qdd_d = ghjb.empty.motion.sample(float(t[k]) if x is None else 0.0)
        T = ghjb.empty.terms_from(x_d[k] if x is None else x, q_d, qd_d, qdd_d)
        return np.linalg.solve(R, np.linalg.solve(T.M_nn, P[2:, :]))

    K0, Kv = gain(x_d0), gain(None)
    dev = np.abs(x_d - x_d0).max(axis=0)
    half = np.abs(ctrl.domain[:, 1])
    print(f"The design is the error model frozen at t* = 0 (x_d = {np.round(x_d0, 4).tolist()}), "
          f"its box Omega is e in +-{half.tolist()}. The law as shipped evaluates "
          f"g = [0; M_nn(x)^-1] at the *actual* configuration; in the design's coordinates that "
          f"is the state x - x_d(0), which along the motion reaches |.| = "
          f"{np.round(dev, 3).tolist()} (theta2 from {x_d[:, 1].min():.2f} to "
          f"{x_d[:, 1].max():.2f} rad), up to {dev[1] / half[1]:.0f} times the box's half width "
          f"in theta2: "
          f"the law is used where neither V nor the admissibility of u^(i) was established. "
          f"Its gain du = -K(x) e at the design point and where the first violation occurs "
          f"(t = {tv:.3f} s, theta2 = {x_d[k, 1]:.2f} rad):\n")
    print("```")
    print("K at t* = 0      ", np.array2string(K0, precision=1, suppress_small=True))
    print(f"K at t = {t[k]:.2f} s ", np.array2string(Kv, precision=1, suppress_small=True))
    print("```\n")
    print("With the feed-forward and an exact model (0 kg, or payload-aware) the error stays "
          "~1e-10 m and the gain barely matters; without "
          "it, the cross gains from the (large) joint-1 error into joint 2 push the arm off "
          "the path. The remedy the theory implies: evaluate the law as designed, "
          "u = -1/2 R^-1 g_e(e)' grad V(e) with g_e the design model's input matrix "
          "(`input_matrix = \"design\"`), or schedule the design along the motion so that each "
          "V is used near its own design point (`design_times`).\n")


# --- 3. the design survey ---------------------------------------------------------------------


def feedback_linearising_u0(fb, gb, K_lin):
    """u0(e) = M(x) (-M0^-1 K e - f_v(e)): its closed loop is e_v' = -M0^-1 K e for every e,
    linear and stable on any box, with the LQR's linearisation at the origin."""
    Kacc = None

    def u0(E):
        nonlocal Kacc
        F, G = fb(E), gb(E)
        m = G.shape[-1]
        if Kacc is None:
            Kacc = gb(np.zeros((1, E.shape[1])))[0][m:] @ K_lin
        acc = -(E @ Kacc.T) - F[:, m:]
        return np.linalg.solve(G[:, m:, :], acc[..., None])[..., 0]

    return u0


def design(f, g, fb, gb, box, degrees, *, quadrature="auto", u0=None, u0_batch=None):
    problem = GhjbProblem(f, g, np.eye(4), 1e-4 * np.eye(2), monomial_basis(4, degrees), box,
                          f_batch=fb, g_batch=gb)
    opts = GhjbOptions(tol=1e-2, raise_on_failure=False)
    return solve_ghjb(problem, u0, u0_batch=u0_batch, quadrature=QuadratureSpec(kind=quadrature),
                      options=opts)


def check_points(box, n=4096) -> np.ndarray:
    """An independent point set for the admissibility checks (Sobol, seed 1, not the nodes)."""
    return qmc.scale(qmc.Sobol(box.shape[0], seed=1).random(n), box[:, 0], box[:, 1])


def survey_row(label, box, degrees, lever, run):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = run()
    except DlccError as exc:
        return [label, str(list(degrees)), lever, "-", "-", "error", "-", "-", "-", "-",
                f"{type(exc).__name__}: {str(exc)[:110]}"], None
    chk = sol.lyapunov_check(check_points(box))
    where = "-"
    if chk.nonpositive_fraction > 0:
        where = "V <= 0 at |e|/h = " + str(np.round(chk.nonpositive_location, 2).tolist())
    stable = bool(np.all(sol.closed_loop_eigenvalues.real < 0))
    verdict = "converged" if sol.is_converged() else "failed"
    if sol.converged and not stable:
        verdict = "step test met, linearisation unstable"
    return [label, str(list(degrees)), lever, f"{sol.n_nodes}", f"{sol.iterations}", verdict,
            f"{sol.residual_relative:.3g}", f"{float(np.max(sol.conditions)):.2g}",
            f"{100 * chk.nonpositive_fraction:.1f} / {100 * chk.nondecreasing_fraction:.1f}",
            "yes" if stable else "no", where if sol.converged else sol.message[:110]], sol


def continuation(f, g, fb, gb, target, degrees, steps, start=(0.05, 0.05, 0.5, 0.5)):
    """Grow the box from ``start`` to ``target`` in ``steps`` steps, each design warm-started
    from the last; returns (final solution or None, the step that failed or None, message)."""
    start = box_of(start)
    prev = None
    for k in range(steps + 1):
        s = k / steps
        box = (1 - s) * start + s * np.asarray(target)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = design(f, g, fb, gb, box, degrees, u0=prev)
        except DlccError as exc:
            return None, k, f"step {k}: {type(exc).__name__}: {str(exc)[:100]}"
        if not sol.converged:
            return None, k, f"step {k}: {sol.message[:100]}"
        prev = sol
    return prev, None, "converged at every step"


def survey_section(lqr, env_box):
    print("### 3. The successive approximation on growing boxes (empty robot, t* = 0)\n")
    model = lqr.empty
    f, g, fb, gb = model.error_dynamics(0.0)
    A, B = linearize_error_dynamics(model, 0.0)
    K_lqr = lqr_gain(A, B, np.eye(4), 1e-4 * np.eye(2))[0]
    u0_fl = feedback_linearising_u0(fb, gb, K_lqr)
    eq44_shifted = np.array([(-3 * math.pi, 3 * math.pi), (0.1 - math.pi / 2, 3 - math.pi / 2),
                             (-4.0, 4.0), (-4.0, 4.0)])
    boxes = {
        "2 x envelope": box_of(np.round(env_box, 3)),
        "default +-0.05/+-0.5": box_of((0.05, 0.05, 0.5, 0.5)),
        "+-0.2/+-1": box_of((0.2, 0.2, 1.0, 1.0)),
        "+-0.5/+-2": box_of((0.5, 0.5, 2.0, 2.0)),
        "+-1/+-4": box_of((1.0, 1.0, 4.0, 4.0)),
        "Eq. 44 - x_d(0)": eq44_shifted,
    }
    print("Boxes (half widths on e_theta1, e_theta2, e_dot1, e_dot2): "
          + "; ".join(f"{k}: {np.round(np.abs(b[:, 1]), 3).tolist()}" if k != "Eq. 44 - x_d(0)"
                      else f"{k}: {np.round(b, 3).tolist()}" for k, b in boxes.items())
          + ". Checks at 4096 Sobol points (seed 1) over each box, not the quadrature nodes; "
          "'result' is the step test of Fig. 2 (delta = 1e-2) with a Hurwitz linearisation.\n")
    rows, converged = [], {}
    for name, box in boxes.items():
        big = name in ("+-1/+-4", "Eq. 44 - x_d(0)")
        for deg in [(2,), (2, 4)] + ([(2, 4, 6)] if big or name == "+-0.5/+-2" else []):
            r, sol = survey_row(name, box, deg, "LQR u0, Gauss",
                                lambda b=box, d=deg: design(f, g, fb, gb, b, d))
            rows.append(r)
            if sol is not None and sol.converged:
                converged.setdefault(name, (box, deg))
        rows.append(survey_row(name, box, (2,), "LQR u0, Sobol 2^13", lambda b=box: design(
            f, g, fb, gb, b, (2,), quadrature="sobol"))[0])
        if big:
            for deg in [(2,), (2, 4)]:
                rows.append(survey_row(name, box, deg, "feedback-linearising u0", lambda b=box,
                            d=deg: design(f, g, fb, gb, b, d, u0_batch=u0_fl))[0])
    print(md_table(["box", "degrees", "lever", "nodes", "iterations", "result",
                    "HJB residual (rel.)", "max cond", "V <= 0 / dV/dt >= 0 [% of 4096 points]",
                    "linearisation stable", "where / why"], rows))
    print("\nContinuation (the box grown linearly from the default box, each design started "
          "from the last):\n")
    crow = []
    for name in ("+-0.2/+-1", "+-0.5/+-2", "+-1/+-4", "Eq. 44 - x_d(0)"):
        for deg in [(2,), (2, 4)]:
            sol, _step, msg = continuation(f, g, fb, gb, boxes[name], deg, 6)
            crow.append([name, str(list(deg)), "6", msg])
    print(md_table(["target box", "degrees", "steps", "outcome"], crow))
    print()
    return boxes


# --- 4. DLCC of the literal GHJB ------------------------------------------------------------------


def dlcc_section(boxes, m_lqr):
    print("### 4. DLCC of the feedback-only GHJB (designed once, empty robot)\n")
    cases = [
        ("LQR (the start)", {"controller": "lqr"}),
        ("GHJB as shipped (law at the actual configuration), default box", {}),
        ("GHJB as shipped, 13 designs t = 0, 1, ..., 12 s",
         {"design_times": tuple(float(t) for t in range(13))}),
    ]
    for name, deg in [("2 x envelope", (2,)), ("default +-0.05/+-0.5", (2,)),
                      ("+-0.2/+-1", (2,)), ("+-0.2/+-1", (2, 4)), ("+-0.5/+-2", (2, 4))]:
        box = tuple(map(tuple, boxes[name]))
        cases.append((f"GHJB, law as designed, {name}, degrees {list(deg)}",
                      {"input_matrix": "design", "domain": box, "basis_degrees": deg}))
    eq44 = ((-3 * math.pi, 3 * math.pi), (0.1, 3.0), (-4.0, 4.0), (-4.0, 4.0))
    cases.append(("GHJB, law as designed, Eq. 44 read as error bounds (section 5), degrees [2]",
                  {"input_matrix": "design", "domain": eq44}))
    cases.append(("same design with the feed-forward (the shipped controller's form)",
                  {"input_matrix": "design", "domain": eq44, "feedforward": True}))
    rows = []
    for name, over in cases:
        over = {"controller": "ghjb", **over}
        try:
            res = study(**over).search(progress=False)
            rows.append([name, f"{res.dlcc_kg:.2f}", str(res.limiting)])
        except DlccError as exc:
            rows.append([name, "-", str(exc)[:120]])
        sys.stdout.flush()
    print(md_table(["feedback only (Eq. 19, 33)", "DLCC [kg]", "limited by"], rows))
    print()


# --- 5. the paper's Eq. 44 box ----------------------------------------------------------------


def eq44_section(lqr):
    print("### 5. The paper's Eq. 44 box\n")
    model = lqr.empty
    f_e, g_e, fb_e, gb_e = model.error_dynamics(0.0)
    x_d = model.desired_state(0.0)[0]
    # the literal problem: x' = f(x) + g(x) u on the absolute state, regulated to x = 0
    f, g, fb, gb = model.state_dynamics(0.0)
    literal = np.array([(-3 * math.pi, 3 * math.pi), (0.1, 3.0), (-4.0, 4.0), (-4.0, 4.0)])
    rows = []
    u_start = None
    for deg in [(2,), (2, 4)]:
        r, sol = survey_row("Eq. 44 as stated (absolute x, origin outside)", literal, deg,
                            "LQR u0 at x = 0", lambda d=deg: design(f, g, fb, gb, literal, d))
        rows.append(r)
        if sol is not None and deg == (2,):
            u_start = sol.control(x_d)
    for deg in [(2,), (2, 4)]:  # the box read as bounds on the tracking error: 0.1 <= e2 <= 3
        rows.append(survey_row("Eq. 44 as error bounds (origin outside)", literal, deg,
                               "LQR u0", lambda d=deg: design(f_e, g_e, fb_e, gb_e, literal, d))[0])
    print(f"The literal problem: x = [theta1, theta2, theta1', theta2'] regulated to x = 0 (arm "
          f"stretched, theta2 = 0), f(0) = {np.round(f(np.zeros(4)), 12).tolist()} (the plane is "
          f"horizontal, the base at rest at t = 0), box as printed.\n")
    print(md_table(["box", "degrees", "lever", "nodes", "iterations", "result",
                    "HJB residual (rel.)", "max cond", "V <= 0 / dV/dt >= 0 [%]",
                    "linearisation stable", "where / why"], rows))
    print(f"\nEven where the Fig. 2 test is met (coefficients within delta = 1e-2), the law "
          f"regulates to theta2 = 0: at the initial state x_d(0) = {np.round(x_d, 3).tolist()} "
          f"it commands u = {np.round(u_start, 1).tolist()} N m (stall torques "
          f"{lqr.motors.stall_torque.tolist()} N m), driving the arm away from the square.\n")


def main() -> None:
    lqr, ghjb, m_lqr, env_box = envelope_section()
    law_section(ghjb, m_lqr)
    boxes = survey_section(lqr, env_box)
    eq44_section(lqr)
    dlcc_section(boxes, m_lqr)


if __name__ == "__main__":
    main()
