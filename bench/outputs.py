"""Time of the output stage of ``dlcc run`` (figures, replay page, result files) and of the whole
command (issue 11: the output stage at least 2x faster, same outputs).

Run as ``python bench/outputs.py [N] [SCENARIO ...]`` (default N = 3, the planar case). Not
collected by pytest. Every figure is the minimum over N fresh subprocesses [s] (the machine's other
load only ever adds); each subprocess pays its own imports, as ``dlcc run`` does:

- ``dlcc run SCENARIO --out TMP`` warm (a private cache folder, ``DLCC_PIN_CACHE_DIR``, filled by
  one untimed run first) and cold (``--no-cache``), and warm with ``--no-figures --no-replay``
  (the difference is what the figures and the page cost);
- the output stage alone, in a process that ran ``build_study`` + ``search`` (warm cache) first:
  the CLI's own ``_search_and_write`` with the search already done (imports of matplotlib and
  meshcat, the figures, the replay page, the npz files, ``result.json``, the move into place),
  and the same with ``--no-replay`` or ``--no-figures``; its cpu figure is the whole process's
  (build and search included), so differences between code versions are the output stage's.

The machine's other load changes the wall times (the output stage shares its work out to
``forked.default_processes()`` processes, which only pays with idle cores); the cpu times
change much less.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = [sys.executable, "-m", "dlcc_pin.cli", "run", "--no-progress"]
STAGES = {
    "all": "figures + replay + result files",
    "figures": "figures + result files (--no-replay)",
    "replay": "replay + result files (--no-figures)",
}

_STAGE = r"""
import contextlib, io, json, sys, time
from dlcc_pin import cli
from dlcc_pin.scenario import load_scenario, build_study

sc = load_scenario(sys.argv[1])
study = build_study(sc)
result = study.search(progress=False)
study.search = lambda progress=True: result  # the CLI's own call returns it at once


class Args:
    no_progress = True
    out = sys.argv[2]
    no_figures = sys.argv[3] == "replay"
    no_replay = sys.argv[3] == "figures"


t = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    cli._search_and_write(Args(), sc, study=study, t0=t)
print(json.dumps({"output stage": time.perf_counter() - t}))
"""


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, DLCC_PIN_CACHE_DIR=cache)
    env.pop("DLCC_PIN_NO_CACHE", None)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _cpu() -> float:
    """CPU time [s] (user + system) of the children this process has waited for."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _wall(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (with the command's own helper processes) of one run [s]."""
    import time

    c0, t0 = _cpu(), time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    return time.perf_counter() - t0, _cpu() - c0


def _stage(scenario: Path, env: dict[str, str], out: str, what: str) -> tuple[float, float]:
    """Wall time of the CLI's output stage [s] (``write_outputs`` as ``dlcc run`` calls it)
    after an untimed ``build_study`` + ``search``: ``what`` = "all", "figures" or "replay";
    and the CPU time of the whole process with its helpers [s]."""
    cmd = [sys.executable, "-c", _STAGE, str(scenario), out, what]
    c0 = _cpu()
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"output stage of {scenario.name} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])["output stage"], _cpu() - c0


def _row(label: str, samples: list[tuple[float, float]]) -> str:
    wall = min(w for w, _ in samples)
    cpu = min(c for _, c in samples)
    return f"  {label:<52} {wall:6.2f}   (cpu {cpu:5.2f})"


def main() -> None:
    args = sys.argv[1:]
    n = int(args.pop(0)) if args and args[0].isdigit() else 3
    scenarios = [Path(a) for a in args] or [ROOT / "scenarios" / "planar_square.toml"]
    print(f"min of {n} runs [s]; load average {os.getloadavg()[0]:.2f} at start")
    for sc in scenarios:
        with tempfile.TemporaryDirectory(prefix="dlcc_outputs_") as tmp:
            cache, out = f"{tmp}/cache", f"{tmp}/out"
            env = _env(cache)
            _wall([*RUN, str(sc), "--out", out], env)  # fills the cache
            rows = {
                "dlcc run (warm)": [*RUN, str(sc), "--out", out],
                "dlcc run --no-cache": [*RUN, str(sc), "--out", out, "--no-cache"],
                "dlcc run --no-figures --no-replay (warm)": [
                    *RUN, str(sc), "--out", out, "--no-figures", "--no-replay"
                ],
            }
            print(f"{sc.name}: wall [s] (cpu: user + system of the process and its helpers)")
            for label, cmd in rows.items():
                print(_row(label, [_wall(cmd, env) for _ in range(n)]))
            for what, label in STAGES.items():
                samples = [_stage(sc, env, out, what) for _ in range(n)]
                print(_row("output stage: " + label, samples))
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
