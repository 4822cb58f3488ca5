"""Study tools and oracles for the paper's two cases (not shipped in the package).

Closed-form inverse kinematics of the planar two-link arm on its differential-drive base
(paper Eq. 35-37), the reach studies of both cases and the plausible variants of the planar
motion that docs/trajectories.md and docs/results.md compare. The tests use them as
references for the constraint stack and the desired-motion solver; ``docs/planar_reach_study.py``
and ``docs/make_results.py`` use them for the documents. The paths themselves (what the
scenarios need) stay in :mod:`dlcc_pin.paper_paths`, re-exported here so that a test can write
``from tests.reference import paper_paths as pp`` and find both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dlcc_pin.errors import ScenarioError, ShapeError, UnreachableTargetError
from dlcc_pin.paper_paths import (
    PLANAR_BASE_GOAL,
    PLANAR_DURATION,
    PLANAR_L0,
    PLANAR_L1,
    PLANAR_L2,
    PLANAR_RATE_BOUND,
    PLANAR_SQUARE_SIDE,
    PLANAR_SQUARE_START,
    PLANAR_THETA1_BOUND,
    PLANAR_THETA2_BOUNDS,
    PUMA_A2,
    PUMA_A3,
    PUMA_BASE_TRAVEL,
    PUMA_D1,
    PUMA_DURATION,
    PUMA_PAPER_E0,
    PUMA_PAPER_EF,
    PUMA_REACHABLE_EF,
    PlanarSquareCase,
    PumaLineCase,
    planar_square_case,
    puma_case,
)
from dlcc_pin.trajectory import StraightLine, TimeLaw, Trajectory, TrapezoidalLaw

FloatArray = NDArray[np.float64]


def planar_square_variants() -> dict[str, dict[str, Any]]:
    """Plausible alternatives to the default planar motion, as keyword arguments of
    :func:`planar_square_case` (a fresh dict each call).

    Every entry stays in reach with theta2 in [0.1, 3] rad and joint rates within 4 rad/s,
    without Dirac accelerations (see docs/trajectories.md); use them to report how much the DLCC
    depends on the choices the paper leaves open. ``"ccw"`` is the default played backwards in
    time (same positions, opposite velocities, same accelerations).
    """
    trap4 = TrapezoidalLaw(accel_fraction=0.25)
    tri = TrapezoidalLaw(accel_fraction=0.5)
    return {
        "default": {},
        "ccw": {"direction": "ccw"},
        "ee_harmonic": {"ee_time_law": "harmonic"},
        "ee_trapezoidal": {"ee_time_law": trap4},
        "base_cycloidal": {"base_time_law": "cycloidal"},
        "ee_trapezoidal_base_cycloidal": {"ee_time_law": trap4, "base_time_law": "cycloidal"},
        "ee_quintic_base_triangular": {"ee_time_law": "quintic", "base_time_law": tri},
        "ee_global_rounded": {
            "ee_timing": "global",
            "ee_time_law": trap4,
            "ee_corner_radius": 0.1,
            "base_time_law": trap4,
        },
        "ee_global_rounded_four_legs": {
            "ee_timing": "global",
            "ee_time_law": "harmonic",
            "ee_corner_radius": 0.1,
            "base_timing": "four_legs",
            "base_time_law": "quintic",
        },
    }


# =============================================================================================
# Planar case: kinematics
# =============================================================================================


def two_link_fk(
    base_xy: ArrayLike,
    theta0: ArrayLike,
    theta1: ArrayLike,
    theta2: ArrayLike,
    L1: float = PLANAR_L1,
    L2: float = PLANAR_L2,
) -> FloatArray:
    """End-effector position [m] of the planar arm on its base, paper Eq. 35.

    ``x = x_f + L1 cos(th0 + th1) + L2 cos(th0 + th1 + th2)``, same with ``sin`` for ``y``.
    ``base_xy`` is ``(2,)`` or ``(n, 2)`` [m]; angles [rad] scalars or ``(n,)``.
    """
    b = np.asarray(base_xy, dtype=float)
    a1 = np.asarray(theta0, dtype=float) + np.asarray(theta1, dtype=float)
    a2 = a1 + np.asarray(theta2, dtype=float)
    rel = np.stack([L1 * np.cos(a1) + L2 * np.cos(a2), L1 * np.sin(a1) + L2 * np.sin(a2)], axis=-1)
    return b + rel


def two_link_ik(
    p_rel_world: ArrayLike,
    theta0: ArrayLike = 0.0,
    L1: float = PLANAR_L1,
    L2: float = PLANAR_L2,
    *,
    t: ArrayLike | None = None,
    singular_tol: float = 1e-9,
) -> tuple[FloatArray, FloatArray]:
    """Closed-form inverse kinematics of the two-link arm, elbow branch ``theta2 >= 0``.

    ``p_rel_world`` = EE - F [m] in world axes, ``(2,)`` or ``(n, 2)``; ``theta0`` [rad] is the
    known base heading. Returns ``(theta1, theta2)`` [rad], ``theta1`` wrapped to (-pi, pi],
    ``theta2 = acos((d^2 - L1^2 - L2^2) / (2 L1 L2))`` with ``d = |p_rel|``.

    Raises :class:`~dlcc_pin.errors.UnreachableTargetError` (with ``t`` [s] if ``t`` is given,
    ``distance`` and ``reach`` [m]) for the first point with ``d > L1 + L2`` (out of reach) or
    ``d < |L1 - L2| + singular_tol`` (at or too close to the shoulder, theta1 undefined).
    """
    p = np.asarray(p_rel_world, dtype=float)
    scalar = p.ndim == 1
    P = np.atleast_2d(p)
    if P.ndim != 2 or P.shape[1] != 2:
        raise ShapeError("p_rel_world", "(2,) or (n, 2)", p.shape)
    th0 = np.broadcast_to(np.asarray(theta0, dtype=float), (P.shape[0],))
    d = np.hypot(P[:, 0], P[:, 1])
    reach, inner = L1 + L2, abs(L1 - L2)
    too_far = d > reach * (1 + 1e-12)
    too_close = d < inner + singular_tol
    bad = np.flatnonzero(too_far | too_close)
    if bad.size:
        k = int(bad[0])
        tk = None if t is None else float(np.broadcast_to(np.asarray(t, float), d.shape)[k])
        when = "" if tk is None else f" at t = {tk:.4g} s"
        if too_far[k]:
            msg = f"target out of reach{when}: |EE - F| = {d[k]:.4f} m > L1 + L2 = {reach:.4f} m"
            lim = reach
        else:
            msg = (
                f"target at the shoulder singularity{when}: |EE - F| = {d[k]:.3g} m < "
                f"|L1 - L2| + {singular_tol:g} = {inner + singular_tol:.3g} m "
                "(theta1 undefined)"
            )
            lim = inner
        raise UnreachableTargetError(msg, t=tk, distance=float(d[k]), reach=lim)
    c2 = np.clip((d**2 - L1**2 - L2**2) / (2 * L1 * L2), -1.0, 1.0)
    th2 = np.arccos(c2)
    th1 = np.arctan2(P[:, 1], P[:, 0]) - np.arctan2(L2 * np.sin(th2), L1 + L2 * np.cos(th2)) - th0
    th1 = np.angle(np.exp(1j * th1))  # wrap to (-pi, pi]
    if scalar:
        return th1[0], th2[0]
    return th1, th2


def _check_times(times: ArrayLike) -> FloatArray:
    tt = np.asarray(times, dtype=float)
    if tt.ndim != 1 or tt.size < 2:
        raise ShapeError("times", "(n >= 2,)", tt.shape)
    if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0) or tt[0] < 0:
        raise ScenarioError("times must be finite, >= 0 and strictly increasing [s]", field="times")
    return tt


def planar_base_heading(
    base: Trajectory,
    times: ArrayLike,
    L0: float = PLANAR_L0,
    theta0_start: float = 0.0,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-13,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Heading of the base from the no-slip constraint (paper Eq. 36), integrated numerically.

    ``L0 theta0' = y_f' cos(theta0) - x_f' sin(theta0)`` from ``theta0(0) = theta0_start``
    [rad], with ``scipy.integrate.solve_ivp`` (DOP853). Returns ``(theta0 [rad], theta0'
    [rad/s], theta0'' [rad/s^2])`` at ``times`` [s]; the derivatives are evaluated in closed
    form from the constraint and its time derivative.

    For a base moving along the x axis (``y_f' = 0``) from heading 0, ``theta0 = 0`` solves the
    ODE exactly, driving out and back. Note that driving backwards (``x_f' < 0``) makes that
    solution unstable: a heading error grows like ``exp(|dx_f| / L0)``.
    """
    tt = _check_times(times)
    if base.dim != 2:
        raise ShapeError("base.dim", 2, base.dim)
    if not (math.isfinite(L0) and L0 > 0):
        raise ScenarioError(f"must be > 0 [m], found {L0!r}", field="L0")

    def rhs(t: float, y: FloatArray) -> FloatArray:
        _, v, _ = base.evaluate(t)
        return np.array([(v[1] * math.cos(y[0]) - v[0] * math.sin(y[0])) / L0])

    t_end = float(tt[-1])
    if t_end > 0:
        sol = solve_ivp(
            rhs,
            (0.0, t_end),
            [float(theta0_start)],
            method="DOP853",
            t_eval=tt,
            rtol=rtol,
            atol=atol,
            max_step=max(base.duration, 1e-3) / 50,
        )
        if not sol.success:  # pragma: no cover - smooth right-hand side
            raise ScenarioError(f"heading integration failed: {sol.message}", field="base")
        th = sol.y[0]
    else:  # pragma: no cover - times == [0]
        th = np.full_like(tt, float(theta0_start))
    _, v, a = base.evaluate(tt)
    c, s = np.cos(th), np.sin(th)
    dth = (v[:, 1] * c - v[:, 0] * s) / L0
    ddth = (a[:, 1] * c - v[:, 1] * s * dth - a[:, 0] * s - v[:, 0] * c * dth) / L0
    return th, dth, ddth


@dataclass(frozen=True, eq=False)
class PlanarJointPath:
    """Desired joint motion of the planar case at ``times`` [s].

    ``q``, ``dq``, ``ddq`` are ``(n, 5)`` in the paper's order ``[x_f, y_f, theta0, theta1,
    theta2]`` ([m], [rad]; rates per s, per s^2). ``theta1`` is unwrapped along time (sample
    finely enough that it moves by less than pi between samples).
    """

    times: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray

    @property
    def theta(self) -> FloatArray:
        """``[theta0, theta1, theta2]`` [rad], ``(n, 3)``."""
        return self.q[:, 2:]


def planar_joint_trajectory(
    ee: Trajectory,
    base: Trajectory,
    times: ArrayLike,
    L1: float = PLANAR_L1,
    L2: float = PLANAR_L2,
    L0: float = PLANAR_L0,
    theta0_start: float = 0.0,
) -> PlanarJointPath:
    """Joint positions, rates and accelerations that make the arm track ``ee`` on ``base``.

    theta0 from :func:`planar_base_heading`; (theta1, theta2) from :func:`two_link_ik`; rates
    and accelerations in closed form: with ``a = theta0 + theta1``, ``b = theta2``,
    ``p = EE - F = L1 e(a) + L2 e(a + b)``, ``[a', b'] = J^-1 p'`` and
    ``[a'', b''] = J^-1 (p'' + L1 e(a) a'^2 + L2 e(a + b) (a' + b')^2)``,
    ``det J = L1 L2 sin b``. Raises :class:`~dlcc_pin.errors.UnreachableTargetError` at the first
    time out of reach or at the shoulder.
    """
    tt = _check_times(times)
    if ee.dim != 2 or base.dim != 2:
        raise ShapeError("ee.dim, base.dim", (2, 2), (ee.dim, base.dim))
    pe, ve, ae = ee.evaluate(tt)
    pb, vb, ab = base.evaluate(tt)
    th0, dth0, ddth0 = planar_base_heading(base, tt, L0, theta0_start)
    p, v, acc = pe - pb, ve - vb, ae - ab
    th1, th2 = two_link_ik(p, th0, L1, L2, t=tt)
    th1 = np.unwrap(th1)
    a = th0 + th1
    b = a + th2
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    det = L1 * L2 * np.sin(th2)
    # J = [[-L1 sa - L2 sb, -L2 sb], [L1 ca + L2 cb, L2 cb]]; J^-1 = adj(J) / det
    j11, j12, j21, j22 = -L1 * sa - L2 * sb, -L2 * sb, L1 * ca + L2 * cb, L2 * cb

    def solve(rhs: FloatArray) -> tuple[FloatArray, FloatArray]:
        return (
            (j22 * rhs[:, 0] - j12 * rhs[:, 1]) / det,
            (-j21 * rhs[:, 0] + j11 * rhs[:, 1]) / det,
        )

    da, db = solve(v)
    rhs2 = (
        acc
        + L1 * np.stack([ca, sa], 1) * (da**2)[:, None]
        + L2 * np.stack([cb, sb], 1) * ((da + db) ** 2)[:, None]
    )
    dda, ddb = solve(rhs2)
    q = np.column_stack([pb, th0, th1, th2])
    dq = np.column_stack([vb, dth0, da - dth0, db])
    ddq = np.column_stack([ab, ddth0, dda - ddth0, ddb])
    return PlanarJointPath(times=tt, q=q, dq=dq, ddq=ddq)


# =============================================================================================
# Reach checks
# =============================================================================================


def _first_crossing(margin: Callable[[float], float], t_lo: float, t_hi: float) -> float:
    """Time in [t_lo, t_hi] where ``margin`` (>= 0 at t_lo, < 0 at t_hi) crosses 0 [s]."""
    try:
        return float(brentq(margin, t_lo, t_hi, xtol=1e-10))
    except ValueError:  # pragma: no cover - sign change lost to a discontinuity
        return t_hi


@dataclass(frozen=True, eq=False)
class PlanarReachReport:
    """Reach of the planar arm along a motion: raw samples plus the answers.

    ``distance`` = |EE - F| [m] and ``theta2`` [rad] (nan out of reach) per sample of
    ``times`` [s]. ``first_out_of_reach_time`` [s]: first time |EE - F| > L1 + L2 (or below
    |L1 - L2| + 1e-9, the shoulder), refined by root finding, else None. ``first_failure_time``
    [s]: first time any of these fails or theta2 leaves ``theta2_bounds``; ``failure`` says
    what fails first, then the reach failure if it comes later. Rates [rad/s] (from
    :func:`planar_joint_trajectory`) and ``max_abs_theta1`` [rad] are over the motion if it
    stays in reach, else nan.
    """

    times: FloatArray
    distance: FloatArray
    theta2: FloatArray
    reach: float
    theta2_bounds: tuple[float, float]
    rate_bound: float
    min_distance: float
    max_distance: float
    min_theta2: float
    max_theta2: float
    max_abs_theta1: float
    max_abs_dtheta1: float
    max_abs_dtheta2: float
    first_out_of_reach_time: float | None
    first_failure_time: float | None
    failure: str

    @property
    def in_reach(self) -> bool:
        """The target stays strictly between the shoulder and the outer reach."""
        return self.first_out_of_reach_time is None

    @property
    def within_theta2_bounds(self) -> bool:
        """In reach and theta2 within ``theta2_bounds`` throughout."""
        return self.first_failure_time is None

    @property
    def rates_within_bound(self) -> bool:
        """``|theta1'|`` and ``|theta2'|`` within ``rate_bound`` throughout (False if unknown)."""
        return bool(max(self.max_abs_dtheta1, self.max_abs_dtheta2) <= self.rate_bound)

    @property
    def ok(self) -> bool:
        """In reach, theta2 in bounds, rates in bound and ``|theta1| <= 3 pi``."""
        return (
            self.within_theta2_bounds
            and self.rates_within_bound
            and self.max_abs_theta1 <= PLANAR_THETA1_BOUND
        )

    def raise_if_unreachable(self) -> None:
        """Raise :class:`~dlcc_pin.errors.UnreachableTargetError` if the motion leaves the reach
        or the theta2 bounds."""
        if self.first_failure_time is not None:
            k = int(np.searchsorted(self.times, self.first_failure_time))
            k = min(k, len(self.times) - 1)
            raise UnreachableTargetError(
                self.failure,
                t=self.first_failure_time,
                distance=float(self.distance[k]),
                reach=self.reach,
            )


def check_planar_reach(
    ee: Trajectory,
    base: Trajectory,
    times: ArrayLike,
    L1: float = PLANAR_L1,
    L2: float = PLANAR_L2,
    theta2_bounds: tuple[float, float] = PLANAR_THETA2_BOUNDS,
    *,
    rate_bound: float = PLANAR_RATE_BOUND,
    L0: float = PLANAR_L0,
) -> PlanarReachReport:
    """Check that the arm can follow ``ee`` from ``base`` at ``times`` [s].

    Reach: ``|L1 - L2| < |EE - F| <= L1 + L2`` [m]; ``theta2`` [rad] within ``theta2_bounds``
    (paper Eq. 44: 0.1 to 3 rad, i.e. ``|EE - F|`` between 0.0707 and 0.9988 m for
    ``L1 = L2 = 0.5``). Never raises for an unreachable motion: see
    :meth:`PlanarReachReport.raise_if_unreachable`.
    """
    tt = _check_times(times)
    lo, hi = (float(x) for x in theta2_bounds)
    if not lo < hi:
        raise ScenarioError(
            f"must be (low, high) with low < high, found {theta2_bounds}", field="theta2_bounds"
        )
    reach, inner = L1 + L2, abs(L1 - L2)
    singular_tol = 1e-9

    def dist(t: float | FloatArray) -> FloatArray:
        return np.linalg.norm(ee.evaluate(t)[0] - base.evaluate(t)[0], axis=-1)

    def th2_of(d: FloatArray) -> FloatArray:
        return np.arccos(np.clip((d**2 - L1**2 - L2**2) / (2 * L1 * L2), -1, 1))

    d = dist(tt)
    out = (d > reach * (1 + 1e-12)) | (d < inner + singular_tol)
    th2 = np.where(out, np.nan, th2_of(d))
    first_out: float | None = None
    failure = ""
    first_fail: float | None = None
    if np.any(out):
        k = int(np.flatnonzero(out)[0])
        far = bool(d[k] > reach)
        if k == 0:
            first_out = float(tt[0])
        elif far:
            first_out = _first_crossing(lambda t: float(reach - dist(t)), tt[k - 1], tt[k])
        else:
            first_out = _first_crossing(
                lambda t: float(dist(t) - inner - singular_tol), tt[k - 1], tt[k]
            )
        failure = (
            f"|EE - F| = {d[k]:.4f} m > reach {reach:.4f} m"
            if far
            else f"|EE - F| = {d[k]:.3g} m: at the shoulder singularity"
        )
        failure += f" at t = {first_out:.4f} s"
        first_fail = first_out
    bad = np.flatnonzero(~out & ((th2 < lo) | (th2 > hi)))
    if bad.size and (first_fail is None or tt[bad[0]] < first_fail):
        k = int(bad[0])
        bound = lo if th2[k] < lo else hi
        if k == 0:
            first_fail = float(tt[0])
        else:
            first_fail = _first_crossing(
                lambda t: float((th2_of(dist(t)) - bound) * (1 if bound == lo else -1)),
                tt[k - 1],
                tt[k],
            )
        box_msg = f"theta2 = {th2[k]:.4f} rad outside [{lo:g}, {hi:g}] at t = {first_fail:.4f} s"
        failure = box_msg + (f"; later {failure}" if failure else "")
    nan = float("nan")
    max_th1 = max_dth1 = max_dth2 = nan
    if first_out is None:
        path = planar_joint_trajectory(ee, base, tt, L1, L2, L0)
        max_th1 = float(np.max(np.abs(path.q[:, 3])))
        max_dth1 = float(np.max(np.abs(path.dq[:, 3])))
        max_dth2 = float(np.max(np.abs(path.dq[:, 4])))
    finite = th2[np.isfinite(th2)]
    return PlanarReachReport(
        times=tt,
        distance=d,
        theta2=th2,
        reach=reach,
        theta2_bounds=(lo, hi),
        rate_bound=float(rate_bound),
        min_distance=float(d.min()),
        max_distance=float(d.max()),
        min_theta2=float(finite.min()) if finite.size else nan,
        max_theta2=float(finite.max()) if finite.size else nan,
        max_abs_theta1=max_th1,
        max_abs_dtheta1=max_dth1,
        max_abs_dtheta2=max_dth2,
        first_out_of_reach_time=first_out,
        first_failure_time=first_fail,
        failure=failure,
    )


@dataclass(frozen=True, eq=False)
class SphericalReachReport:
    """Distance from a moving shoulder along a 3-D path, against a spherical reach.

    ``distance`` [m] per sample of ``times`` [s]; ``axis_distance`` [m] is the distance from the
    vertical joint-1 axis through the carriage (near 0: shoulder singularity of the Puma).
    ``first_failure_time`` [s] is the first time ``distance > reach`` (or ``< inner_reach``),
    refined by root finding, else None.
    """

    times: FloatArray
    distance: FloatArray
    axis_distance: FloatArray
    reach: float
    inner_reach: float
    first_failure_time: float | None
    max_distance: float
    time_of_max_distance: float
    min_distance: float
    end_distance: float
    min_axis_distance: float

    @property
    def ok(self) -> bool:
        """The whole path stays within the reach."""
        return self.first_failure_time is None

    def raise_if_unreachable(self) -> None:
        """Raise :class:`~dlcc_pin.errors.UnreachableTargetError` if the path leaves the reach;
        ``distance`` is the largest distance [m] and ``t`` the first failing time [s]."""
        if self.first_failure_time is not None:
            raise UnreachableTargetError(
                f"path leaves the reach {self.reach:.3f} m at t = {self.first_failure_time:.4f} s"
                f"; distance from the shoulder up to {self.max_distance:.4f} m at t = "
                f"{self.time_of_max_distance:.4f} s ({self.end_distance:.4f} m at the end)",
                t=self.first_failure_time,
                distance=self.max_distance,
                reach=self.reach,
            )


def check_spherical_reach(
    ee: Trajectory,
    base: Trajectory,
    times: ArrayLike,
    *,
    shoulder_offset: ArrayLike = (0.0, 0.0, PUMA_D1),
    track_axis: ArrayLike = (1.0, 0.0, 0.0),
    reach: float = PUMA_A2 + PUMA_A3,
    inner_reach: float = abs(PUMA_A2 - PUMA_A3),
) -> SphericalReachReport:
    """Check a 3-D end-effector path against a sphere around a shoulder carried by a track.

    Shoulder position [m]: ``shoulder_offset + x_f(t) * track_axis`` with ``x_f`` the 1-D
    ``base`` trajectory [m]; the path is in reach where ``inner_reach <= |EE - shoulder| <=
    reach`` [m]. Defaults: the paper's Puma (d1 = 0.4 m, a2 + a3 = 1.0 m, track along x).
    """
    tt = _check_times(times)
    if ee.dim != 3 or base.dim != 1:
        raise ShapeError("ee.dim, base.dim", (3, 1), (ee.dim, base.dim))
    off = np.asarray(shoulder_offset, dtype=float).reshape(3)
    axis = np.asarray(track_axis, dtype=float).reshape(3)
    axis = axis / np.linalg.norm(axis)

    def rel(t: float | FloatArray) -> FloatArray:
        return ee.evaluate(t)[0] - (off + np.multiply.outer(base.evaluate(t)[0][..., 0], axis))

    def dist(t: float | FloatArray) -> FloatArray:
        return np.linalg.norm(rel(t), axis=-1)

    r = rel(tt)
    d = np.linalg.norm(r, axis=1)
    axis_d = np.hypot(r[:, 0], r[:, 1])
    bad = np.flatnonzero((d > reach) | (d < inner_reach))
    first: float | None = None
    if bad.size:
        k = int(bad[0])
        if k == 0:
            first = float(tt[0])
        elif d[k] > reach:
            first = _first_crossing(lambda t: float(reach - dist(t)), tt[k - 1], tt[k])
        else:
            first = _first_crossing(lambda t: float(dist(t) - inner_reach), tt[k - 1], tt[k])
    kmax = int(np.argmax(d))
    return SphericalReachReport(
        times=tt,
        distance=d,
        axis_distance=axis_d,
        reach=float(reach),
        inner_reach=float(inner_reach),
        first_failure_time=first,
        max_distance=float(d[kmax]),
        time_of_max_distance=float(tt[kmax]),
        min_distance=float(d.min()),
        end_distance=float(d[-1]),
        min_axis_distance=float(axis_d.min()),
    )


# =============================================================================================
# Puma case: reachable variant
# =============================================================================================


def puma_case_reachable(
    duration: float = PUMA_DURATION, time_law: str | TimeLaw = "quintic"
) -> tuple[StraightLine, StraightLine]:
    """Reachable variant of the Puma motion: E0 as in the paper, Ef = :data:`PUMA_REACHABLE_EF`
    = (0.125, 0.769, 0.810) m, base as in the paper. The distance from the shoulder stays at
    most 0.9 m along the whole line (margin 0.1 m on the 1.0 m reach); see docs/trajectories.md.
    """
    return puma_case(PUMA_PAPER_E0, PUMA_REACHABLE_EF, duration, PUMA_BASE_TRAVEL, time_law)


__all__ = [  # the shipped paths and data, re-exported, and the study tools
    "PLANAR_BASE_GOAL",
    "PLANAR_DURATION",
    "PLANAR_L0",
    "PLANAR_L1",
    "PLANAR_L2",
    "PLANAR_RATE_BOUND",
    "PLANAR_SQUARE_SIDE",
    "PLANAR_SQUARE_START",
    "PLANAR_THETA1_BOUND",
    "PLANAR_THETA2_BOUNDS",
    "PUMA_A2",
    "PUMA_A3",
    "PUMA_BASE_TRAVEL",
    "PUMA_D1",
    "PUMA_DURATION",
    "PUMA_PAPER_E0",
    "PUMA_PAPER_EF",
    "PUMA_REACHABLE_EF",
    "PlanarJointPath",
    "PlanarReachReport",
    "PlanarSquareCase",
    "PumaLineCase",
    "SphericalReachReport",
    "check_planar_reach",
    "check_spherical_reach",
    "planar_base_heading",
    "planar_joint_trajectory",
    "planar_square_case",
    "planar_square_variants",
    "puma_case",
    "puma_case_reachable",
    "two_link_fk",
    "two_link_ik",
]
