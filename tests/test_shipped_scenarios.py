"""Every scenario shipped in scenarios/ passes `dlcc check`, except the literal Puma one, which
must be refused because its target is out of reach (and say so with the numbers)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dlcc_pin.scenario import check_scenario, load_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


def test_the_shipped_set():
    names = {p.stem for p in SCENARIOS}
    assert {"planar_square", "puma_track_paper", "puma_track", "ur5_rail",
            "panda_diff_drive"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_checks(path):
    report = check_scenario(load_scenario(path))
    if path.stem == "puma_track_paper":
        assert not report.ok
        assert "out of reach" in report.error and "1.404 m" in report.error
        assert "at most 1.000 m" in report.error
    else:
        assert report.ok, report.error
        assert any(line.startswith("ok  controller") for line in report.lines)


def test_docs_list_every_shipped_scenario():
    """docs/scenario.md's table of shipped scenarios names exactly the files in scenarios/."""
    import re

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    table = doc.split("The shipped\nscenarios are in `scenarios/`:", 1)[1].split("\n\n", 2)[1]
    listed = re.findall(r"^\| `([a-z0-9_]+)\.toml` \|", table, re.MULTILINE)
    assert sorted(listed) == [p.stem for p in SCENARIOS]
