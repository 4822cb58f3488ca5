"""Honest motors (issue 19): a URDF's effort is a maximum, the payload must be held at rest.

A two-link arm written here (fixed base, joints j1, j2 about -y so that positive angles lift
the arm in the vertical x-z plane; rods of 0.5 m / 2 kg and 0.4 m / 1.5 kg, mass at mid-length,
the tool frame ``ee`` at the tip). Independent references: the torques at rest by hand,

    tau2 = g cos(q1 + q2) (m2 l2 / 2 + m l2),
    tau1 = g [m1 l1 / 2 cos q1 + m2 (l1 cos q1 + l2 / 2 cos(q1 + q2))
              + m (l1 cos q1 + l2 cos(q1 + q2))],

so each joint's bound at a pose is ``(effort - tau(0)) / (dtau / dm)`` (the affine hold bound
of a one-link arm, ``(effort - m_link g l_c cos q) / (g l cos q)``, joint by joint).

* (a) a joint driven backwards (braking quadrant): Eq. 32 alone would give more than the URDF
  effort; every applied torque of the run stays within +-effort (1e-9 N m);
* (b) the hold bound (start and end poses) against the hand computation (1e-9 relative);
* (c) the static bound (every sample of the path) against the hand computation (1e-9
  relative), and static <= hold (the static bound's poses include the hold bound's two);
* (d) a search whose trial lies above the hold bound reports ``"hold"`` (joint, pose) without
  simulating it, and the DLCC is <= the hold bound (a real arm and a synthetic problem);
* (e) [motors] peak_torque and torque_fraction: parsing errors name the field, the values reach
  the envelope (gear ratio, fraction of stall and peak);
* (f) the paper's planar case: gravity does no work, both rest bounds unbounded (null in JSON,
  "unbounded" in the summary), so its search and DLCC are those of before.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.dlcc import RestBound, find_dlcc
from dlcc_pin.errors import NoFeasiblePayloadError, ScenarioError
from dlcc_pin.report import summary_table
from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.simulate import Violation

G = 9.81  # Pinocchio's default gravity [m/s^2]
L1, L2, M1, M2 = 0.5, 0.4, 2.0, 1.5  # link lengths [m] and masses [kg]
EFFORT = (60.0, 15.0)  # URDF efforts [N m]
VELOCITY = 3.0  # URDF velocity limits [rad/s]
REL = 1e-9  # relative tolerance of the bounds against the hand computation


def _joint(k: int, parent: str, origin: float, length: float, mass: float, effort: float) -> str:
    izz = mass * length * length / 12.0
    return (
        f'  <joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="l{k}"/>'
        f'<origin xyz="{origin} 0 0"/><axis xyz="0 -1 0"/>'
        f'<limit lower="-3" upper="3" effort="{effort}" velocity="{VELOCITY}"/></joint>\n'
        f'  <link name="l{k}"><inertial><origin xyz="{length / 2} 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="1e-4" iyy="{izz}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
        "</link>\n"
    )


URDF = (
    '<?xml version="1.0"?>\n<robot name="two">\n  <link name="base"/>\n'
    + _joint(1, "base", 0.0, L1, M1, EFFORT[0])
    + _joint(2, "l1", L1, L2, M2, EFFORT[1])
    + f'  <joint name="tool" type="fixed"><parent link="l2"/><child link="ee"/>'
    f'<origin xyz="{L2} 0 0"/></joint>\n  <link name="ee"/>\n</robot>\n'
)


def _tip(q1: float, q2: float) -> list[float]:
    """Forward kinematics of the tool frame in (x, z) [m]."""
    return [L1 * math.cos(q1) + L2 * math.cos(q1 + q2), L1 * math.sin(q1) + L2 * math.sin(q1 + q2)]


def _scenario(start, end, duration, *, tolerance=0.005, precision=0.01, motors="") -> str:
    return f"""
[robot]
urdf = "two.urdf"
base = "fixed"
ee_frame = "ee"
initial_configuration = {{ j1 = {start[0]}, j2 = {start[1]} }}
[task]
axes = ["x", "z"]
[task.trajectory]
type = "straight_line"
start = {_tip(*start)}
end = {_tip(*end)}
duration = {duration}
{motors}
[controller]
type = "computed_torque"
payload_aware = true
[dlcc]
tolerance = {tolerance}
precision = {precision}
motion_dt = 0.005
"""


def _study(folder: Path, text: str):
    (folder / "two.urdf").write_text(URDF)
    path = folder / "two.toml"
    path.write_text(text)
    return build_study(load_scenario(path))


def _rest_torques(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """By hand: torques at rest (K, 2) of the empty arm [N m] and per kg at the tip [N m/kg]."""
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    tau0 = G * np.stack([M1 * L1 / 2 * c1 + M2 * (L1 * c1 + L2 / 2 * c12), M2 * L2 / 2 * c12], 1)
    tau1 = G * np.stack([L1 * c1 + L2 * c12, L2 * c12], 1)
    return tau0, tau1


def _hand_bound(q: np.ndarray, rest: tuple[float, float] = EFFORT) -> tuple[float, int, int]:
    """Largest payload [kg] held at every pose q (K, 2) by motors giving ``rest`` [N m] at
    zero speed; with the pose index and joint index that bind."""
    tau0, tau1 = _rest_torques(q)
    cap = np.asarray(rest)
    with np.errstate(divide="ignore"):
        below = np.where(tau1 < 0, (-cap - tau0) / tau1, np.inf)
        m = np.where(tau1 > 0, (cap - tau0) / tau1, below)
    k, j = np.unravel_index(int(np.argmin(m)), m.shape)
    return float(m[k, j]), int(k), int(j)


# the slow path: the forearm goes from 0.6 rad above the horizontal to 0.5 rad below, so it is
# horizontal (the largest lever) in the middle, not at the ends
SLOW = ((1.0, -0.4), (0.3, -0.8), 3.0)


@pytest.fixture(scope="module")
def slow_study(tmp_path_factory):
    return _study(tmp_path_factory.mktemp("slow"), _scenario(*SLOW))


# --- (a) the URDF's effort is a maximum, in the braking quadrant too -----------------------------


def test_a_braking_joint_never_gets_more_than_its_urdf_effort(tmp_path):
    """A fast motion down (j2's forearm lowered and stopped in 0.6 s with 2 kg): the command
    exceeds j2's effort while j2 turns backwards, where Eq. 32 alone allows effort + slope |qdot|;
    the applied torque stays within +-effort at every step (1e-9 N m)."""
    study = _study(tmp_path, _scenario((1.0, -0.3), (0.2, -0.2), 0.6))
    motors = study.motors
    np.testing.assert_array_equal(motors.stall_torque, EFFORT)
    np.testing.assert_array_equal(motors.peak_torque, EFFORT)  # the URDF effort is the peak
    run = study.problem.simulate(2.0, stop_on_violation=False)
    effort = np.asarray(EFFORT)
    assert np.all(run.tau <= effort + 1e-9) and np.all(run.tau >= -effort - 1e-9)
    assert np.all(run.tau_max <= effort + 1e-9) and np.all(run.tau_min >= -effort - 1e-9)
    # the braking quadrant was reached: a command above the effort while the joint turns
    # backwards, where the paper's line alone (tau_s - tau_s / omega_nl qdot) exceeds the effort
    eq32 = effort - effort / VELOCITY * run.v[:, :2]
    braking = (run.tau_cmd > effort) & (run.v[:, :2] < 0) & (eq32 > effort + 1e-3)
    assert braking[:, 1].any()
    assert np.all(np.abs(run.tau[braking] - np.broadcast_to(effort, braking.shape)[braking]) < 1e-9)


# --- (b), (c) the rest bounds against the hand computation ---------------------------------------


def test_b_hold_bound_against_the_hand_computation(slow_study):
    m = slow_study.motion
    np.testing.assert_allclose(m.q[0], SLOW[0], atol=1e-6)  # the start pose is the one given
    hold = slow_study.problem.hold_bound()
    ends = m.q[[0, -1]]
    expected, k, j = _hand_bound(ends)
    assert hold.feasible_at_zero and hold.kind == "hold"
    assert hold.mass_kg == pytest.approx(expected, rel=REL)
    assert hold.joint == ("j1", "j2")[j] and hold.pose == ("start pose", "end pose")[k]
    assert hold.time == pytest.approx(m.t[[0, -1]][k])
    # the limit it reaches at the bound is the effort (the motor's torque at zero speed)
    assert hold.torque(hold.mass_kg) == pytest.approx(hold.limit, rel=REL)
    assert abs(hold.limit) == EFFORT[j]
    # one-link form for the binding forearm: (effort - m2 g l2/2 cos) / (g l2 cos)
    c = math.cos(ends[k].sum())
    assert hold.mass_kg == pytest.approx((EFFORT[1] - M2 * G * L2 / 2 * c) / (G * L2 * c), rel=REL)


def test_c_static_bound_against_the_hand_computation_and_below_the_hold_bound(slow_study):
    m = slow_study.motion
    static, hold = slow_study.problem.static_bound(), slow_study.problem.hold_bound()
    expected, k, j = _hand_bound(m.q)
    assert static.kind == "static" and static.pose is None
    assert static.mass_kg == pytest.approx(expected, rel=REL)
    assert static.joint == ("j1", "j2")[j] and static.time == pytest.approx(m.t[k])
    # the forearm is horizontal in the middle of the path: the static bound binds there, below
    # the hold bound (its poses include the start and the end)
    assert 0.0 < m.t[k] < m.t[-1]
    assert static.mass_kg <= hold.mass_kg
    assert static.mass_kg < hold.mass_kg - 0.1
    assert static.mass_kg == pytest.approx((EFFORT[1] - M2 * G * L2 / 2) / (G * L2), rel=1e-4)


# --- (d) the search never reports a payload above the hold bound ---------------------------------


def test_d_a_trial_above_the_hold_bound_is_infeasible_by_hold_without_a_run(tmp_path):
    """The path ends with the forearm horizontal (the hold bound's pose); with a 0.5 m
    tolerance tracking does not limit the payloads below it, so the grid point above the hold
    bound is a 'hold' trial (whatever the controller does: it is not simulated)."""
    study = _study(tmp_path, _scenario((1.0, -0.4), (0.3, -0.3), 3.0, tolerance=0.5,
                                       precision=0.1))
    hold = study.problem.hold_bound()
    expected, _, _ = _hand_bound(study.motion.q[[0, -1]])
    assert hold.mass_kg == pytest.approx(expected, rel=REL)
    res = study.search(progress=False)
    assert res.dlcc_kg <= hold.mass_kg
    lim = res.limiting
    assert lim.constraint == "hold" and lim.joint == "j2" and lim.detail == "end pose"
    assert lim.time == pytest.approx(study.motion.t[-1])
    assert abs(lim.limit) == EFFORT[1] and lim.value > lim.limit
    assert res.next_infeasible_kg > hold.mass_kg and res.limiting_run is None
    held = [t for t in res.trials if t.violation is not None and t.violation.constraint == "hold"]
    assert held and all(t.payload_kg > hold.mass_kg and t.elapsed_s == 0.0 for t in held)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["hold_bound_kg"] == pytest.approx(hold.mass_kg)
    assert d["hold_limit"]["joint"] == "j2" and d["hold_limit"]["pose"] == "end pose"
    assert d["static_bound_kg"] == pytest.approx(res.static.mass_kg)
    assert d["static_bound_kg"] <= d["hold_bound_kg"] + 1e-12
    text = summary_table(res)
    assert "hold bound" in text and "j2 at the end pose" in text and "static bound" in text


class _Run:
    """A feasible run (margin 0.1): only the hold bound can stop the search."""

    def __init__(self, mass):
        self.payload_kg, self.feasible, self.violation = mass, True, None
        self.margin, self.margins = 0.1, {"tracking": 0.1}
        self.max_tracking_error, self.controller, self.saturated = 0.1, {}, 0.0

    def torque_margin(self):
        return np.array([1.0])


class _HeldProblem:
    """Every simulated payload is feasible; the motors hold ``bound`` kg at rest."""

    tolerance = 1.0

    def __init__(self, bound: float, feasible_at_zero: bool = True):
        self.bound, self.ok0, self.calls = bound, feasible_at_zero, []

    def open_loop_bound(self):
        from dlcc_pin.dlcc import OpenLoopBound

        return OpenLoopBound(2.0 * self.bound, "j", 0.0, True, np.zeros((1, 1)),
                             np.zeros((1, 1)), np.zeros(1))

    def hold_bound(self):
        # torque 1 + 2 m [N m] against a 1 + 2 * bound limit: the bound is exactly `bound`
        return RestBound("hold", self.bound if self.ok0 else 0.0, "j", 5.0, "end pose", 1.0,
                         2.0, 1.0 + 2.0 * self.bound, feasible_at_zero=self.ok0)

    def static_bound(self):
        return RestBound("static", math.inf)

    def simulate(self, mass, *, stop_on_violation=True, margin_cap=None):
        self.calls.append(mass)
        return _Run(mass)


@pytest.mark.parametrize("method, root", [("bisection", True), ("bisection", False),
                                          ("scan", False)])
def test_d_the_search_brackets_below_the_hold_bound(method, root):
    prob = _HeldProblem(4.237)
    m_min = 4.0 if method == "scan" else 0.0
    res = find_dlcc(prob, precision=0.01, method=method, root_finding=root, m_min=m_min,
                    progress=False)
    assert res.dlcc_kg == pytest.approx(4.23, abs=1e-9)
    assert res.next_infeasible_kg == pytest.approx(4.24, abs=1e-9)
    assert max(prob.calls) <= 4.237  # nothing above the hold bound was simulated
    assert res.limiting == Violation("hold", 5.0, 1.0 + 2.0 * 4.24, 1.0 + 2.0 * 4.237, "j",
                                     "end pose")
    assert not res.capped and res.to_dict()["static_bound_kg"] is None


def test_d_a_hold_bound_below_the_smallest_payload_is_refused():
    with pytest.raises(NoFeasiblePayloadError, match="hold"):
        find_dlcc(_HeldProblem(0.5), precision=0.01, m_min=1.0, progress=False)
    with pytest.raises(NoFeasiblePayloadError, match=r"hold \(j\) \[end pose\]"):
        find_dlcc(_HeldProblem(0.0, feasible_at_zero=False), precision=0.01, progress=False)


# --- (e) [motors] peak_torque and torque_fraction ------------------------------------------------

MOTORS = '[motors]\nstall_torque = [60.0, 15.0]\nno_load_speed = [3.0, 3.0]\n'


@pytest.mark.parametrize(
    "table, field, message",
    [
        ("[motors]\npeak_torque = [10.0, 5.0]", "motors.peak_torque", "needs stall_torque"),
        (MOTORS + "peak_torque = [10.0]", "motors.peak_torque", "one entry per motor"),
        (MOTORS + "peak_torque = [10.0, 0.0]", "motors.peak_torque", "must be > 0"),
        (MOTORS + "peak_torque = 10.0", "motors.peak_torque", "must be a list of numbers"),
        ("[motors]\ntorque_fraction = 0.0", "motors.torque_fraction", "must be in (0, 1]"),
        ("[motors]\ntorque_fraction = 1.5", "motors.torque_fraction", "must be in (0, 1]"),
        ("[motors]\ntorque_fraction = [0.5, -1.0]", "motors.torque_fraction", "in (0, 1]"),
        ("[motors]\ntorque_fraction = []", "motors.torque_fraction", "non-empty list"),
        ('[motors]\ntorque_fraction = "half"', "motors.torque_fraction", "must be a number"),
    ],
)
def test_e_bad_motor_keys_name_the_field(tmp_path, table, field, message):
    path = tmp_path / "bad.toml"
    path.write_text(_scenario(*SLOW, motors=table))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert f"[{field}]" in str(info.value) and message in str(info.value)


def test_e_a_fraction_per_joint_must_match_the_joints(tmp_path):
    with pytest.raises(ScenarioError, match=r"\[motors.torque_fraction\] 3 torque fractions"):
        _study(tmp_path, _scenario(*SLOW, motors="[motors]\ntorque_fraction = [1, 1, 1]"))


def test_e_peak_and_fraction_reach_the_envelope_and_the_hold_bound(tmp_path, slow_study):
    """Motor-side data through a gear of 100 with a peak below the stall torque on j2; then
    the URDF motors at 60 % (stall and peak both scaled, the no-load speed kept)."""
    motors = ("[motors]\nstall_torque = [0.6, 0.15]\nno_load_speed = [300.0, 300.0]\n"
              "gear_ratio = 100.0\npeak_torque = [0.8, 0.1]")
    given = _study(tmp_path, _scenario(*SLOW, motors=motors))
    np.testing.assert_allclose(given.motors.stall_torque, EFFORT, rtol=1e-12)
    np.testing.assert_allclose(given.motors.peak_torque, (80.0, 10.0), rtol=1e-12)
    np.testing.assert_allclose(given.motors.no_load_speed, (3.0, 3.0), rtol=1e-12)
    expected, _, _ = _hand_bound(given.motion.q[[0, -1]], rest=(60.0, 10.0))  # min(stall, peak)
    assert given.problem.hold_bound().mass_kg == pytest.approx(expected, rel=REL)

    scaled = _study(tmp_path, _scenario(*SLOW, motors="[motors]\ntorque_fraction = 0.6"))
    np.testing.assert_allclose(scaled.motors.stall_torque, np.multiply(EFFORT, 0.6), rtol=1e-12)
    np.testing.assert_allclose(scaled.motors.peak_torque, np.multiply(EFFORT, 0.6), rtol=1e-12)
    np.testing.assert_allclose(scaled.motors.no_load_speed, (VELOCITY, VELOCITY), rtol=1e-12)
    qd = np.array([[-1.0, 2.0]])  # the whole envelope times 0.6 at every rate
    for a, b in zip(scaled.motors.limits(qd), slow_study.motors.limits(qd), strict=True):
        np.testing.assert_allclose(a, 0.6 * b, rtol=1e-12)
    expected, _, _ = _hand_bound(scaled.motion.q, rest=np.multiply(EFFORT, 0.6))
    assert scaled.problem.static_bound().mass_kg == pytest.approx(expected, rel=REL)

    per_joint = _study(tmp_path, _scenario(*SLOW, motors="[motors]\ntorque_fraction = [1, 0.5]"))
    np.testing.assert_allclose(per_joint.motors.peak_torque, (60.0, 7.5), rtol=1e-12)


# --- (f) the planar paper case: gravity does no work ---------------------------------------------


def test_f_planar_case_rest_bounds_are_unbounded(planar_study):
    problem = planar_study.problem
    hold, static = problem.hold_bound(), problem.static_bound()
    assert not hold.bounded and not static.bounded
    assert hold.to_dict()["mass_kg"] is None and static.joint is None
    assert not planar_study.motors.has_peak  # [motors] data without peak_torque: Eq. 32 alone
    assert "unbounded (gravity does no work on the actuated joints)" == static.summary()
