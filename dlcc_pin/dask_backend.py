"""Map points on Dask (``dask.distributed``): a local cluster of worker processes, or an existing
cluster by its scheduler address.

:class:`DaskEngine` is an engine of :func:`dlcc_pin.maps.run_map`: one task per point, results
taken as they complete (``distributed.as_completed``) so that each is stored the moment it
arrives. A task that raises an unexpected exception is retried ``retries`` times (Dask
``retries=``); a task whose worker process dies is run again on another worker, ``retries``
more times on the local cluster (the scheduler's ``allowed-failures``; an existing cluster uses
its own setting, and a point lost that way is submitted once more, since such a cluster may have
queued it on the dying worker beside the culprit; these second submissions run one at a time, so
that a point cannot be lost twice beside the same culprit), then reported as a ``"worker"``
failure, which becomes an error row. A point that had finished on a worker that died before
its result reached the client is computed again by the scheduler and waited for: it is a row,
not a failure. The cluster the engine starts, it closes, also on Ctrl-C;
a cluster given by address is left running.

Dask is imported when the engine is entered (``import dlcc_pin`` stays light).
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Iterator, Sequence

from .errors import MissingExtraError, SweepError
from .maps import PointFailure, PointFunction, PointResult


def _distributed():
    try:
        import dask
        import distributed
    except ImportError as exc:  # pragma: no cover (a dependency of the package)
        raise MissingExtraError(
            f"sweeps on Dask need dask.distributed: pip install 'dask[distributed]' ({exc})"
        ) from exc
    return dask, distributed


class DaskEngine:
    """Run map points on Dask.

    Args:
        workers: start a ``LocalCluster`` of this many worker processes (one thread each: a
            DLCC search is single-threaded numpy); default: the machine's cores.
        scheduler: the address of an existing scheduler (``tcp://host:port``) instead; the
            workers there must import the same dlcc_pin and see the scenario's robot files at
            the same paths.
        retries: how many times a point is run again after its worker died or it raised.
        connect_timeout: seconds to wait for the scheduler [s].
    """

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        *,
        retries: int = 1,
        connect_timeout: float = 30.0,
    ):
        if workers is not None and scheduler is not None:
            raise SweepError("give either a number of workers or a scheduler address, not both")
        if workers is not None and (
            isinstance(workers, bool) or int(workers) != workers or workers < 1
        ):
            raise SweepError(f"the number of workers must be an integer >= 1, found {workers!r}")
        if retries < 0:
            raise SweepError(f"retries must be >= 0, found {retries}")
        self.scheduler = scheduler
        self.workers = (
            int(workers) if workers is not None else (None if scheduler else (os.cpu_count() or 1))
        )
        self.retries = int(retries)
        self.connect_timeout = float(connect_timeout)
        self.cluster = None
        self.client = None
        self._pending: list = []

    @property
    def description(self) -> str:
        if self.scheduler is not None:
            n = "" if self.workers is None else f", {self.workers} worker(s)"
            return f"Dask scheduler {self.scheduler}{n}"
        return f"Dask LocalCluster of {self.workers} worker process(es)"

    def __enter__(self) -> DaskEngine:
        dask, distributed = _distributed()
        if self.scheduler is None:
            try:
                # one task per single-threaded worker at a time (no point queued on a worker):
                # a worker that dies takes only its own point down, not a queued neighbour
                settings = {
                    "distributed.scheduler.allowed-failures": self.retries,
                    "distributed.scheduler.worker-saturation": 1.0,
                }
                with dask.config.set(settings):
                    self.cluster = distributed.LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.CRITICAL,  # failures become error rows
                    )
            except (OSError, RuntimeError, TimeoutError) as exc:
                raise SweepError(
                    f"could not start a local Dask cluster of {self.workers} worker "
                    f"process(es): {exc} (a script that starts one needs an "
                    "`if __name__ == '__main__':` guard)"
                ) from exc
            try:
                self.client = distributed.Client(self.cluster)
            except BaseException:
                self.cluster.close()
                self.cluster = None
                raise
        else:
            try:
                self.client = distributed.Client(self.scheduler, timeout=self.connect_timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(
                    f"cannot reach the Dask scheduler at {self.scheduler!r} within "
                    f"{self.connect_timeout:g} s: {exc}"
                ) from exc
            self.workers = len(self.client.scheduler_info(n_workers=-1)["workers"]) or None
        return self

    def run(
        self, fn: PointFunction, tasks: Sequence[tuple[int, tuple]]
    ) -> Iterator[tuple[int, PointResult | PointFailure]]:
        """Submit one task per ``(index, arguments)``; yield ``(index, row or failure)`` as each
        completes."""
        _, distributed = _distributed()
        if self.client is None:
            raise SweepError("DaskEngine.run outside its with-block")
        token = uuid.uuid4().hex[:8]
        index: dict = {}
        args_of = dict(tasks)
        resubmitted: set[int] = set()
        deaths: dict[int, int] = {}

        def submit(i: int, attempt: int):
            fut = self.client.submit(
                fn,
                *args_of[i],
                key=f"dlcc-point-{i}-{token}-{attempt}",
                pure=False,
                retries=self.retries,
            )
            index[fut.key] = i
            self._pending.append(fut)
            return fut

        pending = distributed.as_completed([submit(i, 0) for i, _ in tasks])
        # an existing cluster may queue several points per worker: one that died beside a
        # crashing neighbour gets one more submission; those run one at a time, so that a
        # point cannot die twice beside the same crashing neighbour
        waiting: list[int] = []
        running: set = set()  # the key of the resubmitted point on the cluster now, if any

        def resubmit_next() -> None:
            if waiting and not running:
                fut = submit(waiting.pop(0), 1)
                running.add(fut.key)
                pending.add(fut)

        for fut in pending:
            i = index[fut.key]
            running.discard(fut.key)
            # the result is gathered here, not read from fut.status: a worker that dies after
            # finishing this point but before its result reached the client sends the point
            # back to "pending" (the scheduler computes it again); result() waits for that
            try:
                outcome = fut.result()
            except distributed.KilledWorker as exc:
                deaths[i] = deaths.get(i, 0) + exc.allowed_failures + 1
                if self.cluster is None and i not in resubmitted:
                    resubmitted.add(i)
                    self._pending.remove(fut)
                    fut.release()
                    waiting.append(i)
                    resubmit_next()
                    continue
                outcome = PointFailure(
                    "worker",
                    f"the worker running this point died {deaths[i]} time(s) "
                    f"(last: {exc.last_worker.address})",
                )
            except Exception as exc:  # the point function raised (after its retries)
                outcome = PointFailure("exception", f"{type(exc).__name__}: {exc}")
            self._pending.remove(fut)
            fut.release()
            resubmit_next()
            yield i, outcome

    def __exit__(self, *exc) -> None:
        try:
            if self.client is not None and self._pending:
                self.client.cancel(self._pending, force=True)
        finally:
            self._pending = []
            try:
                if self.client is not None:
                    self.client.close()
            finally:
                self.client = None
                if self.cluster is not None:
                    self.cluster.close()
                    self.cluster = None


__all__ = ["DaskEngine"]
