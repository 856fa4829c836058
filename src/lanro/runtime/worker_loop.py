"""The loop every worker process runs: take tasks from a queue until a ``None`` sentinel or until the
parent process is gone, report failures, and never hang at exit when nobody reads the results."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
from collections.abc import Callable
from typing import Any


def serve(tasks: mp.Queue, results: mp.Queue, parent: int, handle: Callable[[Any], None]) -> None:
    """Call ``handle(task)`` for each task; on an exception put ``("error", repr)`` (for an ``OSError``
    ``("oserror", (errno, strerror, filename))``, so the parent can name the path) and re-raise.

    A worker orphaned by a killed parent stops within a second, and does not wait at exit for queued
    results to be flushed (nobody will read them, and a full pipe would block it forever).
    """
    try:
        while os.getppid() == parent:
            try:
                task = tasks.get(timeout=1.0)
            except queue.Empty:
                continue
            if task is None:
                break
            handle(task)
    except BaseException as error:
        if isinstance(error, OSError):
            results.put(("oserror", (error.errno, error.strerror, error.filename)))
        else:
            results.put(("error", repr(error)))
        raise
    finally:
        if os.getppid() != parent:
            results.cancel_join_thread()
