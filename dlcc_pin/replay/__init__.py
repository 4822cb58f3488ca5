"""Meshcat replay of a DLCC result: the robot, its payload and its paths, played in time.

The subpackage follows the data:

* :mod:`~dlcc_pin.replay.run`: the runs read back from a ``dlcc run`` folder
  (:func:`load_replay_dir`, :class:`RecordedRun`, :class:`RecordedResult`);
* :mod:`~dlcc_pin.replay.shapes` and :mod:`~dlcc_pin.replay.scene`: both runs drawn into a meshcat
  ``Visualizer``, side by side and animated in real time (:func:`build_replay_scene`; the scene's
  layout is described there);
* :mod:`~dlcc_pin.replay.page`: a self-contained HTML page (``Visualizer.static_html()``) that
  opens from disk, without any server (:func:`write_replay_html`, :func:`replay_html`,
  :func:`replay_iframe`);
* :mod:`~dlcc_pin.replay.server` (and its child process :mod:`~dlcc_pin.replay.bridge`): a live
  meshcat server bound to ``host`` (127.0.0.1 by default), ZeroMQ on 127.0.0.1 only
  (:func:`serve_replay`, :func:`start_server`);
* :mod:`~dlcc_pin.replay.folder`: ``dlcc replay DIR`` (:func:`replay_from_dir`).
"""

from __future__ import annotations

from ..errors import ReplayInputError, ReplayServerError
from .folder import replay_from_dir
from .page import replay_html, replay_iframe, static_visualizer, write_replay_html
from .run import RecordedResult, RecordedRun, load_replay_dir, run_array_names
from .scene import (
    DEFAULT_FPS,
    MESH_BUDGET_BYTES,
    MIN_PAYLOAD_RADIUS,
    PAYLOAD_DENSITY,
    ReplayScene,
    build_replay_scene,
    frame_indices,
    payload_radius,
)
from .server import ReplayServer, serve_replay, start_server
from .shapes import skeleton_model

__all__ = [
    "DEFAULT_FPS",
    "MESH_BUDGET_BYTES",
    "MIN_PAYLOAD_RADIUS",
    "PAYLOAD_DENSITY",
    "RecordedResult",
    "RecordedRun",
    "ReplayInputError",
    "ReplayScene",
    "ReplayServer",
    "ReplayServerError",
    "build_replay_scene",
    "frame_indices",
    "load_replay_dir",
    "payload_radius",
    "replay_from_dir",
    "replay_html",
    "replay_iframe",
    "run_array_names",
    "serve_replay",
    "skeleton_model",
    "start_server",
    "static_visualizer",
    "write_replay_html",
]
