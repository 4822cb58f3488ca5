"""The live replay: a meshcat server process showing the scene, and its lifecycle.

Meshcat's own server listens on all interfaces; :func:`start_server` runs meshcat's
``ZMQWebSocketBridge`` in a child process (:mod:`dlcc_pin.replay.bridge`) with its web server bound
to ``host`` (127.0.0.1 by default) and its ZeroMQ control socket on 127.0.0.1 only, and returns a
:class:`ReplayServer` that stops it.

The server process is the replay's to stop: :meth:`ReplayServer.close` (also at interpreter exit
and when leaving a ``with`` block) terminates it, then kills it after 5 s. While
:meth:`ReplayServer.wait` serves (and while ``dlcc replay --serve`` runs), SIGTERM ends the
serving like Ctrl-C (SIGINT) does, through the same close. The child also exits on its own when
its parent process is gone (killed by SIGKILL or SIGHUP, say): it checks twice a second.
"""

from __future__ import annotations

import atexit
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import urlparse

from ..errors import DlccError, ReplayInputError, ReplayServerError
from ..outputs import terminate_as_interrupt
from .commands import command_data, meshcat_module, pack
from .scene import ReplayScene, build_replay_scene


def check_serve_options(
    port: int | None = None, seconds: float | None = None, host: str | None = None
) -> None:
    """Refuse a ``port`` outside 1-65535, ``seconds`` [s] that is not a finite number >= 0 (a NaN
    would serve forever) and a ``host`` this machine cannot listen on (meshcat's server would
    try port after port) with :class:`~dlcc_pin.errors.ReplayInputError`."""
    if port is not None and not (isinstance(port, int) and 1 <= port <= 65535):
        raise ReplayInputError(f"--port: must be an integer in 1-65535, got {port!r}")
    if seconds is not None:
        try:
            value = float(seconds)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and value >= 0):
            raise ReplayInputError(f"--seconds: must be a finite number >= 0 [s], got {seconds!r}")
    if host is not None:
        _check_host(str(host))


def _check_host(host: str) -> None:
    """Bind a socket to ``host`` (any free port) and close it: the web server can listen there."""
    try:
        infos = socket.getaddrinfo(
            host or None, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )
        family, kind, proto, _name, address = infos[0]
        with socket.socket(family, kind, proto) as probe:
            probe.bind(address)
    except (OSError, UnicodeError) as exc:
        raise ReplayInputError(
            f"--host: cannot listen on {host!r} ({exc}); give an address of this machine, "
            "e.g. 127.0.0.1 (the default) or 0.0.0.0 (every interface)"
        ) from exc


class _ZmqWindow:
    """A meshcat ``ViewerWindow`` talking to a running server, with timeouts (never hangs)."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float = 30.0):
        import zmq

        self._zmq = zmq
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._sock = zmq.Context.instance().socket(zmq.REQ)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
        self._sock.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
        self._sock.connect(zmq_url)

    def _recv(self) -> bytes:
        try:
            return self._sock.recv()
        except self._zmq.Again as exc:
            raise ReplayServerError(f"the meshcat server at {self.zmq_url} did not answer") from exc

    def send(self, command) -> None:
        data = command_data(command)
        self._sock.send_multipart(
            [data["type"].encode("utf-8"), data["path"].encode("utf-8"), pack(data)]
        )
        self._recv()

    def get_scene(self) -> str:
        self._sock.send(b"get_scene")
        return self._recv().decode("utf-8")

    def get_image(self):
        raise DlccError("image capture is not supported by the replay server")

    def close(self) -> None:
        self._sock.close(linger=0)


class ReplayServer:
    """A running meshcat server showing a replay (from :func:`serve_replay`).

    Attributes:
        web_url: the page to open (``http://host:port/static/``).
        host, port: where the web server listens.
        zmq_url: the control socket (always on 127.0.0.1).
        process: the server process.
        visualizer: the ``meshcat.Visualizer`` connected to it.
        scene: what was drawn (:class:`ReplayScene`).
    """

    def __init__(self, process, host: str, web_url: str, zmq_url: str, log_path: Path):
        self.process = process
        self.host = host
        self.web_url = web_url
        self.zmq_url = zmq_url
        self.port = int(urlparse(web_url).port or 0)
        self.log_path = log_path
        self.visualizer = None
        self.scene: ReplayScene | None = None
        self._window: _ZmqWindow | None = None
        atexit.register(self.close)

    @property
    def closed(self) -> bool:
        return self.process.poll() is not None

    def log(self) -> str:
        """The server's output so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def wait(self, seconds: float | None = None) -> None:
        """Serve for ``seconds`` [s] (``None``: until Ctrl-C or the server stops), then close."""
        check_serve_options(seconds=seconds)
        deadline = None if seconds is None else time.monotonic() + float(seconds)
        try:
            with terminate_as_interrupt():
                self._serve_until(deadline)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def _serve_until(self, deadline: float | None) -> None:
        while not self.closed:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                break
            time.sleep(0.2 if left is None else min(0.2, left))

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self._window is not None:
            self._window.close()
            self._window = None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except BaseException as exc:  # too slow, or a second Ctrl-C: never leave it running
                self.process.kill()
                self.process.wait(timeout=5)
                if not isinstance(exc, subprocess.TimeoutExpired):
                    raise
        try:
            self.log_path.unlink()
        except OSError:
            pass

    def __enter__(self) -> ReplayServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else "running"
        return f"ReplayServer({self.web_url!r}, {state})"


def _spawn_bridge(host: str, port: int | None, log_path: Path) -> subprocess.Popen:
    """Start the server process (:mod:`dlcc_pin.replay.bridge`), its output into ``log_path``."""
    cmd = [sys.executable, "-u", "-m", "dlcc_pin.replay.bridge", "--host", str(host)]
    cmd += ["--parent", str(os.getpid()), "--log", str(log_path)]
    if port is not None:
        cmd += ["--port", str(int(port))]
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with open(log_path, "wb") as log:
        return subprocess.Popen(
            cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # Ctrl-C in a terminal reaches the parent, which closes it
        )


def _bridge_urls(proc, log_path: Path, where: str, timeout_s: float) -> dict[str, str]:
    """The ``zmq_url`` and ``web_url`` the server process prints once it listens."""
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout_s
    while True:
        text = log_path.read_text(errors="replace")
        for line in text.splitlines():
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1].strip()
        if len(urls) == 2:
            return urls
        if proc.poll() is not None or time.monotonic() > deadline:
            last = next((ln for ln in reversed(text.splitlines()) if ln.strip()), "no output")
            how = "no answer" if proc.poll() is None else f"exit code {proc.poll()}"
            raise ReplayServerError(
                f"the meshcat server did not start on {where} within {timeout_s:g} s ({how}): "
                f"{last.strip()[-300:]}",
                text,
            )
        time.sleep(0.05)


def start_server(host: str = "127.0.0.1", port: int | None = None, timeout_s: float = 30.0):
    """Start a meshcat server whose web page listens on ``host:port`` (``port=None``: the first
    free port from 7000) and whose ZeroMQ socket listens on 127.0.0.1; returns a
    :class:`ReplayServer` with a connected ``visualizer``.

    Raises:
        ReplayInputError: ``port`` is not in 1-65535.
        ReplayServerError: the server did not start within ``timeout_s`` [s].
    """
    check_serve_options(port=port, host=host)
    meshcat = meshcat_module()
    fd, log_name = tempfile.mkstemp(prefix="dlcc_meshcat_", suffix=".log")
    os.close(fd)
    log_path = Path(log_name)
    proc = _spawn_bridge(host, port, log_path)
    try:
        urls = _bridge_urls(proc, log_path, f"{host}:{port or 'auto'}", timeout_s)
    except BaseException:  # failed, or interrupted while starting: stop what was started
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
        log_path.unlink(missing_ok=True)
        raise
    server = ReplayServer(proc, str(host), urls["web_url"], urls["zmq_url"], log_path)
    try:
        server._window = _ZmqWindow(urls["zmq_url"], urls["web_url"], timeout_s)
        server.visualizer = meshcat.Visualizer(window=server._window)
    except BaseException:
        server.close()
        raise
    return server


def serve_replay(
    robot,
    result,
    host: str = "127.0.0.1",
    port: int | None = None,
    seconds: float | None = None,
    *,
    task=None,
    **scene_options,
) -> ReplayServer:
    """Show the replay on a live meshcat server listening on ``host:port`` (127.0.0.1 by default:
    pass ``host="0.0.0.0"`` to expose it on every interface, knowingly).

    With ``seconds=None`` the server keeps running and is returned at once (open
    ``server.web_url``; ``server.close()`` or ``with serve_replay(...) as server:`` stops it);
    with ``seconds`` it serves that long [s], then stops and is returned closed.
    """
    server = start_server(host, port)
    try:
        server.scene = build_replay_scene(
            server.visualizer, robot, result, task=task, **scene_options
        )
    except BaseException:
        server.close()
        raise
    if seconds is not None:
        server.wait(seconds)
    return server
