"""Damaged or edited datasets, models and policies are refused by every command that reads them, with
one line naming the file, before anything is written; the input is left as it was. Each damage is tried
on a dataset of format 3 (file hashes and a seal) and of format 2 (no hashes: the structural checks
and the content fingerprint alone must find it)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lanro.datasets.cli import main as data
from lanro.eval.cli import main as evaluate
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from tests.reliability.checks import refused, snapshot
from tests.tamper import unhashed


def _data_file(path: Path) -> Path:
    return next(path.glob("data/*/*.parquet"))


def _rewrite(path: Path, change) -> None:
    file = _data_file(path)
    pq.write_table(change(pq.read_table(file)), file)


def _set_column(table: pa.Table, name: str, values: pa.Array) -> pa.Table:
    return table.set_column(table.schema.get_field_index(name), name, values)


def _json(path: Path, relative: str, change) -> None:
    target = path / relative
    payload = json.loads(target.read_text())
    change(payload)
    target.write_text(json.dumps(payload))


def _features(info: dict) -> None:
    info["features"]["observation.state"]["shape"] = [40]


DAMAGES = {
    "swapped-parquet": lambda p, w: shutil.copy(_data_file(w / "def-other"), _data_file(p)),
    "shuffled-rows": lambda p, w: _rewrite(
        p, lambda t: t.take(np.random.default_rng(1).permutation(t.num_rows))
    ),
    "zeroed-rewards": lambda p, w: _rewrite(
        p, lambda t: _set_column(t, "next.reward", pa.array(np.zeros(t.num_rows, np.float32)))
    ),
    "float64-rewards": lambda p, w: _rewrite(
        p, lambda t: _set_column(t, "next.reward", t.column("next.reward").cast(pa.float64()))
    ),
    "truncated-data": lambda p, w: _data_file(p).write_bytes(_data_file(p).read_bytes()[:2000]),
    "deleted-data": lambda p, w: _data_file(p).unlink(),
    "extra-data-file": lambda p, w: shutil.copy(
        _data_file(w / "def-other"), _data_file(p).with_name("file-001.parquet")
    ),
    "changed-vocabulary": lambda p, w: _json(
        p, "meta/lanro.json", lambda m: m["content"]["vocabulary"].reverse()
    ),
    "changed-mode": lambda p, w: _json(p, "meta/lanro.json", lambda m: m["content"].update(mode="color")),
    "wrong-json-type": lambda p, w: _json(
        p, "meta/lanro.json", lambda m: m["content"].update(num_objects="2")
    ),
    "garbled-lanro-json": lambda p, w: (p / "meta/lanro.json").write_text("{"),
    "foreign-tasks": lambda p, w: shutil.copy(w / "color/meta/tasks.parquet", p / "meta/tasks.parquet"),
    "changed-fps": lambda p, w: _json(p, "meta/info.json", lambda i: i.update(fps=10)),
    "data-path-outside": lambda p, w: _json(
        p, "meta/info.json", lambda i: i.update(data_path="../../{chunk_index}-{file_index}.parquet")
    ),
    "observation-shape": lambda p, w: _json(p, "meta/info.json", _features),
    "invalid-stats": lambda p, w: (p / "meta/stats.json").write_text('{"action": 3}'),
    "deleted-lerobot-episodes": lambda p, w: shutil.rmtree(p / "meta/episodes"),
}


def commands(dataset: Path, out: Path) -> dict[str, tuple]:
    """Every command that reads a dataset, as (main, argv)."""
    offline = ["--steps", "1", "--eval-every", "1", "--eval-episodes", "1", "--batch-size", "8"]
    other = dataset.parent / "def-other"
    return {
        "info": (data, ["info", dataset]),
        "validate": (data, ["validate", dataset, "--no-lerobot"]),
        "relabel": (relabel, ["--with", "heir", "--in", dataset, "--out", out]),
        "train": (train, ["--offline", "--dataset", dataset, *offline, "--out", out]),
        "prefill": (train, ["--online", "--prefill", dataset, "--epochs", "1", "--out", out]),
        "merge": (data, ["merge", dataset, other, "--out", out]),
        "export": (data, ["export", dataset, "--out", out]),
        "eval-hipss": (evaluate, ["--hipss", dataset.parent / "hipss", "--dataset", dataset]),
    }


FORMAT_2_COMMANDS = ("info", "train")


@pytest.mark.parametrize("command", list(commands(Path("d"), Path("o"))))
@pytest.mark.parametrize("damage", list(DAMAGES))
def test_damaged_dataset_is_refused(work, capsys, damage, command):
    dataset, out = work / "def-small", work / "out"
    DAMAGES[damage](dataset, work)
    before = snapshot(dataset)
    main, argv = commands(dataset, out)[command]
    refused(capsys, main, argv, 1, str(dataset))
    assert not out.exists(), "nothing is written from damaged input"
    assert snapshot(dataset) == before, "the input is only read"


@pytest.mark.parametrize("command", FORMAT_2_COMMANDS)
@pytest.mark.parametrize("damage", list(DAMAGES))
def test_damaged_format_2_dataset_is_refused(work, capsys, damage, command):
    dataset, out = work / "def-small", work / "out"
    unhashed(dataset)
    DAMAGES[damage](dataset, work)
    main, argv = commands(dataset, out)[command]
    refused(capsys, main, argv, 1, str(dataset))
    assert not out.exists()


def test_derived_datasets_record_the_verified_parent(work, capsys):
    assert relabel(["--with", "heir", "--in", str(work / "def-small"), "--out", str(work / "heir")]) == 0
    meta = json.loads((work / "heir" / "meta/lanro.json").read_text())
    parent = json.loads((work / "def-small" / "meta/lanro.json").read_text())
    assert meta["content"]["parents"][0]["fingerprint"] == parent["fingerprint"]


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (lambda m: m["validation"].update(meaning=1.0), "was edited after the HIPSS model was saved"),
        (lambda m: m["vocabulary"].reverse(), "was edited after the HIPSS model was saved"),
        (lambda m: m.update(format_version=1), "version-1"),
    ],
)
def test_edited_hipss_model_is_refused(work, capsys, change, fragment):
    _json(work, "hipss/hipss.json", change)
    argv = ["--with", "hipss", "--model", work / "hipss", "--in", work / "def-small", "--out", work / "out"]
    refused(capsys, relabel, argv, 1, fragment)
    refused(capsys, evaluate, ["--hipss", work / "hipss", "--dataset", work / "def-small"], 1, fragment)
    assert not (work / "out").exists()


def test_hipss_weights_swapped_are_refused(work, capsys, inputs):
    weights = work / "hipss" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-8] + bytes(8))
    refused(capsys, evaluate, ["--hipss", work / "hipss", "--dataset", work / "def-small"], 1, "hipss")


@pytest.mark.parametrize(
    ("relative", "change", "fragment"),
    [
        ("agent/agent.json", lambda m: m["vocabulary"].reverse(), "damaged or was modified"),
        ("agent/agent.json", lambda m: m.update(mode="color"), "damaged or was modified"),
        ("progress.json", lambda m: m.update(updates=99), "was edited"),
    ],
)
def test_edited_policy_checkpoint_is_refused(work, capsys, relative, change, fragment):
    _json(work / "run" / "checkpoints" / "latest", relative, change)
    refused(capsys, evaluate, ["--policy", work / "run", "--episodes", "1"], 1, fragment)
    refused(capsys, train, ["--resume", work / "run"], 1, fragment)


def test_edited_policy_json_alone_is_refused_by_its_seal(work, capsys):
    agent = work / "agent-alone"  # a policy copied out of its run: no manifest, its seal alone
    shutil.copytree(work / "run" / "checkpoints" / "latest" / "agent", agent)
    _json(agent, "agent.json", lambda m: m["vocabulary"].reverse())
    refused(capsys, evaluate, ["--policy", agent, "--episodes", "1"], 1, "its seal does not match")


def test_damaged_run_state_is_one_line(work, capsys):
    (work / "run" / "config.json").write_text("[1, 2")
    refused(capsys, train, ["--resume", work / "run"], 1, "config.json is damaged")
    (work / "run" / "config.json").write_text('{"trainer": "online", "mode": 3}')
    refused(capsys, train, ["--resume", work / "run"], 1, "config.json was edited after the checkpoint")


CHECKPOINT_DIRECTORIES = [
    "checkpoints/latest",
    "checkpoints/latest/agent",
    "checkpoints/best",
    "checkpoints/best/agent",
]


@pytest.mark.parametrize("given", CHECKPOINT_DIRECTORIES)
@pytest.mark.parametrize("damage", ["progress-null", "extra-file", "critic-byte"])
def test_a_checkpoint_is_checked_whichever_directory_is_given(work, capsys, given, damage):
    from lanro.collect.cli import main as collect

    latest = work / "run" / given.removesuffix("/agent")
    if damage == "progress-null":
        (latest / "progress.json").write_text("null")
    elif damage == "extra-file":
        (latest / "agent" / "extra.bin").write_text("hi")
    else:
        weights = latest / "agent" / "agent.safetensors"
        payload = bytearray(weights.read_bytes())
        payload[-100] ^= 0x40
        weights.write_bytes(bytes(payload))
    refused(capsys, evaluate, ["--policy", work / "run" / given, "--episodes", "1"], 1, "checkpoint")
    argv = [
        "--policy",
        "checkpoint",
        "--checkpoint",
        work / "run" / given,
        "--episodes",
        "2",
        "--out",
        work / "c",
    ]
    refused(capsys, collect, argv, 1, "checkpoint")


@pytest.mark.parametrize("given", CHECKPOINT_DIRECTORIES)
def test_an_intact_checkpoint_directory_is_accepted(work, capsys, given):
    assert evaluate(["--policy", str(work / "run" / given), "--episodes", "1"]) == 0


def test_a_run_whose_metrics_were_deleted_is_refused(work, capsys):
    (work / "run" / "metrics.jsonl").unlink()
    refused(capsys, train, ["--resume", work / "run"], 1, "metrics.jsonl is missing")
