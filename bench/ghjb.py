"""Benchmark of the GHJB controller design (dlcc_pin.ghjb.solve_ghjb).

Run as ``python bench/ghjb.py`` (``--quick`` skips the slow comparisons). Not collected by pytest.

System: a chain of k = n/2 inverted pendulums coupled by springs, state (q1, v1, ..., qk, vk),

    q_i' = v_i,
    v_i' = sin q_i - 0.5 (2 q_i - q_{i-1} - q_{i+1}) - 0.1 v_i
           + b_i(q) u_i + 0.2 cos(q_i - q_{i+1}) u_{i+1},       b_i(q) = 1 / (1 + 0.5 sin^2 q_i),

(free ends), Q = I, R = 0.01 I, box |q_i| <= 1 rad, |v_i| <= 2 rad/s, quadratic basis: n = 4 with
10 terms, n = 6 with 21 and n = 14 with 105. f and g are given in batched form, as the robot model
will supply them; the per-node loop over the single-state functions is timed too. Each design is
run 3 times and the fastest run is reported (the first, cold run pays for page faults on the
large node arrays); the machine's other load shows in the spread.

``--scenarios [NAME ...]`` times instead the designs of shipped scenarios (default ur5_rail, 6
states, and panda_whole_arm, 12 states): the payload-aware design for a plant carrying
``--payload`` kg, the minimum of ``--repeat`` designs [s], of which the model at the quadrature
nodes (the design's f_batch on its own nodes, timed alone), then the scenario's warm search
(``Study.search``, once) and a warm ``dlcc check`` (minimum of 3 subprocesses, a private cache
folder filled first). ``--code DIR`` imports dlcc_pin from DIR instead of this checkout, so that
another commit (``git archive COMMIT | tar -x -C DIR``) prints comparable figures in the same
session: run both, interleaved, on the same load.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np


def _code_root() -> Path:
    """The checkout whose dlcc_pin is imported: ``--code DIR`` or this one."""
    if "--code" in sys.argv[:-1]:
        return Path(sys.argv[sys.argv.index("--code") + 1]).resolve()
    return Path(__file__).resolve().parents[1]


CODE = _code_root()
sys.path.insert(0, str(CODE))

from dlcc_pin.basis import monomial_basis  # noqa: E402
from dlcc_pin.ghjb import GhjbOptions, GhjbProblem, GhjbSolution, solve_ghjb  # noqa: E402
from dlcc_pin.quadrature import QuadratureSpec  # noqa: E402
from tests.reference.pendulum_chain import pendulum_chain  # noqa: E402


def design(n: int, *, batched: bool = True, assembly: str = "nodes", **quadrature) -> GhjbSolution:
    """The pendulum-chain design with n states; ``quadrature`` holds QuadratureSpec fields."""
    f, g, fb, gb, box = pendulum_chain(n // 2)
    extra = {"f_batch": fb, "g_batch": gb} if batched else {}
    problem = GhjbProblem(
        f, g, np.eye(n), 0.01 * np.eye(n // 2), monomial_basis(n, (2,)), box, **extra
    )
    return solve_ghjb(
        problem,
        quadrature=QuadratureSpec(**quadrature),
        options=GhjbOptions(tol=1e-6, assembly=assembly),  # type: ignore[arg-type]
    )


def best_of(repeat: int, n: int, **kw) -> GhjbSolution:
    """The fastest of ``repeat`` identical designs (by total time)."""
    runs = [design(n, **kw) for _ in range(repeat)]
    return min(runs, key=lambda s: s.total_time)


def row(label: str, sol: GhjbSolution) -> str:
    it = sol.iteration_times
    return (
        f"| {label} | {sol.problem.n} | {sol.basis.size} | {sol.quadrature} "
        f"{sol.n_nodes} | {sol.iterations} | {sol.precompute_time:.3f} | "
        f"{1e3 * it[1:].mean() if it.size > 1 else float('nan'):.2f} | "
        f"{sol.total_time:.3f} | {sol.residual_relative:.2e} |"
    )


def _best(fun, repeat: int) -> float:
    """Minimum wall time of ``repeat`` calls of ``fun()`` [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t0)
    return min(times)


def _warm_check(path: Path, runs: int = 3) -> float:
    """Minimum wall time of ``dlcc check path`` in fresh processes, cache filled first [s]."""
    with tempfile.TemporaryDirectory(prefix="dlcc_bench_ghjb_") as folder:
        env = dict(os.environ, DLCC_PIN_CACHE_DIR=folder, PYTHONPATH=str(CODE))
        env.pop("DLCC_PIN_NO_CACHE", None)
        cmd = [sys.executable, "-m", "dlcc_pin.cli", "check", str(path)]
        times = []
        for _ in range(runs + 1):  # the first run fills the cache
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, cwd=CODE, capture_output=True, check=False)
            times.append(time.perf_counter() - t0)
    return min(times[1:])


def scenarios(names: list[str], repeat: int, payload: float, search: bool) -> None:
    """The GHJB design of shipped scenarios (see the module docstring)."""
    from dlcc_pin import build_study, load_scenario

    root = Path(__file__).resolve().parents[1] / "scenarios"
    print(f"code: {CODE}; load average {os.getloadavg()[0]:.2f}")
    print(
        f"\n## shipped GHJB designs, payload-aware, {payload:g} kg, min of {repeat} [s]\n\n"
        "| scenario | states | nodes | iterations | design | of which model at nodes | "
        "rest | warm search | warm dlcc check |\n|---|---|---|---|---|---|---|---|---|"
    )
    for name in names:
        study = build_study(load_scenario(root / f"{name}.toml"))
        empty = study.problem.empty
        plant = empty.with_robot(empty.robot.with_payload(payload))
        controller = study.problem.controller_factory(plant)  # warm: imports, caches
        sol = controller.solutions[0]
        t_design = _best(lambda: study.problem.controller_factory(plant), repeat)  # noqa: B023
        nodes = np.array(sol.rule.nodes)
        t_star = float(controller.design_times[0])
        # a new f_batch every time: it keeps the last nodes' values
        t_nodes = _best(lambda: plant.error_dynamics(t_star)[2](nodes), repeat)  # noqa: B023
        t_search = check = float("nan")
        if search:
            t0 = time.perf_counter()
            study.search(progress=False)
            t_search = time.perf_counter() - t0
            check = _warm_check(root / f"{name}.toml")
        print(
            f"| {name} | {plant.n_x} | {sol.n_nodes} | {sol.iterations} | {t_design:.3f} | "
            f"{t_nodes:.3f} | {t_design - t_nodes:.3f} | {t_search:.2f} | {check:.2f} |"
        )
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the slow comparisons")
    ap.add_argument(
        "--accuracy",
        action="store_true",
        help="also compare rules at n = 6 and 14 against fine references (about 40 s, 3 GB)",
    )
    ap.add_argument(
        "--scenarios",
        nargs="*",
        metavar="NAME",
        help="time the designs of shipped scenarios instead (default ur5_rail panda_whole_arm)",
    )
    ap.add_argument("--repeat", type=int, default=7, help="designs per scenario (minimum kept)")
    ap.add_argument("--payload", type=float, default=2.0, help="the plant's payload [kg]")
    ap.add_argument("--no-search", action="store_true", help="skip the search and the check")
    ap.add_argument("--code", metavar="DIR", help="import dlcc_pin from DIR (another commit)")
    args = ap.parse_args()
    if args.scenarios is not None:
        names = args.scenarios or ["ur5_rail", "panda_whole_arm"]
        scenarios(names, args.repeat, args.payload, not args.no_search)
        return
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.processor() or platform.machine()}"
    )
    design(4)  # warm up imports (scipy.linalg, scipy.stats) outside the timings
    design(4, kind="sobol", n_points=2**10)

    print("\n## design time, batched f and g, default quadrature (auto)\n")
    print(
        "| case | n | N | nodes | iterations | precompute [s] | per iteration [ms] | "
        "total [s] | rel. HJB residual |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    sols = {}
    rep = 1 if args.quick else 3
    for n in (4, 6, 14):
        sols[n] = best_of(rep, n)
        print(row("auto", sols[n]))
    if not args.quick:
        for n in (4, 6, 14):
            print(row("per-node loop over f(x), g(x)", best_of(rep, n, batched=False)))
        for n in (4, 6, 14):
            print(row("assembly='tensor' (paper Eq. 29)", best_of(rep, n, assembly="tensor")))
        print(row("sobol 2^14", best_of(rep, 14, kind="sobol", n_points=2**14)))
        print(row("sparse level 3", best_of(rep, 14, kind="sparse", level=3)))
        print(row("sparse level 4", best_of(rep, 14, kind="sparse", level=4)))

    print("\n## agreement between quadrature rules (max |c - c_ref| / max |c_ref|)\n")
    ref4 = design(4, kind="gauss", nodes_per_dim=12)
    for label, kw in [
        ("gauss default (5^4)", {}),
        ("gauss 8^4", {"nodes_per_dim": 8}),
        ("sobol 2^13", {"kind": "sobol"}),
        ("sobol 2^14", {"kind": "sobol", "n_points": 2**14}),
    ]:
        c = design(4, **kw).coefficients
        d = np.abs(c - ref4.coefficients).max() / np.abs(ref4.coefficients).max()
        print(f"- n = 4, {label} vs gauss 12^4: {d:.2e}")
    if not args.quick:
        c13 = sols[14].coefficients
        c14 = design(14, kind="sobol", n_points=2**14, seed=1).coefficients
        d = np.abs(c13 - c14).max() / np.abs(c14).max()
        print(f"- n = 14, sobol 2^13 (seed 0) vs sobol 2^14 (seed 1): {d:.2e}")

    if args.accuracy:
        for n, ref_kw, cands in [
            (
                6,
                {"kind": "gauss", "nodes_per_dim": 8},
                [
                    {},
                    {"kind": "sparse", "level": 4},
                    {"kind": "sobol"},
                    {"kind": "sobol", "n_points": 2**15},
                ],
            ),
            (
                14,
                {"kind": "sparse", "level": 5},
                [
                    {},
                    {"kind": "sparse", "level": 3},
                    {"kind": "sparse", "level": 4},
                    {"kind": "sobol", "n_points": 2**15, "seed": 2},
                ],
            ),
        ]:
            ref = design(n, **ref_kw)
            for kw in cands:
                sol = design(n, **kw)
                d = np.abs(sol.coefficients - ref.coefficients).max()
                d /= np.abs(ref.coefficients).max()
                print(
                    f"- n = {n}, {sol.quadrature} {sol.n_nodes} nodes vs {ref.quadrature} "
                    f"{ref.n_nodes}: {d:.2e} ({sol.total_time:.2f} s)"
                )

    print("\n## controller evaluation, one state (simulation loop)\n")
    for n in (4, 6, 14):
        sol = sols[n]
        x = np.full(n, 0.1)
        ctl = sol.controller()
        g = sol.problem.g
        t_g = min(timeit.repeat(lambda: g(x), number=2000, repeat=3)) / 2000  # noqa: B023
        t_c = min(timeit.repeat(lambda: ctl(x), number=2000, repeat=3)) / 2000  # noqa: B023
        t_m = min(timeit.repeat(lambda: sol.control(x), number=2000, repeat=3)) / 2000  # noqa: B023
        print(
            f"- n = {n}: controller()(x) {1e6 * t_c:.1f} us, .control(x) {1e6 * t_m:.1f} us, "
            f"of which g(x) {1e6 * t_g:.1f} us"
        )
    t0 = time.perf_counter()
    _ = sols[14].controls(np.full((10_000, 14), 0.1))
    print(f"- n = 14: .controls(X) for 10 000 states: {time.perf_counter() - t0:.3f} s")


if __name__ == "__main__":
    main()
