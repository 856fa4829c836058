"""Shards: blocks of consecutive episodes, each saved atomically, so an interrupted collection resumes
without duplicating or losing episodes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lanro.datasets.episode import EpisodeRecord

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


def shard_path(directory: Path, first: int) -> Path:
    """File of the shard that starts at episode ``first``."""
    return directory / f"shard-{first:09d}.npz"


def save_shard(path: Path, records: list[EpisodeRecord]) -> None:
    """Write the episodes of one shard (no pickles), via a temporary file renamed into place."""
    payload: dict[str, np.ndarray] = {
        name: np.concatenate([getattr(r, name) for r in records]) for name in ARRAY_FIELDS
    }
    payload["lengths"] = np.array([r.length for r in records], dtype=np.int64)
    payload["seeds"] = np.array([r.seed for r in records], dtype=np.int64)
    payload["instructions"] = np.array([r.instruction for r in records], dtype=np.str_)
    payload["instruction_tokens"] = np.stack([r.instruction_tokens for r in records])
    payload["hindsight_instructions"] = np.array([r.hindsight_instruction for r in records], dtype=np.str_)
    cameras = sorted(records[0].images)
    for camera in cameras:
        payload[f"image:{camera}"] = np.concatenate([r.images[camera] for r in records])
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")  # not *.npz: never mistaken for a shard
    with open(tmp, "wb") as handle:
        np.savez(handle, **payload)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def load_shard(path: Path) -> list[EpisodeRecord]:
    """Read a shard back as episode records."""
    with np.load(path, allow_pickle=False) as data:
        bounds = np.concatenate([[0], np.cumsum(data["lengths"])])
        arrays = {name: data[name] for name in ARRAY_FIELDS}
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
