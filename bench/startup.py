"""Start-up time of the library and of ``dlcc check`` (issue 11 item 5: both under 0.4 s warm).

Run as ``python bench/startup.py [N] [--no-bytecode]`` (default N = 5). Not collected by pytest.
Every figure is the minimum wall time of N fresh subprocesses [s] (the machine's other load only
ever adds). Python's compiled bytecode is kept in a private folder (``PYTHONPYCACHEPREFIX``,
filled by the first run), as an installed package runs; ``--no-bytecode`` measures with
``PYTHONDONTWRITEBYTECODE=1`` instead (every module compiled from source at every start, about
0.1 s more for dlcc_pin's own modules).

- ``import dlcc_pin``;
- ``dlcc check SCENARIO`` for every shipped scenario, warm: a private cache folder
  (``DLCC_PIN_CACHE_DIR``) filled by one untimed run first, so the desired motion and the URDF
  pre-check are read back;
- a scenario whose check fails (``puma_track_paper``: the paper's target leaves the reach) is
  timed too, marked "fails" (its desired motion is never cached, so it is solved every time);
- ``dlcc check scenarios/planar_square.toml`` cold: a new empty cache folder for every run (the
  desired motion is solved, yourdfpy checks the URDF);
- the slowest imports of a warm planar check (``python -X importtime``, cumulative, the modules
  imported by the program itself or by a function it calls rather than by another module).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
PLANAR = ROOT / "scenarios" / "planar_square.toml"
CHECK = [sys.executable, "-m", "dlcc_pin.cli", "check"]


#: where the subprocesses keep their bytecode (None: they compile from source every time)
PYCACHE: list[str | None] = [None]


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, DLCC_PIN_CACHE_DIR=cache)
    env.pop("DLCC_PIN_NO_CACHE", None)
    if PYCACHE[0] is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    else:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = PYCACHE[0]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def wall(cmd: list[str], env: dict[str, str]) -> tuple[float, int]:
    """Wall time of one run of ``cmd`` [s] and its exit status (2: the check failed, as
    ``dlcc check`` reports a bad scenario; anything else but 0 is an error here)."""
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if done.returncode not in (0, 2):
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    return elapsed, done.returncode


def best(cmd: list[str], n: int, cache: str | None = None) -> tuple[float, int]:
    """Minimum over ``n`` runs [s] and the exit status; ``cache`` None: a new empty cache
    folder for every run."""
    times, status = [], 0
    for _ in range(n):
        with tempfile.TemporaryDirectory(prefix="dlcc_startup_") as fresh:
            elapsed, status = wall(cmd, _env(cache or fresh))
            times.append(elapsed)
    return min(times), status


def _row(label: str, timed: tuple[float, int]) -> str:
    seconds, status = timed
    return f"{label:<44} {seconds:7.3f}" + ("  (fails: exit 2)" if status else "")


def slowest_imports(cache: str, count: int = 12) -> list[tuple[float, str]]:
    """The ``count`` slowest outermost imports of a warm planar check: (cumulative [s], name)."""
    cmd = [sys.executable, "-X", "importtime", *CHECK[1:], str(PLANAR)]
    done = subprocess.run(cmd, env=_env(cache), cwd=ROOT, capture_output=True, text=True)
    rows = []
    for line in done.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cumulative, name = line.split("|", 2)
        if cumulative.strip().isdigit() and not name[1:].startswith(" "):  # outermost only
            rows.append((int(cumulative) * 1e-6, name.strip()))
    return sorted(rows, reverse=True)[:count]


def main() -> None:
    args = [a for a in sys.argv[1:] if a != "--no-bytecode"]
    n = int(args[0]) if args else 5
    with tempfile.TemporaryDirectory(prefix="dlcc_startup_pyc_") as pyc:
        PYCACHE[0] = None if "--no-bytecode" in sys.argv else pyc
        bytecode = "compiled from source" if PYCACHE[0] is None else "bytecode cached"
        print(
            f"start-up, min of {n} runs [s], {bytecode}; load average "
            f"{os.getloadavg()[0]:.2f} at start"
        )
        with tempfile.TemporaryDirectory(prefix="dlcc_startup_warm_") as cache:
            imp = [sys.executable, "-c", "import dlcc_pin"]
            wall(imp, _env(cache))  # fills the bytecode folder
            print(_row("import dlcc_pin", best(imp, n, cache)))
            for sc in SCENARIOS:
                cmd = [*CHECK, str(sc)]
                wall(cmd, _env(cache))  # fills the cache
                print(_row(f"dlcc check {sc.name} (warm)", best(cmd, n, cache)))
            print(_row(f"dlcc check {PLANAR.name} (cold)", best([*CHECK, str(PLANAR)], n)))
            print("slowest imports of a warm planar check (cumulative [s]):")
            for seconds, name in slowest_imports(cache):
                print(f"  {name:<42} {seconds:7.3f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
