"""The console scripts. Each imports its command with Ctrl-C held back and inside a guard, so that
Ctrl-C while the heavy libraries load (torch and pybullet take about a second) is one line and exit
code 130, as it is once the command runs, never a traceback."""

from __future__ import annotations

import importlib
import sys

from lanro.atomic import signals_deferred
from lanro.commands import EXIT_INTERRUPTED


def _run(prog: str, module: str) -> int:
    try:
        # Ctrl-C is held back while the libraries load (it arrives right after): an interrupt inside
        # numpy's or torch's C initialisation would leave them half-initialised and fail with another
        # error than KeyboardInterrupt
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
