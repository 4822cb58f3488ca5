# ruff: noqa: E501  (the TOML text below keeps one entry a line, as a user writes it)
"""Scenario texts written by hand as a user would, shared by several test files."""

from __future__ import annotations

from collections.abc import Sequence

#: The Kinova arm (example-robot-data) on a fixed base, all six joints on a 6-D pose task (a 3 s
#: line while the hand turns by ``turn``), an LQR, 5 mm tolerance on a 50 ms motion grid;
#: ``.format(j3=..., start=..., end=..., turn=...)``.
KINOVA = """
[robot]
urdf = "kinova"
base = "fixed"
ee_frame = "j2s6s200_end_effector"
initial_configuration = {{ j2s6s200_joint_1 = 0.0, j2s6s200_joint_2 = 2.9, j2s6s200_joint_3 = {j3}, j2s6s200_joint_4 = 4.2, j2s6s200_joint_5 = 1.4, j2s6s200_joint_6 = 0.0 }}
[task]
axes = ["pose"]
[task.trajectory]
type = "straight_line"
start = {start}
end = {end}
duration = 3.0
[task.orientation]
start = "initial"
turn = {turn}
[controller]
type = "lqr"
[dlcc]
tolerance = 0.005
motion_dt = 0.05
"""

_KINOVA_WRISTS = """
[robot]
urdf = "kinova"
base = "fixed"
ee_frame = "j2s6s200_end_effector"
free_joints = ["j2s6s200_joint_4", "j2s6s200_joint_5", "j2s6s200_joint_6"]
initial_configuration = {{ j2s6s200_joint_1 = 0.0, j2s6s200_joint_2 = 2.9, j2s6s200_joint_3 = 1.3, j2s6s200_joint_4 = 4.2, j2s6s200_joint_5 = 1.4, j2s6s200_joint_6 = 0.0 }}
[task]
axes = ["rx", "ry", "rz"]
[task.orientation]
start = "initial"
turn = {turn}
duration = {duration}
[controller]
type = "lqr"
{controller}[dlcc]
tolerance = 0.005
motion_dt = 0.05
{dlcc}"""


def kinova_wrists_text(
    *,
    duration: float,
    turn: Sequence[float] = (0.2, 0.0, 0.3),
    R: float | None = None,
    dlcc: str = "",
) -> str:
    """The Kinova arm (example-robot-data) on a fixed base, only its three wrist joints free, on
    an orientation-only task: the hand turns by ``turn`` [rad] (roll, pitch, yaw about its own
    axes) in ``duration`` [s], an LQR (``R`` when given), 5 mm tolerance on a 50 ms motion grid;
    ``dlcc`` adds lines to the [dlcc] table. The defaults are acceptance's case
    (tests/test_user_robots.py) but for its 2 s duration."""
    return _KINOVA_WRISTS.format(
        turn=list(map(float, turn)),
        duration=float(duration),
        controller="" if R is None else f"R = {R}\n",
        dlcc=dlcc,
    )
