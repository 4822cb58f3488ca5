"""Tracking controllers on the reduced model: GHJB optimal feedback, LQR, computed torque.

All controllers act on the tracking error ``e = x - x_d(t)`` of the non-redundant state
``x = [q_nr, qdot_nr]`` and add an inverse-dynamics feed-forward along the desired motion,

    u = u_ff(t) + du(e, t),     u_ff(t) = M_nn(x_d) qddot_nr,d + h_n(x_d)    (paper Eq. 12),

so that the error dynamics ``edot = f_e(e) + g_e(e) du`` (see ``ReducedModel.error_dynamics``)
has ``f_e(0) = 0`` and the optimal-control problem of paper Eq. 16-17 is posed on ``e`` with the
cost ``integral(e'Q e + du' R du)``. The paper writes that cost on x itself; for a tracking task
the error is the natural state (paper's literal form would regulate the arm to q = 0).

Each controller has a *design model* (a :class:`ReducedModel`): the empty robot, or the robot
with the payload (``payload_aware``); by default it is designed once, before the payload search
(the paper's flow, Fig. 3), so the plant differs from it by the payload.

The simulator calls :meth:`Controller.prepare` once with all the times it will ask for, then
:meth:`Controller.command` with the index of the time, the state and the plant's terms.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ControllerError, ShapeError
from .lqr import central_jacobian, lqr_gain
from .reduced import ReducedModel, ReducedTerms
from .registry import Registry


def _as_matrix(value, n: int, name: str) -> np.ndarray:
    """A scalar, a diagonal (n,) or a full (n, n) weight as an (n, n) matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    if arr.shape == (n,):
        return np.diag(arr)
    if arr.shape == (n, n):
        return arr.copy()
    raise ShapeError(name, f"(), ({n},) or ({n}, {n})", arr.shape)


def linearize_error_dynamics(model: ReducedModel, t_star: float) -> tuple[np.ndarray, np.ndarray]:
    """A = d f_e / d e at e = 0 and B = g_e(0) of the error dynamics at time t* [s].

    Central differences on the batched f_e (:func:`~dlcc_pin.lqr.central_jacobian`, step
    ``FD_RELATIVE_STEP`` = 6e-6 rad, m, rad/s or m/s per error state).
    """
    _f_e, g_e, f_batch, _g_batch = model.error_dynamics(t_star)
    n = model.n_x
    return central_jacobian(f_batch, np.zeros(n)), g_e(np.zeros(n))


@dataclass(frozen=True)
class FeedbackLaw:
    """A prepared controller in one of the forms the fast simulator evaluates without calling
    :meth:`Controller.command`, per time index k of :meth:`Controller.prepare` and with
    ``e = x - x_d[k]``:

    * ``"gain"``: ``u = u_ff[k] - gain[k] e``;
    * ``"inertia_gain"``: ``u = u_ff[k] - Rinv M_nn^-1 (gain[k] e)`` with M_nn of the design
      model at the actual state (the GHJB law with a quadratic value function, paper Eq. 22);
    * ``"computed_torque"``: ``u = M_nn (qddot_d[k] - kp e_q - kd e_v) + h_n`` (design model);
    * ``"generic"``: anything else; the simulator calls :meth:`Controller.command`.

    ``needs`` says which design-model terms at the actual state the law uses: ``""``, ``"M"``
    or ``"Mh"``. Arrays are the controller's own (read-only by convention).
    """

    kind: str
    needs: str = ""
    u_ff: np.ndarray | None = None
    x_d: np.ndarray | None = None
    gain: np.ndarray | None = None
    Rinv: np.ndarray | None = None
    qdd_d: np.ndarray | None = None
    kp: np.ndarray | None = None
    kd: np.ndarray | None = None


class Controller(ABC):
    """Tracking controller on a reduced model (see the module docstring)."""

    name: str = "controller"
    #: whether ``[controller] feedforward = false`` (feedback only) means something for this type
    optional_feedforward: bool = True

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> Controller:
        """The controller a scenario's ``[controller]`` table describes (``spec`` is a
        :class:`~dlcc_pin.spec.ControllerSpec`: attributes named as the TOML keys), designed on
        ``design``. Every registered controller type implements it."""
        raise ControllerError(f"{cls.__name__} cannot be built from a scenario (no from_spec)")

    def __init__(self, design: ReducedModel, feedforward: bool = True):
        self.design = design
        self.feedforward = bool(feedforward)
        self._times: np.ndarray | None = None
        self._u_ff: np.ndarray | None = None
        self._x_d: np.ndarray | None = None
        self._qdd_d: np.ndarray | None = None

    def prepare(self, times: np.ndarray, plant: ReducedModel | None = None) -> None:
        """Precompute the feed-forward and desired states at every time the simulator uses.

        When ``plant`` uses the same robot object as the design model, the plant's dynamic
        terms are reused instead of being computed twice.
        """
        times = np.asarray(times, dtype=float)
        self.design_is_plant = plant is not None and plant.robot is self.design.robot
        self._times = times
        self._u_ff = self.design.feedforward(times)
        if not self.feedforward:  # feedback only: the paper's controller taken literally
            self._u_ff = np.zeros_like(self._u_ff)
        q_d, qd_d, qdd_d = self.design.motion.sample(times)
        self._q_full = (q_d, qd_d, qdd_d)
        nr = self.design.idx_nr
        self._x_d = np.concatenate([q_d[:, nr], qd_d[:, nr]], axis=1)
        self._qdd_d = qdd_d[:, nr]

    def is_prepared(self, times: np.ndarray, plant: ReducedModel | None = None) -> bool:
        """Whether the last :meth:`prepare` was for this very ``times`` array and a plant that
        shares (or not) the design robot as this one does (then preparing again changes
        nothing)."""
        shared = plant is not None and plant.robot is self.design.robot
        return self._times is times and shared == self.design_is_plant

    def _design_terms(self, k: int, x: np.ndarray, plant: ReducedTerms | None) -> ReducedTerms:
        """Terms of the design model at the actual state (shared with the plant if the same)."""
        if plant is not None and self.design_is_plant:
            return plant
        q_d, qd_d, qdd_d = self._q_full
        return self.design.terms_from(x, q_d[k], qd_d[k], qdd_d[k])

    design_is_plant: bool = False

    @abstractmethod
    def command(self, k: int, x: np.ndarray, plant: ReducedTerms | None = None) -> np.ndarray:
        """Commanded torques u (m,) at time index k and state x (2m,)."""

    def feedback_law(self) -> FeedbackLaw:
        """The prepared law in a form the fast simulator evaluates itself (call after
        :meth:`prepare`); ``"generic"`` unless a subclass says more."""
        return FeedbackLaw("generic", "Mh")

    def describe(self) -> dict:
        """What a report needs to say about this controller."""
        return {
            "name": self.name,
            "payload_aware": self.design_is_plant,
            "feedforward": self.feedforward,
        }


class LqrController(Controller):
    """u = u_ff(t) - K(t) e, K from the LQR of the error dynamics linearised at design times.

    Args:
        design: design model.
        Q, R: weights on e (2m x 2m) and du (m x m).
        design_times: times [s] of the designs; one time gives a frozen gain, several a gain
            schedule interpolated linearly in time (held constant outside).
    """

    name = "lqr"

    def __init__(
        self,
        design: ReducedModel,
        Q,
        R,
        design_times: Sequence[float] = (0.0,),
        feedforward: bool = True,
    ):
        super().__init__(design, feedforward)
        n, m = design.n_x, design.m
        self.Q = _as_matrix(Q, n, "Q")
        self.R = _as_matrix(R, m, "R")
        self.design_times = np.array(sorted(design_times), dtype=float)
        gains = []
        for ts in self.design_times:
            A, B = linearize_error_dynamics(design, float(ts))
            gains.append(lqr_gain(A, B, self.Q, self.R)[0])
        self.gains = np.array(gains)
        self._K = None

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> LqrController:
        return cls(design, spec.Q, spec.R, spec.design_times, feedforward=spec.feedforward)

    def prepare(self, times, plant=None):
        super().prepare(times, plant)
        self._K = _interpolate_schedule(self.design_times, self.gains, np.asarray(times))

    def command(self, k, x, plant=None):
        return self._u_ff[k] - self._K[k] @ (x - self._x_d[k])

    def feedback_law(self) -> FeedbackLaw:
        return FeedbackLaw("gain", "", u_ff=self._u_ff, x_d=self._x_d, gain=self._K)

    def describe(self):
        return {
            **super().describe(),
            "design_times_s": self.design_times.tolist(),
            "gain_at_first_design": self.gains[0].tolist(),
        }


class ComputedTorqueController(Controller):
    """Computed torque with PD: u = M_nn(x)(qddot_d - Kp e_q - Kd e_v) + h_n(x).

    Args:
        kp: proportional gains [1/s^2] (scalar or per joint).
        kd: derivative gains [1/s] (scalar or per joint); default 2 sqrt(kp) (critical damping).
    """

    name = "computed_torque"
    optional_feedforward = False  # the inverse dynamics are the controller itself

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> ComputedTorqueController:
        return cls(design, spec.kp, spec.kd)

    def __init__(self, design: ReducedModel, kp=100.0, kd=None):
        super().__init__(design)
        m = design.m
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (m,)).copy()
        if kd is None:
            kd = 2.0 * np.sqrt(self.kp)
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (m,)).copy()
        if np.any(self.kp <= 0) or np.any(self.kd <= 0):
            raise ControllerError(f"computed-torque gains must be > 0: kp {self.kp}, kd {self.kd}")

    def command(self, k, x, plant=None):
        T = self._design_terms(k, x, plant)
        m = self.design.m
        e = x - self._x_d[k]
        a = self._qdd_d[k] - self.kp * e[:m] - self.kd * e[m:]
        return T.M_nn @ a + T.h_n

    def feedback_law(self) -> FeedbackLaw:
        return FeedbackLaw(
            "computed_torque", "Mh", x_d=self._x_d, qdd_d=self._qdd_d, kp=self.kp, kd=self.kd
        )

    def describe(self):
        return {**super().describe(), "kp": self.kp.tolist(), "kd": self.kd.tolist()}


def _interpolate_schedule(design_times: np.ndarray, values: np.ndarray, times: np.ndarray):
    """Linear interpolation of stacked values (d, ...) over design times, held outside."""
    if len(design_times) == 1:
        return np.broadcast_to(values[0], (len(times), *values.shape[1:])).copy()
    flat = values.reshape(len(design_times), -1)
    out = np.empty((len(times), flat.shape[1]))
    for j in range(flat.shape[1]):
        out[:, j] = np.interp(times, design_times, flat[:, j])
    return out.reshape((len(times), *values.shape[1:]))


#: ``[controller] type`` -> controller class (with ``from_spec(spec, design)``); the GHJB
#: controller is registered lazily (its module is imported when a scenario uses it).
CONTROLLERS: Registry[type[Controller]] = Registry("controller")
CONTROLLERS.register("ghjb", lazy="dlcc_pin.ghjb_controller:GhjbController")
CONTROLLERS.register("lqr", LqrController)
CONTROLLERS.register("computed_torque", ComputedTorqueController)


__all__ = [
    "CONTROLLERS",
    "ComputedTorqueController",
    "Controller",
    "FeedbackLaw",
    "LqrController",
    "linearize_error_dynamics",
    "lqr_gain",
]
