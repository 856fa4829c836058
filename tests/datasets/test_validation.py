"""Directories that are not valid datasets are rejected with an error naming the file: by the file
hashes and seal of format 3, and by the structural checks behind them (a re-sealed edit, or a format-2
dataset without hashes)."""

import shutil

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from tests.tamper import edit_json, reseal, unhashed


@pytest.fixture
def copy(small_dataset, tmp_path):
    target = tmp_path / "copy"
    shutil.copytree(small_dataset, target)
    return target


def test_missing_directory(tmp_path):
    with pytest.raises(DatasetError, match="not a dataset directory"):
        LanroDataset(tmp_path / "nothing")


@pytest.mark.parametrize(
    "relative", ["meta/info.json", "meta/tasks.parquet", "meta/lanro.json", "meta/stats.json"]
)
def test_missing_file_is_named(copy, relative):
    (copy / relative).unlink()
    with pytest.raises(DatasetError, match=relative.split("/")[-1]):
        LanroDataset(copy)


def test_truncated_parquet_is_named(copy):
    data = next(copy.glob("data/*/*.parquet"))
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(DatasetError, match=f"{data.name} is not a readable parquet"):
        LanroDataset(copy)


def test_no_data_files(copy):
    shutil.rmtree(copy / "data")
    with pytest.raises(DatasetError, match=r"file-000\.parquet is missing"):
        LanroDataset(copy)
    reseal(copy)
    with pytest.raises(DatasetError, match="no parquet files"):
        LanroDataset(copy)


def test_version_mismatch(copy):
    edit_json(copy, "meta/info.json", lambda info: info.update(codebase_version="v2.1"))
    with pytest.raises(DatasetError, match=r"codebase_version 'v2\.1'"):
        LanroDataset(copy)


def test_frame_count_mismatch(copy):
    edit_json(copy, "meta/info.json", lambda info: info.update(total_frames=info["total_frames"] + 5))
    with pytest.raises(DatasetError, match="holds 600 frames"):
        LanroDataset(copy)


def test_garbled_json(copy):
    (copy / "meta/lanro.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"lanro\.json is not readable JSON"):
        LanroDataset(copy)


def test_foreign_schema(copy):
    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data).drop_columns(["next.hindsight"])
    pq.write_table(table, data)
    with pytest.raises(DatasetError, match="has columns"):
        LanroDataset(copy)


def _rewrite_rewards(copy, change):
    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data)
    index = table.schema.get_field_index("next.reward")
    column = change(table.column("next.reward")).cast(pa.float32())
    pq.write_table(table.set_column(index, "next.reward", column), data)


def test_content_tampering_is_refused_before_the_data_is_used(copy):
    _rewrite_rewards(copy, lambda column: pc.add(column, 1.0))
    dataset = LanroDataset(copy)  # metadata intact: opening works, the data file is checked on use
    with pytest.raises(DatasetError, match="differs from the file"):
        dataset.column("next.reward")
    reseal(copy)  # hashes recomputed by hand: the content fingerprint still tells
    assert LanroDataset(copy).recompute_fingerprint() != LanroDataset(copy).fingerprint


def test_format_2_dataset_is_verified_by_its_fingerprint(copy):
    unhashed(copy)
    dataset = LanroDataset(copy)
    assert dataset.column("next.reward").shape == (600,)
    _rewrite_rewards(copy, lambda column: pc.multiply(column, 0.0))
    with pytest.raises(DatasetError, match="does not match its fingerprint"):
        LanroDataset(copy).column("next.reward")


def test_float64_columns_are_refused(copy):
    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data)
    index = table.schema.get_field_index("next.reward")
    table = table.set_column(index, "next.reward", table.column("next.reward").cast(pa.float64()))
    pq.write_table(table, data)
    reseal(copy)
    with pytest.raises(DatasetError, match="has type double, expected float"):
        LanroDataset(copy)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda info: info.update(fps=30), "fps is 30"),
        (lambda info: info.update(data_path="../../{chunk_index}/{file_index}.parquet"), "data_path"),
        (lambda info: info["features"]["observation.state"].update(shape=[40]), "features"),
        (lambda info: info["features"]["next.reward"].update(dtype="float64"), "features"),
        (lambda info: info.update(total_episodes="12"), "total_episodes"),
    ],
)
def test_info_fields_are_checked(copy, change, message):
    edit_json(copy, "meta/info.json", change, seal=False)
    with pytest.raises(DatasetError, match=r"seal|differs from the file"):
        LanroDataset(copy)
    reseal(copy)
    with pytest.raises(DatasetError, match=message):
        LanroDataset(copy)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda meta: meta["content"].update(mode="color"), "vocabulary"),
        (lambda meta: meta["content"]["vocabulary"].reverse(), "vocabulary"),
        (lambda meta: meta["content"].update(num_objects="2"), "num_objects"),
        (lambda meta: meta["content"].update(num_objects=3), "observation"),
        (lambda meta: meta.update(fingerprint=7), "fingerprint"),
        (lambda meta: meta["content"].update(parents="x"), "parents"),
    ],
)
def test_lanro_meta_fields_are_typed(copy, change, message):
    edit_json(copy, "meta/lanro.json", change, seal=False)
    with pytest.raises(DatasetError, match="seal"):
        LanroDataset(copy)
    edit_json(copy, "meta/lanro.json", lambda meta: None)  # re-sealed by hand
    with pytest.raises(DatasetError, match=message):
        LanroDataset(copy)


def test_invalid_stats_and_missing_episode_metadata(copy, tmp_path):
    (copy / "meta/stats.json").write_text("[1, 2]")
    reseal(copy)
    with pytest.raises(DatasetError, match=r"stats\.json"):
        LanroDataset(copy)
    second = tmp_path / "second"
    shutil.copytree(copy, second)
    (second / "meta/stats.json").write_text("{}")
    shutil.rmtree(second / "meta/episodes")
    reseal(second)
    with pytest.raises(DatasetError, match=r"episodes holds no parquet"):
        LanroDataset(second)


def test_foreign_tasks_file(copy, tmp_path, mixed_colorshape):
    shutil.copy(next((mixed_colorshape / "meta").glob("tasks.parquet")), copy / "meta/tasks.parquet")
    with pytest.raises(DatasetError, match=r"tasks\.parquet differs"):
        LanroDataset(copy)


def test_extra_data_file_is_refused(copy):
    data = next(copy.glob("data/*/*.parquet"))
    shutil.copy(data, data.with_name("file-001.parquet"))
    with pytest.raises(DatasetError, match=r"file-001\.parquet is not part of the dataset"):
        LanroDataset(copy)


def test_shuffled_rows_are_refused(copy):
    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data)
    pq.write_table(table.take(np.random.default_rng(0).permutation(table.num_rows)), data)
    with pytest.raises(DatasetError, match="differs"):
        LanroDataset(copy).transitions()
