"""The URDF pre-check's disk cache (dlcc_pin.urdf_check, kind ``urdf_check`` of dlcc_pin.cache).

- a hit gives the same UrdfCheck and replays the same warnings (classes and text) without
  running yourdfpy, and a fresh process answering from the cache never imports it;
- one byte of the URDF or of a mesh it looks for, a mesh appearing, or an option (locked joints,
  allow_outside_meshes) changes the key: a miss;
- a corrupt entry (not an npz, or an npz holding an unusable record) is ignored and rewritten;
- a failing check is never stored: its error comes again on the second call;
- with the cache off (``--no-cache``) nothing is read or written.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin import cache, urdf_check
from dlcc_pin.errors import MissingMeshWarning, UrdfError, UrdfWarning
from dlcc_pin.urdf_check import check_urdf
from tests.test_urdf_check import INERTIA, STL, arm_urdf, mesh_visual, write

ROOT = Path(__file__).resolve().parents[1]
#: link2's moments (0.02, 0.02, 0.1) break the triangle inequality: one UrdfWarning
BAD_INERTIA = INERTIA.replace('izz="0.02"', 'izz="0.1"')


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV_DIR, str(tmp_path / "cache"))
    monkeypatch.delenv(cache.ENV_OFF, raising=False)
    return tmp_path / "cache"


@pytest.fixture
def runs(monkeypatch) -> list[int]:
    """One entry per time yourdfpy reads a URDF (a cache miss)."""
    calls: list[int] = []
    real = urdf_check._yourdfpy_load

    def counted(data, resolver):
        calls.append(1)
        return real(data, resolver)

    monkeypatch.setattr(urdf_check, "_yourdfpy_load", counted)
    return calls


@pytest.fixture
def robot(tmp_path) -> Path:
    """An arm with one mesh found (meshes/a.stl), one missing, and a link breaking the triangle
    inequality: both warnings."""
    (tmp_path / "r" / "meshes").mkdir(parents=True)
    (tmp_path / "r" / "meshes" / "a.stl").write_text(STL)
    text = arm_urdf(
        inertia2=BAD_INERTIA,
        visual1=mesh_visual("meshes/a.stl"),
        visual2=mesh_visual("meshes/gone.stl"),
    )
    return write(tmp_path / "r", text)


def checked(path: Path, **options):
    """check_urdf's result and its warnings as (class, message)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = check_urdf(path, **options)
    return result, [(w.category, str(w.message)) for w in caught]


def entries(folder: Path) -> list[Path]:
    return sorted((folder / urdf_check.CACHE_KIND).glob("*.npz"))


def test_a_hit_gives_the_same_check_and_replays_the_same_warnings(folder, runs, robot):
    first, warned = checked(robot)
    assert runs == [1] and len(entries(folder)) == 1
    assert [c for c, _ in warned] == [MissingMeshWarning, UrdfWarning]
    assert "meshes/gone.stl" in warned[0][1] and "link2" in warned[1][1]
    second, again = checked(robot)
    assert runs == [1]  # yourdfpy did not run
    assert second == first and again == warned
    assert first.missing_visuals == (("link2", "meshes/gone.stl"),)
    assert str((robot.parent / "meshes" / "a.stl").resolve()) in second.visual_text
    # warn=False: the same result, silent
    quiet, none = checked(robot, warn=False)
    assert quiet == first and none == [] and runs == [1]


def test_a_process_answering_from_the_cache_never_imports_yourdfpy(folder, robot):
    _, warned = checked(robot)
    code = (
        "import sys, warnings\n"
        "from dlcc_pin.urdf_check import check_urdf\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        f"    check_urdf({str(robot)!r})\n"
        "for w in caught: print(w.category.__name__, '|', w.message)\n"
        "print('yourdfpy' in sys.modules, 'trimesh' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert out[-1] == "False False"
    assert out[:-1] == [f"{c.__name__} | {m}" for c, m in warned]


def test_one_byte_of_the_urdf_or_of_a_mesh_or_an_option_misses(folder, runs, robot):
    check_urdf(robot, warn=False)
    assert runs == [1]
    robot.write_text(robot.read_text().replace('value="3.0"', 'value="3.1"'))
    changed = check_urdf(robot, warn=False)
    assert runs == [1, 1]
    mesh = robot.parent / "meshes" / "a.stl"
    mesh.write_bytes(mesh.read_bytes().replace(b"0.1 0 0", b"0.2 0 0"))
    assert check_urdf(robot, warn=False) == changed  # the same outcome, but looked at again
    assert len(runs) == 3
    (robot.parent / "meshes" / "gone.stl").write_text(STL)  # the missing mesh appears
    assert check_urdf(robot, warn=False).missing_visuals == ()
    assert len(runs) == 4
    check_urdf(robot, warn=False, locked_joints=("j2",))
    check_urdf(robot, warn=False, allow_outside_meshes=True)
    check_urdf(robot, warn=False, free_joints=("j1",))
    assert len(runs) == 7
    check_urdf(robot, warn=False)  # each of them is a hit now
    check_urdf(robot, warn=False, locked_joints=("j2",))
    assert len(runs) == 7 and len(entries(folder)) == 7


def test_the_text_given_for_a_xacro_is_the_key_not_the_file(folder, runs, robot):
    """check_urdf(path, text): the expanded text is checked, so it is what the key hashes."""
    base = robot.read_text()
    a = check_urdf(robot, base, warn=False)
    b = check_urdf(robot, base.replace('value="3.0"', 'value="3.5"'), warn=False)
    assert len(runs) == 2 and a.text != b.text
    assert check_urdf(robot, base, warn=False) == a and len(runs) == 2


@pytest.mark.parametrize(
    "bad",
    [
        b"not an npz at all",
        "truncated",
        {"name": "arm"},  # fields missing
        "foreign warning",  # a warning class that is not dlcc_pin's
    ],
)
def test_a_corrupt_entry_is_ignored_and_rewritten(folder, runs, robot, bad):
    first, warned = checked(robot)
    (entry,) = entries(folder)
    if bad == "truncated":
        entry.write_bytes(entry.read_bytes()[:200])
    elif isinstance(bad, bytes):
        entry.write_bytes(bad)
    else:
        with np.load(entry) as data:
            record = json.loads(str(data["outcome"]))
            key = str(data["key"])
        if bad == "foreign warning":
            record["warnings"][0][0] = "DeprecationWarning"
        else:
            record = bad
        with open(entry, "wb") as fh:
            np.savez(fh, key=np.array(key), outcome=np.array(json.dumps(record)))
    again, rewarned = checked(robot)
    assert runs == [1, 1]  # computed again, not trusted
    assert again == first and rewarned == warned
    (rewritten,) = entries(folder)
    with np.load(rewritten) as data:  # readable again, and the next call is a hit
        assert json.loads(str(data["outcome"]))["name"] == "arm"
    assert checked(robot) == (first, warned) and runs == [1, 1]


def test_a_failing_check_is_never_stored(folder, runs, tmp_path):
    path = write(tmp_path, arm_urdf(mass2="-1.0"))
    for calls in (1, 2):
        with pytest.raises(UrdfError, match=r"link 'link2'.*mass -1\.0"):
            check_urdf(path)
        assert len(runs) == calls
    assert entries(folder) == []


def test_no_cache_reads_and_writes_nothing(folder, runs, robot):
    with cache.disabled():
        first, warned = checked(robot)
        assert checked(robot) == (first, warned)
    assert runs == [1, 1] and not folder.exists()
    cache.configure(enabled=False)
    try:
        check_urdf(robot, warn=False)
    finally:
        cache.configure(enabled=True)
    assert runs == [1, 1, 1] and not folder.exists()
