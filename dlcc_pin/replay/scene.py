"""The replay scene: both runs of a DLCC search drawn into a meshcat ``Visualizer``.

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
the full-load scene plus 0.5 m), so both robots are seen side by side and move in sync. A robot
whose visual meshes weigh more than :data:`MESH_BUDGET_BYTES` draws the no-load copy as a light
skeleton (:func:`~dlcc_pin.replay.shapes.skeleton_model`) rather than a second copy of its meshes.

Timing: one keyframe every ``1 / fps`` s of simulated time (the nearest recorded sample), in a
``meshcat.animation.Animation`` clip at ``fps`` frames per second, so the replay runs in real
time. Pinocchio's ``MeshcatVisualizer`` has no animation of its own; keyframes are recorded by
pointing the visualiser's ``viewer`` at a stand-in for ``Animation.at_frame(...)`` while calling
``display(q)``, which keeps the transforms; they go into the animation at the end of the run, with
the quaternions meshcat would compute one by one computed in one batch (the same bits), and the
animation is sent once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ReplayInputError
from .commands import meshcat_module
from .run import check_run_arrays
from .shapes import (
    confined_visualizer,
    geometry_corners,
    mesh_bytes,
    moving_base,
    skeleton_model,
    with_stand_ins,
)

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
_CAMERA_DIRECTION = np.array([0.35, -1.0, 0.85])
_CAMERA_FOV_DEG = 75.0  # meshcat's default PerspectiveCamera
_STYLES = ("auto", "robot", "skeleton")
_DRAWN = ("t", "q", "ee", "ee_des")  # the arrays of a run the scene reads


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

    def __init__(self, name, run, robot, geom_model, task, textures: dict):
        q = np.asarray(run.q)
        if q.ndim != 2 or q.shape[1] != robot.n:
            raise ReplayInputError(
                f"{name}: q has shape {q.shape}, expected (K, {robot.n}) for "
                f"{', '.join(robot.coordinate_names)}"
            )
        check_run_arrays(name, {k: np.asarray(getattr(run, k)) for k in _DRAWN}, robot.n)
        self.name = name
        self.run = run
        self.model = robot.model
        self.viz = confined_visualizer(robot.model, geom_model, textures)
        self.q_pin = np.array([robot.to_pinocchio(qk)[0] for qk in np.asarray(q, dtype=float)])
        self.ee_fid = robot.ee_frame_id
        self.desired = _desired_path(run, task)
        self.ee_des = np.asarray(run.ee_des, dtype=float)
        self.payload_kg = float(run.payload_kg)

    def show(self, target, i: int) -> np.ndarray:
        """Put the robot, payload and target of sample ``i`` into ``target`` (the viewer, for the
        still pose, or an animation frame, for a keyframe); returns the base joint's origin [m]."""
        viz, name = self.viz, self.name
        viz.viewer = target
        viz.display(self.q_pin[i])
        pin.updateFramePlacement(self.model, viz.data, self.ee_fid)
        if self.payload_kg > 0:
            target[f"{name}/payload"].set_transform(
                _translation(viz.data.oMf[self.ee_fid].translation)
            )
        target[f"{name}/target"].set_transform(_translation(self.ee_des[i]))
        return viz.data.oMi[min(1, self.model.njoints - 1)].translation.copy()


def _geometries(robot, no_load_style: str):
    """The geometry models of the full-load and no-load robots, and the no-load style."""
    if no_load_style not in _STYLES:
        raise ReplayInputError(
            f"no_load_style must be 'auto', 'robot' or 'skeleton', got {no_load_style!r}"
        )
    visual = with_stand_ins(robot)
    skeleton = skeleton_model(robot.model, robot.ee_frame_id)
    if no_load_style == "auto":
        heavy = visual is None or mesh_bytes(visual) > MESH_BUDGET_BYTES
        no_load_style = "skeleton" if heavy else "robot"
    full_geom = visual if visual is not None else skeleton
    no_geom = skeleton if no_load_style == "skeleton" else full_geom
    return full_geom, no_geom, no_load_style


def _extent(model, geom, full: _RunTrack):
    """Bounding box ``(lo, hi)`` [m] of the full-load scene and the floor height [m]."""
    data = model.createData()
    sample = np.unique(np.linspace(0, len(full.q_pin) - 1, 12).round().astype(int))
    corners = np.concatenate(
        [geometry_corners(model, data, geom, full.q_pin[k]) for k in sample]
        + [np.asarray(full.run.ee, dtype=float), full.desired]
    )
    corners = corners[np.all(np.isfinite(corners), axis=1)]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    robot_corners = geometry_corners(model, data, geom, full.q_pin[0])
    floor_z = float(min(robot_corners[:, 2].min(), lo[2])) if len(robot_corners) else float(lo[2])
    return lo, hi, floor_z


class _KeyframeRecorder:
    """What meshcat's ``Animation.at_frame(vis, frame)`` returns, for the transforms only: each
    ``set_transform`` is kept as ``(path, frame, matrix)`` in ``keys``, for
    :func:`_write_keyframes` to put into the animation in one batch."""

    __slots__ = ("frame", "keys", "path")

    def __init__(self, path, frame: int, keys: list) -> None:
        self.path, self.frame, self.keys = path, frame, keys

    def __getitem__(self, path: str) -> _KeyframeRecorder:
        return _KeyframeRecorder(self.path.append(path), self.frame, self.keys)

    def set_transform(self, matrix) -> None:
        self.keys.append((self.path, self.frame, np.array(matrix, dtype=np.float64)[:4, :4]))


def _js_quaternions(matrices: np.ndarray) -> np.ndarray:
    """Meshcat's ``animation.js_quaternion`` (x, y, z, w) of each 4x4 matrix, (N, 4): its
    ``transformations.quaternion_from_matrix`` (the eigenvector of the largest eigenvalue of
    Bar-Itzhack's symmetric matrix K, w >= 0) for all matrices at once, the same arithmetic
    element by element and the same LAPACK eigensolver per matrix, so the same bits."""
    m = matrices
    m00, m01, m02 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    m10, m11, m12 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    m20, m21, m22 = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    K = np.zeros((len(m), 4, 4))
    K[:, 0, 0] = m00 - m11 - m22
    K[:, 1, 0] = m01 + m10
    K[:, 1, 1] = m11 - m00 - m22
    K[:, 2, 0] = m02 + m20
    K[:, 2, 1] = m12 + m21
    K[:, 2, 2] = m22 - m00 - m11
    K[:, 3, 0] = m21 - m12
    K[:, 3, 1] = m02 - m20
    K[:, 3, 2] = m10 - m01
    K[:, 3, 3] = m00 + m11 + m22
    K /= 3.0
    w, V = np.linalg.eigh(K)
    q = V[np.arange(len(m)), :, np.argmax(w, axis=1)]  # (x, y, z, w): meshcat's q[1:], q[0]
    np.negative(q, out=q, where=q[:, 3:] < 0.0)
    return q


def _write_keyframes(anim, keys: list) -> None:
    """Put the recorded transforms into ``anim`` as meshcat's ``AnimationFrameVisualizer``
    would, one by one in the same order (so the same clips, tracks and keys): a ``position``
    and a ``quaternion`` key per transform, the quaternions computed in one batch."""
    from meshcat.animation import AnimationClip

    if not keys:
        return
    matrices = np.array([matrix for _path, _frame, matrix in keys])
    positions = matrices[:, :3, 3].tolist()
    quaternions = _js_quaternions(matrices).tolist()
    clips = anim.clips
    for (path, frame, _matrix), position, quaternion in zip(
        keys, positions, quaternions, strict=True
    ):
        clip = clips.get(path)
        if clip is None:
            clip = clips[path] = AnimationClip(fps=anim.default_framerate)
        clip.set_property(frame, "position", "vector3", position)
        clip.set_property(frame, "quaternion", "quaternion", quaternion)


def _draw_run(vis, anim, track: _RunTrack, shift, fps: float, floor_z: float) -> int:
    """Draw one run's group (robot, paths, target, payload), its keyframes and its still pose
    at t = 0; returns its number of keyframes."""
    import meshcat.geometry as g

    name, run = track.name, track.run
    vis[name].set_transform(_translation(shift))
    track.viz.initViewer(viewer=vis)
    track.viz.loadViewerModel(rootNodeName=f"{name}/robot")
    vis[f"{name}/desired_path"].set_object(_line(track.desired, _COLORS["desired"]))
    vis[f"{name}/actual_path"].set_object(_line(np.asarray(run.ee, dtype=float), _COLORS["actual"]))
    vis[f"{name}/target"].set_object(
        g.Sphere(0.012), g.MeshLambertMaterial(color=_COLORS["target"])
    )
    if track.payload_kg > 0:
        vis[f"{name}/payload"].set_object(
            g.Sphere(payload_radius(track.payload_kg)),
            g.MeshPhongMaterial(color=_COLORS["payload"], opacity=0.85),
        )
    # keyframes: point the visualiser's viewer at each animation frame while displaying
    idx = frame_indices(run.t, fps)
    base_path = []
    keys: list = []
    for f, i in enumerate(idx):
        base_path.append(track.show(_KeyframeRecorder(vis.path, f, keys), i))
    _write_keyframes(anim, keys)
    track.show(vis, 0)  # the still pose (before the animation plays or without it): t = 0
    if moving_base(track.model):
        pts = np.array(base_path)
        pts[:, 2] = floor_z + 0.003
        vis[f"{name}/base_path"].set_object(_line(pts, _COLORS["base"], 3.0))
    return len(idx)


def _draw_surroundings(vis, lo, hi, offset, floor_z: float) -> np.ndarray:
    """Floor, background and camera on the whole scene (both groups); returns the scene's
    centre [m], which is moved to the origin (where meshcat's orbit controls look)."""
    import meshcat.geometry as g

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
    return centre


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
        vis: a ``meshcat.Visualizer`` (live, or :func:`~dlcc_pin.replay.static_visualizer`).
        robot: the :class:`~dlcc_pin.robot.RobotModel` of the runs (with its visual model).
        result: a :class:`~dlcc_pin.dlcc.DlccResult` or a
            :class:`~dlcc_pin.replay.RecordedResult` (its ``full_load`` and ``no_load`` runs are
            drawn).
        task: the end-effector task, to draw the whole desired path (optional).
        fps: keyframes per second of simulated time [1/s].
        no_load_offset: shift of the no-load group [m] (default: sideways along +y, clear of the
            full-load scene); ``(0, 0, 0)`` overlays both runs.
        no_load_style: ``"robot"``, ``"skeleton"`` or ``"auto"`` (skeleton above
            :data:`MESH_BUDGET_BYTES` of meshes, or without a visual model).
        autoplay: start playing when the page opens (else it shows t = 0 until "play").
        repetitions: how many times the animation plays.
    """
    meshcat = meshcat_module()
    full_geom, no_geom, no_load_style = _geometries(robot, no_load_style)
    textures: dict = {}  # each Collada mesh's textures, read once for both runs
    runs = [
        _RunTrack("full_load", result.full_load, robot, full_geom, task, textures),
        _RunTrack("no_load", result.no_load, robot, no_geom, task, textures),
    ]
    lo, hi, floor_z = _extent(robot.model, full_geom, runs[0])
    if no_load_offset is None:
        offset = np.array([0.0, float(hi[1] - lo[1]) + 0.5, 0.0])
    else:
        offset = np.asarray(no_load_offset, dtype=float).reshape(3)
    anim = meshcat.animation.Animation(default_framerate=fps)
    n_frames = max(
        _draw_run(vis, anim, track, shift, fps, floor_z)
        for track, shift in zip(runs, (np.zeros(3), offset), strict=True)
    )
    centre = _draw_surroundings(vis, lo, hi, offset, floor_z)
    vis.set_animation(anim, play=bool(autoplay), repetitions=int(repetitions))
    durations = [float(np.asarray(r.run.t)[-1] - np.asarray(r.run.t)[0]) for r in runs]
    return ReplayScene(
        animation=anim,
        fps=float(fps),
        frames=n_frames,
        duration_s=max(durations),
        groups={r.name: r.name for r in runs},
        robot_nodes=tuple(f"{r.name}/robot" for r in runs),
        no_load_offset=offset,
        no_load_style=no_load_style,
        payload_radius_m=payload_radius(runs[0].payload_kg),
        floor_z=floor_z,
        scene_shift=-centre,
    )
