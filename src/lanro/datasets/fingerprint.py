"""Content fingerprints: a dataset's identity is a hash of what it holds, never of how it was written.

The same episodes and content metadata give the same fingerprint whatever the number of workers,
interruptions, file layout, parquet library version or time of writing.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable

import numpy as np
import pyarrow as pa

from lanro.datasets import schema as s

FINGERPRINT_LENGTH = 16  # hex characters shown to users and stored in metadata


def episode_digest(task: str, columns: Iterable[tuple[str, np.ndarray | list[bytes]]]) -> bytes:
    """SHA-256 of one episode: its task string and every frame column (name, canonical bytes)."""
    digest = hashlib.sha256(task.encode())
    for name, values in columns:
        digest.update(name.encode())
        if isinstance(values, np.ndarray):
            digest.update(np.ascontiguousarray(values).tobytes())
        else:  # encoded images
            for blob in values:
                digest.update(len(blob).to_bytes(8, "little"))
                digest.update(blob)
    return digest.digest()


def dataset_fingerprint(content: dict, episode_digests: Iterable[bytes], episode_facts: bytes) -> str:
    """Hash of the content metadata, the ordered episode digests and the per-episode facts."""
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, separators=(",", ":")).encode())
    for item in episode_digests:
        digest.update(item)
    digest.update(episode_facts)
    return digest.hexdigest()[:FINGERPRINT_LENGTH]


def facts_bytes(table: pa.Table) -> bytes:
    """Canonical bytes of the facts table, for the fingerprint."""
    parts = []
    for name in s.EPISODE_COLUMNS:
        values = table.column(name).to_pylist()
        if name in s.EPISODE_TEXT_COLUMNS:
            parts.append("\0".join(values).encode())
        else:
            parts.append(np.asarray(values, dtype=np.int64).tobytes())
    return b"".join(parts)
