"""Hashes that bind files to the record describing them: the SHA-256 of a file, of every file under a
directory, and a seal over a JSON record (the hash of its canonical form), used by datasets, training
checkpoints and model directories to refuse content that changed after it was written."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path

CHUNK = 1 << 22
SEAL_KEY = "seal"


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(CHUNK):
            digest.update(block)
    return digest.hexdigest()


def records_of(root: Path, names: Iterable[str]) -> dict[str, dict]:
    """``{relative path: {"sha256", "bytes"}}`` for the files ``names`` under ``root``."""
    return {
        name: {"sha256": file_sha256(root / name), "bytes": (root / name).stat().st_size} for name in names
    }


def tree_files(root: Path, skip: tuple[str, ...] = ()) -> list[str]:
    """Every file under ``root`` (relative, sorted), without the relative paths in ``skip``."""
    return sorted(
        path.relative_to(root).as_posix()
        for path in root.rglob("*")
        if (path.is_file() or path.is_symlink()) and path.relative_to(root).as_posix() not in skip
    )


def matches(root: Path, name: str, record: dict) -> bool:
    """Whether the file ``name`` under ``root`` has its recorded size and SHA-256."""
    path = root / name
    try:
        return path.stat().st_size == record["bytes"] and file_sha256(path) == record["sha256"]
    except (OSError, KeyError, TypeError):
        return False


def seal_of(record: dict) -> str:
    """Hex SHA-256 of ``record`` without its seal, in canonical JSON."""
    body = {key: value for key, value in record.items() if key != SEAL_KEY}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def sealed(record: dict) -> dict:
    """``record`` with its seal added."""
    return {**record, SEAL_KEY: seal_of(record)}


def is_sealed(record: object) -> bool:
    """Whether ``record`` is a JSON object carrying a seal that matches its content."""
    return isinstance(record, dict) and record.get(SEAL_KEY) == seal_of(record)
