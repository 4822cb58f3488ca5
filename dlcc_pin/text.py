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


__all__ = ["LINE_LIMIT", "VALUE_LIMIT", "escape_controls", "quote", "shorten", "terminal_line"]
