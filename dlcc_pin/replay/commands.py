"""Meshcat drawing commands as the replay's viewer windows send them.

Both windows of the replay (the in-memory recorder of the static page and the live server's
ZeroMQ socket) lower a meshcat command to its dictionary with :func:`command_data` and pack it
with msgpack, as meshcat's own ``ViewerWindow.send`` does, with two changes that make the page
safe to share:

* **ids derived from the content.** Meshcat names every geometry, material and object with a
  time-based ``uuid1``, which encodes the machine's network (MAC) address and the clock, so two
  identical runs gave different pages. Each id is replaced by a name-based ``uuid5`` of the
  command's content (with its ids blanked) and the id's rank in it: the same scene gives the same
  bytes, and nothing in the page comes from the machine.
* **markup in scene paths percent-encoded.** In a path component (a link or geometry name from
  the URDF), the characters ``< > " ' & %`` and control characters are written as ``%XX`` (UTF-8
  bytes), so no name reaches the viewer's scene controls as markup or as a terminal control
  sequence, while ordinary names (letters of any script, digits, spaces, ``_ . - ( )``) read as
  they are. Meshcat's own ``<object>`` component is kept.

The drawing commands are embedded base64-encoded, so nothing in them reaches the HTML as text.
"""

from __future__ import annotations

import base64
import hashlib
import re
import uuid
import warnings
from urllib.parse import quote

from ..errors import MissingExtraError


def meshcat_module():
    """Import meshcat (a dependency of dlcc_pin; a clear error if it is missing)."""
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated ioloop module
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.animation
            import meshcat.geometry
            import meshcat.transformations
    except ImportError as exc:  # pragma: no cover - meshcat is a declared dependency
        raise MissingExtraError(f"the replay needs meshcat: pip install meshcat ({exc})") from exc
    return meshcat


_ID_NAMESPACE = uuid.UUID("6f0e5d1c-8c2b-5d3e-9a47-3c1b2d4e5f60")  # fixed: ids depend on content
_MESHCAT_NAMES = frozenset({"<object>"})  # components meshcat's viewer gives a meaning to
_MARKUP = re.compile(r"""[<>"'&%\x00-\x1f\x7f-\x9f]""")


def safe_path(path: str) -> str:
    """A scene path with markup and control characters in its components percent-encoded (see
    the module docstring)."""
    return "/".join(
        p if p in _MESHCAT_NAMES else _MARKUP.sub(lambda m: quote(m.group(), safe=""), p)
        for p in path.split("/")
    )


def _ids(x, found: dict) -> None:
    """Collect the values of every ``uuid`` key of a lowered command, in order."""
    if isinstance(x, dict):
        for key, value in x.items():
            if key == "uuid" and isinstance(value, str):
                found.setdefault(value, len(found))
            else:
                _ids(value, found)
    elif isinstance(x, list):
        for value in x:
            _ids(value, found)


def _renamed(x, names: dict):
    """``x`` with every string found in ``names`` (an id or a reference to one) renamed."""
    if isinstance(x, dict):
        return {key: _renamed(value, names) for key, value in x.items()}
    if isinstance(x, list):
        return [_renamed(value, names) for value in x]
    if isinstance(x, str):
        return names.get(x, x)
    return x


def command_data(command) -> dict:
    """The dictionary a meshcat command sends (``command.lower()``), with safe scene paths and
    ids derived from its content (see the module docstring)."""
    data = command.lower()
    if "path" in data:
        data["path"] = safe_path(data["path"])
    for entry in data.get("animations", ()):
        entry["path"] = safe_path(entry["path"])
    found: dict[str, int] = {}
    _ids(data, found)
    if not found:
        return data
    blank = _renamed(data, {old: f"#{k}" for old, k in found.items()})
    digest = hashlib.sha256(pack(blank)).hexdigest()
    ids = {old: str(uuid.uuid5(_ID_NAMESPACE, f"{digest}:{k}")) for old, k in found.items()}
    return _renamed(data, ids)


def pack(data: dict) -> bytes:
    """A command's dictionary packed as the viewer reads it (msgpack).

    Meshcat packs with the pure-Python ``umsgpack``; the compiled ``msgpack`` (a dependency of
    the package) writes the same bytes for what a command holds (dicts, lists, str, float64,
    int, bool, None, bytes and meshcat's ``umsgpack.Ext`` arrays, turned into
    ``msgpack.ExtType``) ~10x faster.
    """
    import msgpack

    return msgpack.packb(data, default=_ext)


def _ext(value):
    """``msgpack``'s hook for what it does not pack itself: meshcat's ``umsgpack.Ext``."""
    import umsgpack

    if isinstance(value, umsgpack.Ext):
        import msgpack

        return msgpack.ExtType(value.type, value.data)
    from ..errors import ReplayInputError  # msgpack lets the hook's exception through

    raise ReplayInputError(f"cannot pack a {type(value).__name__} into a meshcat command")


def command_js(packed: bytes) -> str:
    """One drawing command of a static page (as meshcat's server writes it)."""
    return (
        '\nfetch("data:application/octet-binary;base64,{}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    ).format(base64.b64encode(packed).decode("ascii"))
