"""The offline trainer: LCSAC updates on batches drawn from datasets, evaluated in the environment."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes, check_bc_on
from lanro.agent.policy import AgentPolicy
from lanro.datasets.provenance import Environment
from lanro.datasets.reader import LanroDataset
from lanro.env import LanroEnv
from lanro.runtime.evaluation import evaluate
from lanro.runtime.run_dir import INPUT_FINGERPRINTS, RunDirectory
from lanro.runtime.seeds import evaluation_seeds
from lanro.threads import torch_threads
from lanro.train.dataset_source import DatasetSource

# behaviour cloning's weight offline: of the order of |Q| (about 40 here), so that imitating the achieving
# transitions grounds the words (docs/training.md#behaviour-cloning-offline)
OFFLINE_BC_WEIGHT = 100.0
OFFLINE_BC_ON = "achieving"  # offline, only transitions that achieve their instruction are imitated
BC_ON_BEFORE_ITS_OPTION = "all"  # what runs recorded before bc_on was a setting imitated


@dataclass(frozen=True)
class OfflineConfig:
    """What ``lanro-train --offline`` runs."""

    datasets: tuple[str, ...]
    # offline learning on a 1,000-episode dataset peaks within a few thousand updates and then falls
    # (docs/results.md#offline-defaults); a larger dataset can take more with --steps
    steps: int = 5_000
    eval_every: int = 1_000
    eval_episodes: int = 20
    seed: int = 0
    threads: int = 1  # a second thread collapses when another core is busy (docs/benchmarks.md)
    relabel_ratio: float | None = None  # share of relabelled transitions per batch (None: uniform)
    mode: str | None = None  # the datasets' mode, recorded for labels (lanro-eval --compare)
    # which transitions behaviour cloning imitates: "all", or "achieving" (those of episodes that achieve
    # their instruction: the successful episodes and every relabelled transition)
    bc_on: str = OFFLINE_BC_ON
    sac: SacConfig = field(default_factory=lambda: SacConfig(bc_weight=OFFLINE_BC_WEIGHT))

    def __post_init__(self) -> None:
        check_bc_on(self.bc_on)

    def as_dict(self) -> dict:
        """JSON-ready, for the run's config.json."""
        return {"trainer": "offline", **asdict(self), "datasets": list(self.datasets)}

    @classmethod
    def from_dict(cls, payload: dict) -> OfflineConfig:
        """Inverse of :meth:`as_dict`; a run recorded before ``bc_on`` was a setting cloned every
        transition, and is read so, whatever today's default."""
        fields = {
            k: v for k, v in payload.items() if k not in ("trainer", "sac", "datasets", INPUT_FINGERPRINTS)
        }
        fields.setdefault("bc_on", BC_ON_BEFORE_ITS_OPTION)
        return cls(datasets=tuple(payload["datasets"]), sac=SacConfig.from_dict(payload["sac"]), **fields)


def eval_env(environment: Environment) -> LanroEnv:
    """The environment a dataset was collected in (the expert signal is irrelevant for evaluation)."""
    kwargs = {k: v for k, v in environment.env_kwargs.items() if k not in ("render_width", "render_height")}
    kwargs["hindsight_prob"] = 0.0
    return LanroEnv(**kwargs)


def train_offline(
    config: OfflineConfig,
    run: RunDirectory,
    resume: bool = False,
    on_update: Callable[[int, dict | None], None] | None = None,
    datasets: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> dict:
    """Train (or continue training) and return the last metrics row. ``datasets`` are the opened
    ``config.datasets`` when the caller has them already (so they are read and verified once);
    ``device``: where the agent computes (default the CPU)."""
    source = DatasetSource(datasets or [LanroDataset(path) for path in config.datasets])
    environment = source.environment
    sizes = Sizes(
        observation=source.state.shape[1],
        action=source.action.shape[1],
        vocabulary=len(environment.vocabulary),
    )
    rng = np.random.default_rng([config.seed, 0x0FF])
    if resume:
        agent, _ = load_agent(run.agent_path, device or "cpu")
        progress = run.progress()
        rng.bit_generator.state = progress["sampler"]
        started_at = progress["updates"]
        run.truncate_metrics(started_at)
    else:
        agent = LcsacAgent(sizes, config.sac, seed=config.seed, device=device or "cpu")
        agent.normaliser.update(source.state)
        started_at = 0
    env = eval_env(environment)
    last: dict = {}
    clock = time.perf_counter()
    with torch_threads(config.threads):
        for update in range(started_at + 1, config.steps + 1):
            batch = source.sample(
                config.sac.batch_size, rng, config.relabel_ratio, clone_achieving=config.bc_on == "achieving"
            )
            losses = agent.update(batch)
            row = None
            if update % config.eval_every == 0 or update == config.steps:
                round_index = update // config.eval_every
                result = evaluate(
                    env,
                    AgentPolicy(agent.actor, agent.normaliser, True),
                    evaluation_seeds(config.eval_episodes, round_index),
                )
                row = {
                    "updates": update,
                    "env_steps": 0,
                    "transitions": len(source),
                    **result.as_dict(),
                    **losses,
                    "seconds": round(time.perf_counter() - clock, 1),
                }
                run.log(row)
                meta = {
                    "vocabulary": list(environment.vocabulary),
                    "mode": environment.mode,
                    "env_kwargs": environment.env_kwargs,
                }
                write = lambda directory, meta=meta: save_agent(agent, directory / "agent", meta)  # noqa: E731
                run.keep_if_best(result.success_rate, write, {"updates": update, "env_steps": 0})
                run.write_checkpoint(
                    write, {"updates": update, "env_steps": 0, "sampler": rng.bit_generator.state}
                )
                last = row
            if on_update is not None:
                on_update(update, row)
    env.close()
    return last
