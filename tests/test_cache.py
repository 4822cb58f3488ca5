"""The disk cache of desired motions and feed-forward terms (dlcc_pin.cache).

- a hit gives the very motion a solve gives (bit for bit) and the same DLCC inputs, without
  solving; the feed-forward terms come back identical too;
- every input that shapes the motion changes the key (motion spec fields, the URDF's bytes, a
  mesh's bytes, the initial guess, the package version); a field that does not (the controller's
  R) keeps it;
- a corrupt, truncated or foreign file is ignored, deleted and rewritten, never trusted; writes
  are atomic (no temporary file left); --no-cache / configure(enabled=False) write nothing;
- the folder: $DLCC_PIN_CACHE_DIR, else $XDG_CACHE_HOME/dlcc_pin, else ~/.cache/dlcc_pin (these
  tests use tmp_path; conftest points the whole session at a temporary folder).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import dlcc_pin
from dlcc_pin import cache, motion
from dlcc_pin.robot import load_robot
from dlcc_pin.scenario import build_study, load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV_DIR, str(tmp_path / "cache"))
    monkeypatch.delenv(cache.ENV_OFF, raising=False)
    return tmp_path / "cache"


def test_default_folder(monkeypatch, tmp_path):
    monkeypatch.setenv(cache.ENV_DIR, str(tmp_path / "a"))
    assert cache.default_folder() == tmp_path / "a"
    monkeypatch.delenv(cache.ENV_DIR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.default_folder() == tmp_path / "xdg" / "dlcc_pin"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.default_folder() == tmp_path / "home" / ".cache" / "dlcc_pin"


def test_entries_round_trip_atomically_and_distrust_bad_files(folder):
    disk = cache.DiskCache(folder)
    a = {"x": np.arange(5.0), "y": np.eye(2)}
    path = disk.save("thing", "k1", a)
    assert path == folder / "thing" / "k1.npz"
    assert [p.name for p in path.parent.iterdir()] == ["k1.npz"]  # no temporary file left
    back = disk.load("thing", "k1", ("x", "y"))
    assert all(np.array_equal(back[n], a[n]) for n in a)
    # a file of another key at this key's place (copied by hand): ignored and deleted
    shutil.copy(path, folder / "thing" / "k2.npz")
    assert disk.load("thing", "k2", ("x",)) is None
    assert not (folder / "thing" / "k2.npz").exists()
    # garbage and a truncated file: ignored, deleted, and fetch rewrites them
    for bad in (b"not an npz at all", path.read_bytes()[:100]):
        path.write_bytes(bad)
        calls: list[int] = []

        def compute(calls=calls):
            calls.append(1)
            return a

        hit = disk.fetch("thing", "k1", ("x", "y"), compute)[1]
        assert not hit and calls == [1]
        assert disk.load("thing", "k1", ("x", "y")) is not None  # rewritten, readable
    assert disk.fetch("thing", "k1", ("x", "y"), lambda: pytest.fail("recomputed"))[1]
    # a missing array in an otherwise good file is a miss too
    assert disk.load("thing", "k1", ("x", "z")) is None


def test_motion_and_feedforward_hits_are_bit_identical(folder, planar_study, monkeypatch):
    """Build twice into an empty folder: the second build reads the motion (solve_desired_motion
    is not called) and the feed-forward, equal to the first bit for bit, and to the session's
    own planar study."""
    sc = planar_study.scenario
    first = build_study(sc)
    assert len(list((folder / "desired_motion").iterdir())) == 1
    ff_first = first.empty.feedforward(first.motion.t)
    b1 = first.problem.open_loop_bound()  # its feed-forward on both sides of each grid time
    # motion arrays are stored whole, and the second build does not solve
    monkeypatch.setattr(
        "dlcc_pin.scenario.solve_desired_motion", lambda *a, **k: pytest.fail("solved again")
    )
    second = build_study(sc)
    for name, arr in motion.motion_arrays(first.motion).items():
        b = motion.motion_arrays(second.motion)[name]
        assert arr.dtype == b.dtype and np.array_equal(arr, b), name
    assert second.motion.coordinate_names == first.motion.coordinate_names
    for name, arr in motion.motion_arrays(planar_study.motion).items():
        assert np.array_equal(arr, motion.motion_arrays(second.motion)[name]), name
    # the feed-forward terms of a grid come from the disk on a fresh model
    monkeypatch.setattr(
        type(second.empty), "_inverse_dynamics_terms", lambda *a: pytest.fail("recomputed")
    )
    np.testing.assert_array_equal(second.empty.feedforward(first.motion.t), ff_first)
    b2 = second.problem.open_loop_bound()
    assert b1.mass_kg == b2.mass_kg and np.array_equal(b1.tau1, b2.tau1)


def test_every_input_changes_the_key(tmp_path, planar_scenario, planar_study, monkeypatch):
    """motion_key over (motion spec, robot, initial guess, versions)."""
    robot = planar_study.robot
    q0 = planar_study.motion.q[0]
    spec = planar_scenario.motion_spec()
    base = cache.motion_key(spec, robot, q0)
    assert cache.motion_key(spec, robot, q0) == base  # deterministic
    same = planar_scenario.with_overrides(R=1e-3).motion_spec()  # a controller field
    assert cache.motion_key(same, robot, q0) == base
    for override in ({"motion_dt": 0.0025}, {"L0": 0.41}, {"tolerance": 0.02}):
        changed = planar_scenario.with_overrides(**override).motion_spec()
        key = cache.motion_key(changed, robot, q0)
        if "tolerance" in override:
            assert key == base, override  # the DLCC's tolerance does not shape the motion
        else:
            assert key != base, override
    assert cache.motion_key(spec, robot, q0 + 1e-9) != base
    # the URDF's bytes (a comment added), through a copy of the robot folder
    src = Path(robot.source)
    copy = tmp_path / "robots"
    shutil.copytree(src.parent, copy)
    urdf = copy / src.name
    r1 = load_robot(urdf, base="planar")
    k1 = cache.motion_key(spec, r1, q0)
    urdf.write_text(urdf.read_text() + "\n<!-- a comment -->\n")
    assert cache.motion_key(spec, load_robot(urdf, base="planar"), q0) != k1
    # a mesh's bytes: the digest covers the visual meshes the robot loaded
    meshes = [g.meshPath for g in r1.visual_model.geometryObjects if Path(g.meshPath).is_file()]
    if meshes:
        Path(meshes[0]).write_bytes(Path(meshes[0]).read_bytes() + b" ")
        assert cache.motion_key(spec, r1, q0) != k1
    assert cache.files_digest([copy / "nope.stl"]) != cache.files_digest([copy / "nope2.stl"])
    monkeypatch.setattr(dlcc_pin._version, "__version__", "99.0")
    assert cache.motion_key(spec, robot, q0) != base


def test_no_cache_writes_nothing(folder):
    with cache.disabled():
        assert cache.active() is None
        build_study(load_scenario(ROOT / "scenarios" / "ur5_rail.toml"))
    assert not folder.exists()
    cache.configure(enabled=False)
    try:
        assert cache.active() is None
    finally:
        cache.configure(enabled=True)
    assert cache.active() is not None


def test_cli_no_cache_flag(folder, capsys):
    """`dlcc check --no-cache` builds without touching the folder; without the flag it fills
    it."""
    from dlcc_pin.cli import main

    path = str(ROOT / "scenarios" / "ur5_rail.toml")
    assert main(["check", "--no-cache", path]) == 0
    assert not folder.exists()
    assert main(["check", path]) == 0
    assert any((folder / "desired_motion").iterdir())
    capsys.readouterr()


def test_scenario_still_loads_same(planar_scenario):
    assert load_scenario(ROOT / "scenarios" / "planar_square.toml").content_hash() == (
        planar_scenario.content_hash()
    )
