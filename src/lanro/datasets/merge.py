"""Merge datasets collected separately (e.g. on different machines) into one new dataset."""

from __future__ import annotations

from pathlib import Path

from lanro.datasets.errors import DatasetError
from lanro.datasets.provenance import check_compatible, check_disjoint, dataset_metadata, parent
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter


def check_mergeable(datasets: list[LanroDataset]) -> None:
    """Raise DatasetError unless the datasets can be merged: compatible environments
    (:func:`lanro.datasets.provenance.check_compatible`, which names a differing mode), the same
    features, none given twice or holding another's episodes."""
    if len(datasets) < 2:
        raise DatasetError("merge needs at least two datasets")
    check_compatible(datasets, "merge")
    first = datasets[0]
    for other in datasets[1:]:
        if other.features != first.features:
            differing = sorted(set(first.features) ^ set(other.features)) or [
                k for k in first.features if first.features[k] != other.features.get(k)
            ]
            raise DatasetError(
                f"cannot merge {first.path} and {other.path}: their features differ ({differing})"
            )
    fingerprints = [d.fingerprint for d in datasets]
    if len(set(fingerprints)) != len(fingerprints):
        raise DatasetError("the same dataset is given twice (equal fingerprints): merge distinct datasets")
    check_disjoint(datasets, "merge")


def merge(datasets: list[LanroDataset], out: str | Path, overwrite: bool = False) -> Path:
    """Write the episodes of every dataset, in the given order, as a new dataset at ``out``."""
    check_mergeable(datasets)
    first = datasets[0]
    environments = [d.environment for d in datasets]
    source: dict = {"kind": "merge"}
    settings = [(e.env_id, e.env_kwargs) for e in environments]
    if any(setting != settings[0] for setting in settings):
        # e.g. with and without the expert signal: each part's own settings, in order
        source["environments"] = [{"env_id": e.env_id, "env_kwargs": e.env_kwargs} for e in environments]
    parents = [parent(d, "merge") for d in datasets]
    metadata = dataset_metadata(environments[0], source, "lanro-data merge", parents)
    with DatasetWriter(out, first.shapes, metadata, overwrite=overwrite) as writer:
        for dataset in datasets:
            for index in range(dataset.num_episodes):
                writer.add(dataset.episode(index, images=True))
        return writer.close()
