"""A GHJB design on a robot reports whether its integrals converged (issue 20, item 4).

Reference: the Galerkin solve repeated on other quadrature rules for the same controller
(dlcc_pin.ghjb.converge_quadrature, itself tested on the Riccati solution and on a fine Gauss
rule in tests/test_ghjb.py); here, that every shipped design is converged by that measure,
that an unconverged one warns and says so in result.json, and that the chosen default rule
(the Smolyak grid on the 9-state designs) agrees with a much finer rule where Sobol does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.errors import QuadratureWarning
from dlcc_pin.ghjb import _policy_coefficients
from dlcc_pin.quadrature import QuadratureSpec
from dlcc_pin.scenario import build_study, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _controller(name: str, **overrides):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    study = build_study(sc.with_overrides(**overrides) if overrides else sc)
    return study, study.problem.controller_for(study.empty)


@pytest.mark.parametrize("name", ["planar_square", "ur5_rail", "puma_track", "panda_diff_drive"])
def test_shipped_designs_report_converged_integrals(name):
    _, ctrl = _controller(name)
    checks = ctrl.describe()["quadrature_check"]
    assert len(checks) == len(ctrl.solutions) and all(c["converged"] for c in checks)
    assert all(c["differences"][-1] <= c["tol"] for c in checks)


def test_the_default_rule_agrees_with_a_finer_one_where_sobol_does_not():
    """ur5_rail, 9 states, with the weights it shipped with when Sobol was the default
    (Q = 1, R = 1e-4): the design's last solve on 8192 Sobol points and on the Smolyak grid one
    level up; the default rule (Smolyak, 5965 nodes) is within 1e-6 of the finer Smolyak grid,
    while 8192 Sobol points (the earlier default) are 10 % off it (23 % measured)."""
    _, ctrl = _controller("ur5_rail", Q=1.0, R=1e-4)
    sol = ctrl.solutions[0]
    p = sol.problem
    assert sol.rule.kind == "sparse"

    def on(spec):
        return _policy_coefficients(p, sol.history[-2], None, spec.rule(p.low, p.high, 2), 1e12)

    finer = on(QuadratureSpec(kind="sparse", level=sol.rule.level + 1))
    sobol = on(QuadratureSpec(kind="sobol", n_points=2**13))
    scale = np.abs(finer).max()
    assert np.abs(sol.coefficients - finer).max() <= 1e-6 * scale
    assert np.abs(sobol - finer).max() >= 0.1 * scale


def test_an_unconverged_design_warns_and_says_so():
    with pytest.warns(QuadratureWarning, match="NOT converged"):
        _, ctrl = _controller("ur5_rail", quadrature="sobol", Q=1.0, R=1e-4,
                              **{"controller.quadrature_max_nodes": 8192})
    check = ctrl.describe()["quadrature_check"][0]
    assert check["converged"] is False and check["used_nodes"] == 8192
    assert "beyond the budget" in check["note"]


def test_the_check_can_be_turned_off():
    _, ctrl = _controller("ur5_rail", **{"controller.quadrature_check": False})
    assert ctrl.describe()["quadrature_check"] == [None]


# --- recovery from a lost admissibility (issue 20, item 5) ------------------------------------

WIDE = [[-0.2, 0.2], [-0.2, 0.2], [-1.0, 1.0], [-1.0, 1.0]]


def _planar(**overrides):
    sc = load_scenario(SCENARIOS / "planar_square.toml").with_overrides(
        payload_aware=True, domain=WIDE, **overrides)
    study = build_study(sc)
    return study, study.empty.with_robot(study.empty.robot.with_payload(5.0))


def test_a_design_that_loses_admissibility_is_redone_on_a_smaller_box_and_says_so():
    """The planar case, payload-aware at 5 kg on a +-0.2 rad, +-1 rad/s box: V^(k) turns
    negative on average (u^(k) not admissible on the whole box); on the box halved the design
    converges, and the design records the failure, the scale and the box it used."""
    study, plant = _planar()
    ctrl = study.problem.controller_for(plant)
    rec = ctrl.describe()["recovery"][0]
    assert rec is not None and rec["box_scale"] == 0.5
    assert "negative on average" in rec["failure"]
    np.testing.assert_allclose(rec["box"], 0.5 * np.array(WIDE))
    np.testing.assert_allclose(ctrl.solutions[0].problem.high, 0.5 * np.array(WIDE)[:, 1])
    assert ctrl.solutions[0].converged
    assert any("shrunk x0.5" in line for line in ctrl.design_report())


def test_without_recovery_the_failure_is_the_answer():
    from dlcc_pin.errors import DivergenceError

    study, plant = _planar(**{"controller.recover": False})
    with pytest.raises(DivergenceError, match="negative on average"):
        study.problem.controller_for(plant)


def test_a_recovery_that_fails_everywhere_lists_what_it_tried():
    from dlcc_pin.errors import DivergenceError

    study, plant = _planar(**{"controller.max_iter": 1, "controller.tol": 1e-12})
    with pytest.raises(DivergenceError, match=r"recovery: the box shrunk by x0\.5, x0\.25, "
                                              r"x0\.125 failed as well"):
        study.problem.controller_for(plant)


# --- a box from the motion (issue 20, item 2) ------------------------------------------------


def test_a_box_from_the_motion_is_the_lqr_starts_error_envelope_times_the_margin():
    """planar_square, domain = "motion": the box is 3 x the largest error of each state of the
    LQR start (same weights, designed once) along the motion at 0 kg and at half the open-loop
    bound, recomputed here from two plain LQR runs of the scenario."""
    sc = load_scenario(SCENARIOS / "planar_square.toml")
    study = build_study(sc.with_overrides(domain="motion"))
    ctrl = study.problem.controller_for(study.empty)
    source = ctrl.describe()["domain_source"]
    assert source["source"] == "motion" and source["margin"] == 3.0
    lqr = build_study(sc.with_overrides(controller="lqr"), motion=study.motion)
    half = 0.5 * lqr.problem.open_loop_bound().mass_kg
    assert source["payloads_kg"] == [0.0, pytest.approx(half)]
    envelope = np.zeros(4)
    for m in (0.0, half):
        run = lqr.problem.simulate(m, stop_on_violation=False)
        err = np.abs(run.x - lqr.empty.desired_state(run.t)[0]).max(axis=0)
        envelope = np.maximum(envelope, err)
    np.testing.assert_allclose(source["envelope"], envelope, rtol=1e-12)
    want = np.maximum(3.0 * envelope, 1e-4)
    for rows in (slice(0, 2), slice(2, 4)):
        want[rows] = np.maximum(want[rows], 0.1 * want[rows].max())
    np.testing.assert_allclose(ctrl.domain[:, 1], want, rtol=1e-12)
    np.testing.assert_allclose(ctrl.domain[:, 0], -want, rtol=1e-12)


def test_a_box_from_the_motion_is_checked_like_every_key():
    from dlcc_pin.errors import ScenarioError

    sc = load_scenario(SCENARIOS / "planar_square.toml")
    with pytest.raises(ScenarioError, match="domain_frame"):
        sc.with_overrides(domain="motion", domain_frame="absolute")
    with pytest.raises(ScenarioError, match="domain_margin"):
        sc.with_overrides(domain="motion", **{"controller.domain_margin": -1.0})
    with pytest.raises(ScenarioError, match='must be "motion" or a list'):
        sc.with_overrides(domain="measured")
