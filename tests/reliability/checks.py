"""How the reliability suite judges an outcome: the exit code, exactly one line on stderr naming the
problem, no traceback; and helpers to compare directories before and after a command."""

from __future__ import annotations

import hashlib
from pathlib import Path

from tests.cli import exit_code

NOISE = ("pybullet build time",)


def error_lines(err: str) -> list[str]:
    """The lines a command wrote to stderr, without the physics library's banner."""
    return [line for line in err.splitlines() if line.strip() and not line.startswith(NOISE)]


def refused(capsys, main, argv: list, code: int, fragment: str) -> str:
    """Run ``main(argv)``; assert exit ``code`` and a single stderr line containing ``fragment``."""
    capsys.readouterr()
    got = exit_code(main, argv)
    err = capsys.readouterr().err
    lines = error_lines(err)
    assert "Traceback" not in err, err
    assert got == code, f"exit {got}, expected {code}: {err}"
    assert len(lines) == 1, f"expected one line, got: {err}"
    assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


def snapshot(path: Path) -> dict[str, str]:
    """Every file under ``path`` with the SHA-256 of its bytes (to prove nothing was changed)."""
    if not path.exists():
        return {}
    if path.is_file():
        return {".": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {
        p.relative_to(path).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def hidden_leftovers(directory: Path) -> list[str]:
    """Hidden temporary entries (``.NAME.writing-*``, ``.NAME.partial``, locks) left in a directory."""
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))
