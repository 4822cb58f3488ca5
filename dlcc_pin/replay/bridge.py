"""The replay server process: meshcat's bridge with its web server bound to one address.

Run by :func:`dlcc_pin.replay.start_server` as ``python -m dlcc_pin.replay.bridge --host HOST
[--port PORT] [--parent PID] [--log FILE]``; it prints ``zmq_url=`` and ``web_url=`` lines like
``meshcat-server``. With ``--parent``, it exits when that process is no longer its parent (the
parent died, even by SIGKILL, without closing it), removing ``--log`` (its output file, which
the parent would have removed).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Sequence

PARENT_CHECK_S = 0.5
"""How often the server process checks that its parent is alive [s]."""


def _exit_with_parent(parent: int, log: str | None) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    if log:
        try:
            os.unlink(log)
        except OSError:
            pass
    os._exit(0)


def main(argv: Sequence[str]) -> int:
    """Run meshcat's ``ZMQWebSocketBridge`` with the web server on ``--host`` (meshcat's own entry
    point listens on all interfaces) and ZeroMQ on 127.0.0.1; prints ``zmq_url=`` and
    ``web_url=`` lines like ``meshcat-server``."""
    import argparse

    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    p = argparse.ArgumentParser(prog="python -m dlcc_pin.replay.bridge")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--parent", type=int, default=None)
    p.add_argument("--log", default=None)
    args = p.parse_args(list(argv))
    if args.parent is not None:
        watch = threading.Thread(
            target=_exit_with_parent, args=(args.parent, args.log), daemon=True
        )
        watch.start()
    http_host = args.host

    class _BoundBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_host(port, **kwargs):
                return listen(port, address=http_host, **kwargs)

            app.listen = listen_on_host
            return app

    bridge = _BoundBridge(host="127.0.0.1", port=args.port)
    shown = http_host if http_host not in ("", "0.0.0.0", "::") else "127.0.0.1"
    if ":" in shown:
        shown = f"[{shown}]"
    bridge.web_url = f"http://{shown}:{bridge.fileserver_port}/static/"
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    sys.stdout.flush()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover - the server process of start_server
    raise SystemExit(main(sys.argv[1:]))
