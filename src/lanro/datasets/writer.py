"""Write LeRobot v3.0 datasets with pyarrow directly, streaming, into a temporary directory that is
renamed into place only when complete (readers never see half a dataset)."""

from __future__ import annotations

import json
import shutil
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lanro import locking
from lanro.atomic import clean_leftovers, replace_directory, temporary_sibling
from lanro.datasets import integrity
from lanro.datasets import schema as s
from lanro.datasets.columns import record_columns
from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.datasets.fingerprint import dataset_fingerprint, episode_digest, facts_bytes
from lanro.datasets.stats import RunningStats
from lanro.ownership import check_replaceable

ROW_GROUP_FRAMES = 25_000


def _facts_type(name: str) -> pa.DataType:
    if name in s.EPISODE_TEXT_COLUMNS:
        return pa.string()
    return pa.bool_() if name == "success" else pa.int64()


def facts_table(rows: dict[str, list]) -> pa.Table:
    """The per-episode facts table (meta/lanro_episodes.parquet) from column lists."""
    return pa.table({name: pa.array(rows[name], _facts_type(name)) for name in s.EPISODE_COLUMNS})


def tasks_table(tasks: list[str]) -> pa.Table:
    """meta/tasks.parquet: LeRobot reads it with pandas, the task string being the DataFrame index."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": "__index_level_0__",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.0.0",
    }
    table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), pa.int64()),
            "__index_level_0__": pa.array(tasks, pa.string()),
        }
    )
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def write_json(path: Path, payload: dict) -> None:
    """Write JSON (indented, UTF-8)."""
    path.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")


def check_new_dataset(out: Path, overwrite: bool, option: str = "--out") -> None:
    """Raise unless a dataset may be written at ``out``: a new path, or with ``overwrite`` a dataset
    (or an empty directory) to replace, never a file or a directory of other files."""
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise DatasetError(f"{out} already exists: choose another {option} or pass --overwrite")
    check_replaceable(out, "dataset")


class DatasetWriter:
    """Streams episodes into a new dataset at ``out``.

    Use as a context manager: on success :meth:`close` finalises (metadata, statistics, fingerprint,
    file hashes) and renames the temporary directory to ``out``; on an exception the temporary directory
    is removed and ``out`` is left exactly as it was. The writer holds ``out``'s lock from creation to
    the end (a second writer of the same path fails at once) and first removes what killed writers of
    ``out`` left behind. ``overwrite`` replaces only a dataset (or an empty directory), never other
    files. ``metadata`` is the project extension (``meta/lanro.json``): its ``content`` part enters the
    fingerprint, anything else (tool version, timings) does not.
    """

    def __init__(self, out: str | Path, shapes: s.Shapes, metadata: dict, overwrite: bool = False) -> None:
        self.out = Path(out)
        if "content" not in metadata:
            raise ValueError("metadata needs a 'content' section (what the dataset holds)")
        self.overwrite = overwrite
        self.metadata = metadata
        self.fingerprint = ""  # set by close()
        self.features = s.frame_features(shapes)
        self.shapes = shapes
        self.schema = s.data_schema(self.features)
        self._lock = ExitStack()
        self._lock.enter_context(locking.exclusive(self.out, "a dataset"))
        try:
            clean_leftovers(self.out)  # first: it may restore a dataset a killed replacement moved aside
            check_new_dataset(self.out, self.overwrite)
            self.tmp = temporary_sibling(self.out)
            self.tmp.mkdir()
        except BaseException:
            self._lock.close()
            raise
        self._tasks: dict[str, int] = {}
        self._stats = {name: RunningStats(image=f["dtype"] == "image") for name, f in self.features.items()}
        self._buffer: list[pa.Table] = []
        self._buffered = 0
        self._writer: pq.ParquetWriter | None = None
        self._file = (0, 0)
        self._frames_in_file = 0
        self._frames = 0
        self._episodes: dict[str, list] = {
            name: []
            for name in (
                "episode_index",
                "tasks",
                "length",
                "data/chunk_index",
                "data/file_index",
                "dataset_from_index",
                "dataset_to_index",
            )
        }
        self._facts: dict[str, list] = {name: [] for name in s.EPISODE_COLUMNS}
        self._digests: list[bytes] = []
        self._stat_chunks: dict[str, list] = {name: [] for name in self.features}

    # --- streaming ----------------------------------------------------------------------------------

    def add(self, record: EpisodeRecord) -> None:
        """Append one episode (frames are buffered and written in row groups)."""
        index = len(self._digests)
        n = record.length
        if n == 0:
            raise ValueError("cannot write an empty episode")
        if record.method != s.ORIGINAL and not self.shapes.relabel:
            raise ValueError(
                f"a {record.method} episode needs the relabel columns: create the writer with "
                "Shapes(relabel=True)"
            )
        columns = record_columns(record, self.features)
        self._digests.append(episode_digest(record.instruction, columns.items()))
        task_index = self._tasks.setdefault(record.instruction, len(self._tasks))
        frame = np.arange(n, dtype=np.int64)
        columns[s.TIMESTAMP] = (frame / s.FPS).astype(np.float32)
        columns[s.FRAME_INDEX] = frame
        columns[s.EPISODE_INDEX] = np.full(n, index, dtype=np.int64)
        columns[s.INDEX] = frame + self._frames
        columns[s.TASK_INDEX] = np.full(n, task_index, dtype=np.int64)
        if self._writer is not None and self._frames_in_file + self._buffered + n > s.FRAMES_PER_FILE:
            self._flush()
            self._next_file()
        arrays = []
        for field in self.schema:
            values = columns[field.name]
            if isinstance(values, list):  # encoded images
                arrays.append(pa.array([{"bytes": b, "path": None} for b in values], type=s.IMAGE_TYPE))
                continue
            self._stat_chunks[field.name].append(values)
            if pa.types.is_fixed_size_list(field.type):
                arrays.append(
                    pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])
                )
            else:
                arrays.append(pa.array(values.reshape(n)))
        if record.images:
            for name in record.images:
                self._stat_chunks[s.IMAGE_PREFIX + name].append(record.images[name])
        self._buffer.append(pa.Table.from_arrays(arrays, schema=self.schema))
        self._buffered += n
        self._record_episode(record, index, n)
        if self._buffered >= ROW_GROUP_FRAMES:
            self._flush()

    def _record_episode(self, record: EpisodeRecord, index: int, n: int) -> None:
        rows = self._episodes
        rows["episode_index"].append(index)
        rows["tasks"].append([record.instruction])
        rows["length"].append(n)
        rows["data/chunk_index"].append(self._file[0])
        rows["data/file_index"].append(self._file[1])
        rows["dataset_from_index"].append(self._frames)
        rows["dataset_to_index"].append(self._frames + n)
        facts = self._facts
        facts["episode_index"].append(index)
        facts["seed"].append(record.seed)
        facts["mode"].append(self.metadata["content"].get("mode", ""))
        facts["length"].append(n)
        facts["success"].append(record.is_success)
        facts["hindsight_step"].append(record.hindsight_step)
        facts["wrong_contact_step"].append(record.wrong_contact_step)
        facts["method"].append(record.method)
        facts["source_episode"].append(record.source_episode)
        self._frames += n

    def _flush(self) -> None:
        if not self._buffer:
            return
        if self._writer is None:
            chunk, file = self._file
            path = self.tmp / s.DATA_PATH.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(path, self.schema, compression="snappy")
        self._writer.write_table(pa.concat_tables(self._buffer))
        self._frames_in_file += self._buffered
        for name, chunks in self._stat_chunks.items():
            if chunks:
                self._stats[name].add(np.concatenate(chunks))
                chunks.clear()
        self._buffer, self._buffered = [], 0

    def _next_file(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        chunk, file = self._file
        self._file = (chunk + 1, 0) if file + 1 == s.CHUNKS_SIZE else (chunk, file + 1)
        self._frames_in_file = 0

    # --- finalising ---------------------------------------------------------------------------------

    def close(self) -> Path:
        """Write the metadata, compute the fingerprint, move the dataset into place; return its path."""
        if not self._digests:
            self.abort()
            raise DatasetError("no episodes were written: a dataset needs at least one episode")
        self._flush()
        self._next_file()
        meta = self.tmp / "meta"
        episodes_path = self.tmp / s.EPISODES_PATH.format(chunk_index=0, file_index=0)
        episodes_path.parent.mkdir(parents=True, exist_ok=True)
        n_episodes = len(self._digests)
        episodes = dict(self._episodes)
        episodes["meta/episodes/chunk_index"] = [0] * n_episodes
        episodes["meta/episodes/file_index"] = [0] * n_episodes
        pq.write_table(pa.table(episodes), episodes_path)
        pq.write_table(tasks_table(list(self._tasks)), meta / "tasks.parquet")
        facts = facts_table(self._facts)
        pq.write_table(facts, self.tmp / s.LANRO_EPISODES_PATH)
        write_json(
            self.tmp / s.STATS_PATH, {name: st.result() for name, st in self._stats.items() if st.count}
        )
        write_json(self.tmp / s.INFO_PATH, self._info(n_episodes))
        fingerprint = dataset_fingerprint(self.metadata["content"], self._digests, facts_bytes(facts))
        record = {
            "lanro_format_version": s.LANRO_FORMAT_VERSION,
            "fingerprint": fingerprint,
            **self.metadata,
            integrity.FILES_KEY: integrity.file_records(self.tmp),
        }
        write_json(self.tmp / s.LANRO_META_PATH, integrity.sealed(record))
        self._move_into_place()
        self.fingerprint = fingerprint
        self._lock.close()
        return self.out

    def _info(self, n_episodes: int) -> dict:
        return {
            "codebase_version": s.CODEBASE_VERSION,
            "robot_type": s.ROBOT_TYPE,
            "total_episodes": n_episodes,
            "total_frames": self._frames,
            "total_tasks": len(self._tasks),
            "chunks_size": s.CHUNKS_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": s.FPS,
            "splits": {"train": f"0:{n_episodes}"},
            "data_path": s.DATA_PATH,
            "video_path": None,
            "features": self.features,
        }

    def _move_into_place(self) -> None:
        try:
            check_new_dataset(self.out, self.overwrite)  # something may have appeared while writing
        except BaseException:
            self.abort()
            raise
        replace_directory(self.tmp, self.out)

    def abort(self) -> None:
        """Discard everything written so far (and release the lock)."""
        try:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
        except OSError:
            pass  # the file is being discarded anyway
        finally:
            self._writer = None
            shutil.rmtree(self.tmp, ignore_errors=True)
            self._lock.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
