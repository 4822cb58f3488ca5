# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: -all
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
# ---

# %% [markdown]
# # Bring your own robot
#
# Any URDF (or `.urdf.xacro`) loads on a planar base, a prismatic rail or a fixed base. Here: a
# UR5 from `example-robot-data` on a rail along x, with its wrist locked so that three joints
# carry a 3-D position task (Pinocchio's reduced model). Then the scenario that ships with it,
# `scenarios/ur5_rail.toml`, is checked without running a search.

# %%
import math
from pathlib import Path

from dlcc_pin.errors import UnknownNameError
from dlcc_pin.robot import example_robot_names, load_robot
from dlcc_pin.scenario import check_scenario, load_scenario

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())
names = sorted(example_robot_names())
print(f"{len(names)} example-robot-data robots, e.g.: {', '.join(names[:12])} ...")

# %% [markdown]
# ## Load the robot

# %%
robot = load_robot(
    "ur5",
    base="prismatic",
    axis="x",
    ee_frame="tool0",
    locked_joints={
        "wrist_1_joint": -math.pi / 2,
        "wrist_2_joint": -math.pi / 2,
        "wrist_3_joint": 0.0,
    },
)
print(robot.summary())

# %% [markdown]
# The paper's coordinates of this robot: the rail position `x_f` first, then the arm joints.

# %%
print(robot.coordinate_names)
print("neutral configuration:", robot.neutral())
print("tool0 at neutral [m]:", robot.frame_position(robot.neutral()).round(4))

# %% [markdown]
# A wrong frame name says which names are valid:

# %%
try:
    load_robot("ur5", base="prismatic", axis="x", ee_frame="tool")
except UnknownNameError as exc:
    print(str(exc)[:300], "...")

# %% [markdown]
# ## Check the scenario
#
# `check_scenario` (the command `dlcc check`) builds everything a search needs and stops at the
# first problem: the model, the constraints, the reach and conditioning of the desired motion,
# the motors, the open-loop bound and the controller design. `dlcc run scenarios/ur5_rail.toml`
# then finds the DLCC.

# %%
scenario = load_scenario(ROOT / "scenarios" / "ur5_rail.toml")
report = check_scenario(scenario)
print("\n".join(report.lines))
print("scenario ok" if report.ok else f"error: {report.error}")
