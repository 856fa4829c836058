"""Export a dataset to Minari's HDF5 layout (minari 0.5.x), for Minari and d3rlpy users.

Layout: ``<root>/<namespace>/<name>-v<N>/data/{main_data.hdf5, metadata.json}``; one group
``episode_<i>`` per episode with ``observations/{observation, instruction}`` (T + 1 rows),
``actions``, ``rewards``, ``terminations``, ``truncations`` (T rows) and ``infos/`` (T + 1 rows).
No env spec is written, so loading never needs this package; spaces are stored in Minari's JSON form.

The HDF5 file is built in memory and written to disk with plain file I/O: the HDF5 library crashes the
process when its own writes hit a full disk, while a plain write fails with an error the command
reports. The free space is checked before anything is written, and the dataset id can only name a
directory inside the export root.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import uuid
from pathlib import Path

import h5py
import numpy as np

from lanro import locking
from lanro.atomic import clean_leftovers, temporary_sibling
from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset

MINARI_VERSION = "0.5.4"
OBSERVATION_BOUND = 240.0
DATASET_ID = re.compile(r"^([\w.-]+/)*[\w.-]+-v\d+$")
SPACE_MARGIN = 1 << 20  # bytes beyond the HDF5 file: metadata, directory entries


def _box(shape: int, low: float, high: float, dtype: str) -> dict:
    return {"type": "Box", "dtype": dtype, "shape": [shape], "low": [low] * shape, "high": [high] * shape}


def spaces_json(dataset: LanroDataset) -> tuple[str, str]:
    """Minari's serialisation of the observation (Dict) and action (Box) spaces."""
    vocabulary = len(dataset.vocabulary)
    tokens = dataset.shapes.instruction
    observation = {
        "type": "Dict",
        "subspaces": {
            "observation": _box(dataset.shapes.state, -OBSERVATION_BOUND, OBSERVATION_BOUND, "float32"),
            "instruction": {
                "type": "MultiDiscrete",
                "dtype": "int64",
                "nvec": [vocabulary] * tokens,
                "start": [0] * tokens,
            },
        },
    }
    return json.dumps(observation), json.dumps(_box(dataset.shapes.action, -1.0, 1.0, "float32"))


def check_dataset_id(dataset_id: str, root: Path, name: str) -> Path:
    """The directory of Minari id ``dataset_id`` under ``root``; a DatasetError for an id that is not
    ``namespace/name-v<version>`` or that would lead outside ``root``."""
    parts = dataset_id.split("/")
    if not DATASET_ID.match(dataset_id) or any(
        part in ("", ".", "..") or part.startswith(".") for part in parts
    ):
        raise DatasetError(
            f"minari dataset id {dataset_id!r} must be 'namespace/name-v<version>' (letters, digits, '.', "
            f"'-', '_'; no '..'), e.g. 'lanro/{name}-v0'"
        )
    target = root / dataset_id
    if root.resolve() not in target.resolve().parents:
        raise DatasetError(f"minari dataset id {dataset_id!r} leads outside --out {root}: choose another id")
    return target


def hdf5_image(dataset: LanroDataset) -> bytes:
    """The bytes of Minari's ``main_data.hdf5`` for ``dataset``, built in memory."""
    columns = dataset.transitions()
    hindsight = dataset.column(s.HINDSIGHT)
    wrong = dataset.column(s.WRONG_CONTACT)
    bounds = dataset.episode_bounds
    with h5py.File(
        f"in-memory-{uuid.uuid4().hex}.hdf5", "w", driver="core", backing_store=False, track_order=True
    ) as handle:
        for index in range(dataset.num_episodes):
            start, stop = bounds[index], bounds[index + 1]
            steps = stop - start
            group = handle.create_group(f"episode_{index}")
            group.attrs["id"] = np.int64(index)
            group.attrs["total_steps"] = np.int64(steps)
            group.attrs["seed"] = np.int64(dataset.episodes["seed"][index])
            rewards = columns["reward"][start:stop].astype(np.float64)
            group.attrs.update(
                {
                    "rewards_sum": rewards.sum(),
                    "rewards_mean": rewards.mean(),
                    "rewards_std": rewards.std(),
                    "rewards_min": rewards.min(),
                    "rewards_max": rewards.max(),
                }
            )
            observations = group.create_group("observations")
            states = np.concatenate([columns["state"][start:stop], columns["next_state"][stop - 1 : stop]])
            observations.create_dataset("observation", data=states)
            instruction = columns["instruction"][start:stop]
            observations.create_dataset("instruction", data=np.concatenate([instruction, instruction[-1:]]))
            group.create_dataset("actions", data=columns["action"][start:stop])
            group.create_dataset("rewards", data=rewards)
            group.create_dataset("terminations", data=columns["terminated"][start:stop])
            group.create_dataset("truncations", data=columns["truncated"][start:stop])
            infos = group.create_group("infos")
            for name, values in (
                ("is_success", columns["success"]),
                ("wrong_object_contact", wrong),
                ("hindsight", hindsight),
            ):
                infos.create_dataset(name, data=np.concatenate([[False], values[start:stop]]))
        handle.flush()
        return handle.id.get_file_image()


def export_minari(dataset: LanroDataset, root: str | Path, dataset_id: str) -> Path:
    """Write ``dataset`` as Minari dataset ``dataset_id`` under ``root``; return the dataset directory."""
    root = Path(root)
    target = check_dataset_id(dataset_id, root, dataset.name)
    if target.exists():
        raise DatasetError(
            f"{target} already exists: Minari datasets are never overwritten, choose another id"
        )
    image = hdf5_image(dataset)  # reads (and so verifies) the whole dataset before anything is created
    created = [folder for folder in (target.parent, *target.parent.parents) if not folder.exists()]
    try:
        with locking.exclusive(target, "a Minari export"):
            clean_leftovers(target)
            return _export(dataset, root, target, dataset_id, image)
    except BaseException:
        for folder in created:  # deepest first: the folders this export made, if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _export(dataset: LanroDataset, root: Path, target: Path, dataset_id: str, image: bytes) -> Path:
    if target.exists():
        raise DatasetError(
            f"{target} already exists: Minari datasets are never overwritten, choose another id"
        )
    free, needed = shutil.disk_usage(root).free, len(image) + SPACE_MARGIN
    if free < needed:
        raise DatasetError(
            f"{root} has {free / 1e6:.1f} MB free, the export needs {needed / 1e6:.1f} MB: "
            "free some disk space or choose another --out"
        )
    tmp = temporary_sibling(target)
    (tmp / "data").mkdir(parents=True)
    try:
        with open(tmp / "data" / "main_data.hdf5", "wb") as handle:
            handle.write(image)
            handle.flush()
            os.fsync(handle.fileno())
        observation_space, action_space = spaces_json(dataset)
        metadata = {
            "total_episodes": dataset.num_episodes,
            "total_steps": dataset.num_frames,
            "data_format": "hdf5",
            "jpeg_encoding": False,
            "observation_space": observation_space,
            "action_space": action_space,
            "dataset_id": dataset_id,
            "minari_version": MINARI_VERSION,
            "author": ["LANRO toolkit"],
            "algorithm_name": dataset.source.get("policy", "lanro"),
            "description": f"LANRO dataset {dataset.name} ({dataset.fingerprint}), "
            f"mode {dataset.environment.mode}; "
            f"instruction tokens index the vocabulary {dataset.vocabulary}",
            "code_permalink": "https://github.com/knowledgetechnologyuhh/lanro-gym",
            "dataset_size": round((tmp / "data" / "main_data.hdf5").stat().st_size / 1e6, 1),
        }
        (tmp / "data" / "metadata.json").write_text(json.dumps(metadata))
        target.parent.mkdir(parents=True, exist_ok=True)
        for depth in range(1, len(Path(dataset_id).parts)):
            namespace = root.joinpath(*Path(dataset_id).parts[:depth]) / "namespace_metadata.json"
            if not namespace.exists():
                namespace.write_text("{}")
        os.replace(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
