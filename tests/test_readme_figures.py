"""README's results table is pinned: each shipped scenario's bounds and the figure `dlcc run`
prints (the bold cell) are recomputed here and compared with the table as written, so a change
that moves one fails here and is seen, then explained in README and docs/results.md.

The reference is the README text itself (parsed, not copied into this file); the DLCC is on
the scenario's 0.01 kg grid and must match to the grid step, the bounds to their printed
2 decimals. The other ladder rungs (integral action where the scenario has none, identified,
payload-aware) are `dlcc compare`'s and are checked by tests/test_compare.py on their rules.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dlcc_pin.scenario import build_study, load_scenario

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ("case", "paper", "static / hold bound", "open-loop bound",
           "designed once, no integral action", "with integral action",
           "payload identified at rest", "payload-aware", "limited by (bold)")


def readme_rows() -> dict[str, dict[str, str]]:
    """The results table of README.md by scenario file name."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Results against the paper"):text.index("## Layout")]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert tuple(header) == COLUMNS, header
    rows = {}
    for ln in lines[2:]:
        cells = dict(zip(header, (c.strip() for c in ln.strip("|").split("|")), strict=True))
        name = re.search(r"`(\w+)\.toml`", cells["case"]).group(1)
        rows[name] = cells
    return rows


ROWS = readme_rows()


def kg(cell: str) -> float:
    return float(re.search(r"([0-9.]+) kg", cell).group(1))


def bold(cells: dict[str, str]) -> tuple[str, float]:
    found = [(col, kg(v)) for col, v in cells.items() if v.startswith("**")]
    assert len(found) == 1, cells
    return found[0]


def test_the_table_covers_every_shipped_scenario():
    assert set(ROWS) == {p.stem for p in (ROOT / "scenarios").glob("*.toml")}


@pytest.mark.parametrize(
    "name", ["planar_square", "puma_track", "ur5_rail", "panda_diff_drive", "panda_whole_arm"]
)
def test_bounds_and_the_printed_dlcc_are_the_readme_figures(name):
    cells = ROWS[name]
    study = build_study(load_scenario(ROOT / "scenarios" / f"{name}.toml"))
    problem = study.problem
    static, hold = problem.static_bound(), problem.hold_bound()
    rest = cells["static / hold bound"]
    if rest == "unbounded":
        assert not static.bounded and not hold.bounded
    else:
        want = [float(v) for v in re.findall(r"[0-9]+\.[0-9]+", rest)]
        got = [static.mass_kg, hold.mass_kg]
        assert got == pytest.approx(want * (2 // len(want)), abs=0.005)
    assert problem.open_loop_bound().mass_kg == pytest.approx(kg(cells["open-loop bound"]),
                                                              abs=0.005)
    column, figure = bold(cells)
    integral = study.scenario.spec.controller.integral
    assert column == ("with integral action" if integral else
                      "designed once, no integral action"), "the bold cell is not dlcc run's"
    result = study.search(progress=False)
    assert result.dlcc_kg == pytest.approx(figure, abs=1e-9)
