r"""Output files and folders jaxdem writes, and only those: ownership, atomic writes, locks.

jaxdem deletes or replaces only what it wrote: every folder it creates for its output carries
its `OWNER_MARKER`; an existing output is replaced only with `overwrite`; a file is written to a
temporary name and renamed (`atomic_output`), so a killed process never leaves half a file;
and a second run on the same output is refused by the lock of the first (`OutputLock`).
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import sys
from collections.abc import Callable
from typing import Any

from .._runtime.cache import write_atomic


class OutputError(ValueError):
    """An output path jaxdem will not write: one that exists (without `overwrite`), a folder
    jaxdem did not write, a folder where a file belongs, one that another run is writing."""


#: The marker file jaxdem writes into every folder it creates for its output (a checkpoint
#: `OUT.partial/`, a Zarr store): JSON with the command, the process id, the host and the time.
#: jaxdem deletes or replaces a folder's contents only where this marker is, and then only the
#: files it wrote there; a folder without it is never touched.
OWNER_MARKER = ".jaxdem-owned"


def _run_record() -> dict[str, Any]:
    """Who is writing: the command line, process id, host and start time (for markers, locks)."""
    import socket
    import time

    return {
        "command": " ".join(["jaxdem", *sys.argv[1:]]) if sys.argv else "python",
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "time": time.strftime("%Y-%m-%d %H:%M:%S %z"),
    }


def is_owned(folder: str | os.PathLike) -> bool:
    """Whether `folder` is a folder that jaxdem created for its output (`OWNER_MARKER`)."""
    return (pathlib.Path(folder) / OWNER_MARKER).is_file()


def claim_folder(folder: str | os.PathLike, what: str) -> bool:
    """Make `folder` an output folder of jaxdem's: create it (with its parents) and write the
    `OWNER_MARKER` into it, or adopt an empty one (marked as not created, so that it is emptied
    but never removed); True if it was claimed so. A folder that already carries the marker is
    left as it is (False: the caller checks its contents). Anything else is refused with an
    `OutputError` naming it: a file, or a folder holding files without the marker (jaxdem never
    writes into or deletes such a folder)."""
    folder = pathlib.Path(folder)
    created = False
    try:
        folder.mkdir(parents=True)
        created = True
    except FileExistsError:
        if not folder.is_dir():
            raise OutputError(f"{str(folder)!r} is a file, not a folder") from None
        if is_owned(folder):
            return False
        if any(folder.iterdir()):
            raise OutputError(
                f"the {what} {str(folder)!r} exists and was not written by jaxdem (it has no "
                f"{OWNER_MARKER} marker): jaxdem never writes into or deletes a folder it did "
                "not create; move it away or choose another output"
            ) from None
    record = {"what": what, "created": created, **_run_record()}
    write_atomic(folder / OWNER_MARKER, json.dumps(record, indent=1).encode())
    return True


def remove_owned(
    folder: str | os.PathLike, ours: Callable[[str], bool], keep_folder: bool = False
) -> list[str]:
    """Delete the entries of jaxdem's output folder `folder` whose names `ours` accepts (files,
    or folders jaxdem's writer filled, e.g. a Zarr array), then, unless `keep_folder`, its
    marker and the folder itself, if it created it and nothing else is left. Nothing happens
    to a folder without the marker. Returns the names of the entries left that are not
    jaxdem's (sorted)."""
    import shutil

    folder = pathlib.Path(folder)
    if not is_owned(folder):
        return []
    for entry in folder.iterdir():
        if entry.name != OWNER_MARKER and ours(entry.name):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink(missing_ok=True)
    left = sorted(e.name for e in folder.iterdir() if e.name != OWNER_MARKER)
    if keep_folder or left:
        return left
    marker = folder / OWNER_MARKER
    try:
        created = json.loads(marker.read_text(encoding="utf-8")).get("created", True)
    except (OSError, ValueError):
        created = True
    marker.unlink(missing_ok=True)
    if created:
        try:
            folder.rmdir()
        except OSError:
            pass
    return []


def check_file_output(path: str | os.PathLike, overwrite: bool = False) -> None:
    """Refuse (`OutputError`) to write the file `path` where a folder is, or where a file is
    unless `overwrite`."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise OutputError(f"{str(path)!r} is a folder, not a file")
    if path.exists() and not overwrite:
        raise OutputError(
            f"{str(path)!r} exists; give --overwrite to replace it (in Python overwrite=True), "
            "or choose another output"
        )


def _umask() -> int:
    """The process's umask, read without changing it (Linux: /proc/self/status), else 0o022."""
    try:
        for line in pathlib.Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, overwrite: bool = False):
    """A temporary path beside the file `path` (with its extension), renamed over `path` when
    the block succeeds and removed when it fails: a file replaced with `overwrite` is never
    left half written, nor lost to a failed write (`check_file_output` first)."""
    import tempfile

    check_file_output(path, overwrite)
    path = pathlib.Path(path)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(handle)
    os.chmod(tmp, 0o666 & ~_umask())  # a plain new file's mode, not mkstemp's 0o600
    try:
        yield tmp
        if not overwrite and path.exists():  # appeared meanwhile: not ours to replace
            check_file_output(path, overwrite)
        os.replace(tmp, path)
    finally:
        pathlib.Path(tmp).unlink(missing_ok=True)


class OutputLock:
    """A lock on an output path: the file `PATH.lock` beside it, held with `fcntl.flock` for
    as long as a run writes `PATH` (its results, its checkpoint `PATH.partial/`) and holding
    the run's command, process id, host and start time.

    A second run asking for the same path is refused at once with an `OutputError` naming the
    first; a lock file left by a run that died (a kill, a crash: the kernel released its
    `flock`) is taken over, and `stale` holds what it said (the caller notes it). `release()`
    removes the file. Where `fcntl` is missing (Windows) the lock is a no-op."""

    SUFFIX = ".lock"

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(os.path.normpath(os.fspath(path)) + self.SUFFIX)
        self.stale: dict[str, Any] | None = None
        self._fd: int | None = None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        while self._fd is None:
            self._fd = self._acquire(fcntl)

    def _acquire(self, fcntl) -> int | None:
        """One try: the locked descriptor, or None when the file was replaced meanwhile."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            created = True
        except FileExistsError:
            try:
                fd = os.open(self.path, os.O_RDWR)
            except FileNotFoundError:  # removed by its holder meanwhile: try again
                return None
            created = False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = self._read(fd)
            os.close(fd)
            who = (
                f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, started "
                f"{holder.get('time', '?')}: {holder.get('command', '?')}"
                if holder
                else "a process that has not yet written its name"
            )
            raise OutputError(
                f"{str(self.path)[: -len(self.SUFFIX)]!r} is being written by another jaxdem "
                f"run ({who}; lock {str(self.path)!r}); wait for it to end or choose another "
                "output"
            ) from None
        try:  # the file may have been removed and made anew between our open and our lock
            same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            return None
        if not created:
            previous = self._read(fd)
            if previous is None or (previous and "jaxdem_lock" not in previous):
                os.close(fd)
                raise OutputError(
                    f"{str(self.path)!r} exists and is not a jaxdem lock file; jaxdem never "
                    "overwrites it: move it away or choose another output"
                )
            self.stale = previous
        record = json.dumps({"jaxdem_lock": 1, **_run_record()}).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, record, 0)
        return fd

    @staticmethod
    def _read(fd: int) -> dict[str, Any] | None:
        """The record in a lock file ({} if empty; None if it is not JSON)."""
        data = os.pread(fd, 1 << 16, 0)
        if not data.strip():
            return {}
        try:
            record = json.loads(data.decode("utf-8"))
        except ValueError:
            return None
        return record if isinstance(record, dict) else None

    def release(self) -> None:
        if self._fd is None:
            return
        self.path.unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()
