"""Figures of a DLCC result (dlcc_pin.plots): every figure has the axes and lines it promises, the
drawn limits are the recorded data, and save_figures writes real PNG files.

Checks compare the drawn line data with the result's own arrays exactly (same floats), except the
tracking error and tolerance, drawn in mm (factor 1e3, rtol 1e-12)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

plots = pytest.importorskip("dlcc_pin.plots")
from matplotlib.figure import Figure  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def lines(ax, gid: str):
    return [ln for ln in ax.get_lines() if ln.get_gid() == gid]


def one(ax, gid: str):
    found = lines(ax, gid)
    assert len(found) == 1, f"expected one line with gid {gid!r}, found {len(found)}"
    return found[0]


def test_core_package_does_not_load_matplotlib_or_meshcat():
    code = (
        "import sys, dlcc_pin, dlcc_pin.robot, dlcc_pin.simulate, dlcc_pin.dlcc, dlcc_pin.report, "
        "dlcc_pin.cli, dlcc_pin.replay\n"
        "bad = [m for m in ('matplotlib', 'meshcat') if m in sys.modules]\n"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_ee_paths_planar(planar_result):
    fig = plots.plot_ee_paths(planar_result)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    full, no = planar_result.full_load, planar_result.no_load
    np.testing.assert_array_equal(one(ax, "full_load").get_xydata(), full.ee[:, :2])
    np.testing.assert_array_equal(one(ax, "no_load").get_xydata(), no.ee[:, :2])
    np.testing.assert_array_equal(one(ax, "desired").get_xydata(), full.ee_des[:, :2])
    # the planar base: F = (x_f, y_f) goes from the origin to (2, 0) and back
    base = one(ax, "base").get_xydata()
    np.testing.assert_array_equal(base, full.q[:, :2])
    assert abs(base[:, 0].max() - 2.0) < 1e-6


def test_ee_paths_with_motion_draws_the_whole_desired_path(planar_result, planar_study):
    fig = plots.plot_ee_paths(planar_result, motion=planar_study.motion)
    (ax,) = fig.axes
    np.testing.assert_array_equal(one(ax, "desired").get_xydata(), planar_study.motion.ee[:, :2])
    assert len(lines(ax, "base_desired")) == 1


def _spatial(result):
    """The planar result lifted out of its plane (z = 0.3 sin t [m]): a spatial path figure."""

    def lifted(run):
        z = 0.3 * np.sin(run.t)
        ee, ee_des = run.ee.copy(), run.ee_des.copy()
        ee[:, 2] += z
        ee_des[:, 2] += z
        return dataclasses.replace(run, ee=ee, ee_des=ee_des)

    return dataclasses.replace(
        result, full_load=lifted(result.full_load), no_load=lifted(result.no_load)
    )


def test_ee_paths_spatial_has_3d_view_and_projections(planar_result):
    spatial = _spatial(planar_result)
    fig = plots.plot_ee_paths(spatial)
    assert len(fig.axes) == 4
    assert fig.axes[0].name == "3d"
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes[1:]]
    assert labels == [("x [m]", "y [m]"), ("x [m]", "z [m]"), ("y [m]", "z [m]")]
    xz = one(fig.axes[2], "full_load").get_xydata()
    np.testing.assert_array_equal(xz, spatial.full_load.ee[:, [0, 2]])


@pytest.mark.parametrize("figure", ["torques", "search", "spatial_paths"])
def test_one_pass_png_is_savefigs_bytes(planar_result, figure, tmp_path):
    """save_figures' one-pass writer (plots._write_png) gives the bytes of matplotlib's own
    fig.savefig(path, dpi=...) (constrained layout, shared and twin axes, a 3-D view)."""
    make = {
        "torques": lambda: plots.plot_torques(planar_result.full_load),
        "search": lambda: plots.plot_search(planar_result),
        "spatial_paths": lambda: plots.plot_ee_paths(_spatial(planar_result)),
    }[figure]
    theirs, ours = tmp_path / "savefig.png", tmp_path / "ours.png"
    make().savefig(theirs, dpi=110)
    plots._write_png(make(), ours, 110)
    assert ours.read_bytes().startswith(PNG_MAGIC)
    assert ours.read_bytes() == theirs.read_bytes()


def test_joints(planar_result):
    run = planar_result.full_load
    fig = plots.plot_joints(run)
    ax_q, ax_v = fig.axes
    assert ax_q.get_ylabel() == "joint position [rad]"
    assert ax_v.get_ylabel() == "joint rate [rad/s]"
    assert ax_v.get_xlabel() == "time [s]"
    for name in run.joint_names:
        i = run.coordinate_names.index(name)
        np.testing.assert_array_equal(one(ax_q, f"q:{name}").get_ydata(), run.q[:, i])
        np.testing.assert_array_equal(one(ax_v, f"v:{name}").get_ydata(), run.v[:, i])
        np.testing.assert_array_equal(one(ax_q, f"q_des:{name}").get_ydata(), run.q_des[:, i])
    # only the non-redundant joints (not the base coordinates x_f, y_f, theta0)
    assert {ln.get_gid() for ln in ax_q.get_lines()} == {
        f"{kind}:{n}" for n in run.joint_names for kind in ("q", "q_des")
    }


def test_torques_draw_the_motor_limits(planar_result):
    run = planar_result.full_load
    fig = plots.plot_torques(run)
    m = run.tau.shape[1]
    assert len(fig.axes) == m
    for i, ax in enumerate(fig.axes):
        assert ax.get_ylabel().endswith("[N m]")
        np.testing.assert_array_equal(one(ax, "tau_max").get_ydata(), run.tau_max[:, i])
        np.testing.assert_array_equal(one(ax, "tau_min").get_ydata(), run.tau_min[:, i])
        np.testing.assert_array_equal(one(ax, "tau").get_ydata(), run.tau[:, i])
        np.testing.assert_array_equal(one(ax, "tau_cmd").get_ydata(), run.tau_cmd[:, i])
        np.testing.assert_array_equal(one(ax, "tau").get_xdata(), run.t)
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_tracking_error_draws_the_tolerance(planar_result):
    runs = [planar_result.no_load, planar_result.full_load]
    fig = plots.plot_tracking_error(runs, ["no load", "full load"])
    (ax,) = fig.axes
    tol = planar_result.tracking_tolerance_m
    np.testing.assert_allclose(one(ax, "tolerance").get_ydata(), [1e3 * tol] * 2, rtol=1e-12)
    np.testing.assert_allclose(
        one(ax, "error:full load").get_ydata(),
        1e3 * planar_result.full_load.tracking_error,
        rtol=1e-12,
    )
    assert ax.get_ylabel() == "tracking error [mm]"
    # feasible runs stay under the tolerance line
    assert max(run.tracking_error.max() for run in runs) <= tol


def test_runs_that_stopped_early_are_drawn_to_their_violation(planar_result):
    lim = planar_result.limiting_run
    assert lim is not None and not lim.completed
    fig = plots.plot_torques(lim)
    marks = lines(fig.axes[0], "violation")
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(lim.violation.time)
    np.testing.assert_array_equal(one(fig.axes[0], "tau").get_xdata(), lim.t)
    fig = plots.plot_tracking_error(lim)
    point = one(fig.axes[0], "violation_point")
    assert point.get_ydata()[0] == pytest.approx(1e3 * lim.tracking_error[-1])
    assert point.get_ydata()[0] > 1e3 * lim.tolerance_m  # it stopped because it left the tube


def test_search(planar_result):
    fig = plots.plot_search(planar_result)
    ax_s, ax_e, ax_m = fig.axes
    trials = planar_result.trials
    feasible = one(ax_s, "feasible").get_xdata()
    infeasible = one(ax_s, "infeasible").get_xdata()
    assert sorted(feasible) == sorted(t.payload_kg for t in trials if t.feasible)
    assert sorted(infeasible) == sorted(t.payload_kg for t in trials if not t.feasible)
    assert one(ax_s, "dlcc").get_xdata()[0] == planar_result.dlcc_kg
    assert one(ax_s, "open_loop").get_xdata()[0] == planar_result.open_loop.mass_kg
    np.testing.assert_allclose(
        one(ax_e, "max_error").get_ydata(), [1e3 * t.max_tracking_error_m for t in trials]
    )
    np.testing.assert_array_equal(
        one(ax_m, "margin").get_ydata(), [t.min_torque_margin_Nm for t in trials]
    )
    assert ax_e.get_xlabel() == "payload [kg]"
    assert ax_m.get_ylabel() == "min torque margin [N m]"


def test_save_figures_writes_pngs(planar_result, planar_study, tmp_path):
    paths = plots.save_figures(planar_result, tmp_path, motion=planar_study.motion)
    expected = {
        "paths",
        "joints",
        "joints_no_load",
        "torques",
        "torques_no_load",
        "tracking_error",
        "search",
        "torques_limiting",
    }
    assert {p.stem for p in paths.values()} == expected
    for path in paths.values():
        assert path.parent == tmp_path
        data = path.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, path


def test_save_figures_writes_the_figures_named(planar_result, planar_study, tmp_path):
    """figure_names lists what save_figures writes; names= writes those only (the same bytes as
    the whole set), and a name it does not know is a ParameterError listing the known ones."""
    from dlcc_pin.errors import ParameterError

    names = plots.figure_names(planar_result)
    assert names[-1] == "torques_limiting" and len(names) == 8
    no_limit = dataclasses.replace(planar_result, limiting_run=None)
    assert plots.figure_names(no_limit) == names[:-1]
    paths = plots.save_figures(planar_result, tmp_path / "two", names=["search", "torques"])
    assert list(paths) == ["figure_search", "figure_torques"]
    assert sorted(p.name for p in (tmp_path / "two").iterdir()) == ["search.png", "torques.png"]
    whole = tmp_path / "whole"
    plots.save_figures(planar_result, whole, motion=planar_study.motion)  # all of them
    assert (whole / "torques.png").read_bytes() == paths["figure_torques"].read_bytes()
    with pytest.raises(ParameterError, match=r"'torques_limiting'.*figures: paths, joints"):
        plots.save_figures(no_limit, tmp_path, names=["torques_limiting"])


def test_figures_from_a_run_folder(planar_result, planar_study, tmp_path):
    """The runs read back from `dlcc run` outputs (dlcc_pin.replay.RecordedResult) plot too."""
    from dlcc_pin.replay import load_replay_dir
    from dlcc_pin.report import write_outputs

    write_outputs(
        planar_result,
        tmp_path,
        motion=planar_study.motion,
        extra={"scenario_file": planar_study.scenario.source},
    )
    _, recorded = load_replay_dir(tmp_path)
    paths = plots.save_figures(recorded, tmp_path / "figures")
    assert len(paths) == 8
    ax_s = plots.plot_search(recorded).axes[0]
    assert one(ax_s, "dlcc").get_xdata()[0] == planar_result.dlcc_kg
