"""Where datasets live: the shared data root, and datasets named by path or by their name under it."""

from __future__ import annotations

import os
from pathlib import Path

from lanro.datasets.errors import DatasetError

ROOT_VARIABLE = "LANRO_DATA_ROOT"
DEFAULT_ROOT = "data"


def data_root(option: str | None) -> Path:
    """The shared data root: ``--root``, else ``$LANRO_DATA_ROOT``, else ``./data``."""
    return Path(option or os.environ.get(ROOT_VARIABLE) or DEFAULT_ROOT)


def resolve(name_or_path: str, root: Path) -> Path:
    """A dataset given by path, or by its name under the data root."""
    path = Path(name_or_path)
    if path.is_dir():
        return path
    candidate = root / name_or_path
    if candidate.is_dir():
        return candidate
    raise DatasetError(
        f"no dataset {name_or_path!r}: not a directory, and not a name under the data root {root}"
    )


def dataset_output(value: str, root: Path) -> Path:
    """Where a new dataset goes: a bare name (no directory in it) under the data root, as every command
    finds it there; a path as given."""
    separators = {os.sep, os.altsep} - {None}
    if value and value not in (".", "..") and not any(sep in value for sep in separators):
        return root / value
    return Path(value)
