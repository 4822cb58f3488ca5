"""Meshcat drawing commands as the replay's viewer windows send them.

Both windows of the replay (the in-memory recorder of the static page and the live server's
ZeroMQ socket) lower a meshcat command to its dictionary with :func:`command_data` and pack it
with msgpack, as meshcat's own ``ViewerWindow.send`` does.
"""

from __future__ import annotations

import base64
import warnings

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


def command_data(command) -> dict:
    """The dictionary a meshcat command sends (``command.lower()``)."""
    return command.lower()


def pack(data: dict) -> bytes:
    """A command's dictionary packed as the viewer reads it (msgpack)."""
    import umsgpack

    return umsgpack.packb(data)


def command_js(packed: bytes) -> str:
    """One drawing command of a static page (as meshcat's server writes it)."""
    return (
        '\nfetch("data:application/octet-binary;base64,{}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    ).format(base64.b64encode(packed).decode("ascii"))
