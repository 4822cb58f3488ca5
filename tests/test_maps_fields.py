"""The trajectory transforms behind the map fields ``task.time_scale`` and ``task.offset``.

References: a trajectory built directly with every duration multiplied by ``s`` (the time laws
are functions of t / T, so it must agree to rounding), central finite differences of the
positions (for the velocity and acceleration scaling 1/s and 1/s^2), and the base trajectory
plus a constant (for the offset).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.errors import ScenarioError, ShapeError
from dlcc_pin.trajectory import Polyline, Shifted, StraightLine, TimeScaled

LINE = StraightLine((0.1, -0.2, 0.3), (0.9, 0.4, 0.1), 2.0, "quintic")
SQUARE = Polyline([[0, 0], [1, 0], [1, -1], [0, -1], [0, 0]], [3.0] * 4, "cubic")


@pytest.mark.parametrize("s", [0.8, 1.0, 1.25, 3.0])
def test_time_scale_equals_the_trajectory_with_stretched_durations(s):
    t = np.linspace(-0.5, s * 12.0 + 0.5, 1001)
    scaled = TimeScaled(SQUARE, s)
    direct = Polyline(SQUARE.waypoints, [3.0 * s] * 4, "cubic")
    assert scaled.duration == pytest.approx(12.0 * s, rel=1e-15)
    assert np.allclose(scaled.breakpoints, direct.breakpoints, rtol=1e-14, atol=0)
    for a, b in zip(scaled.evaluate(t), direct.evaluate(t), strict=True):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    t = np.linspace(0.0, 2.0 * s, 301)
    line = StraightLine(LINE.p0, LINE.p1, 2.0 * s, "quintic")
    for a, b in zip(TimeScaled(LINE, s).evaluate(t), line.evaluate(t), strict=True):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("s", [0.5, 0.8, 2.0])
def test_time_scale_divides_velocity_by_s_and_acceleration_by_s_squared(s):
    """At matching instants (t_s = s t) the scaled velocity is v / s and the acceleration
    a / s^2; the scaled velocity and acceleration also match central differences [m/s, m/s^2]
    of the scaled positions (h = 1e-4 s: error O(h^2) ~ 1e-7)."""
    t = np.linspace(0.05, 1.95, 97)
    p, v, a = LINE.evaluate(t)
    ps, vs, as_ = TimeScaled(LINE, s).evaluate(s * t)
    assert np.allclose(ps, p, rtol=0, atol=1e-15)
    assert np.allclose(vs, v / s, rtol=1e-13, atol=1e-15)
    assert np.allclose(as_, a / s**2, rtol=1e-13, atol=1e-15)
    h = 1e-4
    scaled = TimeScaled(LINE, s)
    plus, minus = scaled.evaluate(s * t + h)[0], scaled.evaluate(s * t - h)[0]
    assert np.allclose((plus - minus) / (2 * h), vs, rtol=0, atol=1e-6)
    fd_acc = (plus - 2 * ps + minus) / h**2
    assert np.allclose(fd_acc, as_, rtol=0, atol=1e-4)


def test_offset_moves_positions_only():
    t = np.linspace(0.0, 2.0, 51)
    moved = Shifted(LINE, (0.1, -0.05, 0.2))
    p, v, a = LINE.evaluate(t)
    pm, vm, am = moved.evaluate(t)
    assert np.allclose(pm - p, [0.1, -0.05, 0.2], rtol=0, atol=1e-15)
    assert np.array_equal(vm, v) and np.array_equal(am, a)
    assert moved.duration == LINE.duration and moved.breakpoints == LINE.breakpoints
    both = Shifted(TimeScaled(SQUARE, 0.9), (0.0, 0.25))
    assert both.duration == pytest.approx(10.8) and len(both.breakpoints) == 3
    assert np.allclose(both.start, [0.0, 0.25])


def test_bad_transforms_are_refused():
    with pytest.raises(ShapeError, match="offset"):
        Shifted(LINE, (0.1, 0.2))
    for bad in (0.0, -1.0, float("inf"), True, "2"):
        with pytest.raises(ScenarioError, match="time_scale"):
            TimeScaled(LINE, bad)
    with pytest.raises(ScenarioError, match="not a Trajectory"):
        TimeScaled("line", 2.0)


# --- the scenario keys task.time_scale and task.offset -------------------------------------------

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_keys_validate_and_neutral_values_change_nothing(planar_scenario):
    planar = planar_scenario
    assert planar.time_scale is None and planar.task_offset is None
    same = planar.with_overrides(time_scale=1.0, **{"task.offset": [0.0, 0.0]})
    assert same.content_hash() == planar.content_hash()
    assert same.motion_spec() == planar.motion_spec()
    moved = planar.with_overrides(task_offset=[0.1, 0.0])
    faster = planar.with_overrides(time_scale=0.8)
    assert moved.motion_spec() != planar.motion_spec() != faster.motion_spec()
    with pytest.raises(ScenarioError, match=r"\[task.time_scale\] must be > 0"):
        planar.with_overrides(time_scale=0.0)
    with pytest.raises(ScenarioError, match=r"\[task.offset\] must have one entry per task axis"):
        planar.with_overrides(task_offset=[0.1, 0.0, 0.0])


def test_time_scale_stretches_the_desired_motion(planar_scenario, planar_study):
    """The planar case (no-slip base, base path and square together) at s = 0.5: the solved
    motion at t equals the original one at t / s, with velocities times 1/s and accelerations
    times 1/s^2 (tolerances: the solver's 1e-12 projections and Newton steps; the samples line
    up, t / s = 2 t falls on every other sample of the original 5 ms grid)."""
    from dlcc_pin.scenario import build_study

    base = planar_study.motion
    m = build_study(planar_scenario.with_overrides(time_scale=0.5)).motion
    assert m.duration == pytest.approx(6.0, abs=1e-12) and len(m.t) == 1201
    k = 2 * np.arange(len(m.t))
    assert np.allclose(2.0 * m.t, base.t[k], rtol=0, atol=1e-9)
    assert np.allclose(m.q, base.q[k], rtol=0, atol=1e-8)
    assert np.allclose(m.qdot, base.qdot[k] / 0.5, rtol=0, atol=1e-7)
    assert np.allclose(m.qddot, base.qddot[k] / 0.5**2, rtol=0, atol=1e-5)
    assert max(m.holonomic_residual.max(), m.nonholonomic_residual.max()) < 1e-9


def test_offset_moves_the_task_not_the_base(tmp_path):
    """UR5 on its rail with the task moved by (0.05, -0.04, 0.03) m: forward kinematics of the
    solved motion (Pinocchio, independent of the constraint solver) is the original line plus
    the offset, and the rail still follows its own path."""
    from dlcc_pin.scenario import build_study, load_scenario
    from dlcc_pin.spec import build_trajectory

    sc = load_scenario(SCENARIOS / "ur5_rail.toml")
    offset = np.array([0.05, -0.04, 0.03])
    study = build_study(sc.with_overrides(task_offset=offset.tolist()))
    m, robot = study.motion, study.robot

    target = build_trajectory(sc.task_trajectory, sc.source, 3, "ee").evaluate(m.t)[0]
    fk = np.array([robot.frame_position(q) for q in m.q[::20]])
    assert np.allclose(fk, target[::20] + offset, rtol=0, atol=1e-8)
    rail = build_trajectory(sc.base_path, sc.source, 1, "base").evaluate(m.t)[0][:, 0]
    assert np.allclose(m.q[:, robot.index("x_f")], rail, rtol=0, atol=1e-10)
