"""Directories that are not valid datasets are rejected with an error naming the file."""

import json
import shutil

import pytest

from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset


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
    with pytest.raises(DatasetError, match="no parquet files"):
        LanroDataset(copy)


def test_version_mismatch(copy):
    info = json.loads((copy / "meta/info.json").read_text())
    info["codebase_version"] = "v2.1"
    (copy / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=r"codebase_version 'v2\.1'"):
        LanroDataset(copy)


def test_frame_count_mismatch(copy):
    info = json.loads((copy / "meta/info.json").read_text())
    info["total_frames"] += 5
    (copy / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="holds 600 frames"):
        LanroDataset(copy)


def test_garbled_json(copy):
    (copy / "meta/lanro.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"lanro\.json is not readable JSON"):
        LanroDataset(copy)


def test_foreign_schema(copy):
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data).drop_columns(["next.hindsight"])
    pq.write_table(table, data)
    with pytest.raises(DatasetError, match="has columns"):
        LanroDataset(copy)
    assert pa  # pyarrow is a core dependency


def test_content_tampering_changes_the_recomputed_fingerprint(copy):
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    data = next(copy.glob("data/*/*.parquet"))
    table = pq.read_table(data)
    column = table.column("next.reward")
    table = table.set_column(table.schema.get_field_index("next.reward"), "next.reward", pc.add(column, 1.0))
    pq.write_table(table, data)
    ds = LanroDataset(copy)
    assert ds.recompute_fingerprint() != ds.fingerprint
