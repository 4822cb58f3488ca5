"""Size limits, checked before anything is allocated or simulated.

A scenario can ask for work that would exhaust the memory or never end: a 1e9 s motion, a 1e-9 s
step, a million monotonicity checks. The counts are estimated from the settings first and refused
past these limits, with the setting that drives them and its largest usable value:

============================  ==========================================================
quantity                      limit
============================  ==========================================================
desired-motion samples        ``MAX_MOTION_SAMPLES`` = duration / motion_dt + 1
RK4 steps per simulation      ``MAX_RK4_STEPS`` = duration / dt (``dt_max`` for "auto")
payload grid points           ``MAX_GRID_POINTS`` = (m_max - m_min) / precision
payloads a scan may try       ``MAX_SCAN_POINTS`` (a scan runs one per grid point)
``monotone_check``            ``MAX_MONOTONE_CHECK`` extra simulations
============================  ==========================================================

A search range smaller than the precision has no payload to find above ``m_min`` and is refused
too (it would report the smallest payload as the DLCC).
"""

from __future__ import annotations

import math

from .errors import SizeLimitError

MAX_MOTION_SAMPLES = 2_000_000
MAX_RK4_STEPS = 2_000_000
MAX_GRID_POINTS = 10**9
MAX_SCAN_POINTS = 1_000_000
MAX_MONOTONE_CHECK = 1_000


def _count(a: float, b: float) -> float:
    return math.inf if not (b > 0.0) else a / b


def check_motion_size(duration: float, motion_dt: float, *, field: str = "motion_dt") -> int:
    """Number of desired-motion samples (``duration`` / ``motion_dt`` + 1, both [s]); refused
    past :data:`MAX_MOTION_SAMPLES`."""
    n = _count(duration, motion_dt) + 1.0
    if not n <= MAX_MOTION_SAMPLES:
        raise SizeLimitError(
            f"{field} {motion_dt:g} s over a {duration:g} s motion is {n:.3g} samples; the limit "
            f"is {MAX_MOTION_SAMPLES:,} ({field} >= {duration / (MAX_MOTION_SAMPLES - 1):.3g} s "
            "for this duration)",
            field,
            n,
            MAX_MOTION_SAMPLES,
        )
    return math.ceil(n)


def check_step_count(duration: float, dt: float, *, field: str = "dt") -> int:
    """Number of RK4 steps of one simulation (``duration`` / ``dt``, both [s]); refused past
    :data:`MAX_RK4_STEPS`."""
    n = _count(duration, dt)
    if not n <= MAX_RK4_STEPS:
        raise SizeLimitError(
            f"{field} {dt:g} s over a {duration:g} s motion is {n:.3g} RK4 steps per simulation; "
            f"the limit is {MAX_RK4_STEPS:,} ({field} >= {duration / MAX_RK4_STEPS:.3g} s for "
            "this duration)",
            field,
            n,
            MAX_RK4_STEPS,
        )
    return math.ceil(n)


def check_search_size(
    precision: float, m_min: float, m_max: float, method: str, monotone_check: int
) -> int:
    """Grid points of the payload search (``(m_max - m_min) / precision``, all [kg]); refuses a
    range smaller than the precision, a scan of more than :data:`MAX_SCAN_POINTS` points, more
    than :data:`MAX_MONOTONE_CHECK` extra checks. Returns the number of grid steps."""
    if not m_max > m_min:
        raise SizeLimitError(
            f"the search range is empty: m_max {m_max:g} kg must be above m_min {m_min:g} kg",
            "m_max",
            0,
            0,
        )
    if not precision <= m_max - m_min:
        raise SizeLimitError(
            f"precision {precision:g} kg is larger than the search range m_max - m_min = "
            f"{m_max - m_min:g} kg: no payload above m_min would be tried; the precision must be "
            f"<= {m_max - m_min:g} kg",
            "precision",
            0,
            0,
        )
    steps = (m_max - m_min) / precision
    if not steps <= MAX_GRID_POINTS:
        raise SizeLimitError(
            f"precision {precision:g} kg over m_max - m_min = {m_max - m_min:g} kg is {steps:.3g} "
            f"grid points; the limit is {MAX_GRID_POINTS:.0e}",
            "precision",
            steps,
            MAX_GRID_POINTS,
        )
    if method == "scan" and steps + 1 > MAX_SCAN_POINTS:
        raise SizeLimitError(
            f"a scan over {steps + 1:.3g} payloads (m_max - m_min = {m_max - m_min:g} kg in "
            f"steps of {precision:g} kg) may need as many simulations; the limit is "
            f"{MAX_SCAN_POINTS:,}: use method = \"bisection\", a larger precision or a smaller "
            "m_max",
            "method",
            steps + 1,
            MAX_SCAN_POINTS,
        )
    if not 0 <= monotone_check <= MAX_MONOTONE_CHECK:
        raise SizeLimitError(
            f"monotone_check {monotone_check} must be in [0, {MAX_MONOTONE_CHECK}] (each is one "
            "more simulation)",
            "monotone_check",
            monotone_check,
            MAX_MONOTONE_CHECK,
        )
    return math.floor(steps + 1e-9)


__all__ = [
    "MAX_GRID_POINTS",
    "MAX_MONOTONE_CHECK",
    "MAX_MOTION_SAMPLES",
    "MAX_RK4_STEPS",
    "MAX_SCAN_POINTS",
    "check_motion_size",
    "check_search_size",
    "check_step_count",
]
