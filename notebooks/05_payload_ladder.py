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
# # The payload ladder: from the static figure to the closed loop
#
# A datasheet payload, MoveIt's `getMaxPayload` or Robotics Toolbox's `paycap` give a *static*
# figure: gravity only, the arm at rest. The DLCC is the payload the robot carries along a
# motion, with a controller, within its motors and its tracking tolerance. Between the two
# there is a ladder, and `dlcc compare` (`dlcc_pin.compare`) climbs it for one scenario:
#
# | rung | what it is |
# | --- | --- |
# | static bound | gravity only, at rest, at every sample of the path |
# | hold bound | what the motors hold at rest at the start and end poses (no DLCC is above it) |
# | open-loop bound | the exact path's torques within the motor lines (Eq. 32), no controller |
# | designed once (paper) | the feedback designed for the empty robot, no integral action |
# | integral action | the same, with the integral of the joint errors (3m states), designed once |
# | identified payload | integral action, and a feed-forward with the payload identified at rest |
# | payload-aware | the controller redesigned for every payload, knowing its exact mass |
#
# The figure to quote is the largest of the *realistic* rungs (integral action, identified
# payload), never above the hold bound (`docs/compare.md`).

# %%
# %matplotlib inline
import json
import tempfile
from pathlib import Path

from IPython.display import Markdown, display

from dlcc_pin.compare import plan_ladder, plot_ladder, run_ladder

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())
OUT = Path(tempfile.mkdtemp(prefix="dlcc_ladder_"))

# %% [markdown]
# ## A UR5 on its rail
#
# `scenarios/ur5_rail.toml`: a UR5 from example-robot-data on a linear rail, wrist locked, a
# 2 s straight line with a 5 mm tolerance, GHJB designed once. The ladder runs its four
# closed-loop searches in this process here (`dlcc compare --workers N` spreads them over
# Dask workers; a rerun reuses every finished search).

# %%
plan = plan_ladder(ROOT / "scenarios" / "ur5_rail.toml")
ladder = run_ladder(plan, OUT / "ur5_rail", progress=False)
display(Markdown(ladder.paths["md"].read_text()))

# %% [markdown]
# The chart: the bounds grey, the quoted rung green, payload-aware orange, the limiting
# constraint beside each bar.

# %%
plot_ladder(ladder)

# %% [markdown]
# What the rungs say. Designed once without integral action, the UR5 carries almost nothing: a
# proportional-derivative feedback meets an unknown weight only with a static error
# (weight / stiffness), and the 5 mm tube is gone before the motion starts. The integral of the
# joint errors removes that error; designed once, for the empty robot, like the paper's
# controller, it carries almost what the payload-aware design carries, which assumes the
# controller knows the mass. Both are close to the hold bound: the shoulder cannot hold much
# more at rest at the end pose.
#
# The same numbers are in `ladder.json`, for scripts:

# %%
data = json.loads(ladder.paths["json"].read_text())
for row in data["rows"]:
    print(f"{row['rung']:<24} {row['dlcc_kg']}")
print(data["quote"]["line"])
