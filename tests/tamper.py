"""Helpers for tests that damage datasets: re-sealing an edited dataset the way a tool that knows the
format (but not the data) would, so the structural checks behind the hashes are tested too."""

from __future__ import annotations

import json
from pathlib import Path

from lanro.datasets import integrity
from lanro.datasets import schema as s


def reseal(path: Path) -> None:
    """Record the current files' hashes and a matching seal in ``meta/lanro.json``."""
    meta_path = path / s.LANRO_META_PATH
    meta = json.loads(meta_path.read_text())
    meta[integrity.FILES_KEY] = integrity.file_records(path)
    meta_path.write_text(json.dumps(integrity.sealed(meta), indent=2))


def edit_json(path: Path, relative: str, change, seal: bool = True) -> None:
    """Apply ``change(payload)`` to a JSON file of the dataset (then reseal unless ``seal`` is False)."""
    target = path / relative
    payload = json.loads(target.read_text())
    change(payload)
    target.write_text(json.dumps(payload))
    if seal and relative != s.LANRO_META_PATH:
        reseal(path)
    elif seal:
        meta = json.loads(target.read_text())
        target.write_text(json.dumps(integrity.sealed(meta), indent=2))


def unhashed(path: Path) -> None:
    """Turn a dataset into format 2 (no file hashes, no seal), as the previous toolkit version wrote."""
    meta_path = path / s.LANRO_META_PATH
    meta = json.loads(meta_path.read_text())
    meta.pop(integrity.FILES_KEY)
    meta.pop(integrity.SEAL_KEY)
    meta["lanro_format_version"] = 2
    meta_path.write_text(json.dumps(meta, indent=2))
