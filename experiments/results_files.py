"""The small files of finished runs, kept in the repository (``results/``) so that every results
table and figure regenerates from it (docs/results.md)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results"
# the config fields that name files outside the run: kept relative to the run, never as this machine's
# absolute paths (the scratch folders they name are not part of the repository)
PATH_FIELDS = ("datasets", "prefill", "record")


def relative_to_run(path: str | None, run: Path) -> str | None:
    """``path`` as seen from the run directory ``run`` (absolute paths only; others are kept)."""
    if path is None or not Path(path).is_absolute():
        return path
    return os.path.relpath(path, run.resolve())


def portable_config(config: dict, run: Path) -> dict:
    """``run``'s config with every path it records made relative to the run."""
    fields = {}
    for name in PATH_FIELDS:
        value = config.get(name)
        if isinstance(value, list):
            fields[name] = [relative_to_run(item, run) for item in value]
        elif isinstance(value, str):
            fields[name] = relative_to_run(value, run)
    return {**config, **fields}


def portable_report(report: dict, run: Path) -> dict:
    """An evaluation report of ``run``'s policy with its checkpoint and videos relative to the run."""
    fields = {"checkpoint": relative_to_run(report.get("checkpoint"), run)}
    if report.get("videos"):
        fields["videos"] = [relative_to_run(video, run) for video in report["videos"]]
    return {**report, **fields}


def keep(run: Path, target: Path) -> Path:
    """Copy ``run``'s config (its paths relative to the run) and metrics into ``target`` (a folder
    under ``results``)."""
    target.mkdir(parents=True, exist_ok=True)
    config = run / "config.json"
    if config.is_file():
        portable = portable_config(json.loads(config.read_text(encoding="utf-8")), run)
        (target / "config.json").write_text(json.dumps(portable, indent=2) + "\n", encoding="utf-8")
    if (run / "metrics.jsonl").is_file():
        shutil.copy2(run / "metrics.jsonl", target / "metrics.jsonl")
    return target


def kept(folder: Path) -> list[Path]:
    """The kept runs under ``folder`` (each a folder with a metrics file), sorted."""
    return sorted(path.parent for path in folder.glob("*/metrics.jsonl"))
