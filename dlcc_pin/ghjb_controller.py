"""The paper's nonlinear optimal feedback as a tracking controller (paper Eq. 16-30, Fig. 1-2).

At each design time t_i the tracking-error model of the reduced dynamics,
``edot = f_e(e) + g_e(e) du`` (:meth:`ReducedModel.error_dynamics`), is handed to
:func:`~dlcc_pin.ghjb.solve_ghjb` with the cost ``integral(e'Q e + du'R du)``; the successive
Galerkin iteration starts from the LQR of its linearisation (the paper's initial stabilising
controller) and returns ``V_i(e) = sum_j c_ij phi_j(e)``. The command is

    u = u_ff(t) + du,    du = -1/2 R^-1 g_e(e)' grad V(e) = -1/2 R^-1 M_nn(x)^-1 grad_v V(e),

with ``g_e = [0; M_nn^-1]`` evaluated at the actual state by the design model and ``grad_v`` the
part of the gradient along the velocity errors (``input_matrix="actual"``, the default). With
``input_matrix="design"`` the law is evaluated exactly as designed: ``g_e(e)`` of the error model
frozen at the design time, i.e. ``M_nn`` at ``x_d(t*) + e`` with the redundant coordinates of
t*, the model on which V and the admissibility of every iterate hold (paper Eq. 19 on Omega).
The two differ once the motion leaves the design configuration: on the planar case without
feed-forward (paper Eq. 33 literally) the actual-configuration law turns the design's gain
``R^-1 M_nn(x_d(0))^-1 P_v`` into ``R^-1 M_nn(x)^-1 P_v``, whose cross gains push the arm off
the path at 0 kg, while the law as designed carries at least the LQR's payload
(docs/results.md, "The literal GHJB feedback"). Several design times give a schedule: the
coefficients are interpolated linearly in time (V is linear in them). Each design starts from
the LQR of its own linearisation (the paper's initial controller).

With integral action (:class:`~dlcc_pin.controllers.IntegralAction`) the design runs on the
augmented error ``y = [e, z]`` (3m states; ``zdot = e_q``, ``g = [0; M_nn^-1; 0]``), V is a
function of y and the law reads the velocity rows of its gradient as before; the default box of
the integral states is +-(position half width x integral time) [rad s or m s].

Galerkin domain: a box of *errors*, ``domain`` (default :data:`DEFAULT_ERROR_HALF_WIDTHS` per
position / velocity error), or with ``domain_frame="absolute"`` a box of absolute states (the
paper's Eq. 44 literally) turned into errors around the desired state at each design time.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .basis import monomial_basis
from .controllers import (
    Controller,
    FeedbackLaw,
    IntegralAction,
    _as_matrix,
    _interpolate_schedule,
    augment_batched,
)
from .errors import ControllerError, DivergenceError, ProblemDefinitionError, QuadratureWarning
from .ghjb import (
    QUADRATURE_MAX_NODES,
    QUADRATURE_TOL,
    GhjbOptions,
    GhjbProblem,
    GhjbSolution,
    QuadratureCheck,
    converge_quadrature,
    solve_ghjb,
)
from .quadrature import QuadratureSpec
from .reduced import ReducedModel, small_solve

#: Default half widths of the Galerkin error box: position errors [rad or m], velocity errors
#: [rad/s or m/s]. Several times any tolerated tracking error (alpha ~ 1 cm at ~1 m reach is
#: ~0.01 rad), small enough that the quadratic basis describes the error dynamics: on the planar
#: case with a payload, a box of +-0.2 rad, +-1 rad/s makes the successive approximation
#: oscillate (docs/results.md), +-0.05 rad, +-0.5 rad/s converges in 2-4 iterations.
DEFAULT_ERROR_HALF_WIDTHS = (0.05, 0.5)

#: Box scales tried, in order, when a design loses admissibility (``recover``).
RECOVERY_SCALES = (0.5, 0.25, 0.125)

#: Where the GHJB law evaluates its input matrix (see the module docstring).
INPUT_MATRIX_MODES = ("actual", "design")


@dataclass(frozen=True)
class GhjbDesignOptions:
    """How a :class:`GhjbController` is designed (validated; the solver's own options nested).

    Attributes:
        degrees: total degrees of the monomial basis (paper: ``(2,)``, Eq. 43).
        domain: Galerkin box, one (low, high) per error state; None for the default
            (:data:`DEFAULT_ERROR_HALF_WIDTHS`, in the error frame).
        domain_frame: ``"error"`` or ``"absolute"`` (see the module docstring).
        design_times: times [s] of the designs (several give a schedule).
        feedforward: add the inverse-dynamics feed-forward (False: feedback only, Eq. 19).
        input_matrix: where the law's ``g_e = [0; M_nn^-1]`` is evaluated: ``"actual"`` (the
            actual configuration, default) or ``"design"`` (the frozen design model at
            ``x_d(t*) + e``, exactly the designed law; one design time only).
        quadrature: the rule for the Galerkin integrals (:class:`~dlcc_pin.quadrature.
            QuadratureSpec`).
        solver: tolerance (the paper's delta), iteration limit and divergence guards of
            :func:`~dlcc_pin.ghjb.solve_ghjb` (:class:`~dlcc_pin.ghjb.GhjbOptions`; the
            controller's default tolerance is 1e-2, the paper's).
        quadrature_check: check each design's integrals against the neighbouring rules and
            refine them until they converge (:func:`~dlcc_pin.ghjb.converge_quadrature`, to
            ``quadrature_tol`` [-] within ``quadrature_max_nodes`` nodes); a design that does
            not converge warns (:class:`~dlcc_pin.errors.QuadratureWarning`). False: none.
        recover: when the successive approximation loses admissibility (a ``DivergenceError``),
            design again on the box shrunk by :data:`RECOVERY_SCALES` in turn, and record it
            (``describe()["recovery"]``); False: the failure is the answer.
        integral: integral action (None: without); its states extend the box: ``domain``
            lists 3m pairs, or the 2m pairs of the errors and the integrals' rows follow
            (each z_i within +- its position row's half-width times T_i, as the default box).
    """

    degrees: tuple[int, ...] = (2,)
    domain: tuple[tuple[float, float], ...] | None = None
    domain_frame: Literal["error", "absolute"] = "error"
    design_times: tuple[float, ...] = (0.0,)
    feedforward: bool = True
    input_matrix: Literal["actual", "design"] = "actual"
    quadrature: QuadratureSpec = field(default_factory=QuadratureSpec)
    solver: GhjbOptions = field(default_factory=lambda: GhjbOptions(tol=1e-2))
    integral: IntegralAction | None = None
    quadrature_check: bool = True
    quadrature_tol: float = QUADRATURE_TOL
    quadrature_max_nodes: int = QUADRATURE_MAX_NODES
    recover: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "degrees", tuple(int(d) for d in self.degrees))
        object.__setattr__(self, "design_times", tuple(float(t) for t in self.design_times))
        if self.domain is not None:
            box = tuple(tuple(float(v) for v in pair) for pair in self.domain)
            object.__setattr__(self, "domain", box)
        if self.domain_frame not in ("error", "absolute"):
            raise ControllerError(
                f"domain_frame must be 'error' or 'absolute', found {self.domain_frame!r}"
            )
        if not self.design_times:
            raise ProblemDefinitionError("needs at least one time [s]", "design_times", ())
        if self.input_matrix not in INPUT_MATRIX_MODES:
            raise ProblemDefinitionError(
                f"must be one of {', '.join(INPUT_MATRIX_MODES)}, found {self.input_matrix!r}",
                "input_matrix",
                self.input_matrix,
            )
        if self.input_matrix == "design" and len(self.design_times) != 1:
            raise ProblemDefinitionError(
                "'design' evaluates the law on the frozen model of one design time; a "
                f"schedule of {len(self.design_times)} designs needs 'actual'",
                "input_matrix",
                self.input_matrix,
            )
        for name, kind in (("quadrature", QuadratureSpec), ("solver", GhjbOptions)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise ProblemDefinitionError(
                    f"must be a {kind.__name__}, found {type(value).__name__}", name, value
                )


def _input_matrix(spec) -> str:
    """``[controller] input_matrix``: ``"auto"`` (the default) is ``"design"`` for a design
    with integral action and one design time (the integrator's torque stays the designed one
    along the motion: on ur5_rail, designed once, 16.68 kg against 6.98 kg with "actual"),
    else ``"actual"`` (the earlier default, kept for the paper's designed-once flow)."""
    mode = getattr(spec, "input_matrix", "actual")
    if mode != "auto":
        return mode
    one = len(tuple(spec.design_times)) == 1
    return "design" if getattr(spec, "integral", False) and one else "actual"


class GhjbController(Controller):
    """Successive-Galerkin HJB feedback on the tracking error (see the module docstring).

    Args:
        design: design model (empty robot, or with the payload when payload-aware).
        Q, R: weights on e (2m x 2m) and du (m x m) (paper Eq. 17): a scalar, a diagonal or a
            full matrix.
        options: basis, box, design times, feed-forward, quadrature and solver options
            (:class:`GhjbDesignOptions`).
    """

    name = "ghjb"
    spec_keys = frozenset({
        "Q", "R", "design_times", "basis_degrees", "domain", "domain_frame", "tol", "max_iter",
        "quadrature", "input_matrix", "quadrature_check", "quadrature_tol",
        "quadrature_max_nodes", "recover", "domain_margin",
    })

    def __init__(
        self,
        design: ReducedModel,
        Q,
        R,
        options: GhjbDesignOptions | None = None,
    ):
        opts = GhjbDesignOptions() if options is None else options
        if not isinstance(opts, GhjbDesignOptions):
            raise ProblemDefinitionError(
                f"must be a GhjbDesignOptions, found {type(opts).__name__}", "options", opts
            )
        super().__init__(design, opts.feedforward, opts.integral)
        self.options = opts
        n, m = design.n_x, design.m
        self.Q = _as_matrix(Q, n, "Q")
        self.R = _as_matrix(R, m, "R")
        self.Rinv = np.linalg.inv(self.R)
        integral = opts.integral
        #: the weight of the (augmented) design state
        self.Q_design = self.Q if integral is None else integral.weights(self.Q, m)
        n += self.n_int
        domain_frame = opts.domain_frame
        if opts.domain is None:
            hp, hv = DEFAULT_ERROR_HALF_WIDTHS
            pairs = [(-hp, hp)] * m + [(-hv, hv)] * m
            if integral is not None:
                hz = hp * integral.time
                pairs += [(-hz, hz)] * m
            domain = np.array(pairs, dtype=float)
            domain_frame = "error"
        else:
            domain = np.asarray(opts.domain, dtype=float)
            if integral is not None and domain.shape == (n - m, 2):
                # the error box given, the integrals' box from it: z_i within +-(the position
                # error half-width) * T_i, as the default box (an error held for T_i)
                hz = 0.5 * (domain[:m, 1] - domain[:m, 0]) * integral.time
                domain = np.vstack([domain, np.column_stack([-hz, hz])])
        if domain.shape != (n, 2):
            states = "[q_nr, qdot_nr, z]" if integral is not None else "[q_nr, qdot_nr]"
            also = f" (or {n - m}, the integrals' rows then follow)" if integral else ""
            raise ControllerError(
                f"Galerkin domain: expected {n} (low, high) pairs{also} for the "
                f"states {states}, found shape {domain.shape}"
            )
        self.domain = domain
        self.domain_frame = domain_frame
        self.basis = monomial_basis(n, opts.degrees)
        self.design_times = np.array(sorted(opts.design_times), dtype=float)
        #: each design's quadrature check (None where not checked)
        self.quadrature_checks: list[QuadratureCheck | None] = []
        #: each design's recovery from a lost admissibility (None where none was needed)
        self.recoveries: list[dict | None] = []
        self.solutions: list[GhjbSolution] = [self._design_at(float(t)) for t in self.design_times]
        self.coefficients = np.array([s.coefficients for s in self.solutions])
        self._quadratic = self.basis.is_quadratic
        if self._quadratic:
            self.P = np.array([s.quadratic_matrix() for s in self.solutions])
        self._sched = None
        self._frozen = None
        if opts.input_matrix == "design":  # the design model's state at t*: (x_d, q, qd, qdd)
            ts = float(self.design_times[0])
            self._frozen = (design.desired_state(ts)[0], *design.motion.sample(ts))

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> GhjbController:
        """The GHJB controller of a scenario's ``[controller]`` table."""
        if isinstance(spec.domain, str):
            raise ControllerError(
                f"domain = {spec.domain!r} is measured when the scenario is built "
                "(dlcc_pin.scenario.build_study), not by the controller"
            )
        options = GhjbDesignOptions(
            degrees=tuple(spec.basis_degrees),
            domain=None if spec.domain is None else tuple(map(tuple, spec.domain)),
            domain_frame=spec.domain_frame,
            design_times=tuple(spec.design_times),
            feedforward=spec.feedforward,
            input_matrix=_input_matrix(spec),
            quadrature=QuadratureSpec(kind=spec.quadrature),
            solver=GhjbOptions(tol=spec.tol, max_iter=spec.max_iter),
            integral=IntegralAction.from_spec(spec),
            quadrature_check=getattr(spec, "quadrature_check", True),
            quadrature_tol=getattr(spec, "quadrature_tol", QUADRATURE_TOL),
            quadrature_max_nodes=getattr(spec, "quadrature_max_nodes", QUADRATURE_MAX_NODES),
            recover=getattr(spec, "recover", True),
        )
        return cls(design, spec.Q, spec.R, options)

    def _box_at(self, ts: float) -> np.ndarray:
        """The Galerkin box of errors at design time ts [s]."""
        if self.domain_frame != "absolute":
            return self.domain
        x_d = self.design.desired_state(ts)[0]
        if self.n_int:  # the integral states' box is a box of integrals in both frames
            x_d = np.concatenate([x_d, np.zeros(self.n_int)])
        box = self.domain - x_d[:, None]
        if np.any(box[:, 0] >= 0) or np.any(box[:, 1] <= 0):
            raise ControllerError(
                f"the absolute Galerkin box does not contain the desired state "
                f"{np.round(x_d, 4)} at t = {ts:g} s"
            )
        return box

    def _design_at(self, ts: float) -> GhjbSolution:
        """One design at time ts [s] (paper Fig. 3), from the LQR of its linearisation."""
        f_e, g_e, f_b, g_b = self.design.error_dynamics(ts)
        if self.n_int:
            f_b, g_b = augment_batched(f_b, g_b, self.design.m)

            def f_e(y, f=f_b):
                return f(np.asarray(y, dtype=float)[None])[0]

            def g_e(y, g=g_b):
                return g(np.asarray(y, dtype=float)[None])[0]

        def solve(box):
            problem = GhjbProblem(
                f_e, g_e, self.Q_design, self.R, self.basis, box, f_batch=f_b, g_batch=g_b
            )
            return solve_ghjb(problem, None, quadrature=opts.quadrature, options=opts.solver)

        opts = self.options
        box = self._box_at(ts)
        recovery = None
        try:
            solution = solve(box)
        except DivergenceError as exc:
            if not opts.recover:
                raise
            solution, recovery = self._recover(solve, box, ts, exc)
        self.recoveries.append(recovery)
        check = None
        if opts.quadrature_check:
            solution, check = converge_quadrature(
                solution, tol=opts.quadrature_tol, max_nodes=opts.quadrature_max_nodes
            )
            if not check.converged:
                warnings.warn(
                    QuadratureWarning(
                        f"the GHJB design at t = {ts:g} s: {check.summary()}; its coefficients "
                        "may be off by that much (raise [controller] quadrature_max_nodes, or "
                        "shrink the box)"
                    ),
                    stacklevel=2,
                )
        self.quadrature_checks.append(check)
        return solution

    def _recover(self, solve, box: np.ndarray, ts: float, exc: DivergenceError):
        """The successive approximation lost admissibility on ``box``: solve again on the box
        shrunk about the origin by :data:`RECOVERY_SCALES` in turn (the LQR start is
        admissible on a small enough box; the simulation still judges the law on the whole
        motion). Returns the design and what was done, or raises the original failure with
        every attempt listed: a failed design is never silently replaced by its LQR start."""
        tried = []
        for scale in RECOVERY_SCALES:
            try:
                solution = solve(box * scale)
            except DivergenceError as again:
                tried.append(f"x{scale:g}: {str(again)[:80]}")
                continue
            return solution, {
                "design_time_s": ts,
                "failure": str(exc),
                "box_scale": scale,
                "box": (box * scale).tolist(),
                "tried": tried,
            }
        raise DivergenceError(
            f"{exc}; recovery: the box shrunk by {', '.join(f'x{s:g}' for s in RECOVERY_SCALES)} "
            "failed as well ([controller] recover = false skips it)",
            problem=exc.problem,
            iteration=exc.iteration,
            history=exc.history,
        ) from exc

    def prepare(self, times, plant=None):
        super().prepare(times, plant)
        values = self.P if self._quadratic else self.coefficients
        self._sched = _interpolate_schedule(self.design_times, values, np.asarray(times))

    def command(self, k, x, plant=None):
        m = self.design.m
        n = 2 * m
        T = None if self._frozen is not None else self._design_terms(k, x[:n], plant)
        e = self._error(k, x)  # [e] or [e, z]
        if self._quadratic:
            grad_v = 2.0 * (self._sched[k][m:n] @ e)
        else:
            if len(self.solutions) == 1:
                grad_v = self.solutions[0].gradient(e)[m:n]
            else:
                grad = self.basis.gradients(e[None, :])[0]  # (N, n)
                grad_v = (self._sched[k] @ grad)[m:n]
        if self._frozen is not None:  # g_e(e) of the frozen design model (as designed)
            x_s, q_s, qd_s, qdd_s = self._frozen
            T = self.design.terms_from(x_s + e[:n], q_s, qd_s, qdd_s)
        du = -0.5 * (self.Rinv @ small_solve(T.M_nn, grad_v))
        return self._u_ff[k] + du

    def feedback_law(self) -> FeedbackLaw:
        """Quadratic V: ``du = -1/2 R^-1 M_nn^-1 (2 P[k][m:2m] y)``, i.e. ``gain[k] =
        P[k][m:2m]``, with M_nn at the actual state or, ``input_matrix = "design"``, of the
        frozen design model at x_d(t*) + e; a higher-degree V goes through :meth:`command`."""
        if not self._quadratic:
            return FeedbackLaw("generic", "M", integral=self.integral)
        m = self.design.m
        gain = self._sched[:, m : 2 * m, :]
        frozen_x = frozen_qp = None
        if self._frozen is not None:  # M_nn of the frozen design model at x_d(t*) + e
            frozen_x, q_s, qd_s, qdd_s = self._frozen
            frozen_qp = self.design.robot.to_pinocchio_batch(q_s[None], qd_s[None], qdd_s[None])
            frozen_qp = frozen_qp[0][0]
        return FeedbackLaw("inertia_gain", "M", u_ff=self._u_ff, x_d=self._x_d, gain=gain,
                           Rinv=self.Rinv, integral=self.integral, frozen_x=frozen_x,
                           frozen_qp=frozen_qp)

    def design_report(self) -> list[str]:
        """The design as ``dlcc check`` prints it: states, basis, weights, box, and for each
        design time its iterations, quadrature check, HJB residual, the Lyapunov conditions
        on an independent Sobol set over the box and the poles of its linearisation."""
        from .quadrature import sobol_rule
        from .text import one_line

        m, n = self.design.m, self.domain.shape[0]
        states = "[q_nr, qdot_nr, z]" if self.n_int else "[q_nr, qdot_nr]"
        half = 0.5 * (self.domain[:, 1] - self.domain[:, 0])
        parts = [("position errors", half[:m], "rad or m"), ("rate errors", half[m:2 * m],
                 "rad/s or m/s")]
        if self.n_int:
            parts.append(("integrals", half[2 * m:], "rad s or m s"))
        box = "; ".join(f"{what} +-{one_line(np.round(h, 6))} {unit}" for what, h, unit in parts)
        lines = [
            *super().design_report(),
            f"GHJB on {n} states {states}, basis degrees {list(self.options.degrees)} "
            f"({len(self.basis.names)} terms), input matrix evaluated "
            f"{'as designed' if self.options.input_matrix == 'design' else 'at the actual state'}",
            f"weights: Q diagonal {one_line(np.round(np.diag(self.Q_design), 6))}, R diagonal "
            f"{one_line(np.round(np.diag(self.R), 8))}",
            f"Galerkin box ({self.domain_frame} frame): {box}",
        ]
        for ts, sol, check, rec in zip(self.design_times, self.solutions,
                                       self.quadrature_checks, self.recoveries, strict=True):
            p = sol.problem
            if rec is not None:
                lines.append(f"design at t = {ts:g} s lost admissibility on the box "
                             f"({rec['failure'][:90]}...): designed on the box shrunk "
                             f"x{rec['box_scale']:g} instead")
            lyap = sol.lyapunov_check(sobol_rule(p.low, p.high, 2**10, seed=7).nodes)
            cond = ("hold" if lyap.holds else
                    f"fail: V <= 0 at {100 * lyap.nonpositive_fraction:.1f} %, dV/dt >= 0 at "
                    f"{100 * lyap.nondecreasing_fraction:.1f} % of the points")
            eig = np.asarray(sol.closed_loop_eigenvalues)
            quad = check.summary() if check is not None else (
                f"quadrature {sol.quadrature}, {sol.n_nodes} nodes (not checked)")
            lines.append(
                f"design at t = {ts:g} s: {sol.message}; {quad}; HJB residual "
                f"{sol.residual_relative:.2g} (relative); Lyapunov conditions on 1024 Sobol "
                f"points of the box {cond}; poles of its linearisation from "
                f"{-eig.real.max():.4g} to {-eig.real.min():.4g} 1/s"
            )
        return lines

    def describe(self):
        sols = self.solutions
        return {
            **super().describe(),
            "basis": list(self.basis.names),
            "domain": self.domain.tolist(),
            "domain_frame": self.domain_frame,
            "input_matrix": self.options.input_matrix,
            "design_times_s": self.design_times.tolist(),
            "iterations": [s.iterations for s in sols],
            "converged": [bool(s.converged) for s in sols],
            "coefficients": [s.coefficients.tolist() for s in sols],
            "hjb_residual_relative": [float(s.residual_relative) for s in sols],
            "quadrature_nodes": [int(s.n_nodes) for s in sols],
            "quadrature_rule": [s.quadrature for s in sols],
            "quadrature_check": [None if c is None else c.to_dict()
                                 for c in self.quadrature_checks],
            "recovery": list(self.recoveries),
            "initial_lqr_gain": None
            if sols[0].initial_gain is None
            else sols[0].initial_gain.tolist(),
        }


__all__ = ["DEFAULT_ERROR_HALF_WIDTHS", "INPUT_MATRIX_MODES", "GhjbController", "GhjbDesignOptions"]
