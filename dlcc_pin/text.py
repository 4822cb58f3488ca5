"""Text that reaches the terminal: control characters escaped, long values shortened.

Names and values in messages come from files the user gave (scenario names, URDF link names,
TOML strings); printed raw they could move the cursor, clear a line or fake an ``ok`` line of
``dlcc check``, and one pasted value can be 100,000 characters long.
"""

from __future__ import annotations

#: longest value quoted in a message [characters]; longer ones keep their start and end
VALUE_LIMIT = 80
#: longest line the CLI prints [characters]
LINE_LIMIT = 600


def escape_controls(text: str) -> str:
    """``text`` with every control character (C0, DEL, C1, line and paragraph separators)
    written as a Python escape (``\\x1b``, ``\\n``), everything else unchanged."""
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch.isprintable() or ch == " ":
            out.append(ch)
        else:
            out.append(repr(ch)[1:-1])
    return "".join(out)


def shorten(text: str, limit: int = VALUE_LIMIT) -> str:
    """``text`` cut to at most ``limit`` characters, keeping its start and end around
    ``...(N characters)...``."""
    if len(text) <= limit:
        return text
    keep = max(limit - 24, 8)
    head, tail = text[: keep * 2 // 3], text[len(text) - keep // 3 :]
    return f"{head}...({len(text)} characters)...{tail}"


def quote(value: object, limit: int = VALUE_LIMIT) -> str:
    """A user-supplied value for a message: repr-quoted, control characters escaped, shortened."""
    return shorten(escape_controls(repr(value)), limit)


def terminal_line(text: str, limit: int = LINE_LIMIT) -> str:
    """One line safe to print: controls escaped (so no embedded newline), at most ``limit``."""
    return shorten(escape_controls(text), limit)


def distinct_numbers(value: float, limit: float, digits: int = 4) -> tuple[str, str]:
    """``value`` and ``limit`` written with ``digits`` significant digits, or with as many more
    (up to 12) as it takes to tell them apart: a violation printed ``-3 N m vs limit -3 N m``
    looks like no violation at all (``-3.000013 N m vs limit -3 N m`` does not)."""
    for d in range(digits, 13):
        a, b = f"{value:.{d}g}", f"{limit:.{d}g}"
        if a != b or value == limit:
            return a, b
    return a, b


def one_line(values, precision: int | None = 4, separator: str = " ") -> str:
    """An array for a message, on one line (``np.array2string`` wraps arrays longer than 75
    characters over several lines, which broke one-line messages such as the 'limited by' line
    of ``dlcc run``); ``precision`` None: numpy's default (``str`` of the array)."""
    import numpy as np

    return np.array2string(
        np.asarray(values), precision=precision, separator=separator, max_line_width=10**9
    )


def first_few(items: list[str], n: int = 3) -> str:
    """``"a, b, c and 4 more"``: the first ``n`` of ``items`` joined, and how many are left out."""
    more = f" and {len(items) - n} more" if len(items) > n else ""
    return ", ".join(items[:n]) + more


__all__ = [
    "LINE_LIMIT",
    "VALUE_LIMIT",
    "distinct_numbers",
    "escape_controls",
    "first_few",
    "one_line",
    "quote",
    "shorten",
    "terminal_line",
]
