"""Typed checks of a dataset's metadata files, so that a wrong type or a value that cannot be right is
a one-line :class:`DatasetError` naming the file and the field, never a traceback later on.

``meta/lanro.json`` (the project's record: environment, mode, vocabulary, provenance) and
``meta/info.json`` (LeRobot's: features, fps, paths, totals) are checked against each other and against
what this toolkit writes for that mode.
"""

from __future__ import annotations

from pathlib import Path

from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode

FINGERPRINT_CHARS = set("0123456789abcdef")


def _need(condition: bool, where: Path, field: str, expected: str, value: object) -> None:
    if not condition:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise DatasetError(
            f"{where}: {field} is {shown}, expected {expected}: the metadata is damaged or was edited, "
            "re-create the dataset"
        )


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_fingerprint(value: object) -> bool:
    return isinstance(value, str) and len(value) == 16 and set(value) <= FINGERPRINT_CHARS


def check_lanro_meta(meta: object, where: Path) -> None:
    """Raise DatasetError unless ``meta`` (``meta/lanro.json``) has the fields and types it must."""
    _need(isinstance(meta, dict), where, "the file", "a JSON object", type(meta).__name__)
    assert isinstance(meta, dict)
    _need(
        _is_fingerprint(meta.get("fingerprint")),
        where,
        "fingerprint",
        "16 hex characters",
        meta.get("fingerprint"),
    )
    content = meta.get("content")
    _need(isinstance(content, dict), where, "content", "an object", content)
    assert isinstance(content, dict)
    mode = content.get("mode")
    _need(
        isinstance(mode, str) and mode in {m.value for m in Mode}, where, "content.mode", "a mode name", mode
    )
    objects = content.get("num_objects")
    _need(
        _is_int(objects) and 1 <= objects <= 16, where, "content.num_objects", "an integer in 1..16", objects
    )
    vocabulary = content.get("vocabulary")
    _need(
        isinstance(vocabulary, list) and all(isinstance(w, str) for w in vocabulary),
        where,
        "content.vocabulary",
        "a list of words",
        vocabulary,
    )
    kwargs = content.get("env_kwargs", {})
    _need(isinstance(kwargs, dict), where, "content.env_kwargs", "an object", kwargs)
    synonyms = kwargs.get("synonyms", False)
    _need(isinstance(synonyms, bool), where, "content.env_kwargs.synonyms", "true or false", synonyms)
    language = Language(Mode(mode), synonyms=synonyms)
    _need(
        vocabulary == list(language.vocabulary),
        where,
        "content.vocabulary",
        f"the {mode} vocabulary of this toolkit",
        vocabulary,
    )
    size = ObservationLayout(Mode(mode), objects).size
    if "observation_size" in content:
        _need(
            content["observation_size"] == size,
            where,
            "content.observation_size",
            f"{size} (mode {mode}, {objects} objects)",
            content["observation_size"],
        )
    version = content.get("observation_version", 1)
    _need(
        isinstance(version, int) and not isinstance(version, bool) and version >= 1,
        where,
        "content.observation_version",
        "a whole number from 1",
        version,
    )
    for key in ("env_id",):
        if key in content:
            _need(isinstance(content[key], str), where, f"content.{key}", "a string", content[key])
    source = content.get("source", {})
    _need(isinstance(source, dict), where, "content.source", "an object", source)
    parents = content.get("parents", [])
    _need(isinstance(parents, list), where, "content.parents", "a list", parents)
    for parent in parents:
        _need(
            isinstance(parent, dict)
            and isinstance(parent.get("name"), str)
            and _is_fingerprint(parent.get("fingerprint")),
            where,
            "content.parents",
            "objects with a name and a fingerprint",
            parent,
        )


def check_info(info: object, where: Path, shapes: s.Shapes | None = None) -> s.Shapes:
    """Raise DatasetError unless ``info`` (``meta/info.json``) is what this toolkit writes; return the
    shapes its features describe."""
    _need(isinstance(info, dict), where, "the file", "a JSON object", type(info).__name__)
    assert isinstance(info, dict)
    version = info.get("codebase_version")
    if version != s.CODEBASE_VERSION:
        raise DatasetError(
            f"{where} has codebase_version {version!r}, this toolkit reads {s.CODEBASE_VERSION!r}: "
            "convert the dataset with LeRobot first"
        )
    features = info.get("features")
    _need(isinstance(features, dict), where, "features", "an object", features)
    try:
        found = s.shapes_from_features(features)
    except (KeyError, TypeError, IndexError, AttributeError):
        _need(False, where, "features", "the LANRO features", "incomplete")
    _need(features == s.frame_features(found), where, "features", "the LANRO features and dtypes", "changed")
    if shapes is not None:
        _need(found.state == shapes.state, where, "observation.state shape", f"[{shapes.state}]", found.state)
    for key, value in (
        ("fps", s.FPS),
        ("data_path", s.DATA_PATH),
        ("video_path", None),
        ("chunks_size", s.CHUNKS_SIZE),
        ("robot_type", s.ROBOT_TYPE),
    ):
        _need(info.get(key) == value, where, key, repr(value), info.get(key))
    for key in ("total_episodes", "total_frames", "total_tasks"):
        _need(_is_int(info.get(key)) and info[key] >= 0, where, key, "a non-negative integer", info.get(key))
    episodes = info["total_episodes"]
    _need(
        info.get("splits") == {"train": f"0:{episodes}"},
        where,
        "splits",
        f"train 0:{episodes}",
        info.get("splits"),
    )
    return found


def check_stats(stats: object, where: Path, features: dict[str, dict]) -> None:
    """Raise DatasetError unless ``stats`` (``meta/stats.json``) has numeric statistics per feature."""
    _need(isinstance(stats, dict), where, "the file", "a JSON object", type(stats).__name__)
    assert isinstance(stats, dict)
    for name, entry in stats.items():
        _need(name in features, where, f"statistics of {name!r}", "a feature of the dataset", name)
        _need(
            isinstance(entry, dict) and {"min", "max", "mean", "std", "count"} <= set(entry),
            where,
            f"statistics of {name!r}",
            "min, max, mean, std and count",
            entry,
        )
