"""The online trainer: the paper's loop (its Algorithm 1, docs/training.md) with rollout worker processes.

Per epoch ``cycles`` cycles; per cycle every worker rolls out ``episodes_per_worker`` episodes with the
current stochastic policy, the episodes enter the replay buffer, then ``updates_per_cycle`` updates run.
After each epoch: HIPSS training (hindsight modes with HIPSS), a deterministic evaluation on seeds
disjoint from training, one metrics row and a checkpoint. Environment steps count training episodes
only (evaluation steps are reported apart).

Hindsight: ``none``; ``heir`` (the environment's expert signal, gated by ``hindsight_prob``);
``hipss`` (HIPSS predictions once the model passes its gate); ``heir+hipss`` (expert labels from the
start, HIPSS labels for the other contacts once it passes). Relabelling happens on copies at sampling
time, at most ``relabel_ratio`` of each batch.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, Sizes
from lanro.datasets import schema as s
from lanro.datasets.episode import NO_STEP
from lanro.datasets.provenance import check_matches, dataset_metadata
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.env.robot import ACTION_SIZE
from lanro.hindsight.relabelling import kept_by_gate
from lanro.hipss.checkpoint import load_checkpoint, save_checkpoint
from lanro.hipss.training import HipssTrainConfig
from lanro.runtime.evaluation import EvalResult
from lanro.runtime.ray_workers import RayRolloutWorkers
from lanro.runtime.run_dir import RunDirectory, RunError
from lanro.runtime.seeds import episode_seed, evaluation_seeds
from lanro.runtime.shards import load_shard, save_shard, shard_has_objects, shard_path
from lanro.runtime.workers import PolicySnapshot, RolloutWorkers
from lanro.threads import torch_threads
from lanro.train.config import OnlineConfig
from lanro.train.hipss_companion import HipssCompanion
from lanro.train.replay import EpisodeReplay, HindsightSampling, RelabelRows, load_replay, save_replay

RECORD_SHARDS = "record-shards"


@dataclass
class OnlineState:
    """Everything the loop carries between epochs (saved with every checkpoint)."""

    agent: LcsacAgent
    replay: EpisodeReplay
    rng: np.random.Generator
    companion: HipssCompanion | None
    epoch: int = 0
    next_episode: int = 0
    env_steps: int = 0
    eval_steps: int = 0
    relabelled_share: float = 0.0  # of the last cycle's batches (recomputed every cycle, not saved)


def check_prefill(dataset: LanroDataset, config: OnlineConfig) -> None:
    """Raise DatasetError unless ``dataset`` can be combined with the run's episodes (the one
    compatibility of :mod:`lanro.datasets.provenance`)."""
    check_matches(dataset, config.environment(), "--prefill", "the run")


def _prefill(
    replay: EpisodeReplay, agent: LcsacAgent, config: OnlineConfig, opened: list[LanroDataset] | None
) -> int:
    added = 0
    for dataset in opened or [LanroDataset(path) for path in config.prefill]:
        check_prefill(dataset, config)
        keep = prefill_gate(dataset, config)
        for index in np.flatnonzero(dataset.episodes["method"] == s.ORIGINAL):
            record = dataset.episode(int(index))
            if record.hindsight_step != NO_STEP and not kept_by_gate(config.seed, int(index), keep):
                record = dataclasses.replace(record, hindsight=np.zeros_like(record.hindsight))
            replay.add(record)
            agent.normaliser.update(record.states)
            added += 1
    return added


def prefill_gate(dataset: LanroDataset, config: OnlineConfig) -> float:
    """The share of a prefill dataset's expert signals the run keeps, so that they reach it at the run's
    own rate: a dataset recorded with every signal (``hindsight_prob`` 1) gives a HEIR run at the paper's
    0.25 a quarter of them, not all (docs/training.md)."""
    if not config.uses_expert:
        return 1.0  # not read for relabelling
    recorded = float(dataset.environment.env_kwargs.get("hindsight_prob", 0.0))
    return 1.0 if recorded <= config.hindsight_prob else config.hindsight_prob / recorded


def relabelled_share(hindsight: HindsightSampling | None, rows: RelabelRows, batch_size: int) -> float:
    """The share of each batch that is relabelled: the configured ratio, or less while there are fewer
    relabelled transitions to draw from (:meth:`EpisodeReplay.sample`)."""
    if hindsight is None:
        return 0.0
    return hindsight.slots(batch_size, len(rows)) / batch_size


def _companion(
    config: OnlineConfig, language: Language, layout: ObservationLayout, device: torch.device | None
) -> HipssCompanion:
    training = HipssTrainConfig(epochs=20, patience=20, device=str(device or "cpu"))
    return HipssCompanion(language, layout, gate=config.hipss_gate, config=training)


def _fresh_state(
    config: OnlineConfig,
    sizes: Sizes,
    language: Language,
    layout: ObservationLayout,
    prefill: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> OnlineState:
    agent = LcsacAgent(sizes, config.sac, seed=config.seed, device=device or "cpu")
    replay = EpisodeReplay(config.replay_size, sizes.observation, sizes.action, sizes.instruction)
    _prefill(replay, agent, config, prefill)
    companion = _companion(config, language, layout, device) if config.uses_hipss else None
    return OnlineState(agent, replay, np.random.default_rng([config.seed, 0x0A1]), companion)


def _save_policy(directory: Path, state: OnlineState, config: OnlineConfig, language: Language) -> None:
    meta = {
        "vocabulary": list(language.vocabulary),
        "mode": language.mode.value,
        "env_kwargs": config.env_kwargs(),
    }
    save_agent(state.agent, directory / "agent", meta)


def _save(
    run: RunDirectory, state: OnlineState, config: OnlineConfig, language: Language, success: float
) -> None:
    """Keep the policy when its evaluation ``success`` is the run's best so far, then checkpoint the
    whole state (policy, replay, HIPSS companion)."""

    def write(directory: Path) -> None:
        _save_policy(directory, state, config, language)
        save_replay(state.replay, directory / "replay")
        if state.companion is not None and state.companion.model is not None:
            save_checkpoint(
                state.companion.model,
                language,
                directory / "hipss",
                {
                    "validation": state.companion.validation,
                    "active": state.companion.active,
                    "trainings": state.companion.trainings,
                },
            )

    run.save_evaluated(
        success,
        lambda directory: _save_policy(directory, state, config, language),
        {"epoch": state.epoch, "env_steps": state.env_steps, "updates": state.agent.updates},
        {
            "epoch": state.epoch,
            "next_episode": state.next_episode,
            "env_steps": state.env_steps,
            "eval_steps": state.eval_steps,
            "updates": state.agent.updates,
            "sampler": state.rng.bit_generator.state,
        },
        write_state=write,
    )


def _load(
    run: RunDirectory,
    config: OnlineConfig,
    language: Language,
    layout: ObservationLayout,
    device: torch.device | None = None,
) -> OnlineState:
    agent, _ = load_agent(run.agent_path, device or "cpu")
    progress = run.progress()
    try:
        rng = np.random.default_rng()
        rng.bit_generator.state = progress["sampler"]
        companion = None
        if config.uses_hipss:
            companion = _companion(config, language, layout, device)
            if (run.latest / "hipss").is_dir():
                checkpoint = load_checkpoint(run.latest / "hipss")
                companion.model = checkpoint.model.to(device or "cpu")
                companion.validation = checkpoint.meta["validation"]
                companion.active = checkpoint.meta["active"]
                companion.trainings = checkpoint.meta["trainings"]
        replay = load_replay(run.latest / "replay")
        counters = [int(progress[key]) for key in ("epoch", "next_episode", "env_steps", "eval_steps")]
    except (KeyError, TypeError, ValueError, OSError) as error:
        raise RunError(
            f"the checkpoint {run.latest} cannot be resumed ({type(error).__name__}: {error}): start the "
            "run over with --overwrite"
        ) from None
    run.truncate_metrics(progress["updates"])
    return OnlineState(agent, replay, rng, companion, *counters)


def write_recording(run: RunDirectory, config: OnlineConfig, sizes: Sizes) -> Path:
    """Assemble the run's recorded training episodes into a dataset at ``config.record``."""
    shards = sorted((run.path / RECORD_SHARDS).glob("*.npz"))
    source = {"kind": "train-online", "hindsight": config.hindsight, "seed": config.seed}
    metadata = dataset_metadata(
        config.environment(), source, "lanro-train --online --record", run=str(run.path)
    )
    with DatasetWriter(  # the path was checked when the run started: new, or a dataset to replace
        config.record,
        s.Shapes(
            state=sizes.observation,
            action=sizes.action,
            objects=all(shard_has_objects(shard) for shard in shards),  # false only across an upgrade
        ),
        metadata,
        overwrite=True,
    ) as writer:
        for shard in shards:
            for record in load_shard(shard):
                writer.add(record)
        return writer.close()


def rollout_workers(config: OnlineConfig, sizes: Sizes) -> RolloutWorkers | RayRolloutWorkers:
    """The run's rollout workers: local processes or Ray actors."""
    if config.backend == "ray":
        return RayRolloutWorkers(
            config.workers, config.env_kwargs(), sizes, config.sac.one_hot, config.address
        )
    return RolloutWorkers(config.workers, config.env_kwargs(), sizes, config.sac.one_hot)


def train_online(
    config: OnlineConfig,
    run: RunDirectory,
    resume: bool = False,
    on_cycle: Callable[[OnlineState, dict | None], None] | None = None,
    prefill: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> dict:
    """Train (or continue) for ``config.epochs`` epochs; returns the last metrics row. ``prefill``: the
    opened ``config.prefill`` datasets when the caller has them already (read and verified once);
    ``device``: where the learner and HIPSS compute (default the CPU; rollouts always run on the CPU)."""
    mode = Mode.parse(config.mode)
    language = Language(mode)
    layout = ObservationLayout(mode, config.num_objects)
    sizes = Sizes(observation=layout.size, action=ACTION_SIZE, vocabulary=language.size)
    if resume:
        state = _load(run, config, language, layout, device)
    else:
        state = _fresh_state(config, sizes, language, layout, prefill, device)
    sampling = config.sampling()
    per_cycle = max(config.workers, 1) * config.episodes_per_worker
    last: dict = {}
    clock = time.perf_counter()
    with (
        rollout_workers(config, sizes) as workers,
        torch_threads(config.threads),
    ):
        while state.epoch < config.epochs:
            losses: dict = {}
            for _ in range(config.cycles):
                jobs = [
                    (i, episode_seed(config.seed, i))
                    for i in range(state.next_episode, state.next_episode + per_cycle)
                ]
                records = workers.run(PolicySnapshot.of(state.agent.actor, state.agent.normaliser), jobs)
                if config.record:
                    (run.path / RECORD_SHARDS).mkdir(exist_ok=True)
                    save_shard(shard_path(run.path / RECORD_SHARDS, state.next_episode), records)
                for record in records:
                    state.replay.add(record)
                    state.agent.normaliser.update(record.states)
                    state.env_steps += record.length
                state.next_episode += per_cycle
                if state.companion is not None and state.companion.active:
                    newest = state.replay.num_episodes
                    state.companion.label(state.replay, list(range(newest - len(records), newest)))
                sources = state.replay.hindsight_sources(
                    use_expert=config.uses_expert,
                    use_predictions=state.companion is not None and state.companion.active,
                )
                hindsight = sampling if config.hindsight != "none" else None
                rows = state.replay.relabel_rows(sources, sampling.relabel, config.seed)
                state.relabelled_share = relabelled_share(hindsight, rows, config.sac.batch_size)
                for _ in range(config.updates_per_cycle):
                    losses = state.agent.update(
                        state.replay.sample(
                            config.sac.batch_size,
                            state.rng,
                            hindsight,
                            rows,
                            n_step=config.n_step,
                            gamma=config.sac.gamma,
                            clone_achieving=config.bc_on == "achieving",
                        )
                    )
                if on_cycle is not None:
                    on_cycle(state, None)
            state.epoch += 1
            hipss_row = {}
            if state.companion is not None:
                state.companion.train(state.replay)
                labelled = state.companion.label(state.replay)
                hipss_row = {
                    "hipss_active": state.companion.active,
                    "hipss_meaning": state.companion.validation.get("meaning"),
                    "hipss_labelled": labelled,
                    "hipss_own_goal": state.companion.own_goal,
                    "hipss_contact_share": state.companion.contact_share,
                    "hipss_expert_meaning": state.companion.expert_meaning,
                }
            eval_jobs = list(enumerate(evaluation_seeds(config.eval_episodes, state.epoch)))
            evaluation = workers.run(
                PolicySnapshot.of(state.agent.actor, state.agent.normaliser), eval_jobs, deterministic=True
            )
            result = EvalResult.of(evaluation)
            state.eval_steps += result.steps
            row = {
                "epoch": state.epoch,
                "env_steps": state.env_steps,
                "updates": state.agent.updates,
                "episodes": state.next_episode,
                **result.as_dict(),
                "eval_steps": state.eval_steps,
                "relabel_sources": rows.sources,
                "relabel_rows": len(rows),
                "relabelled_share": round(state.relabelled_share, 4),
                **hipss_row,
                **losses,
                "seconds": round(time.perf_counter() - clock, 1),
            }
            run.log(row)
            _save(run, state, config, language, result.success_rate)
            last = row
            if on_cycle is not None:
                on_cycle(state, row)
    if config.record:
        write_recording(run, config, sizes)
    return last
