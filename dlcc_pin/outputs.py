"""Output folders written whole or not at all.

A run's files (``result.json``, the npz arrays, figures, ``replay.html``) are written into a
temporary folder *beside* the output folder (same file system, so a rename is atomic), and moved
into place only when every one of them is written: a new folder is the temporary one renamed
(atomic), an existing one receives the files one by one. ``result.json`` goes last and lists the
files of its run with their size and SHA-256 under one ``run_id`` (the npz files carry the same
id as an array ``run_id``), so a reader can tell which files belong together.

- :func:`check_output_folder` refuses an unusable ``--out`` before any work: an empty name, an
  existing file, a path below a file, a folder that cannot be written, an output name that is
  taken by a folder (``out/result.json/``).
- :class:`OutputFolder` is the transaction (staging beside the folder, or inside it when its
  parent cannot be written). A failure while writing (a full disk: ``OSError``
  ENOSPC, an interrupt) removes the temporary folder and leaves ``out`` as it was. The moves
  into place run with SIGINT and SIGTERM held back (they take microseconds), so an interrupt leaves
  either the previous complete run or the new complete one (SIGKILL cannot be held back: in a new
  folder it leaves no folder or the complete one; in an existing one it may leave files of both
  runs, which the replay's reader refuses by their ``run_id``). Files of the previous run that the
  new run does not write (listed in the previous ``result.json``) are removed; files the tool
  did not write are never touched.
- :func:`exclusive_folder` holds an exclusive lock on an output folder for as long as one
  process appends to it (``dlcc sweep``): a second process on the same folder gets an
  :class:`~dlcc_pin.errors.OutputError` before it reads or writes anything there.
- :func:`terminate_as_interrupt` turns SIGTERM into :class:`KeyboardInterrupt` while a run
  writes, so that the clean-up runs (Python's default SIGTERM action kills without it).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import re
import shutil
import signal
import tempfile
import threading
import uuid
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from .errors import OutputError
from .text import quote

#: files a run may write (those of an earlier run are replaced or removed; others never touched)
RUN_FILES = (
    "result.json",
    "full_load.npz",
    "no_load.npz",
    "limiting_run.npz",
    "desired_motion.npz",
    "replay.html",
    "paths.png",
    "joints.png",
    "joints_no_load.png",
    "torques.png",
    "torques_no_load.png",
    "torques_limiting.png",
    "tracking_error.png",
    "search.png",
)
#: files ``dlcc sweep`` writes
SWEEP_FILES = ("sweep.json", "sweep.md")
_STAGING_PREFIX = ".dlcc-tmp-"


def new_run_id() -> str:
    """A random run id (``uuid4``: nothing from the machine, unlike ``uuid1``)."""
    return uuid.uuid4().hex


def check_output_folder(out: str | Path, names: Iterable[str] = RUN_FILES) -> Path:
    """Refuse an output folder that a run could not write, before the run starts.

    Creates nothing (the folder itself is created when the run's files move in). Returns the
    folder as an absolute path.
    """
    text = os.fspath(out)
    if not text.strip():
        raise OutputError("--out is empty; give a folder name (e.g. --out out)")
    if "\0" in text:
        raise OutputError(f"output folder {quote(text)} is not a usable path: a NUL character")
    try:
        path = Path(text).expanduser().absolute()
        exists = path.exists()
        ancestor = path
        while not ancestor.exists():
            ancestor = ancestor.parent
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise OutputError(f"output folder {quote(text)} is not a usable path: {why}", text) from exc
    if exists and not path.is_dir():
        raise OutputError(f"output folder {quote(text)} is an existing file, not a folder", path)
    if not ancestor.is_dir():
        raise OutputError(f"output folder {quote(text)} is below a file ({ancestor})", path)
    if not os.access(ancestor, os.W_OK | os.X_OK) or (
        exists and not os.access(path, os.W_OK | os.X_OK)
    ):
        raise OutputError(f"output folder {quote(text)} cannot be written (read-only)", path)
    if exists:
        for name in names:
            if (path / name).is_dir():
                raise OutputError(
                    f"output folder {quote(text)}: {name} is a folder; a run writes a file "
                    "of that name there",
                    path,
                )
    return path


class OutputFolder:
    """Write a run's files into a temporary folder beside ``out``; :meth:`commit` moves them in.

    ``owned`` are the file names this kind of output writes (a ``dlcc run``'s by default):
    only those of an earlier output are replaced or removed.

    Use as a context manager: leaving it without a commit (an exception, an interrupt) removes
    the temporary folder and leaves ``out`` untouched::

        with OutputFolder(out) as folder:
            save_run(run, folder.path("full_load.npz"))
            folder.commit()
    """

    def __init__(
        self, out: str | Path, run_id: str | None = None, *, owned: Sequence[str] = RUN_FILES
    ):
        self.owned = tuple(owned)
        self.out = check_output_folder(out, self.owned)
        self.run_id = run_id or new_run_id()
        self.staging: Path | None = None
        self.committed: dict[str, Path] = {}

    def __enter__(self) -> OutputFolder:
        real = self.out.resolve()  # beside the real folder: a symlinked --out stays atomic
        prefix = f"{_STAGING_PREFIX}{real.name}-{os.getpid()}-"
        _remove_orphans(real)
        try:
            real.parent.mkdir(parents=True, exist_ok=True)
            self.staging = Path(tempfile.mkdtemp(prefix=prefix, dir=real.parent))
        except OSError as exc:
            if not real.is_dir():
                raise _write_error(self.out, exc) from exc
            try:  # the parent is read-only: stage inside the folder (same file system)
                self.staging = Path(tempfile.mkdtemp(prefix=prefix, dir=real))
            except OSError as inner:
                raise _write_error(self.out, inner) from inner
        return self

    def __exit__(self, *exc_info) -> None:
        self.discard()

    def path(self, name: str) -> Path:
        """Where to write output file ``name`` now (inside the temporary folder)."""
        if self.staging is None:
            raise OutputError("the output folder is not open (use it in a with block)")
        return self.staging / name

    def discard(self) -> None:
        """Remove the temporary folder (nothing moved into ``out``)."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def commit(self) -> dict[str, Path]:
        """Move every written file into ``out`` (``result.json`` last), with SIGINT/SIGTERM held
        back; remove the previous run's files that this run did not write. Returns the final
        paths by file name."""
        if self.staging is None:
            raise OutputError("the output folder is not open (use it in a with block)")
        names = sorted(p.name for p in self.staging.iterdir())
        names.sort(key=lambda n: n == "result.json")  # result.json last
        if self._move_in_whole(names):
            return dict(self.committed)
        old = previous_run_files(self.out, self.owned)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _write_error(self.out, exc) from exc
        for name in names:  # all checks before the first move
            if (self.out / name).is_dir():
                raise OutputError(f"{self.out / name} is a folder; the run is not saved", self.out)
        with _signals_held():
            for name in names:
                try:
                    os.replace(self.staging / name, self.out / name)
                except IsADirectoryError as exc:  # a folder of that name appeared meanwhile
                    raise OutputError(
                        f"{self.out / name} is a folder (made while the run was being saved): "
                        f"the run is not saved whole, {self.out} holds files of both runs",
                        self.out,
                    ) from exc
                self.committed[name] = self.out / name
            for name in sorted(old - set(names)):
                with contextlib.suppress(FileNotFoundError, IsADirectoryError):
                    (self.out / name).unlink()
            self.discard()
        return dict(self.committed)

    def _move_in_whole(self, names: Sequence[str]) -> bool:
        """A new output folder is the staging folder renamed (one atomic step, so even SIGKILL
        leaves no folder or the complete one); False when ``out`` exists (or appears
        meanwhile), or the staging folder is inside it: the files then move one by one."""
        real = self.out.resolve()
        if self.staging is None or self.staging.parent != real.parent or os.path.lexists(real):
            return False
        os.chmod(self.staging, 0o777 & ~_umask())  # what mkdir would have made, not mkdtemp's 0700
        with _signals_held():
            try:
                os.rename(self.staging, real)
            except OSError:  # out was created meanwhile (or the rename is refused)
                return False
            self.staging = None
            self.committed = {name: self.out / name for name in names}
        return True


def _umask() -> int:
    """This process's umask (read by setting it and back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _remove_orphans(real: Path) -> None:
    """Remove temporary folders of runs into ``real`` whose process no longer exists (a run
    killed with SIGKILL cannot clean up after itself): ``.dlcc-tmp-<name>-<pid>-*``."""
    pattern = f"{_STAGING_PREFIX}{real.name}-"
    for folder in (real.parent, real):
        try:
            candidates = [p for p in folder.iterdir() if p.name.startswith(pattern)]
        except OSError:
            continue
        for path in candidates:  # <pid>-<mkdtemp's 8 characters>: not another folder's
            match = re.fullmatch(r"(\d+)-[a-z0-9_]{8}", path.name[len(pattern) :])
            if match and path.is_dir() and not _alive(int(match.group(1))):
                shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def previous_run_files(out: Path, owned: Sequence[str] = RUN_FILES) -> set[str]:
    """Files of the run in ``out``: those its ``result.json`` lists, else (an older version of
    the tool wrote no list) the ``owned`` files present. Only names in ``owned``."""
    result = out / "result.json"
    listed: Iterable[str] | None = None
    try:
        data = json.loads(result.read_text(encoding="utf-8"))
        files = data.get("files") if isinstance(data, dict) else None
        if isinstance(files, dict):
            listed = files.keys()
    except (OSError, ValueError):
        pass
    if listed is None:
        listed = [n for n in owned if (out / n).is_file()]
    return {n for n in listed if isinstance(n, str) and n in owned}


def file_manifest(folder: Path, names: Iterable[str]) -> dict[str, dict]:
    """``{name: {"bytes": size, "sha256": hex}}`` of files in ``folder``."""
    out = {}
    for name in sorted(names):
        digest = hashlib.sha256()
        with open(folder / name, "rb") as fh:
            for block in iter(lambda fh=fh: fh.read(1 << 20), b""):
                digest.update(block)
        out[name] = {"bytes": (folder / name).stat().st_size, "sha256": digest.hexdigest()}
    return out


def _write_error(out: Path, exc: OSError) -> OutputError:
    what = "the disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
    return OutputError(
        f"cannot write the outputs beside {out}: {what}; {out} keeps its previous content", out
    )


@contextlib.contextmanager
def writing(out: Path) -> Iterator[None]:
    """Turn an ``OSError`` raised while writing into an :class:`OutputError` naming ``out``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise _write_error(out, exc) from exc


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM recorded, not acted on, until the block ends; then the first one
    received gets its previous handler (or its default action). Python-level handlers, not a
    signal mask: a mask holds back only the calling thread, and a process-directed signal may be
    delivered to any other (numpy's BLAS threads) and still interrupt the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def defer(signum, frame) -> None:
        pending.append(signum)

    previous = {s: signal.signal(s, defer) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if pending:
            handler = previous[pending[0]]
            if callable(handler):
                handler(pending[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(pending[0])


def lock_path(folder: Path) -> Path:
    """The lock file of an existing output folder: ``.NAME.dlcc-lock`` beside it (its real
    path, so a symlink and its target share one lock), or ``.dlcc-lock`` inside it when its
    parent cannot be written. Left in place after use: it holds no data, and removing it would
    let a third process lock a new file while a second still holds the old one."""
    real = Path(folder).resolve()
    if real.parent != real and os.access(real.parent, os.W_OK | os.X_OK):
        return real.parent / f".{real.name}.dlcc-lock"
    return real / ".dlcc-lock"


@contextlib.contextmanager
def exclusive_folder(out: str | Path, what: str = "dlcc sweep") -> Iterator[Path]:
    """Hold an exclusive lock on the folder ``out`` (created if missing) while the block runs;
    yields the lock file (:func:`lock_path`).

    The lock is ``fcntl.flock`` on the lock file, taken without waiting; the holder writes its
    pid into it. The kernel releases it when the file is closed: at the end of the block, or
    when the process ends in any way (SIGKILL included), so a dead holder never blocks the
    folder. (A child forked while the lock is held shares it until that child ends too.)

    Raises:
        OutputError: another process holds the lock (the message gives its pid, as it wrote
            it, and says what to do), or the lock file cannot be created.
    """
    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = lock_path(folder)
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise OutputError(
            f"output folder {quote(str(folder))}: cannot create its lock file: "
            f"{exc.strerror or exc}", folder
        ) from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            pid = f", pid {holder}" if holder.isdigit() else ""
            raise OutputError(
                f"output folder {quote(str(folder))} is in use by another {what}{pid} (one "
                "process writes a folder at a time): wait for it to end, or give another --out",
                folder,
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)  # releases the lock


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """While active, SIGTERM raises :class:`KeyboardInterrupt` (clean-up code runs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


__all__ = [
    "RUN_FILES",
    "SWEEP_FILES",
    "OutputFolder",
    "check_output_folder",
    "exclusive_folder",
    "file_manifest",
    "lock_path",
    "new_run_id",
    "previous_run_files",
    "terminate_as_interrupt",
    "writing",
]
