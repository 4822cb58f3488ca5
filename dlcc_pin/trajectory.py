"""Desired motions: time laws and piecewise trajectories in task space.

Two layers:

* **Time laws** ``s(tau)`` map normalised time ``tau`` in [0, 1] onto normalised path progress,
  with ``s(0) = 0`` and ``s(1) = 1``; they return ``(s, ds/dtau, d2s/dtau2)`` and are vectorised
  over numpy arrays. Outside [0, 1] they hold the end value at rest (derivatives 0).
  ``time_law(name, **params)`` builds one by name (see :data:`TIME_LAW_NAMES`).
* **Trajectories** ``p(t)`` of dimension ``dim`` over ``[0, duration]`` [s], all exposing
  ``evaluate(t) -> (pos, vel, acc)`` with exact (analytic) derivatives: :class:`StraightLine`,
  :class:`Hold`, :class:`Polyline` (one time law per segment, rest at every waypoint when the
  laws are rest-to-rest), :class:`ArcLengthPath` (one time law over the whole arc length, with
  optional corner rounding) and :class:`Concatenate`. Two transforms wrap any of them:
  :class:`TimeScaled` (the same path ``s`` times slower) and :class:`Shifted` (moved by a
  constant offset), the scenario's ``task.time_scale`` and ``task.offset``.

Shapes: for a scalar ``t`` each of ``pos, vel, acc`` has shape ``(dim,)``; for a 1-D array ``t``
of length ``n`` they have shape ``(n, dim)``. Times before 0 hold the start point at rest, times
after ``duration`` hold the end point at rest. At ``t = 0`` and ``t = duration`` exactly the
trajectory's own one-sided derivatives are returned (non-zero for a ``"linear"`` law). At an
interior junction of pieces the later piece is used (right-continuous); with rest-to-rest laws
both pieces agree there.

Smoothness, which matters because desired accelerations feed an inverse-dynamics feed-forward:

* rest-to-rest laws ("cubic", "quintic", "septic", "trapezoidal", "cycloidal", "harmonic")
  chained in a :class:`Polyline` give a continuous velocity and a bounded, piecewise-continuous
  acceleration (continuous for "quintic", "septic" and "cycloidal", which also have zero
  acceleration at rest);
* a "linear" law, or an :class:`ArcLengthPath` through a sharp corner, makes the velocity jump;
  the acceleration is then a Dirac impulse, which :meth:`Trajectory.evaluate` cannot return (it
  returns the bounded regular part only). :attr:`ArcLengthPath.corner_radius` replaces each
  corner with a tangent circular arc so that the velocity stays continuous and the acceleration
  is bounded (it jumps to the centripetal value ``v**2 / r`` on entering the arc).
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dlcc_pin.errors import ScenarioError, ShapeError
from dlcc_pin.fast_paths import fast_path_holds
from dlcc_pin.registry import Registry

FloatArray = NDArray[np.float64]

#: Absolute tolerance [m] on position continuity at the junctions of a :class:`Concatenate`.
JUNCTION_ATOL = 1e-9


def _cube(x: float) -> float:
    """``x**3`` as numpy's ``power`` computes it for an array (its SIMD loop may round
    differently from the C library's ``pow`` behind Python's ``**``): the one-time paths below
    must give the numbers of the array paths bit for bit."""
    return float(np.power(x, 3.0))


# =============================================================================================
# Time laws
# =============================================================================================


@dataclass(frozen=True)
class TimeLaw(ABC):
    """Normalised time law ``s(tau)``, ``tau`` in [0, 1], ``s(0) = 0``, ``s(1) = 1``.

    Subclasses implement :meth:`_law` on ``tau`` already clipped to [0, 1];
    :meth:`evaluate` holds the end values at rest outside that interval.
    """

    name: ClassVar[str] = ""
    #: ``ds/dtau`` is zero at both ends (the motion starts and ends at rest).
    rest_to_rest: ClassVar[bool] = True
    #: ``d2s/dtau2`` is continuous on [0, 1] (no jump inside the law).
    continuous_acceleration: ClassVar[bool] = False

    @abstractmethod
    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(s, ds/dtau, d2s/dtau2)`` for ``tau`` in [0, 1] (1-D float array)."""

    def _law1(self, tau: float) -> tuple[float, float, float]:
        """:meth:`_law` at ONE ``tau`` in [0, 1], in float arithmetic: the same operations in
        the same order, so the same numbers as that row of the array call (the laws here
        override it; this default takes the row of a one-element array)."""
        s, ds, dds = self._law(np.array([tau]))
        return float(s[0]), float(ds[0]), float(dds[0])

    def evaluate1(self, tau: float) -> tuple[float, float, float]:
        """:meth:`evaluate` at one float ``tau`` [-] (held at rest outside [0, 1]), as floats."""
        if not math.isfinite(tau):
            return tuple(float(x) for x in self.evaluate(tau))  # raises the array path's error
        law1 = (self._law1 if fast_path_holds(type(self), "_law1", ("_law",), TimeLaw)
                else TimeLaw._law1.__get__(self))  # a subclass with its own _law only
        s, ds, dds = law1(min(max(tau, 0.0), 1.0))
        if 0.0 <= tau <= 1.0:
            return s, ds, dds
        return s, 0.0, 0.0

    def evaluate(self, tau: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(s, ds/dtau, d2s/dtau2)`` [-], same shape as ``tau`` [-].

        Outside [0, 1] ``s`` is clamped to 0 or 1 and both derivatives are 0.
        """
        tau_arr = np.asarray(tau, dtype=float)
        flat = np.atleast_1d(tau_arr).ravel()
        if not np.all(np.isfinite(flat)):
            raise ScenarioError(f"tau must be finite, found {flat[~np.isfinite(flat)][:3]}",
                                field="tau")
        inside = (flat >= 0.0) & (flat <= 1.0)
        s, ds, dds = self._law(np.clip(flat, 0.0, 1.0))
        ds = np.where(inside, ds, 0.0)
        dds = np.where(inside, dds, 0.0)
        shape = tau_arr.shape
        return s.reshape(shape), ds.reshape(shape), dds.reshape(shape)

    def peak_velocity(self) -> float:
        """Maximum of ``ds/dtau`` over [0, 1] (sampled on 2001 points) [-]."""
        _, ds, _ = self.evaluate(np.linspace(0.0, 1.0, 2001))
        return float(np.max(np.abs(ds)))

    def inverse(self, s: ArrayLike) -> FloatArray:
        """``tau`` such that ``s(tau) = s`` for ``s`` in [0, 1] (bisection, to 1e-14) [-].

        Every law here is non-decreasing; for a plateau the smallest ``tau`` is returned.
        """
        target = np.atleast_1d(np.asarray(s, dtype=float))
        lo = np.zeros_like(target)
        hi = np.ones_like(target)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self._law(mid)[0] < target
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return hi


@dataclass(frozen=True)
class LinearLaw(TimeLaw):
    """Constant speed, ``s = tau``. Not rest-to-rest: the velocity jumps at both ends."""

    name: ClassVar[str] = "linear"
    rest_to_rest: ClassVar[bool] = False
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        return tau.copy(), np.ones_like(tau), np.zeros_like(tau)

    def _law1(self, tau: float) -> tuple[float, float, float]:
        return tau, 1.0, 0.0


@dataclass(frozen=True)
class CubicLaw(TimeLaw):
    """Rest-to-rest cubic ``s = 3 tau^2 - 2 tau^3``; acceleration +-6 (jumps at the ends)."""

    name: ClassVar[str] = "cubic"
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        return 3 * tau**2 - 2 * tau**3, 6 * tau * (1 - tau), 6 - 12 * tau

    def _law1(self, tau: float) -> tuple[float, float, float]:
        return 3 * (tau * tau) - 2 * _cube(tau), 6 * tau * (1 - tau), 6 - 12 * tau


@dataclass(frozen=True)
class QuinticLaw(TimeLaw):
    """Rest-to-rest quintic ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``: zero velocity and
    acceleration at both ends, peak ``ds/dtau = 15/8``."""

    name: ClassVar[str] = "quintic"
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        t2 = tau * tau
        s = t2 * tau * (10 - 15 * tau + 6 * t2)
        ds = 30 * t2 * (1 - tau) ** 2
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
        return s, ds, dds

    def _law1(self, tau: float) -> tuple[float, float, float]:
        t2 = tau * tau
        u = 1 - tau
        return t2 * tau * (10 - 15 * tau + 6 * t2), 30 * t2 * (u * u), 60 * tau * u * (1 - 2 * tau)


@dataclass(frozen=True)
class SepticLaw(TimeLaw):
    """Rest-to-rest septic ``s = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7``: zero velocity,
    acceleration and jerk at both ends, peak ``ds/dtau = 35/16``."""

    name: ClassVar[str] = "septic"
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        t3 = tau**3
        s = t3 * tau * (35 - 84 * tau + 70 * tau**2 - 20 * t3)
        ds = 140 * t3 * (1 - tau) ** 3
        dds = 420 * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau)
        return s, ds, dds

    def _law1(self, tau: float) -> tuple[float, float, float]:
        t3 = _cube(tau)
        u = 1 - tau
        s = t3 * tau * (35 - 84 * tau + 70 * (tau * tau) - 20 * t3)
        return s, 140 * t3 * _cube(u), 420 * (tau * tau) * (u * u) * (1 - 2 * tau)


@dataclass(frozen=True)
class TrapezoidalLaw(TimeLaw):
    """Trapezoidal velocity profile: constant acceleration over the first and last
    ``accel_fraction`` of the time, constant speed ``1 / (1 - accel_fraction)`` in between.

    ``accel_fraction`` in (0, 0.5]; 0.5 is the triangular (bang-bang) profile. The acceleration
    ``+-1 / (accel_fraction (1 - accel_fraction))`` jumps at the phase changes.
    """

    accel_fraction: float = 0.25
    name: ClassVar[str] = "trapezoidal"

    def __post_init__(self) -> None:
        a = self.accel_fraction
        if not (isinstance(a, (int, float)) and math.isfinite(a) and 0.0 < a <= 0.5):
            raise ScenarioError(f"accel_fraction must be in (0, 0.5], found {a!r}",
                                field="accel_fraction")

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        a = float(self.accel_fraction)
        v = 1.0 / (1.0 - a)
        acc = v / a
        rise = tau < a
        fall = tau > 1.0 - a
        r = 1.0 - tau
        s = np.where(rise, 0.5 * acc * tau**2,
                     np.where(fall, 1.0 - 0.5 * acc * r**2, v * (tau - 0.5 * a)))
        ds = np.where(rise, acc * tau, np.where(fall, acc * r, v))
        dds = np.where(rise, acc, np.where(fall, -acc, 0.0))
        return s, ds, dds

    def _law1(self, tau: float) -> tuple[float, float, float]:
        a = float(self.accel_fraction)
        v = 1.0 / (1.0 - a)
        acc = v / a
        if tau < a:
            return 0.5 * acc * (tau * tau), acc * tau, acc
        if tau > 1.0 - a:
            r = 1.0 - tau
            return 1.0 - 0.5 * acc * (r * r), acc * r, -acc
        return v * (tau - 0.5 * a), v, 0.0


@dataclass(frozen=True)
class CycloidalLaw(TimeLaw):
    """Cycloidal ``s = tau - sin(2 pi tau) / (2 pi)``: zero velocity and acceleration at both
    ends, continuous acceleration, peak ``ds/dtau = 2``."""

    name: ClassVar[str] = "cycloidal"
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = 2 * math.pi
        return tau - np.sin(w * tau) / w, 1 - np.cos(w * tau), w * np.sin(w * tau)

    def _law1(self, tau: float) -> tuple[float, float, float]:
        w = 2 * math.pi
        sn = float(np.sin(w * tau))
        return tau - sn / w, 1 - float(np.cos(w * tau)), w * sn


@dataclass(frozen=True)
class HarmonicLaw(TimeLaw):
    """Harmonic (cosine) ``s = (1 - cos(pi tau)) / 2``: rest-to-rest, peak ``ds/dtau = pi/2``,
    acceleration ``+-pi^2/2`` at the ends (jumps from/to 0 at rest)."""

    name: ClassVar[str] = "harmonic"
    continuous_acceleration: ClassVar[bool] = True

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = math.pi
        return (0.5 * (1 - np.cos(w * tau)), 0.5 * w * np.sin(w * tau),
                0.5 * w * w * np.cos(w * tau))

    def _law1(self, tau: float) -> tuple[float, float, float]:
        w = math.pi
        c = float(np.cos(w * tau))
        return 0.5 * (1 - c), 0.5 * w * float(np.sin(w * tau)), 0.5 * w * w * c


#: the most knots a :class:`SplineLaw` takes (each adds one cubic piece to its speed profile)
MAX_SPLINE_KNOTS = 64


def _spline_knots(value: Any) -> tuple[float, ...]:
    """The knots of a :class:`SplineLaw` as floats, checked (errors name ``time_law.knots``)."""
    where = "time_law.knots"
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence | np.ndarray):
        raise ScenarioError(f"spline time law: knots must be a list of numbers (the relative "
                            f"speeds ds/dtau at the interior knots), found {value!r}", field=where)
    items = list(value)
    if not 1 <= len(items) <= MAX_SPLINE_KNOTS:
        raise ScenarioError(f"spline time law: knots must hold 1 to {MAX_SPLINE_KNOTS} numbers, "
                            f"found {len(items)}", field=where)
    out = []
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ScenarioError(f"spline time law: knots[{i}] must be a number, found {v!r}",
                                field=where)
        x = float(v)
        if not math.isfinite(x):
            raise ScenarioError(f"spline time law: knots[{i}] must be finite, found {v!r}",
                                field=where)
        if x < 0.0:
            raise ScenarioError(f"spline time law: knots[{i}] = {v!r} < 0: a negative speed "
                                "would run the path backwards (the law must be monotone); "
                                "knots are relative speeds >= 0", field=where)
        out.append(x)
    if max(out) <= 0.0:
        raise ScenarioError("spline time law: every knot is 0: the law would never leave s = 0; "
                            "at least one relative speed must be > 0", field=where)
    return tuple(out)


@dataclass(frozen=True)
class SplineLaw(TimeLaw):
    """A monotone rest-to-rest law given by its speed profile at ``K`` knots.

    ``knots`` are the relative speeds ``v_i >= 0`` (at least one > 0) at the ``K`` interior,
    equally spaced times ``tau_i = i / (K + 1)``, ``i = 1..K``; the speed is 0 at ``tau = 0``
    and ``tau = 1`` (rest to rest). The speed profile ``v(tau)`` is scipy's monotone piecewise
    cubic Hermite interpolant of ``(tau_i, v_i)`` (the slopes of
    :class:`scipy.interpolate.PchipInterpolator`, Fritsch-Carlson-Butland; with
    ``zero_end_acceleration`` the two end slopes are set to 0, which keeps each piece monotone
    since the PCHIP slopes stay within twice the secants), so ``v >= 0`` everywhere and the law
    never runs backwards. The law is its integral, scaled to reach 1::

        s(tau) = V(tau) / V(1),  V(tau) = int_0^tau v,  ds/dtau = v / V(1),  d2s/dtau2 = v' / V(1)

    (scipy's exact :meth:`~scipy.interpolate.PPoly.antiderivative`, a piecewise quartic). Only
    the ratios of the knots matter: ``[1, 2, 1]`` and ``[2, 4, 2]`` are the same law. Velocity
    and acceleration are continuous; the jerk jumps at the knots. ``zero_end_acceleration``
    (default True): ``d2s/dtau2 = 0`` at both ends; False: the end slopes of PCHIP's own
    one-sided formula (the acceleration then jumps from 0 at rest, as the cubic's does).

    The default, one knot ``(1.0,)``, is ``s = u^3 - u^4 / 2``, ``u = 2 tau``, on the first half
    (mirrored on the second), peak ``ds/dtau = 2``. Raises
    :class:`~dlcc_pin.errors.ScenarioError` (field ``time_law.knots``) for knots that are not a
    list of 1 to :data:`MAX_SPLINE_KNOTS` finite numbers >= 0 with one > 0.
    """

    knots: tuple[float, ...] = (1.0,)
    zero_end_acceleration: bool = True
    #: the piecewise polynomial of (V, v, v') over tau, and V(1) (set by __post_init__)
    _poly: Any = field(init=False, repr=False, compare=False, default=None)
    _area: float = field(init=False, repr=False, compare=False, default=1.0)
    name: ClassVar[str] = "spline"
    continuous_acceleration: ClassVar[bool] = True

    def __post_init__(self) -> None:
        knots = _spline_knots(self.knots)
        if not isinstance(self.zero_end_acceleration, (bool, np.bool_)):
            raise ScenarioError(f"spline time law: zero_end_acceleration must be true or false, "
                                f"found {self.zero_end_acceleration!r}",
                                field="time_law.zero_end_acceleration")
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "zero_end_acceleration", bool(self.zero_end_acceleration))
        from scipy.interpolate import CubicHermiteSpline, PchipInterpolator, PPoly

        x = np.linspace(0.0, 1.0, len(knots) + 2)
        y = np.array([0.0, *knots, 0.0])
        slopes = PchipInterpolator(x, y)(x, 1)
        if self.zero_end_acceleration:
            slopes[0] = slopes[-1] = 0.0
        speed = CubicHermiteSpline(x, y, slopes)  # v(tau) >= 0, C1
        area = speed.antiderivative()  # V(tau), V(0) = 0
        order = area.c.shape[0]

        def padded(c: FloatArray) -> FloatArray:
            return np.vstack([np.zeros((order - c.shape[0], c.shape[1])), c])

        coeffs = np.stack([area.c, padded(speed.c), padded(speed.derivative().c)], axis=-1)
        poly = PPoly(coeffs, x)  # one evaluation gives V, v, v'
        object.__setattr__(self, "_poly", poly)
        object.__setattr__(self, "_area", float(poly(np.array([1.0]))[0, 0]))

    @property
    def area(self) -> float:
        """The integral of the knots' speed profile over tau in [0, 1] [-] (1 when the knots
        are ds/dtau itself; the law divides by it)."""
        return self._area

    @property
    def knot_times(self) -> tuple[float, ...]:
        """The interior knot times ``tau_i = i / (K + 1)`` [-]."""
        return tuple(float(t) for t in np.linspace(0.0, 1.0, len(self.knots) + 2)[1:-1])

    @classmethod
    def sampled(cls, law: LawSpec, n_knots: int, *,
                zero_end_acceleration: bool = True) -> SplineLaw:
        """The spline whose knots are ``law``'s speed ``ds/dtau`` at ``n_knots`` interior,
        equally spaced times (an approximation of ``law``, exact at no point in general)."""
        if isinstance(n_knots, bool) or not isinstance(n_knots, int) or n_knots < 1:
            raise ScenarioError(f"the number of knots must be an integer >= 1, found "
                                f"{n_knots!r}", field="knots")
        tau = np.linspace(0.0, 1.0, n_knots + 2)[1:-1]
        speeds = time_law(law).evaluate(tau)[1]
        return cls(tuple(float(max(v, 0.0)) for v in speeds),
                   zero_end_acceleration=zero_end_acceleration)

    def to_table(self) -> dict[str, Any]:
        """The law as a scenario's time-law table (``{name = "spline", knots = [...]}``)."""
        table: dict[str, Any] = {"name": self.name, "knots": list(self.knots)}
        if not self.zero_end_acceleration:
            table["zero_end_acceleration"] = False
        return table

    def _law(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        vals = self._poly(tau)
        area = self._area
        s = np.clip(vals[:, 0] / area, 0.0, 1.0)
        end = (tau <= 0.0) | (tau >= 1.0)
        ds = np.where(end, 0.0, vals[:, 1] / area)  # rest at the ends exactly
        dds = vals[:, 2] / area
        if self.zero_end_acceleration:
            dds = np.where(end, 0.0, dds)
        return s, ds, dds


#: What a ``law`` argument accepts: a :class:`TimeLaw`, a name, or a table with a ``name``.
LawSpec = TimeLaw | str | Mapping[str, Any]

_TIME_LAWS: dict[str, type[TimeLaw]] = {
    cls.name: cls
    for cls in (LinearLaw, CubicLaw, QuinticLaw, SepticLaw, TrapezoidalLaw, CycloidalLaw,
                HarmonicLaw, SplineLaw)
}

#: Valid names for :func:`time_law`, sorted.
TIME_LAW_NAMES: tuple[str, ...] = tuple(sorted(_TIME_LAWS))


def time_law(name: LawSpec, **params: float) -> TimeLaw:
    """Build a time law by name (``"quintic"``, ``"trapezoidal"`` with ``accel_fraction``, ...).

    A :class:`TimeLaw` instance is returned unchanged (then ``params`` must be empty). A mapping
    such as ``{"name": "trapezoidal", "accel_fraction": 0.25}`` (from a scenario file) is read
    as the name plus parameters. Raises :class:`~dlcc_pin.errors.ScenarioError` (a
    ``ValueError``) for an unknown name, listing the valid ones, or for a parameter the law does
    not take.
    """
    if isinstance(name, Mapping):
        spec = dict(name)
        if "name" not in spec:
            raise ScenarioError(f"a time law given as a table needs a 'name' entry; found keys "
                                f"{sorted(spec)}", field="time_law")
        return time_law(spec.pop("name"), **spec, **params)
    if isinstance(name, TimeLaw):
        if params:
            raise ScenarioError(f"parameters {sorted(params)} given with a TimeLaw instance "
                                f"{name!r}; pass a name instead", field="time_law")
        return name
    if not isinstance(name, str) or name.lower() not in _TIME_LAWS:
        raise ScenarioError(f"unknown time law {name!r}; valid names: "
                            f"{', '.join(TIME_LAW_NAMES)}", field="time_law")
    cls = _TIME_LAWS[name.lower()]
    try:
        return cls(**params)
    except TypeError as exc:
        raise ScenarioError(f"time law {name!r} does not take parameters {sorted(params)} "
                            f"({exc})", field="time_law") from exc


# =============================================================================================
# Trajectories
# =============================================================================================


def _as_point(value: ArrayLike, name: str, dim: int | None = None) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1 or arr.size == 0:
        raise ShapeError(name, "(dim,)" if dim is None else (dim,), arr.shape)
    if dim is not None and arr.size != dim:
        raise ShapeError(name, (dim,), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"must be finite, found {arr.tolist()}", field=name)
    return tuple(float(x) for x in arr)


def _as_duration(value: float, name: str) -> float:
    try:
        d = float(value)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"must be a number [s], found {value!r}", field=name) from exc
    if not (math.isfinite(d) and d > 0.0):
        raise ScenarioError(f"must be > 0 and finite [s], found {value!r}", field=name)
    return d


def _as_points(value: ArrayLike, name: str) -> tuple[tuple[float, ...], ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except ValueError as exc:  # ragged: waypoints of different dimensions
        try:
            dims = sorted({len(np.atleast_1d(np.asarray(w, dtype=float))) for w in value})
        except (TypeError, ValueError):
            dims = []
        raise ScenarioError(f"waypoints must all have the same dimension, found dimensions "
                            f"{dims}" if dims else f"cannot read waypoints ({exc})",
                            field=name) from exc
    if arr.ndim == 1:  # a list of scalars: 1-D waypoints
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 1:
        raise ShapeError(name, "(n_waypoints >= 2, dim)", arr.shape)
    if not np.all(np.isfinite(arr)):
        raise ScenarioError("waypoints must be finite", field=name)
    return tuple(tuple(float(x) for x in row) for row in arr)


class Trajectory(ABC):
    """A task-space trajectory ``p(t)`` of dimension :attr:`dim` over ``[0, duration]`` [s].

    Subclasses provide :attr:`duration`, :attr:`dim` and :meth:`_evaluate` for times already
    clipped to ``[0, duration]``; :meth:`evaluate` handles scalars, arrays and holding at rest
    outside that interval.

    A subclass that can be written in a scenario's trajectory table sets :attr:`kind` (its
    ``type``) and :attr:`scenario_keys`, and is registered in :data:`TRAJECTORY_KINDS`.
    """

    #: the ``type = ...`` of a trajectory table that builds this class
    kind: ClassVar[str] = ""
    #: trajectory-table key -> constructor argument (the table's keys are the valid parameters)
    scenario_keys: ClassVar[Mapping[str, str]] = {}

    @classmethod
    def from_spec(cls, params: Mapping[str, Any], part: str = "ee") -> Trajectory:
        """Build from a trajectory table's parameters (``type`` removed), keyed as in
        :attr:`scenario_keys`; ``part`` (``"ee"`` or ``"base"``) is unused by kinds that describe
        one path. Raises :class:`~dlcc_pin.errors.ScenarioError` for a missing or unknown
        parameter."""
        if not cls.scenario_keys:
            raise ScenarioError(f"{cls.__name__} cannot be built from a trajectory table")
        required = {
            f.name
            for f in dataclasses.fields(cls)  # type: ignore[arg-type]
            if f.init
            and f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING
        }
        for key, arg in cls.scenario_keys.items():
            if arg in required and key not in params:
                raise ScenarioError(f"missing parameter {key!r} for a {cls.kind} trajectory")
        unknown = sorted(set(params) - set(cls.scenario_keys))
        if unknown:
            raise ScenarioError(
                f"unknown parameter(s) {', '.join(unknown)} for a {cls.kind} trajectory"
            )
        return cls(**{cls.scenario_keys[k]: v for k, v in params.items()})

    @property
    @abstractmethod
    def duration(self) -> float:
        """Total duration [s]."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension of the positions."""

    @abstractmethod
    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions, velocities, accelerations, each ``(len(t), dim)``, for ``t`` in range."""

    def _evaluate_one(self, t: float) -> tuple[Sequence[float], Sequence[float], Sequence[float]]:
        """Position, velocity, acceleration (``dim`` floats each) at ONE time ``t`` [s] in
        ``[0, duration]``: the numbers of that row of :meth:`_evaluate`, bit for bit (the
        desired-motion integrator asks for one time per call). The kinds here write it in
        float arithmetic, the same operations in the same order; this default takes the row of
        a one-element array (a subclass need not override it)."""
        p, v, a = self._evaluate(np.array([t]))
        return p[0], v[0], a[0]

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Interior times [s] where pieces join (the acceleration may jump there)."""
        return ()

    @property
    def start(self) -> FloatArray:
        """Position at ``t = 0``, shape ``(dim,)``."""
        return self.evaluate(0.0)[0]

    @property
    def end(self) -> FloatArray:
        """Position at ``t = duration``, shape ``(dim,)``."""
        return self.evaluate(self.duration)[0]

    def velocity_jumps(self, eps: float = 1e-9) -> tuple[tuple[float, float], ...]:
        """``(time [s], |v(t+) - v(t-)| [m/s])`` at 0, every breakpoint and :attr:`duration`.

        Rest is assumed outside ``[0, duration]``. A non-zero jump means a Dirac impulse in the
        acceleration there; one-sided limits are taken ``eps`` [s] away from the breakpoint.
        """
        T = self.duration
        out = [(0.0, float(np.linalg.norm(self.evaluate(0.0)[1])))]
        for b in self.breakpoints:
            v_minus = self.evaluate(b - eps)[1]
            v_plus = self.evaluate(b + eps)[1]
            out.append((float(b), float(np.linalg.norm(v_plus - v_minus))))
        out.append((T, float(np.linalg.norm(self.evaluate(T)[1]))))
        return tuple(out)

    def max_velocity_jump(self) -> float:
        """Largest entry of :meth:`velocity_jumps` [m/s]; about 0 (< 1e-6) when the velocity is
        continuous, including starting and stopping at rest."""
        return max(j for _, j in self.velocity_jumps())

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(pos [m], vel [m/s], acc [m/s^2])`` at time(s) ``t`` [s].

        Scalar ``t``: three arrays of shape ``(dim,)``; 1-D ``t`` of length n: ``(n, dim)``.
        Before 0 the start is held at rest, after :attr:`duration` the end is held at rest.
        (Units are [m] for Cartesian paths; a path in joint space would be [rad].)
        """
        return evaluate_held(self._evaluate, self.duration, t, lambda tc: _evaluate_one(self, tc))


def _evaluate_one(traj: Trajectory, t: float):
    """``traj._evaluate_one(t)``, or the generic row of ``_evaluate`` for a subclass that
    overrides ``_evaluate`` below the class giving ``_evaluate_one``
    (:func:`~dlcc_pin.fast_paths.fast_path_holds`)."""
    if fast_path_holds(type(traj), "_evaluate_one", ("_evaluate",), Trajectory):
        return traj._evaluate_one(t)
    return Trajectory._evaluate_one(traj, t)


def evaluate_held(evaluate, duration: float, t: ArrayLike, evaluate_one=None):
    """``evaluate`` (times in ``[0, duration]`` -> value, rate, acceleration, first axis the
    times) at scalar or 1-D ``t`` [s], holding the end values at rest outside the interval
    (rates 0 there); a scalar ``t`` drops the first axis. ``evaluate_one`` (one float time in
    range -> the three rows, e.g. :meth:`Trajectory._evaluate_one`) serves a scalar ``t``."""
    if isinstance(t, (float, int)):
        tf = float(t)
    else:
        t_arr = np.asarray(t, dtype=float)
        tf = float(t_arr) if t_arr.ndim == 0 else math.nan
    if math.isfinite(tf):  # one time: the same numbers, less overhead
        tc = min(max(tf, 0.0), duration)
        if evaluate_one is None:
            pos, vel, acc = (x[0] for x in evaluate(np.array([tc])))
        else:
            pos, vel, acc = evaluate_one(tc)
        pos = np.array(pos, dtype=float)
        if 0.0 <= tf <= duration:
            return pos, np.array(vel, dtype=float), np.array(acc, dtype=float)
        return pos, np.zeros(np.shape(vel)), np.zeros(np.shape(acc))
    t_arr = np.asarray(t, dtype=float)
    if t_arr.ndim > 1:
        raise ShapeError("t", "scalar or (n,)", t_arr.shape)
    tt = np.atleast_1d(t_arr)
    if not np.all(np.isfinite(tt)):
        raise ScenarioError(f"times must be finite, found {tt[~np.isfinite(tt)][:3]}",
                            field="t")
    inside = (tt >= 0.0) & (tt <= duration)
    pos, vel, acc = evaluate(np.clip(tt, 0.0, duration))
    vel = np.where(inside[:, None], vel, 0.0)
    acc = np.where(inside[:, None], acc, 0.0)
    if t_arr.ndim == 0:
        return pos[0], vel[0], acc[0]
    return pos, vel, acc


@dataclass(frozen=True)
class StraightLine(Trajectory):
    """Straight segment ``p = p0 + s(t / T) (p1 - p0)`` [m] with time law ``law``.

    ``v = s'(tau) (p1 - p0) / T``, ``a = s''(tau) (p1 - p0) / T^2``.
    """

    p0: tuple[float, ...]
    p1: tuple[float, ...]
    T: float
    law: LawSpec = "quintic"
    kind: ClassVar[str] = "straight_line"
    scenario_keys: ClassVar[Mapping[str, str]] = {
        "start": "p0", "end": "p1", "duration": "T", "time_law": "law"}

    def __post_init__(self) -> None:
        p0 = _as_point(self.p0, "p0")
        object.__setattr__(self, "p0", p0)
        object.__setattr__(self, "p1", _as_point(self.p1, "p1", len(p0)))
        object.__setattr__(self, "T", _as_duration(self.T, "T"))
        object.__setattr__(self, "law", time_law(self.law))
        # p1 - p0 as _evaluate computes it, for _evaluate_one
        object.__setattr__(self, "_d", (np.asarray(self.p1) - np.asarray(p0)).tolist())

    @property
    def duration(self) -> float:
        return float(self.T)

    @property
    def dim(self) -> int:
        return len(self.p0)

    @property
    def length(self) -> float:
        """Length of the segment [m]."""
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert isinstance(self.law, TimeLaw)
        T = float(self.T)
        s, ds, dds = self.law.evaluate(t / T)
        p0 = np.asarray(self.p0)
        d = np.asarray(self.p1) - p0
        return (p0 + s[:, None] * d, (ds / T)[:, None] * d, (dds / T**2)[:, None] * d)

    def _evaluate_one(self, t: float):
        T = float(self.T)
        s, ds, dds = self.law.evaluate1(t / T)  # type: ignore[union-attr]
        d = self._d
        v, a = ds / T, dds / T**2
        return [p + s * x for p, x in zip(self.p0, d, strict=True)], [v * x for x in d], [
            a * x for x in d]


@dataclass(frozen=True)
class Hold(Trajectory):
    """Stand still at ``point`` [m] for ``T`` [s]."""

    point: tuple[float, ...]
    T: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _as_point(self.point, "point"))
        object.__setattr__(self, "T", _as_duration(self.T, "T"))

    @property
    def duration(self) -> float:
        return float(self.T)

    @property
    def dim(self) -> int:
        return len(self.point)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = t.shape[0]
        pos = np.tile(np.asarray(self.point), (n, 1))
        zero = np.zeros((n, self.dim))
        return pos, zero, zero.copy()

    def _evaluate_one(self, t: float):
        zero = [0.0] * len(self.point)
        return self.point, zero, zero


def _evaluate_pieces(pieces: Sequence[Trajectory], starts: FloatArray, t: FloatArray,
                     dim: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate consecutive pieces; piece k covers ``[starts[k], starts[k+1])``."""
    n = t.shape[0]
    if n == 1:  # one time (Trajectory._evaluate_one's generic row, for a subclass that
        # overrides _evaluate, and evaluate([t])): no masks, ~12 us less per call
        k = min(max(bisect_right(starts, float(t[0])) - 1, 0), len(pieces) - 1)
        p, v, a = pieces[k]._evaluate(np.clip(t - starts[k], 0.0, pieces[k].duration))
        return (np.array(p, dtype=float).reshape(1, dim), np.array(v, dtype=float).reshape(1, dim),
                np.array(a, dtype=float).reshape(1, dim))
    pos = np.empty((n, dim))
    vel = np.empty((n, dim))
    acc = np.empty((n, dim))
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)
    for k in np.unique(idx):
        mask = idx == k
        p, v, a = pieces[k]._evaluate(np.clip(t[mask] - starts[k], 0.0, pieces[k].duration))
        pos[mask], vel[mask], acc[mask] = p, v, a
    return pos, vel, acc


def _evaluate_piece_one(pieces: Sequence[Trajectory], starts: Sequence[float], t: float):
    """:func:`_evaluate_pieces` at one float time ``t`` (``starts`` as floats)."""
    k = min(max(bisect_right(starts, t) - 1, 0), len(pieces) - 1)
    piece = pieces[k]
    return _evaluate_one(piece, min(max(t - starts[k], 0.0), piece.duration))


@dataclass(frozen=True)
class Concatenate(Trajectory):
    """Trajectories played one after the other; positions must join (to ``JUNCTION_ATOL``).

    Velocities need not join: a jump there means a Dirac acceleration, which is not returned.
    """

    parts: tuple[Trajectory, ...]
    _starts: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        if not parts:
            raise ScenarioError("needs at least one trajectory", field="parts")
        for k, part in enumerate(parts):
            if not isinstance(part, Trajectory):
                raise ScenarioError(f"parts[{k}] is {type(part).__name__}, not a Trajectory",
                                    field="parts")
        dim = parts[0].dim
        for k, part in enumerate(parts[1:], start=1):
            if part.dim != dim:
                raise ScenarioError(f"parts[{k}] has dim {part.dim}, parts[0] has dim {dim}",
                                    field="parts")
            gap = float(np.max(np.abs(part.start - parts[k - 1].end)))
            if gap > JUNCTION_ATOL:
                raise ScenarioError(
                    f"parts[{k}] starts at {part.start.tolist()} but parts[{k - 1}] ends at "
                    f"{parts[k - 1].end.tolist()} (gap {gap:.3g} > {JUNCTION_ATOL:g})",
                    field="parts")
        object.__setattr__(self, "parts", parts)
        starts = np.concatenate([[0.0], np.cumsum([p.duration for p in parts])[:-1]])
        starts.setflags(write=False)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_starts_list", starts.tolist())

    @property
    def duration(self) -> float:
        return float(sum(p.duration for p in self.parts))

    @property
    def dim(self) -> int:
        return self.parts[0].dim

    @property
    def breakpoints(self) -> tuple[float, ...]:
        out: list[float] = []
        for k, (start, part) in enumerate(zip(self._starts, self.parts, strict=True)):
            if k > 0:
                out.append(float(start))
            out.extend(float(start) + b for b in part.breakpoints)
        return tuple(out)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        return _evaluate_pieces(self.parts, self._starts, t, self.dim)

    def _evaluate_one(self, t: float):
        return _evaluate_piece_one(self.parts, self._starts_list, t)


@dataclass(frozen=True)
class Polyline(Trajectory):
    """Piecewise-straight path through ``waypoints`` with one duration and one time law per
    segment; a repeated waypoint is a rest (a :class:`Hold`) for that segment's duration.

    ``laws`` is one law (name or :class:`TimeLaw`) for every segment or a sequence with one per
    segment. With rest-to-rest laws the path stops at every waypoint: velocity continuous,
    acceleration bounded and piecewise continuous. With ``"linear"`` the velocity jumps at the
    waypoints (Dirac acceleration there, not returned by :meth:`evaluate`).
    """

    waypoints: tuple[tuple[float, ...], ...]
    durations: tuple[float, ...]
    laws: LawSpec | tuple[LawSpec, ...] = "quintic"
    kind: ClassVar[str] = "polyline"
    scenario_keys: ClassVar[Mapping[str, str]] = {
        "waypoints": "waypoints", "durations": "durations", "time_law": "laws"}
    _pieces: tuple[Trajectory, ...] = field(init=False, repr=False, compare=False)
    _starts: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        wps = _as_points(self.waypoints, "waypoints")
        n_seg = len(wps) - 1
        durs = np.atleast_1d(np.asarray(self.durations, dtype=float))
        if durs.ndim != 1 or durs.size != n_seg:
            raise ShapeError("durations", (n_seg,), durs.shape)
        durations = tuple(_as_duration(d, f"durations[{k}]") for k, d in enumerate(durs))
        if isinstance(self.laws, (str, TimeLaw, Mapping)):
            laws = (time_law(self.laws),) * n_seg
        else:
            laws = tuple(time_law(law) for law in self.laws)
            if len(laws) != n_seg:
                raise ShapeError("laws", f"one law or ({n_seg},)", (len(laws),))
        pieces: list[Trajectory] = []
        for k in range(n_seg):
            if wps[k] == wps[k + 1]:
                pieces.append(Hold(wps[k], durations[k]))
            else:
                pieces.append(StraightLine(wps[k], wps[k + 1], durations[k], laws[k]))
        object.__setattr__(self, "waypoints", wps)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "laws", laws)
        object.__setattr__(self, "_pieces", tuple(pieces))
        starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        starts.setflags(write=False)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_starts_list", starts.tolist())

    @property
    def duration(self) -> float:
        return float(sum(self.durations))

    @property
    def dim(self) -> int:
        return len(self.waypoints[0])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(float(s) for s in self._starts[1:])

    @property
    def waypoint_times(self) -> tuple[float, ...]:
        """Times [s] at which each waypoint is reached (first is 0, last is ``duration``)."""
        return (*(float(s) for s in self._starts), self.duration)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        return _evaluate_pieces(self._pieces, self._starts, t, self.dim)

    def _evaluate_one(self, t: float):
        return _evaluate_piece_one(self._pieces, self._starts_list, t)


@dataclass(frozen=True)
class ArcLengthPath(Trajectory):
    """Polyline through ``waypoints`` travelled by arc length with ONE time law over ``T`` [s]:
    ``sigma(t) = L s(t / T)`` [m] along the whole path of length ``L``, no stop at corners.

    ``p = c(sigma)``, ``v = c'(sigma) sigma'``, ``a = c''(sigma) sigma'^2 + c'(sigma) sigma''``
    with ``c'`` the unit tangent and ``c''`` the curvature vector of the path.

    With ``corner_radius = 0`` the tangent turns abruptly at each corner while the speed
    ``sigma'`` is generally non-zero: the velocity jumps there and the true acceleration has a
    Dirac impulse of magnitude ``|v_out - v_in|`` at the corner, which :meth:`evaluate` does not
    return (it returns only the bounded part ``c' sigma''``). :attr:`corner_times` says where.
    With ``corner_radius = r > 0`` each interior corner is replaced by the circular arc of radius
    ``r`` tangent to both segments (it cuts ``r tan(delta / 2)`` off each, ``delta`` the turning
    angle), so the path no longer passes through the corner points; the velocity is then
    continuous and the acceleration bounded (it jumps by ``sigma'^2 / r`` at the arc ends).
    Rounding needs the cuts at both ends of every segment to fit in that segment, and is
    impossible at a reversal (``delta = pi``).
    """

    waypoints: tuple[tuple[float, ...], ...]
    T: float
    law: LawSpec = "quintic"
    corner_radius: float = 0.0
    kind: ClassVar[str] = "arc_length"
    scenario_keys: ClassVar[Mapping[str, str]] = {
        "waypoints": "waypoints", "duration": "T", "time_law": "law",
        "corner_radius": "corner_radius"}
    _elements: tuple[tuple[float, float, tuple[FloatArray, ...]], ...] = field(
        init=False, repr=False, compare=False)
    _element_starts: FloatArray = field(init=False, repr=False, compare=False)
    _length: float = field(init=False, repr=False, compare=False)
    _corner_sigmas: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        wps = _as_points(self.waypoints, "waypoints")
        object.__setattr__(self, "waypoints", wps)
        object.__setattr__(self, "T", _as_duration(self.T, "T"))
        object.__setattr__(self, "law", time_law(self.law))
        r = float(self.corner_radius)
        if not (math.isfinite(r) and r >= 0.0):
            raise ScenarioError(f"must be >= 0 [m], found {self.corner_radius!r}",
                                field="corner_radius")
        object.__setattr__(self, "corner_radius", r)
        P = np.asarray(wps)
        seg = np.diff(P, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        for k, length in enumerate(lengths):
            if length <= 1e-12:
                raise ScenarioError(f"waypoints {k} and {k + 1} coincide ({wps[k]}); an "
                                    "arc-length path cannot rest, use Polyline or Hold",
                                    field="waypoints")
        units = seg / lengths[:, None]
        n_seg = len(lengths)
        # cut[k]: length removed from the end of segment k (= start of segment k+1) by the arc
        cut = np.zeros(n_seg - 1)
        deltas = np.zeros(n_seg - 1)
        for k in range(n_seg - 1):
            cosd = float(np.clip(units[k] @ units[k + 1], -1.0, 1.0))
            deltas[k] = math.acos(cosd)
            if r > 0.0 and deltas[k] > 1e-12:
                if math.pi - deltas[k] < 1e-9:
                    raise ScenarioError(f"cannot round the reversal at waypoint {k + 1} "
                                        f"{wps[k + 1]}", field="corner_radius")
                cut[k] = r * math.tan(0.5 * deltas[k])
        for k in range(n_seg):
            used = (cut[k - 1] if k > 0 else 0.0) + (cut[k] if k < n_seg - 1 else 0.0)
            if used > lengths[k] + 1e-12:
                raise ScenarioError(
                    f"radius {r} m is too large for segment {k} of length {lengths[k]:.4g} m "
                    f"(corner cuts {used:.4g} m)", field="corner_radius")
        # elements: ("line", p_start, unit) or ("arc", centre, -n, u1) as arrays
        elements: list[tuple[float, float, tuple[FloatArray, ...]]] = []
        corner_sigmas: list[float] = []
        sigma = 0.0
        for k in range(n_seg):
            a0 = cut[k - 1] if k > 0 else 0.0
            a1 = cut[k] if k < n_seg - 1 else 0.0
            line_len = lengths[k] - a0 - a1
            if line_len > 1e-12:
                elements.append((0.0, line_len, (P[k] + a0 * units[k], units[k])))
            sigma += line_len
            if k < n_seg - 1:
                if cut[k] > 0.0:
                    u1, u2 = units[k], units[k + 1]
                    n_vec = u2 - (u2 @ u1) * u1
                    n_vec /= np.linalg.norm(n_vec)
                    tangent_point = P[k + 1] - cut[k] * u1
                    centre = tangent_point + r * n_vec
                    arc_len = r * deltas[k]
                    elements.append((r, arc_len, (centre, n_vec, u1)))
                    corner_sigmas.append(sigma + 0.5 * arc_len)
                    sigma += arc_len
                elif deltas[k] > 1e-12:
                    corner_sigmas.append(sigma)
        lens = np.array([e[1] for e in elements])
        starts = np.concatenate([[0.0], np.cumsum(lens)[:-1]])
        starts.setflags(write=False)
        object.__setattr__(self, "_elements", tuple(elements))
        object.__setattr__(self, "_element_starts", starts)
        object.__setattr__(self, "_length", float(np.sum(lens)))
        object.__setattr__(self, "_corner_sigmas", tuple(corner_sigmas))
        object.__setattr__(self, "_elements_list", [
            (radius, length, tuple(x.tolist() for x in data)) for radius, length, data in elements
        ])
        object.__setattr__(self, "_element_starts_list", starts.tolist())

    @property
    def duration(self) -> float:
        return float(self.T)

    @property
    def dim(self) -> int:
        return len(self.waypoints[0])

    @property
    def length(self) -> float:
        """Length of the (possibly rounded) path [m]."""
        return self._length

    @property
    def corner_times(self) -> tuple[float, ...]:
        """Times [s] at which the path passes each interior corner (arc midpoint if rounded)."""
        assert isinstance(self.law, TimeLaw)
        if not self._corner_sigmas:
            return ()
        tau = self.law.inverse(np.asarray(self._corner_sigmas) / self._length)
        return tuple(float(x) * float(self.T) for x in tau)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        assert isinstance(self.law, TimeLaw)
        if self.corner_radius == 0.0:
            return self.corner_times
        tau = self.law.inverse(self._element_starts[1:] / self._length)
        return tuple(float(x) * float(self.T) for x in tau)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert isinstance(self.law, TimeLaw)
        T = float(self.T)
        L = self._length
        s, ds, dds = self.law.evaluate(t / T)
        sig, dsig, ddsig = L * s, L * ds / T, L * dds / T**2
        n, dim = t.shape[0], self.dim
        pos = np.empty((n, dim))
        tan = np.empty((n, dim))
        curv = np.zeros((n, dim))
        idx = np.clip(np.searchsorted(self._element_starts, sig, side="right") - 1, 0,
                      len(self._elements) - 1)
        for k in np.unique(idx):
            mask = idx == k
            radius, length, data = self._elements[k]
            local = np.clip(sig[mask] - self._element_starts[k], 0.0, length)[:, None]
            if radius == 0.0:
                p_start, unit = data
                pos[mask] = p_start + local * unit
                tan[mask] = unit
            else:
                centre, n_vec, u1 = data
                ang = local / radius
                c, sn = np.cos(ang), np.sin(ang)
                pos[mask] = centre + radius * (-n_vec * c + u1 * sn)
                tan[mask] = n_vec * sn + u1 * c
                curv[mask] = (n_vec * c - u1 * sn) / radius
        vel = tan * dsig[:, None]
        acc = curv * (dsig**2)[:, None] + tan * ddsig[:, None]
        return pos, vel, acc

    def _evaluate_one(self, t: float):
        T = float(self.T)
        L = self._length
        s, ds, dds = self.law.evaluate1(t / T)  # type: ignore[union-attr]
        sig, dsig, ddsig = L * s, L * ds / T, L * dds / T**2
        starts = self._element_starts_list
        k = min(max(bisect_right(starts, sig) - 1, 0), len(starts) - 1)
        radius, length, data = self._elements_list[k]
        local = min(max(sig - starts[k], 0.0), length)
        dsig2 = dsig * dsig
        if radius == 0.0:
            p_start, unit = data
            pos = [p + local * u for p, u in zip(p_start, unit, strict=True)]
            tan = unit
            curv = [0.0] * len(unit)
        else:
            centre, n_vec, u1 = data
            ang = local / radius
            c, sn = float(np.cos(ang)), float(np.sin(ang))
            pos = [o + radius * (-n * c + u * sn) for o, n, u in zip(centre, n_vec, u1,
                                                                     strict=True)]
            tan = [n * sn + u * c for n, u in zip(n_vec, u1, strict=True)]
            curv = [(n * c - u * sn) / radius for n, u in zip(n_vec, u1, strict=True)]
        vel = [x * dsig for x in tan]
        acc = [k2 * dsig2 + x * ddsig for k2, x in zip(curv, tan, strict=True)]
        return pos, vel, acc



@dataclass(frozen=True)
class Arc(Trajectory):
    """Circular arc ``p = c + r (cos phi u + sin phi w)`` [m], ``phi = phi0 + s(t/T) sweep``.

    The plane is given by ``normal`` (then ``u`` is world x projected onto the plane, or world y
    when the normal is along x, and ``w = normal x u``) or by two in-plane ``axes`` (``u`` and
    the part of the second one orthogonal to it, both normalised). In 2-D (a centre with two
    entries) the plane is that of the two coordinates, ``u = (1, 0)``, ``w = (0, 1)``.
    ``start_angle`` phi0 [rad] is measured from ``u`` towards ``w``; ``sweep`` [rad] may be
    negative (clockwise about the normal); ``sweep = 2 pi`` is a whole circle.

    ``v = r phi' t_hat``, ``a = r phi'' t_hat - r phi'^2 n_hat`` with ``phi' = sweep s'/T``,
    ``phi'' = sweep s''/T^2``, ``t_hat = -sin phi u + cos phi w``, ``n_hat = cos phi u + sin phi
    w`` (exact).
    """

    centre: tuple[float, ...]
    radius: float
    T: float
    sweep: float = 2.0 * math.pi
    start_angle: float = 0.0
    normal: tuple[float, ...] | None = None
    axes: tuple[tuple[float, ...], ...] | None = None
    law: LawSpec = "quintic"
    kind: ClassVar[str] = "arc"
    scenario_keys: ClassVar[Mapping[str, str]] = {
        "centre": "centre", "radius": "radius", "duration": "T", "sweep": "sweep",
        "start_angle": "start_angle", "normal": "normal", "axes": "axes", "time_law": "law"}

    def __post_init__(self) -> None:
        c = _as_point(self.centre, "centre")
        if len(c) not in (2, 3):
            raise ShapeError("centre", "(2,) or (3,)", (len(c),))
        r = self.radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (
            math.isfinite(r) and r > 0
        ):
            raise ScenarioError(f"must be a number > 0 [m], found {r!r}", field="radius")
        for key in ("sweep", "start_angle"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"must be a finite number [rad], found {v!r}", field=key)
        if self.sweep == 0.0:
            raise ScenarioError("must be non-zero [rad]", field="sweep")
        if len(c) == 2:
            if self.normal is not None or self.axes is not None:
                raise ScenarioError(
                    "a 2-D arc lies in the plane of its two coordinates: give no normal or axes",
                    field="normal",
                )
            u, w = np.array([1.0, 0.0]), np.array([0.0, 1.0])
        else:
            u, w = _arc_plane(self.normal, self.axes)
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "radius", float(r))
        object.__setattr__(self, "T", _as_duration(self.T, "duration"))
        object.__setattr__(self, "law", time_law(self.law))
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_w", w)
        # the (u, w) entries as float pairs, for _evaluate_one (as StraightLine._d)
        object.__setattr__(self, "_uw", tuple(zip(u.tolist(), w.tolist(), strict=True)))

    @property
    def duration(self) -> float:
        return float(self.T)

    @property
    def dim(self) -> int:
        return len(self.centre)

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return abs(self.sweep) * self.radius

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert isinstance(self.law, TimeLaw)
        T, r = float(self.T), float(self.radius)
        s, ds, dds = self.law.evaluate(t / T)
        phi = self.start_angle + self.sweep * s
        dphi, ddphi = self.sweep * ds / T, self.sweep * dds / T**2
        cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
        radial = cos * self._u + sin * self._w
        tangent = -sin * self._u + cos * self._w
        pos = np.asarray(self.centre) + r * radial
        vel = (r * dphi)[:, None] * tangent
        acc = (r * ddphi)[:, None] * tangent - (r * dphi**2)[:, None] * radial
        return pos, vel, acc

    def _evaluate_one(self, t: float):
        T, r = float(self.T), float(self.radius)
        s, ds, dds = self.law.evaluate1(t / T)  # type: ignore[union-attr]
        phi = self.start_angle + self.sweep * s
        dphi, ddphi = self.sweep * ds / T, self.sweep * dds / T**2
        cos, sin = float(np.cos(phi)), float(np.sin(phi))
        uw = self._uw
        radial = [cos * a + sin * b for a, b in uw]
        tangent = [-sin * a + cos * b for a, b in uw]
        rv, ra, rc = r * dphi, r * ddphi, r * (dphi * dphi)
        pos = [c + r * x for c, x in zip(self.centre, radial, strict=True)]
        acc = [ra * x - rc * y for x, y in zip(tangent, radial, strict=True)]
        return pos, [rv * x for x in tangent], acc


@dataclass(frozen=True)
class Circle(Arc):
    """A whole circle: an :class:`Arc` with ``sweep = 2 pi`` (or ``turns`` times that)."""

    turns: float = 1.0
    kind: ClassVar[str] = "circle"
    scenario_keys: ClassVar[Mapping[str, str]] = {
        "centre": "centre", "radius": "radius", "duration": "T", "turns": "turns",
        "start_angle": "start_angle", "normal": "normal", "axes": "axes", "time_law": "law"}

    def __post_init__(self) -> None:
        t = self.turns
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (
            math.isfinite(t) and t != 0
        ):
            raise ScenarioError(f"must be a non-zero number, found {t!r}", field="turns")
        object.__setattr__(self, "sweep", 2.0 * math.pi * float(t))
        super().__post_init__()


def _arc_plane(normal, axes) -> tuple[FloatArray, FloatArray]:
    """Orthonormal in-plane axes (u, w) of a 3-D arc from a normal or two in-plane axes."""
    if (normal is None) == (axes is None):
        raise ScenarioError("a 3-D arc needs its plane: give either normal or axes",
                            field="normal")
    if normal is not None:
        n = np.asarray(_as_point(normal, "normal", 3))
        if not np.linalg.norm(n) > 1e-12:
            raise ScenarioError(f"must be a non-zero 3-vector, found {normal!r}", field="normal")
        n = n / np.linalg.norm(n)
        ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = ref - (ref @ n) * n
        u /= np.linalg.norm(u)
        return u, np.cross(n, u)
    pts = np.asarray(axes, dtype=float)
    if pts.shape != (2, 3) or not np.all(np.isfinite(pts)):
        raise ShapeError("axes", (2, 3), pts.shape)
    u = pts[0] / max(np.linalg.norm(pts[0]), 1e-300)
    w = pts[1] - (pts[1] @ u) * u
    if not (np.linalg.norm(pts[0]) > 1e-12 and np.linalg.norm(w) > 1e-9):
        raise ScenarioError(f"the two axes must be non-zero and not parallel, found "
                            f"{pts.tolist()}", field="axes")
    return u, w / np.linalg.norm(w)


# =============================================================================================
# Transforms of a trajectory (the scenario's task.time_scale and task.offset)
# =============================================================================================


@dataclass(frozen=True)
class TimeScaled(Trajectory):
    """``trajectory`` played ``scale`` times slower: ``p_s(t) = p(t / s)`` over ``s T`` [s].

    Velocities are divided by ``s`` and accelerations by ``s**2``
    (``dp_s/dt = p'(t / s) / s``, ``d2p_s/dt2 = p''(t / s) / s**2``); breakpoints move to
    ``s b``. ``s > 1`` is a longer cycle, ``s < 1`` a faster one.
    """

    trajectory: Trajectory
    scale: float

    def __post_init__(self) -> None:
        if not isinstance(self.trajectory, Trajectory):
            raise ScenarioError(f"is {type(self.trajectory).__name__}, not a Trajectory",
                                field="trajectory")
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (
            math.isfinite(s) and s > 0
        ):
            raise ScenarioError(f"must be a number > 0, found {s!r}", field="time_scale")
        object.__setattr__(self, "scale", float(s))

    @property
    def duration(self) -> float:
        return self.scale * self.trajectory.duration

    @property
    def dim(self) -> int:
        return self.trajectory.dim

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.scale * b for b in self.trajectory.breakpoints)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = self.scale
        pos, vel, acc = self.trajectory.evaluate(np.minimum(t / s, self.trajectory.duration))
        return pos, vel / s, acc / (s * s)

    def _evaluate_one(self, t: float):
        s = self.scale
        pos, vel, acc = self.trajectory.evaluate(min(t / s, self.trajectory.duration))
        return pos, vel / s, acc / (s * s)


@dataclass(frozen=True)
class Shifted(Trajectory):
    """``trajectory`` moved by a constant ``offset`` (one entry per coordinate [m]): the same
    velocities and accelerations, positions ``p(t) + offset``."""

    trajectory: Trajectory
    offset: tuple[float, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.trajectory, Trajectory):
            raise ScenarioError(f"is {type(self.trajectory).__name__}, not a Trajectory",
                                field="trajectory")
        object.__setattr__(self, "offset", _as_point(self.offset, "offset",
                                                     self.trajectory.dim))

    @property
    def duration(self) -> float:
        return self.trajectory.duration

    @property
    def dim(self) -> int:
        return self.trajectory.dim

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return self.trajectory.breakpoints

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = self.trajectory.evaluate(t)
        return pos + np.asarray(self.offset), vel, acc

    def _evaluate_one(self, t: float):
        pos, vel, acc = self.trajectory.evaluate(t)
        return [p + o for p, o in zip(pos.tolist(), self.offset, strict=True)], vel, acc


#: ``type`` of a trajectory table -> class with ``from_spec(params, part)`` (the paper's two
#: cases, which give the hand and the base path from one set of parameters, live in
#: :mod:`dlcc_pin.paper_paths` and are imported on first use).
TRAJECTORY_KINDS: Registry[type] = Registry("trajectory kind")
TRAJECTORY_KINDS.register(Polyline.kind, Polyline)
TRAJECTORY_KINDS.register(StraightLine.kind, StraightLine)
TRAJECTORY_KINDS.register(ArcLengthPath.kind, ArcLengthPath)
TRAJECTORY_KINDS.register(Arc.kind, Arc)
TRAJECTORY_KINDS.register(Circle.kind, Circle)
TRAJECTORY_KINDS.register("planar_square", lazy="dlcc_pin.paper_paths:PlanarSquareCase")
TRAJECTORY_KINDS.register("puma_line", lazy="dlcc_pin.paper_paths:PumaLineCase")


__all__ = [
    "JUNCTION_ATOL",
    "MAX_SPLINE_KNOTS",
    "TIME_LAW_NAMES",
    "TRAJECTORY_KINDS",
    "Arc",
    "ArcLengthPath",
    "Circle",
    "Concatenate",
    "CubicLaw",
    "CycloidalLaw",
    "HarmonicLaw",
    "Hold",
    "LawSpec",
    "LinearLaw",
    "Polyline",
    "QuinticLaw",
    "SepticLaw",
    "Shifted",
    "SplineLaw",
    "StraightLine",
    "TimeLaw",
    "TimeScaled",
    "Trajectory",
    "TrapezoidalLaw",
    "time_law",
]
