"""Disk cache of what repeats between runs: the desired motion and the feed-forward terms.

Solving the desired motion (paper Eq. 7-8) and the inverse dynamics along it (the feed-forward
``tau0 + m tau1`` and, from it, the open-loop bound) depend only on the robot and the motion, not
on the controller or the DLCC search's settings; a second ``dlcc run`` of the same scenario, a
sweep over controller settings or a notebook re-run reads them back instead of recomputing them.

**Keys.** An entry is named by the sha256 of everything that shapes it (:func:`cache_key`): the
scenario's motion spec (robot, task and redundancy tables, motion grid step), the Pinocchio
model's own serialisation (inertias, placements, limits: whatever the URDF, xacro, locks and
mount made of it), the bytes of the URDF file and of every mesh the robot loaded, and the
versions of dlcc_pin, Pinocchio and numpy. Change any of them and the key changes: a miss, never
a stale hit.

**Files.** One ``.npz`` per entry under ``<folder>/<kind>/<key>.npz``, written to a temporary file
in the same folder and renamed into place (readers never see half a file). Each file also holds
its own key; a file that cannot be read, lacks an array or holds another key is ignored, deleted
and rewritten by the caller, never trusted.

**Folder.** ``$DLCC_PIN_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/dlcc_pin``, else
``~/.cache/dlcc_pin``. ``$DLCC_PIN_NO_CACHE=1`` (what the CLI's ``--no-cache`` sets for the
command and the worker processes it starts, :func:`disabled`) or :func:`configure` turn it off.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import DlccError

#: Environment variable naming the cache folder (tests point it at a temporary folder).
ENV_DIR = "DLCC_PIN_CACHE_DIR"
#: Environment variable that turns the cache off when set to 1.
ENV_OFF = "DLCC_PIN_NO_CACHE"

_state: dict = {"enabled": True, "folder": None}


def default_folder() -> Path:
    """The cache folder: ``$DLCC_PIN_CACHE_DIR``, ``$XDG_CACHE_HOME/dlcc_pin`` or
    ``~/.cache/dlcc_pin`` (the XDG base-directory convention)."""
    env = os.environ.get(ENV_DIR)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "dlcc_pin"


def configure(*, enabled: bool | None = None, folder: str | Path | None = None) -> None:
    """Turn the disk cache on or off for this process, or use another folder (None: the
    default folder, read from the environment at each use)."""
    if enabled is not None:
        _state["enabled"] = bool(enabled)
    _state["folder"] = None if folder is None else Path(folder)


def active() -> DiskCache | None:
    """The process's cache (:func:`configure`), or None when it is off."""
    if not _state["enabled"] or os.environ.get(ENV_OFF) == "1":
        return None
    return DiskCache(_state["folder"] or default_folder())


@contextmanager
def disabled() -> Iterator[None]:
    """No disk cache inside the block, in this process and in processes started from it."""
    before = os.environ.get(ENV_OFF)
    os.environ[ENV_OFF] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(ENV_OFF, None)
        else:
            os.environ[ENV_OFF] = before


def cache_key(*parts: str | bytes) -> str:
    """sha256 (hex) of the parts, each length-prefixed (so that ``("ab", "c")`` and
    ``("a", "bc")`` differ)."""
    h = hashlib.sha256()
    for part in parts:
        data = part.encode() if isinstance(part, str) else bytes(part)
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def versions() -> str:
    """The versions a cached computation depends on (dlcc_pin, Pinocchio, numpy)."""
    import pinocchio as pin

    from ._version import __version__

    return f"dlcc_pin {__version__}; pinocchio {pin.__version__}; numpy {np.__version__}"


@functools.cache
def scipy_version() -> str:
    """``"scipy X.Y.Z"`` for the keys of entries scipy computed, read once from its package
    metadata (not by importing it: that is what a hit saves)."""
    from importlib.metadata import version

    return f"scipy {version('scipy')}"


def cached_arrays(
    kind: str,
    parts: Iterable[str | bytes],
    names: Iterable[str],
    compute: Callable[[], dict[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """``compute()``'s arrays, read from the process's disk cache (:func:`active`) when it is on
    and holds them under ``cache_key(kind, versions(), *parts)``, else computed (and stored)."""
    store = active()
    if store is None:
        return compute()
    return store.fetch(kind, cache_key(kind, versions(), *parts), names, compute)[0]


def files_digest(paths: Iterable[str | Path]) -> str:
    """sha256 over the names and bytes of the existing files among ``paths`` (sorted, each once);
    a missing file counts by its name only."""
    h = hashlib.sha256()
    for p in sorted({str(p) for p in paths if p}):
        h.update(p.encode() + b"\0")
        try:
            h.update(Path(p).read_bytes())
        except OSError:
            h.update(b"<missing>")
    return h.hexdigest()


def robot_digest(robot) -> str:
    """What of a :class:`~dlcc_pin.robot.RobotModel` shapes its dynamics and kinematics: the
    empty Pinocchio model's serialisation, its base and frame, and the bytes of its URDF and
    of its visual meshes (``robot.visual_meshes``: the geometry itself is not built)."""
    source = [robot.source] if robot.source is not None else []
    return cache_key(
        robot._empty_model.saveToString(),
        repr((robot.base, robot.ee_frame, robot.coordinate_names)),
        files_digest(source),
        files_digest(robot.visual_meshes),
    )


def motion_key(motion_spec, robot, q0: np.ndarray) -> str:
    """The key of a desired motion: the scenario's motion spec
    (:meth:`~dlcc_pin.scenario.Scenario.motion_spec`), the loaded robot (:func:`robot_digest`),
    the initial guess in paper coordinates and :func:`versions`."""
    return cache_key(
        "desired_motion",
        versions(),
        motion_spec.content_hash(),
        robot_digest(robot),
        np.asarray(q0, dtype=float).tobytes(),
    )


class DiskCache:
    """npz entries in a folder (module docstring).

    Args:
        folder: where the entries live (created on the first write).
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def path(self, kind: str, key: str) -> Path:
        return self.folder / kind / f"{key}.npz"

    def load(self, kind: str, key: str, names: Iterable[str]) -> dict[str, np.ndarray] | None:
        """The arrays ``names`` of entry (kind, key), or None when absent or unreadable (an
        unreadable or foreign file is deleted)."""
        path = self.path(kind, key)
        if not path.is_file():
            return None
        try:  # our own handle: np.load leaks the file it opened when it is not a zip
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
                arrays = {n: data[n] for n in names} if str(data["key"]) == key else None
        except Exception:  # corrupt, truncated, an array missing: never trusted
            arrays = None
        if arrays is None:  # unreadable or another key's file
            path.unlink(missing_ok=True)
        return arrays

    def save(self, kind: str, key: str, arrays: dict[str, np.ndarray]) -> Path | None:
        """Write entry (kind, key) atomically (temporary file + rename); None if the folder is
        not writable (the cache is an optimisation: a failed write is not an error)."""
        path = self.path(kind, key)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{key[:12]}.", suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as fh:
                    np.savez(fh, key=np.array(key), **arrays)
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            return None
        return path

    def fetch(
        self,
        kind: str,
        key: str,
        names: Iterable[str],
        compute: Callable[[], dict[str, np.ndarray]],
    ) -> tuple[dict[str, np.ndarray], bool]:
        """The entry's arrays, computed and stored on a miss: ``(arrays, hit)``."""
        names = tuple(names)
        hit = self.load(kind, key, names)
        if hit is not None:
            return hit, True
        arrays = compute()
        missing = [n for n in names if n not in arrays]
        if missing:
            raise DlccError(f"cache entry {kind!r}: computed arrays lack {', '.join(missing)}")
        self.save(kind, key, arrays)
        return arrays, False


__all__ = [
    "ENV_DIR",
    "ENV_OFF",
    "DiskCache",
    "active",
    "cache_key",
    "cached_arrays",
    "configure",
    "default_folder",
    "disabled",
    "files_digest",
    "motion_key",
    "robot_digest",
    "scipy_version",
    "versions",
]
