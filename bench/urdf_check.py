"""What the URDF pre-check (dlcc_pin.urdf_check) adds to loading a robot.

Run as ``python bench/urdf_check.py``. Not collected by pytest. For each robot: the pre-check
alone (``inspect_urdf``: yourdfpy parse, validation, physical checks, mesh resolution) and
``load_robot`` without visuals (pre-check + Pinocchio + body and mass-matrix checks), against
Pinocchio's own ``buildModelFromUrdf``; best of 5 runs each [ms].
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dlcc_pin.robot import inspect_urdf, load_robot, resolve_robot_source

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def best_ms(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def main() -> None:
    warnings.simplefilter("ignore")
    print(f"{'robot':<32} {'pre-check':>10} {'load_robot':>11} {'pinocchio':>10}  [ms]")
    for source in ("panda", "ur5", "tiago", str(ROBOTS / "planar_mobile_manipulator.urdf")):
        path, _ = resolve_robot_source(source)
        check = best_ms(lambda s=source: inspect_urdf(s, warn=False))
        load = best_ms(
            lambda s=source: load_robot(s, base="fixed", ee_frame="universe", visuals=False)
        )
        plain = best_ms(lambda p=path: pin.buildModelFromUrdf(str(p)))
        print(f"{Path(source).name:<32} {check:>10.1f} {load:>11.1f} {plain:>10.1f}")


if __name__ == "__main__":
    main()
