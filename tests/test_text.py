"""The message helpers of dlcc_pin.text (terminal-safe, bounded lines)."""

from __future__ import annotations

from dlcc_pin.text import escape_controls, first_few, terminal_line


def test_first_few_names_how_many_were_left_out():
    assert first_few(list("abcdefg")) == "a, b, c and 4 more"  # the docstring's example
    assert first_few(["x", "y", "z"]) == "x, y, z"
    assert first_few([]) == ""


def test_terminal_line_escapes_controls_and_is_bounded():
    line = terminal_line("ok\x1b[2K\rfake" + "x" * 5000)
    assert "\x1b" not in line and "\r" not in line and len(line) <= 600
    assert escape_controls("a\nb") != "a\nb"
