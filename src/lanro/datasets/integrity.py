"""What binds a dataset's files to its record: the digest (a SHA-256 tree) of every file, written into
``meta/lanro.json`` when the dataset is finalised, and a seal over ``meta/lanro.json`` itself.

Reading a dataset checks the seal and the metadata files at once, and each data file when its frames
are first loaded (about 2 GB/s on two cores, done in a second thread while the file is decoded), so
every edited, swapped, truncated, added or deleted file is found before its content is used.
This guards against damage and hand edits, not against a forger who recomputes the hashes.
"""

from __future__ import annotations

from pathlib import Path

from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.file_hashes import SEAL_KEY, is_sealed, matches, records_of, sealed, tree_files

__all__ = ["FILES_KEY", "SEAL_KEY", "sealed"]

FILES_KEY = "files"
COVERED = ("meta", "data")  # the folders a reader uses; anything else beside them is ignored


def dataset_files(root: Path) -> list[str]:
    """Every file under ``meta/`` and ``data/`` except ``meta/lanro.json``, as sorted relative paths."""
    return sorted(
        f"{folder}/{name}"
        for folder in COVERED
        if (root / folder).is_dir()
        for name in tree_files(root / folder)
        if f"{folder}/{name}" != s.LANRO_META_PATH
    )


def file_records(root: Path) -> dict[str, dict]:
    """``{relative path: {"sha256_tree", "bytes"}}`` for every file of the dataset at ``root``."""
    return records_of(root, dataset_files(root))


def check_seal(meta: dict, where: Path) -> None:
    """Raise DatasetError unless ``meta`` carries a seal that matches its content."""
    if not is_sealed(meta):
        raise DatasetError(
            f"{where} was edited or damaged after the dataset was written (its seal does not match): "
            "re-create the dataset, or restore the original file"
        )


def check_file_list(root: Path, files: dict[str, dict]) -> None:
    """Raise DatasetError if a recorded file is missing or the directory holds a file not recorded."""
    present = set(dataset_files(root))
    missing = sorted(set(files) - present)
    if missing:
        raise DatasetError(f"{root / missing[0]} is missing: the dataset is damaged, re-create it")
    extra = sorted(present - set(files))
    if extra:
        raise DatasetError(
            f"{root / extra[0]} is not part of the dataset as it was written: remove it, or re-create "
            "the dataset"
        )


def check_file(root: Path, name: str, record: dict) -> None:
    """Raise DatasetError unless the file ``name`` has its recorded size and digest."""
    path = root / name
    if not matches(root, name, record):
        raise DatasetError(
            f"{path} differs from the file the dataset was written with (its hash does not match "
            f"meta/lanro.json): the dataset was modified or damaged, re-create it"
        )
