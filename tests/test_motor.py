"""The DC-motor envelope (paper Eq. 32) and the clipping of commands to it (Eq. 33).

Reference: the torque-speed line written out, ``tau_max = tau_s (1 - qdot / omega_nl)``,
``tau_min = -tau_s (1 + qdot / omega_nl)``; exact to round-off (1e-12 N m).
"""

from __future__ import annotations

import numpy as np
import pytest

from dlcc_pin.errors import ModelError
from dlcc_pin.motor import MotorEnvelope

TS = np.array([34.67, 12.21])  # stall torques [N m] (the paper's planar motors)
WN = np.array([5.37, 5.09])  # no-load speeds [rad/s]


def _line(qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return -TS * (1.0 + qdot / WN), TS * (1.0 - qdot / WN)


@pytest.fixture
def env() -> MotorEnvelope:
    return MotorEnvelope(TS, WN, ("joint1", "joint2"))


def test_limits_at_rest_no_load_speed_beyond_and_backwards(env: MotorEnvelope) -> None:
    lo, hi = env.limits(np.zeros(2))  # at rest: the full stall torque either way
    np.testing.assert_allclose(lo, -TS, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, TS, rtol=0, atol=1e-12)
    lo, hi = env.limits(WN)  # at the no-load speed no torque is left in the direction of motion
    np.testing.assert_allclose(hi, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lo, -2.0 * TS, rtol=0, atol=1e-12)
    lo, hi = env.limits(1.5 * WN)  # beyond it the motor can only brake
    np.testing.assert_allclose(hi, -0.5 * TS, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lo, -2.5 * TS, rtol=0, atol=1e-12)
    lo, hi = env.limits(-WN)  # backwards: the mirror image
    np.testing.assert_allclose(lo, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, 2.0 * TS, rtol=0, atol=1e-12)
    qd = np.random.default_rng(1).uniform(-8.0, 8.0, size=(50, 2))
    lo, hi = env.limits(qd)  # broadcasts over (samples, joints)
    ref_lo, ref_hi = _line(qd)
    np.testing.assert_allclose(lo, ref_lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, ref_hi, rtol=0, atol=1e-12)
    lo_m, _ = env.limits(-qd)
    np.testing.assert_allclose(hi, -lo_m, rtol=0, atol=1e-12)  # odd symmetry of the line


def test_clip_keeps_inside_and_saturates_outside(env: MotorEnvelope) -> None:
    qd = np.array([1.0, -2.0])
    lo, hi = _line(qd)
    inside = 0.5 * (lo + hi) + 0.25 * (hi - lo) * np.array([1.0, -1.0])
    np.testing.assert_array_equal(env.clip(inside, qd), inside)
    np.testing.assert_allclose(env.clip(hi + 5.0, qd), hi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(env.clip(lo - 5.0, qd), lo, rtol=0, atol=1e-12)
    mixed = np.array([hi[0] + 1.0, lo[1] - 1.0])
    np.testing.assert_allclose(env.clip(mixed, qd), [hi[0], lo[1]], rtol=0, atol=1e-12)
    # beyond the no-load speed even a zero command is clipped (to the braking torque)
    fast = 1.5 * WN
    np.testing.assert_allclose(env.clip(np.zeros(2), fast), -0.5 * TS, rtol=0, atol=1e-12)
    U = np.random.default_rng(2).uniform(-80, 80, size=(40, 2))
    Qd = np.random.default_rng(3).uniform(-8, 8, size=(40, 2))
    lo, hi = _line(Qd)
    np.testing.assert_allclose(env.clip(U, Qd), np.clip(U, lo, hi), rtol=0, atol=1e-12)


def test_gear_ratio_scales_torque_and_speed() -> None:
    """Joint side: tau_s = N eta tau_s,motor, omega_nl = omega_nl,motor / N (ideal gear)."""
    ts_m, wn_m, N, eta = np.array([0.5, 0.2]), np.array([300.0, 400.0]), np.array([80.0, 50.0]), 0.9
    env = MotorEnvelope.from_gear(ts_m, wn_m, N, efficiency=eta, names=("a", "b"))
    np.testing.assert_allclose(env.stall_torque, ts_m * N * eta, rtol=1e-15)
    np.testing.assert_allclose(env.no_load_speed, wn_m / N, rtol=1e-15)
    assert env.names == ("a", "b")
    _, hi = env.limits(wn_m / N)  # zero torque left at the joint's no-load speed
    np.testing.assert_allclose(hi, 0.0, atol=1e-12)
    scalar = MotorEnvelope.from_gear(ts_m, wn_m, 10.0)  # one ratio for every joint
    np.testing.assert_allclose(scalar.stall_torque, 10.0 * ts_m, rtol=1e-15)
    with pytest.raises(ModelError, match="gear ratio"):
        MotorEnvelope.from_gear(ts_m, wn_m, 0.0)
    with pytest.raises(ModelError, match="efficiency"):
        MotorEnvelope.from_gear(ts_m, wn_m, 10.0, efficiency=1.5)


def test_bad_motor_data_is_refused() -> None:
    with pytest.raises(ModelError, match="2 stall torques but 3 no-load speeds"):
        MotorEnvelope([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ModelError, match="stall_torque must be finite and > 0"):
        MotorEnvelope([1.0, -2.0], [1.0, 2.0])
    with pytest.raises(ModelError, match="no_load_speed must be finite and > 0"):
        MotorEnvelope([1.0, 2.0], [np.inf, 2.0])
    with pytest.raises(ModelError, match="2 motors but 1 names"):
        MotorEnvelope([1.0, 2.0], [1.0, 2.0], ("only",))
    assert MotorEnvelope([1.0, 2.0], [1.0, 2.0]).names == ("joint1", "joint2")
