"""Circle/arc trajectory (dlcc_pin.trajectory.Arc): geometry from its definition, analytic
velocity/acceleration against central finite differences of the positions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dlcc_pin.errors import ScenarioError, ShapeError
from dlcc_pin.trajectory import Arc


@pytest.mark.parametrize(
    "arc",
    [
        Arc((0.5, 0.2, 0.3), 0.15, 2.0, sweep=1.5, start_angle=0.4, normal=(0.2, -0.3, 1.0)),
        Arc((0.0, 0.0, 1.0), 0.2, 3.0, axes=((0, 1, 0), (0.3, 0.2, 1.0)), law="cycloidal"),
        Arc((1.0, -1.0), 0.5, 1.5, sweep=-math.pi, start_angle=1.0, law="septic"),
    ],
)
def test_arc_derivatives_match_finite_differences(arc: Arc) -> None:
    t = np.linspace(0.05, arc.duration - 0.05, 17)
    h = 1e-5
    p, v, a = arc.evaluate(t)
    pp, vp, _ = arc.evaluate(t + h)
    pm, vm, _ = arc.evaluate(t - h)
    np.testing.assert_allclose(v, (pp - pm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-7)
    # every point lies on the circle: distance r from the centre, in the plane
    d = p - np.asarray(arc.centre)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), arc.radius, atol=1e-12)
    if arc.dim == 3:
        normal = np.cross(arc._u, arc._w)
        np.testing.assert_allclose(d @ normal, 0.0, atol=1e-12)


def test_arc_ends_and_plane_conventions() -> None:
    arc = Arc((0.0, 0.0, 0.5), 0.1, 1.0, sweep=math.pi / 2, normal=(0, 0, 1))
    np.testing.assert_allclose(arc.start, (0.1, 0.0, 0.5), atol=1e-15)  # u = world x
    np.testing.assert_allclose(arc.end, (0.0, 0.1, 0.5), atol=1e-15)  # w = z x u = world y
    assert arc.length == pytest.approx(0.1 * math.pi / 2)
    assert arc.max_velocity_jump() < 1e-6  # quintic: starts and ends at rest
    full = Arc((0.0, 0.0), 1.0, 2.0)  # whole circle by default
    np.testing.assert_allclose(full.start, full.end, atol=1e-12)


def test_arc_validation_names_the_parameter() -> None:
    with pytest.raises(ScenarioError, match="radius"):
        Arc((0, 0, 0), -1.0, 1.0, normal=(0, 0, 1))
    with pytest.raises(ScenarioError, match="normal or axes"):
        Arc((0, 0, 0), 1.0, 1.0)
    with pytest.raises(ScenarioError, match="parallel"):
        Arc((0, 0, 0), 1.0, 1.0, axes=((1, 0, 0), (2, 0, 0)))
    with pytest.raises(ScenarioError, match="sweep"):
        Arc((0, 0), 1.0, 1.0, sweep=0.0)
    with pytest.raises(ShapeError):
        Arc((0, 0, 0, 0), 1.0, 1.0)
