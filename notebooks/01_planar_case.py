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
# # The paper's planar case: from URDF to DLCC
#
# A two-link arm on a differential-drive base (paper Fig. 4, Table 1) tracks a 1 m x 1 m square
# while its base point F goes from the origin to (2, 0) m and back, 12 s in all. The arm turns
# about the vertical axis, so gravity does no work: inertia and the speed-dependent motor limits
# bound the payload. The dynamic load carrying capacity (DLCC) is the largest payload the
# closed loop carries with the end effector inside the tolerance tube (paper Eq. 31-33).
#
# Every step below calls the public library `dlcc_pin`; the scenario file
# `scenarios/planar_square.toml` records every choice the paper leaves open.

# %%
# %matplotlib inline
from pathlib import Path

from IPython.display import display
from matplotlib.figure import Figure

from dlcc_pin import plots, replay
from dlcc_pin.report import summary_table
from dlcc_pin.scenario import build_study, load_scenario

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())
scenario = load_scenario(ROOT / "scenarios" / "planar_square.toml")
print(f"{scenario.name}: {scenario.description}")
print(f"robot {scenario.robot}, base {scenario.base}, end-effector frame {scenario.ee_frame!r}")

# %% [markdown]
# ## The model
#
# `build_study` loads the URDF with Pinocchio (a `JointModelPlanar` root for the base), stacks the
# task, base-path and no-slip constraints (paper Eq. 34-37), solves the desired motion and sets
# up the DLCC problem. The model is seen in the paper's coordinates
# `q = [x_f, y_f, theta0, theta1, theta2]`.

# %%
study = build_study(scenario)
print(study.robot.summary())
print("non-redundant joints (the controller acts on them):", ", ".join(study.empty.nonredundant))

# %% [markdown]
# ## The desired motion
#
# The end effector goes around the square while F goes out and back; the arm's joint motion
# follows from the constraints (redundancy resolution with the augmented Jacobian J_a).

# %%
motion = study.motion
res = motion.max_residuals()
print(
    f"{motion.duration:g} s on {len(motion.t)} samples; max cond(J_a) {res['max_condition']:.3g}; "
    f"constraint residuals {res['holonomic']:.1e} m (holonomic), "
    f"{res['nonholonomic']:.1e} m/s (no slip)"
)
fig = Figure(figsize=(10, 3.8), layout="constrained")
ax_path, ax_q = fig.subplots(1, 2)
ax_path.plot(motion.ee[:, 0], motion.ee[:, 1], label="end effector")
ax_path.plot(motion.q[:, 0], motion.q[:, 1], "-.", label="base point F")
ax_path.set_xlabel("x [m]")
ax_path.set_ylabel("y [m]")
ax_path.set_aspect("equal", adjustable="datalim")
ax_path.legend()
for i, name in enumerate(motion.coordinate_names):
    if name.startswith("joint") or name == "theta0":
        ax_q.plot(motion.t, motion.q[:, i], label=name)
ax_q.set_xlabel("time [s]")
ax_q.set_ylabel("desired angle [rad]")
ax_q.legend()
display(fig)

# %% [markdown]
# ## The DLCC search
#
# The paper searches to 0.01 kg with the GHJB controller. To keep this notebook under a minute
# when it is executed headless (CI runs it), the search here uses a precision of **0.5 kg**; the
# command `dlcc run scenarios/planar_square.toml` runs the full-precision search (about 20 s).
# As in the paper's flow (Fig. 3), the controller and its feed-forward are designed once, for the
# empty robot, before the search; the payload then grows in the plant only (the summary says so).
# `scenario.with_overrides(payload_aware=True)` redesigns it for every payload tried instead, an
# optimistic option (docs/results.md reports both).

# %%
result = study.search(precision=0.5, progress=False)
print(summary_table(result, name=scenario.name, paper_kg=scenario.paper.get("dlcc_kg")))

# %% [markdown]
# ## Figures (paper Fig. 5, 7-10, 13)

# %%
display(plots.plot_ee_paths(result, motion=study.motion))

# %%
display(plots.plot_joints(result.full_load))

# %%
display(plots.plot_torques(result.full_load))

# %%
runs = [result.no_load, result.full_load] + (
    [result.limiting_run] if result.limiting_run is not None else []
)
display(plots.plot_tracking_error(runs, ["no load", "full load", "first infeasible"][: len(runs)]))

# %%
display(plots.plot_search(result))

# %% [markdown]
# ## Replay
#
# The robots with no load (behind) and full load (front, with the payload sphere), the desired
# (green) and actual (orange) end-effector paths and the base path (blue). The page is embedded in
# the notebook, so no server is needed; press "Open Controls" -> Animations to replay or scrub.

# %%
replay.replay_iframe(study.robot, result, task=study.task, height=420)
