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
# # The time law that carries the most
#
# The DLCC depends as much on how a path is timed as on the robot. A `spline` time law is
# given by its relative speeds `ds/dtau` at `K` equally spaced knots (monotone and rest to rest
# by construction: scipy's PCHIP of the speeds, integrated); `dlcc optimize` (here
# `dlcc_pin.optimize.optimize_time_law`) tunes the knots of the end-effector law and of the
# base-path law, first on the cheap open-loop bound, then on the closed-loop DLCC itself, and
# certifies the answer with a normal DLCC search of the scenario it writes (`docs/optimize.md`).
#
# The budgets here are tiny (3 knots per law, a handful of evaluations per stage, the LQR
# controller) so that the notebook runs in about a minute; `docs/results.md` has the full runs.

# %%
# %matplotlib inline
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, display

from dlcc_pin.optimize import OptimizeOptions, optimize_time_law, toml_text
from dlcc_pin.scenario import load_scenario
from dlcc_pin.trajectory import time_law

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())
OUT = Path(tempfile.mkdtemp(prefix="dlcc_time_law_"))

# %% [markdown]
# ## A spline law
#
# `{ name = "spline", knots = [...] }` in a scenario file; only the ratios of the knots
# matter (the law is scaled to reach `s = 1`). Against the named laws:

# %%
tau = np.linspace(0.0, 1.0, 401)
law = time_law({"name": "spline", "knots": [0.6, 1.8, 1.2]})
fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
for name in ("cubic", "quintic", "harmonic"):
    for ax, v in zip(axes, time_law(name).evaluate(tau), strict=True):
        ax.plot(tau, v, lw=0.8, label=name)
for ax, v, title in zip(axes, law.evaluate(tau), ("s", "ds/dtau", "d2s/dtau2"), strict=True):
    ax.plot(tau, v, lw=2.2, color="k", label="spline [0.6, 1.8, 1.2]")
    ax.set_title(title)
axes[0].legend(fontsize=8)
plt.show()
print("knot times", law.knot_times, "peak ds/dtau", round(law.peak_velocity(), 3))

# %% [markdown]
# ## The largest DLCC at the scenario's cycle time (planar case)
#
# The planar scenario with the LQR controller (designed once, as the scenario's GHJB), written
# to a file of its own. `zero_end_acceleration=False` lets the spline laws start and end with
# an acceleration jump, as the scenario's cubic law does; `named=True` also searches every
# named law, applied to both the hand and the base, at the same cycle time.

# %%
sc = load_scenario(ROOT / "scenarios" / "planar_square.toml").with_overrides(controller="lqr")
scenario = OUT / "planar_lqr.toml"
scenario.write_text(toml_text(sc.to_table()))
options = OptimizeOptions(knots=3, bound_evaluations=4, dlcc_evaluations=3,
                          zero_end_acceleration=False, named=True)
best = optimize_time_law(scenario, OUT / "max", options, progress=False, log=print)
for line in best.summary_lines():
    print(line)

# %%
display(Image(filename=str(best.paths["time_law.png"])))

# %% [markdown]
# The optimised scenario is a normal scenario file: `dlcc run` on it gives the certified DLCC.

# %%
print((OUT / "max" / "optimized.toml").read_text().split("[task.trajectory]")[1][:400])

# %% [markdown]
# Every finished evaluation is kept in `evaluations.jsonl`: the same command again recomputes
# nothing but the certifying searches (and a killed run resumes from what it had finished).

# %%
again = optimize_time_law(scenario, OUT / "max", OptimizeOptions(
    knots=3, bound_evaluations=4, dlcc_evaluations=3, zero_end_acceleration=False),
    progress=False)
e = again.content["evaluations"]
print(f"reused {e['reused']}, computed {e['computed']}; DLCC {again.dlcc_kg:.2f} kg")

# %% [markdown]
# ## The shortest cycle for a payload
#
# `payload_kg=M`: alternately the shortest time scale at which the laws carry `M` kg (Brent's
# method on the margin at `M`, one simulation per try) and the laws that lower that margin.
# The same laws at the next shorter scale tried must carry less than `M`.

# %%
target = round(best.content["dlcc_before_kg"] + 0.3, 2)
fast = optimize_time_law(scenario, OUT / "payload", OptimizeOptions(
    knots=2, payload_kg=target, bound_evaluations=0, dlcc_evaluations=3, rounds=2,
    cycle_rtol=1e-2), progress=False, log=print)
for line in fast.summary_lines():
    print(line)
