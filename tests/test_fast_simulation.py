"""The fast closed loop (dlcc_pin.simulate) against the plain one (tests/reference/closed_loop.py).

The plain loop evaluates paper Eq. 14-15 and 31-33 with numpy at every Runge-Kutta stage through
``ReducedModel.terms_from`` and ``Controller.command``; the fast one caches the desired motion in
Pinocchio's coordinates per step size, reads M_nn and h_n from one crba and one rnea, and does the
rest on Python floats. Same step, same payload: the recorded state, configurations, end-effector
and tracking error (and orientation error [rad]) agree to 1e-12 (m, rad, m/s), torques and base
forces to 1e-9 N m (1e-12 relative to their ~100 N m), and the verdict (feasible, violation,
saturation) is the same, on every shipped scenario (the literal Puma one is refused by `dlcc
check`), in both controller modes (payload-aware and designed once), with and without strict
torques, for every controller kind; and on a small arm whose first joint is continuous (cos and
sin in Pinocchio's q; tests/reference/small_urdf.py).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.controllers import FeedbackLaw, LqrController
from dlcc_pin.dlcc import DlccProblem, find_dlcc
from dlcc_pin.errors import MissingMeshWarning
from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.simulate import simulate, stable_step

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.closed_loop import reference_ends, reference_simulate
    from tests.reference.small_urdf import SMALL_SCENARIO, SMALL_URDF
except ImportError:  # plain `pytest`: tests/ itself is on sys.path
    from reference.closed_loop import reference_ends, reference_simulate
    from reference.small_urdf import SMALL_SCENARIO, SMALL_URDF

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.toml") if p.stem != "puma_track_paper")
TRAJ_TOL = 1e-12  # x, q, v [rad, m, rad/s, m/s], ee and tracking error [m]
TORQUE_TOL = 1e-9  # tau, tau_cmd, base forces [N m, N]
HORIZON = 0.3  # [s] of each comparison run


@pytest.fixture(scope="module")
def studies(planar_study):
    """One built study per shipped scenario (the planar one from conftest)."""
    out = {"planar_square": planar_study}
    for name in SHIPPED:
        if name not in out:
            out[name] = build_study(load_scenario(SCENARIOS / f"{name}.toml"))
    return out


def assert_same_run(fast, ref):
    assert len(fast.t) == len(ref.t)
    assert fast.feasible == ref.feasible and fast.completed == ref.completed
    assert fast.saturated == ref.saturated
    if ref.violation is None:
        assert fast.violation is None
    else:
        v, w = fast.violation, ref.violation
        assert (v.constraint, v.time, v.joint) == (w.constraint, w.time, w.joint)
        assert v.value == pytest.approx(w.value, rel=1e-12, abs=1e-12)
    a, b = fast.arrays(), ref.arrays()
    for key in ("t", "x", "q", "v", "q_des", "v_des", "ee", "ee_des", "tracking_error"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=TRAJ_TOL, err_msg=key)
    for key in ("tau", "tau_cmd", "tau_min", "tau_max", "base_forces"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=TORQUE_TOL, err_msg=key)
    assert ("orientation_error" in a) is ("orientation_error" in b)
    if "orientation_error" in b:  # [rad]: a task with orientation rows (panda_whole_arm)
        np.testing.assert_allclose(
            a["orientation_error"], b["orientation_error"], rtol=0, atol=TRAJ_TOL
        )


def variant(study, *, aware, strict=False):
    """The study's DLCC problem in another controller mode (no rebuild of the robot)."""
    sc = study.scenario
    return DlccProblem(
        study.empty,
        study.task,
        study.motors,
        study.controller_factory,
        tolerance=sc.tolerance,
        payload_aware=aware,
        strict_torque=strict,
        dt=sc.dt,
        dt_max=sc.dt_max,
    )


def both(problem, mass, *, horizon=HORIZON, controller=None, strict=None):
    """The fast and the plain run of ``problem`` at ``mass`` [kg], same step."""
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(mass))
    ctrl = controller(plant) if controller else problem.controller_for(plant)
    dt = stable_step(plant, ctrl, horizon, dt_max=problem.dt_max)
    kw = dict(
        tolerance=problem.tolerance,
        dt=dt,
        duration=horizon,
        strict_torque=problem.strict_torque if strict is None else strict,
    )
    return (
        simulate(plant, ctrl, problem.motors, problem.task, **kw),
        reference_simulate(plant, ctrl, problem.motors, problem.task, **kw),
    )


@pytest.mark.parametrize("strict", [False, True], ids=["clipped", "strict"])
@pytest.mark.parametrize("aware", [True, False], ids=["payload_aware", "designed_once"])
@pytest.mark.parametrize("name", SHIPPED)
def test_fast_loop_equals_plain_loop(studies, name, aware, strict):
    """Every shipped scenario at half its open-loop bound (feasible or not, as it comes)."""
    problem = variant(studies[name], aware=aware, strict=strict)
    mass = round(0.5 * min(problem.open_loop_bound().mass_kg, 50.0), 2)
    assert_same_run(*both(problem, mass))


@pytest.mark.parametrize("aware", [True, False], ids=["payload_aware", "designed_once"])
@pytest.mark.parametrize(
    "overrides",
    [
        {"controller": "lqr"},
        {"controller": "computed_torque"},
        {"controller": "lqr", "feedforward": False},
        {"feedforward": False},
        {"design_times": [0.0, 6.0, 12.0]},
    ],
    ids=["lqr", "computed_torque", "lqr_feedback_only", "ghjb_feedback_only", "ghjb_schedule"],
)
def test_every_controller_kind(planar_study, overrides, aware):
    """Planar case, 2 s, at a payload where the motors saturate (30 kg > the 27 kg bound)."""
    sc = planar_study.scenario.with_overrides(payload_aware=aware, **overrides)
    problem = build_study(sc, motion=planar_study.motion).problem
    fast, ref = both(problem, 30.0, horizon=2.0)
    assert_same_run(fast, ref)


@pytest.mark.parametrize("aware", [True, False], ids=["payload_aware", "designed_once"])
@pytest.mark.parametrize(
    "overrides",
    [{"controller": "lqr"}, {"controller": "computed_torque"}, {"design_times": [0.0, 3.0, 6.0]}],
    ids=["lqr", "computed_torque", "ghjb_schedule"],
)
def test_every_controller_kind_on_six_joints(studies, overrides, aware):
    """The whole arm (six non-redundant joints: the numpy-and-LAPACK stage), 0.1 s, 2 kg on
    weak motors (8 N m: they saturate), every law form: constant and scheduled gains,
    the inertia-weighted GHJB law and computed torque, each with the plant's and a frozen
    design model's dynamics."""
    study = studies["panda_whole_arm"]
    weak = dict(stall_torque=[8.0] * 6, no_load_speed=[2.0] * 6)  # [N m], [rad/s]
    if aware and "design_times" in overrides:
        # the 18-state scheduled design for 2 kg loses admissibility at a design time (the
        # shipped box is the empty robot's, issue 20): the 12-state law, as before
        overrides = {**overrides, "controller.integral": False}
    sc = study.scenario.with_overrides(payload_aware=aware, **weak, **overrides)
    problem = build_study(sc, motion=study.motion).problem
    assert problem.empty.m >= 4
    fast, ref = both(problem, 2.0, horizon=0.1)
    assert fast.saturated > 0.0
    assert_same_run(fast, ref)


def test_a_law_without_explicit_form_goes_through_command(planar_study):
    """A controller whose feedback_law() is "generic" is evaluated through its command() (the
    numpy path), still equal to the plain loop; so is a designed-once one."""

    calls = []

    class Opaque(LqrController):
        def feedback_law(self):
            return FeedbackLaw("generic", "Mh")

        def command(self, k, x, plant=None):
            calls.append(k)
            return super().command(k, x, plant)

    problem = planar_study.problem
    factory = lambda design: Opaque(design, 1.0, 1e-4)  # noqa: E731
    fast, ref = both(problem, 30.0, horizon=1.0, controller=factory)
    assert_same_run(fast, ref)
    assert len(calls) > 2 * 4 * len(fast.t)  # eigenvalue probes, then 4 stages a step, twice


def test_margins_are_continuous_and_match_the_verdict(planar_study):
    """margins["tracking"] = max error / alpha (recomputed from the recorded errors), <= 1 iff
    feasible; margin_cap runs on past the violation for the margin but records exactly the
    stopped run."""
    problem = variant(planar_study, aware=False)
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(8.0))
    ctrl = problem.controller_for(plant)
    kw = dict(tolerance=problem.tolerance, dt=0.0025, duration=3.0)
    stopped = simulate(plant, ctrl, problem.motors, problem.task, **kw)
    assert not stopped.feasible and not stopped.completed
    assert stopped.margins["tracking"] == pytest.approx(
        stopped.tracking_error.max() / problem.tolerance, rel=1e-15
    )
    on = simulate(plant, ctrl, problem.motors, problem.task, margin_cap=3.0, **kw)
    assert on.margin > stopped.margin > 1.0
    assert_same_run(on, stopped)
    full = simulate(plant, ctrl, problem.motors, problem.task, stop_on_violation=False, **kw)
    assert full.margins["tracking"] == pytest.approx(full.tracking_error.max() / 0.01)
    assert math.isclose(on.margin, min(full.margin, on.margin))
    light = simulate(plant.with_robot(plant.robot.with_payload(1.0)), ctrl, problem.motors,
                     problem.task, **kw)
    assert light.feasible and light.margin <= 1.0


class _OnlyX:
    """The planar task's x row alone (its other attributes the task's): the desired y of its
    targets then comes from forward kinematics of the desired motion."""

    def __init__(self, task):
        self.__dict__.update(task.__dict__)
        self.rows, self._task = [0], task

    def target_batch(self, times):
        return (self._task.target_batch(times)[0][:, :1],)


def test_scratch_rows_do_not_leak_into_the_desired_motion(planar_study):
    """A stage writes its state into the step grid's Pinocchio rows (scratch rows, not copied):
    after a run that leaves the desired motion, the grid's targets for another task are still
    the desired motion's (forward kinematics of the paper coordinates, to 1e-12 m)."""
    from dlcc_pin.simulate import StepTargets, stage_grid

    problem = variant(planar_study, aware=False)
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(8.0))
    ctrl = problem.controller_for(plant)
    run = simulate(plant, ctrl, problem.motors, problem.task, tolerance=problem.tolerance,
                   dt=0.0025, duration=3.0, stop_on_violation=False)
    assert np.abs(run.ee[:, 1] - run.ee_des[:, 1]).max() > 1e-3  # the run left the motion in y
    grid = stage_grid(plant, round(3.0 / 0.0025), 3.0)
    only_x = _OnlyX(problem.task)
    later = grid.task_targets(only_x)
    steps = slice(0, grid.n_half, 2)
    plain = StepTargets(plant.robot, only_x, grid.half[steps], grid.q_d[steps])
    np.testing.assert_allclose(later.desired_ee, plain.desired_ee, rtol=0, atol=1e-12)
    np.testing.assert_allclose(later.desired_ee[:, 1], run.ee_des[:, 1], rtol=0, atol=1e-9)


CONFIRMED = [(name, aware) for name in SHIPPED for aware in (False, True)]  # (scenario, aware)


@pytest.mark.parametrize(("name", "aware"), CONFIRMED,
                         ids=[f"{n}-{'aware' if a else 'once'}" for n, a in CONFIRMED])
def test_the_reference_loop_confirms_the_dlcc(studies, name, aware):
    """The fast search's answer holds in the plain loop: at the DLCC the reference run is
    feasible, at the next grid payload infeasible with the same violation (constraint, time,
    joint), both at the search's own step; so a search on the reference loop's verdicts
    (monotone, as the bisection assumes) ends on the same grid point."""
    sc = studies[name].scenario.with_overrides(payload_aware=aware)
    problem = build_study(sc, motion=studies[name].motion).problem
    res = find_dlcc(problem, precision=sc.precision, m_max=sc.m_max, progress=False)
    assert res.next_infeasible_kg is not None  # bracketed: both ends are grid payloads
    for mass, fast, ref in reference_ends(problem, res):
        assert ref.feasible == fast.feasible == (mass == res.dlcc_kg), (name, mass)
        if not ref.feasible:
            v, w = fast.violation, ref.violation
            assert (v.constraint, v.time, v.joint) == (w.constraint, w.time, w.joint)


@pytest.fixture(scope="module")
def turn_study(tmp_path_factory):
    """The small arm of tests/reference/small_urdf.py, whose first joint is continuous."""
    folder = tmp_path_factory.mktemp("turn")
    (folder / "small.urdf").write_text(SMALL_URDF)
    (folder / "small.toml").write_text(SMALL_SCENARIO)
    return _without_its_mesh(load_scenario(folder / "small.toml"))


def _without_its_mesh(scenario, **kw):
    """build_study of the small arm (its base link's visual mesh is missing on purpose)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingMeshWarning)
        return build_study(scenario, **kw)


TURN_CASES = [("weak", False), ("weak", True), ("urdf", False)]  # (motors, payload-aware)


@pytest.mark.parametrize(("motors", "aware"), TURN_CASES,
                         ids=[f"{m}-{'aware' if a else 'once'}" for m, a in TURN_CASES])
@pytest.mark.parametrize("controller", ["ghjb", "lqr", "computed_torque"])
def test_fast_loop_equals_plain_loop_with_a_continuous_joint(turn_study, controller, motors,
                                                             aware):
    """A continuous joint among the non-redundant ones (cos and sin in Pinocchio's q: the
    numpy-and-LAPACK stage, though only two joints), every law form, 2 kg: on weak motors
    (0.5 and 0.25 N m: they saturate, and the run stops at its tracking violation) over
    0.5 s, and on the URDF's motors (none saturates) over the 1 s motion (which the GHJB and
    LQR runs complete; the computed-torque one, designed for the empty arm, leaves its
    tolerance on the way)."""
    overrides = {"controller": controller, "payload_aware": aware}
    if motors == "weak":
        overrides.update(stall_torque=[0.5, 0.25], no_load_speed=[3.0, 3.0])
    sc = turn_study.scenario.with_overrides(**overrides)
    problem = _without_its_mesh(sc, motion=turn_study.motion).problem
    robot = problem.empty.robot
    assert [robot.pinocchio_slots(int(i))[0] for i in problem.empty.idx_nr] == ["angle", "same"]
    fast, ref = both(problem, 2.0, horizon=0.5 if motors == "weak" else 1.0)
    assert (fast.saturated > 0.0) is (motors == "weak")
    assert_same_run(fast, ref)


def test_the_reference_engine_is_the_packages_plain_loop(planar_study):
    """dlcc_pin.reference_loop is the package's plain loop (tests/reference re-exports it): on
    the planar case it gives the fast loop's run to the usual bounds, without margins."""
    from dlcc_pin.reference_loop import reference_simulate as package_reference

    assert package_reference is reference_simulate
    problem = planar_study.problem
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(3.0))
    ctrl = problem.controller_for(plant)
    kw = dict(tolerance=problem.tolerance, duration=1.0, dt=0.001)
    fast = simulate(plant, ctrl, problem.motors, problem.task, **kw)
    ref = package_reference(plant, ctrl, problem.motors, problem.task, **kw)
    assert ref.margins == {} and fast.margins  # the reference measures no margins
    assert_same_run(fast, ref)
