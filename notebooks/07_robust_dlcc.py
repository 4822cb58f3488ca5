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
# # Robust DLCC: the payload you can sign off
#
# Every DLCC so far is for one exact model. A real UR5 differs from its URDF by a few percent in
# its link masses and inertias, its motors from unit to unit, and a grasped part is never
# centred on the tool flange. Here the controller is designed **once, on the nominal model**,
# and the plant varies over a box: +-5 % link masses and inertias, +-10 % motor stall torques
# and no-load speeds, the payload's centre of mass within +-2 cm on each axis of the tool
# frame. The command line is `dlcc robust` (`docs/robust.md`).
#
# Few random plants here (8, so that the notebook runs in well under a minute); the 1 % / 1 %
# figures (459 plants) are in `docs/results.md`, "Robust DLCC".

# %%
# %matplotlib inline
import json
from pathlib import Path

from IPython.display import display

from dlcc_pin.robust import RobustOptions, plot_histogram, robust_dlcc
from dlcc_pin.scenario import load_scenario
from dlcc_pin.uncertainty import sample_count

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())

# %% [markdown]
# ## The uncertainty box
#
# `[uncertainty]` states the intervals (a relative half-width: 0.05 is +-5 %); here it is added
# to the shipped scenario as an override. Every URDF link with mass gets its own factors: the
# UR5 on its rail has 7 links (the locked wrist links included), 3 motors and 3 offset axes,
# 23 parameters.

# %%
sc = load_scenario(ROOT / "scenarios" / "ur5_rail.toml").with_overrides(
    uncertainty={"mass": 0.05, "inertia": 0.05, "stall_torque": 0.1, "no_load_speed": 0.1,
                 "payload_offset": 0.02}
)
print("N for 1 % / 1 %:", sample_count(0.01, 0.01), "plants")
result = robust_dlcc(sc, options=RobustOptions(samples=8, adversarial_evaluations=20,
                                               progress=False), log=print)
print(result.box.size, "uncertain parameters:", ", ".join(result.box.names[:4]), "...")

# %% [markdown]
# ## Open-loop corners
#
# The inverse-dynamics torques are linear in the link parameters and the motor envelope is
# monotone in its factors, so the exact open-loop bound is smallest at a vertex of the box:
# each joint's worst vertex follows from the signs of the torque sensitivities, without
# listing the 2^23 vertices.

# %%
print(f"nominal open-loop bound {result.nominal.open_loop.mass_kg:.2f} kg")
for c in result.open_loop.joints:
    print(f"  worst vertex for {c.joint}: {c.bound_kg:.2f} kg at t = {c.time:.3f} s ({c.side})")

# %% [markdown]
# ## Closed loop: worst case found and the sampled figure
#
# The closed loop is neither affine nor monotone in the parameters: the corners that are worst
# for the open-loop bound are simulated, then an adversarial search looks for a plant whose
# run's margin is larger. That is a *worst case found*, not a guarantee. The sampled figure is
# the largest payload that all N random plants carry: with N = 459, P(a plant drawn the same
# way fails) <= 1 % with confidence 99 %; with 8 plants the same confidence only gives
# epsilon = 44 %.

# %%
wf = result.worst_found
print(f"nominal DLCC      {result.nominal.dlcc_kg:.2f} kg")
for c in result.corners:
    print(f"{c.origin:<28} {c.outcome.dlcc_kg:.2f} kg, limited by {c.outcome.constraint}")
print(f"worst found       {wf.outcome.dlcc_kg:.2f} kg ({wf.origin}; not a guarantee)")
print(f"sampled           {result.sampled_kg:.2f} kg: {result.guarantee}")

# %% [markdown]
# ## The worst plant
#
# Its parameters (factors on each link and motor, the payload offset in metres) and its
# limiting constraint: the plant a test bench should be checked against first.

# %%
worst = result.worst
print(f"{worst.origin}: DLCC {worst.outcome.dlcc_kg:.2f} kg, limited by {worst.outcome.constraint}")
print(json.dumps(worst.parameters.to_dict(), indent=1))

# %%
display(plot_histogram(result))
