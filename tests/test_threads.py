"""Runs side by side in threads give the serial results bit for bit (issue 21, item 3).

The model is shared and read-only; what a run writes is its own: one pin.Data per thread
(RobotModel.data), the stage grid's scratch rows copied per run (StageSamples.for_run), the
controller prepared as a copy (Controller.prepared), the caller's controller left untouched.
Reference: the same runs made one after the other in the main thread. The switch interval is
set to a microsecond so that the threads interleave between almost every bytecode.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.simulate import simulate

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
KEYS = ("t", "x", "q", "v", "tau", "tau_cmd", "tau_min", "tau_max", "ee", "tracking_error",
        "base_forces")


def _runs(study, payloads, *, threads: bool, duration: float):
    """One designed-once controller, one plant per payload (two of them the same object)."""
    problem = study.problem
    ctrl = problem.controller_for(study.empty)
    plants = {m: study.empty.with_robot(study.empty.robot.with_payload(m)) for m in payloads}
    jobs = [(m, plants[m]) for m in payloads]
    out: dict[int, object] = {}

    def run(i, plant):
        out[i] = simulate(plant, ctrl, problem.motors, problem.task, tolerance=problem.tolerance,
                          duration=duration, stop_on_violation=False)

    if not threads:
        for i, (_, plant) in enumerate(jobs):
            run(i, plant)
        return [out[i] for i in range(len(jobs))], ctrl
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        workers = [threading.Thread(target=run, args=(i, plant)) for i, (_, plant) in
                   enumerate(jobs)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
    finally:
        sys.setswitchinterval(old)
    return [out[i] for i in range(len(jobs))], ctrl


@pytest.mark.parametrize(("name", "duration", "changes"), [
    ("planar_square", 1.0, {}), ("ur5_rail", 0.5, {}),
    ("panda_whole_arm", 0.1, {"controller": "lqr"})])
def test_two_threads_give_the_serial_runs_bit_for_bit(name, duration, changes):
    """Two-, three- and six-joint stages (the last two with integral action, on the numpy
    stage): four runs at once, two of them on one plant object, one controller for all."""
    sc = load_scenario(SCENARIOS / f"{name}.toml").with_overrides(**changes)
    study = build_study(sc)
    payloads = [0.0, 1.0, 2.5, 2.5]
    serial, _ = _runs(study, payloads, threads=False, duration=duration)
    fresh = build_study(sc, motion=study.motion)
    parallel, ctrl = _runs(fresh, payloads, threads=True, duration=duration)
    for a, b in zip(serial, parallel, strict=True):
        ra, rb = a.arrays(), b.arrays()
        for key in KEYS:
            assert np.array_equal(ra[key], rb[key]), (name, key)
        assert a.violation == b.violation and a.feasible == b.feasible
    assert ctrl._times is None  # the caller's controller was never prepared: copies ran
