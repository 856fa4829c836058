"""Fast read access for trainers and relabellers: whole columns as numpy arrays, episodes by index,
transitions; every directory is validated against the format first, errors naming the file."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lanro.datasets import schema as s
from lanro.datasets.columns import columns_record, decode_png
from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.datasets.fingerprint import dataset_fingerprint, episode_digest
from lanro.datasets.writer import facts_bytes
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode

REQUIRED_FILES = (s.INFO_PATH, s.STATS_PATH, s.TASKS_PATH, s.LANRO_META_PATH, s.LANRO_EPISODES_PATH)


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise DatasetError(
            f"{path} is not readable JSON ({error}): the dataset is damaged, re-create it"
        ) from None


def _read_parquet(path: Path, columns: list[str] | None = None) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns, memory_map=True)
    except (OSError, pa.ArrowException) as error:
        raise DatasetError(
            f"{path} is not a readable parquet file ({error}): the dataset is damaged"
        ) from None


def column_to_numpy(column: pa.ChunkedArray, feature: dict) -> np.ndarray:
    """A data column as a numpy array of shape (N,) for scalars or (N, D) for vectors."""
    array = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    if pa.types.is_fixed_size_list(array.type):
        flat = array.values.to_numpy(zero_copy_only=False)
        return flat.reshape(len(array), array.type.list_size).astype(feature["dtype"], copy=False)
    if pa.types.is_list(array.type) or pa.types.is_large_list(array.type):  # datasets rewritten by pandas
        return np.stack(array.to_numpy(zero_copy_only=False)).astype(feature["dtype"], copy=False)
    return array.to_numpy(zero_copy_only=False).astype(feature["dtype"], copy=False)


class LanroDataset:
    """A finalised dataset directory, opened read-only.

    ``LanroDataset(path)`` checks the files and schema (raising :class:`DatasetError` naming the file);
    columns are loaded lazily, once, as numpy arrays.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise DatasetError(f"{self.path} is not a dataset directory (it does not exist or is a file)")
        for relative in REQUIRED_FILES:
            if not (self.path / relative).is_file():
                raise DatasetError(
                    f"{self.path / relative} is missing: {self.path} is not a complete LANRO dataset"
                )
        self.info = _read_json(self.path / s.INFO_PATH)
        self.meta = _read_json(self.path / s.LANRO_META_PATH)
        version = self.info.get("codebase_version")
        if version != s.CODEBASE_VERSION:
            raise DatasetError(
                f"{self.path / s.INFO_PATH} has codebase_version {version!r}, this toolkit reads "
                f"{s.CODEBASE_VERSION!r}: convert the dataset with LeRobot first"
            )
        lanro_version = self.meta.get("lanro_format_version")
        if lanro_version != s.LANRO_FORMAT_VERSION:
            raise DatasetError(
                f"{self.path / s.LANRO_META_PATH} has lanro_format_version {lanro_version!r}, expected "
                f"{s.LANRO_FORMAT_VERSION}: use the toolkit version that wrote it"
            )
        try:
            self.features: dict[str, dict] = self.info["features"]
            self.shapes = s.shapes_from_features(self.features)
            self.num_frames = int(self.info["total_frames"])
            self.num_episodes = int(self.info["total_episodes"])
        except (KeyError, TypeError, IndexError) as error:
            raise DatasetError(
                f"{self.path / s.INFO_PATH} lacks a field LANRO datasets have: {error}"
            ) from None
        expected = s.data_schema(s.frame_features(self.shapes))
        self.data_files = sorted((self.path / "data").glob("*/*.parquet"))
        if not self.data_files:
            raise DatasetError(f"{self.path / 'data'} holds no parquet files: the dataset is incomplete")
        frames = 0
        for file in self.data_files:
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
                    f"{file} has columns {names}, expected {expected.names}: "
                    "not a LANRO dataset of this version"
                )
            frames += metadata.num_rows
        if frames != self.num_frames:
            raise DatasetError(
                f"{self.path / 'data'} holds {frames} frames but {self.path / s.INFO_PATH} "
                f"says {self.num_frames}: the dataset is damaged"
            )
        self.tasks: list[str] = (
            _read_parquet(self.path / s.TASKS_PATH).column("__index_level_0__").to_pylist()
        )
        facts = _read_parquet(self.path / s.LANRO_EPISODES_PATH)
        if facts.num_rows != self.num_episodes or facts.column_names != list(s.EPISODE_COLUMNS):
            raise DatasetError(
                f"{self.path / s.LANRO_EPISODES_PATH} does not describe the "
                f"{self.num_episodes} episodes of info.json: the dataset is damaged"
            )
        self.episodes = {name: facts.column(name).to_numpy() for name in s.EPISODE_COLUMNS}
        self._facts_table = facts
        self._column_cache: dict[str, np.ndarray] = {}

    # --- identity -----------------------------------------------------------------------------------

    @property
    def fingerprint(self) -> str:
        """The content fingerprint recorded when the dataset was written."""
        return self.meta["fingerprint"]

    @property
    def content(self) -> dict:
        """What the dataset holds: environment, mode, vocabulary, source (collection or derivation)."""
        return self.meta["content"]

    @property
    def vocabulary(self) -> list[str]:
        """The instruction vocabulary (token i is word i)."""
        return self.content["vocabulary"]

    def language(self) -> Language:
        """The instruction language the dataset was collected with (its vocabulary checked)."""
        kwargs = self.content.get("env_kwargs", {})
        language = Language(Mode.parse(self.content["mode"]), synonyms=bool(kwargs.get("synonyms", False)))
        if list(language.vocabulary) != list(self.vocabulary):
            raise DatasetError(
                f"{self.path / s.LANRO_META_PATH}: the vocabulary does not match mode "
                f"{self.content['mode']!r} of this toolkit version: written by another version"
            )
        return language

    def layout(self) -> ObservationLayout:
        """Where each quantity sits in the dataset's observation vectors."""
        layout = ObservationLayout(Mode.parse(self.content["mode"]), int(self.content["num_objects"]))
        if layout.size != self.shapes.state:
            raise DatasetError(
                f"{self.path}: observations have {self.shapes.state} values, mode {layout.mode.value} with "
                f"{layout.num_objects} objects has {layout.size}: written by another toolkit version"
            )
        return layout

    @property
    def name(self) -> str:
        """The directory name."""
        return self.path.name

    # --- columns ------------------------------------------------------------------------------------

    @cached_property
    def _table(self) -> pa.Table:
        tables = [_read_parquet(file) for file in self.data_files]
        return pa.concat_tables(tables) if len(tables) > 1 else tables[0]

    def column(self, name: str) -> np.ndarray:
        """A whole per-frame column as numpy ((N,) or (N, D)); images come back as PNG bytes."""
        if name not in self.features:
            raise KeyError(f"{name!r} is not a feature of {self.path}; features: {', '.join(self.features)}")
        return self._columns(name)

    def _columns(self, name: str) -> np.ndarray:
        cache = self._column_cache
        if name not in cache:
            column = self._table.column(name)
            if self.features[name]["dtype"] == "image":
                cache[name] = np.asarray([item["bytes"] for item in column.to_pylist()], dtype=object)
            else:
                cache[name] = column_to_numpy(column, self.features[name])
        return cache[name]

    @cached_property
    def episode_bounds(self) -> np.ndarray:
        """(num_episodes + 1,) frame offsets: episode i spans frames [bounds[i], bounds[i + 1])."""
        return np.concatenate([[0], np.cumsum(self.episodes["length"])]).astype(np.int64)

    def episode(self, index: int, images: bool = False) -> EpisodeRecord:
        """Episode ``index`` (negative counts from the end) as an :class:`EpisodeRecord`.

        Camera frames are decoded only with ``images=True``.
        """
        if not -self.num_episodes <= index < self.num_episodes:
            raise IndexError(f"episode {index} out of range: {self.path} has {self.num_episodes} episodes")
        index %= self.num_episodes
        start, stop = self.episode_bounds[index], self.episode_bounds[index + 1]
        columns = {
            name: self._columns(name)[start:stop]
            for name, f in self.features.items()
            if f["dtype"] != "image" and name not in s.DEFAULT_FEATURES
        }
        task = self.tasks[int(self._columns(s.TASK_INDEX)[start])]
        record = columns_record(
            columns, task, int(self.episodes["seed"][index]), self._hindsight_text(columns)
        )
        if images:
            for name, _, _ in self.shapes.images:
                blobs = self._columns(s.IMAGE_PREFIX + name)[start:stop]
                record.images[name] = np.stack([decode_png(blob) for blob in blobs])
        return record

    def _hindsight_text(self, columns: dict[str, np.ndarray]) -> str:
        steps = np.flatnonzero(columns[s.HINDSIGHT])
        if not len(steps):
            return ""
        tokens = columns[s.HINDSIGHT_INSTRUCTION][steps[0]]
        return " ".join(self.vocabulary[t] for t in tokens if t != 0)

    def transitions(self) -> dict[str, np.ndarray]:
        """Every transition as flat arrays for RL: state, action, reward, next_state, terminated,
        truncated, instruction (tokens), success, episode and step indices, and the relabel method code
        (index into ``schema.METHODS``; 0 for original transitions)."""
        method = (
            self._columns(s.RELABEL_METHOD)
            if self.shapes.relabel
            else np.zeros(self.num_frames, dtype=np.int64)
        )
        return {
            "method": method,
            "state": self._columns(s.STATE),
            "action": self._columns(s.ACTION),
            "reward": self._columns(s.REWARD),
            "next_state": self._columns(s.NEXT_STATE),
            "terminated": self._columns(s.DONE),
            "truncated": self._columns(s.TRUNCATED),
            "success": self._columns(s.SUCCESS),
            "instruction": self._columns(s.INSTRUCTION),
            "episode": self._columns(s.EPISODE_INDEX),
            "step": self._columns(s.FRAME_INDEX),
        }

    # --- integrity ----------------------------------------------------------------------------------

    def recompute_fingerprint(self) -> str:
        """Hash the stored content again (every frame), for validation against :attr:`fingerprint`."""
        names = [n for n, f in self.features.items() if n not in s.DEFAULT_FEATURES]
        task_index = self._columns(s.TASK_INDEX)
        digests = []
        for index in range(self.num_episodes):
            start, stop = self.episode_bounds[index], self.episode_bounds[index + 1]
            columns = []
            for name in names:
                values = self._columns(name)[start:stop]
                if self.features[name]["dtype"] == "image":
                    values = list(values)
                columns.append((name, values))
            digests.append(episode_digest(self.tasks[int(task_index[start])], columns))
        return dataset_fingerprint(self.content, digests, facts_bytes(self._facts_table))

    def __len__(self) -> int:
        return self.num_frames

    def __repr__(self) -> str:
        return f"LanroDataset({str(self.path)!r}, episodes={self.num_episodes}, frames={self.num_frames})"
