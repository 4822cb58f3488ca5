"""The robot's geometry in the replay: its visual model, a light skeleton, and their extent.

Missing visual meshes never stop a replay: a link whose mesh the loader did not find
(``RobotModel.missing_visuals``; the loader warned) or whose mesh file is gone by the time the
page is drawn (one :class:`~dlcc_pin.errors.MissingMeshWarning`) is drawn as the pieces of the
skeleton on its joint (a ball, and a cylinder towards each child joint), named
``stand_in/<piece>`` in the scene.

The page embeds only files the loader resolved: the visual model's mesh paths (which the URDF
check confines to the URDF's folder and the package folders it names) and, for a Collada mesh,
the texture images inside that mesh's own folder; a texture reference outside it (``../..``, an
absolute path, a URL) is left out with one :class:`~dlcc_pin.errors.UrdfWarning` (the mesh is
drawn untextured), so a shared page carries no file from elsewhere on the machine.
"""

from __future__ import annotations

import base64
import os
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import MissingMeshWarning, UrdfWarning
from ..text import first_few

SKELETON_RGBA = np.array([0.55, 0.6, 0.7, 1.0])
"""Colour of the skeleton's balls and cylinders (RGBA in [0, 1])."""


def skeleton_model(
    model: pin.Model,
    frame_id: int | None = None,
    radius: float = 0.02,
    joints: set[int] | None = None,
    prefix: str = "",
):
    """A light visual model of ``model``: a ball at each joint and a cylinder from each joint to
    its children (and to frame ``frame_id``, e.g. the end effector); ``radius`` [m]. With
    ``joints``, only the pieces carried by those joints; ``prefix`` starts every name."""
    import coal

    gm = pin.GeometryModel()
    keep = (lambda j: True) if joints is None else joints.__contains__

    def add(name: str, joint: int, placement: pin.SE3, shape) -> None:
        obj = pin.GeometryObject(prefix + name, joint, placement, shape)
        obj.meshColor = SKELETON_RGBA
        gm.addGeometryObject(obj)

    def segment(name: str, joint: int, a: np.ndarray, b: np.ndarray) -> None:
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-6 or not keep(joint):
            return
        rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length)
        placement = pin.SE3(rot.toRotationMatrix(), 0.5 * (a + b))
        add(name, joint, placement, coal.Cylinder(0.6 * radius, length))

    for j in range(1, model.njoints):
        if keep(j):
            add(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(radius))
        parent = model.parents[j]
        if parent > 0:
            segment(f"link_{parent}_{j}", parent, np.zeros(3), model.jointPlacements[j].translation)
    if frame_id is not None:
        frame = model.frames[frame_id]
        segment("link_ee", frame.parentJoint, np.zeros(3), frame.placement.translation)
    return gm


_MESH_SUFFIXES = (".dae", ".obj", ".stl")  # what Pinocchio's MeshcatVisualizer reads from files


def _gone(obj) -> bool:
    """A geometry object drawn from a mesh file that does not exist."""
    path = str(obj.meshPath)
    return path.lower().endswith(_MESH_SUFFIXES) and not os.path.isfile(path)


def with_stand_ins(robot):
    """The robot's visual model with stand-ins for missing meshes (see the module docstring), or
    the visual model itself when nothing is missing (``None`` without a visual model)."""
    visual = robot.visual_model
    if visual is None:
        return None
    model = robot.model
    gone = [obj for obj in visual.geometryObjects if _gone(obj)]
    joints = {obj.parentJoint for obj in gone}
    for link, _ref in getattr(robot, "missing_visuals", ()):
        if model.existFrame(link, pin.FrameType.BODY):  # the link's frame (a joint may share
            # its name)
            joints.add(model.frames[model.getFrameId(link, pin.FrameType.BODY)].parentJoint)
    joints.discard(0)
    if not joints and not gone:
        return visual
    if gone:
        shown = first_few([f"{o.name}: {o.meshPath}" for o in gone])
        warnings.warn(
            f"{len(gone)} visual mesh file(s) not found ({shown}); the replay draws "
            "stand-in shapes for them",
            MissingMeshWarning,
            stacklevel=3,
        )
    out = visual.copy()
    for obj in gone:
        out.removeGeometryObject(obj.name)
    pieces = skeleton_model(model, robot.ee_frame_id, joints=joints, prefix="stand_in/")
    for obj in pieces.geometryObjects:
        out.addGeometryObject(obj)
    return out


def mesh_bytes(visual_model) -> int:
    """Size of the mesh files a visual model would put in a page [bytes]."""
    if visual_model is None:
        return 0
    files = {g.meshPath for g in visual_model.geometryObjects if g.meshPath}
    return sum(os.path.getsize(f) for f in files if os.path.isfile(f))


def moving_base(model: pin.Model) -> bool:
    """True when the first joint is a planar base or a prismatic rail."""
    if model.njoints < 2:
        return False
    short = model.joints[1].shortname()
    return short == "JointModelPlanar" or "Prismatic" in short or short[-2:] in ("PX", "PY", "PZ")


def geometry_corners(model, data, geom_model, q_pin: np.ndarray) -> np.ndarray:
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


def _textures(dae: Path) -> dict[str, str]:
    """The texture images a Collada file names (``library_images``), as Pinocchio's
    ``DaeMeshGeometry`` keys them, each a data URI when it lies inside the file's folder and
    empty (not embedded, nothing fetched) otherwise."""
    import xml.etree.ElementTree as ET

    try:
        images = ET.parse(dae).find("{http://www.collada.org/2005/11/COLLADASchema}library_images")
    except ET.ParseError:
        return {}
    found = [] if images is None else images.iter()
    texts = [(e.text or "").strip() for e in found if e.tag.count("init_from")]
    folder = dae.parent.resolve()
    out: dict[str, str] = {}
    left_out = []
    for text in texts:
        ref = Path(text)
        target = (ref if ref.is_absolute() else dae.parent / ref).resolve()
        if "://" not in text and target.is_relative_to(folder) and target.is_file():
            data = base64.b64encode(target.read_bytes()).decode("utf-8")
            out[str(ref)] = f"data:image/png;base64,{data}"
        else:
            out[str(ref)] = ""
            left_out.append(str(ref))
    if left_out:
        warnings.warn(
            f"{dae}: texture(s) {', '.join(left_out[:3])} outside the mesh's folder or missing: "
            "left out of the replay (the mesh is drawn untextured)",
            UrdfWarning,
            stacklevel=2,
        )
    return out


def _pinocchio_meshcat():
    """Pinocchio's ``MeshcatVisualizer`` and ``DaeMeshGeometry`` classes.

    ``pinocchio.visualize`` imports every viewer it knows, and its Viser viewer starts with
    ``import trimesh`` (then ``import viser``, in the same ``try``): ~0.75 s of imports (trimesh,
    scipy.spatial, networkx) when nothing imported trimesh before. Without viser installed that
    viewer is unusable whether trimesh imports or not, so its import of trimesh is skipped then
    (``sys.modules["trimesh"] = None`` makes that one import fail, as Python's import system
    documents, and is removed right after): the same classes, the same scene, no trimesh.
    """
    import importlib.util
    import sys

    block = (
        "pinocchio.visualize" not in sys.modules
        and "trimesh" not in sys.modules
        and importlib.util.find_spec("viser") is None
    )
    if block:
        sys.modules["trimesh"] = None  # type: ignore[assignment]
    try:
        from pinocchio.visualize import MeshcatVisualizer
        from pinocchio.visualize.meshcat_visualizer import DaeMeshGeometry
    finally:
        if block and sys.modules.get("trimesh", 0) is None:
            del sys.modules["trimesh"]
    return MeshcatVisualizer, DaeMeshGeometry


def confined_visualizer(model: pin.Model, visual_model, textures: dict | None = None):
    """Pinocchio's ``MeshcatVisualizer`` for ``visual_model`` whose Collada meshes embed only the
    textures inside their own folder (see the module docstring); ``textures`` keeps each mesh's
    textures across visualisers of one scene (so each is read, and warned about, once)."""
    cache = {} if textures is None else textures
    from meshcat.geometry import ReferenceSceneElement

    MeshcatVisualizer, DaeMeshGeometry = _pinocchio_meshcat()

    class _ConfinedDae(DaeMeshGeometry):
        def __init__(self, dae_path: str) -> None:  # DaeMeshGeometry's, with _textures
            ReferenceSceneElement.__init__(self)
            path = Path(dae_path)
            self.path = None
            self.material = None
            self.intrinsic_transform = np.eye(4)
            self.dae_raw = path.read_text()
            if path not in cache:
                cache[path] = _textures(path)
            self.img_resources = cache[path]

    class _ConfinedVisualizer(MeshcatVisualizer):
        def loadMeshFromFile(self, geometry_object):
            if Path(geometry_object.meshPath).suffix.lower() == ".dae":
                return _ConfinedDae(geometry_object.meshPath)
            return super().loadMeshFromFile(geometry_object)

    return _ConfinedVisualizer(model, None, visual_model)
