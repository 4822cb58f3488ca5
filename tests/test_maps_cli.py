"""``dlcc sweep`` on the command line: today's invocation (no engine option) runs on a local Dask
cluster of the machine's cores and writes sweep.json (the old row keys kept), sweep.md, sweep.csv,
sweep.png; the same command again reuses every point; bad input is one ``error:`` line."""

from __future__ import annotations

import json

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
