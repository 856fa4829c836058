"""Evaluation of a trained LCSAC policy in any mode whose words its vocabulary covers.

Deterministic actions, one episode per seed (seeds disjoint from training), success at the last step
(the paper's measure) with a Wilson 95 % interval, broken down per instruction and per object property,
plus mean return and the wrong-object contact rate.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from lanro.cluster import check_backend
from lanro.collect.config import episode_seed
from lanro.collect.rollout import rollout
from lanro.env import LanroEnv
from lanro.env.modes import Mode
from lanro.eval.video import record_videos
from lanro.train.checkpoint import AgentCheckpointError, load_agent
from lanro.train.evaluation import EVAL_SEED_BASE, EvalResult
from lanro.train.policy import AgentPolicy
from lanro.train.run_dir import RunDirectory


def verify_checkpoint(directory: Path) -> None:
    """Check a run checkpoint directory (``checkpoints/latest``) against its sealed manifest."""
    run = RunDirectory(directory.parent.parent)
    if run.latest.resolve() != directory.resolve():
        run = _Detached(directory)
    run.progress()


class _Detached(RunDirectory):
    """A checkpoint directory outside its run (copied elsewhere): checked the same way."""

    def __init__(self, checkpoint: Path) -> None:
        super().__init__(checkpoint.parent)
        self._checkpoint = checkpoint

    @property
    def latest(self) -> Path:
        """The checkpoint itself."""
        return self._checkpoint


def policy_eval_seed(seed: int, index: int) -> int:
    """Seed of evaluation episode ``index`` of seed set ``seed`` (disjoint from training seeds)."""
    return episode_seed(EVAL_SEED_BASE + 7919 + seed, index)


def resolve_checkpoint(path: str | Path) -> Path:
    """A run directory (its latest checkpoint, verified against its manifest) or a checkpoint
    directory."""
    path = Path(path)
    if (path / "config.json").is_file() and RunDirectory(path).has_checkpoint():
        run = RunDirectory(path)
        run.progress()  # every file of the checkpoint as it was written, or a RunError
        return run.agent_path
    for checkpoint, agent in ((path, path / "agent"), (path.parent, path)):
        if (checkpoint / "progress.json").is_file() and (agent / "agent.json").is_file():
            verify_checkpoint(checkpoint)  # a run's checkpoint (or its agent/): its manifest, checked
            return agent
    return path


class VocabularyMapping:
    """Re-encodes the environment's instruction tokens into the policy's vocabulary."""

    def __init__(self, env_vocabulary: tuple[str, ...], policy_vocabulary: list[str], mode: Mode) -> None:
        missing = sorted(set(env_vocabulary) - set(policy_vocabulary))
        if missing:
            raise AgentCheckpointError(
                f"the policy's vocabulary lacks the {mode.value} words {', '.join(missing)}: "
                "evaluate it on the mode it was trained in, or train on this mode"
            )
        index = {word: i for i, word in enumerate(policy_vocabulary)}
        self.table = np.array([index[word] for word in env_vocabulary], dtype=np.int64)

    def __call__(self, tokens: np.ndarray) -> np.ndarray:
        """The same words as policy tokens."""
        return self.table[np.asarray(tokens, dtype=np.int64)]


class MappedPolicy:
    """An :class:`AgentPolicy` fed re-encoded instructions."""

    def __init__(self, policy: AgentPolicy, mapping: VocabularyMapping) -> None:
        self.policy, self.mapping = policy, mapping

    def reset(self, observation: dict, seed: int | None = None) -> None:
        """Reset the wrapped policy."""
        self.policy.reset(observation, seed)

    def act(self, observation: dict) -> np.ndarray:
        """Act on the re-encoded observation."""
        return self.policy.act({**observation, "instruction": self.mapping(observation["instruction"])})


def ray_rollouts(
    agent, meta: dict, env_kwargs: dict, seeds: list[int], address: str | None, workers: int | None
) -> list:
    """Deterministic episodes of ``agent`` for ``seeds``, rolled out on Ray actors."""
    from lanro.train.ray_workers import RayRolloutWorkers
    from lanro.train.workers import PolicySnapshot

    vocabularies = (tuple(meta["vocabulary"]), Mode.parse(env_kwargs["mode"]))
    with RayRolloutWorkers(
        workers, env_kwargs, agent.sizes, agent.config.one_hot, address, vocabularies
    ) as actors:
        snapshot = PolicySnapshot.of(agent.actor, agent.normaliser)
        return actors.run(snapshot, list(enumerate(seeds)), deterministic=True)


def evaluate_policy(
    checkpoint: str | Path,
    mode: str,
    episodes: int,
    num_objects: int = 2,
    seed: int = 0,
    videos: int = 0,
    video_dir: Path | None = None,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
) -> dict:
    """The JSON-ready report of ``episodes`` deterministic episodes.

    ``backend`` "ray" rolls the episodes out on ``workers`` Ray actors at ``address`` (default one per
    cluster CPU) instead of in this process; the episodes, and so the report, are the same.
    """
    check_backend(backend)
    path = resolve_checkpoint(checkpoint)
    agent, meta = load_agent(path)
    env_kwargs = {
        "mode": Mode.parse(mode).value,
        "num_objects": num_objects,
        "hindsight_prob": 0.0,
        "render_width": 320,
        "render_height": 240,
    }
    env = LanroEnv(**env_kwargs)
    video_paths: list[str] = []
    try:
        if env.layout.size != agent.sizes.observation:
            raise AgentCheckpointError(
                f"the policy expects {agent.sizes.observation} observation values, mode {mode} with "
                f"{num_objects} objects gives {env.layout.size}: use the trained mode and object count"
            )
        mapping = VocabularyMapping(env.language.vocabulary, meta["vocabulary"], env.language.mode)
        policy = MappedPolicy(AgentPolicy(agent.actor, agent.normaliser, deterministic=True), mapping)
        seeds = [policy_eval_seed(seed, index) for index in range(episodes)]
        if backend == "ray":
            records = ray_rollouts(agent, meta, env_kwargs, seeds, address, workers)
        else:
            records = [rollout(env, policy, value) for value in seeds]
        summary = EvalResult.of(records)
        rows = []
        for record in records:
            colour, shape = env.language.parse_object(record.instruction)
            rows.append((record.instruction, colour, shape, record.is_success))
        if videos:
            seeds = [policy_eval_seed(seed, index) for index in range(videos)]
            video_paths = [str(p) for p in record_videos(env, policy, seeds, video_dir or Path("videos"))]
    finally:
        env.close()

    def breakdown(column: int) -> dict:
        groups: dict[str, list[bool]] = defaultdict(list)
        for row in rows:
            groups[row[column]].append(row[3])
        return {key: {"episodes": len(v), "success": float(np.mean(v))} for key, v in sorted(groups.items())}

    return {
        "checkpoint": str(path),
        "fingerprint": meta["fingerprint"],
        "trained_mode": meta.get("mode"),
        "mode": Mode.parse(mode).value,
        "episodes": summary.episodes,
        "success_rate": summary.success_rate,
        "success_ci95": list(summary.success_interval()),
        "mean_return": summary.mean_return,
        "wrong_contact_rate": summary.wrong_contact_rate,
        "per_instruction": breakdown(0),
        "per_colour": breakdown(1),
        "per_shape": breakdown(2),
        "videos": video_paths,
    }
