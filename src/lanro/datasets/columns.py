"""The mapping between an :class:`EpisodeRecord` and the per-frame feature columns, both ways."""

from __future__ import annotations

import io

import numpy as np

from lanro.datasets import schema as s
from lanro.datasets.episode import EpisodeRecord

# EpisodeRecord attribute for every per-frame array feature (images and instruction handled apart).
OBJECT_FIELDS = {s.ACHIEVED_OBJECTS: "achieved_objects", s.WRONG_OBJECT: "wrong_objects"}
RECORD_FIELDS = {
    s.STATE: "states",
    s.ACTION: "actions",
    s.REWARD: "rewards",
    s.DONE: "terminated",
    s.TRUNCATED: "truncated",
    s.SUCCESS: "success",
    s.NEXT_STATE: "next_states",
    s.WRONG_CONTACT: "wrong_contact",
    s.HINDSIGHT: "hindsight",
    s.HINDSIGHT_INSTRUCTION: "hindsight_tokens",
}


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 frame (fast compression: datasets are written once, read often)."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", compress_level=1)
    return buffer.getvalue()


def decode_png(blob: bytes) -> np.ndarray:
    """The (H, W, 3) uint8 frame stored in PNG bytes."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(blob)).convert("RGB"))


def record_columns(record: EpisodeRecord, features: dict[str, dict]) -> dict[str, np.ndarray | list[bytes]]:
    """Every user feature column of one episode (defaults excluded), typed as the features declare."""
    columns: dict[str, np.ndarray | list[bytes]] = {}
    for name, feature in features.items():
        if name in s.DEFAULT_FEATURES:
            continue
        if feature["dtype"] == "image":
            frames = record.images.get(name[len(s.IMAGE_PREFIX) :])
            if frames is None:
                raise ValueError(f"episode with seed {record.seed} has no frames for camera {name!r}")
            columns[name] = [encode_png(frame) for frame in frames]
            continue
        if name == s.INSTRUCTION:
            values = np.broadcast_to(
                record.instruction_tokens, (record.length, len(record.instruction_tokens))
            )
        elif name in s.RELABEL_FEATURES:
            values = _provenance(record, name)
        elif name in OBJECT_FIELDS:
            values = getattr(record, OBJECT_FIELDS[name])
            if values is None:
                raise ValueError(
                    f"episode with seed {record.seed} does not record the objects it achieved and "
                    f"touched ({name}): write it with Shapes(objects=False)"
                )
        else:
            values = getattr(record, RECORD_FIELDS[name])
        columns[name] = np.ascontiguousarray(values, dtype=feature["dtype"])
    return columns


def _provenance(record: EpisodeRecord, name: str) -> np.ndarray:
    if record.method not in s.METHODS:
        raise ValueError(f"unknown relabel method {record.method!r}: expected one of {s.METHODS}")
    if name == s.RELABEL_METHOD:
        return np.full(record.length, s.METHODS.index(record.method), dtype=np.int64)
    if name == s.RELABEL_SOURCE_EPISODE:
        return np.full(record.length, record.source_episode, dtype=np.int64)
    if record.source_steps is None:
        return np.full(record.length, -1, dtype=np.int64)
    if len(record.source_steps) != record.length:
        raise ValueError(f"source_steps has {len(record.source_steps)} entries for {record.length} frames")
    return np.asarray(record.source_steps, dtype=np.int64)


def columns_record(
    columns: dict[str, np.ndarray], task: str, seed: int, hindsight_text: str
) -> EpisodeRecord:
    """Rebuild an :class:`EpisodeRecord` from one episode's columns (images left encoded out)."""
    fields = {attr: np.asarray(columns[name]) for name, attr in RECORD_FIELDS.items()}
    provenance = {}
    if s.RELABEL_METHOD in columns:
        provenance = {
            "method": s.METHODS[int(columns[s.RELABEL_METHOD][0])],
            "source_episode": int(columns[s.RELABEL_SOURCE_EPISODE][0]),
            "source_steps": np.asarray(columns[s.RELABEL_SOURCE_STEP], dtype=np.int64),
        }
    objects = (
        {
            "achieved_objects": np.asarray(columns[s.ACHIEVED_OBJECTS], dtype=np.uint8),
            "wrong_objects": np.asarray(columns[s.WRONG_OBJECT], dtype=np.int8),
        }
        if s.ACHIEVED_OBJECTS in columns
        else {}
    )
    return EpisodeRecord(
        seed=seed,
        instruction=task,
        instruction_tokens=np.asarray(columns[s.INSTRUCTION][0], dtype=np.int64),
        hindsight_instruction=hindsight_text,
        **fields,
        **provenance,
        **objects,
    )
