"""After a command has handled Ctrl-C, its process ends at once and with the command's own exit code:
nothing the interpreter does on its way out turns 130 into "killed by SIGINT" or waits forever."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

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


def test_stopped_workers_do_not_hold_the_exit_for_data_nobody_reads(tmp_path):
    """A payload larger than a pipe, still queued for a worker that was stopped, would keep the
    queue's feeder thread writing forever, and the interpreter waits for it at exit: the process must
    end within seconds of stopping its workers."""
    done = run_module(
        tmp_path / "stopped_workers.py",
        """
        import multiprocessing as mp
        import os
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
            tasks.put("first")
            tasks.put(b"x" * (4 << 20))  # 4 MiB: more than a pipe holds, so the feeder blocks
            time.sleep(2.0)
            stop_workers([process], interrupted=True, queues=[tasks, results])
            print("stopped", flush=True)
        """,
        timeout=60.0,
    )
    assert done.returncode == 0 and done.stdout.strip() == "stopped", (done.returncode, done.stderr)
