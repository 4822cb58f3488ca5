"""The paper's two desired motions, built from :mod:`dlcc_pin.trajectory`, with reach checks.

**Planar case** (paper section "Planar Wheeled Mobile Manipulator with Two Arms"): a two-link
arm (``L1 = L2 = 0.5`` m) with its shoulder at point F of a differential-drive base. F goes from
the origin to (2, 0) and back; the end-effector goes once around the 1 m x 1 m square whose
upper-left corner (0.5, 0.5) it starts from (theta0 = theta1 = 0, theta2 = 90 deg), so the
square spans x in [0.5, 1.5], y in [-0.5, 0.5]; 12 s in all. The paper gives neither the
direction nor the time laws: :func:`planar_square_case` takes them as parameters and its
defaults are the reachable variant chosen in ``docs/trajectories.md``.

**Puma case** ("Linear Tracked Puma"): the carriage follows a quintic from x_f = 0 to 0.347 m in
2.4 s; the end-effector goes from E0 = (0.5, 0, -0.1) m to Ef = (0, 1.2, 1.04) m. The "optimal
trajectory" of the paper's ref. [6] is unavailable, so :func:`puma_case` uses a straight line
with the same time law. Ef is out of the arm's reach (1.40 m from the shoulder at the end,
reach a2 + a3 = 1.0 m): :func:`check_spherical_reach` says so and :func:`puma_case_reachable`
is the documented reachable variant.

Frames: planar, world x-y with F = (x_f, y_f), heading theta0; Puma, world = frame 0 of the
carriage at x_f = 0, z up, track along world x, shoulder (joint 2 axis) at z = d1 = 0.4 m.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dlcc_pin.errors import ScenarioError, ShapeError
from dlcc_pin.trajectory import (
    ArcLengthPath,
    Polyline,
    StraightLine,
    TimeLaw,
    Trajectory,
    time_law,
)

FloatArray = NDArray[np.float64]

# --- planar case data (paper Table 1, Simulation Conditions, Eq. 44) --------------------------
PLANAR_L1 = 0.5  #: link 1 length [m]
PLANAR_L2 = 0.5  #: link 2 length [m]
PLANAR_L0 = 0.4  #: distance from the wheel axle midpoint G to point F [m]
PLANAR_DURATION = 12.0  #: duration of the whole motion [s]
PLANAR_SQUARE_START = (0.5, 0.5)  #: upper-left corner of the square, start and end [m]
PLANAR_SQUARE_SIDE = 1.0  #: side of the square [m]
PLANAR_BASE_GOAL = (2.0, 0.0)  #: turning point of F [m]
PLANAR_THETA2_BOUNDS = (0.1, 3.0)  #: paper Eq. 44 box on theta2 [rad]
PLANAR_THETA1_BOUND = 3 * math.pi  #: paper Eq. 44 box on |theta1| [rad]
PLANAR_RATE_BOUND = 4.0  #: paper Eq. 44 box on |theta1'|, |theta2'| [rad/s]

# --- Puma case data (paper Table 2 and text) ----------------------------------------------------
PUMA_D1 = 0.4  #: height of the shoulder (joint 2 axis) above frame 0 [m]
PUMA_A2 = 0.5  #: upper arm [m]
PUMA_A3 = 0.5  #: forearm [m]
PUMA_DURATION = 2.4  #: t_f [s]
PUMA_BASE_TRAVEL = 0.347  #: carriage travel along world x [m]
PUMA_PAPER_E0 = (0.5, 0.0, -0.1)  #: paper start point [m] (world, carriage at x_f = 0)
PUMA_PAPER_EF = (0.0, 1.2, 1.04)  #: paper end point [m]: out of reach
#: Reachable end point [m]: the paper's Ef pulled onto the ray from the final shoulder position
#: (0.347, 0, 0.4) m towards it, at 0.9 m from the shoulder (10 % margin on the 1.0 m reach);
#: rounded to the millimetre. See docs/trajectories.md.
PUMA_REACHABLE_EF = (0.125, 0.769, 0.810)

Direction = Literal["cw", "ccw"]
EeTiming = Literal["per_side", "global"]
BaseTiming = Literal["two_legs", "four_legs", "global"]
_EE_TIMINGS = ("global", "per_side")
_BASE_TIMINGS = ("four_legs", "global", "two_legs")


# =============================================================================================
# Planar case: paths
# =============================================================================================


def planar_square_case(
    direction: Direction = "cw",
    ee_time_law: str | TimeLaw = "cubic",
    ee_timing: EeTiming = "per_side",
    base_time_law: str | TimeLaw = "quintic",
    base_timing: BaseTiming = "two_legs",
    duration: float = PLANAR_DURATION,
    *,
    ee_corner_radius: float = 0.0,
    start: tuple[float, float] = PLANAR_SQUARE_START,
    side: float = PLANAR_SQUARE_SIDE,
    base_goal: tuple[float, float] = PLANAR_BASE_GOAL,
) -> tuple[Trajectory, Trajectory]:
    """Desired end-effector and base (point F) paths of the paper's planar case, world frame.

    Returns ``(ee, base)``, two 2-D trajectories of ``duration`` [s] ([m], [m/s], [m/s^2]).

    * ``direction``: ``"cw"`` goes right first (upper-left, upper-right, lower-right,
      lower-left, back); ``"ccw"`` goes down first.
    * ``ee_timing``: ``"per_side"`` = :class:`~dlcc_pin.trajectory.Polyline`, ``duration / 4``
      per side with ``ee_time_law`` on each, rest at the corners; ``"global"`` =
      :class:`~dlcc_pin.trajectory.ArcLengthPath`, one ``ee_time_law`` over the perimeter, corners
      rounded with ``ee_corner_radius`` [m] (0: sharp corners, Dirac accelerations there).
    * ``base_timing``: ``"two_legs"`` = origin -> ``base_goal`` -> origin, ``duration / 2`` each
      with ``base_time_law``, rest at the turning point; ``"four_legs"`` = via the midpoint at
      ``duration / 4`` and ``3 duration / 4``, resting there too; ``"global"`` = one law over the
      out-and-back arc length (reverses at speed: Dirac acceleration at the turning point).

    The defaults are the reachable choice of ``docs/trajectories.md``: clockwise, a cubic
    rest-to-rest law on each 3 s side, a quintic on each 6 s base leg. Along it |EE - F| stays
    in [0.228, 0.964] m, theta2 in [0.542, 2.681] rad, |theta1'| <= 2.88 rad/s,
    |theta2'| <= 1.26 rad/s, and theta1 winds once around, from 0 to 2 pi (inside the paper's
    |theta1| <= 3 pi). :func:`planar_square_variants` lists plausible alternatives. Raises
    :class:`~dlcc_pin.errors.ScenarioError` for a bad choice (the message lists the valid
    ones).
    """
    if direction not in ("cw", "ccw"):
        raise ScenarioError(f"unknown direction {direction!r}; valid: ccw, cw", field="direction")
    if ee_timing not in _EE_TIMINGS:
        raise ScenarioError(f"unknown ee_timing {ee_timing!r}; valid: {', '.join(_EE_TIMINGS)}",
                            field="ee_timing")
    if base_timing not in _BASE_TIMINGS:
        raise ScenarioError(f"unknown base_timing {base_timing!r}; valid: "
                            f"{', '.join(_BASE_TIMINGS)}", field="base_timing")
    T = float(duration)
    if not (math.isfinite(T) and T > 0):
        raise ScenarioError(f"must be > 0 [s], found {duration!r}", field="duration")
    if not (math.isfinite(side) and side > 0):
        raise ScenarioError(f"must be > 0 [m], found {side!r}", field="side")
    ee_law = time_law(ee_time_law)
    base_law = time_law(base_time_law)
    x0, y0 = (float(v) for v in start)
    if direction == "cw":
        corners = [(x0, y0), (x0 + side, y0), (x0 + side, y0 - side), (x0, y0 - side), (x0, y0)]
    else:
        corners = [(x0, y0), (x0, y0 - side), (x0 + side, y0 - side), (x0 + side, y0), (x0, y0)]
    ee: Trajectory
    if ee_timing == "per_side":
        if ee_corner_radius:
            raise ScenarioError("corner rounding applies to ee_timing='global' only",
                                field="ee_corner_radius")
        ee = Polyline(corners, [T / 4] * 4, ee_law)
    else:
        ee = ArcLengthPath(corners, T, ee_law, corner_radius=ee_corner_radius)
    origin = (0.0, 0.0)
    goal = (float(base_goal[0]), float(base_goal[1]))
    base: Trajectory
    if base_timing == "two_legs":
        base = Polyline([origin, goal, origin], [T / 2] * 2, base_law)
    elif base_timing == "four_legs":
        mid = (0.5 * goal[0], 0.5 * goal[1])
        base = Polyline([origin, mid, goal, mid, origin], [T / 4] * 4, base_law)
    else:
        base = ArcLengthPath([origin, goal, origin], T, base_law)
    return ee, base


# =============================================================================================
# Puma case
# =============================================================================================


def puma_case(E0: ArrayLike = PUMA_PAPER_E0, Ef: ArrayLike = PUMA_PAPER_EF,
              duration: float = PUMA_DURATION, base_travel: float = PUMA_BASE_TRAVEL,
              time_law: str | TimeLaw = "quintic") -> tuple[StraightLine, StraightLine]:
    """The paper's Puma motion: ``(ee, base)``.

    ``ee``: 3-D straight line from ``E0`` to ``Ef`` [m] (world = frame 0 at x_f = 0) over
    ``duration`` [s] with ``time_law``; ``base``: 1-D carriage position x_f from 0 to
    ``base_travel`` [m] with the same law (the paper's fifth-order polynomial). The paper's
    literal ``Ef`` is out of reach; check with :func:`check_spherical_reach` or use
    :func:`puma_case_reachable`.
    """
    ee = StraightLine(E0, Ef, duration, time_law)
    if ee.dim != 3:
        raise ShapeError("E0", (3,), (ee.dim,))
    if not math.isfinite(base_travel):
        raise ScenarioError(f"must be finite [m], found {base_travel!r}", field="base_travel")
    base = StraightLine((0.0,), (float(base_travel),), duration, time_law)
    return ee, base


# =============================================================================================
# The two cases as trajectory kinds (``type = "planar_square"`` / ``"puma_line"``)
# =============================================================================================


class PlanarSquareCase:
    """Trajectory kind ``planar_square``: :func:`planar_square_case` from a trajectory table
    (keys = its arguments); ``part`` picks the hand (``"ee"``) or the base path (``"base"``)."""

    kind = "planar_square"

    @classmethod
    def from_spec(cls, params: dict[str, Any], part: str = "ee") -> Trajectory:
        ee, base = planar_square_case(**params)
        return ee if part == "ee" else base


class PumaLineCase:
    """Trajectory kind ``puma_line``: :func:`puma_case` from a trajectory table (keys = its
    arguments); ``part`` picks the hand line (``"ee"``) or the carriage line (``"base"``)."""

    kind = "puma_line"

    @classmethod
    def from_spec(cls, params: dict[str, Any], part: str = "ee") -> Trajectory:
        kw = {k: tuple(v) if k in ("E0", "Ef") else v for k, v in params.items()}
        ee, base = puma_case(**kw)
        return ee if part == "ee" else base


__all__ = [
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
    "PlanarSquareCase",
    "PumaLineCase",
    "planar_square_case",
    "puma_case",
]
