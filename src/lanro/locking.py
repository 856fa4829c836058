"""One writer at a time per dataset and per run directory.

A command that writes a target (a dataset, a run directory, a model directory) holds an exclusive
``flock`` on a hidden file next to it (``.NAME.lock``) for as long as it works on it, and removes the
file when it is done. A second command on the same target fails at once with a message naming the
holder's process; the lock goes away with its process, however that process ends, so a crash never
leaves a target locked (at most an unlocked lock file, which the next command reuses).
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class Busy(Exception):
    """Another command is writing the same target."""


def lock_path(target: Path) -> Path:
    """The lock file of ``target``."""
    return target.parent / f".{target.name}.lock"


@contextmanager
def exclusive(target: str | Path, what: str = "it", shown: str | Path | None = None) -> Iterator[Path]:
    """Hold the lock of ``target`` for the block; raise :class:`Busy` (naming ``shown``, default the
    target) if another process holds it."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    path = lock_path(target)
    handle = _acquire(path, Path(shown) if shown is not None else target, what)
    try:
        yield target
    finally:
        try:
            path.unlink(missing_ok=True)  # before releasing: a waiter then sees a fresh file
        finally:
            os.close(handle)  # closing releases the lock


def _acquire(path: Path, target: Path, what: str) -> int:
    for _ in range(100):
        try:
            handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:  # name the user's folder, not the lock file inside it
            raise OSError(error.errno, error.strerror, str(target.parent)) from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(handle, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(handle)
            raise Busy(
                f"{target} is in use by another lanro command (process {holder}) that is writing {what}: "
                "wait for it to finish, or choose another path"
            ) from None
        except BaseException:
            os.close(handle)
            raise
        try:
            current = os.stat(path).st_ino
        except FileNotFoundError:
            current = None
        if current == os.fstat(handle).st_ino:  # still the file at the path, not one just removed
            os.ftruncate(handle, 0)
            os.pwrite(handle, f"{os.getpid()}\n".encode(), 0)
            return handle
        os.close(handle)
    raise Busy(f"{target}: could not take its lock ({path}): another command keeps replacing it")
