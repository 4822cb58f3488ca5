"""Meshcat replay of a DLCC result: the robot, its payload and its paths, played in time.

The scene (Meshcat paths under ``/meshcat``), for each of the two runs of a search, the
full-load run (payload = DLCC) and the no-load run (payload = ``m_min``):

* ``<run>/robot``: the robot's visual model (Pinocchio ``MeshcatVisualizer``) moving along the run;
* ``<run>/payload``: the payload, a sphere of density :data:`PAYLOAD_DENSITY` whose radius
  ``r = (3 m / (4 pi rho))^(1/3)`` [m] (at least :data:`MIN_PAYLOAD_RADIUS`) grows with its mass,
  centred on the end-effector frame (none when the payload is 0 kg);
* ``<run>/desired_path`` (green line), ``<run>/actual_path`` (orange line): the end-effector's
  desired and actual paths, and ``<run>/target``, a small green marker at the desired point;
* ``<run>/base_path`` (blue line, on the floor): the path of the base joint's origin, when the
  first joint of the model is a planar or prismatic base (a rail).

The no-load group is shifted sideways by ``no_load_offset`` [m] (default: along +y, the width of
the full-load scene plus 0.5 m), so both robots are seen side by side and move in sync; either
group can be hidden in the viewer's scene tree (Open Controls -> Scene -> meshcat ->
full_load / no_load). A robot whose visual meshes weigh more than :data:`MESH_BUDGET_BYTES`
draws the no-load copy as a light skeleton (a cylinder per link, a ball per joint) rather than a
second copy of its meshes, to keep the page small.

Timing: one keyframe every ``1 / fps`` s of simulated time (the nearest recorded sample), in a
``meshcat.animation.Animation`` clip at ``fps`` frames per second, so the replay runs in real
time (a 12 s run plays for 12 s). Pinocchio's ``MeshcatVisualizer`` has no animation of its own;
keyframes are recorded by pointing the visualiser's ``viewer`` at ``Animation.at_frame(...)``
while calling ``display(q)``, and the animation is sent once.

Two ways out:

* :func:`write_replay_html`: a self-contained HTML page (``Visualizer.static_html()``) that opens
  from disk, without any server. The scene is recorded by an in-memory window that keeps the
  scene tree the way meshcat's server does, so writing the page opens no socket.
* :func:`serve_replay`: a live meshcat server. Meshcat's own server listens on all interfaces;
  this one runs meshcat's ``ZMQWebSocketBridge`` with its web server bound to ``host``
  (127.0.0.1 by default) and its ZeroMQ control socket on 127.0.0.1 only.

:func:`replay_from_dir` rebuilds the robot from a ``dlcc run`` output folder (``result.json``'s
``scenario_file``) and the runs from its ``.npz`` files, without rerunning the search.
"""

from __future__ import annotations

import atexit
import base64
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
import pinocchio as pin

from .errors import DlccError, MissingExtraError, ReplayInputError, ReplayServerError

PAYLOAD_DENSITY = 2000.0
"""Density of the payload sphere drawn in the replay [kg/m^3]."""
MIN_PAYLOAD_RADIUS = 0.02
"""Smallest radius of the payload sphere [m]."""
DEFAULT_FPS = 30.0
"""Keyframes per second of simulated time."""
MESH_BUDGET_BYTES = 2_000_000
"""Above this much visual mesh data, the no-load robot is drawn as a skeleton [bytes]."""
MAX_PATH_POINTS = 1500
"""Paths are drawn with at most this many points."""

_COLORS = {
    "desired": 0x2CA02C,
    "actual": 0xFF7F0E,
    "base": 0x1F77B4,
    "payload": 0xD4A017,
    "target": 0x2CA02C,
}
_SKELETON_RGBA = np.array([0.55, 0.6, 0.7, 1.0])
_CAMERA_DIRECTION = np.array([0.35, -1.0, 0.85])
_CAMERA_FOV_DEG = 75.0  # meshcat's default PerspectiveCamera
_RUNS = ("full_load", "no_load")


def _meshcat():
    """Import meshcat (a dependency of dlcc_pin; a clear error if it is missing)."""
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated ioloop module
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.animation
            import meshcat.geometry
            import meshcat.transformations
    except ImportError as exc:  # pragma: no cover - meshcat is a declared dependency
        raise MissingExtraError(f"the replay needs meshcat: pip install meshcat ({exc})") from exc
    return meshcat


def payload_radius(
    mass_kg: float, density: float = PAYLOAD_DENSITY, min_radius: float = MIN_PAYLOAD_RADIUS
) -> float:
    """Radius [m] of a sphere of ``mass_kg`` [kg] and ``density`` [kg/m^3], at least
    ``min_radius`` [m]: ``max(min_radius, (3 m / (4 pi rho))^(1/3))``."""
    mass = max(float(mass_kg), 0.0)
    return max(float(min_radius), (3.0 * mass / (4.0 * math.pi * float(density))) ** (1.0 / 3.0))


def frame_indices(t: np.ndarray, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Indices of the recorded samples nearest to the keyframe times ``t[0] + k / fps`` [s].

    Keyframe ``k`` (``k = 0 .. floor((t[-1] - t[0]) fps)``) shows sample ``indices[k]``; played
    at ``fps`` keyframes per second the replay runs in real time.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ReplayInputError(f"run times: expected a non-empty 1-D array, found shape {t.shape}")
    if not fps > 0:
        raise ReplayInputError(f"fps must be > 0, got {fps}")
    if t.size == 1:
        return np.zeros(1, dtype=int)
    n = math.floor((t[-1] - t[0]) * fps + 1e-6) + 1
    times = t[0] + np.arange(n) / fps
    j = np.clip(np.searchsorted(t, times), 1, t.size - 1)
    return np.where(times - t[j - 1] <= t[j] - times, j - 1, j)


# --- runs read back from disk ------------------------------------------------------------------


@dataclass(frozen=True)
class RecordedRun:
    """A run read back from a ``.npz`` file of ``dlcc run`` (see :mod:`dlcc_pin.report`).

    It has the fields of :class:`~dlcc_pin.simulate.SimulationResult` that the replay and the
    plots read: times [s], coordinates [m, rad] and rates, torques and the motor envelope [N m],
    end-effector positions [m], tracking error [m], payload [kg], tolerance [m].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_des: np.ndarray
    v_des: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    ee: np.ndarray
    ee_des: np.ndarray
    tracking_error: np.ndarray
    payload_kg: float
    tolerance_m: float
    coordinate_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    violation: Any = None

    @property
    def feasible(self) -> bool:
        return self.violation is None

    @property
    def max_tracking_error(self) -> float:
        return float(np.max(self.tracking_error))

    @classmethod
    def from_npz(cls, path: str | Path, violation: Any = None) -> RecordedRun:
        """Read a run written by :func:`dlcc_pin.report.save_run`."""
        path = Path(path)
        try:
            with np.load(path) as d:
                arrays = {k: np.array(d[k]) for k in d.files}
        except (OSError, ValueError) as exc:
            raise ReplayInputError(f"cannot read run file {path}: {exc}", path) from exc
        names = ("t q v q_des v_des tau tau_cmd tau_min tau_max ee ee_des tracking_error").split()
        missing = [k for k in (*names, "payload_kg") if k not in arrays]
        if missing:
            raise ReplayInputError(
                f"run file {path} lacks {', '.join(missing)}: not written by `dlcc run`?", path
            )
        return cls(
            **{k: arrays[k] for k in names},
            payload_kg=float(arrays["payload_kg"]),
            tolerance_m=float(arrays.get("tolerance_m", np.nan)),
            coordinate_names=tuple(str(s) for s in arrays.get("coordinate_names", ())),
            joint_names=tuple(str(s) for s in arrays.get("joint_names", ())),
            violation=violation,
        )


@dataclass(frozen=True)
class RecordedResult:
    """A DLCC result read back from a ``dlcc run`` folder: the runs and ``result.json``.

    Attributes:
        full_load, no_load: the runs at the DLCC and at ``m_min``.
        limiting_run: the first infeasible run (stopped at its violation), if saved.
        dlcc_kg: the DLCC [kg].
        info: the content of ``result.json``.
    """

    full_load: RecordedRun
    no_load: RecordedRun
    limiting_run: RecordedRun | None
    dlcc_kg: float
    info: dict

    @property
    def tracking_tolerance_m(self) -> float:
        return float(self.info.get("tracking_tolerance_m") or self.full_load.tolerance_m)


def _violation_from_dict(d: dict | None):
    if not d:
        return None
    from .simulate import Violation

    return Violation(
        str(d.get("constraint")),
        float(d.get("time_s", math.nan)),
        float(d.get("value", math.nan)),
        float(d.get("limit", math.nan)),
        d.get("joint"),
    )


def load_replay_dir(directory: str | Path):
    """Rebuild ``(robot, RecordedResult)`` from a ``dlcc run`` output folder.

    The robot comes from ``result.json``'s ``scenario_file`` (``load_scenario`` +
    ``load_robot``, with visuals); the runs from ``full_load.npz``, ``no_load.npz`` (and
    ``limiting_run.npz``). Nothing is simulated again.

    Raises:
        ReplayInputError: the folder, ``result.json``, the scenario file or a run file is missing
            or does not match the robot.
    """
    from .robot import load_robot
    from .scenario import load_scenario

    d = Path(directory)
    if not d.is_dir():
        raise ReplayInputError(f"{d} is not a folder (give the output folder of `dlcc run`)", d)
    rj = d / "result.json"
    if not rj.is_file():
        raise ReplayInputError(f"{d} has no result.json: is it an output folder of `dlcc run`?", rj)
    try:
        info = json.loads(rj.read_text())
    except (OSError, ValueError) as exc:
        raise ReplayInputError(f"cannot read {rj}: {exc}", rj) from exc
    sc_file = info.get("scenario_file")
    if not sc_file:
        raise ReplayInputError(f"{rj} names no scenario_file, so the robot cannot be rebuilt", rj)
    if not Path(sc_file).is_file():
        raise ReplayInputError(
            f"{rj} names the scenario file {sc_file}, which does not exist (moved?)", sc_file
        )
    for name in _RUNS:
        if not (d / f"{name}.npz").is_file():
            raise ReplayInputError(f"{d} has no {name}.npz (written by `dlcc run`)", d / name)
    sc = load_scenario(sc_file)
    robot = load_robot(
        sc.robot,
        base=sc.base,
        axis=sc.axis,
        ee_frame=sc.ee_frame,
        locked_joints=sc.locked_joints or None,
    )
    full = RecordedRun.from_npz(d / "full_load.npz")
    no = RecordedRun.from_npz(d / "no_load.npz")
    lim_path = d / "limiting_run.npz"
    lim = (
        RecordedRun.from_npz(lim_path, violation=_violation_from_dict(info.get("limiting")))
        if lim_path.is_file()
        else None
    )
    for name, run in (("full_load", full), ("no_load", no), ("limiting_run", lim)):
        if run is not None and run.q.shape[1:] != (robot.n,):
            raise ReplayInputError(
                f"{name}.npz holds {run.q.shape[1:]} coordinates per sample but the robot of "
                f"{sc_file} has {robot.n} ({', '.join(robot.coordinate_names)}): the scenario "
                "changed since the run",
                d / f"{name}.npz",
            )
    dlcc = info.get("dlcc_kg")
    return robot, RecordedResult(
        full, no, lim, float(dlcc if dlcc is not None else full.payload_kg), info
    )


# --- an in-memory meshcat window (static HTML without a server) ----------------------------------


def _command_js(packed: bytes) -> str:
    """One drawing command of a static page (as meshcat's server writes it)."""
    return (
        '\nfetch("data:application/octet-binary;base64,{}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    ).format(base64.b64encode(packed).decode("ascii"))


class _SceneRecorder:
    """A meshcat ``ViewerWindow`` stand-in that keeps the scene tree in memory.

    ``send`` stores every command the way meshcat's ZeroMQ server does; ``get_scene`` returns the
    self-contained page the server's ``get_scene`` would (the animation is written last, after the
    objects it moves). No process, no socket.
    """

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self._new_tree = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in str(data.get("path", "")).split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
                self.animation = None
        else:  # pragma: no cover - meshcat sends no other command here
            raise DlccError(f"unsupported meshcat command {kind!r} in a static scene")

    def get_scene(self) -> str:
        import meshcat
        from meshcat.servers.tree import walk

        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(_command_js(node.object))
            commands.extend(_command_js(p) for p in node.properties)
            if node.transform is not None:
                commands.append(_command_js(node.transform))
        if self.animation is not None:
            commands.append(_command_js(self.animation))
        viewer_root = Path(meshcat.__file__).parent / "viewer" / "dist"  # as meshcat's server
        mainjs = (viewer_root / "main.min.js").read_text(encoding="utf-8")
        return _STATIC_PAGE.format(mainminjs=mainjs, commands="".join(commands))

    def get_image(self):
        raise DlccError("a static meshcat scene cannot capture images; use a browser")


_STATIC_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


def static_visualizer():
    """A ``meshcat.Visualizer`` whose scene stays in memory (no server): build a scene in it, then
    call its ``static_html()`` for a self-contained page."""
    meshcat = _meshcat()
    return meshcat.Visualizer(window=_SceneRecorder())


# --- the scene ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReplayScene:
    """What :func:`build_replay_scene` put into a viewer.

    Attributes:
        animation: the ``meshcat.animation.Animation`` sent to the viewer.
        fps: keyframes per second [1/s].
        frames: number of keyframes of the longest run.
        duration_s: length of the replay [s] (= longest run).
        groups: scene path of each run's group (``{"full_load": "full_load", ...}``).
        robot_nodes: scene paths of the robots' geometry (to hide or delete them).
        no_load_offset: shift of the no-load group [m], (3,).
        no_load_style: ``"robot"`` (its visual model) or ``"skeleton"``.
        payload_radius_m: radius of the full-load payload sphere [m].
        floor_z: height of the floor (grid and base path) [m].
        scene_shift: translation of the whole scene (``/meshcat``) that puts its centre at the
            origin, where meshcat's orbit controls look [m], (3,).
    """

    animation: Any
    fps: float
    frames: int
    duration_s: float
    groups: dict
    robot_nodes: tuple[str, ...]
    no_load_offset: np.ndarray
    no_load_style: str
    payload_radius_m: float
    floor_z: float
    scene_shift: np.ndarray


def skeleton_model(model: pin.Model, frame_id: int | None = None, radius: float = 0.02):
    """A light visual model of ``model``: a ball at each joint and a cylinder from each joint to
    its children (and to frame ``frame_id``, e.g. the end effector); ``radius`` [m]."""
    import coal

    gm = pin.GeometryModel()

    def segment(name: str, joint: int, a: np.ndarray, b: np.ndarray) -> None:
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            return
        rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length)
        placement = pin.SE3(rot.toRotationMatrix(), 0.5 * (a + b))
        obj = pin.GeometryObject(name, joint, placement, coal.Cylinder(0.6 * radius, length))
        obj.meshColor = _SKELETON_RGBA
        gm.addGeometryObject(obj)

    for j in range(1, model.njoints):
        ball = pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(radius))
        ball.meshColor = _SKELETON_RGBA
        gm.addGeometryObject(ball)
        parent = model.parents[j]
        if parent > 0:
            segment(f"link_{parent}_{j}", parent, np.zeros(3), model.jointPlacements[j].translation)
    if frame_id is not None:
        frame = model.frames[frame_id]
        segment("link_ee", frame.parentJoint, np.zeros(3), frame.placement.translation)
    return gm


def _mesh_bytes(visual_model) -> int:
    """Size of the mesh files a visual model would put in a page [bytes]."""
    if visual_model is None:
        return 0
    files = {g.meshPath for g in visual_model.geometryObjects if g.meshPath}
    return sum(os.path.getsize(f) for f in files if os.path.isfile(f))


def _moving_base(model: pin.Model) -> bool:
    """True when the first joint is a planar base or a prismatic rail."""
    if model.njoints < 2:
        return False
    short = model.joints[1].shortname()
    return short == "JointModelPlanar" or "Prismatic" in short or short[-2:] in ("PX", "PY", "PZ")


def _geometry_corners(model, data, geom_model, q_pin: np.ndarray) -> np.ndarray:
    """World corners of the local bounding boxes of every geometry at ``q_pin``, (8 k, 3) [m]."""
    gdata = geom_model.createData()
    pin.forwardKinematics(model, data, q_pin)
    pin.updateGeometryPlacements(model, data, geom_model, gdata)
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)], dtype=float)
    for k, obj in enumerate(geom_model.geometryObjects):
        try:
            geom = obj.geometry
            geom.computeLocalAABB()
            lo = np.array(geom.aabb_local.min_, dtype=float)
            hi = np.array(geom.aabb_local.max_, dtype=float)
        except Exception:  # geometry without a bounding box: its origin only
            lo = hi = np.zeros(3)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            lo = hi = np.zeros(3)
        local = lo + signs * (hi - lo)
        M = gdata.oMg[k]
        corners.append(local @ M.rotation.T + M.translation)
    return np.concatenate(corners) if corners else np.zeros((0, 3))


def _decimate(points: np.ndarray, n_max: int = MAX_PATH_POINTS) -> np.ndarray:
    step = max(1, math.ceil(len(points) / n_max))
    out = points[::step]
    if len(points) and (len(points) - 1) % step:
        out = np.vstack([out, points[-1:]])
    return out


def _translation(p: Sequence[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _line(points: np.ndarray, color: int, linewidth: float = 2.0):
    import meshcat.geometry as g

    pts = np.ascontiguousarray(_decimate(points).T, dtype=np.float32)
    return g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=color, linewidth=linewidth))


def _desired_path(run, task) -> np.ndarray:
    """The desired end-effector path [m], (N, 3): the run's ``ee_des``, or, with a task, the task's
    target over its whole duration (so a run that stopped early still shows the whole path)."""
    ee_des = np.asarray(run.ee_des, dtype=float)
    if task is None:
        return ee_des
    try:
        duration = float(task.trajectory.duration)
        times = np.linspace(0.0, duration, max(2, min(MAX_PATH_POINTS, int(duration * 100) + 1)))
        target = task.target_batch(times)[0]
    except Exception:  # a task without a usable trajectory: keep the run's own
        return ee_des
    out = np.empty((len(times), 3))
    t = np.asarray(run.t, dtype=float)
    for axis in range(3):
        out[:, axis] = np.interp(times, t, ee_des[:, axis])
    out[:, task.rows] = target
    return out


class _RunTrack:
    """One run drawn in the scene: its visualiser and keyframe data."""

    def __init__(self, name, run, robot, geom_model, task):
        from pinocchio.visualize import MeshcatVisualizer

        self.name = name
        self.run = run
        self.viz = MeshcatVisualizer(robot.model, None, geom_model)
        self.q_pin = np.array([robot.to_pinocchio(q)[0] for q in np.asarray(run.q, dtype=float)])
        self.ee_fid = robot.ee_frame_id
        self.desired = _desired_path(run, task)


def build_replay_scene(
    vis,
    robot,
    result,
    *,
    task=None,
    fps: float = DEFAULT_FPS,
    no_load_offset: Sequence[float] | None = None,
    no_load_style: str = "auto",
    autoplay: bool = True,
    repetitions: int = 1,
) -> ReplayScene:
    """Draw a DLCC result into a meshcat ``Visualizer`` (see the module docstring).

    Args:
        vis: a ``meshcat.Visualizer`` (live, or :func:`static_visualizer`).
        robot: the :class:`~dlcc_pin.robot.RobotModel` of the runs (with its visual model).
        result: a :class:`~dlcc_pin.dlcc.DlccResult` or a :class:`RecordedResult` (its
            ``full_load`` and ``no_load`` runs are drawn).
        task: the end-effector task, to draw the whole desired path (optional).
        fps: keyframes per second of simulated time [1/s].
        no_load_offset: shift of the no-load group [m] (default: sideways along +y, clear of the
            full-load scene); ``(0, 0, 0)`` overlays both runs.
        no_load_style: ``"robot"``, ``"skeleton"`` or ``"auto"`` (skeleton above
            :data:`MESH_BUDGET_BYTES` of meshes, or without a visual model).
        autoplay: start playing when the page opens (else it shows t = 0 until "play").
        repetitions: how many times the animation plays.
    """
    _meshcat()
    import meshcat.animation
    import meshcat.geometry as g

    if no_load_style not in ("auto", "robot", "skeleton"):
        raise ReplayInputError(
            f"no_load_style must be 'auto', 'robot' or 'skeleton', got {no_load_style!r}"
        )
    model = robot.model
    data = model.createData()
    visual = robot.visual_model
    skeleton = skeleton_model(model, robot.ee_frame_id)
    if no_load_style == "auto":
        heavy = visual is None or _mesh_bytes(visual) > MESH_BUDGET_BYTES
        no_load_style = "skeleton" if heavy else "robot"
    full_geom = visual if visual is not None else skeleton
    no_geom = skeleton if no_load_style == "skeleton" else full_geom

    runs = [
        _RunTrack("full_load", result.full_load, robot, full_geom, task),
        _RunTrack("no_load", result.no_load, robot, no_geom, task),
    ]
    for track in runs:
        q = np.asarray(track.run.q)
        if q.ndim != 2 or q.shape[1] != robot.n:
            raise ReplayInputError(
                f"{track.name}: q has shape {q.shape}, expected (K, {robot.n}) for "
                f"{', '.join(robot.coordinate_names)}"
            )

    # -- extent of the full-load scene, floor, and the side-by-side offset --------------------
    full = runs[0]
    sample = np.unique(np.linspace(0, len(full.q_pin) - 1, 12).round().astype(int))
    corners = np.concatenate(
        [_geometry_corners(model, data, full_geom, full.q_pin[k]) for k in sample]
        + [np.asarray(full.run.ee, dtype=float), full.desired]
    )
    corners = corners[np.all(np.isfinite(corners), axis=1)]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    robot_corners = _geometry_corners(model, data, full_geom, full.q_pin[0])
    floor_z = float(min(robot_corners[:, 2].min(), lo[2])) if len(robot_corners) else float(lo[2])
    if no_load_offset is None:
        offset = np.array([0.0, float(hi[1] - lo[1]) + 0.5, 0.0])
    else:
        offset = np.asarray(no_load_offset, dtype=float).reshape(3)

    radius = payload_radius(full.run.payload_kg)
    anim = meshcat.animation.Animation(default_framerate=fps)
    robot_nodes = []
    n_frames = 0
    base_moves = _moving_base(model)
    for track, shift in zip(runs, (np.zeros(3), offset), strict=True):
        name, run, viz = track.name, track.run, track.viz
        vis[name].set_transform(_translation(shift))
        viz.initViewer(viewer=vis)
        root = f"{name}/robot"
        viz.loadViewerModel(rootNodeName=root)
        robot_nodes.append(root)
        vis[f"{name}/desired_path"].set_object(_line(track.desired, _COLORS["desired"]))
        vis[f"{name}/actual_path"].set_object(
            _line(np.asarray(run.ee, dtype=float), _COLORS["actual"])
        )
        vis[f"{name}/target"].set_object(
            g.Sphere(0.012), g.MeshLambertMaterial(color=_COLORS["target"])
        )
        payload_kg = float(run.payload_kg)
        if payload_kg > 0:
            vis[f"{name}/payload"].set_object(
                g.Sphere(payload_radius(payload_kg)),
                g.MeshPhongMaterial(color=_COLORS["payload"], opacity=0.85),
            )
        # keyframes: point the visualiser's viewer at each animation frame while displaying
        idx = frame_indices(run.t, fps)
        n_frames = max(n_frames, len(idx))
        base_path = []
        ee_des = np.asarray(run.ee_des, dtype=float)
        for f, i in enumerate(idx):
            with anim.at_frame(vis, f) as frame:
                viz.viewer = frame
                viz.display(track.q_pin[i])
                pin.updateFramePlacement(model, viz.data, track.ee_fid)
                if payload_kg > 0:
                    frame[f"{name}/payload"].set_transform(
                        _translation(viz.data.oMf[track.ee_fid].translation)
                    )
                frame[f"{name}/target"].set_transform(_translation(ee_des[i]))
                if base_moves:
                    base_path.append(viz.data.oMi[1].translation.copy())
        # the still pose (before the animation plays or without it): t = 0
        viz.viewer = vis
        viz.display(track.q_pin[0])
        pin.updateFramePlacement(model, viz.data, track.ee_fid)
        if payload_kg > 0:
            vis[f"{name}/payload"].set_transform(
                _translation(viz.data.oMf[track.ee_fid].translation)
            )
        vis[f"{name}/target"].set_transform(_translation(ee_des[0]))
        if base_path:
            pts = np.array(base_path)
            pts[:, 2] = floor_z + 0.003
            vis[f"{name}/base_path"].set_object(_line(pts, _COLORS["base"], 3.0))

    # -- floor grid under the robots, camera on the whole scene -------------------------------
    both_lo = np.minimum(lo, lo + offset)
    both_hi = np.maximum(hi, hi + offset)
    centre = 0.5 * (both_lo + both_hi)
    # the floor: a light slab under the scene (meshcat's 20 m grid, moved to the floor, is hidden;
    # tick it in Open Controls -> Scene -> Grid)
    vis["/Grid"].set_transform(_translation([0.0, 0.0, floor_z - centre[2]]))
    vis["/Grid"].set_property("visible", False)
    size = np.maximum(both_hi[:2] - both_lo[:2], 0.5) + 0.6
    vis["floor"].set_object(
        g.Box([float(size[0]), float(size[1]), 0.002]),
        g.MeshLambertMaterial(color=0xE4E6EA, opacity=0.8),
    )
    vis["floor"].set_transform(_translation([centre[0], centre[1], floor_z - 0.001]))
    # a light background (RGB in [0, 1], as Pinocchio's presets) so the grid and paths stand out
    vis["/Background"].set_property("top_color", [0.98, 0.98, 0.98])
    vis["/Background"].set_property("bottom_color", [0.78, 0.8, 0.84])
    half = 0.5 * float(np.linalg.norm(both_hi - both_lo)) + 0.1
    dist = 0.9 * half / math.sin(math.radians(_CAMERA_FOV_DEG) / 2.0)  # ~ the sphere fits
    eye = dist * _CAMERA_DIRECTION / np.linalg.norm(_CAMERA_DIRECTION)
    # meshcat's orbit controls always look at the world origin: shift the scene (/meshcat) so
    # that its centre is there, and the world axes with it (they mark the robot's world origin)
    vis.set_transform(_translation(-centre))
    vis["/Axes"].set_transform(_translation(-centre))
    # the camera sits in meshcat's y-up "rotated" frame: world (x, y, z) = local (x, -z, y)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
    )
    vis.set_animation(anim, play=bool(autoplay), repetitions=int(repetitions))
    durations = [float(np.asarray(r.run.t)[-1] - np.asarray(r.run.t)[0]) for r in runs]
    return ReplayScene(
        animation=anim,
        fps=float(fps),
        frames=n_frames,
        duration_s=max(durations),
        groups={r.name: r.name for r in runs},
        robot_nodes=tuple(robot_nodes),
        no_load_offset=offset,
        no_load_style=no_load_style,
        payload_radius_m=radius,
        floor_z=floor_z,
        scene_shift=-centre,
    )


def replay_html(robot, result, *, task=None, **scene_options) -> str:
    """The self-contained replay page as a string (no server); options of
    :func:`build_replay_scene`."""
    vis = static_visualizer()
    build_replay_scene(vis, robot, result, task=task, **scene_options)
    return vis.static_html()


def write_replay_html(robot, result, path: str | Path, *, task=None, **scene_options) -> Path:
    """Write the self-contained replay page (opens from disk, no server) and return its path.

    Args:
        robot: the robot of the runs (with its visual model).
        result: a :class:`~dlcc_pin.dlcc.DlccResult` or :class:`RecordedResult`.
        path: the ``.html`` file to write.
        task: the end-effector task (draws the whole desired path).
        scene_options: ``fps``, ``no_load_offset``, ``no_load_style``, ``autoplay``,
            ``repetitions`` (see :func:`build_replay_scene`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(replay_html(robot, result, task=task, **scene_options), encoding="utf-8")
    return path


def replay_iframe(robot, result, *, task=None, height: int = 480, **scene_options):
    """The replay as an ``IPython.display.HTML`` iframe for a notebook (the page is embedded in the
    notebook: no server needed, works when the notebook is executed headless)."""
    from IPython.display import HTML

    page = replay_html(robot, result, task=task, **scene_options)
    srcdoc = page.replace("&", "&amp;").replace('"', "&quot;")
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%; resize: both; overflow: hidden">'
        f'<iframe srcdoc="{srcdoc}" style="width: 100%; height: 100%; border: none"></iframe>'
        "</div>"
    )


# --- the live server -----------------------------------------------------------------------------


class _ZmqWindow:
    """A meshcat ``ViewerWindow`` talking to a running server, with timeouts (never hangs)."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float = 30.0):
        import zmq

        self._zmq = zmq
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._sock = zmq.Context.instance().socket(zmq.REQ)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
        self._sock.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
        self._sock.connect(zmq_url)

    def _recv(self) -> bytes:
        try:
            return self._sock.recv()
        except self._zmq.Again as exc:
            raise ReplayServerError(f"the meshcat server at {self.zmq_url} did not answer") from exc

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        self._sock.send_multipart(
            [data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)]
        )
        self._recv()

    def get_scene(self) -> str:
        self._sock.send(b"get_scene")
        return self._recv().decode("utf-8")

    def get_image(self):
        raise DlccError("image capture is not supported by the replay server")

    def close(self) -> None:
        self._sock.close(linger=0)


class ReplayServer:
    """A running meshcat server showing a replay (from :func:`serve_replay`).

    Attributes:
        web_url: the page to open (``http://host:port/static/``).
        host, port: where the web server listens.
        zmq_url: the control socket (always on 127.0.0.1).
        process: the server process.
        visualizer: the ``meshcat.Visualizer`` connected to it.
        scene: what was drawn (:class:`ReplayScene`).
    """

    def __init__(self, process, host: str, web_url: str, zmq_url: str, log_path: Path):
        self.process = process
        self.host = host
        self.web_url = web_url
        self.zmq_url = zmq_url
        self.port = int(urlparse(web_url).port or 0)
        self.log_path = log_path
        self.visualizer = None
        self.scene: ReplayScene | None = None
        self._window: _ZmqWindow | None = None
        atexit.register(self.close)

    @property
    def closed(self) -> bool:
        return self.process.poll() is not None

    def log(self) -> str:
        """The server's output so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def wait(self, seconds: float | None = None) -> None:
        """Serve for ``seconds`` [s] (``None``: until Ctrl-C or the server stops), then close."""
        deadline = None if seconds is None else time.monotonic() + float(seconds)
        try:
            while not self.closed:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                time.sleep(0.2 if left is None else min(0.2, left))
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self._window is not None:
            self._window.close()
            self._window = None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        try:
            self.log_path.unlink()
        except OSError:
            pass

    def __enter__(self) -> ReplayServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "running"
        return f"ReplayServer({self.web_url!r}, {state})"


def start_server(host: str = "127.0.0.1", port: int | None = None, timeout_s: float = 30.0):
    """Start a meshcat server whose web page listens on ``host:port`` (``port=None``: the first
    free port from 7000) and whose ZeroMQ socket listens on 127.0.0.1; returns a
    :class:`ReplayServer` with a connected ``visualizer``."""
    meshcat = _meshcat()
    fd, log_name = tempfile.mkstemp(prefix="dlcc_meshcat_", suffix=".log")
    os.close(fd)
    log_path = Path(log_name)
    cmd = [sys.executable, "-u", "-m", "dlcc_pin.replay", "--serve-bridge", "--host", str(host)]
    if port is not None:
        cmd += ["--port", str(int(port))]
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout_s
    while len(urls) < 2:
        text = log_path.read_text(errors="replace")
        for line in text.splitlines():
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1].strip()
        if len(urls) == 2:
            break
        if proc.poll() is not None or time.monotonic() > deadline:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5)
            log_path.unlink(missing_ok=True)
            raise ReplayServerError(
                f"the meshcat server did not start on {host}:{port or 'auto'} "
                f"(exit code {proc.poll()}): {text.strip()[-800:]}",
                text,
            )
        time.sleep(0.05)
    server = ReplayServer(proc, str(host), urls["web_url"], urls["zmq_url"], log_path)
    try:
        server._window = _ZmqWindow(urls["zmq_url"], urls["web_url"], timeout_s)
        server.visualizer = meshcat.Visualizer(window=server._window)
    except Exception:
        server.close()
        raise
    return server


def serve_replay(
    robot,
    result,
    host: str = "127.0.0.1",
    port: int | None = None,
    seconds: float | None = None,
    *,
    task=None,
    **scene_options,
) -> ReplayServer:
    """Show the replay on a live meshcat server listening on ``host:port`` (127.0.0.1 by default:
    pass ``host="0.0.0.0"`` to expose it on every interface, knowingly).

    With ``seconds=None`` the server keeps running and is returned at once (open
    ``server.web_url``; ``server.close()`` or ``with serve_replay(...) as server:`` stops it);
    with ``seconds`` it serves that long [s], then stops and is returned closed.
    """
    server = start_server(host, port)
    try:
        server.scene = build_replay_scene(
            server.visualizer, robot, result, task=task, **scene_options
        )
    except BaseException:
        server.close()
        raise
    if seconds is not None:
        server.wait(seconds)
    return server


def replay_from_dir(
    directory: str | Path,
    serve: bool = False,
    host: str = "127.0.0.1",
    port: int | None = None,
    seconds: float | None = None,
) -> int:
    """``dlcc replay DIR``: write ``DIR/replay.html`` or, with ``serve``, show the replay on a live
    server (until Ctrl-C, or for ``seconds`` [s]). Returns the exit status (0)."""
    robot, result = load_replay_dir(directory)
    if not serve:
        path = write_replay_html(robot, result, Path(directory) / "replay.html")
        size = path.stat().st_size / 1e6
        print(f"replay written to {path} ({size:.1f} MB); open it in a browser (no server needed)")
        return 0
    server = serve_replay(robot, result, host=host, port=port)
    until = "Ctrl-C" if seconds is None else f"{seconds:g} s"
    print(f"meshcat replay at {server.web_url} (listening on {host}); serving until {until}")
    sys.stdout.flush()
    server.wait(seconds)
    return 0


# --- the server process: meshcat's bridge with its web server bound to one address -------------


def _bridge_main(argv: Sequence[str]) -> int:
    """Run meshcat's ``ZMQWebSocketBridge`` with the web server on ``--host`` (meshcat's own entry
    point listens on all interfaces) and ZeroMQ on 127.0.0.1; prints ``zmq_url=`` and
    ``web_url=`` lines like ``meshcat-server``."""
    import argparse

    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    p = argparse.ArgumentParser(prog="python -m dlcc_pin.replay --serve-bridge")
    p.add_argument("--serve-bridge", action="store_true")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=None)
    args = p.parse_args(list(argv))
    http_host = args.host

    class _BoundBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_host(port, **kwargs):
                return listen(port, address=http_host, **kwargs)

            app.listen = listen_on_host
            return app

    bridge = _BoundBridge(host="127.0.0.1", port=args.port)
    shown = http_host if http_host not in ("", "0.0.0.0", "::") else "127.0.0.1"
    if ":" in shown:
        shown = f"[{shown}]"
    bridge.web_url = f"http://{shown}:{bridge.fileserver_port}/static/"
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    sys.stdout.flush()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


__all__ = [
    "DEFAULT_FPS",
    "MESH_BUDGET_BYTES",
    "MIN_PAYLOAD_RADIUS",
    "PAYLOAD_DENSITY",
    "RecordedResult",
    "RecordedRun",
    "ReplayInputError",
    "ReplayScene",
    "ReplayServer",
    "ReplayServerError",
    "build_replay_scene",
    "frame_indices",
    "load_replay_dir",
    "payload_radius",
    "replay_from_dir",
    "replay_html",
    "replay_iframe",
    "serve_replay",
    "skeleton_model",
    "start_server",
    "static_visualizer",
    "write_replay_html",
]


if __name__ == "__main__":  # pragma: no cover - the server process of start_server
    if "--serve-bridge" in sys.argv[1:]:
        raise SystemExit(_bridge_main(sys.argv[1:]))
    raise SystemExit("usage: python -m dlcc_pin.replay --serve-bridge --host HOST [--port PORT]")
