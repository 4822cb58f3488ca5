"""Scenario specs: one frozen spec per TOML table, written back by ``to_table`` and read again
to an equal spec; overrides go through the same rules and messages as the file; content hashes
and motion specs are stable, hashable and change exactly when their content does.

No robot is loaded: the whole module runs in well under a second.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
from pathlib import Path

import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import FLAT_FIELDS, Scenario, load_scenario
from dlcc_pin.spec import (
    ControllerSpec,
    DlccSpec,
    RobotSpec,
    ScenarioSpec,
    Table,
    TaskSpec,
    canonical_json,
    content_hash,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_to_table_reads_back_to_an_equal_spec(path):
    sc = load_scenario(path)
    again = Scenario.from_table(sc.to_table(), source=sc.source)
    assert again == sc and hash(again) == hash(sc)
    assert again.content_hash() == sc.content_hash()
    assert again.motion_spec() == sc.motion_spec()
    shipped = pickle.loads(pickle.dumps(sc))  # to worker processes
    assert shipped == sc and shipped.content_hash() == sc.content_hash()


def test_spec_tables_mirror_the_toml(planar_scenario):
    sc = planar_scenario
    spec = sc.spec
    assert [f.name for f in dataclasses.fields(ScenarioSpec)] == [
        "scenario", "robot", "task", "redundancy", "motors", "controller", "dlcc", "paper",
        "base_drive", "uncertainty"]
    assert isinstance(spec.robot, RobotSpec) and isinstance(spec.task, TaskSpec)
    assert isinstance(spec.controller, ControllerSpec) and isinstance(spec.dlcc, DlccSpec)
    # field names are the TOML keys; the flat accessors read them
    assert spec.task.trajectory.type == "planar_square" and spec.task.joints == ("joint1", "joint2")
    assert spec.redundancy.base_coordinates == ("x_f", "y_f") and spec.redundancy.L0 == 0.4
    assert spec.controller.type == sc.controller == "ghjb" and spec.controller.tol == sc.ghjb_tol
    assert spec.robot.initial_configuration == sc.q0
    for flat, (table, key) in FLAT_FIELDS.items():
        assert getattr(sc, flat) == getattr(getattr(spec, table), key), flat
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.dlcc.tolerance = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        spec.robot.locked_joints["joint1"] = 0.0  # type: ignore[index]


@pytest.mark.parametrize(
    ("changes", "field", "message"),
    [
        ({"tolerance": -1}, "dlcc.tolerance", "must be > 0 [m], found -1"),
        ({"dlcc.tolerance": "abc"}, "dlcc.tolerance", "must be a number [m], found 'abc'"),
        ({"controller": "pid"}, "controller.type", "must be one of ghjb, lqr, computed_torque"),
        ({"m_min": 300.0}, "dlcc.m_max", "must exceed m_min = 300 kg, found 200"),
        ({"method": "newton"}, "dlcc.method", "must be one of bisection, scan; found 'newton'"),
        ({"controller": "computed_torque", "feedforward": False}, "controller.feedforward",
         "applies to ghjb, lqr"),
        ({"stall_torque": None}, "motors", "give both stall_torque and no_load_speed"),
        ({"redundancy__L0": "far"}, "redundancy.L0", "must be a number"),
        ({"domain": [[-1.0, float("inf")]] * 4}, "controller.domain", "must be finite"),
    ],
)
def test_overrides_follow_the_file_rules(planar_scenario, changes, field, message):
    with pytest.raises(ScenarioError) as info:
        planar_scenario.with_overrides(**changes)
    assert info.value.field == field and message in info.value.message
    assert str(info.value).startswith(f"{planar_scenario.source}: [{field}] ")


def test_overrides_by_flat_or_dotted_name(planar_scenario):
    sc = planar_scenario.with_overrides(**{"redundancy.L0": 0.5, "precision": 0.5, "kd": 3.0,
                                           "controller": "computed_torque"})
    assert sc.L0 == 0.5 and sc.spec.dlcc.precision == 0.5 and sc.kd == 3.0
    assert sc.with_overrides(kd=None).kd is None  # None: back to the default
    assert planar_scenario.L0 == 0.4
    with pytest.raises(ScenarioError, match=r"unknown scenario field.*precison.*valid: name"):
        planar_scenario.with_overrides(precison=0.5)
    with pytest.raises(ScenarioError, match="unknown key; valid keys here"):
        planar_scenario.with_overrides(**{"dlcc.precison": 0.5})


def test_content_hash_is_the_sha256_of_the_canonical_table(planar_scenario):
    sc = planar_scenario
    shaping = {k: v for k, v in sc.to_table().items() if k not in ("scenario", "paper")}
    text = json.dumps(json.loads(canonical_json(shaping)), sort_keys=True,
                      separators=(",", ":"))
    assert "1.0" in text and ": " not in text and '"dlcc":{"dt":"auto"' in text
    assert sc.content_hash() == hashlib.sha256(text.encode()).hexdigest()
    # the name, the description and the paper's values do not change a result
    same = sc.with_overrides(name="other", description="x", paper={"dlcc_kg": 1.0})
    assert same.content_hash() == sc.content_hash() and same.spec != sc.spec
    # integers and floats are one value; a changed value is another content
    assert content_hash({"a": [1, 2]}) == content_hash({"a": [1.0, 2.0]})
    assert content_hash({"a": True}) != content_hash({"a": 1})
    assert sc.with_overrides(tolerance=0.02).content_hash() != sc.content_hash()
    assert sc.with_overrides(tolerance=0.01).content_hash() == sc.content_hash()
    assert Table({"x": 1}) == Table({"x": 1.0}) == {"x": 1} and hash(Table({"x": 1})) == hash(
        Table({"x": 1.0}))


MOTION_CHANGES = {
    "L0": 0.6,
    "ee_frame": "link2",
    "base": "fixed",
    "axis": "y",
    "locked_joints": {"joint1": 0.0},
    "q0": {"joint2": 1.0},
    "task_axes": ["x", "z"],
    "base_path_coordinates": ["x_f"],
    "extra_locks": {"theta0": 0.0},
    "nonholonomic": "none",
    "motion_dt": 0.01,
    "trajectory.side": 0.9,
    "robot": "other.urdf",
}
NOT_MOTION = {"tolerance": 0.02, "controller": "lqr", "stall_torque": [1.0, 1.0],
              "precision": 0.5, "payload_aware": False, "dt": 0.001, "name": "other"}


@pytest.mark.parametrize("name", sorted(MOTION_CHANGES))
def test_motion_spec_changes_with_what_shapes_the_motion(planar_scenario, name):
    from dlcc_pin.sweep import apply_variant

    value = MOTION_CHANGES[name]
    if name.startswith("trajectory."):
        changes = {"trajectory": {name.split(".", 1)[1]: value}}
    elif name == "nonholonomic":
        changes = {"nonholonomic": value, "L0": 0.0}
    else:
        changes = {name: value}
    variant = apply_variant(planar_scenario, changes)
    assert variant.motion_spec() != planar_scenario.motion_spec()
    assert variant.motion_spec().content_hash() != planar_scenario.motion_spec().content_hash()


def test_motion_spec_ignores_the_rest(planar_scenario):
    variant = planar_scenario.with_overrides(**NOT_MOTION)
    assert variant.motion_spec() == planar_scenario.motion_spec()
    assert hash(variant.motion_spec()) == hash(planar_scenario.motion_spec())
    assert variant.motion_spec().content_hash() == planar_scenario.motion_spec().content_hash()
    assert len({variant.motion_spec(), planar_scenario.motion_spec()}) == 1


def test_free_form_values_are_kept(planar_scenario):
    """[paper] is free-form: a TOML date or a nested table is kept (and hashed as text)."""
    import datetime

    when = datetime.date(2024, 1, 1)
    sc = planar_scenario.with_overrides(paper={"published": when, "cases": {"planar": 5.04}})
    assert sc.paper["published"] == when and sc.paper["cases"] == {"planar": 5.04}
    assert '"published":"2024-01-01"' in sc.spec.canonical_json()
