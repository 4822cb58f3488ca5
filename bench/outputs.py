"""Time of the output stage of ``dlcc run`` (figures, replay page, result files) and of the whole
command (issue 11: the output stage at least 2x faster, same outputs).

Run as ``python bench/outputs.py [N] [SCENARIO ...]`` (default N = 3, the planar case). Not
collected by pytest. Every figure is the minimum over N fresh subprocesses [s] (the machine's other
load only ever adds); each subprocess pays its own imports, as ``dlcc run`` does:

- ``dlcc run SCENARIO --out TMP`` warm (a private cache folder, ``DLCC_PIN_CACHE_DIR``, filled by
  one untimed run first) and cold (``--no-cache``), and warm with ``--no-figures --no-replay``
  (the difference is what the figures and the page cost);
- the output stage alone in one process after ``build_study`` + ``search`` (warm cache): the
  whole of ``report.write_outputs`` with the CLI's two writers, and inside it the figures
  (``plots.save_figures``), the replay page (``replay.write_replay_html``) and the rest (npz
  files, ``result.json``, the move into place). The pieces are timed as the CLI runs them (each
  writer's own wall time; with pieces running side by side the rest is what the main thread
  waited for besides the writers).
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

_STAGE = r"""
import json, sys, time
from pathlib import Path
from dlcc_pin.scenario import load_scenario, build_study
from dlcc_pin.report import write_outputs
from dlcc_pin.cli import _figures, _html

sc = load_scenario(sys.argv[1])
study = build_study(sc)
result = study.search(progress=False)
times = {}

def timed(name, fn):
    def writer(d):
        t = time.perf_counter()
        paths = fn(result, study, d)
        times[name] = time.perf_counter() - t
        return paths
    return writer

t = time.perf_counter()
write_outputs(result, Path(sys.argv[2]), motion=study.motion, scenario=sc.name,
              writers=[timed("figures", _figures), timed("replay", _html)])
times["output stage"] = time.perf_counter() - t
print(json.dumps(times))
"""


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ, DLCC_PIN_CACHE_DIR=cache)
    env.pop("DLCC_PIN_NO_CACHE", None)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _wall(cmd: list[str], env: dict[str, str]) -> float:
    import time

    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    return time.perf_counter() - t0


def _stage(scenario: Path, env: dict[str, str], out: str) -> dict[str, float]:
    cmd = [sys.executable, "-c", _STAGE, str(scenario), out]
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"output stage of {scenario.name} failed:\n{done.stderr}")
    times = json.loads(done.stdout.strip().splitlines()[-1])
    times["rest (npz, result.json, move)"] = (
        times["output stage"] - times["figures"] - times["replay"]
    )
    return times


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
            print(f"{sc.name}:")
            for label, cmd in rows.items():
                print(f"  {label:<44} {min(_wall(cmd, env) for _ in range(n)):7.2f}")
            stages = [_stage(sc, env, out) for _ in range(n)]
            for key in stages[0]:
                print(f"  {'stage: ' + key:<44} {min(s[key] for s in stages):7.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
