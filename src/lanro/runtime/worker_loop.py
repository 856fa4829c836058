"""The loop every worker process runs: take tasks from a queue until a ``None`` sentinel or until the
parent process is gone, report failures, and never hang at exit when nobody reads the results."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any


def serve(tasks: mp.Queue, results: mp.Queue, parent: int, handle: Callable[[Any], None]) -> None:
    """Call ``handle(task)`` for each task; on an exception put ``("error", repr)`` (for an ``OSError``
    ``("oserror", (errno, strerror, filename))``, so the parent can name the path) and re-raise.

    A worker orphaned by a killed parent stops within a second, and does not wait at exit for queued
    results to be flushed (nobody will read them, and a full pipe would block it forever). A task pipe
    at its end means the parent closed it on its way out: the worker stops without a report.
    """
    try:
        while os.getppid() == parent:
            try:
                task = tasks.get(timeout=1.0)
            except queue.Empty:
                continue
            except EOFError:
                results.cancel_join_thread()
                return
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


def start_workers(processes: list[mp.Process]) -> None:
    """Start worker processes that ignore Ctrl-C: a terminal sends it to the whole process group, and
    the parent alone handles it (it stops the workers, and prints the one line), so a worker neither
    prints a traceback nor dies half-way through writing. The workers start with SIGINT blocked, which
    they inherit; SIGTERM still stops them."""
    blocked = threading.current_thread() is threading.main_thread()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if blocked else None
    try:
        for process in processes:
            process.start()
    finally:
        if previous is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def stop_workers(
    processes: list[mp.Process],
    interrupted: bool,
    queues: Sequence[mp.Queue] = (),
    timeout: float = 10.0,
) -> None:
    """Wait for the workers to finish (up to ``timeout`` each), or stop them at once when the parent
    was interrupted or failed.

    Once a worker was stopped, what this process still had queued for it will never be read: the
    ``queues`` it shared with the workers then drop their unsent data instead of holding this
    process's exit until a pipe nobody reads drains (forever, for a payload larger than the pipe), and
    their feeder threads are let finish here (see :func:`finish_feeders`)."""
    stopped = False
    for process in processes:
        if interrupted and process.is_alive():
            process.terminate()
            stopped = True
        process.join(timeout=timeout)
        if process.is_alive():
            process.terminate()
            process.join(timeout=timeout)
            stopped = True
    if stopped:
        for shared in queues:
            shared.cancel_join_thread()
        finish_feeders(queues)


def finish_feeders(queues: Sequence[mp.Queue], timeout: float = 2.0) -> None:
    """Close ``queues`` and wait up to ``timeout`` in all for the feeder threads that write their data
    into the pipes to end.

    A feeder thread holds the last references to its queue's semaphores once the queue itself is
    gone, so the semaphores' finaliser (unlink the name, then tell multiprocessing's resource tracker)
    runs in that thread. Once the exit no longer waits for it (a cancelled join), a feeder still ending
    as the interpreter shuts down is cut off between the two steps, and the tracker reports a leaked
    semaphore it then cannot find. A feeder that ends here ran nothing of the kind (this process still
    holds its queues); one still blocked on a full pipe after ``timeout`` stays blocked and holds its
    semaphores to the end, where the exit handler releases them in the main thread."""
    deadline = time.monotonic() + timeout
    for shared in queues:
        shared.close()
        feeder = getattr(shared, "_thread", None)  # CPython's feeder thread (3.8 to 3.13), if started
        if isinstance(feeder, threading.Thread):
            feeder.join(max(0.0, deadline - time.monotonic()))
