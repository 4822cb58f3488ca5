"""Controllers own their [controller] keys (issue 21, item 2).

The example of docs/extending.md ("Adding a controller") is run as it is written there: a
controller registered from outside the package with a key of its own is valid in a scenario, its
key reaches it, a key of another type is refused with the type's keys listed, only the type's
keys enter the content hash, and an override that changes the type drops the old type's keys.
Reference for the example's command: the feed-forward of the design model (inverse dynamics
along the desired motion) times the gain.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.controllers import CONTROLLERS
from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import build_study, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
SECTION = DOC[DOC.index("## Adding a controller"):DOC.index("## Adding a trajectory kind")]
BLOCK = re.search(r"```python\n(.*?)```", SECTION, flags=re.S).group(1)

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.test_scenario_registry import ARM  # the fixed-base two-link arm
except ImportError:  # plain `pytest`: tests/ itself is on sys.path
    from test_scenario_registry import ARM


@pytest.fixture
def docs_controller():
    namespace: dict = {}
    exec(compile(BLOCK, "docs/extending.md", "exec"), namespace)  # registers it
    yield namespace["FeedforwardOnly"]
    CONTROLLERS.unregister("feedforward_only")


def _scenario(**controller):
    data = copy.deepcopy(ARM)
    data["controller"] = {"type": "feedforward_only", **controller}
    return parse_scenario(data, source="x.toml")


def test_the_docs_controller_reads_its_own_key(docs_controller):
    sc = _scenario(gain=0.9)
    assert sc.spec.controller.extra == {"gain": 0.9}
    study = build_study(sc)
    ctrl = study.problem.controller_for(study.empty)
    assert isinstance(ctrl, docs_controller) and ctrl.gain == 0.9
    times = study.motion.t[:5]
    ctrl.prepare(times, study.empty)
    np.testing.assert_allclose(ctrl.command(3, np.zeros(4)),
                               0.9 * study.empty.feedforward(times)[3], rtol=1e-14)
    assert _scenario().spec.controller.extra == {"gain": 1.0}  # its default
    run = study.problem.simulate(0.0, stop_on_violation=False)  # the loop runs it too
    np.testing.assert_allclose(run.tau_cmd[0], 0.9 * study.empty.feedforward(run.t[:1])[0])


def test_its_key_is_checked_and_other_types_keys_are_refused(docs_controller):
    with pytest.raises(ScenarioError, match=r"\[controller.gain\] must be a number"):
        _scenario(gain="high")
    with pytest.raises(ScenarioError, match=r"\[controller.Q\] feedforward_only does not read "
                                            r"this key.*the keys of feedforward_only: .*gain"):
        _scenario(Q=1.0)
    with pytest.raises(ScenarioError, match=r"\[controller.gian\] unknown key; valid keys "
                                            r"here: .*gain"):
        _scenario(gian=1.0)


def test_computed_torque_refuses_the_ghjb_keys_and_hashes_only_its_own():
    sc = load_scenario(ROOT / "scenarios" / "planar_square.toml")
    with pytest.raises(ScenarioError, match=r"\[controller.basis_degrees\] computed_torque "
                                            r"does not read this key"):
        sc.with_overrides(**{"controller.type": "computed_torque",
                             "controller.basis_degrees": [2]})
    ct = sc.with_overrides(controller="computed_torque")  # the type changed: Q, R... dropped
    table = ct.spec.controller.to_table()
    assert "Q" not in table and "basis_degrees" not in table and table["kp"] == 400.0
    assert ct.with_overrides(kp=400.0).content_hash() == ct.content_hash()
    lqr = sc.with_overrides(controller="lqr")  # the LQR reads Q and R: kept
    assert lqr.spec.controller.Q == sc.spec.controller.Q
    assert "basis_degrees" not in lqr.spec.controller.to_table()
    # a GHJB key that does not change the computed-torque design does not change its hash
    # either: another type's defaults are not in it
    ghjb_changed = sc.with_overrides(**{"controller.tol": 0.05}).with_overrides(
        controller="computed_torque")
    assert ghjb_changed.content_hash() == ct.content_hash()
