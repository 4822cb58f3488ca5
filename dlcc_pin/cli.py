"""Command line: ``dlcc run``, ``dlcc check``, ``dlcc sweep``, ``dlcc compare``,
``dlcc optimize``, ``dlcc robust``, ``dlcc replay``, ``dlcc info``.

Every package error is printed as one line ``error: ...`` (exit status 2); nothing here does
any computation of its own, it only calls the library.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

from ._version import __version__
from .errors import DlccError
from .text import terminal_line

DEFAULT_SCENARIO = "planar_square.toml"


def default_scenario() -> Path:
    """``scenarios/planar_square.toml`` in the working directory or beside the package."""
    for root in (Path.cwd(), Path(__file__).resolve().parents[1]):
        candidate = root / "scenarios" / DEFAULT_SCENARIO
        if candidate.exists():
            return candidate
    raise DlccError(
        f"no scenario given and scenarios/{DEFAULT_SCENARIO} not found here or "
        "beside the package; pass a scenario file"
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="dlcc",
        description="Dynamic load carrying capacity of "
        "mobile manipulators (nonlinear optimal feedback, Pinocchio).",
    )
    p.add_argument("--version", action="version", version=f"dlcc_pin {__version__}")
    sub = p.add_subparsers(dest="command")
    _add_run(sub)
    _add_sweep(sub)
    _add_compare(sub)
    _add_optimize(sub)
    _add_robust(sub)
    chk = sub.add_parser("check", help="validate a scenario without searching")
    chk.add_argument("scenario", nargs="?")
    chk.add_argument("--no-cache", action="store_true", help=_NO_CACHE)
    _add_replay(sub)
    _add_info(sub)
    return p


def _add_run(sub) -> None:
    from .controllers import CONTROLLERS
    from .dlcc import SEARCH_METHODS

    run = sub.add_parser("run", help="find the DLCC of a scenario")
    run.add_argument("scenario", nargs="?", help="scenario TOML (default: the planar case)")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--controller", choices=CONTROLLERS.names())
    run.add_argument("--method", choices=SEARCH_METHODS)
    run.add_argument("--precision", type=float, help="payload precision [kg]")
    run.add_argument("--tolerance", type=float, help="tracking tolerance alpha [m]")
    run.add_argument(
        "--orientation-tolerance",
        type=float,
        help="largest orientation error of a task with orientation rows [rad]",
    )
    run.add_argument(
        "--strict-torque",
        action="store_true",
        default=None,
        help="a command outside the motor envelope is infeasible too",
    )
    aware = run.add_mutually_exclusive_group()
    aware.add_argument(
        "--payload-aware",
        dest="payload_aware",
        action="store_true",
        default=None,
        help="redesign the controller for every payload tried, with that payload in its model",
    )
    aware.add_argument(
        "--no-payload-aware",
        dest="payload_aware",
        action="store_false",
        help="design the controller once, before the search, for the empty robot (or m_min)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-cache", action="store_true", help=_NO_CACHE)
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--no-replay", action="store_true", help="skip the HTML replay")


def _add_sweep(sub) -> None:
    swp = sub.add_parser(
        "sweep",
        help="DLCC maps: the DLCC under variants of a scenario's choices, on Dask workers",
        description="One DLCC search per point of the grid of every --set, each in a Dask "
        "worker process. Finished points are appended to OUT/sweep.jsonl as they arrive; "
        "the same command again reuses them. At the end: sweep.json, sweep.md, sweep.csv "
        "and sweep.png (one or two varied fields).",
    )
    swp.add_argument("scenario", nargs="?")
    swp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=V1,V2,...|FIELD=START:STOP:N",
        help="vary a scenario field (repeat for a grid): a list, e.g. tolerance=0.005,0.01, "
        "controller=ghjb,lqr or redundancy.L0=0.3,0.5 (a flat name or TABLE.KEY, see "
        "docs/scenario.md), or N evenly spaced values START:STOP:N (both ends included); "
        "trajectory.KEY=... varies a trajectory parameter",
    )
    swp.add_argument("--out", default="out_sweep", help="output folder (default: out_sweep)")
    engine = swp.add_mutually_exclusive_group()
    engine.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="start a local Dask cluster of N worker processes (default: the machine's "
        "cores); 0 computes in this process, without Dask",
    )
    engine.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="use an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (its workers need this "
        "dlcc_pin and the scenario's robot files at the same paths)",
    )
    swp.add_argument(
        "--retries",
        type=int,
        default=1,
        help="how often a point whose worker died or that raised runs again (default: 1; "
        "with --scheduler, worker deaths follow that scheduler's allowed-failures)",
    )
    swp.add_argument("--no-progress", action="store_true", help="no progress bar")
    swp.add_argument("--no-figures", action="store_true", help="skip sweep.png")
    swp.add_argument("--no-cache", action="store_true", help=_NO_CACHE)


def _add_compare(sub) -> None:
    cmp = sub.add_parser(
        "compare",
        help="the ladder: static, open-loop and closed-loop DLCC of every design mode",
        description="For one scenario: the static and hold bounds, the exact open-loop bound "
        "and the closed-loop DLCC designed once (paper), with integral action, with an "
        "identified payload and payload-aware, for each controller; writes ladder.md, "
        "ladder.csv, ladder.json, ladder.png and says which figure to quote (docs/compare.md).",
    )
    cmp.add_argument("scenario", help="scenario TOML")
    cmp.add_argument(
        "--controller",
        metavar="NAME[,NAME...]",
        help="controller types to compare, e.g. ghjb,lqr,computed_torque (default: the "
        "scenario's own)",
    )
    cmp.add_argument("--out", default="out_compare", help="output folder (default: out_compare)")
    engine = cmp.add_mutually_exclusive_group()
    engine.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="a local Dask cluster of N worker processes (default: the machine's cores); "
        "0 computes in this process, without Dask",
    )
    engine.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask cluster")
    cmp.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmp.add_argument("--no-figures", action="store_true", help="skip ladder.png")
    cmp.add_argument("--no-cache", action="store_true", help=_NO_CACHE)


def _add_optimize(sub) -> None:
    opt = sub.add_parser(
        "optimize",
        help="the time laws that carry the most, or the shortest cycle for a payload",
        description="Replace the scenario's time laws (end-effector trajectory and base path) "
        "with spline laws and optimise their knots: by default for the largest closed-loop DLCC "
        "at the scenario's cycle time, with --payload M for the shortest cycle time carrying M "
        "kg; writes optimized.toml, result.json and time_law.png, resumable from "
        "evaluations.jsonl (docs/optimize.md).",
    )
    opt.add_argument("scenario", help="scenario TOML")
    opt.add_argument("--out", default="out_optimize", help="output folder (default: out_optimize)")
    question = opt.add_mutually_exclusive_group()
    question.add_argument(
        "--maximise",
        choices=["payload"],
        default="payload",
        help="maximise the DLCC at the scenario's cycle time (the default)",
    )
    question.add_argument(
        "--payload", type=float, metavar="KG", help="the shortest cycle time carrying KG kg"
    )
    opt.add_argument("--knots", type=int, default=4, help="knots per time law (default: 4)")
    opt.add_argument(
        "--workers",
        type=int,
        default=0,
        metavar="N",
        help="forked processes per DLCC search (default: 0, none)",
    )
    opt.add_argument(
        "--named-laws",
        action="store_true",
        help="also search the DLCC of every named time law at the answer's cycle time",
    )
    opt.add_argument(
        "--free-end-acceleration",
        action="store_true",
        help="let the spline laws start and end with an acceleration jump (default: d2s/dtau2 "
        "= 0 at both ends)",
    )
    opt.add_argument("--no-progress", action="store_true", help="no progress bar")
    opt.add_argument("--no-figures", action="store_true", help="skip time_law.png")
    opt.add_argument("--no-cache", action="store_true", help=_NO_CACHE)


def _add_replay(sub) -> None:
    rep = sub.add_parser("replay", help="replay a run folder in Meshcat")
    rep.add_argument("dir", help="output folder of `dlcc run`")
    rep.add_argument("--serve", action="store_true", help="live viewer instead of a file")
    rep.add_argument("--host", default="127.0.0.1")
    rep.add_argument("--port", type=int, default=None)
    rep.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="with --serve: stop after this many seconds (default: until Ctrl-C)",
    )


def _add_info(sub) -> None:
    from .robot import BASE_TYPES

    info = sub.add_parser("info", help="print a robot model summary, its joints and frames")
    info.add_argument("urdf")
    info.add_argument("--base", default="planar", choices=BASE_TYPES)
    info.add_argument(
        "--ee-frame", default=None, help="end-effector frame (default: 'ee' if the URDF has one)"
    )
    info.add_argument(
        "--allow-outside-meshes",
        action="store_true",
        help="let mesh references leave the URDF's folder and its package folders",
    )


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """The package's warnings as one ``warning: ...`` line (others as Python prints them)."""
    from .errors import DlccWarning

    if issubclass(category, DlccWarning):
        print(f"warning: {terminal_line(str(message))}", file=sys.stderr)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command is None:
        args = _parser().parse_args(["run", *(argv or [])])
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _dispatch(args)


_NO_CACHE = "do not read or write the disk cache of desired motions (dlcc_pin.cache)"


def _dispatch(args) -> int:
    if getattr(args, "no_cache", False):
        from .cache import disabled

        with disabled():
            return _dispatch_command(args)
    return _dispatch_command(args)


def _dispatch_command(args) -> int:
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "compare":
            return _compare(args)
        if args.command == "robust":
            return _robust(args)
        if args.command == "optimize":
            return _optimize(args)
        if args.command == "check":
            return _check(args)
        if args.command == "replay":
            return _replay(args)
        if args.command == "info":
            return _info(args)
    except DlccError as exc:
        print(f"error: {terminal_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


def _load(path: str | None):
    from .scenario import load_scenario

    return load_scenario(path if path else default_scenario())


def _run(args) -> int:
    from .outputs import check_output_folder, terminate_as_interrupt
    from .scenario import build_study

    check_output_folder(args.out)  # before any work: an unusable --out is one line now
    sc = _load(args.scenario)
    overrides = {}
    for name, field in (
        ("controller", "controller"),
        ("method", "method"),
        ("precision", "precision"),
        ("tolerance", "tolerance"),
        ("orientation_tolerance", "orientation_tolerance"),
        ("strict_torque", "strict_torque"),
        ("payload_aware", "payload_aware"),
    ):
        value = getattr(args, name)
        if value is not None:
            overrides[field] = value
    if overrides:
        sc = sc.with_overrides(**overrides)
    t0 = time.perf_counter()
    with terminate_as_interrupt():  # SIGTERM: clean up like Ctrl-C (from the first line on)
        print(
            f"scenario {sc.name}: building model, constraints and desired motion ...",
            file=sys.stderr,
        )
        return _search_and_write(args, sc, study=build_study(sc), t0=t0)


def _search_and_write(args, sc, *, study, t0: float) -> int:
    from .forked import default_processes
    from .report import summary_table, write_outputs

    result = study.search(progress=not args.no_progress)
    out = Path(args.out)
    extra = {
        "scenario_file": str(Path(sc.source).resolve()) if sc.source else None,
        "robot": sc.robot,
        "total_elapsed_s": time.perf_counter() - t0,
        "desired_motion_residuals": study.motion.max_residuals(),
        "paper_dlcc_kg": sc.paper.get("dlcc_kg"),
        "model": study.provenance(),
    }
    writers = []  # the slowest first: they are handed out to the processes in this order
    if not args.no_replay:
        writers.append(lambda d: _optional("replay", lambda: _html(result, study, d)))
    if not args.no_figures:
        writers += _figure_writers(result, study)
    paths = write_outputs(
        result,
        out,
        motion=study.motion,
        scenario=sc.name,
        extra=extra,
        writers=writers,
        processes=default_processes(),
    )
    print(summary_table(result, name=sc.name, paper_kg=sc.paper.get("dlcc_kg")))
    print(f"outputs in {out}/: " + ", ".join(sorted(p.name for p in paths.values())))
    return 0


def _optional(what: str, fn) -> dict:
    """Figures and replay are extras of a run: report a failure without losing the result."""
    try:
        return fn()
    except ImportError as exc:
        print(f"warning: {what} skipped: {exc}", file=sys.stderr)
    except DlccError as exc:
        print(f"warning: {what} skipped: {exc}", file=sys.stderr)
    return {}


def _figures(result, study, out: Path, names=None) -> dict:
    from .plots import save_figures

    return save_figures(result, out, motion=study.motion, names=names)


def _figure_writers(result, study) -> list:
    """One writer per figure (they are written side by side); none, with one warning, when
    the figures cannot be drawn here (matplotlib missing)."""
    names = _optional("figures", lambda: {"names": _figure_names(result)}).get("names", [])
    return [
        lambda d, n=n: _optional("figures", lambda: _figures(result, study, d, [n]))
        for n in names
    ]


def _figure_names(result) -> list[str]:
    from .plots import figure_names

    return figure_names(result)


def _html(result, study, out: Path) -> dict:
    from .replay import write_replay_html

    path = write_replay_html(study.robot, result, out / "replay.html", task=study.task)
    return {"replay": path}


def _sweep(args) -> int:
    from .maps import markdown_text, plan_map, run_map
    from .outputs import check_output_folder

    check_output_folder(args.out, ())  # before any work: an unusable --out is one line now
    plan = plan_map(args.scenario if args.scenario else default_scenario(), args.set)
    if args.workers is not None and args.workers < 0:
        raise DlccError(f"--workers must be >= 0, found {args.workers}")
    if args.workers == 0:
        from .maps import SerialEngine

        engine = SerialEngine()
    else:
        from .dask_backend import DaskEngine

        engine = DaskEngine(args.workers, args.scheduler, retries=args.retries)
    out = Path(args.out)
    print(
        f"scenario {plan.source}: {len(plan.points)} point(s) into {out}/",
        file=sys.stderr,
    )

    def note(line: str) -> None:
        print(line, file=sys.stderr)

    from .outputs import terminate_as_interrupt

    try:
        with terminate_as_interrupt():  # SIGTERM: close the cluster like Ctrl-C
            result = run_map(
                plan,
                out,
                engine,
                progress=not args.no_progress,
                figure=not args.no_figures,
                log=note,
            )
    except KeyboardInterrupt:
        kept = out / "sweep.jsonl"
        print(
            f"interrupted: the finished points are in {kept}; run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    print(markdown_text(result), end="")
    print(f"outputs in {out}/: " + ", ".join(sorted(p.name for p in result.paths.values())))
    return 0


def _compare(args) -> int:
    from .compare import engine_for, plan_ladder, run_ladder
    from .outputs import check_output_folder, terminate_as_interrupt

    check_output_folder(args.out, ())  # before any work: an unusable --out is one line now
    plan = plan_ladder(args.scenario, args.controller)
    engine = engine_for(args.workers, args.scheduler)
    n = len(plan.map.points)
    print(f"scenario {plan.source}: {n} closed-loop search(es) into {args.out}/", file=sys.stderr)
    for ctrl, rung, _, note in plan.cells:
        if note:
            print(f"note: {rung.name} ({ctrl}) {note}", file=sys.stderr)
    try:
        with terminate_as_interrupt():  # SIGTERM: close the cluster like Ctrl-C
            result = run_ladder(
                plan,
                args.out,
                engine,
                progress=not args.no_progress,
                figure=not args.no_figures,
                log=lambda line: print(line, file=sys.stderr),
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished searches are in {Path(args.out) / 'points'}; run the "
            "same command again to resume",
            file=sys.stderr,
        )
        return 130
    from .compare import markdown_text

    print(markdown_text(result), end="")
    print(f"outputs in {args.out}/: " + ", ".join(sorted(p.name for p in result.paths.values())))
    return 0


def _optimize(args) -> int:
    from .optimize import OPTIMIZE_FILES, STORE_NAME, OptimizeOptions, optimize_time_law
    from .outputs import check_output_folder, terminate_as_interrupt

    options = OptimizeOptions(
        knots=args.knots,
        payload_kg=args.payload,
        workers=args.workers,
        named=args.named_laws,
        zero_end_acceleration=not args.free_end_acceleration,
    )
    check_output_folder(args.out, (*OPTIMIZE_FILES, STORE_NAME))  # before any work
    try:
        with terminate_as_interrupt():
            result = optimize_time_law(
                args.scenario,
                args.out,
                options,
                progress=not args.no_progress,
                figure=not args.no_figures,
                log=lambda line: print(line, file=sys.stderr),
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished evaluations are in {Path(args.out) / STORE_NAME}; run "
            "the same command again to resume",
            file=sys.stderr,
        )
        return 130
    for line in result.summary_lines():
        print(terminal_line(line))
    print(f"outputs in {args.out}/: " + ", ".join(sorted(p.name for p in result.paths.values())))
    return 0


def _add_robust(sub) -> None:
    rob = sub.add_parser(
        "robust",
        help="robust DLCC: the payload feasible under the scenario's [uncertainty] intervals",
        description="The controller designed once on the nominal model, the plant varied over "
        "the [uncertainty] box: the nominal DLCC, the worst case found at the open-loop "
        "corners and by an adversarial search, and the largest payload feasible for N random "
        "plants (P(a plant fails) <= epsilon with confidence 1 - delta); writes result.json, "
        "robust.md, plants.csv, histogram.png and replay.html (docs/robust.md).",
    )
    rob.add_argument("scenario", help="scenario TOML with an [uncertainty] table")
    rob.add_argument("--out", default="out_robust", help="output folder (default: out_robust)")
    rob.add_argument(
        "--workers",
        type=int,
        default=0,
        metavar="N",
        help="a local Dask cluster of N worker processes for the plants (default 0: this "
        "process)",
    )
    rob.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="number of random plants (default: N of the table's epsilon and delta; with N "
        "given, epsilon follows from N and delta)",
    )
    rob.add_argument("--no-progress", action="store_true", help="no progress bar")
    rob.add_argument("--no-cache", action="store_true", help=_NO_CACHE)


def _robust(args) -> int:
    from .compare import engine_for
    from .outputs import check_output_folder, terminate_as_interrupt
    from .robust import ROBUST_FILES, RobustOptions, markdown_text, robust_dlcc, write_robust
    from .scenario import load_scenario

    check_output_folder(args.out, ROBUST_FILES)  # before any work: one line now
    options = RobustOptions(samples=args.samples, progress=not args.no_progress)
    sc = load_scenario(args.scenario)
    engine = engine_for(args.workers)
    with terminate_as_interrupt():  # SIGTERM: close the cluster like Ctrl-C
        result = robust_dlcc(sc, engine, options, log=lambda line: print(line, file=sys.stderr))
        paths = write_robust(result, args.out)
    print(markdown_text(result), end="")
    print(f"outputs in {args.out}/: " + ", ".join(sorted(p.name for p in paths.values())))
    return 0


def _check(args) -> int:
    from .scenario import check_scenario

    sc = _load(args.scenario)
    report = check_scenario(sc)
    for line in report.lines:
        print(terminal_line(line))
    if not report.ok:
        print(f"error: {terminal_line(str(report.error))}", file=sys.stderr)
        return 2
    return 0


def _replay(args) -> int:
    from .replay import replay_from_dir

    return replay_from_dir(
        args.dir, serve=args.serve, host=args.host, port=args.port, seconds=args.seconds
    )


#: ``dlcc info`` prints name lists a user copies from (TIAGo's 51 coordinates, 78 links): they
#: are escaped but not cut at the 600 characters of other lines
INFO_LINE_LIMIT = 100_000


def _info(args) -> int:
    import pinocchio as pin

    from .robot import inspect_urdf, load_robot

    check = inspect_urdf(args.urdf, allow_outside_meshes=args.allow_outside_meshes, warn=False)
    ee = args.ee_frame or ("ee" if "ee" in check.links else "universe")
    robot = load_robot(
        args.urdf,
        base=args.base,
        ee_frame=ee,
        visuals=False,
        allow_outside_meshes=args.allow_outside_meshes,
    )
    for line in robot.summary().splitlines():
        if ee == "universe" and line.startswith("end-effector frame"):
            line = "end-effector frame: none given (--ee-frame NAME picks one of the frames below)"
        print(terminal_line(line, limit=INFO_LINE_LIMIT))
    for line in check.listing():
        print(terminal_line(line, limit=INFO_LINE_LIMIT))
    frames = [f for f in robot.model.frames if f.name != "universe"]
    names = [f.name for f in frames]
    shown = [  # a name a joint and a link share (the Unitree Z1's gripperStator) says which
        f"{f.name} ({'link' if f.type == pin.FrameType.BODY else 'joint'})"
        if names.count(f.name) > 1
        else f.name
        for f in frames
    ]
    print(terminal_line(f"frames ({len(frames)}): " + ", ".join(shown), limit=INFO_LINE_LIMIT))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
