"""Output folders written whole or not at all (dlcc_pin.outputs, dlcc_pin.report.write_outputs).

A tiny hand-made DLCC result (4 samples per run) stands for a search: what is tested is the
files, not the numbers. Interrupts are real signals sent to a child process whose writes are
slowed down by a monkeypatch.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin import report
from dlcc_pin.cli import main
from dlcc_pin.dlcc import DlccResult, OpenLoopBound
from dlcc_pin.errors import OutputError
from dlcc_pin.outputs import check_output_folder, file_manifest
from dlcc_pin.simulate import SimulationResult

ROOT = Path(__file__).resolve().parents[1]


def tiny_run(payload: float, k: int = 4, seed: int = 0) -> SimulationResult:
    """A SimulationResult with ``k`` samples of random arrays (every array field filled)."""
    rng = np.random.default_rng(seed)
    values = {}
    for f in dataclasses.fields(SimulationResult):
        if f.type in ("np.ndarray", np.ndarray):
            values[f.name] = np.arange(k) * 0.01 if f.name == "t" else rng.normal(size=(k, 2))
    values["tracking_error"] = np.abs(rng.normal(size=k))
    values["tau_min"], values["tau_max"] = -np.ones((k, 2)), np.ones((k, 2))
    values["tau"] = np.zeros((k, 2))
    return SimulationResult(
        **values,
        payload_kg=payload,
        feasible=True,
        violation=None,
        completed=True,
        saturated=0.0,
        coordinate_names=("a", "b"),
        joint_names=("a", "b"),
        tolerance_m=0.01,
    )


def tiny_result(dlcc: float = 3.0, *, limiting: bool = False, seed: int = 0) -> DlccResult:
    t = np.arange(4) * 0.01
    return DlccResult(
        dlcc_kg=dlcc,
        precision_kg=0.5,
        next_infeasible_kg=dlcc + 0.5,
        limiting=None,
        open_loop=OpenLoopBound(9.0, "a", 0.01, True, np.zeros((4, 2)), np.ones((4, 2)), t),
        trials=(),
        full_load=tiny_run(dlcc, seed=seed),
        no_load=tiny_run(0.0, seed=seed + 1),
        limiting_run=tiny_run(dlcc + 0.5, seed=seed + 2) if limiting else None,
        method="bisection",
        elapsed_s=0.1,
        tracking_tolerance_m=0.01,
    )


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.parent.iterdir() if p.name.startswith(".dlcc-tmp-")]


@pytest.fixture()
def old_run(tmp_path):
    """tmp/out holding a complete earlier run (with limiting_run.npz) and a user's notes.txt."""
    out = tmp_path / "out"
    report.write_outputs(tiny_result(2.0, limiting=True, seed=7), out, scenario="old")
    (out / "notes.txt").write_text("mine")
    return out


def check_complete(out: Path) -> dict:
    """result.json lists exactly the run files present; each npz carries its run id."""
    info = json.loads((out / "result.json").read_text())
    files = info["files"]
    on_disk = {p.name for p in out.iterdir()} - {"notes.txt", "result.json"}
    assert set(files) == on_disk
    assert file_manifest(out, files) == files  # sizes and SHA-256 match
    for name in files:
        if name.endswith(".npz"):
            with np.load(out / name) as d:
                assert str(d["run_id"]) == info["run_id"]
    return info


def test_a_run_replaces_the_previous_one_whole(old_run):
    before = check_complete(old_run)
    assert "limiting_run.npz" in before["files"]
    paths = report.write_outputs(tiny_result(3.0), old_run, scenario="new")
    after = check_complete(old_run)
    assert after["run_id"] != before["run_id"] and after["scenario"] == "new"
    assert not (old_run / "limiting_run.npz").exists()  # the old run's file, not written now
    assert (old_run / "notes.txt").read_text() == "mine"  # a user's file is never touched
    assert set(paths) == {"result", "full_load", "no_load"}
    assert all(p.parent == old_run.absolute() for p in paths.values())
    assert leftovers(old_run) == []


def test_extra_writers_land_in_the_listing(tmp_path):
    def writer(folder: Path) -> dict[str, Path]:
        (folder / "search.png").write_bytes(b"png")
        return {"figure_search": folder / "search.png"}

    out = tmp_path / "out"
    paths = report.write_outputs(tiny_result(), out, writers=[writer])
    assert paths["figure_search"] == out.absolute() / "search.png"
    assert "search.png" in check_complete(out)["files"]


def test_a_full_disk_leaves_the_previous_run(old_run, monkeypatch):
    before = snapshot(old_run)
    real = np.savez_compressed
    calls = []

    def full(path, **arrays):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, **arrays)

    monkeypatch.setattr(report.np, "savez_compressed", full)
    with pytest.raises(OutputError, match=r"disk is full.*keeps its previous content"):
        report.write_outputs(tiny_result(3.0), old_run)
    assert snapshot(old_run) == before and leftovers(old_run) == []


def test_a_full_disk_through_the_cli_is_one_error_line(old_run, monkeypatch, capsys):
    """`dlcc run` end to end with the search replaced by the tiny result."""
    from dlcc_pin import scenario

    class FakeMotion:
        def max_residuals(self):
            return {}

    class FakeStudy:
        motion = FakeMotion()

        def search(self, progress=True):
            return tiny_result(3.0)

        def provenance(self):
            return {}

    monkeypatch.setattr(scenario, "build_study", lambda sc: FakeStudy())
    monkeypatch.setattr(
        report, "save_run", lambda *a, **k: (_ for _ in ()).throw(OSError(errno.ENOSPC, "full"))
    )
    before = snapshot(old_run)
    code = main(["run", "--out", str(old_run), "--no-figures", "--no-replay", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("error:") == 1 and "Traceback" not in err
    assert "disk is full" in err and snapshot(old_run) == before


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda tmp: "", "is empty"),
        (lambda tmp: "   ", "is empty"),
        (lambda tmp: tmp / "file.txt", "existing file"),
        (lambda tmp: tmp / "file.txt" / "out", "below a file"),
        (lambda tmp: tmp / "with_dir", "result.json is a folder"),
        (lambda tmp: tmp / ("x" * 300), "not a usable path"),
        (lambda tmp: f"{tmp}/a\0b", "not a usable path"),
    ],
)
def test_an_unusable_out_is_refused_before_any_work(tmp_path, make, words):
    (tmp_path / "file.txt").write_text("keep")
    (tmp_path / "with_dir" / "result.json").mkdir(parents=True)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(OutputError, match=words):
        check_output_folder(make(tmp_path))
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_a_read_only_out_is_refused(tmp_path, monkeypatch):
    """As root, chmod does not stop writes; what matters is that os.access is asked."""
    out = tmp_path / "ro"
    out.mkdir()
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != out)
    with pytest.raises(OutputError, match="read-only"):
        check_output_folder(out)


def test_dlcc_run_refuses_a_bad_out_before_loading_anything(tmp_path, capsys, monkeypatch):
    from dlcc_pin import scenario

    def never(*args, **kwargs):
        raise AssertionError("the scenario was loaded")

    monkeypatch.setattr(scenario, "load_scenario", never)
    (tmp_path / "f").write_text("x")
    assert main(["run", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: output folder") and err.count("\n") == 1


CHILD = """
import os, signal, sys, time
sys.path.insert(0, {tests!r})
from test_outputs import tiny_result
from dlcc_pin import outputs, report
mode = sys.argv[1]
real_save, real_replace = report.save_run, os.replace

def slow_save(run, path, **kw):
    print("writing", flush=True)
    time.sleep(30)
    return real_save(run, path, **kw)

def replace_and_signal(src, dst):
    if ".dlcc-tmp-" in str(src):  # a file moving in: the signal must be held back
        os.kill(os.getpid(), signal.SIGTERM)
    real_replace(src, dst)

def killed_after(move):
    def moved_then_killed(src, dst):  # SIGKILL right after the first move into place
        move(src, dst)
        if ".dlcc-tmp-" in str(src):
            os.kill(os.getpid(), signal.SIGKILL)
    return moved_then_killed

if mode == "write":
    report.save_run = slow_save
elif mode == "kill":
    outputs.os.replace = killed_after(os.replace)
    outputs.os.rename = killed_after(os.rename)
else:
    outputs.os.replace = replace_and_signal
try:
    with outputs.terminate_as_interrupt():
        report.write_outputs(
            tiny_result(5.0), sys.argv[2], scenario="child", processes=int(sys.argv[3])
        )
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
"""


def run_child(mode: str, out: Path, processes: int = 1) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    code = CHILD.format(tests=str(ROOT / "tests"))
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code), mode, str(out), str(processes)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


@pytest.mark.parametrize("processes", [1, 2])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_while_writing_leaves_the_previous_run(old_run, sig, processes):
    """With 2 processes the forked helper (its npz write sleeping 30 s too) is stopped: the
    child's stdout, which the helper shares, closes within the timeout."""
    before = snapshot(old_run)
    child = run_child("write", old_run, processes)
    try:
        assert child.stdout.readline().strip() == "writing"
        child.send_signal(sig)
        out, err = child.communicate(timeout=20)
    finally:
        child.kill()
    assert child.returncode == 130 and "interrupted" in out, err
    assert snapshot(old_run) == before and leftovers(old_run) == []


def test_an_interrupt_while_the_files_move_in_leaves_the_new_run(old_run):
    child = run_child("commit", old_run)
    try:
        out, err = child.communicate(timeout=20)
    finally:
        child.kill()
    # the signal was held back until every file was in place, then interrupted the process
    assert child.returncode == 130 and "interrupted" in out and "finished" not in out, err
    info = check_complete(old_run)
    assert info["scenario"] == "child" and (old_run / "notes.txt").read_text() == "mine"
    assert leftovers(old_run) == []


def test_a_new_folder_killed_as_it_moves_in_is_whole(tmp_path):
    """SIGKILL (which no handler holds back) right after the first move into a folder that did
    not exist: the folder is there complete (it was the temporary one, renamed), with the mode
    a plain mkdir gives, and no temporary folder is left."""
    out = tmp_path / "new" / "out"
    child = run_child("kill", out)
    try:
        out_text, err = child.communicate(timeout=20)
    finally:
        child.kill()
    assert child.returncode == -signal.SIGKILL and "finished" not in out_text, err
    info = check_complete(out)
    assert info["scenario"] == "child" and leftovers(out) == []
    (tmp_path / "new" / "plain").mkdir()
    assert out.stat().st_mode == (tmp_path / "new" / "plain").stat().st_mode


def test_an_existing_folder_gets_the_files_one_by_one(old_run):
    """An existing --out is not swapped for a new folder (its other files, a shell's working
    directory in it, stay): the run's files move in, the folder is the same inode."""
    inode = old_run.stat().st_ino
    report.write_outputs(tiny_result(4.0), old_run, scenario="new")
    assert old_run.stat().st_ino == inode and (old_run / "notes.txt").read_text() == "mine"
    assert check_complete(old_run)["scenario"] == "new" and leftovers(old_run) == []


def test_files_written_side_by_side_are_the_serial_ones(tmp_path):
    """write_outputs with 2 processes (writers and npz files shared out to a forked helper)
    writes the files, paths and result.json of a serial run (npz arrays equal; result.json
    equal but for the file hashes, as the zip entries carry their write time)."""

    def writer(name: str):
        def write(folder: Path) -> dict[str, Path]:
            (folder / f"{name}.png").write_bytes(name.encode() * 100)
            return {f"figure_{name}": folder / f"{name}.png"}

        return write

    writers = [writer(n) for n in ("search", "paths", "joints")]
    result = tiny_result(3.0, limiting=True, seed=4)
    runs = {}
    for processes in (1, 2):
        out = tmp_path / f"p{processes}"
        runs[processes] = (
            out,
            report.write_outputs(result, out, writers=writers, run_id="same", processes=processes),
        )
    (one, paths1), (two, paths2) = runs[1], runs[2]
    assert list(paths2) == list(paths1)  # the same names, in the same order
    assert {k: p.name for k, p in paths2.items()} == {k: p.name for k, p in paths1.items()}
    assert sorted(p.name for p in two.iterdir()) == sorted(p.name for p in one.iterdir())
    for name in ("search.png", "paths.png", "joints.png"):
        assert (two / name).read_bytes() == (one / name).read_bytes()
    for name in ("full_load.npz", "no_load.npz", "limiting_run.npz"):
        with np.load(one / name) as a, np.load(two / name) as b:
            assert sorted(a.files) == sorted(b.files)
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    info1, info2 = (json.loads((d / "result.json").read_text()) for d in (one, two))
    assert info1.keys() == info2.keys() and info1["files"].keys() == info2["files"].keys()
    assert {k: v for k, v in info1.items() if k != "files"} == {
        k: v for k, v in info2.items() if k != "files"
    }
    assert leftovers(one) == leftovers(two) == []


def test_a_capped_result_says_so_in_the_summary_and_in_result_json(tmp_path):
    """A search that never found an infeasible payload below m_max is a lower bound only."""
    capped = dataclasses.replace(tiny_result(3.0), capped=True, next_infeasible_kg=None)
    line = next(x for x in report.summary_table(capped).splitlines() if x.startswith("DLCC"))
    assert "capped" in line
    report.write_outputs(capped, tmp_path / "out")
    assert json.loads((tmp_path / "out" / "result.json").read_text())["capped"] is True
    plain = report.summary_table(tiny_result(3.0))
    assert "capped" not in plain


def test_a_read_only_parent_stages_inside_the_folder(old_run, monkeypatch):
    """`--out .` in a folder whose parent cannot be written: the temporary folder goes inside."""
    import tempfile

    real = tempfile.mkdtemp
    used = []

    def mkdtemp(prefix, dir):
        if Path(dir) == old_run.parent:
            raise PermissionError(13, "Permission denied")
        used.append(dir)
        return real(prefix=prefix, dir=dir)

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    report.write_outputs(tiny_result(4.0), old_run, scenario="inside")
    assert used == [old_run.resolve()]
    assert check_complete(old_run)["scenario"] == "inside"
    assert not [p for p in old_run.iterdir() if p.name.startswith(".dlcc-tmp-")]


def test_a_symlinked_out_is_staged_beside_its_target(old_run, tmp_path):
    link = tmp_path / "elsewhere" / "link"
    link.parent.mkdir()
    link.symlink_to(old_run)
    report.write_outputs(tiny_result(4.0), link, scenario="via link")
    assert check_complete(old_run)["scenario"] == "via link"
    assert leftovers(old_run) == [] and list(link.parent.iterdir()) == [link]


def test_the_temporary_folder_of_a_killed_run_is_removed_by_the_next(old_run):
    """A run killed with SIGKILL leaves `.dlcc-tmp-out-<pid>-*`; the next run into the same
    folder removes it (its process is gone), not one of a live process."""
    child = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    dead = old_run.parent / f".dlcc-tmp-out-{child.stdout.strip()}-abc_1234"
    (dead / "full_load.npz").parent.mkdir()
    (dead / "full_load.npz").write_bytes(b"half")
    live = old_run.parent / f".dlcc-tmp-out-{os.getpid()}-xyz_1234"
    live.mkdir()
    other = old_run.parent / f".dlcc-tmp-out-5-{child.stdout.strip()}-abcdefgh"  # of "out-5"
    other.mkdir()
    report.write_outputs(tiny_result(4.0), old_run)
    assert not dead.exists() and live.exists() and other.exists()
    live.rmdir()
    other.rmdir()


def test_a_replay_page_named_by_a_folder_is_refused_before_any_work(tmp_path):
    """``replay.html`` a folder (``dlcc replay DIR`` rewrites it): an OutputError naming it,
    before the page is built (robot and result are not even read), the folder left alone."""
    from dlcc_pin.errors import OutputError
    from dlcc_pin.replay.page import write_replay_html

    (tmp_path / "replay.html" / "inside").mkdir(parents=True)
    with pytest.raises(OutputError, match=r"replay\.html is a folder"):
        write_replay_html(None, None, tmp_path / "replay.html")
    assert (tmp_path / "replay.html" / "inside").is_dir()
