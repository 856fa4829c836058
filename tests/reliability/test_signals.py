"""Real signals sent to running commands: Ctrl-C (SIGINT) and SIGTERM stop a collection or a training
cleanly with one line saying what was kept, and the work resumes to the uninterrupted result."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lanro.collect.collector import collect, partial_dir
from lanro.collect.config import CollectConfig
from lanro.commands import run_command
from lanro.progress import progress_bar
from lanro.runtime.run_dir import RunDirectory
from lanro.stopping import check_stop
from lanro.train.cli import main as train
from tests.reliability.checks import error_lines, hidden_leftovers

# 48 episodes in 10 shards: the signal comes after the first, with seconds of work left (the command is
# frozen before it is signalled, so it cannot finish first)
CONFIG = CollectConfig(mode="default", episodes=48, policy="mixed", seed=2, hindsight_prob=0.25)
ARGS = ["--episodes", "48", "--policy", "mixed", "--seed", "2", "--hindsight-prob", "0.25", "--workers", "1"]
ENV = {**os.environ, "LANRO_NO_PROGRESS": "1"}


def default_sigint() -> None:
    """In the child: SIGINT as in a terminal (a test run started in the background, e.g. under nohup,
    would otherwise hand its children an ignored SIGINT)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(module: str, argv: list, own_group: bool = False) -> subprocess.Popen:
    """The command running in its own process (``own_group``: in its own process group, as a
    terminal's foreground job)."""
    return subprocess.Popen(
        [sys.executable, "-m", module, *map(str, argv)],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
        start_new_session=own_group,
    )


def wait_for(condition, within_s: float = 120.0) -> None:
    """Poll until ``condition()`` holds."""
    deadline = time.monotonic() + within_s
    while not condition():
        assert time.monotonic() < deadline, "the command never got there"
        time.sleep(0.05)


def signal_midway(process: subprocess.Popen, signum: int, unfinished) -> str:
    """Send ``signum`` while the command is certainly mid-way: it is frozen (SIGSTOP) first, checked
    to be running with ``unfinished()`` true, and the signal is delivered as it resumes."""
    process.send_signal(signal.SIGSTOP)
    try:
        assert process.poll() is None and unfinished(), "the command finished before it was signalled"
        process.send_signal(signum)
    finally:
        process.send_signal(signal.SIGCONT)
    return signal_state(process.pid)


def signal_state(pid: int) -> str:
    """Each thread's blocked, ignored and caught signals (for a failure's message)."""
    lines = []
    for task in sorted(Path(f"/proc/{pid}/task").glob("*")):
        try:
            status = (task / "status").read_text()
        except OSError:
            continue
        fields = [
            line
            for line in status.splitlines()
            if line.startswith(("Name", "SigBlk", "SigIgn", "SigCgt", "SigPnd", "ShdPnd"))
        ]
        lines.append(" ".join(fields))
    return "; ".join(lines)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> str:
    """The fingerprint of the uninterrupted collection."""
    return collect(CONFIG, tmp_path_factory.mktemp("signals") / "reference").fingerprint


@pytest.mark.parametrize(
    ("signum", "code", "word"),
    [
        (signal.SIGINT, 130, "interrupted"),
        # the same path with another signal: behind the slow marker, the default suite near its budget
        pytest.param(signal.SIGTERM, 143, "terminated", marks=pytest.mark.slow),
    ],
)
def test_a_signalled_collection_resumes_to_the_same_dataset(tmp_path, reference, signum, code, word):
    out = tmp_path / "ds"
    process = start("lanro.collect.cli", [*ARGS, "--out", out])
    try:
        wait_for(lambda: len(list((partial_dir(out) / "shards").glob("*.npz"))) >= 1)
        state = signal_midway(process, signum, lambda: not out.exists())
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()  # never outlives the test
    lines = error_lines(err)
    assert process.returncode == code, f"{err}\nsignal state when signalled: {state}"
    assert "Traceback" not in err and len(lines) == 1, err
    assert word in lines[0] and "--resume" in lines[0]
    assert not out.exists()
    assert collect(CONFIG, out, resume=True).fingerprint == reference


def test_a_signalled_training_resumes(tmp_path, inputs):
    out = tmp_path / "run"
    argv = ["--offline", "--dataset", inputs / "def-small", "--steps", "200", "--eval-every", "10"]
    argv += ["--eval-episodes", "1", "--batch-size", "16", "--threads", "1", "--out", out]
    process = start("lanro.train.cli", argv)
    try:
        wait_for(lambda: (out / "checkpoints" / "latest" / "progress.json").is_file())
        signal_midway(process, signal.SIGINT, lambda: (out / "metrics.jsonl").read_text().count("\n") < 20)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()  # never outlives the test
    lines = error_lines(err)
    assert process.returncode == 130 and len(lines) == 1 and "Traceback" not in err, err
    assert f"lanro-train --resume {out}" in lines[0]
    assert train(["--resume", str(out)]) == 0
    assert [row["updates"] for row in RunDirectory(Path(out)).metrics()] == list(range(10, 201, 10))


# Imported first (via PYTHONPATH): as the command's own module starts to load (its libraries load
# after it, Ctrl-C held back), writes the marker the test waits for, then waits until the test's Ctrl-C
# is pending, so the signal always lands while the libraries load. A fixed sleep in the test did not:
# on a loaded machine the command sometimes finished first (CI, stop 31)
PAUSE_IN_COMMAND_IMPORT = """
import os, signal, sys, time


class PauseAtCommandImport:
    def __init__(self):
        self.done = False

    def find_spec(self, name, path=None, target=None):
        if not self.done and name.startswith("lanro.") and name.endswith(".cli"):
            self.done = True
            open(os.environ["LANRO_TEST_MARKER"], "w").close()
            deadline = time.monotonic() + 10  # another thread may take the signal; go on after 10 s
            while signal.SIGINT not in signal.sigpending() and time.monotonic() < deadline:
                time.sleep(0.01)
        return None


sys.meta_path.insert(0, PauseAtCommandImport())
"""


@pytest.mark.parametrize(
    "script", ["lanro-relabel", "lanro-train", "lanro-eval", "lanro-data", "lanro-collect"]
)
def test_ctrl_c_while_the_libraries_load_is_one_line(tmp_path, inputs, script):
    argv = {
        "lanro-relabel": ["--with", "heir", "--in", inputs / "def-small", "--out", tmp_path / "x"],
        "lanro-train": [
            "--offline",
            "--dataset",
            inputs / "def-small",
            "--steps",
            "2",
            "--out",
            tmp_path / "x",
        ],
        "lanro-eval": ["--policy", inputs / "run", "--episodes", "1"],
        "lanro-data": ["info", inputs / "def-small"],
        "lanro-collect": ["--episodes", "2", "--out", tmp_path / "x"],
    }[script]
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(PAUSE_IN_COMMAND_IMPORT)
    marker = tmp_path / "loading"
    executable = Path(sys.executable).parent / script
    process = subprocess.Popen(
        [str(executable), *map(str, argv)],
        env={**ENV, "PYTHONPATH": str(hook), "LANRO_TEST_MARKER": str(marker)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        wait_for(marker.exists)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()  # never outlives the test, whatever happened
    lines = error_lines(err)
    assert process.returncode == 130, err
    assert "Traceback" not in err and len(lines) == 1 and "interrupted" in lines[0], err
    assert not (tmp_path / "x").exists()


# Imported first (via PYTHONPATH): sends the process a Ctrl-C at the moment the package's own import
# holds it back (while gymnasium loads to register the environments), so that it arrives as that
# import ends, the moment a loaded machine hit by chance
INTERRUPT_IN_PACKAGE_IMPORT = """
import os, signal, sys


class InterruptOnRegistration:
    def find_spec(self, name, path=None, target=None):
        if name == "lanro.env.registration":
            os.kill(os.getpid(), signal.SIGINT)
        return None


sys.meta_path.insert(0, InterruptOnRegistration())
"""


@pytest.mark.parametrize("script", ["lanro-data", "lanro-train"])
def test_ctrl_c_held_back_by_the_package_import_is_one_line(tmp_path, script):
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(INTERRUPT_IN_PACKAGE_IMPORT)
    result = subprocess.run(
        [str(Path(sys.executable).parent / script), "--help"],
        env={**ENV, "PYTHONPATH": str(hook)},
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=default_sigint,
    )
    lines = error_lines(result.stderr)
    assert result.returncode == 130, result.stderr
    assert "Traceback" not in result.stderr and lines == [f"{script}: interrupted; nothing was written"]
    assert "usage" not in result.stdout


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_swallowed_interrupt_still_stops_the_command_at_its_next_step(signum, code, capsys):
    """A library that clears the KeyboardInterrupt a signal raised cannot make the command run on."""
    steps = []
    # as in a terminal (a test run in the background, e.g. under nohup, ignores SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    def body() -> int:
        bar = progress_bar(10, "step", "work")
        for step in range(10):
            if step == 3:
                try:  # a library swallowing the signal's exception
                    os.kill(os.getpid(), signum)
                    time.sleep(1.0)
                except KeyboardInterrupt:
                    pass
            bar.update(1)
            steps.append(step)
        return 0

    try:
        assert run_command("lanro-test", body, on_interrupt=lambda: "nothing was written") == code
    finally:
        signal.signal(signal.SIGINT, previous)
    assert steps == [0, 1, 2]
    assert "nothing was written" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is not None and check_stop() is None  # handlers restored


def test_an_interrupt_inside_a_finaliser_is_not_reported_and_still_stops(capsys):
    """Ctrl-C landing where exceptions cannot propagate (a ``__del__``, a weakref callback of the import
    machinery) prints no "Exception ignored" traceback; the command stops at its next step, and other
    unraisable exceptions are still reported."""
    steps = []
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    class Interrupted:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)  # the handler runs here, inside the finaliser

    class Broken:
        def __del__(self):
            raise ValueError("a finaliser's own error")

    def body() -> int:
        bar = progress_bar(10, "step", "work")
        for step in range(10):
            if step == 2:
                Broken()
            if step == 3:
                Interrupted()
            bar.update(1)
            steps.append(step)
        return 0

    reported = []
    hook, sys.unraisablehook = sys.unraisablehook, lambda report: reported.append(report.exc_value)
    try:
        assert run_command("lanro-test", body, on_interrupt=lambda: "nothing was written") == 130
    finally:
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = hook
    assert steps == [0, 1, 2]
    assert [type(error) for error in reported] == [ValueError]  # the finaliser's own error, not the stop
    err = capsys.readouterr().err
    assert "KeyboardInterrupt" not in err and "nothing was written" in err


@pytest.mark.parametrize("command", ["collect", "train", "eval"])
def test_ctrl_c_to_the_process_group_is_one_line_with_workers(command, tmp_path, inputs):
    """A terminal's Ctrl-C reaches every process of the group: the workers stay silent and are stopped,
    the command prints its one line."""
    out = tmp_path / "out"
    if command == "collect":
        # 120 episodes: the group's signal is not frozen in, so the collection must last beyond it
        argv = ["--episodes", "120", *ARGS[2:-2], "--workers", "2", "--out", out]
        module, started = "lanro.collect.cli", lambda: any((partial_dir(out) / "shards").glob("*.npz"))
    elif command == "train":
        argv = ["--online", "--mode", "default", "--workers", "2", "--epochs", "5", "--cycles", "4"]
        argv += ["--episodes-per-worker", "1", "--updates-per-cycle", "2", "--batch-size", "32", "--out", out]
        module, started = "lanro.train.cli", lambda: (out / "metrics.jsonl").is_file()
    else:  # 2,000 episodes: minutes of rollouts on the two workers, started once both are up
        argv = ["--policy", inputs / "run", "--episodes", "2000", "--workers", "2", "--out", out]
        module = "lanro.eval.cli"
        started = lambda: len(group_members(process.pid)) >= 3 and hidden_leftovers(tmp_path)  # noqa: E731
    process = start(module, argv, own_group=True)
    try:
        wait_for(started)
        if command == "eval":
            time.sleep(3.0)  # the workers import their libraries and start rolling out
        sent = time.monotonic()
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=90)
        stopped_within = time.monotonic() - sent
    finally:
        process.kill()
    assert stopped_within < 5.0, f"it took {stopped_within:.1f} s to stop"
    lines = error_lines(err)
    assert process.returncode == 130, err
    assert "Traceback" not in err and len(lines) == 1 and "interrupted" in lines[0], err
    wait_for(lambda: not group_members(process.pid), within_s=30)  # no worker left behind
    if command == "eval":  # its evaluation was being built aside: nothing of it is left
        assert not out.exists() and hidden_leftovers(tmp_path) == []


def group_members(group: int) -> list[int]:
    """The live processes of process group ``group``."""
    members = []
    for entry in Path("/proc").iterdir():
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[2]) == group:  # state, ppid, pgrp
            members.append(int(entry.name))
    return members
