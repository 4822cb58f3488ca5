"""The robot's geometry in the replay: its visual model, a light skeleton, and their extent."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

SKELETON_RGBA = np.array([0.55, 0.6, 0.7, 1.0])
"""Colour of the skeleton's balls and cylinders (RGBA in [0, 1])."""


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
        obj.meshColor = SKELETON_RGBA
        gm.addGeometryObject(obj)

    for j in range(1, model.njoints):
        ball = pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(radius))
        ball.meshColor = SKELETON_RGBA
        gm.addGeometryObject(ball)
        parent = model.parents[j]
        if parent > 0:
            segment(f"link_{parent}_{j}", parent, np.zeros(3), model.jointPlacements[j].translation)
    if frame_id is not None:
        frame = model.frames[frame_id]
        segment("link_ee", frame.parentJoint, np.zeros(3), frame.placement.translation)
    return gm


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
