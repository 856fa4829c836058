"""Shared fixtures: real environments in PyBullet DIRECT mode."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.env import LanroEnv, Mode  # importing lanro.env registers the ids
from lanro.runtime.cluster import WORKER_ENV

MODES = [m.value for m in Mode]


@pytest.fixture(scope="session")
def hf_offline(tmp_path_factory) -> None:
    """LeRobot and Hugging Face libraries run offline with a throw-away cache."""
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["HF_HOME"] = str(tmp_path_factory.mktemp("hf-home"))


@pytest.fixture
def make_env():
    """Factory for LanroEnv instances that are closed after the test."""
    envs: list[LanroEnv] = []

    def factory(**kwargs) -> LanroEnv:
        env = LanroEnv(**kwargs)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()


# Noisy expert with every expert signal recorded: successes for HIPSS, wrong-object contacts for both.
NOISY_DEFAULT = CollectConfig(
    mode="default", episodes=240, policy="noisy-expert", seed=11, hindsight_prob=1.0
)
MIXED_COLORSHAPE = CollectConfig(mode="colorshape", episodes=16, policy="mixed", seed=5, hindsight_prob=1.0)


@pytest.fixture(scope="session")
def noisy_default(tmp_path_factory) -> Path:
    """240 Default episodes of the noisy expert."""
    out = tmp_path_factory.mktemp("relabel-data") / "def-noisy"
    collect(NOISY_DEFAULT, out, workers=2)
    return out


@pytest.fixture(scope="session")
def mixed_colorshape(tmp_path_factory) -> Path:
    """16 ColorShape episodes of the mixed policy (many wrong-object contacts)."""
    out = tmp_path_factory.mktemp("relabel-data") / "cs-mixed"
    collect(MIXED_COLORSHAPE, out)
    return out


@pytest.fixture(scope="session")
def default_hipss_model(noisy_default, tmp_path_factory) -> Path:
    """A HIPSS checkpoint trained briefly on ``noisy_default`` (well above chance, not converged)."""
    from lanro.datasets.reader import LanroDataset
    from lanro.hipss.checkpoint import save_checkpoint
    from lanro.hipss.training import HipssTrainConfig, train_hipss

    trained = train_hipss(LanroDataset(noisy_default), HipssTrainConfig(epochs=100, patience=100, seed=0))
    path = tmp_path_factory.mktemp("models") / "hipss-def"
    save_checkpoint(
        trained.model,
        trained.language,
        path,
        {
            "training": {"dataset_fingerprint": LanroDataset(noisy_default).fingerprint},
            "validation": trained.validation,
        },
    )
    return path


@pytest.fixture(scope="session")
def ray_local(tmp_path_factory):
    """A real local Ray instance with 2 CPUs, shared by the Ray backend tests."""
    ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
            runtime_env={"env_vars": dict(WORKER_ENV)},  # as the commands' own sessions
        )
    yield ray
    ray.shutdown()


@pytest.fixture
def find_processes():
    """PIDs of the processes whose command line starts with a title (Ray names its workers
    ``ray::Class.method``)."""
    return processes_titled


@pytest.fixture
def kill_when_busy():
    """A context manager: while its block runs (at most ``within_s``), SIGKILL the first process whose
    title starts with the given one (a Ray actor busy in a method); yields the list of killed PIDs. It
    watches for as long as the block runs, so a loaded machine that starts the actors late still gets
    one killed."""

    @contextlib.contextmanager
    def killer(title: str, within_s: float = 300.0):
        killed: list[int] = []
        done = threading.Event()

        def watch() -> None:
            deadline = time.monotonic() + within_s
            while not killed and not done.is_set() and time.monotonic() < deadline:
                busy = processes_titled(title)
                if busy:
                    os.kill(busy[0], signal.SIGKILL)
                    killed.append(busy[0])
                time.sleep(0.02)

        thread = threading.Thread(target=watch)
        thread.start()
        try:
            yield killed
        finally:
            done.set()
            thread.join()

    return killer


def processes_titled(title: str, anywhere: bool = False) -> list[int]:
    """See :func:`find_processes`; ``anywhere``: ``title`` may appear anywhere in the command line."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if command.startswith(title) or (anywhere and title in command):
            found.append(int(entry.name))
    return found
