"""Shards: blocks of consecutive episodes, each saved atomically with the digest of its file beside it
(``shard-N.npz.sha256``, the SHA-256 tree of :mod:`lanro.file_hashes`), so an interrupted collection
resumes without duplicating or losing episodes, and a shard that was damaged or edited in between is
found and rolled out again instead of being written into the dataset."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.file_hashes import file_digest

ARRAY_FIELDS = (
    "states",
    "next_states",
    "actions",
    "rewards",
    "terminated",
    "truncated",
    "success",
    "wrong_contact",
    "hindsight",
    "hindsight_tokens",
)
# Saved when every record of the shard carries them (rollouts do); a shard without them loads with None.
OPTIONAL_FIELDS = ("achieved_objects", "wrong_objects")


def shard_path(directory: Path, first: int) -> Path:
    """File of the shard that starts at episode ``first``."""
    return directory / f"shard-{first:09d}.npz"


def save_shard(path: Path, records: list[EpisodeRecord]) -> None:
    """Write the episodes of one shard (no pickles), via a temporary file renamed into place."""
    payload: dict[str, np.ndarray] = {
        name: np.concatenate([getattr(r, name) for r in records]) for name in ARRAY_FIELDS
    }
    for name in OPTIONAL_FIELDS:
        if all(getattr(r, name) is not None for r in records):
            payload[name] = np.concatenate([getattr(r, name) for r in records])
    payload["lengths"] = np.array([r.length for r in records], dtype=np.int64)
    payload["seeds"] = np.array([r.seed for r in records], dtype=np.int64)
    payload["instructions"] = np.array([r.instruction for r in records], dtype=np.str_)
    payload["instruction_tokens"] = np.stack([r.instruction_tokens for r in records])
    payload["hindsight_instructions"] = np.array([r.hindsight_instruction for r in records], dtype=np.str_)
    cameras = sorted(records[0].images)
    for camera in cameras:
        payload[f"image:{camera}"] = np.concatenate([r.images[camera] for r in records])
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")  # not *.npz: never mistaken for a shard
    checksum = checksum_path(path)
    checksum_tmp = checksum.with_name(f"{checksum.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as handle:
            np.savez(handle, **payload)
            handle.flush()
            os.fsync(handle.fileno())
        checksum_tmp.write_text(_sha256(tmp) + "\n")
        checksum.unlink(missing_ok=True)  # the old checksum never vouches for the new file
        os.replace(tmp, path)
        os.replace(checksum_tmp, checksum)
    except BaseException:
        tmp.unlink(missing_ok=True)
        checksum_tmp.unlink(missing_ok=True)
        raise


def checksum_path(path: Path) -> Path:
    """Where the SHA-256 of shard ``path`` is kept."""
    return path.with_name(path.name + ".sha256")


def _sha256(path: Path) -> str:
    return file_digest(path)


def shard_is_intact(path: Path) -> bool:
    """Whether the shard exists, was saved completely and still has the bytes it was saved with."""
    checksum = checksum_path(path)
    if not path.is_file() or not checksum.is_file():
        return False
    try:
        return checksum.read_text().strip() == _sha256(path)
    except (OSError, UnicodeDecodeError):
        return False


def shard_has_objects(path: Path) -> bool:
    """Whether a saved shard records the objects each step achieved and touched (shards saved before
    those fields existed do not)."""
    with np.load(path, allow_pickle=False) as data:
        return all(name in data.files for name in OPTIONAL_FIELDS)


class ShardDamaged(DatasetError):
    """A saved shard no longer matches its checksum."""


def load_shard(path: Path) -> list[EpisodeRecord]:
    """Read a shard back as episode records (``ShardDamaged`` if its bytes changed since saving)."""
    if not shard_is_intact(path):
        raise ShardDamaged(
            f"{path} was damaged or modified after it was saved: rerun with --resume to roll it out again"
        )
    with np.load(path, allow_pickle=False) as data:
        bounds = np.concatenate([[0], np.cumsum(data["lengths"])])
        arrays = {name: data[name] for name in ARRAY_FIELDS + OPTIONAL_FIELDS if name in data.files}
        images = {key.split(":", 1)[1]: data[key] for key in data.files if key.startswith("image:")}
        records = []
        for i, seed in enumerate(data["seeds"]):
            start, stop = bounds[i], bounds[i + 1]
            records.append(
                EpisodeRecord(
                    seed=int(seed),
                    instruction=str(data["instructions"][i]),
                    instruction_tokens=data["instruction_tokens"][i],
                    hindsight_instruction=str(data["hindsight_instructions"][i]),
                    images={name: frames[start:stop] for name, frames in images.items()},
                    **{name: values[start:stop] for name, values in arrays.items()},
                )
            )
    return records
