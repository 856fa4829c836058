"""Running a command's ``main`` in the test process and getting its exit code, whether the command
returned it or argparse exited with it (bad arguments)."""

from __future__ import annotations

from collections.abc import Callable


def exit_code(main: Callable[[list[str]], int], argv: list) -> int:
    """``main(argv)``'s exit code (arguments are turned into strings)."""
    try:
        return main([str(a) for a in argv])
    except SystemExit as stop:
        return int(stop.code or 0)
