"""Meshcat replay (dlcc_pin.replay): the static page holds the robot and a correctly timed
animation, a run folder replays without rerunning the search, and the live server listens on
127.0.0.1 only.

The page's drawing commands are decoded (base64 msgpack, as the viewer reads them) and compared
with the run: the payload keyframes must be the recorded end-effector positions at the nearest
samples (tolerance 1e-9 m); the clip must last the run's duration at 30 keyframes per second.
Every server step is bounded (start 30 s, each request 30 s, HTTP 10 s, thread join 60 s)."""

from __future__ import annotations

import base64
import io
import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
import uuid
from pathlib import Path

import numpy as np
import pytest

replay = pytest.importorskip("dlcc_pin.replay")
umsgpack = pytest.importorskip("umsgpack")

from dlcc_pin.errors import DlccError, ReplayInputError  # noqa: E402
from dlcc_pin.report import write_outputs  # noqa: E402

try:
    from tests import replay_inputs as inputs
except ImportError:  # pragma: no cover - run from inside tests/
    import replay_inputs as inputs

COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def commands(html: str) -> list[dict]:
    return [umsgpack.unpackb(base64.b64decode(m)) for m in COMMAND.findall(html)]


def animation_clips(html: str) -> dict[str, dict]:
    anims = [c for c in commands(html) if c["type"] == "set_animation"]
    assert len(anims) == 1, "expected one set_animation command"
    return {a["path"]: a["clip"] for a in anims[0]["animations"]}


def track(clip: dict, name: str) -> list[dict]:
    (t,) = [t for t in clip["tracks"] if t["name"] == "." + name]
    return t["keys"]


@pytest.fixture(scope="module")
def html_path(planar_study, planar_result, tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    return replay.write_replay_html(planar_study.robot, planar_result, path, task=planar_study.task)


@pytest.fixture(scope="module")
def html(html_path) -> str:
    return html_path.read_text(encoding="utf-8")


@pytest.fixture()
def run_dir(planar_result, planar_study, tmp_path):
    write_outputs(
        planar_result,
        tmp_path,
        motion=planar_study.motion,
        scenario="planar_square",
        extra={"scenario_file": str(Path(planar_study.scenario.source).resolve())},
    )
    return tmp_path


def test_payload_radius():
    # a 2000 kg/m^3 sphere of radius 0.1 m weighs 4/3 pi 0.1^3 2000 = 8.37758 kg
    assert replay.payload_radius(4.0 / 3.0 * math.pi * 1e-3 * 2000.0) == pytest.approx(0.1)
    assert replay.payload_radius(0.0) == replay.MIN_PAYLOAD_RADIUS == 0.02
    assert replay.payload_radius(1e-3) == 0.02


def test_frame_indices_follow_real_time():
    t = np.arange(6001) * 0.002  # 12 s at 500 Hz
    idx = replay.frame_indices(t, 30.0)
    assert len(idx) == 361  # 0, 1/30, ..., 12 s
    np.testing.assert_allclose(t[idx], np.arange(361) / 30.0, atol=0.001 + 1e-12)
    short = replay.frame_indices(t[:1000], 30.0)  # a run that stopped at 1.998 s
    assert len(short) == 60 and short[-1] <= 999


def test_page_is_self_contained(html_path, html):
    size = html_path.stat().st_size
    assert 0.5e6 < size < 5e6, f"replay.html is {size / 1e6:.1f} MB"
    assert "new MeshCat.Viewer" in html
    assert "viewer.connect(" not in html  # no server needed
    assert not re.search(r"""(src|href)=["']https?://""", html)  # no external resources


def test_page_has_the_robot_paths_and_payload(planar_study, planar_result, html):
    cmds = commands(html)
    objects = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    for run in ("full_load", "no_load"):
        for geom in planar_study.robot.visual_model.geometryObjects:
            assert f"/meshcat/{run}/robot/visuals/{geom.name}" in objects
        for name in ("desired_path", "actual_path", "base_path", "target"):
            assert f"/meshcat/{run}/{name}" in objects
    sphere = objects["/meshcat/full_load/payload"]["object"]["geometries"][0]
    assert sphere["type"] == "SphereGeometry"
    assert sphere["radius"] == pytest.approx(replay.payload_radius(planar_result.dlcc_kg))
    if planar_result.no_load.payload_kg == 0:
        assert "/meshcat/no_load/payload" not in objects


def test_animation_timing_and_keyframes(planar_study, planar_result, html):
    clips = animation_clips(html)
    run = planar_result.full_load
    idx = replay.frame_indices(run.t, replay.DEFAULT_FPS)
    duration = run.t[-1] - run.t[0]
    link = "/meshcat/full_load/robot/visuals/link2_0"
    for path in (link, "/meshcat/full_load/payload", "/meshcat/no_load/robot/visuals/link2_0"):
        clip = clips[path]
        assert clip["fps"] == 30
        keys = track(clip, "position")
        assert len(keys) == len(idx) == math.floor(duration * 30 + 1e-6) + 1
        assert keys[-1]["time"] / clip["fps"] == pytest.approx(duration, abs=1 / 30)
        assert len(track(clip, "quaternion")) == len(keys)
    # the payload rides on the end effector: its keyframes are the recorded ee positions
    payload = np.array([k["value"] for k in track(clips["/meshcat/full_load/payload"], "position")])
    np.testing.assert_allclose(payload, run.ee[idx], atol=1e-9)
    # the links move (the animation is not a still)
    pos = np.array([k["value"] for k in track(clips[link], "position")])
    assert np.ptp(pos[:, 0]) > 1.0


def test_no_load_group_is_offset_side_by_side(html):
    transforms = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in commands(html)
        if c["type"] == "set_transform"
    }
    np.testing.assert_array_equal(transforms["/meshcat/full_load"], np.eye(4))
    shift = transforms["/meshcat/no_load"][:3, 3]
    assert shift[0] == 0 and shift[2] == 0 and shift[1] > 1.0  # clear of the 1 m square


def test_replay_from_dir_writes_the_page(run_dir, capsys):
    assert replay.replay_from_dir(run_dir) == 0
    page = (run_dir / "replay.html").read_text(encoding="utf-8")
    assert len(animation_clips(page)) > 10
    assert "replay.html" in capsys.readouterr().out


def test_cli_replay(run_dir, tmp_path_factory, capsys):
    from dlcc_pin.cli import main

    assert main(["replay", str(run_dir)]) == 0
    assert (run_dir / "replay.html").is_file()
    empty = tmp_path_factory.mktemp("empty")
    assert main(["replay", str(empty)]) == 2
    assert "result.json" in capsys.readouterr().err


def test_replay_dir_errors(run_dir, tmp_path):
    with pytest.raises(replay.ReplayInputError, match="not a folder"):
        replay.load_replay_dir(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DlccError, match=r"no result\.json"):
        replay.load_replay_dir(empty)
    info = json.loads((run_dir / "result.json").read_text())
    info["scenario_file"] = None
    (run_dir / "result.json").write_text(json.dumps(info))
    with pytest.raises(replay.ReplayInputError, match="scenario_file"):
        replay.load_replay_dir(run_dir)
    info["scenario_file"] = str(tmp_path / "gone.toml")
    (run_dir / "result.json").write_text(json.dumps(info))
    with pytest.raises(replay.ReplayInputError, match="does not exist"):
        replay.load_replay_dir(run_dir)


def test_replay_dir_missing_run(run_dir):
    (run_dir / "no_load.npz").unlink()
    with pytest.raises(replay.ReplayInputError, match=r"no_load\.npz"):
        replay.load_replay_dir(run_dir)


def test_skeleton_for_heavy_meshes(planar_study, planar_result):
    vis = replay.static_visualizer()
    scene = replay.build_replay_scene(
        vis, planar_study.robot, planar_result, no_load_style="skeleton", fps=5
    )
    assert scene.no_load_style == "skeleton"
    objects = {c["path"] for c in commands(vis.static_html()) if c["type"] == "set_object"}
    assert "/meshcat/no_load/robot/visuals/joint_3" in objects  # a ball per joint
    assert not any(p.startswith("/meshcat/no_load/robot/visuals/link1_0") for p in objects)
    assert scene.frames == 61


# --- the live server ------------------------------------------------------------------------------


def listening(port: int) -> set[str]:
    """Local addresses listening on TCP ``port`` ("127.0.0.1", "0.0.0.0", "::"...), from /proc."""
    found = set()
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if state != "0A" or int(p, 16) != port:
                continue
            raw = bytes.fromhex(addr)
            if v6:
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                found.add(socket.inet_ntop(socket.AF_INET6, words))
            else:
                found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


needs_proc = pytest.mark.skipif(
    not Path("/proc/net/tcp").exists(), reason="needs /proc/net/tcp (Linux)"
)


@needs_proc
def test_live_server_binds_localhost(planar_study, planar_result):
    server = replay.serve_replay(planar_study.robot, planar_result, fps=10)
    try:
        assert server.host == "127.0.0.1"
        assert server.web_url == f"http://127.0.0.1:{server.port}/static/"
        assert listening(server.port) == {"127.0.0.1"}
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        assert listening(zmq_port) == {"127.0.0.1"}
        with urllib.request.urlopen(server.web_url, timeout=10) as page:
            assert page.status == 200 and b"MeshCat" in page.read()
        scene = server.visualizer.static_html()  # the server's own copy of the scene
        assert len(animation_clips(scene)) > 10
        ids = {u for c in commands(scene) for u in _uuids(c)}  # the ZeroMQ window's ids too
        assert ids and {uuid.UUID(u).version for u in ids} == {5}
    finally:
        server.close()
    assert server.closed
    assert listening(server.port) == set()


@needs_proc
def test_replay_from_dir_serves_for_seconds(run_dir):
    port = free_port()
    result: dict = {}
    thread = threading.Thread(
        target=lambda: result.setdefault(
            "rc", replay.replay_from_dir(run_dir, serve=True, port=port, seconds=2.0)
        ),
        daemon=True,
    )
    start = time.monotonic()
    thread.start()
    seen: set[str] = set()
    while thread.is_alive() and time.monotonic() - start < 60:
        seen |= listening(port)
        time.sleep(0.1)
    thread.join(timeout=60)
    assert not thread.is_alive(), "replay_from_dir(serve=True, seconds=2) did not return"
    assert result.get("rc") == 0
    assert seen == {"127.0.0.1"}
    assert listening(port) == set()


def test_recorded_run_reads_every_array_of_the_simulation_result(planar_result, tmp_path):
    """The run reader's field list is SimulationResult's own: every array field round-trips."""
    import dataclasses

    from dlcc_pin.report import save_run
    from dlcc_pin.simulate import SimulationResult

    run = planar_result.full_load
    names = replay.run_array_names()
    arrays = [f.name for f in dataclasses.fields(SimulationResult) if f.type == "np.ndarray"]
    assert names == tuple(arrays) and {"t", "q", "ee", "tau"} <= set(names)
    back = replay.RecordedRun.from_npz(save_run(run, tmp_path / "run.npz"))
    for name in names:
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name), err_msg=name)
    assert back.payload_kg == run.payload_kg and back.joint_names == run.joint_names
    stored = replay.run._stored_fields()  # the optional arrays and name lists, defaults included
    assert {"coordinate_names", "joint_names"} <= set(stored.name_lists)
    for name in (*stored.optional_arrays, *stored.name_lists):
        mine, theirs = getattr(back, name), getattr(run, name)
        if isinstance(theirs, np.ndarray):
            np.testing.assert_array_equal(mine, theirs, err_msg=name)
        else:
            assert mine == theirs, name
    with pytest.raises(AttributeError, match="no field"):
        back.not_a_field  # noqa: B018


def _uuids(x) -> list[str]:
    if isinstance(x, dict):
        return [v for k, v in x.items() if k == "uuid"] + [u for v in x.values() for u in _uuids(v)]
    if isinstance(x, list):
        return [u for v in x for u in _uuids(v)]
    return []


def test_page_is_byte_identical_and_ids_come_from_the_content(planar_study, planar_result):
    """Two builds of the same replay give the same bytes; every id is a name-based uuid5 (meshcat's
    own are time-based uuid1s holding the clock and the MAC address)."""
    meshcat = replay.commands.meshcat_module()
    assert uuid.UUID(meshcat.geometry.Box([1, 1, 1]).uuid).version == 1  # what is replaced
    a = replay.replay_html(planar_study.robot, planar_result, fps=5)
    b = replay.replay_html(planar_study.robot, planar_result, fps=5)
    assert a == b
    ids = [u for c in commands(a) for u in _uuids(c)]
    assert len(ids) > 10 and {uuid.UUID(u).version for u in ids} == {5}
    assert len(set(ids)) == len(ids)  # still unique
    node = f"{uuid.getnode():012x}"
    assert not any(u.replace("-", "").endswith(node) for u in ids)


def test_names_with_markup_stay_out_of_the_html(tmp_path):
    """Link, joint and frame names holding </script>, <b>, quotes and <img onerror> reach the page
    only inside the base64 drawing commands, with their markup percent-encoded."""
    page = replay.replay_html(inputs.hostile_robot(tmp_path), inputs.turning_result(), fps=5)
    empty = replay.static_visualizer().static_html()  # meshcat's own script holds some of them
    for text in (*inputs.MARKUP, "<script", "window.pwned"):
        assert page.count(text) == empty.count(text), text
    paths = [c.get("path", "") for c in commands(page)]
    paths += [
        a["path"] for c in commands(page) if c["type"] == "set_animation" for a in c["animations"]
    ]
    visual = "/meshcat/full_load/robot/visuals/arm%3C/script%3E%3Cb%3E%22%27%26_0"
    assert visual in paths
    assert not any(set(p.replace("<object>", "")) & set("<>\"'&") for p in paths)


@pytest.mark.parametrize(
    "flags",
    [
        ["--seconds", "nan"],
        ["--seconds", "inf"],
        ["--seconds", "-1"],
        ["--port", "0"],
        ["--port", "65536"],
        ["--port", "-5"],
        ["--host", "999.1.1.1"],  # not an address: meshcat's server tried port after port
        ["--host", "192.0.2.1"],  # TEST-NET-1: no interface of this machine
    ],
)
def test_cli_serve_options_are_checked(flags, tmp_path, capsys):
    """Refused before the folder is read (tmp_path is empty) or a server starts: one error line."""
    from dlcc_pin.cli import main

    assert main(["replay", str(tmp_path), "--serve", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {flags[0]}: "), err


def _children(pid: int) -> list:
    psutil = pytest.importorskip("psutil")
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


@needs_proc
@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM", "SIGHUP", "SIGKILL", "exit"])
def test_cli_serve_stops_its_server_process(run_dir, stop):
    """`dlcc replay --serve` in a subprocess: once it serves, stop it (a signal, or the end of
    --seconds); its meshcat server process must be gone within 10 s (when the parent dies of
    SIGKILL or SIGHUP the server notices within 0.5 s), its temporary log file removed and the
    port closed."""
    psutil = pytest.importorskip("psutil")
    port = free_port()
    cmd = [sys.executable, "-m", "dlcc_pin.cli", "replay", str(run_dir), "--serve"]
    cmd += ["--port", str(port)] + (["--seconds", "1"] if stop == "exit" else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        children: list = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            children = _children(proc.pid) or children
            if any("meshcat replay at" in line for line in lines):
                break
            time.sleep(0.05)
        assert children and lines, f"never served: {lines}, {proc.stderr.read()}"
        cmdline = children[0].cmdline()  # bridge ... --log FILE: its temporary output file
        log = Path(cmdline[cmdline.index("--log") + 1])
        if stop != "exit":
            assert listening(port) == {"127.0.0.1"}
            proc.send_signal(getattr(signal, stop))
        proc.wait(timeout=30)
        _gone, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, f"left running after {stop}: {alive}"
        assert not log.exists(), f"{log} left behind after {stop}"
        assert listening(port) == set()
        err = proc.stderr.read()
        assert "Traceback" not in err
        killed = stop in ("SIGKILL", "SIGHUP")  # not handled: the server notices its parent left
        assert proc.returncode == (-getattr(signal, stop) if killed else 0), err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        for child in _children(proc.pid):
            child.kill()


def _resave(path: Path, **changes) -> None:
    """Rewrite a run file with some arrays changed (None: removed)."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez_compressed(path, **{k: v for k, v in arrays.items() if v is not None})


def _write(path: Path, data: bytes) -> None:
    path.write_bytes(data)


def _npy_bytes(a: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, a, allow_pickle=False)
    return buffer.getvalue()


def _nan_q(d: Path) -> None:
    with np.load(d / "full_load.npz") as z:
        q = z["q"].copy()
    q[7, 1] = np.nan
    _resave(d / "full_load.npz", q=q)


def _few_times(d: Path) -> None:
    with np.load(d / "no_load.npz") as z:
        t = z["t"][:3]
    _resave(d / "no_load.npz", t=t)


def _json(d: Path, **changes) -> None:
    info = json.loads((d / "result.json").read_text())
    info.update(changes)
    (d / "result.json").write_text(json.dumps(info))


DAMAGED = {
    "result.json a list": (lambda d: _write(d / "result.json", b"[1, 2]"), "a JSON object"),
    "result.json not JSON": (lambda d: _write(d / "result.json", b"{oops"), "as JSON"),
    "result.json binary": (lambda d: _write(d / "result.json", b"\xff\xfe\x00"), "as JSON"),
    "scenario_file a number": (lambda d: _json(d, scenario_file=3), "scenario_file"),
    "dlcc_kg a string": (lambda d: _json(d, dlcc_kg="heavy"), "dlcc_kg"),
    "limiting a list": (lambda d: _json(d, limiting=[1]), "limiting"),
    "empty npz": (lambda d: _write(d / "full_load.npz", b""), "cannot read the run file"),
    "truncated npz": (
        lambda d: _write(d / "no_load.npz", (d / "no_load.npz").read_bytes()[:5000]),
        "cannot read the run file",
    ),
    "npz of text": (lambda d: _write(d / "full_load.npz", b"not a zip" * 50), "cannot read"),
    "npy, not npz": (
        lambda d: _write(d / "full_load.npz", _npy_bytes(np.zeros(3))),
        "a single .npy array, not an .npz archive",
    ),
    "3 times, thousands of configurations": (_few_times, "but t has 3 time samples"),
    "NaN configuration": (_nan_q, "q: not finite at 1 sample(s), the first at t = "),
    "payload NaN": (lambda d: _resave(d / "full_load.npz", payload_kg=np.nan), "payload_kg"),
    "t going back": (
        lambda d: _resave(d / "full_load.npz", t=np.load(d / "full_load.npz")["t"][::-1]),
        "goes back in time",
    ),
    "a run lacks q": (lambda d: _resave(d / "no_load.npz", q=None), "lacks q"),
    "runs of another run": (lambda d: _json(d, run_id="someone-else"), "mixes two runs"),
    "no full_load.npz": (lambda d: (d / "full_load.npz").unlink(), "no full_load.npz"),
    "no result.json": (lambda d: (d / "result.json").unlink(), "no result.json"),
}


@pytest.mark.parametrize("damage", list(DAMAGED))
def test_damaged_run_folder_is_one_error_line(run_dir, damage, capsys):
    """`dlcc replay` on a damaged folder: exit 2, one `error:` line naming what is wrong, no
    traceback, no page written."""
    from dlcc_pin.cli import main

    hurt, expected = DAMAGED[damage]
    hurt(run_dir)
    assert main(["replay", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert expected in err[0] and "Traceback" not in err[0]
    assert not (run_dir / "replay.html").exists()


def _objects(page: str) -> dict[str, dict]:
    return {c["path"]: c for c in commands(page) if c["type"] == "set_object"}


def test_missing_mesh_file_is_drawn_as_stand_in(tmp_path):
    """A visual whose mesh file is gone: one warning, the skeleton pieces of its joint instead."""
    import warnings

    from dlcc_pin.errors import MissingMeshWarning

    robot = inputs.hostile_robot(tmp_path)
    robot.visual_model.geometryObjects[0].meshPath = str(tmp_path / "gone" / "arm.stl")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        page = replay.replay_html(robot, inputs.turning_result(), fps=5, no_load_style="robot")
    missing = [w for w in caught if issubclass(w.category, MissingMeshWarning)]
    assert len(missing) == 1 and "arm.stl" in str(missing[0].message)
    objects = _objects(page)
    for run in ("full_load", "no_load"):
        visuals = f"/meshcat/{run}/robot/visuals/"
        drawn = {p[len(visuals) :] for p in objects if p.startswith(visuals)}
        assert drawn == {"stand_in/joint_1", "stand_in/link_ee"}, drawn  # ball, and the arm
    visuals = "/meshcat/full_load/robot/visuals/stand_in/"
    ball = objects[visuals + "joint_1"]["object"]["geometries"][0]
    assert ball["type"] == "SphereGeometry" and ball["radius"] == pytest.approx(0.02)
    arm = objects[visuals + "link_ee"]["object"]["geometries"][0]
    assert arm["type"] == "CylinderGeometry" and arm["height"] == pytest.approx(0.5)  # to the tip


def test_mesh_the_loader_did_not_find_is_drawn_as_stand_in(tmp_path):
    """A URDF whose visual mesh does not exist loads with one warning (the loader's) and replays
    with a stand-in on that link's joint, without a second warning."""
    import warnings

    from dlcc_pin.errors import MissingMeshWarning
    from dlcc_pin.robot import load_robot

    with pytest.warns(MissingMeshWarning):
        robot = load_robot(
            inputs.hostile_urdf(tmp_path, mesh="meshes/gone.stl"), base="fixed", ee_frame=inputs.TIP
        )
    assert len(robot.missing_visuals) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", MissingMeshWarning)
        page = replay.replay_html(robot, inputs.turning_result(), fps=5)
    assert "/meshcat/full_load/robot/visuals/stand_in/joint_1" in _objects(page)


def test_page_embeds_only_textures_inside_the_mesh_folder(tmp_path):
    """A Collada mesh naming textures outside its folder (../.., an absolute path, a URL): only its
    own texture is embedded; the others are empty (nothing fetched), with one warning."""
    import warnings

    from dlcc_pin.errors import UrdfWarning
    from dlcc_pin.robot import load_robot

    robot = load_robot(inputs.textured_robot_folder(tmp_path), base="fixed", ee_frame=inputs.TIP)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        page = replay.replay_html(robot, inputs.turning_result(), fps=5, no_load_style="robot")
    left_out = [w for w in caught if issubclass(w.category, UrdfWarning)]
    assert len(left_out) == 1 and "secret.png" in str(left_out[0].message)
    dae = [c["object"]["object"] for c in commands(page) if c["type"] == "set_object"]
    dae = [o for o in dae if o.get("format") == "dae"]
    assert len(dae) == 2  # both runs
    own = "data:image/png;base64," + base64.b64encode(b"OWN-PIXELS").decode()
    for obj in dae:
        assert obj["resources"]["tex.png"] == own
        others = {k: v for k, v in obj["resources"].items() if k != "tex.png"}
        assert len(others) == 3 and set(others.values()) == {""}
    secret = base64.b64encode(b"SECRET-PIXELS").decode()
    assert not any(secret in str(c) or "SECRET-PIXELS" in str(c) for c in commands(page))


def test_scene_refuses_a_run_it_cannot_draw(tmp_path):
    """A run given in memory (not read from a folder) is checked too: NaN configurations, or
    positions with fewer samples than times, are one ReplayInputError naming the run."""
    robot = inputs.hostile_robot(tmp_path)
    result = inputs.turning_result()
    result.no_load.arrays["q"][4, 0] = np.nan  # both runs share their arrays here
    with pytest.raises(replay.ReplayInputError, match=r"full_load: q: not finite .* t = 0\.1333 s"):
        replay.replay_html(robot, result, fps=5)
    result.no_load.arrays["q"] = np.zeros((3, 1))
    with pytest.raises(replay.ReplayInputError, match=r"q: 3 samples .* but t has 31"):
        replay.replay_html(robot, result, fps=5)


def _rotations(rng, n: int) -> np.ndarray:
    """Random 4x4 transforms: proper rotations (random unit quaternions), the edge cases of the
    quaternion extraction (identity, half turns about each axis and a diagonal, signs of w), and
    rotations with a mesh scale on their columns (as Pinocchio's viewer sends them)."""
    import pinocchio as pin

    quats = rng.normal(size=(n, 4))
    mats = [pin.Quaternion(*(q / np.linalg.norm(q))).toRotationMatrix() for q in quats]
    mats += [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    mats += [np.diag([-1.0, -1.0, 1.0]), pin.exp3(np.pi * np.ones(3) / np.sqrt(3.0))]
    mats += [m @ np.diag(rng.uniform(0.1, 3.0, 3)) for m in mats[:10]]
    out = np.tile(np.eye(4), (len(mats), 1, 1))
    out[:, :3, :3] = mats
    out[:, :3, 3] = rng.normal(size=(len(mats), 3))
    return out


def test_batched_quaternions_are_meshcats_own_bits():
    """scene._js_quaternions equals meshcat's animation.js_quaternion (its quaternion_from_matrix)
    bit for bit, matrix by matrix."""
    from dlcc_pin.replay import scene

    meshcat = replay.commands.meshcat_module()
    mats = _rotations(np.random.default_rng(11), 300)
    ours = scene._js_quaternions(mats)
    theirs = np.array([meshcat.animation.js_quaternion(m) for m in mats])
    assert ours.shape == (len(mats), 4)
    assert ours.tobytes() == theirs.tobytes()
    assert np.all(ours[:, 3] >= 0.0)


def test_recorded_keyframes_are_meshcats_own_animation(planar_study, planar_result):
    """The keyframes recorded by the stand-in for Animation.at_frame and written in one batch give
    the animation meshcat's own at_frame gives (same clips, tracks, keys; same packed bytes), for
    the full-load run of the planar case (robot, payload and target)."""
    from dlcc_pin.replay import scene

    meshcat = replay.commands.meshcat_module()
    robot, run = planar_study.robot, planar_result.full_load
    geom, _, _ = scene._geometries(robot, "robot")
    track = scene._RunTrack("full_load", run, robot, geom, None, {})
    vis = replay.static_visualizer()
    track.viz.initViewer(viewer=vis)
    track.viz.loadViewerModel(rootNodeName="full_load/robot")
    idx = scene.frame_indices(run.t, 30.0)
    theirs = meshcat.animation.Animation(default_framerate=30.0)
    for f, i in enumerate(idx):
        with theirs.at_frame(vis, f) as frame:
            track.show(frame, i)
    ours = meshcat.animation.Animation(default_framerate=30.0)
    keys: list = []
    for f, i in enumerate(idx):
        track.show(scene._KeyframeRecorder(vis.path, f, keys), i)
    scene._write_keyframes(ours, keys)
    assert len(keys) == len(idx) * (len(geom.geometryObjects) + 2)  # + payload and target
    assert [p.lower() for p in ours.clips] == [p.lower() for p in theirs.clips]
    assert umsgpack.packb(ours.lower()) == umsgpack.packb(theirs.lower())


def test_pack_writes_umsgpacks_bytes():
    """commands.pack (compiled msgpack) gives umsgpack's bytes (meshcat's packer) for every kind of
    value a command holds: nested maps and lists, strings and ints of every length class, floats
    (float64, numpy's too), bools, None, bytes and meshcat's Ext arrays."""
    meshcat = replay.commands.meshcat_module()
    rng = np.random.default_rng(3)
    points = meshcat.geometry.PointsGeometry(rng.normal(size=(3, 40)).astype(np.float32))
    data = {
        "type": "set_object",
        "path": "/meshcat/a/b",
        "object": points.lower(None),
        "ints": [0, 1, 127, 128, 255, 256, 65535, 65536, 2**32, -1, -32, -33, -129, -(2**31) - 1],
        "floats": [0.0, -0.0, 1.5, float("inf"), *rng.normal(size=5), np.float64(2.5)],
        "strings": ["", "x" * 31, "y" * 32, "z" * 255, "w" * 256, "é<>" * 30_000],
        "flags": [True, False, None],
        "blob": bytes(range(256)) * 300,
        "tuple": (1, 2.0, "3"),
    }
    assert replay.commands.pack(data) == umsgpack.packb(data)
    with pytest.raises(ReplayInputError, match="cannot pack a object"):
        replay.commands.pack({"x": object()})


def test_replay_does_not_import_trimesh():
    """Pinocchio's MeshcatVisualizer is imported without the trimesh import of its Viser viewer
    (~0.75 s) when viser is not installed; trimesh itself still imports afterwards."""
    code = (
        "import importlib.util, sys\n"
        "from dlcc_pin.replay.shapes import _pinocchio_meshcat\n"
        "viz, dae = _pinocchio_meshcat()\n"
        "assert viz.__name__ == 'MeshcatVisualizer' and dae.__name__ == 'DaeMeshGeometry'\n"
        "if importlib.util.find_spec('viser') is None:\n"
        "    assert 'trimesh' not in sys.modules, 'trimesh imported'\n"
        "import trimesh\n"
        "assert trimesh.__version__\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
