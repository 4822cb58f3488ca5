"""Tasks shared out to forked helper processes (dlcc_pin.forked.run_tasks): the values of a serial
run in task order, a helper's failure re-raised by the parent with its own type, a helper's output
and warnings given to the parent, no helper left behind after an error or an interrupt.

Each task here takes at most ~0.1 s (sleeps); every wait is bounded."""

from __future__ import annotations

import multiprocessing
import os
import time
import warnings

import pytest

from dlcc_pin import forked
from dlcc_pin.errors import UrdfWarning

pytestmark = pytest.mark.skipif(not forked.can_fork(), reason="helpers need fork (Linux)")


def _pid_after(seconds: float):
    def task():
        time.sleep(seconds)
        return os.getpid()

    return task


def _helper_gate(folder):
    """A call for the start of a task that makes a helper take part however loaded the machine
    is: in the parent it waits (at most 20 s) until a helper has passed it, in a helper it
    marks that it has."""
    parent, mark = os.getpid(), folder / "a_helper_ran"

    def gate() -> None:
        if os.getpid() != parent:
            mark.touch()
            return
        t0 = time.perf_counter()
        while not mark.exists() and time.perf_counter() - t0 < 20.0:
            time.sleep(0.01)

    return gate


def test_values_in_task_order_from_several_processes(tmp_path):
    parent = os.getpid()
    tasks = [lambda k=k: (k, k * k) for k in range(20)]
    assert forked.run_tasks(tasks, 3) == [(k, k * k) for k in range(20)]
    gate = _helper_gate(tmp_path)

    def task():
        gate()
        time.sleep(0.1)
        return os.getpid()

    pids = forked.run_tasks([task for _ in range(8)], 2)
    assert parent in pids and len(set(pids)) == 2  # the parent and one helper both worked
    assert multiprocessing.active_children() == []


def test_one_process_or_one_task_runs_here():
    parent = os.getpid()
    assert forked.run_tasks([_pid_after(0.0) for _ in range(4)], 1) == [parent] * 4
    assert forked.run_tasks([_pid_after(0.0)], 4) == [parent]
    assert forked.run_tasks([], 4) == []


def test_a_task_that_fails_in_a_helper_is_run_again_here():
    """A task failing only in a helper (or killing it) gives its value from the parent's run."""
    parent = os.getpid()

    def fails_in_helpers():
        time.sleep(0.05)
        if os.getpid() != parent:
            raise RuntimeError("helper")
        return "here"

    def kills_helpers():
        time.sleep(0.05)
        if os.getpid() != parent:
            os._exit(9)
        return "survived"

    tasks = [fails_in_helpers, kills_helpers] * 4
    assert forked.run_tasks(tasks, 2) == ["here", "survived"] * 4
    assert multiprocessing.active_children() == []


def test_an_error_is_raised_with_its_own_type():
    class Full(OSError):
        pass

    def full():
        time.sleep(0.05)
        raise Full(28, "No space left on device")

    with pytest.raises(Full, match="No space"):
        forked.run_tasks([_pid_after(0.05), full, _pid_after(0.05), full], 2)
    assert multiprocessing.active_children() == []


def test_an_interrupt_here_stops_the_helpers():
    """KeyboardInterrupt in the parent's task: run_tasks re-raises it at once, and the helper,
    busy with a 30 s task, is stopped and reaped."""
    parent = os.getpid()

    def task():
        if os.getpid() != parent:
            time.sleep(30.0)
        time.sleep(0.2)  # the helper has taken the other task by now
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        forked.run_tasks([task, task], 2)
    assert time.perf_counter() - t0 < 10.0
    assert multiprocessing.active_children() == []


def test_helper_output_and_warnings_reach_this_process(capsys, tmp_path):
    parent = os.getpid()
    gate = _helper_gate(tmp_path)

    def speak(k: int):
        def task():
            gate()
            time.sleep(0.05)
            where = "here" if os.getpid() == parent else "helper"
            print(f"out {k}")
            print(f"err {k}", file=__import__("sys").stderr)
            warnings.warn(f"mesh {k} ({where})", UrdfWarning, stacklevel=1)
            return k

        return task

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert forked.run_tasks([speak(k) for k in range(6)], 2) == list(range(6))
    out, err = capsys.readouterr()
    assert sorted(out.split("\n")[:-1]) == [f"out {k}" for k in range(6)]
    assert sorted(err.split("\n")[:-1]) == [f"err {k}" for k in range(6)]
    texts = sorted(str(w.message) for w in caught)
    assert [t.split(" (")[0] for t in texts] == [f"mesh {k}" for k in range(6)]
    assert any("(helper)" in t for t in texts)  # some came from the helper, issued here
    assert {w.category for w in caught} == {UrdfWarning}


def test_default_processes_is_bounded():
    assert 1 <= forked.default_processes() <= min(forked.MAX_PROCESSES, forked.usable_cpus())
