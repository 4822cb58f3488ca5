"""What a path the user gave is, in words: a regular file, a folder, a device, missing, or a name
the system refuses (too long, a symlink loop, a NUL character), without raising.

``Path.exists`` says ``False`` for a symlink loop (so it would be reported as "not found"),
raises ``OSError`` for a name that is too long, and ``Path.is_file`` is false for ``/dev/null``
as for a folder; the loaders (robot sources, scenario files) ask :func:`inspect_path` instead.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

#: the kinds :func:`inspect_path` returns
KINDS = ("file", "folder", "other", "missing", "unusable")


def inspect_path(path: str | Path) -> tuple[str, str | None]:
    """``(kind, why)`` of ``path`` (symlinks followed):

    * ``"file"``: a regular file (``why`` is None);
    * ``"folder"``: ``"is a folder"``;
    * ``"other"``: not a regular file (``"is a character device"``, a FIFO, a socket...);
    * ``"missing"``: nothing there (``why`` says so, or names the missing target of a dangling
      symlink, or the part of the path that is a file);
    * ``"unusable"``: the system refuses the name: empty, a NUL character, too long, a symlink
      loop, no permission to look.

    ``why`` reads after the name: ``f"{name} {why}"`` (``"'x.urdf' is a symlink loop (...)"``).
    """
    text = os.fspath(path)
    if text == "":
        return "unusable", "is an empty name"
    if "\0" in text:
        return "unusable", "holds a NUL character (no file name can)"
    try:
        st = os.stat(text)
    except OSError as exc:
        return _refused(text, exc)
    except ValueError as exc:  # pragma: no cover - a name the OS layer cannot encode
        return "unusable", str(exc)
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return "file", None
    if stat.S_ISDIR(mode):
        return "folder", "is a folder"
    kind = (
        "a character device" if stat.S_ISCHR(mode)
        else "a block device" if stat.S_ISBLK(mode)
        else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
        else "a socket" if stat.S_ISSOCK(mode)
        else "not a regular file"
    )
    return "other", f"is {kind}, not a regular file"


def _refused(text: str, exc: OSError) -> tuple[str, str]:
    code = exc.errno
    if code == errno.ELOOP:
        return "unusable", "is a symlink loop (its links lead back to a link already met)"
    if code == errno.ENAMETOOLONG:
        return "unusable", (
            f"is a name too long for the system ({len(os.fsencode(text)):,} bytes; Linux allows "
            "255 bytes per file or folder name and 4,095 for a whole path)"
        )
    if code == errno.ENOENT:
        if os.path.islink(text):
            return "missing", f"is a symlink to {os.readlink(text)!r}, which does not exist"
        return "missing", "not found"
    if code == errno.ENOTDIR:
        return "missing", "not found (a part of the path is a file, not a folder)"
    if code == errno.EACCES:
        return "unusable", "cannot be looked at: permission denied (a folder on the path)"
    return "unusable", f"cannot be looked at: {exc.strerror or exc}"


__all__ = ["KINDS", "inspect_path"]
