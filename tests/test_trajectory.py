"""Tests of dlcc_pin.trajectory (time laws, trajectories) and dlcc_pin.paper_paths.

Derivatives are checked against central finite differences with step h = 1e-5 s (truncation
error h^2 |p'''| / 6 ~ 1e-10 plus round-off 1e-16 / h ~ 1e-11): tolerance 1e-6, at sample times
at least 1e-3 s away from any breakpoint.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.errors import ScenarioError, ShapeError, UnreachableTargetError
from dlcc_pin.trajectory import (
    TIME_LAW_NAMES,
    ArcLengthPath,
    Concatenate,
    Hold,
    Polyline,
    StraightLine,
    TimeLaw,
    Trajectory,
    TrapezoidalLaw,
    time_law,
)
from tests.reference.paper_paths import (
    PLANAR_L0,
    PUMA_PAPER_E0,
    PUMA_PAPER_EF,
    PUMA_REACHABLE_EF,
    check_planar_reach,
    check_spherical_reach,
    planar_base_heading,
    planar_joint_trajectory,
    planar_square_case,
    planar_square_variants,
    puma_case,
    puma_case_reachable,
    two_link_fk,
    two_link_ik,
)

H = 1e-5
FD_TOL = 1e-6
PLANAR_TIMES = np.linspace(0.0, 12.0, 2401)

ALL_LAWS: list[TimeLaw] = [time_law(n) for n in TIME_LAW_NAMES] + [
    TrapezoidalLaw(0.1), TrapezoidalLaw(0.5)]


def _law_id(law: TimeLaw) -> str:
    return repr(law)


# ------------------------------------------------------------------ time laws ---------------


@pytest.mark.parametrize("law", ALL_LAWS, ids=_law_id)
def test_time_law_boundary_conditions(law: TimeLaw) -> None:
    s, ds, dds = law.evaluate(np.array([0.0, 1.0]))
    assert s[0] == pytest.approx(0.0, abs=1e-14)
    assert s[1] == pytest.approx(1.0, abs=1e-14)
    if law.rest_to_rest:
        np.testing.assert_allclose(ds, 0.0, atol=1e-14)
    else:
        np.testing.assert_allclose(ds, 1.0, atol=1e-14)
    if law.name in ("quintic", "septic", "cycloidal"):
        np.testing.assert_allclose(dds, 0.0, atol=1e-12)
    # monotone, and holds the end values at rest outside [0, 1]
    tau = np.linspace(0.0, 1.0, 1001)
    assert np.all(law.evaluate(tau)[1] >= -1e-14)
    s_out, ds_out, dds_out = law.evaluate(np.array([-0.5, 1.5]))
    np.testing.assert_allclose(s_out, [0.0, 1.0])
    np.testing.assert_allclose(ds_out, 0.0)
    np.testing.assert_allclose(dds_out, 0.0)


@pytest.mark.parametrize("law", ALL_LAWS, ids=_law_id)
def test_time_law_derivatives_match_finite_differences(law: TimeLaw) -> None:
    tau = np.linspace(0.013, 0.987, 57)
    if isinstance(law, TrapezoidalLaw):  # keep away from the phase changes
        a = law.accel_fraction
        tau = tau[(np.abs(tau - a) > 1e-3) & (np.abs(tau - 1 + a) > 1e-3)]
    _, ds, dds = law.evaluate(tau)
    sp, dsp, _ = law.evaluate(tau + H)
    sm, dsm, _ = law.evaluate(tau - H)
    np.testing.assert_allclose(ds, (sp - sm) / (2 * H), atol=FD_TOL)
    np.testing.assert_allclose(dds, (dsp - dsm) / (2 * H), atol=FD_TOL * 10)


def test_time_law_closed_forms() -> None:
    assert time_law("quintic").peak_velocity() == pytest.approx(15 / 8, rel=1e-6)
    assert time_law("septic").peak_velocity() == pytest.approx(35 / 16, rel=1e-6)
    assert time_law("cycloidal").peak_velocity() == pytest.approx(2.0, rel=1e-6)
    assert TrapezoidalLaw(0.25).peak_velocity() == pytest.approx(4 / 3, rel=1e-12)
    law = time_law("cubic")
    s = np.array([0.1, 0.5, 0.9])
    np.testing.assert_allclose(law.evaluate(law.inverse(s))[0], s, atol=1e-12)


def test_time_law_registry_errors() -> None:
    with pytest.raises(ScenarioError, match=r"valid names: .*cubic.*quintic.*trapezoidal"):
        time_law("quartic")
    with pytest.raises(ValueError, match="accel_fraction"):
        time_law("trapezoidal", accel_fraction=0.7)
    with pytest.raises(ScenarioError, match="does not take parameters"):
        time_law("quintic", accel_fraction=0.2)
    assert time_law("trapezoidal", accel_fraction=0.2) == TrapezoidalLaw(0.2)
    law = time_law("cycloidal")
    assert time_law(law) is law
    table = {"name": "trapezoidal", "accel_fraction": 0.3}  # as read from a scenario file
    assert time_law(table) == TrapezoidalLaw(0.3)
    assert Polyline(SQUARE, [1.0] * 4, table).laws == (TrapezoidalLaw(0.3),) * 4
    with pytest.raises(ScenarioError, match="'name' entry"):
        time_law({"accel_fraction": 0.3})


# ------------------------------------------------------------------ trajectories -----------


def _fd_check(traj: Trajectory, times: np.ndarray) -> None:
    bps = np.array([0.0, *traj.breakpoints, traj.duration])
    keep = np.min(np.abs(times[:, None] - bps[None, :]), axis=1) > 1e-3
    t = times[keep]
    _, v, a = traj.evaluate(t)
    pp, vp, _ = traj.evaluate(t + H)
    pm, vm, _ = traj.evaluate(t - H)
    np.testing.assert_allclose(v, (pp - pm) / (2 * H), atol=FD_TOL)
    np.testing.assert_allclose(a, (vp - vm) / (2 * H), atol=FD_TOL * 10)


SQUARE = [(0.5, 0.5), (1.5, 0.5), (1.5, -0.5), (0.5, -0.5), (0.5, 0.5)]


def _examples() -> dict[str, Trajectory]:
    return {
        "line3d": StraightLine((0.5, 0.0, -0.1), (0.1, 0.6, 0.5), 2.4, "quintic"),
        "polyline": Polyline(SQUARE, [3.0, 2.0, 3.0, 4.0],
                             ["cubic", "quintic", TrapezoidalLaw(0.3), "cycloidal"]),
        "polyline_rest": Polyline([(0.0,), (1.0,), (1.0,), (0.0,)], [2.0, 1.0, 2.0], "septic"),
        "arc_sharp": ArcLengthPath(SQUARE, 12.0, "quintic"),
        "arc_rounded": ArcLengthPath(SQUARE, 12.0, "harmonic", corner_radius=0.1),
        "arc_rounded3d": ArcLengthPath([(0, 0, 0), (1, 0, 0), (1, 1, 1), (2, 1, 0)], 5.0,
                                       "cycloidal", corner_radius=0.2),
        "concat": Concatenate((Hold((0.0, 0.0), 0.5), StraightLine((0, 0), (1, 2), 1.5, "cubic"),
                               Hold((1.0, 2.0), 1.0))),
    }


@pytest.mark.parametrize("name", list(_examples()))
def test_trajectory_derivatives_match_finite_differences(name: str) -> None:
    traj = _examples()[name]
    _fd_check(traj, np.linspace(0.0, traj.duration, 241)[1:-1] + 0.00377)


def test_evaluate_shapes_and_holding_outside() -> None:
    traj = StraightLine((0.0, 1.0, 2.0), (1.0, 1.0, 0.0), 2.0, "linear")
    p, v, a = traj.evaluate(1.0)
    assert p.shape == v.shape == a.shape == (3,)
    p, v, a = traj.evaluate(np.array([-1.0, 0.0, 1.0, 2.0, 5.0]))
    assert p.shape == v.shape == a.shape == (5, 3)
    np.testing.assert_allclose(p[0], traj.start)
    np.testing.assert_allclose(p[-1], traj.end)
    np.testing.assert_allclose(v[[0, -1]], 0.0)
    np.testing.assert_allclose(v[1], [0.5, 0.0, -1.0])  # one-sided velocity of a linear law
    with pytest.raises(ShapeError, match="expected shape"):
        traj.evaluate(np.zeros((2, 2)))
    with pytest.raises(ScenarioError, match="finite"):
        traj.evaluate(np.nan)


@pytest.mark.parametrize("name", list(_examples()))
def test_one_time_equals_its_row_of_a_batch(name: str) -> None:
    """A scalar time (the fast one-time path of evaluate_held / _evaluate_pieces) gives exactly
    the numbers of the same time inside a batch, at junctions, ends and outside [0, T] too."""
    traj = _examples()[name]
    T = traj.duration
    times = np.concatenate([
        [-0.5, 0.0, T, T + 1.0, T - 1e-9],
        np.array(traj.breakpoints) - 1e-9, np.array(traj.breakpoints),
        np.linspace(0.0, T, 37) + 0.0123,
    ])
    batch = traj.evaluate(times)
    for k, t in enumerate(times):
        one = traj.evaluate(float(t))
        for x, rows in zip(one, batch, strict=True):
            assert x.shape == (traj.dim,)
            np.testing.assert_array_equal(x, rows[k])


def test_rest_to_rest_polyline_is_continuous_at_junctions() -> None:
    traj = _examples()["polyline"]
    for b in traj.breakpoints:
        pm, vm, _ = traj.evaluate(b - 1e-9)
        pp, vp, _ = traj.evaluate(b + 1e-9)
        np.testing.assert_allclose(pm, pp, atol=1e-8)
        np.testing.assert_allclose(vm, 0.0, atol=1e-7)
        np.testing.assert_allclose(vp, 0.0, atol=1e-7)
    np.testing.assert_allclose(traj.evaluate(np.array(traj.waypoint_times))[0], SQUARE)
    assert traj.max_velocity_jump() < 1e-6


def test_arc_length_path_speed_corners_and_dirac() -> None:
    sharp = ArcLengthPath(SQUARE, 12.0, "linear")
    assert sharp.length == pytest.approx(4.0)
    np.testing.assert_allclose(sharp.corner_times, [3.0, 6.0, 9.0], atol=1e-9)
    np.testing.assert_allclose(sharp.evaluate(np.array([3.0, 6.0, 9.0]))[0], SQUARE[1:4],
                               atol=1e-12)
    _, v, _ = sharp.evaluate(np.linspace(0.1, 11.9, 50))
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 4.0 / 12.0)
    jumps = dict(sharp.velocity_jumps())
    assert jumps[3.0] == pytest.approx(math.sqrt(2) / 3, rel=1e-9)  # |v_out - v_in| at 90 deg
    assert jumps[0.0] == pytest.approx(1 / 3)  # starts at speed
    r = 0.1
    rounded = ArcLengthPath(SQUARE, 12.0, "quintic", corner_radius=r)
    assert rounded.length == pytest.approx(4.0 - 3 * (2 * r - r * math.pi / 2))
    assert rounded.max_velocity_jump() < 1e-6
    # the arc midpoint passes r (sqrt 2 - 1) inside the corner; centripetal acceleration v^2 / r
    t_mid = rounded.corner_times[0]
    p, v, a = rounded.evaluate(t_mid)
    assert np.linalg.norm(p - SQUARE[1]) == pytest.approx(r * (math.sqrt(2) - 1), rel=1e-9)
    normal = a - (a @ v) / (v @ v) * v
    assert np.linalg.norm(normal) == pytest.approx((v @ v) / r, rel=1e-9)


def test_velocity_jump_detects_linear_polyline() -> None:
    assert Polyline(SQUARE, [3.0] * 4, "linear").max_velocity_jump() > 0.4
    assert Polyline(SQUARE, [3.0] * 4, "cubic").max_velocity_jump() < 1e-6


def test_validation_messages_name_the_parameter() -> None:
    with pytest.raises(ScenarioError, match=r"\[durations\[1\]\] must be > 0"):
        Polyline(SQUARE[:3], [1.0, 0.0])
    with pytest.raises(ShapeError, match="durations: expected shape"):
        Polyline(SQUARE, [1.0, 1.0])
    with pytest.raises(ScenarioError, match=r"\[waypoints\].*same dimension.*\[1, 2\]"):
        Polyline([(0.0, 0.0), (1.0,)], [1.0])
    with pytest.raises(ShapeError, match="laws"):
        Polyline(SQUARE, [1.0] * 4, ["cubic", "quintic"])
    with pytest.raises(ShapeError, match="p1: expected shape"):
        StraightLine((0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    with pytest.raises(ScenarioError, match=r"\[T\] must be > 0"):
        StraightLine((0.0,), (1.0,), -2.0)
    with pytest.raises(ScenarioError, match=r"\[T\]"):
        Hold((0.0,), math.inf)
    with pytest.raises(ScenarioError, match="gap"):
        Concatenate((StraightLine((0.0,), (1.0,), 1.0), Hold((2.0,), 1.0)))
    with pytest.raises(ScenarioError, match="dim"):
        Concatenate((Hold((0.0,), 1.0), Hold((0.0, 0.0), 1.0)))
    with pytest.raises(ScenarioError, match="too large"):
        ArcLengthPath(SQUARE, 12.0, corner_radius=0.6)
    with pytest.raises(ScenarioError, match="reversal"):
        ArcLengthPath([(0.0, 0.0), (2.0, 0.0), (0.0, 0.0)], 12.0, corner_radius=0.1)
    with pytest.raises(ScenarioError, match="coincide"):
        ArcLengthPath([(0.0, 0.0), (0.0, 0.0), (1.0, 0.0)], 12.0)
    with pytest.raises(ScenarioError, match="unknown time law 'smooth'"):
        StraightLine((0.0,), (1.0,), 1.0, "smooth")


# ------------------------------------------------------------------ planar case -------------


def test_notes_facts_quintic_laws_leave_the_reach() -> None:
    # NOTES.md: quintic on each 3 s side and each 6 s base leg: out of reach at 1.89 s (cw)
    # and 3.89 s (ccw)
    for direction, t_expected in (("cw", 1.89), ("ccw", 3.89)):
        ee, base = planar_square_case(direction, "quintic", "per_side", "quintic", "two_legs")
        rep = check_planar_reach(ee, base, PLANAR_TIMES)
        assert not rep.in_reach
        assert rep.first_out_of_reach_time == pytest.approx(t_expected, abs=5e-3)
        assert rep.max_distance > 1.0
        with pytest.raises(UnreachableTargetError):
            rep.raise_if_unreachable()


def test_notes_facts_constant_speeds_cross_the_shoulder() -> None:
    ee, base = planar_square_case("cw", "linear", "per_side", "linear", "two_legs")
    rep = check_planar_reach(ee, base, PLANAR_TIMES)
    assert rep.min_distance < 1e-9  # passes through F at t = 4.5 s (mid of the second side)
    assert rep.first_out_of_reach_time == pytest.approx(4.5, abs=1e-6)
    assert "shoulder" in rep.failure


def test_default_planar_case_is_reachable_inside_the_paper_box() -> None:
    ee, base = planar_square_case()
    assert ee.duration == base.duration == 12.0
    np.testing.assert_allclose(ee.start, (0.5, 0.5))
    np.testing.assert_allclose(ee.end, (0.5, 0.5))
    np.testing.assert_allclose(base.start, (0.0, 0.0))
    np.testing.assert_allclose(base.evaluate(6.0)[0], (2.0, 0.0))
    np.testing.assert_allclose(base.end, (0.0, 0.0))
    assert max(ee.max_velocity_jump(), base.max_velocity_jump()) < 1e-6  # no Dirac
    rep = check_planar_reach(ee, base, PLANAR_TIMES)
    assert rep.ok, rep.failure
    assert 0.1 <= rep.min_theta2 and rep.max_theta2 <= 3.0
    assert rep.max_abs_dtheta1 <= 4.0 and rep.max_abs_dtheta2 <= 4.0
    # numbers quoted in docs/trajectories.md
    assert rep.min_distance == pytest.approx(0.228, abs=1e-3)
    assert rep.max_distance == pytest.approx(0.964, abs=1e-3)
    assert rep.max_abs_dtheta1 == pytest.approx(2.88, abs=1e-2)


def test_initial_configuration_and_winding() -> None:
    ee, base = planar_square_case()
    path = planar_joint_trajectory(ee, base, PLANAR_TIMES)
    np.testing.assert_allclose(path.q[0], [0.0, 0.0, 0.0, 0.0, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(path.dq[0], 0.0, atol=1e-12)
    # theta1 winds once around the shoulder (0 -> 2 pi), inside |theta1| <= 3 pi
    np.testing.assert_allclose(path.q[-1, 3:], [2 * math.pi, math.pi / 2], atol=1e-9)


def test_all_planar_variants_are_reachable() -> None:
    for name, kwargs in planar_square_variants().items():
        ee, base = planar_square_case(**kwargs)
        rep = check_planar_reach(ee, base, PLANAR_TIMES[::2])
        assert rep.ok, (name, rep.failure)
        assert max(ee.max_velocity_jump(), base.max_velocity_jump()) < 1e-6, name


def test_ccw_is_the_default_reversed_in_time() -> None:
    ee_cw, base_cw = planar_square_case("cw")
    ee_ccw, base_ccw = planar_square_case("ccw")
    t = np.linspace(0.0, 12.0, 97)
    t = t[np.abs(t / 3.0 - np.round(t / 3.0)) > 1e-6]  # the acceleration jumps at the corners
    p1, v1, a1 = ee_cw.evaluate(t)
    p2, v2, a2 = ee_ccw.evaluate(12.0 - t)
    np.testing.assert_allclose(p1, p2, atol=1e-12)
    np.testing.assert_allclose(v1, -v2, atol=1e-12)
    np.testing.assert_allclose(a1, a2, atol=1e-12)
    np.testing.assert_allclose(base_cw.evaluate(t)[0], base_ccw.evaluate(12.0 - t)[0],
                               atol=1e-12)


def test_planar_case_validation() -> None:
    with pytest.raises(ScenarioError, match="valid: ccw, cw"):
        planar_square_case("clockwise")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match=r"ee_timing.*per_side"):
        planar_square_case(ee_timing="smooth")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match=r"base_timing.*two_legs"):
        planar_square_case(base_timing="one_leg")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="duration"):
        planar_square_case(duration=0.0)


def test_two_link_ik_round_trip() -> None:
    rng = np.random.default_rng(0)
    n = 200
    th0 = rng.uniform(-math.pi, math.pi, n)
    th1 = rng.uniform(-math.pi, math.pi, n)
    th2 = rng.uniform(0.05, math.pi - 0.05, n)
    base = rng.uniform(-2, 2, (n, 2))
    L1, L2 = 0.5, 0.3
    ee = two_link_fk(base, th0, th1, th2, L1, L2)
    # paper Eq. 35 written out
    x = base[:, 0] + L1 * np.cos(th0 + th1) + L2 * np.cos(th0 + th1 + th2)
    y = base[:, 1] + L1 * np.sin(th0 + th1) + L2 * np.sin(th0 + th1 + th2)
    np.testing.assert_allclose(ee, np.column_stack([x, y]), atol=1e-14)
    s1, s2 = two_link_ik(ee - base, th0, L1, L2)
    np.testing.assert_allclose(s2, th2, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (s1 - th1))), 0.0, atol=1e-9)
    q1, q2 = two_link_ik((0.5, 0.5), 0.0)
    assert (q1, q2) == (pytest.approx(0.0, abs=1e-15), pytest.approx(math.pi / 2))


def test_two_link_ik_errors_carry_time_distance_reach() -> None:
    with pytest.raises(UnreachableTargetError, match=r"out of reach at t = 2\.5 s") as info:
        two_link_ik(np.array([[0.5, 0.0], [1.2, 0.0]]), 0.0, t=np.array([2.0, 2.5]))
    assert info.value.t == 2.5
    assert info.value.distance == pytest.approx(1.2)
    assert info.value.reach == pytest.approx(1.0)
    with pytest.raises(UnreachableTargetError, match="shoulder"):
        two_link_ik((0.0, 0.0), 0.0)
    with pytest.raises(UnreachableTargetError, match="shoulder"):
        two_link_ik((0.1, 0.0), 0.0, 0.5, 0.3)  # inside the inner radius 0.2 m


def test_joint_rates_and_accelerations_match_finite_differences() -> None:
    ee, base = planar_square_case()
    t = np.linspace(0.2, 11.8, 59)
    t = t[np.min(np.abs(t[:, None] - np.array([3.0, 6.0, 9.0])), axis=1) > 1e-3]
    grid = np.sort(np.concatenate([t - H, t, t + H]))
    path = planar_joint_trajectory(ee, base, grid)
    q = path.q.reshape(-1, 3, 5)
    dq = path.dq.reshape(-1, 3, 5)
    np.testing.assert_allclose(dq[:, 1], (q[:, 2] - q[:, 0]) / (2 * H), atol=FD_TOL * 10)
    np.testing.assert_allclose(path.ddq.reshape(-1, 3, 5)[:, 1], (dq[:, 2] - dq[:, 0]) / (2 * H),
                               atol=FD_TOL * 100)


def test_base_heading_stays_zero_on_the_x_axis() -> None:
    # L0 theta0' = y_f' cos theta0 - x_f' sin theta0 (paper Eq. 36): theta0 = 0 solves it
    # driving out and back along x
    _, base = planar_square_case()
    th, dth, ddth = planar_base_heading(base, PLANAR_TIMES)
    assert np.max(np.abs(th)) <= 1e-12
    assert np.max(np.abs(dth)) <= 1e-12 and np.max(np.abs(ddth)) <= 1e-12
    # independent reference, from heading 0.3 rad: tan(theta0 / 2) = tan(0.15) exp(-x_f / L0)
    th, _, _ = planar_base_heading(base, PLANAR_TIMES[::10], theta0_start=0.3)
    x_f = base.evaluate(PLANAR_TIMES[::10])[0][:, 0]
    np.testing.assert_allclose(th, 2 * np.arctan(math.tan(0.15) * np.exp(-x_f / PLANAR_L0)),
                               atol=1e-8)


# ------------------------------------------------------------------ Puma case ---------------


def test_puma_literal_path_is_out_of_reach() -> None:
    ee, base = puma_case()
    np.testing.assert_allclose(ee.start, PUMA_PAPER_E0)
    np.testing.assert_allclose(ee.end, PUMA_PAPER_EF)
    np.testing.assert_allclose(base.end, [0.347])
    np.testing.assert_allclose(base.evaluate(np.array([0.0, 2.4]))[1], 0.0)
    times = np.linspace(0.0, 2.4, 481)
    rep = check_spherical_reach(ee, base, times)
    assert not rep.ok
    # E0 is 0.707 m from the shoulder (0, 0, 0.4); Ef - (0.347, 0, 0.4) = (-0.347, 1.2, 0.64)
    assert rep.distance[0] == pytest.approx(math.sqrt(0.5), abs=1e-12)
    assert rep.end_distance == pytest.approx(math.sqrt(0.347**2 + 1.2**2 + 0.64**2), abs=1e-12)
    assert rep.end_distance == pytest.approx(1.4036, abs=1e-4)
    assert rep.first_failure_time == pytest.approx(1.5588, abs=1e-3)
    # without the base travel (shoulder at x = 0) Ef is 1.360 m away (NOTES says 1.40)
    assert math.dist(PUMA_PAPER_EF, (0.0, 0.0, 0.4)) == pytest.approx(1.3600, abs=1e-4)
    with pytest.raises(UnreachableTargetError, match=r"1\.4036 m") as info:
        rep.raise_if_unreachable()
    assert info.value.reach == 1.0 and info.value.distance == pytest.approx(1.4036, abs=1e-4)


def test_puma_reachable_variant() -> None:
    ee, base = puma_case_reachable()
    np.testing.assert_allclose(ee.end, PUMA_REACHABLE_EF)
    rep = check_spherical_reach(ee, base, np.linspace(0.0, 2.4, 481))
    assert rep.ok
    rep.raise_if_unreachable()
    assert rep.max_distance <= 0.9 + 1e-3  # 10 % margin on the 1.0 m reach
    assert rep.min_distance >= 0.3 and rep.min_axis_distance >= 0.3  # far from singularities


def _one_time_cases() -> dict[str, Trajectory]:
    """One trajectory of every registered kind (the paper cases with each of their timings),
    the transforms, a concatenation, and a straight line per time law."""
    from dlcc_pin.trajectory import TRAJECTORY_KINDS, Arc, Circle, Shifted, TimeScaled

    cases: dict[str, Trajectory] = {
        "polyline": _examples()["polyline"],
        "polyline_rest": _examples()["polyline_rest"],
        "straight_line": StraightLine((0.5, 0.0, -0.1), (0.1, 0.6, 0.5), 2.4, "septic"),
        "arc_length": _examples()["arc_sharp"],
        "arc_length_rounded3d": _examples()["arc_rounded3d"],
        "arc": Arc((0.2, -0.1), 0.4, 3.0, sweep=-2.0, start_angle=0.3, law="cubic"),
        "arc3d": Arc((0.1, 0.2, 0.3), 0.25, 2.0, sweep=1.5, normal=(0.2, -0.3, 1.0),
                     law="trapezoidal"),
        "circle": Circle((0.0, 0.0, 0.5), 0.3, 4.0, axes=((1, 0, 0), (0.2, 1, 0.4)),
                         law="harmonic", turns=1.5),
        "concat": _examples()["concat"],
        "time_scaled": TimeScaled(_examples()["polyline"], 1.7),
        "shifted": Shifted(_examples()["arc_rounded"], (0.3, -0.2)),
    }
    for name in TIME_LAW_NAMES:
        cases[f"law_{name}"] = StraightLine((0.0, 1.0), (0.7, -0.4), 1.3, name)
    for timing in ("two_legs", "four_legs", "global"):
        for part in ("ee", "base"):
            params = {"base_timing": timing, "ee_timing": "global" if timing == "global"
                      else "per_side", "ee_time_law": "quintic"}
            cases[f"planar_square_{timing}_{part}"] = TRAJECTORY_KINDS.get(
                "planar_square").from_spec(params, part)
    for part in ("ee", "base"):
        cases[f"puma_line_{part}"] = TRAJECTORY_KINDS.get("puma_line").from_spec({}, part)
    kinds = {type(traj).kind for traj in cases.values()} | {"planar_square", "puma_line"}
    assert kinds >= set(TRAJECTORY_KINDS.names()), "add the new kind here"
    return cases


@pytest.mark.parametrize("name", list(_one_time_cases()))
def test_one_time_path_of_every_kind_equals_the_batch(name: str) -> None:
    """Trajectory._evaluate_one (float arithmetic, what the desired-motion integrator's one-time
    calls use) gives bit for bit the rows of the batched evaluation: every registered kind and
    transform, every time law, at the ends, just around every junction, outside [0, T] and at
    400 times spread over the motion."""
    traj = _one_time_cases()[name]
    T = traj.duration
    breaks = np.array(traj.breakpoints)
    times = np.concatenate([
        [-0.5, 0.0, 1e-12, T - 1e-12, T, T + 1.0],
        breaks - 1e-9, breaks, breaks + 1e-9,
        np.random.default_rng(3).uniform(0.0, T, 400),
    ])
    batch = traj.evaluate(times)
    for k, t in enumerate(times):
        one = traj.evaluate(float(t))
        for x, rows in zip(one, batch, strict=True):
            assert x.shape == (traj.dim,) and x.dtype == np.float64
            np.testing.assert_array_equal(x, rows[k])


@pytest.mark.parametrize("name", TIME_LAW_NAMES)
def test_time_law_one_value_equals_the_array(name: str) -> None:
    """TimeLaw.evaluate1 (floats) gives the numbers of evaluate (arrays) bit for bit, inside
    [0, 1], at its ends and held outside it; a non-finite tau is the array path's error."""
    law = time_law(name)
    tau = np.concatenate([[-1.0, 0.0, 1e-15, 0.25, 0.5, 0.75, 1.0, 1.5],
                          np.random.default_rng(4).uniform(0.0, 1.0, 500)])
    arrays = law.evaluate(tau)
    for k, x in enumerate(tau):
        assert law.evaluate1(float(x)) == tuple(float(a[k]) for a in arrays)
    with pytest.raises(ScenarioError, match="finite"):
        law.evaluate1(math.nan)


@pytest.mark.parametrize("kind", ["constant", "interpolation"])
def test_orientation_one_time_equals_its_row_of_a_batch(kind: str) -> None:
    """An orientation trajectory at one time (evaluate_held's one-time path) gives the shapes
    (3, 3), (3,), (3,) and the numbers of that time's row in a batch, inside [0, T], at its
    ends and held at rest outside it (zero rates there)."""
    from dlcc_pin.orientation import ConstantOrientation, OrientationInterpolation

    traj = (ConstantOrientation([0.1, -0.2, 0.3], 2.0) if kind == "constant" else
            OrientationInterpolation([0.0, 0.1, 0.2], [0.4, -0.3, 0.5], 2.0, "cubic"))
    times = np.concatenate([[-1.0, 0.0, 2.0, 3.5], np.linspace(0.0, 2.0, 23) + 0.011])
    batch = traj.evaluate(times)
    for k, t in enumerate(times):
        one = traj.evaluate(float(t))
        assert [x.shape for x in one] == [(3, 3), (3,), (3,)]
        for x, rows in zip(one, batch, strict=True):
            np.testing.assert_array_equal(x, rows[k])
    np.testing.assert_array_equal(traj.evaluate(3.5)[1:], np.zeros((2, 3)))


def test_a_subclass_with_its_own_evaluate_is_not_given_the_parent_fast_path() -> None:
    """A user's subclass that overrides _evaluate (or a law's _law) but not the one-time path
    gets its own numbers at one time too: the parent's float path would give the parent's."""
    from dlcc_pin.trajectory import CubicLaw

    class Doubled(StraightLine):
        def _evaluate(self, t):
            p, v, a = super()._evaluate(t)
            return 2.0 * p, 2.0 * v, 2.0 * a

    class Slower(CubicLaw):
        def _law(self, tau):
            s, ds, dds = super()._law(tau)
            return 0.5 * s, 0.5 * ds, 0.5 * dds

    line = Doubled((0.0, 1.0), (1.0, 2.0), 2.0, "cubic")
    slow = StraightLine((0.0, 1.0), (1.0, 2.0), 2.0, Slower())
    inner = Concatenate((line, Hold((2.0, 4.0), 1.0)))
    for traj in (line, slow, inner):
        times = np.linspace(-0.2, traj.duration + 0.2, 31)
        batch = traj.evaluate(times)
        for k, t in enumerate(times):
            for x, rows in zip(traj.evaluate(float(t)), batch, strict=True):
                np.testing.assert_array_equal(x, rows[k])
    np.testing.assert_allclose(line.evaluate(2.0)[0], [2.0, 4.0])  # its own end, doubled
    assert slow.law.evaluate1(1.0)[0] == 0.5
