"""Provenance: one builder of ``meta/lanro.json`` for every writer, one reader, one compatibility."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.datasets.merge import merge
from lanro.datasets.provenance import (
    COMPATIBILITY_KEYS,
    Environment,
    check_compatible,
    check_matches,
    dataset_metadata,
    recorded_mode,
)
from lanro.datasets.reader import LanroDataset
from lanro.hindsight.relabelling import RelabelConfig
from lanro.relabel.pipeline import relabel_dataset

CONTENT_KEYS = {"env_id", "env_kwargs", "mode", "num_objects", "vocabulary", "observation_size"}
CONTENT_KEYS |= {"observation_version"}
CONTENT_KEYS |= {"source", "parents"}
CREATED_KEYS = {"tool", "created_at", "command"}


def lanro_json(path: Path) -> dict:
    return json.loads((path / "meta" / "lanro.json").read_text())


@pytest.fixture(scope="module")
def family(tmp_path_factory, small_dataset) -> dict[str, Path]:
    """A collection, one without the expert signal, one in another mode, a relabelled one, and a merge
    of the first two."""
    root = tmp_path_factory.mktemp("provenance")
    plain = CollectConfig(mode="colorshape", episodes=3, policy="expert", seed=3, hindsight_prob=0.0)
    collect(plain, root / "plain")
    other = CollectConfig(mode="default", episodes=2, policy="expert", seed=3, hindsight_prob=0.0)
    collect(other, root / "default")
    relabel_dataset(LanroDataset(small_dataset), root / "heir", "heir", RelabelConfig())
    merge([LanroDataset(small_dataset), LanroDataset(root / "plain")], root / "merged")
    names = ("plain", "default", "heir", "merged")
    return {"collect": small_dataset, **{name: root / name for name in names}}


def test_every_writer_records_the_same_fields(family):
    for name, path in family.items():
        meta = lanro_json(path)
        assert set(meta["content"]) == CONTENT_KEYS, name
        assert CREATED_KEYS <= set(meta["created"]), name
    assert lanro_json(family["heir"])["content"]["parents"][0]["how"] == "relabel heir"


def test_the_reader_gives_the_environment_the_builder_made(family):
    dataset = LanroDataset(family["collect"])
    built = Environment.build(dataset.environment.env_id, dataset.environment.env_kwargs, "colorshape", 2)
    assert built == dataset.environment
    assert built.as_content() == {k: dataset.content[k] for k in built.as_content()}
    assert dataset.source["kind"] == "collect" and dataset.parents == []
    assert recorded_mode(family["collect"]) == "colorshape"
    assert recorded_mode(family["collect"] / "meta") is None


def test_a_derived_dataset_keeps_its_parents_environment(family):
    parent, child = LanroDataset(family["collect"]), LanroDataset(family["heir"])
    assert child.environment == parent.environment
    assert child.parents == [{"name": parent.name, "fingerprint": parent.fingerprint, "how": "relabel heir"}]


def test_a_merge_of_different_settings_records_each(family):
    merged = LanroDataset(family["merged"])
    parts = [LanroDataset(family["collect"]), LanroDataset(family["plain"])]
    assert parts[0].environment.env_id != parts[1].environment.env_id  # with and without the expert
    assert merged.source["environments"] == [
        {"env_id": p.environment.env_id, "env_kwargs": p.environment.env_kwargs} for p in parts
    ]
    assert merged.num_episodes == sum(p.num_episodes for p in parts)


def test_one_compatibility_names_the_differing_key(family):
    ours, theirs = LanroDataset(family["collect"]), LanroDataset(family["default"])
    for doing in ("merge", "train on"):
        expected = f"cannot {doing} .*: mode differs \\('colorshape' vs 'default'\\)"
        with pytest.raises(DatasetError, match=expected):
            check_compatible([ours, theirs], doing)
    check_compatible([ours, LanroDataset(family["plain"])], "merge")  # the expert signal may differ
    run = Environment.build("PandaNLReach2-v0", {}, "default", 2)
    with pytest.raises(DatasetError, match="its mode 'colorshape' does not match the run's mode 'default'"):
        check_matches(ours, run, "--prefill", "the run")
    three = Environment.build("PandaNLReach2ColorShape-v0", {}, "colorshape", 3)
    with pytest.raises(DatasetError, match="num_objects differs"):
        check_matches(ours, three, "--prefill", "the run")
    assert COMPATIBILITY_KEYS == (
        "mode",
        "num_objects",
        "vocabulary",
        "observation_size",
        "observation_version",
    )


def test_the_builder_is_the_only_place_metadata_is_assembled():
    source = Path(__file__).resolve().parents[2] / "src" / "lanro"
    assembling = [
        path.relative_to(source).as_posix()
        for path in source.rglob("*.py")
        if re.search(r'"parents": \[|"created": \{', path.read_text())
    ]
    assert assembling == ["datasets/provenance.py"]
    meta = dataset_metadata(Environment.build("x", {}, "shape", 1), {"kind": "test"}, "cmd", extra=1)
    assert meta["created"]["extra"] == 1 and meta["content"]["parents"] == []
