"""Size limits (dlcc_pin.limits) and the desired-motion integration budget: work that would
exhaust the memory or never end is refused before it starts, naming the setting."""

from __future__ import annotations

import pytest

from dlcc_pin.errors import ConstraintError, SizeLimitError
from dlcc_pin.limits import (
    MAX_MONOTONE_CHECK,
    MAX_MOTION_SAMPLES,
    MAX_RK4_STEPS,
    check_motion_size,
    check_search_size,
    check_step_count,
)


def test_counts_below_the_limits_are_returned():
    assert check_motion_size(12.0, 0.005) == 2401
    assert check_step_count(12.0, 0.0025) == 4800
    assert check_search_size(0.01, 0.0, 200.0, "bisection", 0) == 20000
    assert check_search_size(0.01, 0.0, 200.0, "scan", 0) == 20000  # the default range


@pytest.mark.parametrize(
    ("fn", "args", "field"),
    [
        (check_motion_size, (12.0, 1e-7), "motion_dt"),
        (check_motion_size, (1e9, 0.005), "motion_dt"),
        (check_motion_size, (12.0, float("nan")), "motion_dt"),
        (check_step_count, (12.0, 1e-9), "dt"),
        (check_step_count, (1e9, 0.0025), "dt"),
        (check_search_size, (1.0, 0.0, 0.5, "bisection", 0), "precision"),
        (check_search_size, (1e9, 0.0, 0.001, "bisection", 0), "precision"),
        (check_search_size, (1e-12, 0.0, 1000.0, "bisection", 0), "precision"),
        (check_search_size, (0.01, 5.0, 5.0, "bisection", 0), "m_max"),
        (check_search_size, (1e-4, 0.0, 1000.0, "scan", 0), "method"),
        (check_search_size, (0.01, 0.0, 10.0, "bisection", 10**12), "monotone_check"),
        (check_search_size, (0.01, 0.0, 10.0, "bisection", -1), "monotone_check"),
    ],
)
def test_too_much_work_is_refused_naming_the_setting(fn, args, field):
    with pytest.raises(SizeLimitError) as info:
        fn(*args)
    assert info.value.field == field and field in str(info.value)


def test_the_limits_are_where_the_docs_say():
    check_motion_size(MAX_MOTION_SAMPLES - 1.0, 1.0)
    check_step_count(float(MAX_RK4_STEPS), 1.0)
    check_search_size(0.01, 0.0, 10.0, "bisection", MAX_MONOTONE_CHECK)
    with pytest.raises(SizeLimitError):
        check_motion_size(float(MAX_MOTION_SAMPLES), 1.0)
    with pytest.raises(SizeLimitError):
        check_step_count(MAX_RK4_STEPS + 1.0, 1.0)


def test_a_desired_motion_too_fast_to_follow_is_refused_not_hung(planar_scenario):
    """An axle offset of 1e-12 m drives the heading at ~1e12 rad/s: DOP853 would shrink its
    steps without end; the budget (20 right-hand sides per sample) stops it at t ~ 1 ms."""
    from dlcc_pin.scenario import build_study

    sc = planar_scenario.with_overrides(L0=1e-12)
    with pytest.raises(ConstraintError, match="too fast to follow"):
        build_study(sc)


def test_find_dlcc_refuses_a_range_below_the_precision():
    from dlcc_pin.dlcc import find_dlcc

    with pytest.raises(SizeLimitError, match="larger than the search range"):
        find_dlcc(None, precision=1.0, m_min=0.0, m_max=0.5)  # refused before the problem is used
