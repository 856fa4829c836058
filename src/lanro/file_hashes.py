"""Hashes that bind files to the record describing them: the digest of a file, of every file under a
directory, and a seal over a JSON record (the SHA-256 of its canonical form), used by datasets, training
checkpoints, model directories and collection shards to refuse content that changed after it was
written.

A file's digest is a SHA-256 tree of depth one: the SHA-256 of its size and of the SHA-256 of each
16 MiB block, the blocks hashed by two threads at once (``hashlib`` releases the GIL), so checking a
large data file takes about half the time of one SHA-256 pass on two cores."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

BLOCK = 1 << 24
HASH_THREADS = 2
SEAL_KEY = "seal"
DIGEST_KEY = "sha256_tree"


def _block_digest(descriptor: int, offset: int, size: int) -> bytes:
    return hashlib.sha256(os.pread(descriptor, size, offset)).digest()


def file_digest(path: Path) -> str:
    """Hex digest of a file: SHA-256 over its size and the SHA-256 of each 16 MiB block."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        size = os.fstat(descriptor).st_size
        offsets = range(0, size, BLOCK)
        if len(offsets) <= 1:
            blocks = [_block_digest(descriptor, 0, size)]
        else:
            with ThreadPoolExecutor(max_workers=HASH_THREADS) as pool:
                blocks = list(pool.map(lambda offset: _block_digest(descriptor, offset, BLOCK), offsets))
    finally:
        os.close(descriptor)
    tree = hashlib.sha256(size.to_bytes(8, "little"))
    for block in blocks:
        tree.update(block)
    return tree.hexdigest()


def records_of(root: Path, names: Iterable[str]) -> dict[str, dict]:
    """``{relative path: {"sha256_tree", "bytes"}}`` for the files ``names`` under ``root``."""
    return {
        name: {DIGEST_KEY: file_digest(root / name), "bytes": (root / name).stat().st_size} for name in names
    }


def tree_files(root: Path, skip: tuple[str, ...] = ()) -> list[str]:
    """Every file under ``root`` (relative, sorted), without the relative paths in ``skip``."""
    return sorted(
        path.relative_to(root).as_posix()
        for path in root.rglob("*")
        if (path.is_file() or path.is_symlink()) and path.relative_to(root).as_posix() not in skip
    )


def matches(root: Path, name: str, record: dict) -> bool:
    """Whether the file ``name`` under ``root`` has its recorded size and digest."""
    path = root / name
    try:
        return path.stat().st_size == record["bytes"] and file_digest(path) == record[DIGEST_KEY]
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


def record_problem(record: object, where: Path, form: str, version: int, what: str) -> str | None:
    """Why the JSON ``record`` of a saved ``what`` (a model, a policy) at ``where`` cannot be trusted
    (not of format ``form``, another version, or edited after saving), or None when it can."""
    if not isinstance(record, dict) or record.get("format") != form:
        return f"{where} is not a {form} checkpoint"
    if record.get("format_version") != version:
        return (
            f"{where} is a version-{record.get('format_version')} {form} checkpoint, this toolkit reads "
            f"version {version} (sealed): save the {what} again with this version"
        )
    if not is_sealed(record):
        return (
            f"{where} was edited after the {what} was saved (its seal does not match): what it records "
            f"cannot be trusted; restore the file or save the {what} again"
        )
    return None
