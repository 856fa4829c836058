"""A dataset's provenance, ``meta/lanro.json``: one builder every writer uses, one reader, and one
definition of which datasets can be combined (docs/datasets.md).

The fingerprinted ``content`` holds the :class:`Environment` the episodes were recorded in, the
``source`` (how they were made: collected, relabelled, merged, recorded by online training) and the
``parents`` (the datasets they were derived from, by fingerprint). ``created`` says who wrote it and when;
it is not fingerprinted, so the same episodes written twice have the same identity.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Protocol

from lanro.datasets.errors import DatasetError
from lanro.datasets.schema import LANRO_META_PATH
from lanro.env.language import Language
from lanro.env.layout import OBSERVATION_VERSION, ObservationLayout
from lanro.env.modes import Mode
from lanro.version import __version__

# what the numbers of two datasets' episodes must share to be merged, trained on together, or used to
# prefill a run: the same observations (mode, objects, hence size) and the same instruction tokens
# and the same meaning of them (the observation version)
COMPATIBILITY_KEYS = ("mode", "num_objects", "vocabulary", "observation_size", "observation_version")


@dataclass(frozen=True)
class Environment:
    """The environment a dataset's episodes were recorded in."""

    env_id: str
    env_kwargs: dict = field(hash=False)
    mode: str
    num_objects: int
    vocabulary: tuple[str, ...]
    observation_size: int
    observation_version: int = OBSERVATION_VERSION

    @classmethod
    def build(cls, env_id: str, env_kwargs: dict, mode: Mode | str, num_objects: int) -> Environment:
        """The environment of ``env_kwargs``: its vocabulary and observation size follow from the mode
        and the number of objects."""
        mode = Mode.parse(mode)
        language = Language(mode, synonyms=bool(env_kwargs.get("synonyms", False)))
        return cls(
            env_id=env_id,
            env_kwargs=dict(env_kwargs),
            mode=mode.value,
            num_objects=int(num_objects),
            vocabulary=tuple(language.vocabulary),
            observation_size=ObservationLayout(mode, int(num_objects)).size,
        )

    @classmethod
    def of_content(cls, content: dict) -> Environment:
        """The environment recorded in a dataset's ``content`` (already checked when it was opened)."""
        return cls(
            env_id=content.get("env_id", ""),
            env_kwargs=dict(content.get("env_kwargs", {})),
            mode=content["mode"],
            num_objects=int(content["num_objects"]),
            vocabulary=tuple(content["vocabulary"]),
            observation_size=int(
                content.get("observation_size")
                or ObservationLayout(Mode.parse(content["mode"]), int(content["num_objects"])).size
            ),
            observation_version=int(content.get("observation_version", 1)),  # absent: the first release
        )

    def as_content(self) -> dict:
        """The environment's fields of ``content``."""
        return {
            "env_id": self.env_id,
            "env_kwargs": dict(self.env_kwargs),
            "mode": self.mode,
            "num_objects": self.num_objects,
            "vocabulary": list(self.vocabulary),
            "observation_size": self.observation_size,
            "observation_version": self.observation_version,
        }

    def compatibility(self) -> dict:
        """What another dataset must share with this one to be combined with it."""
        return {key: self.as_content()[key] for key in COMPATIBILITY_KEYS}


class HasProvenance(Protocol):
    """A dataset as this module needs it (``LanroDataset``)."""

    path: object
    name: str
    fingerprint: str
    content: dict

    @property
    def environment(self) -> Environment:
        """The environment its episodes were recorded in."""


def parent(dataset: HasProvenance, how: str) -> dict:
    """The ``parents`` entry of a dataset derived from ``dataset`` (``how``: ``"relabel heir"``...);
    ``lineage`` carries the datasets ``dataset`` itself holds episodes of, so that a descendant
    several steps down still knows them all."""
    entry = {"name": dataset.name, "fingerprint": dataset.fingerprint, "how": how}
    ancestors = sorted(lineage(dataset) - {dataset.fingerprint})
    return {**entry, "lineage": ancestors} if ancestors else entry


def lineage(dataset: HasProvenance) -> set[str]:
    """The fingerprints of every dataset whose episodes ``dataset`` holds: its own, its parents' and
    (as far as recorded) theirs."""
    found = {dataset.fingerprint}
    for entry in dataset.content.get("parents") or []:
        found.add(entry["fingerprint"])
        found.update(entry.get("lineage") or [])
    return found


def check_disjoint(datasets: Sequence[HasProvenance], doing: str) -> None:
    """Raise DatasetError when two of ``datasets`` hold the same episodes through their lineage (one
    derived from the other, or both from one dataset): they would count those episodes twice."""
    for index, first in enumerate(datasets):
        for other in datasets[index + 1 :]:
            shared = sorted(lineage(first) & lineage(other))
            if shared:
                how = (
                    "the second was derived from the first"
                    if first.fingerprint in shared
                    else "the first was derived from the second"
                    if other.fingerprint in shared
                    else f"both were derived from dataset {shared[0]}"
                )
                raise DatasetError(
                    f"cannot {doing} {first.path} and {other.path}: they hold the same episodes ({how}), "
                    "which would count twice: give only one of them"
                )


def dataset_metadata(
    environment: Environment,
    source: dict,
    command: str,
    parents: Sequence[dict] = (),
    **created: object,
) -> dict:
    """The whole ``meta/lanro.json`` a writer starts from (the writer adds fingerprint and seal):
    ``created`` records the tool, the time, ``command`` and any further facts given."""
    return {
        "content": {**environment.as_content(), "source": dict(source), "parents": list(parents)},
        "created": {
            "tool": f"lanro {__version__}",
            "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
            "command": command,
            **created,
        },
    }


def recorded_mode(directory: Path) -> str | None:
    """The mode ``directory/meta/lanro.json`` records, read without verifying the dataset (for a label,
    such as a run's in ``lanro-eval --compare``); ``None`` if it cannot be read."""
    try:
        mode = json.loads((directory / LANRO_META_PATH).read_text(encoding="utf-8"))["content"]["mode"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        return None
    return mode if isinstance(mode, str) else None


def difference(ours: dict, theirs: dict) -> str | None:
    """The first compatibility key on which two environments' :meth:`Environment.compatibility`
    differ, or ``None``."""
    return next((key for key in COMPATIBILITY_KEYS if ours.get(key) != theirs.get(key)), None)


def check_compatible(datasets: Sequence[HasProvenance], doing: str) -> None:
    """Raise DatasetError naming the first key on which two of ``datasets`` differ, e.g.
    ``cannot merge A and B: mode differs ('default' vs 'color')``."""
    if not datasets:
        raise DatasetError(f"cannot {doing} no datasets: give at least one")
    first = datasets[0]
    ours = first.environment.compatibility()
    for other in datasets[1:]:
        theirs = other.environment.compatibility()
        key = difference(ours, theirs)
        if key is not None:
            raise DatasetError(
                f"cannot {doing} {first.path} and {other.path}: {key} differs "
                f"({ours[key]!r} vs {theirs[key]!r}): {_fix(key)}"
            )


def check_matches(dataset: HasProvenance, expected: Environment, option: str, target: str) -> None:
    """Raise DatasetError unless ``dataset`` can be combined with ``target`` (e.g. "the run"), whose
    environment is ``expected``; the message names the differing key."""
    ours, theirs = dataset.environment.compatibility(), expected.compatibility()
    key = difference(ours, theirs)
    if key is not None:
        raise DatasetError(
            f"{option} {dataset.path}: its {key} {ours[key]!r} does not match {target}'s {key} "
            f"{theirs[key]!r} ({key} differs): {_fix(key)}"
        )


def _fix(key: str) -> str:
    if key == "observation_version":
        return OUTDATED_FIX
    return "use datasets of the same mode and number of objects"


OUTDATED_FIX = (
    "its observations were recorded by an earlier lanro whose numbers mean something else "
    "(docs/environment.md, observation versions): collect it again"
)


def check_current(dataset: HasProvenance, use: str) -> None:
    """Raise DatasetError unless ``dataset``'s observations are those of this toolkit's environment, as
    a use next to the live environment needs (``use``: "--dataset", to train and evaluate on it)."""
    version = dataset.environment.observation_version
    if version != OBSERVATION_VERSION:
        raise DatasetError(
            f"{use} {dataset.path}: observation version {version}, this lanro's environment gives "
            f"version {OBSERVATION_VERSION}: {OUTDATED_FIX}"
        )
