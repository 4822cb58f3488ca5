"""Joint friction in the plant (dlcc_pin.friction; issue 23, item 1).

References, each independent of the code it checks:
* the coefficients against the URDF's <dynamics damping friction> written here and read back by
  Pinocchio's own parser (model.damping, model.friction);
* the simulated torques against Pinocchio's RNEA at the recorded (q, v, a) plus the friction law
  written out here, b v + f_c tanh(v / v_s): tau = M a + C + G + tau_f on the controlled joints,
  U_r the same on a prescribed joint (1e-9 N m);
* the fast loop against the plain loop of tests/reference/closed_loop.py (numpy per stage through
  ReducedModel.terms_from) on two, three and six controlled joints, every law form: the same
  bounds as tests/test_fast_simulation.py;
* the open-loop bound against the bound computed here from the frictionless feed-forward plus
  the friction law at the desired rates;
* the feed-forward that knows the friction tracks the exact model to round-off, the one that
  does not leaves an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.friction import JointFriction
from dlcc_pin.robot import load_robot
from dlcc_pin.scenario import build_study, load_scenario
from dlcc_pin.simulate import simulate, stable_step

try:  # `python -m pytest` from the repository root, or tests/ as a package
    from tests.reference.closed_loop import reference_simulate
    from tests.test_fast_simulation import assert_same_run
except ImportError:  # plain `pytest`: tests/ itself is on sys.path
    from reference.closed_loop import reference_simulate
    from test_fast_simulation import assert_same_run

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PLANAR = {"motors.viscous_friction": {"joint1": 2.0, "joint2": 1.0},
          "motors.coulomb_friction": {"joint1": 1.5, "joint2": 0.5}}

URDF = """<robot name="fr">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0.25 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="0.5"/><origin xyz="0.2 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit effort="20" velocity="4" lower="-3" upper="3"/><dynamics damping="0.7" friction="0.3"/>
  </joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="4" lower="-3" upper="3"/></joint>
</robot>
"""


def friction_torque(v, b, c, vs=0.01):
    return b * v + c * np.tanh(v / vs)


def test_coefficients_come_from_the_urdf_and_the_overrides(tmp_path):
    path = tmp_path / "fr.urdf"
    path.write_text(URDF)
    robot = load_robot(str(path), base="planar", ee_frame="l2", visuals=False)
    model = pin.buildModelFromUrdf(str(path))  # Pinocchio's own reading of <dynamics>
    f = JointFriction.from_robot(robot)
    j1 = robot.index("j1")
    assert f.viscous[j1] == model.damping[model.joints[model.getJointId("j1")].idx_v] == 0.7
    assert f.coulomb[j1] == 0.3 and f.viscous[robot.index("j2")] == 0.0
    assert np.all(f.viscous[:3] == 0.0)  # the base coordinates x_f, y_f, theta0
    g = JointFriction.from_robot(robot, viscous={"j2": 0.2}, urdf=False)
    assert g.viscous[j1] == 0.0 and g.viscous[robot.index("j2")] == 0.2 and not g.coulomb.any()
    with pytest.raises(Exception, match="unknown joint 'j9'; valid: x_f, y_f, theta0, j1, j2"):
        JointFriction.from_robot(robot, coulomb={"j9": 1.0})
    v = np.array([0.0, 0.0, 0.0, 0.02, -1.0])
    np.testing.assert_allclose(f.torque(v)[j1], friction_torque(0.02, 0.7, 0.3))


def test_bad_friction_keys_name_the_field():
    sc = load_scenario(SCENARIOS / "planar_square.toml")
    with pytest.raises(ScenarioError, match="viscous_friction"):
        sc.with_overrides(**{"motors.viscous_friction": {"joint1": -1.0}})
    with pytest.raises(ScenarioError, match="friction_smoothing"):
        sc.with_overrides(**{"motors.friction_smoothing": 0.0})
    with pytest.raises(ScenarioError, match="friction"):
        sc.with_overrides(**{"motors.friction": "sometimes"})
    with pytest.raises(ScenarioError, match=r"\[motors\].*unknown joint 'elbow'"):
        build_study(sc.with_overrides(**{"motors.coulomb_friction": {"elbow": 1.0}}))


@pytest.fixture(scope="module")
def planar_friction():
    sc = load_scenario(SCENARIOS / "planar_square.toml").with_overrides(**PLANAR)
    return build_study(sc)


def test_the_loop_applies_the_friction_law_to_the_controlled_joints(planar_friction):
    study = planar_friction
    run = study.problem.audited(study.problem.simulate(3.0, stop_on_violation=False))
    plant = study.empty.with_robot(study.empty.robot.with_payload(3.0))
    robot = plant.robot
    a = run.audit["a"]
    U = np.array([robot.rnea(q, v, acc) for q, v, acc in zip(run.q, run.v, a, strict=True)])
    j1, j2 = robot.index("joint1"), robot.index("joint2")
    U[:, j1] += friction_torque(run.v[:, j1], 2.0, 1.5)
    U[:, j2] += friction_torque(run.v[:, j2], 1.0, 0.5)
    np.testing.assert_allclose(U[:, plant.idx_nr], run.tau, atol=1e-9)
    assert np.abs(run.v[:, j1]).max() > 0.1  # the joints move: friction did work


@pytest.mark.parametrize("kind", ["ghjb", "lqr", "computed_torque"])
def test_fast_loop_equals_plain_loop_with_friction_on_two_joints(planar_friction, kind):
    sc = planar_friction.scenario.with_overrides(controller=kind)
    problem = build_study(sc, motion=planar_friction.motion).problem
    _both(problem, 30.0)  # saturating, 2 s


def test_fast_loop_equals_plain_loop_with_friction_on_three_joints():
    sc = load_scenario(SCENARIOS / "ur5_rail.toml").with_overrides(**{
        "motors.viscous_friction": {"shoulder_pan_joint": 3.0, "elbow_joint": 2.0},
        "motors.coulomb_friction": {"shoulder_lift_joint": 4.0}, "controller.integral": False})
    for kind in ("ghjb", "computed_torque"):
        _both(build_study(sc.with_overrides(controller=kind)).problem, 8.0)


def test_fast_loop_equals_plain_loop_with_friction_on_a_whole_arm():
    """Six controlled joints with integral action (the numpy stage) and the prescribed
    panda_joint3 with friction: its torque U_r carries it (RNEA + the law, written here)."""
    sc = load_scenario(SCENARIOS / "panda_whole_arm.toml").with_overrides(**{
        "motors.viscous_friction": {"panda_joint2": 4.0, "panda_joint3": 5.0},
        "motors.coulomb_friction": {"panda_joint4": 2.0, "panda_joint3": 1.0},
        "controller": "lqr"})
    study = build_study(sc)
    fast, _ = _both(study.problem, 2.0, horizon=0.2)
    plant = study.empty.with_robot(study.empty.robot.with_payload(2.0))
    j3 = plant.robot.index("panda_joint3")
    col = list(plant.redundant).index("panda_joint3")
    q_d, qd_d, qdd_d = plant.motion.sample(fast.t)
    expect = []
    for k in range(len(fast.t)):
        terms = plant.with_friction(None).terms_from(fast.x[k], q_d[k], qd_d[k], qdd_d[k])
        acc = np.linalg.solve(terms.M_nn, fast.tau[k] - terms.h_n
                              - friction_torque(fast.x[k][plant.m:], *_coeffs(plant)))
        expect.append(terms.base_forces(acc)[col] + friction_torque(qd_d[k, j3], 5.0, 1.0))
    np.testing.assert_allclose(np.asarray(fast.base_forces)[:, col], expect, atol=1e-9)


def _coeffs(plant):
    f = plant.friction.at(plant.idx_nr)
    return f.viscous, f.coulomb


def _both(problem, mass, *, horizon=2.0):
    plant = problem.empty.with_robot(problem.empty.robot.with_payload(mass))
    ctrl = problem.controller_for(plant)
    dt = stable_step(plant, ctrl, horizon, dt_max=problem.dt_max)
    kw = dict(tolerance=problem.tolerance, dt=dt, duration=horizon)
    fast = simulate(plant, ctrl, problem.motors, problem.task, **kw)
    ref = reference_simulate(plant, ctrl, problem.motors, problem.task, **kw)
    assert_same_run(fast, ref)
    return fast, ref


def test_the_open_loop_bound_adds_the_friction_at_the_desired_rates(planar_friction):
    study = planar_friction
    bound = study.problem.open_loop_bound()
    plain = study.empty.with_friction(None)
    t = np.concatenate([plain.motion.t, plain.motion.t[1:] - 1e-10])
    qd = plain.motion.sample(t)[1][:, plain.idx_nr]
    tau0 = plain.feedforward(t) + friction_torque(qd, np.array([2.0, 1.0]),
                                                  np.array([1.5, 0.5]))
    tau1 = plain.with_robot(plain.robot.with_payload(1.0)).feedforward(t) - plain.feedforward(t)
    lo, hi = study.motors.limits(qd)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(tau1 > 0, (hi - tau0) / tau1, np.where(tau1 < 0, (lo - tau0) / tau1,
                                                             np.inf))
    assert bound.mass_kg == pytest.approx(float(up.min()), rel=1e-12)
    assert bound.mass_kg < build_study(load_scenario(SCENARIOS / "planar_square.toml")) \
        .problem.open_loop_bound().mass_kg


def test_a_feedforward_that_knows_the_friction_tracks_the_exact_model():
    """Payload-aware at 2 kg (the exact model) with no motor limit reached: with the friction
    in the feed-forward the loop stays on the path to round-off; without it the friction is an
    unmodelled torque and the arm lags."""
    base = load_scenario(SCENARIOS / "planar_square.toml").with_overrides(
        payload_aware=True, **PLANAR)
    errors = {}
    for knows in (True, False):
        study = build_study(base.with_overrides(**{"motors.friction_feedforward": knows}))
        run = study.problem.simulate(2.0, stop_on_violation=False)
        errors[knows] = run.max_tracking_error
    assert errors[True] < 1e-6 < errors[False]


def test_a_urdf_damping_that_makes_the_plant_stiff_is_named():
    """The xArm7's URDF gives its wrist 2 N m s/rad of damping on a 1.4e-4 kg m^2 link (no rotor
    inertia): a 1.4e4 1/s pole of the plant itself, which no weight slows. The build warns,
    naming the joint, b, M and the way out; without the URDF's friction it does not."""
    from dlcc_pin.errors import StiffLoopWarning

    path = Path(__file__).resolve().parent / "data" / "xarm7_pose.toml"
    with pytest.warns(StiffLoopWarning, match=r"joint joint7's viscous friction b = 2 N m s/rad"
                                              r".*friction = \"none\""):
        build_study(load_scenario(path))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffLoopWarning)
        build_study(load_scenario(path).with_overrides(**{"motors.friction": "none"}))


def test_armature_adds_the_rotor_inertia_and_unstiffens_the_wrist():
    """[motors] armature: the reflected rotor inertia enters M's diagonal (and RNEA's J a) as
    Pinocchio's model.armature; on the xArm7's wrist 0.01 kg m^2 brings b / M from 1.4e4 to
    about 200 1/s, and the stiff-plant warning goes."""
    import warnings

    from dlcc_pin.errors import StiffLoopWarning

    path = Path(__file__).resolve().parent / "data" / "xarm7_pose.toml"
    plain = build_study(load_scenario(path).with_overrides(**{"motors.friction": "none"}))
    sc = load_scenario(path).with_overrides(**{"motors.armature": {"joint7": 0.01,
                                                                   "joint6": 0.02}})
    with warnings.catch_warnings():
        warnings.simplefilter("error", StiffLoopWarning)
        study = build_study(sc)
    x0 = study.empty.desired_state(0.0)[0]
    M_a = study.empty.terms(0.0, x0).M_nn
    M_0 = plain.empty.terms(0.0, x0).M_nn
    k7, k6 = study.empty.nonredundant.index("joint7"), study.empty.nonredundant.index("joint6")
    extra = np.zeros(len(M_a))
    extra[k7], extra[k6] = 0.01, 0.02
    np.testing.assert_allclose(M_a, M_0 + np.diag(extra), atol=1e-12)
    with pytest.raises(ScenarioError, match=r"\[motors.armature\].*unknown joint 'joint9'"):
        build_study(load_scenario(path).with_overrides(**{"motors.armature": {"joint9": 0.1}}))
