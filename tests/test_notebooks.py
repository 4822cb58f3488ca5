"""The notebooks: each .ipynb matches its jupytext percent script (.py) and carries no outputs, and
each executes headless (nbclient + ipykernel) in under 3 minutes with the outputs it promises.

The kernel is the interpreter running the tests, through a kernelspec written to a temporary
folder put first on JUPYTER_PATH for this module only: no global Jupyter state is touched.
After editing a notebook's .py, regenerate its .ipynb with
``jupytext --set-formats ipynb,py:percent notebooks/NAME.py`` (or ``jupytext --sync``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.notebook

nbformat = pytest.importorskip("nbformat")
jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = (
    "01_planar_case",
    "02_puma_case",
    "03_bring_your_own_robot",
    "04_dlcc_maps",
    "05_payload_ladder",
    "06_time_law",
    "07_robust_dlcc",
)
BUDGET_S = 180.0
KERNEL = "dlcc-pin-tests"


def cells(nb) -> list[tuple[str, str]]:
    return [(c.cell_type, c.source.strip()) for c in nb.cells]


def texts(nb) -> str:
    """All text a notebook printed or returned (stream and text/plain outputs)."""
    out = []
    for c in nb.cells:
        for o in c.get("outputs", []):
            if o.get("output_type") == "stream":
                out.append(o.get("text", ""))
            elif "data" in o:
                out.append(o["data"].get("text/plain", ""))
    return "\n".join(out)


def mimetypes(nb) -> set[str]:
    return {m for c in nb.cells for o in c.get("outputs", []) for m in o.get("data", {})}


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "dlcc_pin tests", "language": "python"})
    )
    mp = pytest.MonkeyPatch()
    old = os.environ.get("JUPYTER_PATH")
    mp.setenv("JUPYTER_PATH", str(root) + (os.pathsep + old if old else ""))
    mp.setenv("PYDEVD_DISABLE_FILE_VALIDATION", "1")  # quiet debugpy in the kernel
    yield KERNEL
    mp.undo()


@pytest.mark.parametrize("name", NAMES)
def test_ipynb_matches_its_script_and_has_no_outputs(name):
    script = jupytext.read(NOTEBOOKS / f"{name}.py")
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    assert cells(nb) == cells(script), (
        f"notebooks/{name}.ipynb is out of sync with its .py: "
        f"run jupytext --set-formats ipynb,py:percent notebooks/{name}.py"
    )
    for c in nb.cells:
        if c.cell_type == "code":
            assert c.outputs == [] and c.execution_count is None, f"{name}.ipynb keeps outputs"


def execute(name: str, kernel: str):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name=kernel,
        timeout=BUDGET_S,  # per cell [s]
        startup_timeout=60,
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    start = time.monotonic()
    client.execute()
    elapsed = time.monotonic() - start
    assert elapsed < BUDGET_S, f"{name} took {elapsed:.0f} s (budget {BUDGET_S:.0f} s)"
    return nb


def test_planar_notebook(kernel_name):
    nb = execute("01_planar_case", kernel_name)
    text = texts(nb)
    assert "DLCC" in text and "n_s = 5" in text
    assert {"image/png", "text/html"} <= mimetypes(nb)
    html = [
        o["data"]["text/html"]
        for c in nb.cells
        for o in c.get("outputs", [])
        if "text/html" in o.get("data", {})
    ]
    assert any("<iframe srcdoc=" in h and "MeshCat.Viewer" in h for h in html)


def test_puma_notebook(kernel_name):
    nb = execute("02_puma_case", kernel_name)
    text = texts(nb)
    assert "out of reach" in text  # the literal scenario is refused with the reach
    assert "puma_track" in text and "DLCC" in text
    assert "image/png" in mimetypes(nb)


def test_bring_your_own_robot_notebook(kernel_name):
    nb = execute("03_bring_your_own_robot", kernel_name)
    text = texts(nb)
    assert "x_f" in text and "shoulder_pan_joint" in text
    assert "scenario ok" in text
    assert "valid frame names" in text


def test_maps_notebook(kernel_name):
    nb = execute("04_dlcc_maps", kernel_name)
    text = texts(nb)
    assert "3 points on Dask LocalCluster of 2 worker process(es)" in text
    assert "reused 3, computed 0" in text
    assert "limited by" in text and "task.offset[0]=-0.1" in text
    assert "sweep.png" in text
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 2  # the curve, the heatmap


def test_payload_ladder_notebook(kernel_name):
    nb = execute("05_payload_ladder", kernel_name)
    text = texts(nb)
    for rung in ("static bound", "hold bound", "open-loop bound", "designed once (paper)",
                 "integral action", "identified payload", "payload-aware"):
        assert rung in text
    assert "quote " in text and "kg" in text
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 1  # the ladder's chart


def test_time_law_notebook(kernel_name):
    start = time.monotonic()
    nb = execute("06_time_law", kernel_name)
    assert time.monotonic() - start < 90.0
    text = texts(nb)
    assert "knot times" in text and "named law cubic" in text
    assert "with the optimised ones (certified" in text and "the optimum is local" in text
    assert "computed 0" in text
    assert "[task.trajectory.ee_time_law]" in text and 'name = "spline"' in text
    assert "the optimised laws carry it at" in text or "do NOT carry it" in text
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 2  # the laws, the figure


def test_robust_dlcc_notebook(kernel_name):
    start = time.monotonic()
    nb = execute("07_robust_dlcc", kernel_name)
    assert time.monotonic() - start < 90.0
    text = texts(nb)
    assert "N for 1 % / 1 %: 459 plants" in text and "23 uncertain parameters" in text
    assert "worst vertex for shoulder_lift_joint" in text
    assert "worst found" in text and "not a guarantee" in text
    assert "sampled" in text and "P(a plant drawn the same way fails) <=" in text
    assert "mass_factor" in text and "payload_offset_m" in text
    outputs = [o for c in nb.cells for o in c.get("outputs", [])]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 1  # the histogram
