"""Fast read access for trainers and relabellers: whole columns as numpy arrays, episodes by index,
transitions; every directory is validated against the format first, errors naming the file."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa

from lanro.datasets import integrity, validation
from lanro.datasets import schema as s
from lanro.datasets.columns import columns_record, decode_png
from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.datasets.fingerprint import dataset_fingerprint, episode_digest, facts_bytes
from lanro.datasets.metadata import check_info, check_lanro_meta, check_stats
from lanro.datasets.provenance import Environment
from lanro.datasets.validation import REQUIRED_FILES, read_json, read_parquet
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode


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
    """A finalised dataset directory, opened read-only and verified.

    ``LanroDataset(path)`` checks the files, the metadata (fields, types, agreement with the mode) and
    the schema, raising :class:`DatasetError` naming the file. Datasets of format 3 carry the hash of
    every file and a seal over ``meta/lanro.json``: the seal and the metadata files are checked on
    opening, each data file before its frames are first used, so edited or damaged content is never
    read. Format-2 datasets (no hashes) have their content fingerprint recomputed instead when their
    frames are first loaded. Columns are loaded lazily, once, as numpy arrays.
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
        meta_path = self.path / s.LANRO_META_PATH
        self.meta = read_json(meta_path)
        lanro_version = self.meta.get("lanro_format_version") if isinstance(self.meta, dict) else None
        if lanro_version not in s.READABLE_FORMAT_VERSIONS:
            raise DatasetError(
                f"{meta_path} has lanro_format_version {lanro_version!r}, this toolkit reads "
                f"{', '.join(map(str, s.READABLE_FORMAT_VERSIONS))}: use the toolkit version that wrote it"
            )
        self.hashed = lanro_version >= s.HASHED_FORMAT_VERSION
        self._verified: set[str] = set()  # data files whose digest matched (format 3)
        self._fingerprint_verified = False  # format 2: the recomputed fingerprint matched
        if self.hashed:
            integrity.check_seal(self.meta, meta_path)
            files = self.meta.get(integrity.FILES_KEY)
            if not isinstance(files, dict):
                raise DatasetError(f"{meta_path} lacks its file hashes: the dataset is damaged")
            integrity.check_file_list(self.path, files)
            for name, record in files.items():
                if not name.startswith("data/"):
                    integrity.check_file(self.path, name, record)
                    self._verified.add(name)
        check_lanro_meta(self.meta, meta_path)
        self.info = read_json(self.path / s.INFO_PATH)
        self.shapes = check_info(self.info, self.path / s.INFO_PATH)
        self.features: dict[str, dict] = self.info["features"]
        self.num_frames = int(self.info["total_frames"])
        self.num_episodes = int(self.info["total_episodes"])
        self.layout()  # the observation size must be the mode's
        check_stats(read_json(self.path / s.STATS_PATH), self.path / s.STATS_PATH, self.features)
        self.data_files = validation.data_files(self.path, self.features, self.num_frames)
        self.tasks = validation.tasks(self.path, self.info, self.language(), self.content["mode"])
        self._facts_table = validation.facts_table(self.path, self.num_episodes, self.num_frames)
        self.episodes = validation.episode_facts(
            self._facts_table, self.path, self.content["mode"], self.num_frames
        )
        self._episode_tasks = validation.lerobot_episode_tasks(
            self.path, self.num_episodes, self.episodes["length"], self.episode_bounds
        )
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

    def rates(self) -> dict[str, float]:
        """The dataset's reported figures, defined once (``lanro-data list`` and ``info`` both show
        them): the share of its collected episodes (relabelled ones left out, as they are copies) that
        succeeded at their last step, gave an expert signal, and touched a wrong object."""
        original = self.episodes["method"] == s.ORIGINAL
        if not original.any():
            return {"success": 0.0, "expert_signal": 0.0, "wrong_contact": 0.0}
        return {
            "success": float(self.episodes["success"][original].mean()),
            "expert_signal": float((self.episodes["hindsight_step"][original] >= 0).mean()),
            "wrong_contact": float((self.episodes["wrong_contact_step"][original] >= 0).mean()),
        }

    @property
    def environment(self) -> Environment:
        """The environment the episodes were recorded in (``meta/lanro.json``)."""
        return Environment.of_content(self.content)

    @property
    def source(self) -> dict:
        """How the dataset was made: collected, relabelled, merged or recorded by online training."""
        return dict(self.content.get("source") or {})

    @property
    def parents(self) -> list[dict]:
        """The datasets it was derived from (name, fingerprint, how)."""
        return list(self.content.get("parents") or [])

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
        if not self.hashed:
            self.verify_files()
            return self._read_table()
        return self._read_table(verify=True)

    def _read_table(self, verify: bool = False) -> pa.Table:
        """The data files as one table; with ``verify``, each file is hashed in a second thread while
        it is decoded (both release the GIL) and the table is returned only once every hash matched."""
        files = self.meta.get(integrity.FILES_KEY, {})
        tables = []
        with ThreadPoolExecutor(max_workers=1) as hasher:
            for file in self.data_files:
                name = file.relative_to(self.path).as_posix()
                pending = None
                if verify and name not in self._verified:
                    pending = hasher.submit(integrity.check_file, self.path, name, files[name])
                try:
                    tables.append(read_parquet(file))
                finally:
                    if pending is not None:
                        pending.result()  # a DatasetError here wins over what was decoded
                        self._verified.add(name)
        return pa.concat_tables(tables) if len(tables) > 1 else tables[0]

    def verify_files(self) -> None:
        """Check every data file against the hashes recorded when the dataset was written (format 3),
        or recompute the content fingerprint (format 2); raise DatasetError on any difference. Runs
        once per dataset object, before its frames are first used."""
        if self.hashed:
            files = self.meta[integrity.FILES_KEY]
            for name in sorted(set(files) - self._verified):
                integrity.check_file(self.path, name, files[name])
                self._verified.add(name)
            return
        if self._fingerprint_verified:
            return
        self.__dict__["_table"] = self._read_table()  # recompute_fingerprint reads through _table
        if self.recompute_fingerprint() != self.fingerprint:
            del self.__dict__["_table"]
            self._column_cache.clear()
            raise DatasetError(
                f"{self.path}: the content does not match its fingerprint {self.fingerprint}: the data "
                "was modified or damaged, re-create the dataset"
            )
        self._fingerprint_verified = True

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
                values = column_to_numpy(column, self.features[name])
                finite = np.isfinite(values) if values.dtype.kind == "f" else None
                if finite is not None and not finite.all():
                    frame = int(np.flatnonzero(~finite.reshape(len(values), -1).all(axis=1))[0])
                    raise DatasetError(
                        f"{self.path}: column {name} holds a value that is not a finite number (frame "
                        f"{frame}): the dataset cannot be learned from; re-create it"
                    )
                cache[name] = values
        return cache[name]

    def episode_instructions(self) -> list[str]:
        """The instruction of every episode. Format 3 reads it from LeRobot's episode metadata (hashed,
        checked on opening) without decoding the frames (whose files are still checked); format 2 from
        the verified frames."""
        if self.hashed:
            self.verify_files()  # the frames are not read, but a damaged file is still reported
            if any(task not in self.tasks for task in self._episode_tasks):
                raise DatasetError(
                    f"{self.path / 'meta' / 'episodes'} names a task that meta/tasks.parquet lacks: "
                    "the dataset is damaged"
                )
            return list(self._episode_tasks)
        task_index = self._columns(s.TASK_INDEX)[self.episode_bounds[:-1]]
        return [self.tasks[int(i)] for i in task_index]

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
