"""The message helpers of dlcc_pin.text (terminal-safe, bounded lines)."""

from __future__ import annotations

import numpy as np

from dlcc_pin.text import escape_controls, first_few, one_line, terminal_line


def test_first_few_names_how_many_were_left_out():
    assert first_few(list("abcdefg")) == "a, b, c and 4 more"  # the docstring's example
    assert first_few(["x", "y", "z"]) == "x, y, z"
    assert first_few([]) == ""


def test_terminal_line_escapes_controls_and_is_bounded():
    line = terminal_line("ok\x1b[2K\rfake" + "x" * 5000)
    assert "\x1b" not in line and "\r" not in line and len(line) <= 600
    assert escape_controls("a\nb") != "a\nb"


def test_one_line_keeps_a_long_array_on_one_line():
    """numpy wraps after 75 characters; a message's array must not (12 coordinates here)."""
    q = np.linspace(-3.0, 3.0, 12)
    assert "\n" in np.array2string(q, precision=4)
    text = one_line(q)
    assert "\n" not in text and text.count(" ") >= 11
    np.testing.assert_allclose(np.array(text[1:-1].split(), dtype=float), q, atol=1e-4)
    short = np.array([0.5, -1.25])  # a short one reads as numpy writes it
    assert one_line(short, 3, ", ") == np.array2string(short, precision=3, separator=", ")
    eig = np.array([-1.0 + 2.0j, -1.0 - 2.0j])
    assert one_line(eig, None) == str(eig)
