"""Shared fixtures: the paper's planar case built once per test session.

``planar_study`` is the full scenario (GHJB controller, desired motion solved); ``planar_result``
is a quick DLCC search on it (coarse precision, LQR controller) for tests that need a result
object without paying for the real search.

The disk cache of desired motions (dlcc_pin.cache) points at a temporary folder for the whole
session (inherited by the CLI subprocesses), never at the user's cache.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
ROBOTS = ROOT / "robots"

_CACHE_DIR = tempfile.mkdtemp(prefix="dlcc_pin_test_cache_")
os.environ["DLCC_PIN_CACHE_DIR"] = _CACHE_DIR
atexit.register(shutil.rmtree, _CACHE_DIR, ignore_errors=True)


@pytest.fixture(scope="session")
def planar_scenario():
    from dlcc_pin.scenario import load_scenario

    return load_scenario(SCENARIOS / "planar_square.toml")


@pytest.fixture(scope="session")
def planar_study(planar_scenario):
    from dlcc_pin.scenario import build_study

    return build_study(planar_scenario)


@pytest.fixture(scope="session")
def planar_result(planar_scenario, planar_study):
    """A DLCC result on the planar case: LQR, payload-aware, precision 2 kg (a few runs)."""
    from dlcc_pin.dlcc import find_dlcc
    from dlcc_pin.scenario import build_study

    sc = planar_scenario.with_overrides(controller="lqr", payload_aware=True)
    study = build_study(sc, motion=planar_study.motion)
    return find_dlcc(study.problem, precision=2.0, progress=False)
