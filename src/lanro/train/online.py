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
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes, check_bc_on
from lanro.datasets import schema as s
from lanro.datasets.episode import NO_STEP
from lanro.datasets.provenance import Environment, check_matches, dataset_metadata
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.env.registration import paper_env_id
from lanro.env.robot import ACTION_SIZE
from lanro.hindsight.relabelling import PAPER_K, PAPER_STRATEGY, RelabelConfig, Strategy, kept_by_gate
from lanro.hipss.checkpoint import load_checkpoint, save_checkpoint
from lanro.hipss.training import HipssTrainConfig
from lanro.runtime.cluster import check_backend
from lanro.runtime.evaluation import EvalResult
from lanro.runtime.ray_workers import RayRolloutWorkers
from lanro.runtime.run_dir import INPUT_FINGERPRINTS, RunDirectory, RunError
from lanro.runtime.seeds import episode_seed, evaluation_seeds
from lanro.runtime.shards import load_shard, save_shard, shard_has_objects, shard_path
from lanro.runtime.workers import PolicySnapshot, RolloutWorkers
from lanro.threads import torch_threads
from lanro.train.hipss_companion import HipssCompanion
from lanro.train.replay import EpisodeReplay, HindsightSampling, RelabelRows, load_replay, save_replay

HINDSIGHT_MODES = ("none", "heir", "hipss", "heir+hipss")
RECORD_SHARDS = "record-shards"


# online, the temperature steers towards entropy 0 rather than SAC's usual -|A|: measured to keep the
# harder modes exploring (docs/results.md, the target entropy); offline and the paper's preset keep -|A|
ONLINE_TARGET_ENTROPY = 0.0


@dataclass(frozen=True)
class OnlineConfig:
    """What ``lanro-train --online`` runs (defaults: what learns well on a 2-core machine)."""

    mode: str = "default"
    num_objects: int = 2
    hindsight: str = "none"
    hindsight_prob: float = 0.25  # the paper's share of episodes that can give the expert signal
    workers: int = 2
    epochs: int = 10  # 400,000 env steps: a quarter of the paper's Default budget
    cycles: int = 25
    episodes_per_worker: int = 16  # many episodes between updates (docs/results.md, the ablations)
    updates_per_cycle: int = 120  # 4x the paper's updates per env step
    eval_episodes: int = 20
    replay_size: int = 1_000_000
    strategy: str = PAPER_STRATEGY.value  # online the paper's; lanro-relabel's default is final, k 50
    k: int = PAPER_K
    relabel_ratio: float = 0.25
    relabel_share: str = "fixed"  # always relabel_ratio of a batch (the authors'), or "capped"
    relabel_reward: str = "signal"  # or "held": also reward the steps where the relabelled goal holds
    n_step: int = 1  # m-step returns of up to this many steps (1: one-step SAC, the paper's)
    hipss_gate: float = 0.7
    # which transitions the behaviour cloning of --bc-weight imitates: "all", or "achieving" (those of
    # episodes that achieve their instruction and every relabelled one: self-imitation)
    bc_on: str = "all"
    prefill: tuple[str, ...] = ()
    record: str | None = None
    seed: int = 0
    threads: int = 1  # env workers share the cores: more learner threads spin-wait and collapse
    backend: str = "local"  # rollout workers as local processes or as Ray actors
    address: str | None = None  # with backend "ray": the cluster (None: a private local instance)
    sac: SacConfig = field(default_factory=lambda: SacConfig(target_entropy=ONLINE_TARGET_ENTROPY))

    def __post_init__(self) -> None:
        if self.hindsight not in HINDSIGHT_MODES:
            raise ValueError(f"--hindsight {self.hindsight!r}: choose one of {', '.join(HINDSIGHT_MODES)}")
        Mode.parse(self.mode)
        Strategy.parse(self.strategy)
        for name in (
            "epochs",
            "cycles",
            "episodes_per_worker",
            "eval_episodes",
            "replay_size",
            "threads",
            "n_step",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be at least 1")
        self.sampling()  # refuses an unknown share or reward rule
        check_bc_on(self.bc_on)
        if self.workers < 0:
            raise ValueError("--workers must be 0 (roll out in the learner) or more")
        check_backend(self.backend)
        if self.backend == "ray" and self.workers < 1:
            raise ValueError("--backend ray needs --workers 1 or more (the Ray actors)")

    def sampling(self) -> HindsightSampling:
        """How relabelled transitions enter this run's batches."""
        return HindsightSampling(
            RelabelConfig(self.strategy, self.k, reward_rule=self.relabel_reward),
            self.relabel_ratio,
            share=self.relabel_share,
        )

    @property
    def uses_expert(self) -> bool:
        """Whether the expert signal feeds relabelling."""
        return self.hindsight in ("heir", "heir+hipss")

    @property
    def uses_hipss(self) -> bool:
        """Whether HIPSS is trained alongside."""
        return self.hindsight in ("hipss", "heir+hipss")

    def env_kwargs(self) -> dict:
        """Keyword arguments of the training environment. A HIPSS run without HEIR records every expert
        signal, only to measure HIPSS's labels against the expert's words; relabelling never reads it."""
        recorded = self.hindsight_prob if self.uses_expert else (1.0 if self.uses_hipss else 0.0)
        return {
            "mode": Mode.parse(self.mode).value,
            "num_objects": self.num_objects,
            "hindsight_prob": recorded,
        }

    def environment(self) -> Environment:
        """The environment the run's episodes are recorded in (for ``--record`` and ``--prefill``)."""
        env_id = paper_env_id(Mode.parse(self.mode), hindsight=self.env_kwargs()["hindsight_prob"] > 0)
        return Environment.build(env_id, self.env_kwargs(), self.mode, self.num_objects)

    def as_dict(self) -> dict:
        """JSON-ready, for the run's config.json."""
        return {"trainer": "online", **asdict(self), "prefill": list(self.prefill)}

    @classmethod
    def from_dict(cls, payload: dict) -> OnlineConfig:
        """Inverse of :meth:`as_dict`."""
        fields = {
            k: v for k, v in payload.items() if k not in ("trainer", "sac", "prefill", INPUT_FINGERPRINTS)
        }
        return cls(
            prefill=tuple(payload.get("prefill", ())), sac=SacConfig.from_dict(payload["sac"]), **fields
        )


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
    """Keep the policy when its evaluation ``success`` is the run's best so far, then checkpoint."""
    run.keep_if_best(
        success,
        lambda directory: _save_policy(directory, state, config, language),
        {"epoch": state.epoch, "env_steps": state.env_steps, "updates": state.agent.updates},
    )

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

    run.write_checkpoint(
        write,
        {
            "epoch": state.epoch,
            "next_episode": state.next_episode,
            "env_steps": state.env_steps,
            "eval_steps": state.eval_steps,
            "updates": state.agent.updates,
            "sampler": state.rng.bit_generator.state,
        },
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
