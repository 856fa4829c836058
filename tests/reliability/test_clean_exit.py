"""Ctrl-C where threads and the interpreter's own machinery are involved: a held-back interrupt waits
for the end of its block whichever thread the kernel gave it to, and after a command has handled its
stop, the process ends at once and with the command's own exit code (nothing on the way out turns 130
into "killed by SIGINT" or waits forever)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from lanro.stopping import signals_deferred

ENV = {**os.environ, "LANRO_NO_PROGRESS": "1"}


def run_module(path: Path, source: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``source`` as ``python -m`` runs a command's module, in a fresh interpreter (a script's
    ``sys.exit`` takes another way out of CPython, which does not look at the interrupt flag)."""
    path.write_text(textwrap.dedent(source))
    env = {**ENV, "PYTHONPATH": os.pathsep.join(filter(None, [str(path.parent), ENV.get("PYTHONPATH")]))}
    return subprocess.run(
        [sys.executable, "-m", path.stem], capture_output=True, text=True, timeout=timeout, env=env
    )


def test_an_interrupt_swallowed_inside_exec_still_exits_130(tmp_path):
    """Ctrl-C landing inside ``exec`` of source text (as ``dataclasses`` builds its methods) and caught
    there marks the interpreter as having an unhandled interrupt; the command's handled stop clears
    that, so the process exits 130 instead of killing itself with SIGINT (-2)."""
    done = run_module(
        tmp_path / "interrupted_command.py",
        """
        import sys
        from lanro.commands import run_command

        def body() -> int:
            try:
                exec("raise KeyboardInterrupt")  # where a library swallowed the first interrupt
            except KeyboardInterrupt:
                pass
            raise KeyboardInterrupt  # the recorded stop, raised again at the next step

        if __name__ == "__main__":
            sys.exit(run_command("lanro-test", body))
        """,
    )
    assert done.returncode == 130, (done.returncode, done.stderr)
    assert done.stderr.strip() == "lanro-test: interrupted; nothing was written", done.stderr


STOPPED_WORKER = """
import multiprocessing as mp
import os
import threading
import time

from lanro.runtime.worker_loop import serve, start_workers, stop_workers

def busy(task) -> None:
    time.sleep(3600)  # never takes the next task

def worker(tasks, results, parent) -> None:
    serve(tasks, results, parent, busy)

if __name__ == "__main__":
    context = mp.get_context("spawn")
    tasks, results = context.Queue(), context.Queue()
    process = context.Process(target=worker, args=(tasks, results, os.getpid()), daemon=True)
    start_workers([process])
    tasks.put("first")  # starts this process's feeder thread for the task queue
    {more}
    time.sleep(1.0)
    stop_workers([process], interrupted=True, queues=[tasks, results])
    print("stopped", threading.active_count(), flush=True)
"""


def test_stopped_workers_do_not_hold_the_exit_for_data_nobody_reads(tmp_path):
    """A payload larger than a pipe, still queued for a worker that was stopped, would keep the
    queue's feeder thread writing forever, and the interpreter waits for it at exit: the process must
    end within seconds of stopping its workers."""
    more = 'tasks.put(b"x" * (4 << 20))  # 4 MiB: more than a pipe holds, so the feeder blocks'
    done = run_module(tmp_path / "stopped_workers.py", STOPPED_WORKER.format(more=more), timeout=60.0)
    assert done.returncode == 0 and done.stdout.startswith("stopped"), (done.returncode, done.stderr)


def test_stopping_workers_leaves_no_feeder_thread_to_run_at_the_exit(tmp_path):
    """A queue's feeder thread holds the last references to its semaphores once the command drops the
    queue. One that ends only as the interpreter shuts down is cut off inside their finaliser, after
    the unlink and before the resource tracker is told, and the tracker then warns of a leaked
    semaphore it cannot find (seen after a process-group Ctrl-C of a collection, about one run in 40).
    So stopped workers' queues are closed and their idle feeder threads have ended when
    ``stop_workers`` returns: only the main thread is left."""
    done = run_module(tmp_path / "stopped_feeders.py", STOPPED_WORKER.format(more="pass"))
    assert done.returncode == 0 and done.stdout.strip() == "stopped 1", (done.stdout, done.stderr)


def test_a_signal_taken_by_another_thread_still_waits_for_the_end_of_a_deferred_block():
    """While another thread leaves SIGINT unblocked (as a progress bar's monitor thread does), the
    kernel hands it that thread, and CPython would run the handler inside the block all the same: the
    interrupt must still come only after the block, once."""
    stop = threading.Event()
    bystander = threading.Thread(target=stop.wait, daemon=True)
    bystander.start()
    steps = []
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_deferred():
                os.kill(os.getpid(), signal.SIGINT)
                for step in range(20):
                    time.sleep(0.01)  # an interrupt not held back lands here
                    steps.append(step)
            steps.append("after")  # never reached: the interrupt comes right after the block
        steps.append("raised")
        time.sleep(0.1)  # and only once: a second one would land here
    finally:
        signal.signal(signal.SIGINT, previous)
        stop.set()
    assert steps == [*range(20), "raised"]
    assert signal.getsignal(signal.SIGINT) is previous
