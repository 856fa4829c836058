"""Atomic writes of files and directories.

A directory is built in a hidden temporary sibling (``.NAME.writing-*``) and renamed into place, so a
reader (or a crash) never sees a half-written directory, and an existing one is replaced only once the
new one is complete (what may be replaced at all is :mod:`lanro.ownership`'s rule). Leftovers of
killed writers are cleaned by the next writer of the same target (under its lock, see
:mod:`lanro.locking`): temporary directories are removed, and a directory caught half-way through a
replacement is restored.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path

from lanro.ownership import ReplaceRefused
from lanro.stopping import signals_deferred

WRITING, REPLACED = "writing", "replaced"


def temporary_sibling(target: Path, kind: str = WRITING) -> Path:
    """A fresh hidden name next to ``target`` (same filesystem, so renames are atomic)."""
    return target.parent / f".{target.name}.{kind}-{uuid.uuid4().hex[:8]}"


def replace_directory(tmp: Path, target: Path) -> None:
    """Move the finished directory ``tmp`` to ``target``, replacing what is there; at every moment
    either the old or the new directory is at ``target`` (or, after a kill, the old one sits aside
    and :func:`clean_leftovers` puts it back)."""
    if not target.exists():
        os.replace(tmp, target)
        return
    trash = temporary_sibling(target, REPLACED)
    with signals_deferred():
        try:
            os.replace(target, trash)
            os.replace(tmp, target)
        except BaseException:
            if trash.exists() and not target.exists():
                os.replace(trash, target)  # put the old one back
            raise
    shutil.rmtree(trash, ignore_errors=True)


def clean_leftovers(target: Path) -> list[Path]:
    """Remove what killed writers of ``target`` left next to it; restore a directory a killed
    replacement had moved aside. Call only while holding the target's lock. Returns what was removed."""
    removed = []
    if not target.parent.is_dir():
        return removed
    replaced = sorted(target.parent.glob(f".{target.name}.{REPLACED}-*"))
    if replaced and not target.exists():
        os.replace(replaced.pop(), target)  # the old directory, moved aside just before the crash
    for path in (*target.parent.glob(f".{target.name}.{WRITING}-*"), *replaced):
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` and flush it to disk; a full disk is an ``OSError`` naming ``path``
    (libraries that write files themselves report it in their own ways)."""
    with open(path, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def replace_file(path: Path, data: bytes) -> None:
    """Write ``data`` to a hidden sibling of ``path``, flush it to disk, then rename it over ``path``: a
    reader (or a crash) sees the old file or the new one, never a part; a failed write (a full disk)
    leaves nothing of it. ``path`` must be absent or a regular file."""
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise ReplaceRefused(f"{path} is not a regular file: only files are replaced; choose another path")
    tmp = temporary_sibling(path)
    try:
        write_file(tmp, data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_directory(target: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a fresh temporary directory next to ``target``, then move it into place;
    on any error the temporary directory is removed and ``target`` is left as it was."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(target)
    tmp.mkdir()
    try:
        write(tmp)
        replace_directory(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target
