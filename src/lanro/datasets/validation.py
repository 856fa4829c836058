"""The checks a dataset directory passes when it is opened, apart from reading it: the data files' names
and schema, the tasks file, the per-episode facts and LeRobot's episode metadata. Each returns what it
read, or raises :class:`DatasetError` naming the file and what is wrong with it, so that
:class:`lanro.datasets.reader.LanroDataset` only reads what was checked."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.env.language import Language

REQUIRED_FILES = (s.INFO_PATH, s.STATS_PATH, s.TASKS_PATH, s.LANRO_META_PATH, s.LANRO_EPISODES_PATH)
DATA_FILE = re.compile(r"^data/chunk-\d{3}/file-\d{3}\.parquet$")


def read_json(path: Path) -> dict:
    """A metadata file's JSON (a DatasetError when it cannot be read)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise DatasetError(
            f"{path} is not readable JSON ({error}): the dataset is damaged, re-create it"
        ) from None


def read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    """A parquet file of the dataset, memory-mapped (a DatasetError when it cannot be read)."""
    try:
        return pq.read_table(path, columns=columns, memory_map=True)
    except (OSError, pa.ArrowException) as error:
        raise DatasetError(
            f"{path} is not a readable parquet file ({error}): the dataset is damaged"
        ) from None


def _pandas_list(found: pa.DataType, expected: pa.DataType) -> bool:
    """Variable-size lists of the right item type (LeRobot's own writer, via pandas)."""
    return (
        pa.types.is_fixed_size_list(expected)
        and (pa.types.is_list(found) or pa.types.is_large_list(found))
        and found.value_type == expected.value_type
    )


def data_files(root: Path, features: dict, num_frames: int) -> list[Path]:
    """The data files, once each is named as LeRobot names them, has this toolkit's columns and types,
    and all together hold ``num_frames`` frames."""
    expected = s.data_schema(features)
    files = sorted((root / "data").glob("*/*.parquet"))
    if not files:
        raise DatasetError(f"{root / 'data'} holds no parquet files: the dataset is incomplete")
    frames = 0
    for file in files:
        if not DATA_FILE.match(file.relative_to(root).as_posix()):
            raise DatasetError(f"{file} is not named as LeRobot names data files: the dataset is damaged")
        try:
            metadata = pq.read_metadata(file)
            file_schema = pq.read_schema(file)
        except (OSError, pa.ArrowException) as error:
            raise DatasetError(
                f"{file} is not a readable parquet file ({error}): the dataset is damaged"
            ) from None
        names = [f.name for f in file_schema]
        if names != expected.names:
            raise DatasetError(
                f"{file} has columns {names}, expected {expected.names}: not a LANRO dataset of this version"
            )
        for field in expected:
            found = file_schema.field(field.name).type
            if found != field.type and not _pandas_list(found, field.type):
                raise DatasetError(
                    f"{file}: column {field.name} has type {found}, expected {field.type}: "
                    "the dataset was rewritten with other types, re-create it"
                )
        frames += metadata.num_rows
    if frames != num_frames:
        raise DatasetError(
            f"{root / 'data'} holds {frames} frames but {root / s.INFO_PATH} says {num_frames}: "
            "the dataset is damaged"
        )
    return files


def tasks(root: Path, info: dict, language: Language, mode: str) -> list[str]:
    """The task strings, in order, once they are the ones ``info.json`` counts and every one is an
    instruction of ``mode``."""
    where = root / s.TASKS_PATH
    table = read_parquet(where)
    if "__index_level_0__" not in table.column_names or "task_index" not in table.column_names:
        raise DatasetError(f"{where} lacks the task strings or their indices: the dataset is damaged")
    found: list[str] = table.column("__index_level_0__").to_pylist()
    indices = table.column("task_index").to_pylist()
    if (
        indices != list(range(len(found)))
        or len(found) != info["total_tasks"]
        or not all(isinstance(task, str) for task in found)
    ):
        raise DatasetError(
            f"{where} does not list the {info['total_tasks']} tasks of info.json in order: "
            "the dataset is damaged"
        )
    sentences = set(language.all_sentences())
    foreign = [task for task in found if task not in sentences]
    if foreign:
        raise DatasetError(
            f"{where}: {foreign[0]!r} is not an instruction of mode {mode}: "
            "the tasks file belongs to another dataset"
        )
    return found


def facts_table(root: Path, num_episodes: int, num_frames: int) -> pa.Table:
    """``meta/lanro_episodes.parquet``, once it has this toolkit's columns and a row per episode."""
    where = root / s.LANRO_EPISODES_PATH
    facts = read_parquet(where)
    if facts.num_rows != num_episodes or facts.column_names != list(s.EPISODE_COLUMNS):
        raise DatasetError(
            f"{where} does not describe the {num_episodes} episodes of info.json: the dataset is damaged"
        )
    return facts


def episode_facts(facts: pa.Table, root: Path, mode: str, num_frames: int) -> dict[str, np.ndarray]:
    """The per-episode facts as arrays, once indices, lengths, modes and methods agree with the rest
    (the lengths add up to ``info.json``'s ``num_frames``)."""
    episodes = {name: facts.column(name).to_numpy(zero_copy_only=False) for name in s.EPISODE_COLUMNS}
    lengths = episodes["length"]
    consistent = (
        np.array_equal(episodes["episode_index"], np.arange(len(lengths)))
        and lengths.dtype.kind == "i"
        and bool((lengths > 0).all())
        and int(lengths.sum()) == num_frames
        and set(episodes["method"].tolist()) <= set(s.METHODS)
        and set(episodes["mode"].tolist()) <= {mode}
    )
    if not consistent:
        raise DatasetError(
            f"{root / s.LANRO_EPISODES_PATH}: episode indices, lengths, modes or methods do not agree with "
            "info.json: the dataset is damaged"
        )
    return episodes


def lerobot_episode_tasks(
    root: Path, num_episodes: int, lengths: np.ndarray, bounds: np.ndarray
) -> list[str | None]:
    """Each episode's task from LeRobot's ``meta/episodes/``, once its indices, lengths and frame
    ranges agree with the data (LeRobot loads a dataset through them)."""
    where = root / "meta" / "episodes"
    files = sorted(where.glob("*/*.parquet"))
    if not files:
        raise DatasetError(f"{where} holds no parquet files: LeRobot cannot load the dataset, re-create it")
    table = pa.concat_tables(
        [read_parquet(file, ["episode_index", "length", "dataset_from_index", "tasks"]) for file in files]
    )
    if (
        table.column("episode_index").to_pylist() != list(range(num_episodes))
        or table.column("length").to_pylist() != lengths.tolist()
        or table.column("dataset_from_index").to_pylist() != bounds[:-1].tolist()
    ):
        raise DatasetError(f"{where} does not agree with the episodes of the data: the dataset is damaged")
    return [found[0] if found else None for found in table.column("tasks").to_pylist()]
