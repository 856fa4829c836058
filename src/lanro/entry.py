"""The console scripts. Each imports its command inside a guard, so that Ctrl-C while the heavy
libraries load (torch and pybullet take about a second) is one line and exit code 130, as it is once
the command runs, never a traceback."""

from __future__ import annotations

import importlib
import sys

from lanro.commands import EXIT_INTERRUPTED


def _run(prog: str, module: str) -> int:
    try:
        return importlib.import_module(module).main()
    except KeyboardInterrupt:  # while importing, or before the command's own handling began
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
