"""Operating-system faults and Ctrl-C: a one-line error naming the path (or what was kept), a non-zero
exit, nothing half-written left behind, and a rerun that works once the fault is gone.

A full disk is produced for real: with a file-size limit (``ulimit -f``: writes fail with EFBIG) in a
subprocess, and, where this user may mount one, on a tiny tmpfs (writes fail with ENOSPC)."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from lanro.collect.cli import main as collect
from lanro.datasets.cli import main as data
from lanro.eval.cli import main as evaluate
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from tests.reliability.checks import error_lines, hidden_leftovers, refused

OFFLINE = ["--offline", "--steps", "4", "--eval-every", "2", "--eval-episodes", "1", "--batch-size", "16"]
MODULES = {
    "collect": "lanro.collect.cli",
    "relabel": "lanro.relabel.cli",
    "train": "lanro.train.cli",
    "data": "lanro.datasets.cli",
    "eval": "lanro.eval.cli",
}


def writers(work: Path, out: Path) -> dict[str, tuple[str, list]]:
    """Every command that writes something, as (command, argv) writing into ``out``."""
    return {
        "collect": ("collect", ["--episodes", "12", "--out", out]),
        "relabel": ("relabel", ["--with", "heir", "--in", work / "def-small", "--out", out]),
        "hipss-save": (
            "relabel",
            [
                *["--with", "hipss", "--in", work / "def-expert", "--out", out, "--epochs", "2"],
                *["--save-model", out.parent / "model", "--force"],
            ],
        ),
        "merge": ("data", ["merge", work / "def-small", work / "def-other", "--out", out]),
        "export": ("data", ["export", work / "def-small", "--out", out]),
        "train": ("train", [*OFFLINE, "--dataset", work / "def-small", "--out", out]),
        "eval": ("eval", ["--policy", work / "run", "--episodes", "1", "--out", out]),
        "eval-video": ("eval", ["--policy", work / "run", "--episodes", "1", "--video", "1", "--out", out]),
        "plot": ("eval", ["--compare", work / "run", "--plot", out]),
    }


def run_limited(command: str, argv: list, limit_bytes: int) -> subprocess.CompletedProcess:
    """The command in a subprocess that may write no file larger than ``limit_bytes``."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes fail with EFBIG instead of killing
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    env = {**os.environ, "LANRO_NO_PROGRESS": "1"}
    return subprocess.run(
        [sys.executable, "-m", MODULES[command], *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        preexec_fn=limit,
    )


@pytest.mark.parametrize("name", list(writers(Path("w"), Path("o"))))
def test_disk_full_is_one_line_and_leaves_nothing(work, tmp_path, name, capsys):
    target = tmp_path / "target"
    target.mkdir()
    out = target / "out"
    command, argv = writers(work, out)[name]
    result = run_limited(command, argv, 200)
    lines = error_lines(result.stderr)
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr and len(lines) == 1, result.stderr
    assert "File too large" in lines[0] and "ulimit" in lines[0], lines[0]
    assert not out.exists() and hidden_leftovers(target) == []
    main = {"collect": collect, "relabel": relabel, "train": train, "data": data, "eval": evaluate}[command]
    assert main([str(a) for a in argv]) == 0, "the rerun works once there is space"


def mount_tiny(path: Path, size: str, options: str = "") -> bool:
    """Mount a tmpfs of ``size`` at ``path`` (True), or False where this user may not."""
    path.mkdir()
    try:
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size}{options}", "tmpfs", str(path)], capture_output=True
        )
    except OSError:
        return False
    return done.returncode == 0


@pytest.mark.parametrize("name", ["collect", "relabel", "merge", "export"])
def test_no_space_left_on_a_real_filesystem(work, tmp_path, name):
    disk = tmp_path / "disk"
    if not mount_tiny(disk, "64k"):
        pytest.skip("mounting a tmpfs needs root")
    try:
        out = disk / "out"
        command, argv = writers(work, out)[name]
        env = {**os.environ, "LANRO_NO_PROGRESS": "1"}
        result = subprocess.run(
            [sys.executable, "-m", MODULES[command], *map(str, argv)],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
        )
        lines = error_lines(result.stderr)
        assert result.returncode == 1 and len(lines) == 1, result.stderr
        assert "No space left on device" in lines[0] or "MB free" in lines[0], lines[0]
        assert "Traceback" not in result.stderr
        assert not out.exists() and hidden_leftovers(disk) == []
    finally:
        subprocess.run(["umount", str(disk)], check=False)


@pytest.mark.parametrize("name", ["collect", "train", "eval"])
def test_read_only_filesystem(work, tmp_path, capsys, name):
    disk = tmp_path / "disk"
    if not mount_tiny(disk, "1m", ",ro"):
        pytest.skip("mounting a tmpfs needs root")
    try:
        command, argv = writers(work, disk / "out")[name]
        main = {"collect": collect, "train": train, "eval": evaluate}[command]
        refused(capsys, main, argv, 1, "Read-only file system")
    finally:
        subprocess.run(["umount", str(disk)], check=False)


@pytest.mark.parametrize("name", list(writers(Path("w"), Path("o"))))
def test_parent_is_a_file(work, tmp_path, capsys, name):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    command, argv = writers(work, blocker / "out")[name]
    main = {"collect": collect, "relabel": relabel, "train": train, "data": data, "eval": evaluate}[command]
    refused(capsys, main, argv, 1, str(blocker))
    assert blocker.read_text() == "not a directory"


def interrupt(*args, **kwargs):
    """Stands in for a step of the work: the user presses Ctrl-C here."""
    raise KeyboardInterrupt


INTERRUPTS = {  # where the Ctrl-C lands (a function the command calls mid-work), and what it says
    "collect": ("lanro.collect.episodes.rollout", "nothing was written"),
    "relabel": ("lanro.relabel.pipeline.relabelled_record", "was not created"),
    "merge": ("lanro.datasets.writer.DatasetWriter.add", "nothing was written"),
    "export": ("lanro.datasets.export_minari.spaces_json", "nothing was written"),
    "eval": ("lanro.eval.policy_eval.rollout", "nothing was written"),
    "eval-video": ("lanro.eval.video.write_mp4", "nothing was written"),
    "train": ("lanro.train.offline.evaluate", "no checkpoint was written"),
}


@pytest.mark.parametrize("name", list(INTERRUPTS))
def test_ctrl_c_is_one_line_and_leaves_nothing(work, tmp_path, capsys, monkeypatch, name):
    target, note = INTERRUPTS[name]
    monkeypatch.setattr(target, interrupt)
    out = tmp_path / "out"
    command, argv = writers(work, out)[name]
    main = {"collect": collect, "relabel": relabel, "train": train, "data": data, "eval": evaluate}[command]
    line = refused(capsys, main, argv, 130, "interrupted")
    assert note in line
    assert not out.exists() and hidden_leftovers(tmp_path) == []


def test_ctrl_c_after_a_checkpoint_says_how_to_resume(work, tmp_path, capsys, monkeypatch):
    from lanro.train import offline

    real = offline.evaluate
    calls = {"n": 0}

    def second_evaluation_interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(offline, "evaluate", second_evaluation_interrupted)
    out = tmp_path / "run"
    line = refused(
        capsys, train, [*OFFLINE, "--dataset", work / "def-small", "--out", out], 130, "interrupted"
    )
    assert f"lanro-train --resume {out}" in line
    monkeypatch.setattr(offline, "evaluate", real)
    assert train(["--resume", str(out)]) == 0
