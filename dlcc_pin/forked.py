"""Independent tasks shared out between this process and forked copies of it.

The output stage of ``dlcc run`` is a dozen independent writes (the npz files, one PNG per
figure, the replay page), each pure Python/numpy and holding the GIL, so threads would not run
them side by side. :func:`run_tasks` forks helper processes (Linux ``fork``: a helper starts in a
few milliseconds with the parent's data, imports and closures, so nothing is pickled on the way
in) and hands the tasks out one at a time, the next free process taking the next task, the
parent working too.

Rules that keep it safe and the outputs the same:

- every task runs exactly once to completion, in some process, and its return value (picklable:
  the paths it wrote) comes back to the parent; the values are returned in task order;
- a task that fails in a helper (an exception, a helper that dies) is run again in the parent,
  so its error is raised here with its own type and traceback, as a serial run raises it;
- what a task run in a helper prints (``sys.stdout``, ``sys.stderr``) and the warnings it
  issues are kept there and given here, once the helper is done: printed to this process's
  ``sys.stdout``/``sys.stderr`` (a notebook's or a test's capture sees them) and issued through
  this process's warning filters and ``showwarning``;
- helpers ignore SIGINT (Ctrl-C reaches the parent, which stops them) and die on SIGTERM; when
  the parent leaves :func:`run_tasks` for any reason (an error, an interrupt) every helper has
  been stopped and reaped, so nothing writes into a folder the parent then removes;
- without ``fork`` (not Linux), with one process or one task, the tasks run here in order.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

#: the most processes the CLI's output stage uses (each pays matplotlib's import, ~0.3 s)
MAX_PROCESSES = 4
_STOP_WAIT_S = 5.0  # a helper that outlives SIGTERM this long [s] is killed


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask; ``os.cpu_count()`` elsewhere)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def default_processes() -> int:
    """Processes for the output stage: the usable CPUs, at most :data:`MAX_PROCESSES`."""
    return min(MAX_PROCESSES, usable_cpus())


def can_fork() -> bool:
    """Helpers can be forked here (Linux; elsewhere ``fork`` is missing or unsafe)."""
    import multiprocessing

    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def _indices(fd: int) -> Iterator[int]:
    """The next task numbers from the shared queue (a pipe holding one byte per task: a one-byte
    read is atomic, so each number goes to exactly one process; a read interrupted by a
    signal is retried by Python itself, PEP 475)."""
    while byte := os.read(fd, 1):
        yield byte[0]


def _run_captured(task: Callable[[], Any]) -> tuple[Any, str, str, list]:
    """Run ``task`` with its printed text and its warnings kept: (value, stdout, stderr,
    warnings as (message, category, filename, lineno))."""
    import contextlib
    import io
    import warnings

    out, err = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(record=True) as caught,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        value = task()
    said = [(w.message, w.category, w.filename, w.lineno) for w in caught]
    return value, out.getvalue(), err.getvalue(), said


def _helper(tasks: Sequence[Callable[[], Any]], queue: int, send) -> None:
    """A helper process: run tasks from the queue, send ``(index, (value, stdout, stderr,
    warnings))`` of each success."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        for i in _indices(queue):
            try:
                outcome = _run_captured(tasks[i])
            except BaseException:  # the parent runs it again and raises
                continue
            try:
                send.send((i, outcome))
            except Exception:  # an unpicklable value: the parent runs it again
                continue
    finally:
        send.close()


def _received(recv) -> dict[int, Any]:
    """Every ``(index, outcome)`` a helper sent, until it closed its end."""
    out: dict[int, Any] = {}
    while True:
        try:
            i, outcome = recv.recv()
        except (EOFError, OSError):
            return out
        out[i] = outcome


def _replay_output(outcome: tuple[Any, str, str, list], registry: dict) -> Any:
    """What a helper's task printed, printed here, and its warnings issued here (through this
    process's filters and ``showwarning``, each once per run for a given text and place, as
    ``warnings`` shows a repeated warning); returns the task's value."""
    import warnings

    value, out, err, said = outcome
    if out:
        sys.stdout.write(out)
    if err:
        sys.stderr.write(err)
    for message, category, filename, lineno in said:
        warnings.warn_explicit(message, category, filename, lineno, registry=registry)
    return value


def _stop(proc) -> None:
    if proc.is_alive():
        proc.terminate()
        proc.join(_STOP_WAIT_S)
        if proc.is_alive():  # pragma: no cover - SIGTERM is not ignored by helpers
            proc.kill()
    proc.join()


def run_tasks(tasks: Sequence[Callable[[], Any]], processes: int = 1) -> list[Any]:
    """Run independent ``tasks`` (no arguments) in up to ``processes`` processes (this one and
    forked helpers) and return their values in task order (see the module docstring).

    Tasks must not depend on each other's side effects, and a task run in a helper changes
    nothing in this process but the files it writes. At most 255 tasks share out; more run
    here in order.
    """
    tasks = list(tasks)
    helpers = min(int(processes), len(tasks)) - 1
    if helpers <= 0 or len(tasks) > 255 or not can_fork():
        return [task() for task in tasks]
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    queue, fill = os.pipe()
    workers = []
    done: dict[int, Any] = {}
    try:
        os.write(fill, bytes(range(len(tasks))))
        os.close(fill)
        fill = -1
        for _ in range(helpers):
            recv, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_helper, args=(tasks, queue, send), daemon=True)
            try:
                proc.start()
            finally:
                send.close()
            workers.append((proc, recv))
        for i in _indices(queue):
            done[i] = tasks[i]()
        registry: dict = {}
        for proc, recv in workers:
            for i, outcome in sorted(_received(recv).items()):
                done[i] = _replay_output(outcome, registry)
            proc.join()
    finally:
        for proc, recv in workers:
            _stop(proc)
            recv.close()
        os.close(queue)
        if fill >= 0:
            os.close(fill)
    return [done[i] if i in done else tasks[i]() for i in range(len(tasks))]


__all__ = ["MAX_PROCESSES", "can_fork", "default_processes", "run_tasks", "usable_cpus"]
