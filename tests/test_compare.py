"""``dlcc compare``, the ladder: static and open-loop bounds, then the closed-loop DLCC of every
design mode, on the paper's planar case (about a second a search, one controller). The files
agree with each other, the rows come in ladder order, the quoted figure follows its rule (worked
out here again from the rows), a rerun reuses every search, bad input is one ``error:`` line.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from dlcc_pin import compare
from dlcc_pin.cli import main
from dlcc_pin.compare import (
    BOUNDS,
    LADDER_FILES,
    REALISTIC,
    RUNGS,
    LadderRow,
    Rung,
    plan_ladder,
    quote,
    run_ladder,
)
from dlcc_pin.errors import ScenarioError

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
PLANAR = SCENARIOS / "planar_square.toml"


def _kg(value) -> float | None:
    """A JSON or CSV mass back to a float (``"inf"`` -> inf, null / "" -> None)."""
    return None if value in (None, "") else float(value)


def expected_quote(rows: list[dict]) -> tuple[float | None, str | None]:
    """The quote rule, from the rows alone: the largest DLCC of a realistic closed-loop rung,
    not above the hold bound row."""
    realistic = [
        r
        for r in rows
        if r["kind"] == "closed loop" and r["rung"] in REALISTIC and r["dlcc_kg"] is not None
    ]
    if not realistic:
        return None, None
    best = max(realistic, key=lambda r: _kg(r["dlcc_kg"]))
    caps = [
        _kg(r["dlcc_kg"])
        for r in rows
        if r["rung"] == "hold bound" and r["dlcc_kg"] is not None
    ]
    return min([_kg(best["dlcc_kg"]), *caps]), best["rung"]


def check_folder(out: Path, controllers: list[str]) -> dict:
    """The four files exist and say the same thing; the rows are in ladder order; the quote
    follows its rule. Returns ladder.json's content."""
    assert {n for n in LADDER_FILES} <= {p.name for p in out.iterdir()}
    data = json.loads((out / "ladder.json").read_text())
    rows = data["rows"]
    # ladder order: the bounds, then every design mode of every controller
    expected_order = [(b, None) for b in BOUNDS] + [
        (r.name, c) for c in controllers for r in RUNGS
    ]
    assert [(r["rung"], r["controller"]) for r in rows] == expected_order
    assert data["controllers"] == controllers
    table = list(csv.DictReader((out / "ladder.csv").open()))
    assert [(r["rung"], r["controller"] or None) for r in table] == expected_order
    for j, c in zip(rows, table, strict=True):
        assert _kg(c["dlcc_kg"]) == _kg(j["dlcc_kg"])
        assert json.loads(c["design"]) == j["design"]
        assert (c["limiting_constraint"] or None) == j["limiting_constraint"]
        assert int(c["simulations"]) == j["simulations"]
    md = (out / "ladder.md").read_text()
    for r in rows:
        kg = _kg(r["dlcc_kg"])
        shown = "-" if kg is None else ("unbounded" if math.isinf(kg) else f"{kg:.2f}")
        assert f"| {r['rung']} | {r['controller'] or '-'} |" in md
        assert f"| {shown} |" in md
    kg, rung = expected_quote(rows)
    assert data["quote"]["rung"] == rung
    assert data["quote"]["kg"] == pytest.approx(kg)
    assert data["quote"]["line"] in md
    assert data["quote"]["rung"] != "payload-aware"
    assert (out / "ladder.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return data


@pytest.fixture(scope="module")
def lqr_ladder(tmp_path_factory):
    out = tmp_path_factory.mktemp("ladder") / "lqr"
    return run_ladder(PLANAR, out, controllers="lqr", progress=False), out


def test_library_ladder(lqr_ladder):
    result, out = lqr_ladder
    data = check_folder(out, ["lqr"])
    rows = {r.rung: r for r in result.rows}
    # the planar arm moves in a horizontal plane: gravity does no work, the rest bounds are
    # unbounded, shown so; the open-loop bound is finite and names its joint
    assert math.isinf(rows["static bound"].dlcc_kg) and "unbounded" in rows["static bound"].note
    ol = rows["open-loop bound"]
    assert 0 < ol.dlcc_kg < math.inf and ol.limiting_joint in ("joint1", "joint2")
    assert ol.limiting_time_s is not None
    for r in result.rows[len(BOUNDS) :]:
        assert r.controller == "lqr" and r.kind == "closed loop"
        if r.dlcc_kg is None:  # only a design mode this version refuses
            assert r.note.startswith("not available")
            continue
        assert r.simulations > 0 and r.limiting_constraint
        assert r.design == next(x.design for x in RUNGS if x.name == r.rung)
    # the result object and the file agree
    assert [r.to_dict()["dlcc_kg"] for r in result.rows] == [r["dlcc_kg"] for r in data["rows"]]
    assert result.quote.kg == pytest.approx(expected_quote(data["rows"])[0])


def test_rerun_reuses_every_search(lqr_ladder):
    _result, out = lqr_ladder
    before = json.loads((out / "ladder.json").read_text())["rows"]
    notes: list[str] = []
    again = run_ladder(PLANAR, out, controllers=["lqr"], progress=False, log=notes.append)
    assert again.map.computed == 0 and again.map.reused == len(again.plan.map.points)
    assert notes and notes[0].startswith("reused")
    after = json.loads((out / "ladder.json").read_text())["rows"]
    assert [r["dlcc_kg"] for r in after] == [r["dlcc_kg"] for r in before]


def test_cli_ladder(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["compare", str(PLANAR), "--workers", "0", "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr()
    data = check_folder(out, ["ghjb"])  # the scenario's own controller by default
    assert data["quote"]["line"] in printed.out
    assert "outputs in" in printed.out and "ladder.png" in printed.out
    paper = next(r for r in data["rows"] if r["rung"] == "designed once (paper)")
    # README: the designed-once GHJB on the planar case, 4.35 kg
    assert paper["dlcc_kg"] == pytest.approx(4.35)


# --- the quote rule on made-up rows ------------------------------------------------------------


def _row(rung, kg, kind="closed loop", controller="ghjb"):
    return LadderRow(rung, kind, None if kind == "bound" else controller, {}, kg)


def test_quote_never_payload_aware_and_never_above_the_hold_bound():
    rows = [
        _row("static bound", math.inf, "bound"),
        _row("hold bound", 30.0, "bound"),
        _row("open-loop bound", 10.0, "bound"),
        _row("designed once (paper)", 1.0),
        LadderRow("integral action", "closed loop", "ghjb", {}, 12.0, saturated_fraction=0.25),
        _row("identified payload", 8.0),
        _row("payload-aware", 40.0),
    ]
    q = quote(rows)
    # above the open-loop bound is a closed loop's right (its torques saturate): said, not cut
    assert q.kg == 12.0 and q.rung == "integral action" and q.capped_by is None
    assert "above the open-loop bound (10.00 kg)" in q.line and "25.0 %" in q.line
    assert "payload-aware 40.00 kg" in q.line
    rows[1] = _row("hold bound", 11.0, "bound")
    q = quote(rows)
    assert (q.kg, q.rung, q.capped_by) == (11.0, "integral action", "hold bound")
    rows[4] = _row("integral action", 5.0)
    q = quote(rows)
    assert (q.kg, q.rung, q.capped_by) == (8.0, "identified payload", None)
    assert "above" not in q.line


def test_quote_without_a_realistic_figure():
    rows = [_row("open-loop bound", 10.0, "bound"), _row("payload-aware", 4.0)]
    q = quote(rows)
    assert q.kg is None and q.rung is None and "none" in q.line


# --- rungs not available, bad input --------------------------------------------------------------


def test_refused_rung_is_not_available(monkeypatch):
    bogus = Rung("made-up design", (("controller.no_such_key", True),))
    monkeypatch.setattr(compare, "RUNGS", (*RUNGS[:1], bogus))
    plan = plan_ladder(PLANAR, "lqr")
    assert [(c[1].name, c[2] is None) for c in plan.cells] == [
        ("designed once (paper)", False),
        ("made-up design", True),
    ]
    assert plan.cells[1][3].startswith("not available") and "no_such_key" in plan.cells[1][3]
    assert len(plan.map.points) == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "ghjb,pid"], "unknown controller 'pid'; valid: ghjb, lqr"),
        (["--controller", "lqr,lqr"], "listed twice"),
        (["--controller", ""], "empty controller name"),
        (["--workers", "-1"], "--workers must be >= 0"),
    ],
)
def test_bad_options(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert main(["compare", str(PLANAR), *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_missing_scenario(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compare", str(tmp_path / "nope.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: scenario file not found: {tmp_path / 'nope.toml'}\n"
    with pytest.raises(ScenarioError, match="scenario file not found"):
        plan_ladder(tmp_path / "nope.toml")


def test_help_lists_compare(capsys):
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    text = capsys.readouterr().out
    assert "--controller" in text and "--scheduler" in text and "ladder.md" in text
