"""Self-contained LCSAC checkpoints: ``agent.safetensors`` (every network, the temperature, the
observation normaliser and the optimiser moments) and ``agent.json`` (sizes, config, vocabulary,
environment, counters). No pickled objects; written to a temporary directory and renamed into place.
``agent.json`` is sealed and records the fingerprint of the policy's tensors, so an edited vocabulary,
mode, size or weight is refused on loading instead of being used under the old fingerprint.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import torch
from safetensors.torch import load_file, save

from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.atomic import write_directory, write_file
from lanro.env.layout import OBSERVATION_VERSION
from lanro.file_hashes import record_problem, sealed

WEIGHTS_FILE, CONFIG_FILE = "agent.safetensors", "agent.json"
FORMAT, VERSION = "lanro-lcsac", 2  # 2: agent.json sealed
OPTIMISERS = ("actor_optimiser", "critic_optimiser", "alpha_optimiser")


class AgentCheckpointError(ValueError):
    """A policy checkpoint is missing, damaged, or does not fit where it is used."""


def _tensors(agent: LcsacAgent) -> dict[str, torch.Tensor]:
    tensors = {f"actor.{k}": v for k, v in agent.actor.state_dict().items()}
    tensors |= {f"critics.{k}": v for k, v in agent.critics.state_dict().items()}
    tensors |= {f"targets.{k}": v for k, v in agent.targets.state_dict().items()}
    tensors["log_alpha"] = agent.log_alpha.detach()
    tensors |= {f"normaliser.{k}": v for k, v in agent.normaliser.state().items()}
    tensors["generator"] = agent.generator.get_state()
    for name in OPTIMISERS:
        for index, state in getattr(agent, name).state_dict()["state"].items():
            for key, value in state.items():
                tensors[f"{name}.{index}.{key}"] = torch.as_tensor(value)
    return {k: v.detach().to("cpu", copy=True).contiguous() for k, v in tensors.items()}


def _fingerprint(tensors: dict[str, torch.Tensor]) -> str:
    digest = hashlib.sha256()
    for name in sorted(tensors):
        if name.startswith("actor.") or name.startswith("normaliser."):
            digest.update(name.encode())
            digest.update(tensors[name].numpy().tobytes())
    return digest.hexdigest()[:16]


def save_agent(agent: LcsacAgent, path: str | Path, meta: dict) -> str:
    """Write the agent to the directory ``path`` (replacing it atomically); returns the policy
    fingerprint (a hash of the actor and normaliser). ``meta`` must hold ``vocabulary``."""
    path = Path(path)
    tensors = _tensors(agent)
    fingerprint = _fingerprint(tensors)
    payload = {
        "format": FORMAT,
        "format_version": VERSION,
        "fingerprint": fingerprint,
        "sizes": asdict(agent.sizes),
        "sac": agent.config.as_dict(),
        "updates": agent.updates,
        "observation_version": OBSERVATION_VERSION,
        "optimiser_groups": {name: getattr(agent, name).state_dict()["param_groups"] for name in OPTIMISERS},
        **meta,
    }
    payload = sealed(payload)

    def write(directory: Path) -> None:
        write_file(directory / WEIGHTS_FILE, save(tensors))
        (directory / CONFIG_FILE).write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")

    write_directory(path, write)
    return fingerprint


def load_agent(path: str | Path, device: torch.device | str = "cpu") -> tuple[LcsacAgent, dict]:
    """The agent and metadata saved at ``path`` (training state included, ready to resume), on
    ``device`` (a checkpoint is stored from the CPU and loads on any device)."""
    path = Path(path)
    if not (path / CONFIG_FILE).is_file() or not (path / WEIGHTS_FILE).is_file():
        raise AgentCheckpointError(
            f"{path} is not an LCSAC checkpoint (needs {CONFIG_FILE} and {WEIGHTS_FILE}): pass a directory "
            "lanro-train wrote (a run's checkpoints/latest)"
        )
    try:
        meta = json.loads((path / CONFIG_FILE).read_text(encoding="utf-8"))
        problem = record_problem(meta, path / CONFIG_FILE, FORMAT, VERSION, "policy")
        if problem:
            raise AgentCheckpointError(problem)
        trained_on = meta.get("observation_version", 1)  # absent: the first release
        if trained_on != OBSERVATION_VERSION:
            raise AgentCheckpointError(
                f"{path} was trained on observation version {trained_on}, this lanro's environment gives "
                f"version {OBSERVATION_VERSION} (docs/environment.md, observation versions): train the "
                "policy again"
            )
        tensors = load_file(str(path / WEIGHTS_FILE))
        agent = LcsacAgent(Sizes(**meta["sizes"]), SacConfig.from_dict(meta["sac"]), device=device)
        agent.actor.load_state_dict(_part(tensors, "actor."))
        agent.critics.load_state_dict(_part(tensors, "critics."))
        agent.targets.load_state_dict(_part(tensors, "targets."))
        with torch.no_grad():
            agent.log_alpha.copy_(tensors["log_alpha"])
        agent.normaliser.load_state(_part(tensors, "normaliser."))
        agent.generator.set_state(tensors["generator"])
        for name in OPTIMISERS:
            optimiser = getattr(agent, name)
            state: dict[int, dict] = {}
            for key, value in tensors.items():
                if key.startswith(name + "."):
                    _, index, field = key.split(".", 2)
                    state.setdefault(int(index), {})[field] = value
            optimiser.load_state_dict({"state": state, "param_groups": meta["optimiser_groups"][name]})
        agent.updates = int(meta["updates"])
    except AgentCheckpointError:
        raise
    except Exception as error:
        raise AgentCheckpointError(f"{path} is damaged ({type(error).__name__}: {error})") from None
    if _fingerprint(_tensors(agent)) != meta["fingerprint"]:
        raise AgentCheckpointError(f"{path / WEIGHTS_FILE} does not match the fingerprint in {CONFIG_FILE}")
    return agent, meta


def _part(tensors: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    return {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
