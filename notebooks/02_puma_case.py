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
# # The paper's Puma case: a three-joint arm on a linear track
#
# The load moves from E0 = (0.5, 0, -0.1) m to Ef = (0, 1.2, 1.04) m in 2.4 s while the carriage
# follows a quintic over 0.347 m (paper Fig. 11-22, Table 2). Taken literally, the data do not
# work: Ef is 1.40 m from the shoulder and the arm reaches 1.0 m. The library refuses the literal
# scenario with a message that says where and by how much; `scenarios/puma_track.toml` is the
# documented reachable variant (its header lists every change).

# %%
# %matplotlib inline
from pathlib import Path

from IPython.display import display

from dlcc_pin import plots, replay
from dlcc_pin.errors import DlccError
from dlcc_pin.report import summary_table
from dlcc_pin.scenario import build_study, check_scenario, load_scenario

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())

# %% [markdown]
# ## The literal scenario is refused

# %%
literal = load_scenario(ROOT / "scenarios" / "puma_track_paper.toml")
try:
    build_study(literal)
except DlccError as exc:
    print(f"{type(exc).__name__}: {exc}")
else:
    raise AssertionError("the literal Puma scenario should be refused (target out of reach)")

# %% [markdown]
# `dlcc check` gives the same verdict, line by line:

# %%
report = check_scenario(literal)
print("\n".join(report.lines))
print("error:", report.error)

# %% [markdown]
# ## The reachable variant

# %%
scenario = load_scenario(ROOT / "scenarios" / "puma_track.toml")
print(f"{scenario.name}: {scenario.description}")
study = build_study(scenario)
print(study.robot.summary())

# %%
result = study.search(progress=False)
print(summary_table(result, name=scenario.name, paper_kg=scenario.paper.get("dlcc_kg")))

# %% [markdown]
# The paper's 12.03 kg cannot be expected here: with its stall torques even the unloaded arm
# cannot hold still at E0, so the variant scales them (see the scenario header).
#
# ## Figures (paper Fig. 12-22)

# %%
display(plots.plot_ee_paths(result, motion=study.motion))

# %%
display(plots.plot_tracking_error([result.no_load, result.full_load], ["no load", "full load"]))

# %%
display(plots.plot_torques(result.full_load))

# %%
display(plots.plot_joints(result.full_load))

# %% [markdown]
# ## Replay (embedded page, no server)

# %%
replay.replay_iframe(study.robot, result, task=study.task, height=420)
