"""``--device``: what it resolves to, the one-line refusals, and that computing on a GPU gives the CPU's
results up to floating point with checkpoints that load on either device. The GPU cases run where
CUDA is present (``pytest tests/test_devices.py`` on a GPU machine is the device check of
docs/install.md); everywhere else they are skipped and the CPU cases still run."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, SacConfig
from lanro.agent.policy import AgentPolicy, PolicySnapshot
from lanro.devices import DeviceError, resolve_device
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.hipss.sequences import Sequences
from lanro.hipss.training import HipssTrainConfig, predict, train_on_sequences
from tests.train.test_agent import SIZES, fixed_batch

CUDA = torch.cuda.is_available()
# the device the cross-device cases compare with the CPU: the GPU where there is one; elsewhere the
# CPU itself, so the same cases still check the round trips and the test code runs everywhere
OTHER = "cuda" if CUDA else "cpu"
needs_no_cuda = pytest.mark.skipif(CUDA, reason="checks the refusal on a machine without a GPU")


def test_auto_is_cuda_where_present_and_the_cpu_elsewhere():
    assert resolve_device("auto") == torch.device("cuda" if CUDA else "cpu")
    assert resolve_device("CPU") == torch.device("cpu")


@pytest.mark.parametrize("name", ["tpu", "mps", "cuda:x", ""])
def test_a_device_that_is_not_one_is_refused_with_the_choices(name):
    with pytest.raises(DeviceError, match="use auto, cpu, cuda or cuda:N"):
        resolve_device(name)


@needs_no_cuda
@pytest.mark.parametrize("name", ["cuda", "cuda:0"])
def test_cuda_without_a_gpu_is_refused_with_the_fix(name):
    with pytest.raises(DeviceError, match="no CUDA GPU is available here: use cpu"):
        resolve_device(name)


@needs_no_cuda
@pytest.mark.parametrize(
    "argv",
    [
        ["lanro.train.cli", "--online", "--device", "cuda"],
        ["lanro.eval.cli", "--policy", "runs/x", "--device", "cuda"],
        ["lanro.relabel.cli", "--in", "x", "--with", "hipss", "--out", "y", "--device", "cuda:1"],
    ],
)
def test_every_command_refuses_a_missing_gpu_in_one_line(argv, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", *argv], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert "no CUDA GPU is available here" in lines[-1] and "--device" in lines[-1]
    assert "Traceback" not in result.stderr


def _trained(device: str, updates: int = 5) -> LcsacAgent:
    agent = LcsacAgent(SIZES, SacConfig(batch_size=256), seed=3, device=device)
    agent.normaliser.update(fixed_batch().state.numpy())
    for index in range(updates):
        agent.update(fixed_batch(seed=index))
    return agent


def test_a_cpu_agent_is_the_agent_of_the_default_device():
    default, explicit = LcsacAgent(SIZES, SacConfig(batch_size=256), seed=3), _trained("cpu", 0)
    default.normaliser.update(fixed_batch().state.numpy())
    for index in range(3):
        assert default.update(fixed_batch(seed=index)) == explicit.update(fixed_batch(seed=index))


def test_updates_on_the_gpu_follow_the_cpu_up_to_floating_point():
    cpu, gpu = _trained("cpu"), _trained(OTHER)
    for name, value in cpu.actor.state_dict().items():
        torch.testing.assert_close(gpu.actor.state_dict()[name].cpu(), value, rtol=1e-3, atol=1e-4)
    assert gpu.alpha == pytest.approx(cpu.alpha, rel=1e-4)


@pytest.mark.parametrize(("trained_on", "loaded_on"), [(OTHER, "cpu"), ("cpu", OTHER)])
def test_a_checkpoint_loads_on_either_device_and_resumes_there(trained_on, loaded_on, tmp_path):
    agent = _trained(trained_on)
    save_agent(agent, tmp_path / "agent", {"vocabulary": []})
    loaded, _ = load_agent(tmp_path / "agent", loaded_on)
    assert loaded.device.type == loaded_on
    for name, value in agent.critics.state_dict().items():
        torch.testing.assert_close(loaded.critics.state_dict()[name].cpu(), value.cpu(), rtol=0, atol=0)
    row = loaded.update(fixed_batch(seed=99))  # the optimiser state moved with it
    assert all(np.isfinite(v) for v in row.values())


def test_a_policy_on_the_gpu_acts_as_on_the_cpu_and_snapshots_to_the_cpu():
    gpu = _trained(OTHER)
    snapshot = PolicySnapshot.of(gpu.actor, gpu.normaliser)
    cpu_policy = snapshot.policy(SIZES, one_hot=False, deterministic=True)
    gpu_policy = AgentPolicy(gpu.actor, gpu.normaliser, deterministic=True)
    observation = {
        "observation": np.linspace(-1, 1, SIZES.observation),
        "instruction": np.array([8, 7, 3, 6]),
    }
    np.testing.assert_allclose(gpu_policy.act(observation), cpu_policy.act(observation), atol=1e-4)


def _sequences(count: int, rng: np.random.Generator) -> tuple[Sequences, tuple]:
    """Short random state sequences whose instruction is readable from them (the sign of a value)."""
    language = Language(Mode.DEFAULT)
    layout = ObservationLayout(Mode.DEFAULT, 2)
    length = 6
    states = rng.normal(size=(count * length, layout.size)).astype(np.float32)
    starts = np.arange(count) * length
    words = [language.encode(sentence) for sentence in language.all_sentences()[:2]]
    targets = np.stack([words[int(states[s, 0] > 0)] for s in starts])
    return Sequences(np.arange(count), np.full(count, length - 1), targets), (states, states, starts)


def test_hipss_trains_and_predicts_on_the_gpu_as_on_the_cpu():
    from lanro.hipss.sequences import SequenceBatcher

    rng = np.random.default_rng(0)
    sequences, arrays = _sequences(60, rng)
    language, layout = Language(Mode.DEFAULT), ObservationLayout(Mode.DEFAULT, 2)
    batcher = SequenceBatcher(arrays=arrays)
    results = {}
    for device in ("cpu", OTHER):
        config = HipssTrainConfig(epochs=3, patience=3, augment=False, device=device)
        trained = train_on_sequences(
            batcher,
            sequences.subset(np.arange(48)),
            sequences.subset(np.arange(48, 60)),
            language,
            layout,
            config,
        )
        results[device] = predict(trained.model, batcher, sequences, language)
    assert (results[OTHER] == results["cpu"]).mean() >= 0.95
