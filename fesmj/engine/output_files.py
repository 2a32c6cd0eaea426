"""Writing into an output folder safely: one run per folder, files of its own, errors saying where.

* **New files only.** A file fesmj streams into (a record's part, a temporary file renamed into
  place when complete) has a name of its own (the PID and a random suffix: two runs or two workers
  never share one) and is created with ``O_CREAT | O_EXCL | O_NOFOLLOW``: never an existing file,
  never through a symbolic link planted under that name.
* **Renames replace names, not targets.** A finished file is renamed over its final name; a rename
  replaces a symbolic link found there by the file itself (the link's target is left untouched).
* **Folders are real.** :func:`real_folder` refuses a folder of the output that is a symbolic link
  (what is written there would land wherever it points).
* **One writer per folder.** :func:`folder_lock` holds an exclusive ``fcntl.flock`` on the folder's
  lock file (:data:`LOCK_NAME`, holding the PID) for as long as a run writes there; a second run
  fails at once with :class:`~fesmj.errors.OutputLockedError` naming the folder and the holder's
  PID. The system releases the lock when its holder ends however it ends (even ``kill -9``), so the
  lock of a run that died is taken over (with a warning naming its PID).
* **Runs side by side.** A scenario's runs are folders of their own, ``OUT/<scenario>/<run-id>/``
  (:mod:`fesmj.experiment.runs`); :func:`point_latest` keeps ``OUT/<scenario>/latest`` naming the
  newest: a relative symbolic link replaced atomically (made under a name of its own, renamed over
  ``latest``), or on a filesystem without links a ``latest`` text file holding the run's name.
* **Failures say where.** An ``OSError`` while writing (no space left, an I/O error, a read-only
  filesystem) becomes one :class:`~fesmj.errors.OutputWriteError` naming the file and the free space
  on its filesystem (:func:`write_error`); the temporary file is removed.
"""

from __future__ import annotations

import errno
import fcntl
import logging
import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO

from fesmj.errors import OutputLockedError, OutputWriteError

log = logging.getLogger("fesmj")

LOCK_NAME = ".fesmj.lock"  #: the lock file of an output folder (:func:`folder_lock`)
NEW_FILE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC


def free_bytes(path: Path) -> int | None:
    """Bytes free on the filesystem of ``path`` (or of its nearest existing parent), None if
    unknown."""
    for folder in [path, *path.parents]:
        with suppress(OSError):
            if folder.exists():
                return shutil.disk_usage(folder).free
    return None


def write_error(exc: OSError, path: Path) -> OutputWriteError:
    """The :class:`~fesmj.errors.OutputWriteError` for ``exc`` raised while writing ``path``."""
    if isinstance(exc, OutputWriteError):
        return exc
    reason = exc.strerror or str(exc) or type(exc).__name__
    return OutputWriteError(path, reason, free_bytes(path.parent))


def unique_tag() -> str:
    """``<pid>-<random>``: what makes a file's name this process's own."""
    return f"{os.getpid()}-{secrets.token_hex(4)}"


def unique_name(path: Path) -> Path:
    """A hidden temporary name beside ``path`` that no other process or worker uses:
    ``.<name>.<pid>-<random>.tmp``."""
    return path.with_name(f".{path.name}.{unique_tag()}.tmp")


def create_new(path: Path) -> IO[bytes]:
    """``path`` opened for writing, created here (``O_EXCL``: never an existing file;
    ``O_NOFOLLOW``: never through a symbolic link); an ``OutputWriteError`` if it cannot be."""
    try:
        fd = os.open(path, NEW_FILE, 0o644)
    except OSError as exc:
        raise write_error(exc, path) from None
    return os.fdopen(fd, "wb")


def remove(path: Path) -> None:
    """Delete ``path`` (a file or a symbolic link; nothing if it is gone)."""
    with suppress(FileNotFoundError):
        path.unlink()


def publish(temporary: Path, path: Path) -> None:
    """Rename the finished ``temporary`` to ``path``. A rename replaces the directory entry: a
    symbolic link at ``path`` is replaced by the file, its target is not touched."""
    if path.is_dir() and not path.is_symlink():
        raise OutputWriteError(path, "a folder is in the way of this file")
    try:
        os.replace(temporary, path)
    except OSError as exc:
        raise write_error(exc, path) from None


@contextmanager
def atomic(path: Path) -> Iterator[IO[bytes]]:
    """A binary file that appears at ``path`` only once completely written: written under a name
    of its own beside it (:func:`unique_name`, :func:`create_new`), then renamed over ``path``
    (:func:`publish`); removed if writing fails, which raises an ``OutputWriteError`` naming
    ``path`` for an ``OSError``."""
    path = Path(path)
    tmp = unique_name(path)
    try:
        with create_new(tmp) as f:
            try:
                yield f
            except OSError as exc:
                raise write_error(exc, path) from None
        publish(tmp, path)
    except OSError as exc:  # closing (the last buffered bytes) can fail too
        raise write_error(exc, path) from None
    finally:
        remove(tmp)


def write_atomic(path: Path, text: str) -> None:
    """``path.write_text(text)``, atomically (:func:`atomic`)."""
    with atomic(path) as f:
        f.write(text.encode())


def real_folder(folder: Path) -> Path:
    """``folder``, created if need be (its parents too); an ``OutputWriteError`` if it, or what is
    in its place, is a symbolic link or not a folder (fesmj does not write through links in an
    output folder)."""
    if folder.is_symlink():
        raise OutputWriteError(
            folder,
            f"it is a symbolic link (to {os.readlink(folder)}); fesmj writes only into real "
            "folders of the output: remove the link or choose another --out",
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(exc, folder) from None
    return folder


LATEST = "latest"  #: the name that points at a scenario's newest run (:func:`point_latest`)


def point_latest(folder: Path, run: str) -> Path:
    """Make ``folder/latest`` name the run folder ``folder/run``: a relative symbolic link, made
    under a name of its own and renamed over ``latest`` (a reader sees the old run or the new one,
    never none); where links cannot be made, a ``latest`` text file holding ``run`` (written
    atomically). Returns the path of ``latest``."""
    path = folder / LATEST
    if path.is_dir() and not path.is_symlink():
        raise OutputWriteError(path, "a folder is in the way of the link to the newest run")
    tmp = unique_name(path)
    try:
        os.symlink(run, tmp)
    except OSError:
        write_atomic(path, run + "\n")
        return path
    try:
        publish(tmp, path)
    finally:
        remove(tmp)
    return path


TEMPORARY = ".*.tmp"  #: what :func:`unique_name` names


def remove_leftovers(folder: Path, *patterns: str) -> list[Path]:
    """Delete what a run that died left in ``folder`` (its files named by the glob ``patterns``,
    temporaries by default; a link planted under such a name goes too, its target untouched).
    Only for a folder this run holds (:func:`folder_lock`): nobody else is writing them."""
    found = sorted({p for pattern in patterns or (TEMPORARY,) for p in folder.glob(pattern)})
    for path in found:
        remove(path)
    return found


def _holder(fd: int) -> int | None:
    """The PID written in an open lock file, or None."""
    text = os.pread(fd, 64, 0).decode(errors="replace").strip()
    return int(text) if text.isdigit() else None


def _open_lock(path: Path) -> int:
    """The lock file opened (created if need be), never through a symbolic link: a link planted
    under its name is removed (its target untouched) and the file created anew."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        return os.open(path, flags, 0o644)
    except OSError as exc:
        if exc.errno != errno.ELOOP:
            raise write_error(exc, path) from None
    log.warning("%s was a symbolic link; replaced by a lock file of its own", path)
    remove(path)
    try:
        return os.open(path, flags | os.O_EXCL, 0o644)
    except OSError as exc:
        raise write_error(exc, path) from None


@contextmanager
def folder_lock(folder: Path) -> Iterator[Path]:
    """Hold the output folder ``folder`` (created if need be) for one run: an exclusive,
    non-blocking ``fcntl.flock`` on ``folder/.fesmj.lock``, which holds this process's PID;
    released (the PID cleared) when the block ends, and by the system if the process dies. A folder
    another process holds raises :class:`~fesmj.errors.OutputLockedError` at once; the lock file of
    a run that died (a PID left in it) is taken over with a warning, and the temporary files such a
    run left are removed. Forked workers share the lock (they write for this run). Yields the lock
    file's path."""
    path = real_folder(folder) / LOCK_NAME
    fd = _open_lock(path)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputLockedError(folder, _holder(fd), path) from None
        previous = _holder(fd)
        if previous is not None and previous != os.getpid():
            log.warning(
                "%s: taking over the lock of PID %d, which ended without releasing it (the system "
                "released its lock; its records there may be partial)",
                folder,
                previous,
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        remove_leftovers(folder)
        try:
            yield path
        finally:
            with suppress(OSError):
                os.ftruncate(fd, 0)  # released cleanly: no PID left to report as a dead holder
    finally:
        os.close(fd)  # closing the only descriptor of this process releases the flock
