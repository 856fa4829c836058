"""Merge datasets collected separately (e.g. on different machines) into one new dataset."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

from lanro import __version__
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter

MUST_AGREE = ("env_id", "mode", "num_objects", "vocabulary", "observation_size")


def check_compatible(datasets: list[LanroDataset]) -> None:
    """Raise DatasetError naming the first property on which the datasets differ."""
    if len(datasets) < 2:
        raise DatasetError("merge needs at least two datasets")
    first = datasets[0]
    for other in datasets[1:]:
        if other.features != first.features:
            differing = sorted(set(first.features) ^ set(other.features)) or [
                k for k in first.features if first.features[k] != other.features.get(k)
            ]
            raise DatasetError(
                f"cannot merge {first.path} and {other.path}: their features differ ({differing})"
            )
        for key in MUST_AGREE:
            if first.content.get(key) != other.content.get(key):
                raise DatasetError(
                    f"cannot merge {first.path} and {other.path}: {key} differs "
                    f"({first.content.get(key)!r} vs {other.content.get(key)!r})"
                )
    fingerprints = [d.fingerprint for d in datasets]
    if len(set(fingerprints)) != len(fingerprints):
        raise DatasetError("the same dataset is given twice (equal fingerprints): merge distinct datasets")


def merge(datasets: list[LanroDataset], out: str | Path, overwrite: bool = False) -> Path:
    """Write the episodes of every dataset, in the given order, as a new dataset at ``out``."""
    check_compatible(datasets)
    first = datasets[0]
    content = {key: first.content[key] for key in (*MUST_AGREE, "env_kwargs") if key in first.content}
    content["source"] = {"kind": "merge"}
    content["parents"] = [{"name": d.name, "fingerprint": d.fingerprint, "how": "merge"} for d in datasets]
    metadata = {
        "content": content,
        "created": {
            "tool": f"lanro {__version__}",
            "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "command": "lanro-data merge",
        },
    }
    with DatasetWriter(out, first.shapes, metadata, overwrite=overwrite) as writer:
        for dataset in datasets:
            for index in range(dataset.num_episodes):
                writer.add(dataset.episode(index, images=True))
        return writer.close()
