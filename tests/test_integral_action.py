"""Integral action designed once (dlcc_pin.controllers.IntegralAction) and the payload
identified at rest (dlcc_pin.dlcc.identify_payload).

References, each independent of what it checks:
* the augmented LQR gain against scipy's Riccati solution of the augmented linear system built
  here by hand ([[A, 0], [I 0, 0]], [B; 0], blkdiag(Q, Q_qq / T_i^2));
* the fast loop with integral states against the plain loop of tests/reference/closed_loop.py
  (numpy per stage, ``Controller.command``, its settled start from scipy's root finder): same
  step, 1e-12 on states [rad, m, rad/s, rad s], 1e-9 N m on torques;
* the settled start against the plant's inverse dynamics at t = 0 (1e-8 N m);
* anti-windup: a clipped joint's integrator holds (exactly), and without the clamp it winds up;
* the identified payload against the true mass (1e-9 relative) and against 0 on a horizontal
  arm whose joints gravity does not load.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from dlcc_pin.controllers import (
    ComputedTorqueController,
    IntegralAction,
    LqrController,
    linearize_error_dynamics,
)
from dlcc_pin.dlcc import identify_payload
from dlcc_pin.errors import ControllerError, ProblemDefinitionError, ScenarioError
from dlcc_pin.motor import MotorEnvelope
from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.simulate import simulate

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.closed_loop import reference_simulate
except ImportError:  # plain `pytest`: tests/ itself is on sys.path
    from reference.closed_loop import reference_simulate

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

TRAJ_TOL = 1e-12
TORQUE_TOL = 1e-9


@pytest.fixture(scope="module")
def ur5():
    """ur5_rail as shipped: GHJB designed once with integral action (the default)."""
    return build_study(load_scenario(SCENARIOS / "ur5_rail.toml"))


def _plant(study, mass):
    return study.empty.with_robot(study.empty.robot.with_payload(mass))


def test_augmented_lqr_gain_is_the_riccati_solution_of_the_augmented_system(ur5):
    integral = IntegralAction(time=0.05)
    ctrl = LqrController(ur5.empty, 1.0, 1e-4, integral=integral)
    A, B = linearize_error_dynamics(ur5.empty, 0.0)
    n, m = B.shape
    A3 = np.block([[A, np.zeros((n, m))], [np.eye(m), np.zeros((m, n))]])
    B3 = np.vstack([B, np.zeros((m, m))])
    Q3 = np.diag([1.0] * n + [1.0 / 0.05**2] * m)
    R = 1e-4 * np.eye(m)
    P = scipy.linalg.solve_continuous_are(A3, B3, Q3, R)
    K = np.linalg.solve(R, B3.T @ P)
    assert ctrl.gains[0].shape == (m, n + m)
    assert np.allclose(ctrl.gains[0], K, rtol=1e-8, atol=1e-8 * np.abs(K).max())
    eig = np.linalg.eigvals(A3 - B3 @ ctrl.gains[0])
    assert np.all(eig.real < 0)


@pytest.mark.parametrize("kind", ["ghjb", "lqr", "computed_torque"])
def test_fast_loop_with_integral_states_equals_the_plain_loop(ur5, kind):
    sc = ur5.scenario.with_overrides(controller=kind)
    study = build_study(sc, motion=ur5.motion)
    plant = _plant(study, 6.0)
    ctrl = study.problem.controller_for(plant)
    assert ctrl.integral is not None and ctrl.n_int == plant.m
    fast = simulate(plant, ctrl, study.motors, study.task, tolerance=0.005, dt=0.002,
                    duration=0.4, stop_on_violation=False)
    ref = reference_simulate(plant, ctrl, study.motors, study.task, tolerance=0.005, dt=0.002,
                             duration=0.4, stop_on_violation=False)
    assert fast.integral is not None and fast.integral.shape == (len(fast.t), plant.m)
    assert np.max(np.abs(fast.x - ref.x)) < TRAJ_TOL
    assert np.max(np.abs(fast.integral - ref.integral)) < TRAJ_TOL
    assert np.max(np.abs(fast.tau - ref.tau)) < TORQUE_TOL
    assert np.max(np.abs(fast.tau_cmd - ref.tau_cmd)) < TORQUE_TOL
    assert fast.feasible == ref.feasible


def test_settled_start_holds_the_payload_at_t0(ur5):
    plant = _plant(ur5, 5.0)
    ctrl = ur5.problem.controller_for(plant)
    run = simulate(plant, ctrl, ur5.motors, ur5.task, tolerance=0.005, duration=0.2,
                   stop_on_violation=False)
    x0 = plant.desired_state(0.0)[0]
    terms = plant.terms(0.0, x0)
    qdd = plant.motion.sample(0.0)[2][plant.idx_nr]
    need = terms.M_nn @ qdd + terms.h_n
    assert np.max(np.abs(run.tau_cmd[0] - need)) < 1e-8 * max(1.0, np.abs(need).max())
    # settled, the arm starts on its path; started empty, it sags under the 5 kg
    zero = ctrl.__class__.__new__(ctrl.__class__)
    zero.__dict__.update(ctrl.__dict__)
    zero.integral = IntegralAction(ctrl.integral.time, "zero", ctrl.integral.anti_windup)
    zero._times = None
    sag = simulate(plant, zero, ur5.motors, ur5.task, tolerance=0.005, duration=0.2,
                   stop_on_violation=False)
    assert np.allclose(sag.integral[0], 0.0)
    assert run.tracking_error[:20].max() < 0.1 * sag.tracking_error[:20].max()


def test_a_clipped_joint_does_not_wind_up(ur5):
    weak = MotorEnvelope(ur5.motors.stall_torque * 0.5, ur5.motors.no_load_speed,
                         ur5.motors.names)
    plant = _plant(ur5, 8.0)
    runs = {}
    for scheme in ("clamp", "none"):
        ctrl = LqrController(ur5.empty, 1.0, 1e-4, integral=IntegralAction(0.02, "zero", scheme))
        runs[scheme] = simulate(plant, ctrl, weak, ur5.task, tolerance=0.005, dt=0.001,
                                duration=1.0, stop_on_violation=False, divergence_error=10.0)
    clamp = runs["clamp"]
    clipped = np.abs(clamp.tau_cmd - clamp.tau) > 1e-9
    assert clipped.any(), "the test needs a saturated run"
    # over consecutive steps both clipped (at the step and at the next), the integral holds
    # up to what the stages between them, unclipped at times, added: far less than unclamped
    dz_clamp = np.abs(np.diff(clamp.integral, axis=0))
    both = clipped[:-1] & clipped[1:]
    dz_none = np.abs(np.diff(runs["none"].integral, axis=0))
    assert dz_clamp[both].sum() < 0.5 * dz_none[both].sum()
    assert np.abs(clamp.integral).max() < np.abs(runs["none"].integral).max()


def test_pid_stability_condition_is_checked(ur5):
    with pytest.raises(ControllerError, match="kd > 1 / T_i"):
        ComputedTorqueController(ur5.empty, kp=400.0, integral=IntegralAction(0.02))
    ComputedTorqueController(ur5.empty, kp=400.0, integral=IntegralAction(0.1))


@pytest.mark.parametrize(
    "field, value",
    [("integral_start", "warm"), ("anti_windup", "back"), ("integral_time", -1.0),
     ("integral", "yes"), ("design", "psychic"), ("identification_error", -2.0)],
)
def test_bad_integral_keys_name_the_field(field, value):
    sc = load_scenario(SCENARIOS / "planar_square.toml")
    with pytest.raises(ScenarioError, match=field):
        sc.with_overrides(**{f"controller.{field}": value})


def test_integral_action_options_are_validated():
    with pytest.raises(ProblemDefinitionError, match="integral_time"):
        IntegralAction(time=0.0)
    with pytest.raises(ProblemDefinitionError, match="anti_windup"):
        IntegralAction(anti_windup="sometimes")


def test_identified_payload_is_the_true_mass_on_the_nominal_model(ur5):
    for mass in (0.5, 3.0, 12.0):
        got = identify_payload(ur5.empty, _plant(ur5, mass))
        assert got == pytest.approx(mass, rel=1e-9)
        assert identify_payload(ur5.empty, _plant(ur5, mass), 0.1) == pytest.approx(1.1 * mass)


def test_horizontal_arm_payload_is_not_identifiable_at_rest(planar_study):
    plant = planar_study.empty.with_robot(planar_study.empty.robot.with_payload(3.0))
    assert identify_payload(planar_study.empty, plant) == 0.0


def test_identified_design_mode_uses_the_identified_feedforward(ur5):
    sc = ur5.scenario.with_overrides(**{"controller.design": "identified",
                                        "controller.identification_error": 0.05})
    study = build_study(sc, motion=ur5.motion)
    plant = _plant(study, 4.0)
    ctrl = study.problem.controller_for(plant)
    assert ctrl.describe()["feedforward_payload_kg"] == pytest.approx(4.2)
    assert study.problem.design_mode()["design"] == "identified"
    once = study.problem._designed_once()
    assert ctrl.feedforward_model is not once.design  # the feedback's model is untouched
    assert once.feedforward_model is once.design
    with pytest.raises(ScenarioError, match="design"):
        ur5.scenario.with_overrides(**{"controller.design": "identified",
                                       "controller.payload_aware": True})


def test_a_box_of_the_errors_alone_gets_the_integrals_rows():
    """ur5_rail (3 joints, 9 states with integral action): a 6-pair box is completed with
    z_i in +- (its position half-width) T_i; 9 pairs are taken as given; 5 are refused, saying
    which counts are accepted."""
    sc = load_scenario(SCENARIOS / "ur5_rail.toml")
    box = [[-0.02, 0.02], [-0.03, 0.01], [-0.04, 0.04], [-0.2, 0.2], [-0.2, 0.2], [-0.2, 0.2]]
    study = build_study(sc.with_overrides(domain=box, **{"controller.integral_time": 0.05}))
    ctrl = study.problem.controller_for(study.empty)
    np.testing.assert_allclose(ctrl.domain[:6], box)
    np.testing.assert_allclose(ctrl.domain[6:], [[-0.001, 0.001], [-0.001, 0.001],
                                                 [-0.002, 0.002]], rtol=1e-12)
    full = [*box, [-0.01, 0.01], [-0.01, 0.01], [-0.01, 0.01]]
    study = build_study(sc.with_overrides(domain=full))
    np.testing.assert_allclose(study.problem.controller_for(study.empty).domain, full)
    with pytest.raises(ControllerError, match=r"expected 9 \(low, high\) pairs \(or 6"):
        study = build_study(sc.with_overrides(domain=box[:5]))
        study.problem.controller_for(study.empty)
