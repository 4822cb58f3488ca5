"""Registries: a controller or a trajectory kind registered from outside the package (here, this
test module) becomes valid in a scenario, in the command line's choices and in the error
message that lists the valid names; the lists the parser and the docs use are the registries'.

The study built here is the fixed-base two-link arm (n_s = 2, a 1 s line on a 50 ms grid), so
the module stays well under a second or two.
"""

from __future__ import annotations

import copy
import re
import sys
import types
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from dlcc_pin import cli
from dlcc_pin.constraints import CONSTRAINT_KINDS, NoSlip, nonholonomic_kinds
from dlcc_pin.controllers import CONTROLLERS, Controller, LqrController
from dlcc_pin.errors import ScenarioError
from dlcc_pin.registry import Registry
from dlcc_pin.scenario import build_study, parse_scenario
from dlcc_pin.trajectory import TRAJECTORY_KINDS, Hold, StraightLine

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "robots" / "planar_mobile_manipulator.urdf"

ARM = {
    "robot": {
        "urdf": str(ROBOT),
        "base": "fixed",
        "initial_configuration": {"joint1": 0.0, "joint2": 1.5707963267948966},
    },
    "task": {
        "axes": ["x", "y"],
        "trajectory": {"type": "straight_line", "start": [0.5, 0.5], "end": [0.6, 0.4],
                       "duration": 1.0},
    },
    "dlcc": {"tolerance": 0.01, "motion_dt": 0.05},
}


class FeedforwardOnly(Controller):
    """Open loop: the inverse-dynamics feed-forward alone (u = u_ff), a controller of the
    simplest kind."""

    name = "feedforward_only"

    @classmethod
    def from_spec(cls, spec, design):
        return cls(design, feedforward=spec.feedforward)

    def command(self, k, x, plant=None):
        return self._u_ff[k]


@dataclass(frozen=True)
class HoldHere(Hold):
    """The trajectory kind ``hold_here``: stand still at ``point`` for ``duration``."""

    kind: ClassVar[str] = "hold_here"
    scenario_keys: ClassVar[dict] = {"point": "point", "duration": "T"}


@pytest.fixture
def registered():
    CONTROLLERS.register("feedforward_only", FeedforwardOnly)
    TRAJECTORY_KINDS.register(HoldHere.kind, HoldHere)
    yield
    CONTROLLERS.unregister("feedforward_only")
    TRAJECTORY_KINDS.unregister(HoldHere.kind)


def _with(**tables):
    data = copy.deepcopy(ARM)
    for name, table in tables.items():
        data.setdefault(name, {}).update(table)
    return data


def test_unregistered_names_are_refused_with_the_list():
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_with(controller={"type": "feedforward_only"}), source="x.toml")
    assert info.value.field == "controller.type"
    assert info.value.message == (
        "must be one of ghjb, lqr, computed_torque; found 'feedforward_only'")


def test_registered_controller_is_a_scenario_value_and_a_cli_choice(registered, capsys):
    sc = parse_scenario(_with(controller={"type": "feedforward_only"}), source="x.toml")
    assert sc.controller == "feedforward_only"
    study = build_study(sc)
    ctrl = study.controller_factory(study.empty)
    assert isinstance(ctrl, FeedforwardOnly)
    # its command is the feed-forward of the design model, whatever the state
    times = study.motion.t[:3]
    ctrl.prepare(times)
    x = np.zeros(2 * study.empty.m)
    assert np.array_equal(ctrl.command(1, x), study.empty.feedforward(times)[1])
    # the command line accepts it, and lists it when refusing a wrong name
    args = cli._parser().parse_args(["run", "--controller", "feedforward_only"])
    assert args.controller == "feedforward_only"
    with pytest.raises(SystemExit):
        cli._parser().parse_args(["run", "--controller", "nope"])
    assert "feedforward_only" in capsys.readouterr().err
    # the parser's error lists it too
    with pytest.raises(ScenarioError, match="feedforward_only; found 'nope'"):
        parse_scenario(_with(controller={"type": "nope"}))


def test_registered_trajectory_kind_builds_in_a_scenario(registered):
    table = {"type": "hold_here", "point": [0.5, 0.5], "duration": 1.0}
    sc = parse_scenario(_with(task={"trajectory": table}), source="x.toml")
    study = build_study(sc)
    traj = study.task.trajectory
    assert isinstance(traj, HoldHere) and traj.duration == 1.0
    # the desired motion holds the arm still at its initial configuration
    assert np.allclose(study.motion.qdot, 0.0, atol=1e-9)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_with(task={"trajectory": {"type": "spiral"}}), source="x.toml")
    assert info.value.field == "task.trajectory.type"
    assert info.value.message.endswith("hold_here; found 'spiral'")
    # its own keys, not the class's arguments, are the valid parameters
    bad = {"type": "hold_here", "point": [0.5, 0.5], "T": 1.0}
    with pytest.raises(ScenarioError, match="missing parameter 'duration' for a hold_here"):
        build_study(parse_scenario(_with(task={"trajectory": bad}), source="x.toml"))


def test_registries_list_the_built_in_parts():
    assert CONTROLLERS.names() == ("ghjb", "lqr", "computed_torque")
    assert CONTROLLERS.get("lqr") is LqrController
    assert TRAJECTORY_KINDS.names() == (
        "polyline", "straight_line", "arc_length", "arc", "circle", "planar_square",
        "puma_line")
    assert TRAJECTORY_KINDS.get("straight_line") is StraightLine
    assert CONSTRAINT_KINDS.names() == (
        "frame_task", "coordinate_path", "joint_path", "differential_drive")
    assert nonholonomic_kinds() == ("differential_drive",)
    assert CONSTRAINT_KINDS.get("differential_drive") is NoSlip


def test_registry_lazy_entry_and_error():
    reg: Registry[type] = Registry("thing")
    reg.register("decimal", lazy="decimal:Decimal")
    reg.register("frac", lazy="fractions:Fraction")
    assert reg.names() == ("decimal", "frac") and "frac" in reg and len(reg) == 2
    import fractions

    assert reg.get("frac") is fractions.Fraction
    with pytest.raises(ScenarioError) as info:
        reg.get("nope", "a.b", "s.toml")
    assert str(info.value) == "s.toml: [a.b] must be one of decimal, frac; found 'nope'"
    with pytest.raises(ValueError):
        reg.register("", int)


def test_docs_list_the_registered_names():
    """docs/scenario.md's controller types, nonholonomic kinds and trajectory sections are the
    registries' names (tests/test_scenario_doc.py checks each key)."""
    doc = (ROOT / "docs" / "scenario.md").read_text()
    ghjb_row = '| `type` | string | `"ghjb"`'
    row = next(line for line in doc.splitlines() if line.startswith(ghjb_row))
    assert re.findall(r'`"([a-z_]+)"`', row.split("|")[5]) == list(CONTROLLERS.names())
    row = next(line for line in doc.splitlines() if line.startswith("| `nonholonomic` |"))
    assert re.findall(r'`"([a-z_]+)"`', row.split("|")[5]) == ["none", *nonholonomic_kinds()]
    kinds = re.findall(r'^### `type = "([a-z_]+)"`$', doc, re.MULTILINE)
    assert len(kinds) == len(set(kinds)) and set(kinds) == set(TRAJECTORY_KINDS.names())


def test_extending_doc_examples_register_their_parts():
    """The Python blocks of docs/extending.md run as written and register what they say."""
    text = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```$", text, re.MULTILINE | re.DOTALL)
    assert len(blocks) == 3
    added = {CONTROLLERS: "feedforward_only", TRAJECTORY_KINDS: "hold_here",
             CONSTRAINT_KINDS: "my_drive"}
    module = types.ModuleType("extending_doc")  # dataclasses look their module up
    sys.modules[module.__name__] = module
    try:
        for block in blocks:
            exec(compile(block, "docs/extending.md", "exec"), module.__dict__)
        for registry, name in added.items():
            assert name in registry
        assert "my_drive" in nonholonomic_kinds()
        sc = parse_scenario(_with(task={"trajectory": {"type": "hold_here", "point": [0.5, 0.5],
                                                         "duration": 1.0}},
                                  controller={"type": "feedforward_only"}))
        assert sc.controller == "feedforward_only" and sc.task_trajectory.type == "hold_here"
    finally:
        del sys.modules[module.__name__]
        for registry, name in added.items():
            registry.unregister(name)
