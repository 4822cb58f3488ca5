"""``dlcc replay DIR``: the replay of a ``dlcc run`` output folder, as a page or on a server."""

from __future__ import annotations

import sys
from pathlib import Path

from ..outputs import terminate_as_interrupt
from .page import write_replay_html
from .run import load_replay_dir
from .server import check_serve_options, serve_replay


def replay_from_dir(
    directory: str | Path,
    serve: bool = False,
    host: str = "127.0.0.1",
    port: int | None = None,
    seconds: float | None = None,
) -> int:
    """``dlcc replay DIR``: write ``DIR/replay.html`` or, with ``serve``, show the replay on a live
    server (until Ctrl-C or SIGTERM, or for ``seconds`` [s]). Returns the exit status
    (0); the server process is stopped before it returns, whichever way the serving ends.

    Raises:
        ReplayInputError: a malformed folder (see :func:`load_replay_dir`), ``port`` outside
            1-65535, ``seconds`` not a finite number >= 0 or a ``host`` this machine cannot
            listen on (checked before anything is read).
    """
    if serve:
        check_serve_options(port=port, seconds=seconds, host=host)
    robot, result = load_replay_dir(directory)
    if not serve:
        path = write_replay_html(robot, result, Path(directory) / "replay.html")
        size = path.stat().st_size / 1e6
        print(f"replay written to {path} ({size:.1f} MB); open it in a browser (no server needed)")
        return 0
    with terminate_as_interrupt():
        server = serve_replay(robot, result, host=host, port=port)
        until = "Ctrl-C" if seconds is None else f"{seconds:g} s"
        print(f"meshcat replay at {server.web_url} (listening on {host}); serving until {until}")
        sys.stdout.flush()
        server.wait(seconds)
    return 0
