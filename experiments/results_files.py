"""The small files of finished runs, kept in the repository (``results/``) so that every results
table and figure regenerates from it (docs/results.md)."""

from __future__ import annotations

import shutil
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
SMALL_FILES = ("config.json", "metrics.jsonl")


def keep(run: Path, target: Path) -> Path:
    """Copy ``run``'s config and metrics into ``target`` (a folder under ``results``)."""
    target.mkdir(parents=True, exist_ok=True)
    for name in SMALL_FILES:
        if (run / name).is_file():
            shutil.copy2(run / name, target / name)
    return target


def kept(folder: Path) -> list[Path]:
    """The kept runs under ``folder`` (each a folder with a metrics file), sorted."""
    return sorted(path.parent for path in folder.glob("*/metrics.jsonl"))
