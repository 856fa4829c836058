"""What the toolkit owns, and so may replace: the kinds of directory it writes, the files each holds,
and the rules that keep every output apart from what a user has.

A command replaces a directory only when told (``--overwrite``), only when the directory is of the
kind it writes (its defining file is there), and only when every file in it is one the toolkit wrote
there: a note or a script the user put inside is named and the replacement refused, never deleted.
What a directory of each kind holds is known from its layout (:data:`LAYOUTS`) and, where the kind
records its files, from that record (a dataset's ``meta/lanro.json``, a checkpoint's ``progress.json``).
"""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path

# What marks a directory of each kind the toolkit writes: the first file defines the kind (enough to
# allow replacing it with --overwrite); all of them together tell it apart from a user's folder that
# happens to hold such a file (outputs are never written inside one).
MARKERS = {
    "dataset": ("meta/lanro.json",),
    "run": ("config.json", "metrics.jsonl"),
    "HIPSS model": ("hipss.json",),
    "policy checkpoint": ("agent.json",),
    "evaluation": ("summary.json",),
    "demo": (".lanro-demo",),
}

# The files a directory of each kind holds when the toolkit wrote it, as patterns of relative paths
# ("*" within one name, a trailing "/**" a whole tree). A folder with a record of its files lists them
# in RECORDS; the patterns then cover only the record itself.
LAYOUTS = {
    "dataset": ("meta/**", "data/**"),
    "run": ("config.json", "metrics.jsonl", "tensorboard/**", "checkpoints/latest/**", "checkpoints/best/**"),
    "HIPSS model": ("hipss.json", "model.safetensors"),
    "evaluation": ("summary.json", "videos/episode-*.mp4"),
    "demo": (".lanro-demo", "data/**", "runs/**", "evals/**"),
}
# (folder, record file, key): the folder's files are those its record lists under the key, plus the record
RECORDS = {
    "dataset": (("", "meta/lanro.json", "files"),),
    "run": (
        ("checkpoints/latest", "progress.json", "files"),
        ("checkpoints/best", "progress.json", "files"),
    ),
}
# what a killed or running writer leaves beside its target: temporary siblings, locks, temporary files
LEFTOVERS = (".*.writing-*", ".*.replaced-*", ".*.partial", ".*.lock", "*.tmp")


class ReplaceRefused(Exception):
    """``--overwrite`` would replace something the toolkit did not write."""


def _recorded(folder: Path, record: str, key: str) -> set[str] | None:
    """The files the record of ``folder`` lists (relative to ``folder``), or ``None`` without one."""
    try:
        listed = json.loads((folder / record).read_text(encoding="utf-8")).get(key)
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return None
    return {*listed, record} if isinstance(listed, dict) else None


def _matches(name: str, pattern: str) -> bool:
    if pattern.endswith("/**"):
        return name.startswith(pattern[:-2])
    return fnmatch.fnmatchcase(name, pattern) and name.count("/") == pattern.count("/")


def _is_leftover(name: str) -> bool:
    return any(fnmatch.fnmatchcase(part, pattern) for part in name.split("/") for pattern in LEFTOVERS)


def foreign_files(target: Path, kind: str) -> list[str]:
    """The files under the directory ``target`` (of ``kind``) that the toolkit did not write there,
    as sorted relative paths; anything that is neither a file nor a directory counts as foreign."""
    recorded: list[tuple[str, set[str]]] = []
    for folder, record, key in RECORDS.get(kind, ()):
        files = _recorded(target / folder, record, key)
        if files is not None:
            recorded.append((f"{folder}/" if folder else "", files))
    foreign = []
    for path in sorted(target.rglob("*")):
        if path.is_dir() and not path.is_symlink():
            continue
        name = path.relative_to(target).as_posix()
        if _is_leftover(name):
            continue
        if path.is_symlink() or not path.is_file():
            foreign.append(name)
            continue
        covering = [(prefix, files) for prefix, files in recorded if name.startswith(prefix)]
        if covering:
            prefix, files = max(covering, key=lambda item: len(item[0]))
            if name[len(prefix) :] not in files:
                foreign.append(name)
        elif not any(_matches(name, pattern) for pattern in LAYOUTS[kind]):
            foreign.append(name)
    return foreign


def check_replaceable(target: Path, kind: str, option: str = "--overwrite") -> None:
    """Refuse (``ReplaceRefused``) to replace ``target`` unless it is absent, an empty directory, or a
    directory of ``kind`` that holds only what the toolkit wrote there."""
    if not target.exists() and not target.is_symlink():
        return
    if target.is_symlink() or not target.is_dir():
        raise ReplaceRefused(
            f"{target} is a file, not a {kind} directory: {option} replaces only a {kind} the toolkit "
            "wrote; remove it yourself or choose another path"
        )
    if not any(target.iterdir()):
        return
    defining = MARKERS[kind][0]
    if not (target / defining).is_file():
        raise ReplaceRefused(
            f"{target} is not a {kind} (no {defining}): {option} replaces only a {kind} the toolkit "
            "wrote, never other files; remove it yourself or choose another path"
        )
    foreign = foreign_files(target, kind)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise ReplaceRefused(
            f"{target} holds files the toolkit did not write ({shown}): {option} would delete them; move "
            "them out of it, or choose another path"
        )


def check_separate(output: Path, inputs: list[Path], option: str = "--out") -> None:
    """Refuse (``ReplaceRefused``) an output that is, holds or lies inside one of the inputs."""
    out = output.resolve()
    for source in inputs:
        source = source.resolve()
        if out == source or source in out.parents or out in source.parents:
            raise ReplaceRefused(
                f"{option} {output} {'is' if out == source else 'overlaps'} the input {source}: "
                "outputs are always new directories, choose another path"
            )


def check_own_place(
    output: Path, option: str = "--out", into: bool = False, replacing: str | None = None
) -> None:
    """Refuse (``ReplaceRefused``) an output inside a dataset, run, model or evaluation directory: its
    files belong to it, and a new one among them would damage it (the demo's folder holds the
    outputs of its stages). ``into``: the command writes
    files into ``output`` itself (an export root, an evaluation directory), so it may not be one
    either, unless it is of the kind ``replacing`` (what the command itself writes there)."""
    resolved = output.resolve()
    for folder in (resolved, *resolved.parents) if into else resolved.parents:
        for kind, markers in MARKERS.items():
            if kind == "demo" or (folder == resolved and kind == replacing):
                continue
            if all((folder / marker).is_file() for marker in markers):
                raise ReplaceRefused(
                    f"{option} {output} lies inside the {kind} {folder}: write it to a directory of its own"
                )
