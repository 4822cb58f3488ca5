"""Maps on the real engine (dask.distributed): a LocalCluster of 2 worker processes, a scheduler
and a worker started as separate processes (``dask scheduler`` / ``dask worker``), a worker that
dies mid-point, and Ctrl-C on a client. Every result is compared with the library's one-scenario
path run in this process (no map code, no Dask).

The points are those of tests/test_maps.py (Puma reachable case, LQR, coarse payload grids:
about a second each, and the grid sets the DLCC, so a row given to the wrong point is seen).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

from test_maps import CHEAP, PUMA, reference_dlcc  # noqa: E402 (after the importorskip)

from dlcc_pin.dask_backend import DaskEngine  # noqa: E402
from dlcc_pin.errors import SweepError  # noqa: E402
from dlcc_pin.maps import evaluate_point, plan_map, run_map  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")


def assert_equals_serial(plan, result) -> None:
    assert [r.overrides for r in result.rows] == [p.overrides for p in plan.points]
    for point, row in zip(plan.points, result.rows, strict=True):
        assert row.ok, row.error
        assert (row.dlcc_kg, row.open_loop_bound_kg) == reference_dlcc(point.overrides)
        assert row.worker.rsplit(":", 1)[1] != str(os.getpid())  # ran in a worker process


def test_local_cluster_of_two_workers_equals_serial(tmp_path):
    plan = plan_map(PUMA, CHEAP)
    engine = DaskEngine(2)
    result = run_map(plan, tmp_path, engine, progress=False, figure=False)
    assert result.workers == 2 and "LocalCluster of 2" in result.engine
    assert (result.computed, result.reused, result.failed) == (3, 0, 0)
    assert_equals_serial(plan, result)
    assert engine.cluster is None and engine.client is None  # closed
    lines = (tmp_path / "sweep.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["key"] for x in lines) == sorted(plan.keys)


def test_engine_settings_are_checked():
    with pytest.raises(SweepError, match="not both"):
        DaskEngine(2, "tcp://127.0.0.1:1")
    with pytest.raises(SweepError, match="integer >= 1"):
        DaskEngine(0)
    assert DaskEngine().workers == os.cpu_count()


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    with pytest.raises(SweepError, match=r"cannot reach the Dask scheduler at 'tcp://127\.0"):
        with DaskEngine(scheduler="tcp://127.0.0.1:9", connect_timeout=1.0):
            pass


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@contextlib.contextmanager
def _external(folder: Path, scheduler_env: dict | None = None):
    """``dask scheduler`` and ``dask worker --nworkers 1`` on 127.0.0.1, stopped afterwards."""
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    logs = [open(folder / name, "w") for name in ("scheduler.log", "worker.log")]
    commands = [
        ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        ["worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
    ]
    procs = []
    try:
        for k, (command, log) in enumerate(zip(commands, logs, strict=True)):
            extra = scheduler_env if k == 0 and scheduler_env else {}
            procs.append(
                subprocess.Popen(
                    [str(DASK), *command],
                    env={**env, **extra},
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)
        for fh in logs:
            fh.close()


@pytest.fixture
def external_cluster(tmp_path):
    with _external(tmp_path) as address:
        yield address


class _LostThenGathered:
    """A future as the client sees it when the worker that finished it died before its result
    was gathered: ``as_completed`` has yielded it, its status is back to ``"lost"``, and
    ``result()`` waits for the scheduler to compute it again and returns that."""

    def __init__(self, key: str, value):
        self.key, self.value, self.status = key, value, "lost"

    def result(self):
        self.status = "finished"
        return self.value

    def exception(self):  # what the status-reading code asked: no exception, it is not failed
        return None

    def release(self) -> None:
        pass


class _FakeClient:
    def submit(self, fn, *args, key, pure, retries):
        return _LostThenGathered(key, fn(*args))


def test_a_point_whose_result_was_lost_with_its_worker_is_a_row_not_an_error(monkeypatch):
    """The race that a loaded machine shows (a neighbour kills the worker holding a finished
    point's result): the engine gathers the result again instead of reporting the point as an
    exception ("NoneType: None")."""
    import distributed

    from dlcc_pin import dask_backend

    fake = types.SimpleNamespace(as_completed=list, KilledWorker=distributed.KilledWorker)
    monkeypatch.setattr(dask_backend, "_distributed", lambda: (None, fake))
    engine = DaskEngine(2)
    engine.client = _FakeClient()
    out = dict(engine.run(lambda x: 2 * x, [(0, (1,)), (1, (5,))]))
    assert out == {0: 2, 1: 10} and engine._pending == []


def test_separate_scheduler_and_worker_processes_equal_serial(external_cluster, tmp_path):
    plan = plan_map(PUMA, CHEAP)
    result = run_map(
        plan, tmp_path, DaskEngine(scheduler=external_cluster), progress=False, figure=False
    )
    assert result.workers == 1 and external_cluster in result.engine
    assert_equals_serial(plan, result)


def test_a_worker_killed_mid_point_is_retried_then_an_error_row(tmp_path):
    """The point at precision 0.7 kills its worker process (os._exit) every time it runs: the
    local cluster runs it again once on a fresh worker (retries=1), then it is an error row of
    kind 'worker'; the other points are unaffected and nothing is dropped."""
    plan = plan_map(PUMA, CHEAP)

    def dies_at_07(*args):
        if args[3]["precision"] == 0.7:
            os._exit(3)
        return evaluate_point(*args)

    result = run_map(
        plan, tmp_path, DaskEngine(2, retries=1), progress=False, point_fn=dies_at_07, figure=False
    )
    bad = result.rows[2]
    assert bad.overrides["precision"] == 0.7
    assert bad.error_kind == "worker" and "died 2 time(s)" in bad.error
    assert result.failed == 1 and result.rows[0].ok and result.rows[1].ok
    assert result.rows[0].dlcc_kg == reference_dlcc(plan.points[0].overrides)[0]
    stored = [json.loads(x) for x in (tmp_path / "sweep.jsonl").read_text().splitlines()]
    assert len(stored) == 3 and sum(r["error_kind"] == "worker" for r in stored) == 1
    assert not bad.reusable  # the next run computes it again


def test_an_existing_cluster_resubmits_a_point_lost_with_its_worker(tmp_path):
    """On a separately started scheduler that tolerates no worker death (allowed-failures 0)
    and one single-threaded worker (which queues a second point beside the running one): the
    point that kills its worker is submitted once more (two deaths: one per submission), then an
    error row; any point that died beside it is computed on its second submission."""
    plan = plan_map(PUMA, CHEAP)

    def dies_at_07(*args):
        if args[3]["precision"] == 0.7:
            os._exit(3)
        return evaluate_point(*args)

    env = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    with _external(tmp_path, env) as address:
        result = run_map(
            plan,
            tmp_path / "map",
            DaskEngine(scheduler=address),
            progress=False,
            point_fn=dies_at_07,
            figure=False,
        )
    bad = result.rows[2]
    assert bad.error_kind == "worker" and "died 2 time(s)" in bad.error
    assert result.failed == 1
    for point, row in zip(plan.points[:2], result.rows[:2], strict=True):
        assert row.ok and row.dlcc_kg == reference_dlcc(point.overrides)[0]


CLIENT = """
import sys
from dlcc_pin.dask_backend import DaskEngine
from dlcc_pin.maps import plan_map, run_map
plan = plan_map(sys.argv[1], sys.argv[3:])
run_map(plan, sys.argv[2], DaskEngine(2), progress=False, figure=False)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_ctrl_c_or_kill_keeps_complete_lines_and_stops_the_cluster(tmp_path, sig):
    """SIGINT (Ctrl-C) or SIGKILL to a client mid-map: it exits, its worker processes are gone
    (closed by the client, or exiting with their parent), and every line of sweep.jsonl is a
    complete row of the map (a rerun reuses them: tests/test_maps.py)."""
    sets = ["controller=lqr", "m_max=4.0", "precision=0.25,0.3,0.35,0.4,0.45,0.5,0.55,0.6"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", CLIENT, str(PUMA), str(tmp_path), *sets],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    store = tmp_path / "sweep.jsonl"
    try:
        deadline = time.monotonic() + 90
        while not (store.exists() and store.read_text().count("\n") >= 1):
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no point finished in 90 s"
            time.sleep(0.2)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children  # the worker processes (and their nannies)
        proc.send_signal(sig)
        out = proc.communicate(timeout=60)[0].decode()
    finally:
        _stop(proc)
    if sig == signal.SIGINT:
        assert proc.returncode != 0 and "KeyboardInterrupt" in out
    else:
        assert proc.returncode == -signal.SIGKILL
    _, alive = psutil.wait_procs(children, timeout=20)
    assert not alive, f"left running: {[p.pid for p in alive]}"
    lines = store.read_bytes().split(b"\n")
    assert lines[-1] == b""  # ends with a complete line
    keys = {json.loads(x)["key"] for x in lines[:-1]}
    assert 1 <= len(keys) < 8 and keys <= set(plan_map(PUMA, sets).keys)
