"""The static replay page: a self-contained HTML file that opens from disk, without a server.

The scene is recorded by an in-memory window (:class:`_SceneRecorder`) that keeps the scene tree
the way meshcat's server does, so writing the page opens no socket; ``Visualizer.static_html()``
then returns the page meshcat's server would.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import DlccError, OutputError
from .commands import command_data, command_js, meshcat_module, pack
from .scene import build_replay_scene


class _SceneRecorder:
    """A meshcat ``ViewerWindow`` stand-in that keeps the scene tree in memory.

    ``send`` stores every command the way meshcat's ZeroMQ server does; ``get_scene`` returns the
    self-contained page the server's ``get_scene`` would (the animation is written last, after the
    objects it moves). No process, no socket.
    """

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self._new_tree = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command) -> None:
        from meshcat.servers.tree import find_node

        data = command_data(command)
        kind = data["type"]
        path = [p for p in str(data.get("path", "")).split("/") if p]
        packed = pack(data)
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
                self.animation = None
        else:  # pragma: no cover - meshcat sends no other command here
            raise DlccError(f"unsupported meshcat command {kind!r} in a static scene")

    def get_scene(self) -> str:
        import meshcat
        from meshcat.servers.tree import walk

        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(command_js(node.object))
            commands.extend(command_js(p) for p in node.properties)
            if node.transform is not None:
                commands.append(command_js(node.transform))
        if self.animation is not None:
            commands.append(command_js(self.animation))
        viewer_root = Path(meshcat.__file__).parent / "viewer" / "dist"  # as meshcat's server
        mainjs = (viewer_root / "main.min.js").read_text(encoding="utf-8")
        return _STATIC_PAGE.format(mainminjs=mainjs, commands="".join(commands))

    def get_image(self):
        raise DlccError("a static meshcat scene cannot capture images; use a browser")


_STATIC_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


def static_visualizer():
    """A ``meshcat.Visualizer`` whose scene stays in memory (no server): build a scene in it, then
    call its ``static_html()`` for a self-contained page."""
    meshcat = meshcat_module()
    return meshcat.Visualizer(window=_SceneRecorder())


def replay_html(robot, result, *, task=None, **scene_options) -> str:
    """The self-contained replay page as a string (no server); options of
    :func:`~dlcc_pin.replay.build_replay_scene`."""
    vis = static_visualizer()
    build_replay_scene(vis, robot, result, task=task, **scene_options)
    return vis.static_html()


def write_replay_html(robot, result, path: str | Path, *, task=None, **scene_options) -> Path:
    """Write the self-contained replay page (opens from disk, no server) and return its path.

    The page is built first, then written to a temporary file beside ``path`` and renamed, so
    ``path`` holds the previous page or the new one, never a part.

    Args:
        robot: the robot of the runs (with its visual model).
        result: a :class:`~dlcc_pin.dlcc.DlccResult` or :class:`~dlcc_pin.replay.RecordedResult`.
        path: the ``.html`` file to write.
        task: the end-effector task (draws the whole desired path).
        scene_options: ``fps``, ``no_load_offset``, ``no_load_style``, ``autoplay``,
            ``repetitions`` (see :func:`~dlcc_pin.replay.build_replay_scene`).
    """
    path = Path(path)
    _refuse_folder(path)  # before the page is built (seconds for a long run)
    page = replay_html(robot, result, task=task, **scene_options)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(page, encoding="utf-8")
        _refuse_folder(path)  # appeared while the page was built
        os.replace(tmp, path)  # whole or not at all
    except OSError as exc:  # a read-only folder, a full disk, a folder of that name
        if isinstance(exc, OutputError):
            raise
        raise OutputError(
            f"cannot write the replay page {path}: {exc.strerror or exc}; the previous page, if "
            "any, is kept",
            path,
        ) from exc
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _refuse_folder(path: Path) -> None:
    if path.is_dir():
        raise OutputError(
            f"{path} is a folder; the replay page is a file of that name: remove or rename the "
            "folder (it is left as it is)",
            path,
        )


def replay_iframe(robot, result, *, task=None, height: int = 480, **scene_options):
    """The replay as an ``IPython.display.HTML`` iframe for a notebook (the page is embedded in the
    notebook: no server needed, works when the notebook is executed headless)."""
    from IPython.display import HTML

    page = replay_html(robot, result, task=task, **scene_options)
    srcdoc = page.replace("&", "&amp;").replace('"', "&quot;")
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%; resize: both; overflow: hidden">'
        f'<iframe srcdoc="{srcdoc}" style="width: 100%; height: 100%; border: none"></iframe>'
        "</div>"
    )
