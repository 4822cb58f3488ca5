"""``dlcc sweep`` on the command line: today's invocation (no engine option) runs on a local Dask
cluster of the machine's cores and writes sweep.json (the old row keys kept), sweep.md, sweep.csv,
sweep.png; the same command again reuses every point; bad input is one ``error:`` line."""

from __future__ import annotations

import json
import os

import pytest
from test_maps import PUMA, reference_dlcc

from dlcc_pin.cli import main

SETS = ["--set", "controller=lqr", "--set", "m_max=4.0", "--set", "precision=0.5:0.7:2"]
OLD_KEYS = {
    "name",
    "overrides",
    "dlcc_kg",
    "next_infeasible_kg",
    "open_loop_bound_kg",
    "limiting",
    "simulations",
    "elapsed_s",
    "max_tracking_error_m",
    "saturated_fraction",
    "error",
}


def test_sweep_command_then_resume(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(PUMA), *SETS, "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "2 computed on Dask LocalCluster" in printed.out
    rows = json.loads((out / "sweep.json").read_text())
    assert OLD_KEYS <= set(rows[0])
    assert [r["overrides"]["precision"] for r in rows] == [0.5, 0.7]
    for r in rows:
        assert (r["dlcc_kg"], r["open_loop_bound_kg"]) == reference_dlcc(r["overrides"])
    assert {p.name for p in out.iterdir()} == {
        "sweep.jsonl",
        "sweep.json",
        "sweep.md",
        "sweep.csv",
        "sweep.png",
    }
    # again, in this process (no Dask): every point reused, identical files
    before = (out / "sweep.json").read_text()
    assert (
        main(["sweep", str(PUMA), *SETS, "--workers", "0", "--no-progress", "--out", str(out)]) == 0
    )
    printed = capsys.readouterr()
    assert "reused 2 of 2 points" in printed.err and "0 computed, 2 reused" in printed.out
    assert (out / "sweep.json").read_text() == before


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "tolerance=0:1:x"], "integer >= 1"),
        (["--set", "toleranse=0.1"], "toleranse"),
        (["--workers", "-1"], "--workers must be >= 0"),
    ],
)
def test_sweep_errors_are_one_line(argv, message, tmp_path, capsys):
    code = main(["sweep", str(PUMA), *argv, "--no-progress", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("error: ") and message in err[-1]


def test_workers_and_scheduler_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(PUMA), "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"])
    assert info.value.code == 2 and "not allowed with" in capsys.readouterr().err


def test_sweep_help_names_ranges_and_engines(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = capsys.readouterr().out
    assert "START:STOP:N" in text and "--scheduler" in text and "sweep.jsonl" in text


_HOLDER = (
    "import sys\n"
    "from dlcc_pin.outputs import exclusive_folder\n"
    "with exclusive_folder(sys.argv[1]):\n"
    "    print('locked', flush=True)\n"
    "    sys.stdin.read()\n"
)


def _holder(folder):
    """Another process holding ``folder``'s sweep lock until its stdin closes."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "locked\n"
    return proc


def test_a_second_client_on_a_locked_folder_is_refused(tmp_path, capsys):
    """While another process holds the folder, ``dlcc sweep`` into it is one error line naming
    that process, exit 2, and the folder's files are byte for byte as they were (even a torn
    last line, which a client holding the folder would cut); once that process ends (closed
    normally, or SIGKILLed: flock is released by the kernel) the folder can be taken again."""
    import signal

    from dlcc_pin.outputs import exclusive_folder, lock_path

    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.jsonl").write_bytes(b'{"key": "abc", "name": "x"}\n{"key": "de')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = _holder(out)
    try:
        code = main(["sweep", str(PUMA), *SETS, "--workers", "0", "--no-progress",
                     "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and "Traceback" not in "\n".join(err)
        errors = [line for line in err if line.startswith("error: ")]
        assert len(errors) == 1 and errors == err[-1:]
        assert f"is in use by another dlcc sweep, pid {proc.pid} (one process" in errors[0]
        assert "give another --out" in errors[0]
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    with exclusive_folder(out) as path:  # released at the holder's end
        assert path == lock_path(out) and path.parent == tmp_path
        assert path.read_text() == f"{os.getpid()}\n"
    proc = _holder(out)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdin.close()
    with exclusive_folder(out):
        pass
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
