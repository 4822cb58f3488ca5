"""The frozen reduced dynamics evaluated at many nodes at once (ReducedModel.error_dynamics /
state_dynamics: f_batch, g_batch, what the GHJB design calls) equal the one-node functions f_e,
g_e bit for bit, so the batched path changes no design and no DLCC; and both agree with the
equations of motion from Pinocchio directly (M_nn qddot_nr + h_n = u, paper Eq. 12-15).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.robot import load_robot


@pytest.fixture(scope="module")
def reduced(planar_study):
    return planar_study.empty


@pytest.mark.parametrize("which", ["error", "state"])
def test_batch_equals_one_node_at_a_time_bit_for_bit(reduced, which):
    dynamics = (
        reduced.error_dynamics(3.21) if which == "error" else reduced.state_dynamics(7.5)
    )
    f_e, g_e, f_batch, g_batch = dynamics
    E = np.random.default_rng(3).normal(scale=0.3, size=(64, reduced.n_x))
    F, G = f_batch(E), g_batch(E)
    assert F.shape == (64, reduced.n_x) and G.shape == (64, reduced.n_x, reduced.m)
    assert np.array_equal(F, np.array([f_e(e) for e in E]))
    assert np.array_equal(G, np.array([g_e(e) for e in E]))
    assert np.array_equal(f_batch(E[:1])[0], f_e(E[0]))  # one node, and a new node set


def test_batch_obeys_the_equations_of_motion_from_pinocchio(reduced, planar_study):
    """At a node x: qddot_nr = f[m:] + g[m:] u solves M_nn qddot_nr + h_n = u, with M and the
    bias from pin.rnea on a planar-base model Pinocchio builds from the file."""
    t = 3.21
    *_, f_batch, g_batch = reduced.state_dynamics(t)
    m = reduced.m
    x = np.array([0.3, -0.4, 0.2, -0.1])
    F, G = f_batch(x[None])[0], g_batch(x[None])[0]
    u = np.array([1.5, -0.7])
    qddot_nr = F[m:] + G[m:] @ u
    # the full state: redundant coordinates from the desired motion at t, x for the arm
    q, qd, qdd = planar_study.motion.sample(t)
    q, qd = q.copy(), qd.copy()
    q[reduced.idx_nr], qd[reduced.idx_nr] = x[:m], x[m:]
    model = load_robot(planar_study.robot.source, base="planar", visuals=False).model
    data = model.createData()
    th = q[2]
    c, s = np.cos(th), np.sin(th)
    q_pin = np.concatenate([[q[0], q[1], c, s], q[3:]])
    # the arm joints are Pinocchio's last coordinates and do not rotate with the base frame
    acc = np.zeros(model.nv)
    acc[:3] = [c * qdd[0] + s * qdd[1], -s * qdd[0] + c * qdd[1], qdd[2]]
    v = np.concatenate([[c * qd[0] + s * qd[1], -s * qd[0] + c * qd[1], qd[2]], qd[3:]])
    acc[:2] += qd[2] * np.array([-s * qd[0] + c * qd[1], -c * qd[0] - s * qd[1]])
    acc[3:] = qddot_nr
    tau = pin.rnea(model, data, q_pin, v, acc)  # the arm's torques for this acceleration
    np.testing.assert_allclose(tau[3:], u, atol=1e-9)


class _HeldMotion:
    """A desired motion frozen at one configuration, rates and accelerations (all that
    ReducedModel.state_dynamics reads from a motion)."""

    def __init__(self, q, qd, qdd):
        self.q, self.qd, self.qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        self.q = self.q[None]
        self.t = np.zeros(1)

    def sample(self, t):
        return self.q[0], self.qd, self.qdd


def _arm3_continuous(tmp_path):
    from tests.reference.small_urdf import user_arm3_text

    text = user_arm3_text().replace(
        'name="shoulder" type="revolute"', 'name="shoulder" type="continuous"', 1
    )
    path = tmp_path / "arm3c.urdf"
    path.write_text(text)
    return load_robot(path, base="planar", ee_frame="tool", visuals=False)


# (robot, non-redundant coordinates): a planar root with three arm coordinates of six (the
# stacked products of M[nr, r] read C-ordered blocks), a prismatic rail (Pinocchio's q), and a
# continuous joint on a drive (the one-row fallback)
LAYOUTS = {
    "ur5_on_a_drive": (
        lambda tmp: load_robot("ur5", base="planar", ee_frame="tool0", visuals=False),
        ("shoulder_lift_joint", "elbow_joint", "wrist_1_joint"),
    ),
    "ur5_on_a_rail": (
        lambda tmp: load_robot("ur5", base="prismatic", axis="x", ee_frame="tool0", visuals=False),
        ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"),
    ),
    "continuous_shoulder_on_a_drive": (_arm3_continuous, ("elbow", "wrist")),
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_rows_and_node_batch_equal_one_at_a_time_on_every_layout(layout, tmp_path):
    """RobotModel.mass_matrices_and_biases = mass_matrix_and_bias row by row, and the frozen
    dynamics' node batch = f, g one node at a time, bit for bit (0 tolerance)."""
    from dlcc_pin.reduced import ReducedModel

    make, nonredundant = LAYOUTS[layout]
    robot = make(tmp_path).with_payload(0.7)
    rng = np.random.default_rng(11)
    n = robot.n
    Q = rng.normal(scale=0.6, size=(40, n))
    Qd = rng.normal(size=(40, n))
    M, b = robot.mass_matrices_and_biases(Q, Qd)
    one = [robot.mass_matrix_and_bias(q, qd) for q, qd in zip(Q, Qd, strict=True)]
    assert np.array_equal(M, np.array([r[0] for r in one]))
    assert np.array_equal(b, np.array([r[1] for r in one]))
    motion = _HeldMotion(Q[0], Qd[0], rng.normal(size=n))
    red = ReducedModel(robot, motion, nonredundant)
    f, g, f_batch, g_batch = red.state_dynamics(0.0)
    E = rng.normal(scale=0.3, size=(50, red.n_x))
    assert np.array_equal(f_batch(E), np.array([f(e) for e in E]))
    assert np.array_equal(g_batch(E), np.array([g(e) for e in E]))
