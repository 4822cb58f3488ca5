"""Trajectory errors name the scenario's key, not the trajectory class's argument."""

from __future__ import annotations

import pytest

from dlcc_pin.errors import ScenarioError
from dlcc_pin.scenario import TrajectorySpec, build_trajectory


def _spec(kind: str, **params) -> TrajectorySpec:
    return TrajectorySpec(kind, params, "task.trajectory")


@pytest.mark.parametrize(
    "spec, field, words",
    [
        (_spec("straight_line", start=[0, 0, 0], end=[1, 0, 0], duration=-2.0),
         "[task.trajectory.duration]", "must be > 0"),
        (_spec("straight_line", start=[0, 0, 0], end=[1, 0], duration=2.0),
         "[task.trajectory.end]", "expected shape"),
        (_spec("arc_length", waypoints=[[0, 0], [1, 0], [1, 1]], duration=0.0),
         "[task.trajectory.duration]", "must be > 0"),
        (_spec("straight_line", start=[0, 0, 0], end=[1, 0, 0], duration="2"),
         "[task.trajectory.duration]", "must be a number"),
    ],
)
def test_error_names_the_scenario_key(spec, field, words):
    with pytest.raises(ScenarioError) as info:
        build_trajectory(spec, "x.toml")
    msg = str(info.value)
    assert msg.startswith(f"x.toml: {field} ") and words in msg
