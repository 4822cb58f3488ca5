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
# # DLCC maps: payload against cycle time, payload across the workspace
#
# One DLCC is one search. The questions that follow it are maps: *how much can it carry if the
# cycle is 20 % faster?*, *where should the task sit relative to the base path?* Each point of
# a map is a full DLCC search, so `dlcc_pin.maps` runs the points on Dask worker processes
# (`dlcc_pin.dask_backend.DaskEngine`: a local cluster here, an existing cluster by its
# scheduler address elsewhere) and keeps every finished point in `sweep.jsonl`, so that an
# interrupted map resumes and a rerun redoes nothing. The command line is `dlcc sweep`
# (`docs/maps.md`).
#
# The grids here are small and the searches coarse (an LQR controller, payload steps of a few
# kg) so that the notebook runs in well under a minute; `docs/results.md` has the full maps.

# %%
# %matplotlib inline
import tempfile
from pathlib import Path

from IPython.display import display

from dlcc_pin.dask_backend import DaskEngine
from dlcc_pin.maps import plan_map, run_map
from dlcc_pin.plots import plot_map

ROOT = next(p for p in (Path.cwd(), *Path.cwd().parents) if (p / "scenarios").is_dir())
OUT = Path(tempfile.mkdtemp(prefix="dlcc_maps_"))
print("map folders under", OUT)

# %% [markdown]
# ## Payload against cycle time (planar case)
#
# `[task] time_scale = s` plays the task trajectory and the base path `s` times slower
# (velocities divided by `s`, accelerations by `s^2`): below 1 a faster cycle. A map is a
# scenario plus `--set`-style axes; `START:STOP:N` gives `N` evenly spaced values.

# %%
cycle = plan_map(
    ROOT / "scenarios" / "planar_square.toml",
    ["controller=lqr", "precision=5.0", "m_max=60.0", "time_scale=0.8:1.2:3"],
)
print([p.name for p in cycle.points])
result = run_map(cycle, OUT / "cycle", DaskEngine(workers=2), progress=False, log=print)
print(f"{result.computed} points on {result.engine} in {result.wall_s:.1f} s")
for row in result.rows:
    cycle_s = 12.0 * row.overrides["time_scale"]
    print(
        f"cycle {cycle_s:4.1f} s: DLCC {row.dlcc_kg:5.1f} kg, open-loop bound "
        f"{row.open_loop_bound_kg:5.2f} kg, limited by {row.limiting_joint}"
    )

# %%
display(plot_map(result.rows, cycle.axes))

# %% [markdown]
# The same map again reuses every point from `sweep.jsonl` (matched by a hash of the scenario
# text, the point's overrides and the package version): no cluster is started.

# %%
again = run_map(cycle, OUT / "cycle", DaskEngine(workers=2), progress=False, log=print)
print(f"reused {again.reused}, computed {again.computed}, in {again.wall_s:.2f} s")

# %% [markdown]
# ## Placement map (UR5 on a rail, example-robot-data)
#
# `[task] offset` moves the task trajectory in the world while the rail keeps its own path:
# where should the task sit relative to the base? `FIELD[i]` varies one component of a vector,
# here x and z of the offset [m]. The heatmap marks each point's limiting joint.

# %%
placement = plan_map(
    ROOT / "scenarios" / "ur5_rail.toml",
    ["controller=lqr", "precision=2.0", "task.offset[0]=-0.1:0.1:2", "task.offset[2]=-0.1:0.1:2"],
)
grid = run_map(placement, OUT / "placement", DaskEngine(workers=2), progress=False)
for row in grid.rows:
    print(f"{row.name}: DLCC {row.dlcc_kg:.0f} kg, limited by {row.limiting_joint}")
display(plot_map(grid.rows, placement.axes))

# %% [markdown]
# Each map folder also holds `sweep.json`, `sweep.md`, `sweep.csv` and `sweep.png`, written
# whole at the end.

# %%
print(sorted(p.name for p in (OUT / "placement").iterdir()))
print((OUT / "placement" / "sweep.md").read_text())
