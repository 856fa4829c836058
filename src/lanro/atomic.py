"""Atomic directory writes and the rules for replacing what a user has.

A directory is built in a hidden temporary sibling (``.NAME.writing-*``) and renamed into place, so a
reader (or a crash) never sees a half-written directory, and an existing one is replaced only once the
new one is complete. Only directories the toolkit itself wrote (of the expected kind) are ever
replaced, and only when the user asked for it; an empty directory counts as nothing to lose.
Leftovers of killed writers are cleaned by the next writer of the same target (under its lock, see
:mod:`lanro.locking`): temporary directories are removed, and a directory caught half-way through a
replacement is restored.
"""

from __future__ import annotations

import os
import shutil
import signal
import threading
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

WRITING, REPLACED = "writing", "replaced"

# What marks a directory of each kind the toolkit writes: the first file defines the kind (enough to
# allow replacing it with --overwrite); all of them together tell it apart from a user's folder that
# happens to hold such a file (outputs are never written inside one).
MARKERS = {
    "dataset": ("meta/lanro.json",),
    "run": ("config.json", "metrics.jsonl"),
    "HIPSS model": ("hipss.json",),
    "policy checkpoint": ("agent.json",),
}


class ReplaceRefused(Exception):
    """``--overwrite`` would replace something the toolkit did not write."""


def temporary_sibling(target: Path, kind: str = WRITING) -> Path:
    """A fresh hidden name next to ``target`` (same filesystem, so renames are atomic)."""
    return target.parent / f".{target.name}.{kind}-{uuid.uuid4().hex[:8]}"


def check_replaceable(target: Path, kind: str, option: str = "--overwrite") -> None:
    """Refuse (``ReplaceRefused``) to replace ``target`` unless it is absent, an empty directory, or a
    directory of ``kind`` written by the toolkit."""
    if not target.exists() and not target.is_symlink():
        return
    if target.is_symlink() or not target.is_dir():
        raise ReplaceRefused(
            f"{target} is a file, not a {kind} directory: {option} replaces only a {kind} the toolkit "
            "wrote; remove it yourself or choose another path"
        )
    if not any(target.iterdir()):
        return
    defining = MARKERS[kind][0]
    if not (target / defining).is_file():
        raise ReplaceRefused(
            f"{target} is not a {kind} (no {defining}): {option} replaces only a {kind} the toolkit "
            "wrote, never other files; remove it yourself or choose another path"
        )


def check_separate(output: Path, inputs: list[Path], option: str = "--out") -> None:
    """Refuse (``ReplaceRefused``) an output that is, holds or lies inside one of the inputs."""
    out = output.resolve()
    for source in inputs:
        source = source.resolve()
        if out == source or source in out.parents or out in source.parents:
            raise ReplaceRefused(
                f"{option} {output} {'is' if out == source else 'overlaps'} the input {source}: "
                "outputs are always new directories, choose another path"
            )


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back for the block (they are delivered right after it), so that a pair
    of renames is never split by an interrupt.

    Blocking them in this thread is not enough: the kernel hands a signal to any thread that does not
    block it (a progress bar's monitor, a queue's feeder, torch's workers), and CPython then runs the
    Python handler in this thread all the same. So the handlers also only note the signal while the
    block runs, and each noted signal is raised again, once, after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = (signal.SIGINT, signal.SIGTERM)
    noted: list[int] = []
    handlers = {}
    for signum in held:
        if callable(signal.getsignal(signum)):  # a Python handler; the OS defaults only need the mask
            handlers[signum] = signal.signal(signum, lambda received, frame: noted.append(received))
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # what the mask held goes to the handlers
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)


def check_own_place(output: Path, option: str = "--out", into: bool = False) -> None:
    """Refuse (``ReplaceRefused``) an output inside a dataset, run or model directory: its files
    belong to it, and a new one among them would damage it. ``into``: the command writes files into
    ``output`` itself (an export root, an evaluation directory), so it may not be one either."""
    resolved = output.resolve()
    for folder in (resolved, *resolved.parents) if into else resolved.parents:
        for kind, markers in MARKERS.items():
            if all((folder / marker).is_file() for marker in markers):
                raise ReplaceRefused(
                    f"{option} {output} lies inside the {kind} {folder}: write it to a directory of its own"
                )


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
