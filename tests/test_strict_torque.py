"""Strict torque reading: the command never leaves the envelope, so the closed-loop DLCC cannot
exceed the exact open-loop bound (payload-aware, the loop tracks to ~1e-10 m, its command is the
feed-forward)."""

from __future__ import annotations

import math

import pytest

from dlcc_pin.scenario import build_study


def test_strict_dlcc_matches_the_open_loop_bound(planar_scenario, planar_study):
    sc = planar_scenario.with_overrides(controller="lqr", strict_torque=True, payload_aware=True)
    study = build_study(sc, motion=planar_study.motion)
    result = study.search(precision=0.5, progress=False)
    bound = result.open_loop.mass_kg
    # on the 0.5 kg grid: the largest grid payload at or below the bound (1e-6 kg slack)
    assert result.dlcc_kg == pytest.approx(math.floor(bound / 0.5 + 1e-6) * 0.5)
    assert result.limiting is not None and result.limiting.constraint == "torque"
    assert result.limiting.joint == result.open_loop.joint
    # found by root finding on the torque margin (1 + command's excess over the envelope / tau_s)
    assert result.found_by == "brent", result.fallback
    for t in result.trials:
        assert (t.margin <= 1.0) == t.feasible
