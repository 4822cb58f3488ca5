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

**Integral action** (:class:`IntegralAction`, ``[controller] integral = true``): the error
state is augmented with the integral of the non-redundant joints' position errors,
``z = integral(q_nr - q_nr,d) dt`` [rad s or m s], ``zdot = e_q``; LQR and GHJB are designed on
the augmented error ``y = [e, z]`` (3m states, the integral states weighted by
``Q_q / T_i^2`` with T_i the integral time), and computed torque becomes PID
(``ki = kp / T_i``). Designed once for the empty robot like the rest, the integrator then
supplies the torque the payload's weight needs, which a feedback without integral action meets
only with a static error. While a joint's command is clipped by its motor its integrator holds
(``anti_windup = "clamp"``, conditional integration: the integrator cannot wind up against a
saturated motor, and comes back as soon as the motor does); ``"none"`` integrates regardless.
The run starts *settled* by default (``start = "settled"``): z(0) is the integral that makes the
command at t = 0, at the desired state, equal to the plant's inverse dynamics there (for a start
at rest: the torque that holds the payload still, as a robot that picked the load and settled
before it moved); ``"zero"`` starts the integrator empty.

The simulator calls :meth:`Controller.prepare` once with all the times it will ask for, then
:meth:`Controller.command` with the index of the time, the state (``[q_nr, qdot_nr]``, with
``z`` appended when the controller has integral action) and the plant's terms.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .errors import ControllerError, ProblemDefinitionError, ShapeError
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


#: Default integral time T_i [s] of the LQR and GHJB designs: the integral states weigh
#: Q_qq / T_i^2. Measured on ur5_rail designed once (LQR): 0.2 s -> 2.85 kg, 0.1 -> 4.87,
#: 0.05 -> 8.65, 0.02 -> 16.67, 0.01 -> 16.76 (the open-loop bound is 16.82 kg): below ~0.02 s
#: the integrator holds the payload's weight as fast as the motion needs and the figure stops
#: growing (docs/results.md).
DEFAULT_INTEGRAL_TIME = 0.02

#: How the integrator starts (see the module docstring).
INTEGRAL_STARTS = ("settled", "zero")
#: Anti-windup schemes (see the module docstring).
ANTI_WINDUP_SCHEMES = ("clamp", "none")


@dataclass(frozen=True)
class IntegralAction:
    """Integral action on the non-redundant joints' position errors (module docstring).

    Attributes:
        time: integral time T_i [s] (> 0): the integral states' weight is the position
            weight over T_i^2 (LQR, GHJB), computed torque's ``ki = kp / T_i`` [1/s^3].
        start: ``"settled"`` (z(0) holds the plant's torque at t = 0) or ``"zero"``.
        anti_windup: ``"clamp"`` (a clipped joint's integrator holds) or ``"none"``.
    """

    time: float = DEFAULT_INTEGRAL_TIME
    start: Literal["settled", "zero"] = "settled"
    anti_windup: Literal["clamp", "none"] = "clamp"

    def __post_init__(self) -> None:
        t = float(self.time)
        if not (np.isfinite(t) and t > 0):
            raise ProblemDefinitionError(f"must be > 0 s, found {self.time}", "integral_time", t)
        object.__setattr__(self, "time", t)
        if self.start not in INTEGRAL_STARTS:
            raise ProblemDefinitionError(
                f"must be one of {', '.join(INTEGRAL_STARTS)}, found {self.start!r}",
                "integral_start",
                self.start,
            )
        if self.anti_windup not in ANTI_WINDUP_SCHEMES:
            raise ProblemDefinitionError(
                f"must be one of {', '.join(ANTI_WINDUP_SCHEMES)}, found {self.anti_windup!r}",
                "anti_windup",
                self.anti_windup,
            )

    @classmethod
    def from_spec(cls, spec, default_time: float = DEFAULT_INTEGRAL_TIME) -> IntegralAction | None:
        """The integral action a ``[controller]`` table asks for (None: without), with the
        controller type's ``default_time`` [s] where the table gives no ``integral_time``."""
        if not getattr(spec, "integral", False):
            return None
        time = getattr(spec, "integral_time", None)
        return cls(default_time if time is None else time, spec.integral_start, spec.anti_windup)

    def weights(self, Q: np.ndarray, m: int) -> np.ndarray:
        """The augmented state weight blkdiag(Q, Q_qq / T_i^2) (3m x 3m) of y = [e, z], with
        Q_qq the position block of the 2m x 2m weight Q of e."""
        n = Q.shape[0]
        out = np.zeros((n + m, n + m))
        out[:n, :n] = Q
        out[n:, n:] = Q[:m, :m] / self.time**2
        return out

    def describe(self) -> dict:
        return {"integral_time_s": self.time, "start": self.start, "anti_windup": self.anti_windup}


def augment_linear(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ``edot = A e + B du`` augmented with ``zdot = e_q`` (the first m error states):
    ``[[A, 0], [I 0, 0]]`` and ``[B; 0]`` on y = [e, z]."""
    n, m = B.shape
    A_aug = np.zeros((n + m, n + m))
    A_aug[:n, :n] = A
    A_aug[n:, :m] = np.eye(m)
    return A_aug, np.vstack([B, np.zeros((m, m))])


def augment_batched(f_batch, g_batch, m: int):
    """Batched ``f(Y), g(Y)`` of the augmented error dynamics on Y = [E, Z] (P, 3m):
    ``[f_e(E); E_q]`` and ``[g_e(E); 0]``."""

    def f_aug(Y):
        Y = np.asarray(Y, dtype=float)
        n = Y.shape[1] - m
        return np.concatenate([f_batch(Y[:, :n]), Y[:, :m]], axis=1)

    def g_aug(Y):
        Y = np.asarray(Y, dtype=float)
        G = g_batch(Y[:, : Y.shape[1] - m])
        return np.concatenate([G, np.zeros((G.shape[0], m, m))], axis=1)

    return f_aug, g_aug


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

    With integral action (``integral`` set) the gains act on ``y = [e, z]`` (width 3m) and
    computed torque adds ``- ki z`` to the commanded acceleration. An ``"inertia_gain"`` law
    evaluated as designed (the GHJB's ``input_matrix = "design"``) gives ``frozen_x``, the
    design state x_d(t*), and ``frozen_qp``, the design model's Pinocchio q at t*: its M_nn is
    taken there, at ``frozen_x + e``, instead of at the actual state.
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
    ki: np.ndarray | None = None
    integral: IntegralAction | None = None
    frozen_x: np.ndarray | None = None
    frozen_qp: np.ndarray | None = None


class Controller(ABC):
    """Tracking controller on a reduced model (see the module docstring)."""

    name: str = "controller"
    #: the ``[controller]`` keys this type reads besides the common ones
    #: (:data:`dlcc_pin.spec.CONTROLLER_COMMON_KEYS`: type, design mode, feed-forward,
    #: integral action); a scenario giving another type's key is refused
    spec_keys: frozenset[str] = frozenset()
    #: keys of its own with their defaults (``{"horizon": 2.0}``): read from the table into
    #: ``spec.extra`` (a value of the default's kind), listed by the unknown-key message
    extra_keys: Mapping[str, Any] = {}
    #: whether the type reads ``[controller] Q`` and ``R`` (False: they are not scaled for it)
    uses_weights: bool = True
    #: the weights it was built with when scaled (:class:`~dlcc_pin.weights.ScaledWeights`,
    #: set by the scenario's factory), None when the scenario gave them
    weights = None
    #: how a measured Galerkin box was obtained (``domain = "motion"``), None otherwise
    domain_source = None
    #: whether ``[controller] feedforward = false`` (feedback only) means something for this type
    optional_feedforward: bool = True

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> Controller:
        """The controller a scenario's ``[controller]`` table describes (``spec`` is a
        :class:`~dlcc_pin.spec.ControllerSpec`: attributes named as the TOML keys), designed on
        ``design``. Every registered controller type implements it."""
        raise ControllerError(f"{cls.__name__} cannot be built from a scenario (no from_spec)")

    def __init__(
        self,
        design: ReducedModel,
        feedforward: bool = True,
        integral: IntegralAction | None = None,
    ):
        self.design = design
        self.feedforward = bool(feedforward)
        if integral is not None and not isinstance(integral, IntegralAction):
            raise ProblemDefinitionError(
                f"must be an IntegralAction or None, found {type(integral).__name__}",
                "integral",
                integral,
            )
        self.integral = integral
        #: the model whose inverse dynamics give the feed-forward (the design model unless a
        #: payload was identified, see :meth:`with_feedforward_model`)
        self.feedforward_model = design
        self._times: np.ndarray | None = None
        self._u_ff: np.ndarray | None = None
        self._x_d: np.ndarray | None = None
        self._qdd_d: np.ndarray | None = None
        self._prepared: dict = {}

    def prepared(self, times: np.ndarray, plant: ReducedModel | None = None) -> Controller:
        """A copy of this controller prepared on ``times`` for ``plant`` (:meth:`prepare`),
        this one left as it is: what the simulator runs, so that one designed controller can
        serve runs in several threads at once. The copies share the design (read-only) and
        are kept per ``times`` array (the stage grids are cached too), a few at a time."""
        import copy

        key = (id(times), plant is not None and plant.robot is self.design.robot)
        cache = self.__dict__.setdefault("_prepared", {})
        hit = cache.get(key)
        if (hit is not None and hit._times is times and hit.integral is self.integral
                and hit.feedforward_model is self.feedforward_model):
            return hit
        out = copy.copy(self)
        out._prepared = {}
        out.prepare(times, plant)
        if len(cache) >= 8:
            cache.clear()
        cache[key] = out
        return out

    def prepare(self, times: np.ndarray, plant: ReducedModel | None = None) -> None:
        """Precompute the feed-forward and desired states at every time the simulator uses.

        When ``plant`` uses the same robot object as the design model, the plant's dynamic
        terms are reused instead of being computed twice.
        """
        times = np.asarray(times, dtype=float)
        self.design_is_plant = plant is not None and plant.robot is self.design.robot
        self._times = times
        self._u_ff = self.feedforward_model.feedforward(times)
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

    @property
    def n_int(self) -> int:
        """Integral states: m with integral action, else 0 (the state is 2m + n_int long)."""
        return self.design.m if self.integral is not None else 0

    def _error(self, k: int, x: np.ndarray) -> np.ndarray:
        """The (augmented) error ``[x - x_d[k]]`` or ``[x[:2m] - x_d[k], z]`` of state x."""
        n = 2 * self.design.m
        e = x[:n] - self._x_d[k]
        return np.concatenate([e, x[n:]]) if self.n_int else e

    def with_feedforward_model(self, model: ReducedModel) -> Controller:
        """A shallow copy of this (designed) controller whose feed-forward, and computed torque's
        model terms, come from ``model`` (the same robot with an identified payload); the
        feedback stays as designed. Unprepared."""
        import copy

        out = copy.copy(self)
        out.feedforward_model = model
        out._times = None
        out._prepared = {}
        return out

    @abstractmethod
    def command(self, k: int, x: np.ndarray, plant: ReducedTerms | None = None) -> np.ndarray:
        """Commanded torques u (m,) at time index k and state x (2m,)."""

    def feedback_law(self) -> FeedbackLaw:
        """The prepared law in a form the fast simulator evaluates itself (call after
        :meth:`prepare`); ``"generic"`` unless a subclass says more."""
        return FeedbackLaw("generic", "Mh")

    def describe(self) -> dict:
        """What a report needs to say about this controller."""
        out = {
            "name": self.name,
            "payload_aware": self.design_is_plant,
            "feedforward": self.feedforward,
            "integral": None if self.integral is None else self.integral.describe(),
        }
        if self.feedforward_model is not self.design:
            out["feedforward_payload_kg"] = float(self.feedforward_model.robot.payload_mass)
        if self.weights is not None:
            out["weights"] = self.weights.describe()
        if self.domain_source is not None:
            out["domain_source"] = self.domain_source
        return out

    def design_report(self) -> list[str]:
        """Lines for ``dlcc check``: how this controller was designed (a law with a design
        of its own overrides it; the default says what :meth:`describe` says)."""
        integral = "" if self.integral is None else (
            f", integral action (T_i = {self.integral.time:g} s, start {self.integral.start}, "
            f"anti-windup {self.integral.anti_windup})"
        )
        ff = "inverse-dynamics feed-forward" if self.feedforward else "no feed-forward"
        lines = [f"{self.name}: {ff}{integral}"]
        if self.weights is not None:
            lines.append(self.weights.summary())
        return lines


class LqrController(Controller):
    """u = u_ff(t) - K(t) e, K from the LQR of the error dynamics linearised at design times.

    Args:
        design: design model.
        Q, R: weights on e (2m x 2m) and du (m x m).
        design_times: times [s] of the designs; one time gives a frozen gain, several a gain
            schedule interpolated linearly in time (held constant outside).
    """

    name = "lqr"
    spec_keys = frozenset({"Q", "R", "design_times"})

    def __init__(
        self,
        design: ReducedModel,
        Q,
        R,
        design_times: Sequence[float] = (0.0,),
        feedforward: bool = True,
        integral: IntegralAction | None = None,
    ):
        super().__init__(design, feedforward, integral)
        n, m = design.n_x, design.m
        self.Q = _as_matrix(Q, n, "Q")
        self.R = _as_matrix(R, m, "R")
        self.design_times = np.array(sorted(design_times), dtype=float)
        Q_design = self.Q if integral is None else integral.weights(self.Q, m)
        gains = []
        for ts in self.design_times:
            A, B = linearize_error_dynamics(design, float(ts))
            if integral is not None:
                A, B = augment_linear(A, B)
            gains.append(lqr_gain(A, B, Q_design, self.R)[0])
        self.gains = np.array(gains)
        self._K = None

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> LqrController:
        return cls(
            design, spec.Q, spec.R, spec.design_times, feedforward=spec.feedforward,
            integral=IntegralAction.from_spec(spec),
        )

    def prepare(self, times, plant=None):
        super().prepare(times, plant)
        self._K = _interpolate_schedule(self.design_times, self.gains, np.asarray(times))

    def command(self, k, x, plant=None):
        return self._u_ff[k] - self._K[k] @ self._error(k, x)

    def feedback_law(self) -> FeedbackLaw:
        return FeedbackLaw(
            "gain", "", u_ff=self._u_ff, x_d=self._x_d, gain=self._K, integral=self.integral
        )

    def describe(self):
        return {
            **super().describe(),
            "design_times_s": self.design_times.tolist(),
            "gain_at_first_design": self.gains[0].tolist(),
        }


class ComputedTorqueController(Controller):
    """Computed torque with PD: u = M_nn(x)(qddot_d - Kp e_q - Kd e_v) + h_n(x).

    With integral action it is PID: ``- ki z`` is added to the commanded acceleration, with
    ``ki = kp / T_i`` [1/s^3] (T_i the integral time, default :attr:`default_integral_time`
    = 0.1 s; the loop ``s^3 + kd s^2 + kp s + ki`` is stable when ``kd > 1 / T_i``, checked:
    with the default kp = 400, kd = 40 > 10).

    Args:
        kp: proportional gains [1/s^2] (scalar or per joint).
        kd: derivative gains [1/s] (scalar or per joint); default 2 sqrt(kp) (critical damping).
        integral: integral action (None: PD).
    """

    name = "computed_torque"
    spec_keys = frozenset({"kp", "kd"})
    uses_weights = False
    optional_feedforward = False  # the inverse dynamics are the controller itself
    #: integral time T_i [s] of the PID when the scenario gives none
    default_integral_time = 0.1

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> ComputedTorqueController:
        integral = IntegralAction.from_spec(spec, cls.default_integral_time)
        return cls(design, spec.kp, spec.kd, integral=integral)

    def __init__(self, design: ReducedModel, kp=100.0, kd=None, integral=None):
        super().__init__(design, integral=integral)
        m = design.m
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (m,)).copy()
        if kd is None:
            kd = 2.0 * np.sqrt(self.kp)
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (m,)).copy()
        if np.any(self.kp <= 0) or np.any(self.kd <= 0):
            raise ControllerError(f"computed-torque gains must be > 0: kp {self.kp}, kd {self.kd}")
        self.ki = None if integral is None else self.kp / integral.time
        if integral is not None and np.any(self.kd * integral.time <= 1.0):
            raise ControllerError(
                f"PID with integral time {integral.time:g} s is unstable: it needs kd > "
                f"1 / T_i = {1 / integral.time:g} 1/s, found kd {self.kd.tolist()}; raise kd "
                "or the integral time"
            )

    def _design_terms(self, k, x, plant):
        """M_nn and h_n of the feed-forward model at the actual state (the design model, or
        the identified payload's: the inverse dynamics are this controller's feed-forward)."""
        if self.feedforward_model is not self.design:
            q_d, qd_d, qdd_d = self._q_full
            x = x[: 2 * self.design.m]
            return self.feedforward_model.terms_from(x, q_d[k], qd_d[k], qdd_d[k])
        return super()._design_terms(k, x[: 2 * self.design.m], plant)

    def command(self, k, x, plant=None):
        T = self._design_terms(k, x, plant)
        m = self.design.m
        e = x[: 2 * m] - self._x_d[k]
        a = self._qdd_d[k] - self.kp * e[:m] - self.kd * e[m:]
        if self.ki is not None:
            a = a - self.ki * x[2 * m :]
        return T.M_nn @ a + T.h_n

    def feedback_law(self) -> FeedbackLaw:
        return FeedbackLaw(
            "computed_torque", "Mh", x_d=self._x_d, qdd_d=self._qdd_d, kp=self.kp, kd=self.kd,
            ki=self.ki, integral=self.integral,
        )

    def describe(self):
        out = {**super().describe(), "kp": self.kp.tolist(), "kd": self.kd.tolist()}
        if self.ki is not None:
            out["ki"] = self.ki.tolist()
        return out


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
    "ANTI_WINDUP_SCHEMES",
    "CONTROLLERS",
    "DEFAULT_INTEGRAL_TIME",
    "INTEGRAL_STARTS",
    "ComputedTorqueController",
    "Controller",
    "FeedbackLaw",
    "IntegralAction",
    "LqrController",
    "augment_batched",
    "augment_linear",
    "linearize_error_dynamics",
    "lqr_gain",
]
