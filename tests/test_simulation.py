"""Closed-loop runs (paper Eq. 31-33) re-checked from their recorded arrays.

The recorded full-load run of a real DLCC search (``planar_result``, LQR) is checked sample by
sample against quantities recomputed here from the recorded q, v and the scenario's own data:

- no-slip (paper Eq. 36, written out): |J_c v| < 1e-9 m/s;
- tracking (Eq. 31): the error recomputed from forward kinematics and the task trajectory
  (paper_paths.planar_square_case, evaluated afresh), <= alpha at every sample;
- motor envelope (Eq. 32) from the scenario's stall torques and no-load speeds at the recorded
  joint rates: tau_min - 1e-9 <= tau <= tau_max + 1e-9, and the clipping of Eq. 33;
- ee = forward kinematics of q (1e-12 m).

Then a zero-payload run with the exact model and motors that never limit: the error is the
integrator's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.controllers import LqrController
from dlcc_pin.errors import ParameterError, ShapeError
from dlcc_pin.motor import MotorEnvelope
from dlcc_pin.simulate import SimulationOptions, options_with, simulate
from tests.reference import paper_paths as pp

NR = [3, 4]
L0 = pp.PLANAR_L0
ENVELOPE_TOL = 1e-9  # [N m]


@pytest.fixture(scope="module")
def full_load(planar_result):
    return planar_result.full_load


@pytest.fixture(scope="module", params=["full_load", "no_load"])
def run(request, planar_result):
    return getattr(planar_result, request.param)


@pytest.fixture(scope="module")
def envelope(planar_scenario):
    """(tau_s, slope) of paper Eq. 32 from the scenario's motor data [N m, N m s / rad]."""
    ts = np.array(planar_scenario.stall_torque)
    wn = np.array(planar_scenario.no_load_speed)
    return ts, ts / wn


@pytest.fixture(scope="module")
def zero_run(planar_study):
    """Empty robot, controller designed on it (exact model), motors that never limit."""
    empty = planar_study.empty
    motors = MotorEnvelope([1e6, 1e6], [1e6, 1e6], ("joint1", "joint2"))
    ctrl = LqrController(empty, 1.0, 1e-4)
    return simulate(empty, ctrl, motors, planar_study.task, tolerance=0.01, dt=0.002)


def test_run_shapes_and_status(run, planar_result):
    K = len(run.t)
    assert run.completed and run.feasible and run.violation is None
    assert run.t[-1] == pytest.approx(12.0, abs=1e-9)
    for name, width in [("q", 5), ("v", 5), ("q_des", 5), ("v_des", 5), ("x", 4)]:
        assert getattr(run, name).shape == (K, width), name
    for name in ("tau", "tau_cmd", "tau_min", "tau_max"):
        assert getattr(run, name).shape == (K, 2), name
    assert run.ee.shape == run.ee_des.shape == (K, 3)
    assert run.base_forces.shape == (K, 3)
    assert run.tracking_error.shape == (K,)
    assert run.joint_names == ("joint1", "joint2")
    assert run.tolerance_m == planar_result.tracking_tolerance_m


def test_no_slip_holds_on_recorded_run(run):
    """|xdot_f sin th - ydot_f cos th + L0 thdot| < 1e-9 m/s with the recorded q, v."""
    th = run.q[:, 2]
    res = run.v[:, 0] * np.sin(th) - run.v[:, 1] * np.cos(th) + L0 * run.v[:, 2]
    assert np.max(np.abs(res)) < 1e-9


def test_tracking_error_recomputed(run, planar_study):
    """tracking_error = ||X_d(t) - X(q(t))|| (Eq. 31) with X_d evaluated afresh from the paper
    path and X from forward kinematics of the recorded q: 1e-12 m; <= alpha at every sample;
    ee_des[:, :2] is the target (1e-12)."""
    ee_path, _ = pp.planar_square_case()
    target = ee_path.evaluate(run.t)[0]
    fk = np.array([planar_study.robot.frame_position(q)[:2] for q in run.q])
    err = np.linalg.norm(target - fk, axis=1)
    np.testing.assert_allclose(run.tracking_error, err, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        run.tracking_error,
        np.linalg.norm(run.ee_des[:, :2] - run.ee[:, :2], axis=1),
        rtol=0,
        atol=1e-12,
    )
    np.testing.assert_allclose(run.ee_des[:, :2], target, rtol=0, atol=1e-12)
    assert np.all(run.tracking_error <= run.tolerance_m)
    assert run.max_tracking_error == pytest.approx(err.max(), abs=1e-15)


def test_ee_is_forward_kinematics(run, planar_study):
    """Recorded ee = frame_position(recorded q) to 1e-12 m, and = paper Eq. 35 (1e-12)."""
    fk = np.array([planar_study.robot.frame_position(q) for q in run.q])
    np.testing.assert_allclose(run.ee, fk, rtol=0, atol=1e-12)
    eq35 = pp.two_link_fk(run.q[:, :2], run.q[:, 2], run.q[:, 3], run.q[:, 4])
    np.testing.assert_allclose(run.ee[:, :2], eq35, rtol=0, atol=1e-12)


def test_state_and_desired_consistent(run, planar_study):
    """x = [q_nr, v_nr]; the redundant coordinates follow the desired motion exactly; q_des,
    v_des are the desired motion sampled at t (1e-12)."""
    np.testing.assert_array_equal(run.x, np.hstack([run.q[:, NR], run.v[:, NR]]))
    q, qd, _ = planar_study.motion.sample(run.t)
    np.testing.assert_allclose(run.q_des, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.v_des, qd, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run.q[:, :3], run.q_des[:, :3])
    np.testing.assert_array_equal(run.v[:, :3], run.v_des[:, :3])


def test_torques_within_recomputed_envelope(run, envelope):
    """Paper Eq. 32 from the scenario's (tau_s, omega_nl) at the recorded joint rates equals the
    recorded envelope (1e-12) and holds the applied torques (1e-9 N m); the applied torque is
    the command clipped to it (Eq. 33, 1e-12)."""
    ts, slope = envelope
    rates = run.v[:, NR]
    hi = ts - slope * rates
    lo = -ts - slope * rates
    np.testing.assert_allclose(run.tau_max, hi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.tau_min, lo, rtol=0, atol=1e-12)
    assert np.all(run.tau <= hi + ENVELOPE_TOL)
    assert np.all(run.tau >= lo - ENVELOPE_TOL)
    np.testing.assert_allclose(run.tau, np.clip(run.tau_cmd, lo, hi), rtol=0, atol=1e-12)
    assert np.all(run.torque_margin() >= -ENVELOPE_TOL)


def test_full_load_saturates(full_load, planar_result):
    """The full-load run (above the open-loop bound) really meets the envelope: some commands are
    clipped, so the envelope test above can fail."""
    assert planar_result.dlcc_kg > planar_result.open_loop.mass_kg
    outside = (full_load.tau_cmd > full_load.tau_max + 1e-6) | (
        full_load.tau_cmd < full_load.tau_min - 1e-6
    )
    assert np.any(outside)
    assert full_load.saturated > 0
    assert full_load.payload_kg == planar_result.dlcc_kg


def test_limiting_run_stops_at_first_violation(planar_result):
    """The run at next_infeasible_kg stops at its first tracking violation: the last sample is
    the first one above alpha, and its time is the violation's."""
    run = planar_result.limiting_run
    assert run is not None and not run.feasible and not run.completed
    v = run.violation
    assert v.constraint == "tracking"
    assert v.time == pytest.approx(run.t[-1], abs=1e-12)
    assert run.tracking_error[-1] > run.tolerance_m
    assert np.all(run.tracking_error[:-1] <= run.tolerance_m)
    assert v.value == pytest.approx(run.tracking_error[-1], abs=1e-15)
    assert v.limit == run.tolerance_m


def test_zero_payload_tracks_to_integrator_accuracy(zero_run):
    """Exact model, motors never limiting: no clipping, and the tracking error is the
    integrator's over the whole run, corners included: < 1e-8 m (measured 1e-9 m at dt = 2 ms;
    the brief's bound is 1e-6 m)."""
    assert zero_run.feasible and zero_run.completed
    assert zero_run.saturated == 0.0
    np.testing.assert_array_equal(zero_run.tau, zero_run.tau_cmd)
    assert zero_run.max_tracking_error < 1e-8
    # the state follows the (interpolated) desired state: 1e-8 rad, 1e-5 rad/s (measured 3.5e-9
    # and 3.3e-6: the LQR's fast poles make the velocity error the larger one)
    dev = np.abs(zero_run.x - np.hstack([zero_run.q_des[:, NR], zero_run.v_des[:, NR]]))
    assert np.max(dev[:, :2]) < 1e-8
    assert np.max(dev[:, 2:]) < 1e-5


def test_simulate_checks_its_inputs(planar_study):
    empty = planar_study.empty
    ctrl = LqrController(empty, 1.0, 1e-4)
    three = MotorEnvelope([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    with pytest.raises(ShapeError, match="motor envelope"):
        simulate(empty, ctrl, three, planar_study.task, tolerance=0.01, dt=0.002)
    with pytest.raises(ValueError, match="tolerance"):
        simulate(empty, ctrl, planar_study.motors, planar_study.task, tolerance=0.0, dt=0.002)
    with pytest.raises(ShapeError, match="x0"):
        simulate(
            empty,
            ctrl,
            planar_study.motors,
            planar_study.task,
            tolerance=0.01,
            dt=0.002,
            duration=0.01,
            x0=np.zeros(3),
        )


def test_short_run_from_an_offset_stays_recorded(planar_study):
    """A 0.2 s run starting 4 mrad off on joint1 (~2.8 mm at the hand): the first recorded
    error is the offset's (Eq. 35 by hand) and the run records every step of dt."""
    empty = planar_study.empty
    ctrl = LqrController(empty, 1.0, 1e-4)
    x0 = empty.desired_state(0.0)[0] + np.array([0.004, 0.0, 0.0, 0.0])
    res = simulate(
        empty,
        ctrl,
        planar_study.motors,
        planar_study.task,
        tolerance=0.01,
        dt=0.002,
        duration=0.2,
        x0=x0,
    )
    assert len(res.t) == 101
    q = res.q[0]
    a1 = q[2] + q[3]
    fk = np.array(
        [
            q[0] + 0.5 * math.cos(a1) + 0.5 * math.cos(a1 + q[4]),
            q[1] + 0.5 * math.sin(a1) + 0.5 * math.sin(a1 + q[4]),
        ]
    )
    assert res.tracking_error[0] == pytest.approx(np.linalg.norm(fk - [0.5, 0.5]), abs=1e-12)
    assert res.tracking_error[0] > 1e-3
    assert res.tracking_error[-1] < res.tracking_error[0]  # the feedback pulls it back


@pytest.mark.parametrize(
    "changes, name",
    [
        ({}, "tolerance"),  # required
        ({"tolerance": -1.0}, "tolerance"),
        ({"tolerance": float("nan")}, "tolerance"),
        ({"tolerance": 0.01, "dt": 0.0}, "dt"),
        ({"tolerance": 0.01, "dt": "fast"}, "dt"),
        ({"tolerance": 0.01, "dt_max": -0.001}, "dt_max"),
        ({"tolerance": 0.01, "safety": 0.0}, "safety"),
        ({"tolerance": 0.01, "duration": 0.0}, "duration"),
        ({"tolerance": 0.01, "divergence_error": 0.0}, "divergence_error"),
        ({"tolerance": 0.01, "margin_cap": -2.0}, "margin_cap"),
        ({"tolerance": 0.01, "step": 0.002}, "step"),  # not an option: the valid ones listed
    ],
)
def test_simulation_options_refuse_bad_values(changes, name):
    with pytest.raises(ParameterError, match=rf"^\[{name}\]") as err:
        options_with(SimulationOptions, None, changes)
    assert err.value.field == name
    if name == "step":
        assert "valid: tolerance, dt, dt_max" in str(err.value)


def test_simulation_options_and_keywords_are_the_same_run(planar_study):
    empty = planar_study.empty
    ctrl = LqrController(empty, 1.0, 1e-4)
    args = (empty, ctrl, planar_study.motors, planar_study.task)
    opts = SimulationOptions(tolerance=0.01, dt=0.002, duration=0.2)
    assert opts.dt == 0.002 and isinstance(opts.dt, float)
    a = simulate(*args, opts)
    b = simulate(*args, tolerance=0.01, dt=0.002, duration=0.2)
    c = simulate(*args, SimulationOptions(tolerance=0.5, dt=0.002), tolerance=0.01, duration=0.2)
    assert len(a.t) == 101
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.x, c.x)
    with pytest.raises(ParameterError, match="SimulationOptions"):
        simulate(*args, {"tolerance": 0.01})


def test_step_choice_names_the_bound_that_set_the_step(planar_study):
    """A dt_max below the pole's step sets the step (5e-4 s divides the 5 ms grid: taken as
    is); a fixed dt is taken as given; the fastest pole is the same either way."""
    from dlcc_pin.simulate import step_choice

    empty, opts = planar_study.empty, planar_study.problem.options
    ctrl = planar_study.controller_factory(empty)
    small = step_choice(empty, ctrl, options_with(SimulationOptions, opts, {"dt_max": 5e-4}))
    assert (small.set_by, small.dt, small.steps) == ("dt_max", pytest.approx(5e-4), 24000)
    assert small.fastest_pole * 5e-4 <= 2.0
    assert "set by dt_max = 0.0005 s (fastest closed-loop pole" in small.describe()
    fixed = step_choice(empty, ctrl, options_with(SimulationOptions, opts, {"dt": 0.002}))
    assert (fixed.set_by, fixed.dt, fixed.steps) == ("dt", 0.002, 6000)
    assert fixed.fastest_pole == pytest.approx(small.fastest_pole, rel=1e-12)
    assert "6000 steps per 12 s run, fixed by [dlcc] dt" in fixed.describe()
