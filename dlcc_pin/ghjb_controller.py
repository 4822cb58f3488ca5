"""The paper's nonlinear optimal feedback as a tracking controller (paper Eq. 16-30, Fig. 1-2).

At each design time t_i the tracking-error model of the reduced dynamics,
``edot = f_e(e) + g_e(e) du`` (:meth:`ReducedModel.error_dynamics`), is handed to
:func:`~dlcc_pin.ghjb.solve_ghjb` with the cost ``integral(e'Q e + du'R du)``; the successive
Galerkin iteration starts from the LQR of its linearisation (the paper's initial stabilising
controller) and returns ``V_i(e) = sum_j c_ij phi_j(e)``. The command is

    u = u_ff(t) + du,    du = -1/2 R^-1 g_e(e)' grad V(e) = -1/2 R^-1 M_nn(x)^-1 grad_v V(e),

with ``g_e = [0; M_nn^-1]`` evaluated at the actual state by the design model and ``grad_v`` the
part of the gradient along the velocity errors. Several design times give a schedule: the
coefficients are interpolated linearly in time (V is linear in them). Each design starts from
the LQR of its own linearisation (the paper's initial controller); ``warm_start=True`` starts it
from the previous design instead, falling back to the LQR when that does not stabilise. On the
planar case every cold-started design converges in 2 iterations, while warm starts made the
iteration oscillate, so cold starts are the default.

Galerkin domain: a box of *errors*, ``domain`` (default :data:`DEFAULT_ERROR_HALF_WIDTHS` per
position / velocity error), or with ``domain_frame="absolute"`` a box of absolute states (the
paper's Eq. 44 literally) turned into errors around the desired state at each design time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .basis import monomial_basis
from .controllers import Controller, _as_matrix, _interpolate_schedule
from .errors import ControllerError, NotStabilizingError
from .ghjb import GhjbSolution, solve_ghjb
from .reduced import ReducedModel, small_solve

#: Default half widths of the Galerkin error box: position errors [rad or m], velocity errors
#: [rad/s or m/s]. Several times any tolerated tracking error (alpha ~ 1 cm at ~1 m reach is
#: ~0.01 rad), small enough that the quadratic basis describes the error dynamics: on the planar
#: case with a payload, a box of +-0.2 rad, +-1 rad/s makes the successive approximation
#: oscillate (docs/results.md), +-0.05 rad, +-0.5 rad/s converges in 2-4 iterations.
DEFAULT_ERROR_HALF_WIDTHS = (0.05, 0.5)


class GhjbController(Controller):
    """Successive-Galerkin HJB feedback on the tracking error (see the module docstring).

    Args:
        design: design model (empty robot, or with the payload when payload-aware).
        Q, R: weights on e (2m x 2m) and du (m x m) (paper Eq. 17).
        degrees: total degrees of the monomial basis (paper: ``(2,)``).
        domain: Galerkin box, one (low, high) per error state; None for the default.
        domain_frame: ``"error"`` or ``"absolute"`` (see the module docstring).
        design_times: times [s] of the designs.
        tol, max_iter, quadrature: passed to :func:`solve_ghjb` (paper's delta = ``tol``).
        feedforward: add the inverse-dynamics feed-forward (False: feedback only).
        warm_start: start each scheduled design from the previous one (module docstring).
    """

    name = "ghjb"

    def __init__(
        self,
        design: ReducedModel,
        Q,
        R,
        *,
        degrees: Sequence[int] = (2,),
        domain: Sequence[Sequence[float]] | None = None,
        domain_frame: str = "error",
        design_times: Sequence[float] = (0.0,),
        tol: float = 1e-2,
        max_iter: int = 50,
        quadrature: str = "auto",
        feedforward: bool = True,
        warm_start: bool = False,
    ):
        super().__init__(design, feedforward)
        n, m = design.n_x, design.m
        self.Q = _as_matrix(Q, n, "Q")
        self.R = _as_matrix(R, m, "R")
        self.Rinv = np.linalg.inv(self.R)
        if domain_frame not in ("error", "absolute"):
            raise ControllerError(
                f"domain_frame must be 'error' or 'absolute', found {domain_frame!r}"
            )
        if domain is None:
            hp, hv = DEFAULT_ERROR_HALF_WIDTHS
            domain = [(-hp, hp)] * m + [(-hv, hv)] * m
            domain_frame = "error"
        domain = np.asarray(domain, dtype=float)
        if domain.shape != (n, 2):
            raise ControllerError(
                f"Galerkin domain: expected {n} (low, high) pairs for the "
                f"states [q_nr, qdot_nr], found shape {domain.shape}"
            )
        self.domain = domain
        self.domain_frame = domain_frame
        self.basis = monomial_basis(n, tuple(degrees))
        self.design_times = np.array(sorted(design_times), dtype=float)
        self.solutions: list[GhjbSolution] = []
        previous = None
        for ts in self.design_times:
            f_e, g_e, f_b, g_b = design.error_dynamics(float(ts))
            box = domain
            if domain_frame == "absolute":
                x_d = design.desired_state(float(ts))[0]
                box = domain - x_d[:, None]
                if np.any(box[:, 0] >= 0) or np.any(box[:, 1] <= 0):
                    raise ControllerError(
                        f"the absolute Galerkin box does not contain the desired state "
                        f"{np.round(x_d, 4)} at t = {ts:g} s"
                    )
            kwargs = dict(
                tol=tol, max_iter=max_iter, quadrature=quadrature, f_batch=f_b, g_batch=g_b
            )
            try:
                u0 = previous if warm_start else None
                sol = solve_ghjb(f_e, g_e, self.Q, self.R, self.basis, box, u0=u0, **kwargs)
            except NotStabilizingError:
                if previous is None or not warm_start:
                    raise
                # the previous design does not stabilise this time's linearisation: restart
                # from the LQR of the new linearisation (the paper's initial controller)
                sol = solve_ghjb(f_e, g_e, self.Q, self.R, self.basis, box, u0=None, **kwargs)
            self.solutions.append(sol)
            previous = sol
        self.coefficients = np.array([s.coefficients for s in self.solutions])
        self._quadratic = self.basis.is_quadratic
        if self._quadratic:
            self.P = np.array([s.quadratic_matrix() for s in self.solutions])
        self._sched = None

    @classmethod
    def from_spec(cls, spec, design: ReducedModel) -> GhjbController:
        """The GHJB controller of a scenario's ``[controller]`` table."""
        return cls(
            design,
            spec.Q,
            spec.R,
            degrees=spec.basis_degrees,
            domain=spec.domain,
            domain_frame=spec.domain_frame,
            feedforward=spec.feedforward,
            design_times=spec.design_times,
            tol=spec.tol,
            max_iter=spec.max_iter,
            quadrature=spec.quadrature,
        )

    def prepare(self, times, plant=None):
        super().prepare(times, plant)
        values = self.P if self._quadratic else self.coefficients
        self._sched = _interpolate_schedule(self.design_times, values, np.asarray(times))

    def command(self, k, x, plant=None):
        T = self._design_terms(k, x, plant)
        m = self.design.m
        e = x - self._x_d[k]
        if self._quadratic:
            grad_v = 2.0 * (self._sched[k][m:] @ e)
        else:
            if len(self.solutions) == 1:
                grad_v = self.solutions[0].gradient(e)[m:]
            else:
                grad = self.basis.gradients(e[None, :])[0]  # (N, n)
                grad_v = (self._sched[k] @ grad)[m:]
        du = -0.5 * (self.Rinv @ small_solve(T.M_nn, grad_v))
        return self._u_ff[k] + du

    def describe(self):
        sols = self.solutions
        return {
            **super().describe(),
            "basis": list(self.basis.names),
            "domain": self.domain.tolist(),
            "domain_frame": self.domain_frame,
            "design_times_s": self.design_times.tolist(),
            "iterations": [s.iterations for s in sols],
            "converged": [bool(s.converged) for s in sols],
            "coefficients": [s.coefficients.tolist() for s in sols],
            "hjb_residual_relative": [float(s.residual_relative) for s in sols],
            "quadrature_nodes": [int(s.n_nodes) for s in sols],
            "initial_lqr_gain": None
            if sols[0].initial_gain is None
            else sols[0].initial_gain.tolist(),
        }


__all__ = ["DEFAULT_ERROR_HALF_WIDTHS", "GhjbController"]
