"""The visual geometry of a loaded robot is built on first use (dlcc_pin.robot.load_robot).

Pinocchio reading example-robot-data's meshes takes 0.4-0.9 s and only a replay draws them: a
study, the motion cache's key and ``dlcc check`` never build the geometry; the first use of
``visual_model`` builds it once for the robot and its payload copies, and it equals what
Pinocchio builds from the file itself (its own parser, reduced by the same locks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin import cache
from dlcc_pin.robot import load_robot, resolve_robot_source
from dlcc_pin.scenario import build_study


@pytest.fixture
def builds(monkeypatch) -> list[int]:
    """One entry per visual geometry Pinocchio builds."""
    calls: list[int] = []
    real = pin.buildGeomFromUrdfString

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(pin, "buildGeomFromUrdfString", counted)
    return calls


def test_the_geometry_is_built_once_on_first_use_and_matches_pinocchios_own(builds):
    robot = load_robot("ur5", base="planar", ee_frame="tool0", locked_joints={"wrist_3_joint": 0.3})
    heavy = robot.with_payload(2.0)
    key = cache.robot_digest(robot)
    assert builds == []  # loading, a payload copy and the cache key read no mesh
    geom = heavy.visual_model
    assert builds == [1] and robot.visual_model is geom and builds == [1]
    assert cache.robot_digest(robot) == key  # the key does not depend on it being built
    assert sorted(set(robot.visual_meshes)) == sorted({g.meshPath for g in geom.geometryObjects})
    # reference: Pinocchio reads the file itself and locks the same joint
    path, dirs = resolve_robot_source("ur5")
    model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
    ref_geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs)
    q = pin.neutral(model)
    jid = model.getJointId("wrist_3_joint")
    q[model.joints[jid].idx_q] = 0.3
    ref_model, ref_geom = pin.buildReducedModel(model, ref_geom, [jid], q)
    assert [g.name for g in geom.geometryObjects] == [g.name for g in ref_geom.geometryObjects]
    for g, r in zip(geom.geometryObjects, ref_geom.geometryObjects, strict=True):
        assert Path(g.meshPath).resolve() == Path(r.meshPath).resolve()
        assert robot.model.names[g.parentJoint] == ref_model.names[r.parentJoint]
        np.testing.assert_allclose(g.placement.homogeneous, r.placement.homogeneous, atol=1e-12)


def test_without_visuals_there_is_none_and_no_mesh_in_the_key(builds):
    robot = load_robot("ur5", base="fixed", ee_frame="tool0", visuals=False)
    assert robot.visual_model is None and robot.visual_meshes == () and builds == []


def test_a_study_never_builds_the_geometry_until_a_replay_needs_it(builds, planar_scenario):
    study = build_study(planar_scenario)
    study.problem.open_loop_bound()
    assert builds == []
    names = [g.name for g in study.robot.visual_model.geometryObjects]
    assert builds == [1] and "link2_0" in names
