"""``dlcc optimize``: the optimised law against the named ones, the payload question, the
written scenario, resuming, bad input.

The case is the paper's planar scenario with the LQR controller (designed once, as the
scenario's GHJB: the same search, a cheaper design), 2 knots per law and small budgets, so that
the whole file runs in well under a minute. The references are independent of the optimiser:
normal DLCC searches of the named laws and of the written scenario read back from its file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dlcc_pin.cli import main
from dlcc_pin.errors import ScenarioError
from dlcc_pin.optimize import (
    STORE_NAME,
    OptimizeOptions,
    law_slots,
    laws_from_vector,
    optimize_time_law,
    toml_text,
    vector_from_laws,
)
from dlcc_pin.scenario import build_study, load_scenario, tomllib
from dlcc_pin.trajectory import SplineLaw

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "scenarios" / "planar_square.toml"
UR5 = ROOT / "scenarios" / "ur5_rail.toml"


@pytest.fixture(scope="module")
def fast_planar(tmp_path_factory) -> Path:
    """The planar scenario with the LQR controller, written out whole by ``toml_text``."""
    sc = load_scenario(PLANAR).with_overrides(controller="lqr")
    path = tmp_path_factory.mktemp("scenario") / "planar_lqr.toml"
    path.write_text(toml_text(sc.to_table()), encoding="utf-8")
    return path


#: 3 knots, the acceleration free at the ends (the cubic law's jump: 2 zero-end knots cannot
#: match the cubic here), budgets that only start the optimisers
SMALL = {"knots": 3, "bound_evaluations": 4, "dlcc_evaluations": 3,
         "zero_end_acceleration": False}


@pytest.fixture(scope="module")
def maximised(fast_planar, tmp_path_factory):
    out = tmp_path_factory.mktemp("opt") / "max"
    res = optimize_time_law(fast_planar, out, OptimizeOptions(**SMALL, named=True),
                            progress=False)
    return out, res


def test_optimised_law_beats_every_named_law_at_the_same_cycle(maximised):
    out, res = maximised
    c = json.loads((out / "result.json").read_text())
    named = [r["dlcc_kg"] for r in c["named_laws"] if r["dlcc_kg"] is not None]
    assert named, c["named_laws"]
    assert c["dlcc_after_kg"] >= max(named)
    assert c["dlcc_after_kg"] >= c["dlcc_before_kg"]
    assert c["cycle_time_after_s"] == c["cycle_time_before_s"] == pytest.approx(12.0)
    for key in ("open_loop_bound_before_kg", "open_loop_bound_after_kg", "searches",
                "simulations", "stages", "optimum", "evaluations"):
        assert key in c
    assert "local" in c["optimum"]
    assert c["stages"][0]["stage"] == 1 and c["stages"][1]["stage"] == 2
    assert [law["after"]["name"] for law in c["laws"]] == ["spline", "spline"]
    assert sorted(p.name for p in res.paths.values()) == ["optimized.toml", "result.json",
                                                          "time_law.png"]
    assert (out / STORE_NAME).is_file()


def test_written_scenario_reproduces_the_dlcc_to_the_last_digit(maximised, fast_planar):
    out, res = maximised
    sc = load_scenario(out / "optimized.toml")
    again = build_study(sc).search(progress=False)
    assert again.dlcc_kg == res.content["dlcc_after_kg"]
    assert again.next_infeasible_kg == res.content["certified"]["next_infeasible_kg"]
    # the knots read back are the optimiser's floats, bit for bit
    law = sc.task_trajectory.params["ee_time_law"]
    assert tuple(law["knots"]) == res.laws[0].knots
    # the planar square's two tables carry the same laws
    assert sc.base_path.params["ee_time_law"] == law


def test_rerun_reuses_every_evaluation(maximised, fast_planar):
    out, res = maximised
    again = optimize_time_law(fast_planar, out, OptimizeOptions(**SMALL), progress=False)
    e = again.content["evaluations"]
    assert e["computed"] == 0 and e["reused"] == e["total"] == res.content["evaluations"]["total"]
    assert again.laws == res.laws and again.dlcc_kg == res.dlcc_kg


def test_a_killed_run_resumes_from_its_finished_evaluations(maximised, fast_planar, tmp_path):
    out, res = maximised
    lines = [line for line in (out / STORE_NAME).read_bytes().split(b"\n") if line]
    kept = lines[:-3]  # the last three evaluations lost, and a torn line after the others
    part = tmp_path / "part"
    part.mkdir()
    (part / STORE_NAME).write_bytes(b"\n".join(kept) + b"\n" + b'{"key": "torn')
    again = optimize_time_law(fast_planar, part, OptimizeOptions(**SMALL), progress=False)
    e = again.content["evaluations"]
    assert e["reused"] == len(kept) and e["computed"] == 3 == e["total"] - len(kept)
    assert again.laws == res.laws  # the same path through the same evaluations
    assert all(line.startswith(b"{") and line.endswith(b"}")
               for line in (part / STORE_NAME).read_bytes().split(b"\n") if line)


def test_shortest_cycle_for_a_payload(fast_planar, tmp_path):
    sc = load_scenario(fast_planar)
    own = build_study(sc).search(progress=False).dlcc_kg
    m = round(own + 0.3, 2)  # more than the scenario's laws carry in 12 s
    res = optimize_time_law(
        fast_planar, tmp_path / "pay",
        OptimizeOptions(knots=2, payload_kg=m, bound_evaluations=0, dlcc_evaluations=2,
                        rounds=2, cycle_rtol=1e-2),
        progress=False)
    c = res.content
    assert c["question"] == "payload" and c["carries_payload"]
    assert res.dlcc_kg >= m
    shorter = c["shorter_cycle_same_laws"]
    assert shorter["cycle_time_s"] < c["cycle_time_after_s"] <= shorter["cycle_time_s"] * 1.01
    assert shorter["dlcc_kg"] is None or shorter["dlcc_kg"] < m
    # the written scenario stretches the task and the base path by its time scale
    written = load_scenario(tmp_path / "pay" / "optimized.toml")
    assert written.time_scale == c["time_scale_after"]
    assert build_study(written).search(progress=False).dlcc_kg == res.dlcc_kg


def test_law_slots_of_the_shipped_scenarios():
    planar = law_slots(tomllib.loads(PLANAR.read_text()))
    assert [(s.part, s.table, s.key, s.original) for s in planar] == [
        ("ee", ("task", "trajectory"), "ee_time_law", "cubic"),
        ("base", ("redundancy", "base_path"), "base_time_law", "quintic"),
    ]
    assert planar[0].mirrors == (("redundancy", "base_path"),)
    ur5 = law_slots(tomllib.loads(UR5.read_text()))
    assert [(s.key, s.original, s.mirrors) for s in ur5] == [
        ("time_law", "quintic", ()), ("time_law", "quintic", ())]


def test_vector_and_laws_round_trip():
    y = np.array([0.4, -1.2, 2.0])
    laws = laws_from_vector(y, 1, 4)
    np.testing.assert_allclose(vector_from_laws(laws), y, atol=1e-12)
    law = laws[0]
    # the knots written are ds/dtau itself: the law built from them has area 1
    assert isinstance(law, SplineLaw)
    np.testing.assert_allclose(law.evaluate(np.array(law.knot_times))[1], law.knots, rtol=1e-12)


def test_toml_text_reads_back_equal():
    data = tomllib.loads(PLANAR.read_text())
    data["task"]["trajectory"]["ee_time_law"] = {"name": "spline", "knots": [0.1 + 0.2, 1 / 3]}
    data["dlcc"]["m_max"] = math.inf
    data["scenario"]["description"] = 'a "quoted" name\twith a tab, é'
    back = tomllib.loads(toml_text(data))
    assert back == data
    assert back["task"]["trajectory"]["ee_time_law"]["knots"] == [0.1 + 0.2, 1 / 3]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--payload", "0"], "[--payload] must be a payload > 0 kg"),
        (["--payload", "-2"], "[--payload] must be a payload > 0 kg"),
        (["--payload", "nan"], "[--payload] must be a payload > 0 kg"),
        (["--knots", "0"], "[--knots] must be an integer from 1 to 64"),
        (["--workers", "-1"], "[--workers] must be an integer >= 0"),
    ],
)
def test_bad_options_are_one_line(tmp_path, capsys, argv, words):
    assert main(["optimize", str(PLANAR), *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0]
    assert not (tmp_path / "o").exists()


def test_unknown_scenario_is_one_line(tmp_path, capsys):
    assert main(["optimize", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "scenario file not found" in err[0]


def test_payload_above_the_hold_bound_is_refused(tmp_path, capsys):
    assert main(["optimize", str(UR5), "--payload", "50", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: [--payload] 50 kg is above the hold bound")


def test_trajectory_kind_without_a_known_time_law(tmp_path):
    data = tomllib.loads(PLANAR.read_text())
    with pytest.raises(ScenarioError):
        law_slots({**data, "task": {**data["task"], "trajectory": {"type": "no_such_kind"}}})


def test_help_lists_optimize(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "optimize" in capsys.readouterr().out


def test_cli_writes_the_folder_and_prints_the_answer(tmp_path, capsys):
    out = tmp_path / "cli"
    # one knot per law: nothing to tune (each law is the one-knot spline), every stage is one
    # evaluation: the command's whole path, cheaply
    assert main(["optimize", str(UR5), "--knots", "1", "--out", str(out),
                 "--no-progress", "--no-figures"]) == 0
    printed = capsys.readouterr().out
    c = json.loads((out / "result.json").read_text())
    assert f"-> {c['dlcc_after_kg']:.2f} kg with the optimised ones (certified" in printed
    assert "the optimum is local" in printed
    assert sorted(p.name for p in out.iterdir()) == ["evaluations.jsonl", "optimized.toml",
                                                     "result.json"]
    assert c["laws"][0]["after"] == {"name": "spline", "knots": [2.0]}  # ds/dtau at tau = 1/2


def test_no_feasible_law_is_one_line(fast_planar, tmp_path, capsys):
    # the one-knot law leaves the planar arm's reach (it outruns the base on side 1)
    assert main(["optimize", str(fast_planar), "--knots", "1", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: none of the") and "leaves the reach" in err[-1]
    assert not (tmp_path / "o" / "result.json").exists()
