"""The console scripts. Each imports its command with Ctrl-C held back and inside a guard, so that
Ctrl-C while the heavy libraries load (torch and pybullet take about a second) is one line and exit
code 130, as it is once the command runs, never a traceback.

This is a package of its own, outside ``lanro``: a console script imports its entry module before
calling it, and importing anything inside ``lanro`` runs ``lanro/__init__.py`` (which loads gymnasium
to register the environments, Ctrl-C held back). A Ctrl-C held back there arrives as that import
ends, so it must end inside the guard below, never in the console script's own import line."""

from __future__ import annotations

import importlib
import sys

# lanro.commands.EXIT_INTERRUPTED, the shell's code for SIGINT; it cannot be imported before the guard
EXIT_INTERRUPTED = 130


def _run(prog: str, module: str) -> int:
    try:
        # importing the package holds Ctrl-C back while gymnasium loads, and so does this block while
        # the command's libraries load (it arrives right after): an interrupt inside numpy's or
        # torch's C initialisation would leave them half-initialised and fail with another error than
        # KeyboardInterrupt
        from lanro.stopping import signals_deferred

        with signals_deferred():
            command = importlib.import_module(module)
        return command.main()
    except KeyboardInterrupt:  # on import, or before the command's own handling began
        print(f"{prog}: interrupted; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED


def collect() -> int:
    """``lanro-collect``."""
    return _run("lanro-collect", "lanro.collect.cli")


def data() -> int:
    """``lanro-data``."""
    return _run("lanro-data", "lanro.datasets.cli")


def relabel() -> int:
    """``lanro-relabel``."""
    return _run("lanro-relabel", "lanro.relabel.cli")


def train() -> int:
    """``lanro-train``."""
    return _run("lanro-train", "lanro.train.cli")


def evaluate() -> int:
    """``lanro-eval``."""
    return _run("lanro-eval", "lanro.eval.cli")


def demo() -> int:
    """``lanro-demo``."""
    return _run("lanro-demo", "lanro.demo")
