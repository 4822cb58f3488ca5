"""Reduced state-space model of the non-redundant coordinates (paper Eq. 10-15).

The coordinates split as ``q = [q_r, q_nr]`` (Eq. 10): ``q_r`` are fixed by the holonomic path
constraints and the nonholonomic constraints, so they are known functions of time (the desired
motion); ``q_nr`` (as many as task coordinates) carry the dynamics. The rows of Eq. 9 that belong
to ``q_nr`` give (Eq. 12)

    U_nr = M_nn(q) qddot_nr + h_n,     h_n = M_nr(q) qddot_r + C_nr(q, qdot) + G_nr(q),

and with ``x = [q_nr, qdot_nr]`` (Eq. 13) the state-space model ``xdot = f(x, t) + g(x, t) u``
(Eq. 14-15) has ``f = [qdot_nr; -M_nn^-1 h_n]`` and ``g = [0; M_nn^-1]``. The base forces
``U_r = M_rr qddot_r + M_rn qddot_nr + C_r + G_r`` are reported, not limited.

Note the paper writes ``M_{r,nr}`` in the second block row of Eq. 11; for the non-redundant row
the block multiplying ``qddot_r`` is ``M[nr, r]`` (= ``M[r, nr]'``, M is symmetric).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .constraints import ConstraintSet
from .errors import ConstraintError, ShapeError
from .friction import JointFriction
from .motion import DesiredMotion
from .robot import RobotModel


def small_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve A x = b; closed form for 1x1 and 2x2 systems (numpy's call overhead dominates
    there), ``np.linalg.solve`` otherwise."""
    n = A.shape[0]
    if n == 1:
        return b / A[0, 0]
    if n == 2:
        a, c, d, e = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
        det = a * e - c * d
        return np.array([(e * b[0] - c * b[1]) / det, (a * b[1] - d * b[0]) / det])
    return np.linalg.solve(A, b)


class ReducedTerms:
    """Dynamic terms of the reduced model at one time and state (read-only by convention).

    Attributes:
        q, qdot: full paper coordinates and rates, shape (n_s,).
        qddot_r: accelerations of the redundant coordinates, shape (n_r,).
        M_nn: inertia of the non-redundant coordinates, shape (m, m).
        h_n: ``M_nr qddot_r + C_nr + G_nr`` [N m], shape (m,).
        M_rn: coupling block ``M[r, nr]``, shape (n_r, m) (computed on first access).
        h_r: ``M_rr qddot_r + C_r + G_r`` [N, N m], shape (n_r,) (computed on first access).

    A plain slotted class rather than a frozen dataclass: it is built at every Runge-Kutta stage,
    and the redundant blocks are only needed where base forces are recorded.
    """

    __slots__ = ("M", "M_nn", "_h_r", "_model", "b", "h_n", "q", "qddot_r", "qdot")

    def __init__(self, q, qdot, qddot_r, M_nn, h_n, M, b, model):
        self.q = q
        self.qdot = qdot
        self.qddot_r = qddot_r
        self.M_nn = M_nn
        self.h_n = h_n
        self.M = M
        self.b = b
        self._model = model
        self._h_r = None

    @property
    def M_rn(self) -> np.ndarray:
        return self.M[self._model._ix_rn]

    @property
    def h_r(self) -> np.ndarray:
        if self._h_r is None:
            r = self._model.idx_r
            self._h_r = self.M[self._model._ix_rr] @ self.qddot_r + self.b[r]
        return self._h_r

    def acceleration(self, u: np.ndarray) -> np.ndarray:
        """qddot_nr = M_nn^-1 (u - h_n) (paper Eq. 14-15)."""
        return small_solve(self.M_nn, u - self.h_n)

    def base_forces(self, qddot_nr: np.ndarray) -> np.ndarray:
        """U_r = M_rn qddot_nr + h_r: forces the prescribed base coordinates need [N, N m]."""
        return self.M_rn @ qddot_nr + self.h_r


class ReducedModel:
    """The non-redundant dynamics of a robot along a desired motion.

    Args:
        robot: the plant (its payload included).
        motion: the desired motion (gives q_r(t), qdot_r(t), qddot_r(t)).
        nonredundant: names of the non-redundant coordinates q_nr (the controlled joints).
        constraints: optional; when given, checked to involve only the redundant coordinates
            outside the task, so that q_r really is a function of time alone.
    """

    def __init__(
        self,
        robot: RobotModel,
        motion: DesiredMotion,
        nonredundant: Sequence[str],
        constraints: ConstraintSet | None = None,
        friction: JointFriction | None = None,
    ):
        self.robot = robot
        self.motion = motion
        #: joint friction of this model (:mod:`dlcc_pin.friction`), None for none; a plant's
        #: friction, and its controllers' when the feed-forward knows it
        self.friction = friction if friction is not None and friction.any else None
        self.idx_nr = np.array([robot.index(n) for n in nonredundant], dtype=int)
        if len(set(self.idx_nr.tolist())) != len(self.idx_nr) or len(self.idx_nr) == 0:
            raise ConstraintError(f"non-redundant coordinates must be distinct: {nonredundant}")
        self.idx_r = np.array([i for i in range(robot.n) if i not in set(self.idx_nr)], int)
        self.nonredundant = tuple(nonredundant)
        self.redundant = tuple(robot.coordinate_names[i] for i in self.idx_r)
        if motion.q.shape[1] != robot.n:
            raise ShapeError("motion.q", (len(motion.t), robot.n), motion.q.shape)
        if constraints is not None:
            self._check_partition(constraints)
        self._ix_rn = np.ix_(self.idx_r, self.idx_nr)
        self._ix_rr = np.ix_(self.idx_r, self.idx_r)
        self._ix_nn = np.ix_(self.idx_nr, self.idx_nr)
        self._ix_nr = np.ix_(self.idx_nr, self.idx_r)
        # feed-forward of the empty robot and per kg of payload, by time grid (shared by the
        # with_robot() copies): inverse dynamics is affine in the point payload's mass
        self._ff_cache: dict = {}
        # samples of the motion at the simulator's stage times, by step count (simulate.StageGrid)
        self._grid_cache: dict = {}
        self._disk: tuple | None = None  # (DiskCache, motion key): see attach_cache

    def _check_partition(self, cset: ConstraintSet) -> None:
        task_dim = sum(c.dim for c in cset.constraints if c.kind == "task")
        if task_dim != len(self.idx_nr):
            raise ConstraintError(
                f"{len(self.idx_nr)} non-redundant coordinates ({', '.join(self.nonredundant)}) "
                f"but the task has {task_dim} rows; they must match (paper Eq. 10)"
            )
        red = set(self.idx_r.tolist())
        for c in cset.constraints:
            if c.kind == "task":
                continue
            coords = c.coordinates(self.robot)
            if coords is not None and not set(coords) <= red:
                names = [self.robot.coordinate_names[i] for i in coords if i not in red]
                raise ConstraintError(
                    f"constraint {c.name!r} involves the non-redundant coordinate(s) "
                    f"{', '.join(names)}; extra and nonholonomic constraints may only act on "
                    f"the redundant coordinates ({', '.join(self.redundant)})"
                )

    @property
    def m(self) -> int:
        """Number of non-redundant coordinates (= inputs)."""
        return len(self.idx_nr)

    @property
    def n_x(self) -> int:
        """State dimension 2 m."""
        return 2 * len(self.idx_nr)

    def with_robot(self, robot: RobotModel) -> ReducedModel:
        """The same partition and motion on another robot (e.g. with a payload)."""
        other = ReducedModel(robot, self.motion, self.nonredundant, friction=self.friction)
        if robot._empty_model is self.robot._empty_model:
            other._ff_cache = self._ff_cache
            other._grid_cache = self._grid_cache
            other._disk = self._disk
        return other

    def with_friction(self, friction: JointFriction | None) -> ReducedModel:
        """The same model with another joint friction (None: without); the feed-forward
        cache is its own (friction is in the feed-forward)."""
        other = ReducedModel(self.robot, self.motion, self.nonredundant, friction=friction)
        other._grid_cache = self._grid_cache
        return other

    # -- desired quantities -------------------------------------------------------------------

    def desired_state(self, t: float | np.ndarray):
        """x_d(t) = [q_nr_d, qdot_nr_d] and its derivative xdot_d = [qdot_nr_d, qddot_nr_d]."""
        q, qd, qdd = self.motion.sample(t)
        x = np.concatenate([q[..., self.idx_nr], qd[..., self.idx_nr]], axis=-1)
        xd = np.concatenate([qd[..., self.idx_nr], qdd[..., self.idx_nr]], axis=-1)
        return x, xd

    def full_state(self, x: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray):
        """Assemble full (q, qdot) from x and the desired redundant coordinates."""
        m = self.m
        q = q_d.copy()
        qd = qd_d.copy()
        q[self.idx_nr] = x[:m]
        qd[self.idx_nr] = x[m:]
        return q, qd

    # -- dynamics -----------------------------------------------------------------------------

    def terms_from(
        self, x: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray
    ) -> ReducedTerms:
        """Reduced terms at state x, with the desired full motion (q_d, qd_d, qdd_d) at the
        same time supplying the redundant coordinates."""
        q, qd = self.full_state(x, q_d, qd_d)
        M, b = self.robot.mass_matrix_and_bias(q, qd)
        if self.friction is not None:  # friction opposes the motion: in the bias, all rows
            b = b + self.friction.torque(qd)
        qdd_r = qdd_d[self.idx_r]
        h_n = M[self._ix_nr] @ qdd_r + b[self.idx_nr]
        return ReducedTerms(q, qd, qdd_r, M[self._ix_nn], h_n, M, b, self)

    def terms(self, t: float, x: np.ndarray) -> ReducedTerms:
        """Reduced terms at time t [s] and state x (2 m,)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_x,):
            raise ShapeError("x", (self.n_x,), x.shape)
        q_d, qd_d, qdd_d = self.motion.sample(float(t))
        return self.terms_from(x, q_d, qd_d, qdd_d)

    def f_g(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f(x, t) (2m,) and g(x, t) (2m, m) of ``xdot = f + g u`` (paper Eq. 14-15)."""
        T = self.terms(t, x)
        Minv = np.linalg.inv(T.M_nn)
        m = self.m
        f = np.concatenate([x[m:], -Minv @ T.h_n])
        g = np.zeros((2 * m, m))
        g[m:] = Minv
        return f, g

    def xdot(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Right-hand side f + g u of the reduced model."""
        T = self.terms(t, x)
        return np.concatenate([x[self.m :], T.acceleration(np.asarray(u, dtype=float))])

    def inverse_dynamics(self, t: float, x: np.ndarray, qddot_nr: np.ndarray) -> np.ndarray:
        """U_nr = M_nn qddot_nr + h_n at (t, x) (paper Eq. 12) [N m]."""
        T = self.terms(t, x)
        return T.M_nn @ qddot_nr + T.h_n

    def attach_cache(self, cache, motion_key: str) -> None:
        """Keep the feed-forward terms (:meth:`feedforward`) in a
        :class:`~dlcc_pin.cache.DiskCache` too, under keys derived from ``motion_key`` (the
        key of this robot's desired motion), the non-redundant coordinates and the times."""
        self._disk = None if cache is None else (cache, motion_key)

    def _inverse_dynamics_terms(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau0, tau1) at ``times``: U_nr of the empty robot and per kg of payload [N m]."""
        q, qd, qdd = self.motion.sample(times)
        empty = self.robot.with_payload(0.0)
        unit = self.robot.with_payload(1.0)
        tau0 = empty.inverse_dynamics_batch(q, qd, qdd)[:, self.idx_nr]
        tau1 = unit.inverse_dynamics_batch(q, qd, qdd)[:, self.idx_nr] - tau0
        if self.friction is not None:  # the same for every payload: in tau0
            tau0 = tau0 + self.friction.torque(qd)[:, self.idx_nr]
        return tau0, tau1

    def feedforward(self, times: np.ndarray) -> np.ndarray:
        """Inverse-dynamics torques along the desired motion, U_nr(t_k), shape (len, m)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        key = (len(times), hash(times.tobytes()))
        if key not in self._ff_cache:
            if self._disk is None or len(times) < 64:
                tau0, tau1 = self._inverse_dynamics_terms(times)
            else:
                from .cache import cache_key

                disk, motion_key = self._disk
                fr = self.friction  # in the key: the feed-forward includes it
                extra = b"" if fr is None else (fr.viscous.tobytes() + fr.coulomb.tobytes()
                                                + repr(fr.smoothing).encode())
                extra += np.asarray(self.robot.model.armature).tobytes()  # [motors] armature
                name = cache_key(motion_key, repr(self.nonredundant), times.tobytes() + extra)

                def compute():
                    tau0, tau1 = self._inverse_dynamics_terms(times)
                    return {"tau0": tau0, "tau1": tau1}

                terms = disk.fetch("feedforward", name, ("tau0", "tau1"), compute)[0]
                tau0, tau1 = terms["tau0"], terms["tau1"]
            if len(self._ff_cache) > 16:  # a few grids per study; keep memory bounded
                self._ff_cache.clear()
            self._ff_cache[key] = (tau0, tau1)
        tau0, tau1 = self._ff_cache[key]
        return tau0 + self.robot.payload_mass * tau1

    def error_dynamics(self, t_star: float):
        """Tracking-error model frozen at time ``t_star`` [s].

        With e = x - x_d(t*) and u = u_ff(t*) + du, ``edot = f_e(e) + g_e(e) du`` where
        ``f_e(e) = f(x_d + e) + g(x_d + e) u_ff - xdot_d`` and ``g_e(e) = g(x_d + e)``, so that
        ``f_e(0) = 0``. Returns ``(f_e, g_e, f_batch, g_batch)`` callables.
        """
        x_d, xdot_d = self.desired_state(float(t_star))
        u_ff = self.feedforward(np.array([t_star]))[0]
        return self._frozen_dynamics(float(t_star), x_d, u_ff, xdot_d)

    def state_dynamics(self, t_star: float):
        """The non-redundant dynamics on the absolute state x = [q_nr, qdot_nr], frozen at time
        ``t_star`` [s] (redundant coordinates and their rates from the desired motion then):
        ``xdot = f(x) + g(x) u`` with ``f = [qdot_nr; -M_nn^-1 h_n]``, ``g = [0; M_nn^-1]``,
        no feed-forward: paper Eq. 16 literally, whose cost on x itself (Eq. 17) regulates the
        arm to x = 0. Returns ``(f, g, f_batch, g_batch)`` like :meth:`error_dynamics`.
        """
        n, m = 2 * self.m, self.m
        return self._frozen_dynamics(float(t_star), np.zeros(n), np.zeros(m), np.zeros(n))

    def _frozen_dynamics(self, t_star: float, x0, u0, xdot0):
        """``f(e) = f(x0 + e) + g(x0 + e) u0 - xdot0``, ``g(e) = g(x0 + e)`` at time t*.

        With joint friction the design sees its viscous part at the state's rates and its
        Coulomb part at the desired rates of t* (a constant over the box, so ``f_e(0) = 0``
        still holds): the feed-forward compensates the Coulomb friction, the feedback is
        designed on the smooth model (a tanh step of width v_s inside the box is nothing a
        polynomial value function can describe)."""
        q_d, qd_d, qdd_d = self.motion.sample(t_star)
        m = self.m
        fr = self.friction
        coulomb = None if fr is None else fr.coulomb * np.tanh(qd_d / fr.smoothing)

        def f_e(e):
            return batch(np.asarray(e, dtype=float)[None])[0][0]

        def g_e(e):
            return batch(np.asarray(e, dtype=float)[None])[1][0]

        def batch(E):
            """f and g at every row (the single-point f_e, g_e are its one-row case): one
            Pinocchio crba and rnea per node (RobotModel.mass_matrices_and_biases), the rest
            stacked; the GHJB design evaluates ~15 600 nodes for six states."""
            X = x0 + np.asarray(E, dtype=float)
            n_nodes = X.shape[0]
            idx_nr, idx_r = self.idx_nr, self.idx_r
            Q = np.repeat(q_d[None], n_nodes, axis=0)
            QD = np.repeat(qd_d[None], n_nodes, axis=0)
            Q[:, idx_nr] = X[:, :m]
            QD[:, idx_nr] = X[:, m:]
            M, b = self.robot.mass_matrices_and_biases(Q, QD)
            if fr is not None:  # viscous at the rates, Coulomb at the desired rates
                b = b + (fr.viscous * QD + coulomb)
            rows = idx_nr[:, None]
            # terms_from per node: M[ix_nn], M[ix_nr] @ qdd_r + b[idx_nr], the same products on
            # C-ordered blocks (fancy indexing after a slice returns them transposed in memory,
            # and BLAS would then sum in another order)
            M_nr = np.ascontiguousarray(M[:, rows, idx_r])
            h_n = M_nr @ qdd_d[idx_r] + b[:, idx_nr]
            Minv = np.linalg.inv(np.ascontiguousarray(M[:, rows, idx_nr]))
            F = np.empty_like(X)
            F[:, :m] = X[:, m:]
            F[:, m:] = (Minv @ (u0 - h_n)[:, :, None])[:, :, 0]
            F -= xdot0
            G = np.zeros((n_nodes, 2 * m, m))
            G[:, m:] = Minv
            return F, G

        last: dict[str, np.ndarray] = {}

        def cached(E):  # f_batch and g_batch are called on the same nodes: evaluate once
            E = np.asarray(E, dtype=float)
            X = last.get("X")
            if X is None or X.shape != E.shape or not np.array_equal(X, E):
                last["F"], last["G"] = batch(E)
                last["X"] = E.copy()
            return last["F"], last["G"]

        def f_batch(E):
            return cached(E)[0].copy()

        def g_batch(E):
            return cached(E)[1].copy()

        return f_e, g_e, f_batch, g_batch


__all__ = ["ReducedModel", "ReducedTerms", "small_solve"]
