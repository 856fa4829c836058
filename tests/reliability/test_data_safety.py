"""Nothing a user has is deleted or replaced unless they asked, and then only a directory of the kind
the command writes, only after every check has passed; an output never equals or overlaps an input;
one writer per dataset and per run at a time."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from lanro.collect.cli import main as collect
from lanro.datasets.cli import main as data
from lanro.datasets.reader import LanroDataset
from lanro.locking import lock_path
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from tests.reliability.checks import refused, snapshot

OFFLINE = ["--offline", "--steps", "2", "--eval-every", "1", "--eval-episodes", "1", "--batch-size", "16"]


@pytest.fixture
def user_files(tmp_path):
    """A directory holding a user's own files (not a dataset, not a run)."""
    folder = tmp_path / "mine"
    (folder / "notes").mkdir(parents=True)
    (folder / "notes" / "thesis.tex").write_text("chapter 1")
    (folder / "results.csv").write_text("a,b\n1,2\n")
    return folder


def test_record_never_replaces_a_users_directory(work, user_files, capsys):
    before = snapshot(user_files)
    refused(capsys, train, ["--online", "--record", user_files, "--out", work / "r"], 1, "already exists")
    refused(
        capsys,
        train,
        ["--online", "--record", user_files, "--overwrite", "--out", work / "r"],
        1,
        "is not a dataset (no meta/lanro.json)",
    )
    assert snapshot(user_files) == before and not (work / "r").exists()


def test_record_never_replaces_a_dataset_without_overwrite(work, capsys):
    before = snapshot(work / "def-other")
    refused(
        capsys, train, ["--online", "--record", work / "def-other", "--out", work / "r"], 1, "already exists"
    )
    assert snapshot(work / "def-other") == before


@pytest.mark.parametrize("option", ["--dataset", "--prefill"])
def test_out_equal_to_an_input_is_refused_and_the_input_kept(work, capsys, option):
    before = snapshot(work / "def-small")
    args = ["--offline", "--dataset"] if option == "--dataset" else ["--online", "--prefill"]
    refused(
        capsys, train, [*args, work / "def-small", "--out", work / "def-small", "--overwrite"], 1, "the input"
    )
    assert snapshot(work / "def-small") == before
    assert (
        LanroDataset(work / "def-small").recompute_fingerprint()
        == LanroDataset(work / "def-small").fingerprint
    )


def test_out_inside_an_input_is_refused(work, capsys):
    before = snapshot(work / "def-small")
    refused(
        capsys,
        train,
        [*OFFLINE, "--dataset", work / "def-small", "--out", work / "def-small" / "run"],
        1,
        "overlaps",
    )
    assert snapshot(work / "def-small") == before


def test_overwrite_keeps_the_old_run_when_a_check_fails(work, capsys):
    run_before = snapshot(work / "run")
    damaged = work / "def-other"
    data_file = next(damaged.glob("data/*/*.parquet"))
    data_file.write_bytes(data_file.read_bytes()[:-10] + b"0123456789")
    refused(
        capsys,
        train,
        [*OFFLINE, "--dataset", damaged, "--out", work / "run", "--overwrite"],
        1,
        "file-000.parquet",
    )
    assert snapshot(work / "run") == run_before


def test_overwrite_replaces_only_a_run_directory(work, user_files, capsys):
    before = snapshot(user_files)
    refused(
        capsys,
        train,
        [*OFFLINE, "--dataset", work / "def-small", "--out", user_files, "--overwrite"],
        1,
        "not a run",
    )
    assert snapshot(user_files) == before


@pytest.mark.parametrize("command", ["collect", "relabel", "merge"])
def test_overwrite_replaces_only_a_dataset(work, user_files, capsys, command):
    before = snapshot(user_files)
    if command == "collect":
        main, argv = collect, ["--episodes", "2", "--out", user_files, "--overwrite"]
    elif command == "relabel":
        main, argv = (
            relabel,
            ["--with", "heir", "--in", work / "def-small", "--out", user_files, "--overwrite"],
        )
    else:
        main, argv = (
            data,
            ["merge", work / "def-small", work / "def-other", "--out", user_files, "--overwrite"],
        )
    refused(capsys, main, argv, 1, "is not a dataset (no meta/lanro.json)")
    assert snapshot(user_files) == before


def test_a_file_is_never_replaced(work, capsys):
    target = work / "a-file"
    target.write_text("keep me")
    refused(capsys, collect, ["--episodes", "2", "--out", target, "--overwrite"], 1, "is a file")
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("command", ["relabel", "merge"])
def test_output_equal_to_an_input_is_refused(work, capsys, command):
    before = snapshot(work / "def-small")
    if command == "relabel":
        refused(
            capsys,
            relabel,
            ["--with", "heir", "--in", work / "def-small", "--out", work / "def-small"],
            1,
            "input",
        )
    else:
        argv = ["merge", work / "def-small", work / "def-other", "--out", work / "def-small", "--overwrite"]
        refused(capsys, data, argv, 1, "is the input")
    assert snapshot(work / "def-small") == before


def test_hipss_save_model_never_replaces_a_users_directory(work, user_files, capsys):
    before = snapshot(user_files)
    argv = ["--with", "hipss", "--in", work / "def-expert", "--out", work / "x", "--save-model", user_files]
    refused(capsys, relabel, [*argv, "--overwrite"], 1, "is not a HIPSS model")
    assert snapshot(user_files) == before and not (work / "x").exists()


def hold_lock(target) -> subprocess.Popen:
    """Another process holding the lock of ``target`` (as a running command does)."""
    code = (
        "import sys, time\n"
        "from lanro.locking import exclusive\n"
        f"with exclusive({str(target)!r}):\n"
        "    print('held', flush=True)\n"
        "    time.sleep(60)\n"
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    return process


def test_two_resumes_of_one_run_do_not_interleave(work, capsys):
    holder = hold_lock(work / "run")
    try:
        metrics = (work / "run" / "metrics.jsonl").read_text()
        refused(
            capsys,
            train,
            ["--resume", work / "run"],
            1,
            f"in use by another lanro command (process {holder.pid})",
        )
        assert (work / "run" / "metrics.jsonl").read_text() == metrics
    finally:
        holder.kill()
        holder.wait()
    assert train(["--resume", str(work / "run")]) == 0  # the lock died with its holder: resumes now
    assert not lock_path(work / "run").exists()


def test_two_collections_into_one_out(work, capsys):
    from lanro.collect.collector import partial_dir

    out = work / "ds"
    holder = hold_lock(partial_dir(out))
    try:
        refused(capsys, collect, ["--episodes", "2", "--out", out], 1, "in use by another lanro command")
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    assert collect(["--episodes", "2", "--out", str(out)]) == 0  # the lock died with its process


def test_a_second_writer_of_one_dataset_waits_for_nobody(work, capsys):
    holder = hold_lock(work / "merged")
    started = time.monotonic()
    try:
        argv = ["merge", work / "def-small", work / "def-other", "--out", work / "merged"]
        refused(capsys, data, argv, 1, "in use by another lanro command")
    finally:
        holder.kill()
        holder.wait()
    assert time.monotonic() - started < 30


def test_eval_and_collect_outputs_never_land_in_their_inputs(work, capsys):
    from lanro.eval.cli import main as evaluate

    before = snapshot(work / "run")
    refused(
        capsys,
        evaluate,
        ["--policy", work / "run", "--episodes", "1", "--out", work / "run"],
        1,
        "is the input",
    )
    argv = [
        "--policy",
        "checkpoint",
        "--checkpoint",
        work / "run",
        "--episodes",
        "2",
        "--out",
        work / "run" / "d",
    ]
    refused(capsys, collect, argv, 1, "lies inside the run")
    assert snapshot(work / "run") == before


@pytest.mark.parametrize("dataset_id", ["../../x-v0", "lanro/../../../x-v0", "/tmp/x-v0", "lanro/.hidden-v0"])
def test_a_minari_id_never_leads_outside_out(work, tmp_path, capsys, dataset_id):
    out = tmp_path / "deep" / "minari"
    before = sorted(p.name for p in tmp_path.iterdir())
    refused(
        capsys,
        data,
        ["export", work / "def-small", "--out", out, "--dataset-id", dataset_id],
        1,
        "minari dataset id",
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == before and not out.exists()


@pytest.mark.parametrize("address", ["127.0.0.1:1", "ray://127.0.0.1:1"])
def test_an_unreachable_cluster_is_one_line_within_seconds(work, address):
    pytest.importorskip("ray")
    from tests.reliability.checks import error_lines

    started = time.monotonic()
    argv = ["--episodes", "2", "--backend", "ray", "--address", address, "--out", str(work / "ray-out")]
    result = subprocess.run(  # a fresh process: no Ray instance of another test to reuse
        [sys.executable, "-m", "lanro.collect.cli", *argv], capture_output=True, text=True, timeout=120
    )
    lines = error_lines(result.stderr)
    assert result.returncode == 1 and len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert f"--address {address}" in lines[0]
    assert time.monotonic() - started < 30 and not (work / "ray-out").exists()


@pytest.mark.parametrize(
    ("command", "where"),
    [
        ("export", "def-small"),
        ("export", "def-small/meta"),
        ("export", "def-other"),
        ("export", "run"),
        ("collect", "def-other/meta/new"),
        ("merge", "run/merged"),
        ("relabel", "hipss/heir"),
        ("eval", "def-other/evals"),
        ("train", "def-other/meta/run"),
    ],
)
def test_outputs_never_land_inside_a_dataset_run_or_model(work, capsys, command, where):
    from lanro.eval.cli import main as evaluate

    out = work / where
    owner = work / where.split("/")[0]
    before = snapshot(owner)
    small = work / "def-small"
    argv = {
        "export": (data, ["export", small, "--out", out]),
        "collect": (collect, ["--episodes", "2", "--out", out]),
        "merge": (data, ["merge", small, work / "def-other", "--out", out]),
        "relabel": (relabel, ["--with", "heir", "--in", small, "--out", out]),
        "eval": (evaluate, ["--policy", work / "run", "--episodes", "1", "--out", out]),
        "train": (train, [*OFFLINE, "--dataset", small, "--out", out]),
    }[command]
    refused(capsys, *argv, 1, "the input" if where.startswith("def-small") else "lies inside the")
    assert snapshot(owner) == before


def test_compare_plot_never_replaces_a_file_or_writes_into_a_run(work, user_files, capsys):
    from lanro.eval.cli import main as evaluate

    notes = user_files / "results.csv"
    before, run_before = snapshot(user_files), snapshot(work / "run")
    refused(capsys, evaluate, ["--compare", work / "run", "--plot", notes], 1, "already exists")
    refused(capsys, evaluate, ["--compare", work / "run", "--plot", work / "run" / "c.png"], 1, "overlaps")
    refused(
        capsys, evaluate, ["--compare", work / "run", "--plot", work / "def-small/meta/c.png"], 1, "inside"
    )
    refused(
        capsys, evaluate, ["--compare", work / "run", "--plot", user_files / "notes"], 1, "is a directory"
    )
    refused(capsys, evaluate, ["--compare", work / "run", work / "run"], 2, "twice")
    assert snapshot(user_files) == before and snapshot(work / "run") == run_before
    assert evaluate(["--compare", str(work / "run"), "--plot", str(notes), "--overwrite"]) == 0


def test_eval_never_replaces_a_summary_without_overwrite(work, user_files, capsys):
    from lanro.eval.cli import main as evaluate

    (user_files / "summary.json").write_text("mine")
    argv = ["--policy", work / "run", "--episodes", "1", "--out", user_files]
    refused(capsys, evaluate, argv, 1, "already exists")
    assert (user_files / "summary.json").read_text() == "mine"


def test_the_same_input_twice_is_refused(work, capsys):
    link = work / "link"
    link.symlink_to(work / "def-small")
    argv = [*OFFLINE, "--dataset", work / "def-small", "--dataset", link, "--out", work / "r"]
    refused(capsys, train, argv, 2, "is given twice")
    assert not (work / "r").exists()


@pytest.mark.parametrize("root", ["a-file", "missing"])
def test_a_data_root_that_is_not_a_directory(work, capsys, root):
    (work / "a-file").write_text("x")
    refused(capsys, data, ["--root", work / root, "list"], 1, "the data root")
