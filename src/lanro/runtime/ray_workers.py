"""Rollout workers as Ray actors (``lanro-train --online --backend ray``, ``lanro-eval --backend ray``).

The learner stays in the driver; each actor owns an env and rolls out the (episode index, seed) jobs it
is given with the weights of a :class:`PolicySnapshot`. Episodes depend only on their seed and the
weights, so a run gives the same episodes, and the same metrics, as with local worker processes.
An actor whose process dies is restarted and its jobs rolled out again.
"""

from __future__ import annotations

from contextlib import ExitStack

from lanro.agent.lcsac import Sizes
from lanro.agent.policy import PolicySnapshot
from lanro.datasets.episode import EpisodeRecord
from lanro.env import LanroEnv
from lanro.runtime.cluster import cluster_cpus, ray_session, restartable_actor, single_threaded_worker
from lanro.runtime.workers import run_episodes


class EpisodeActor:
    """A Ray actor: one env, rolling out jobs with the snapshot it receives (optionally re-encoding
    the env's instructions into the policy's vocabulary)."""

    def __init__(
        self, env_kwargs: dict, sizes: dict, one_hot: bool, vocabularies: tuple | None = None
    ) -> None:
        single_threaded_worker()
        self.env = LanroEnv(**env_kwargs)
        self.sizes, self.one_hot, self.vocabularies = Sizes(**sizes), one_hot, vocabularies

    def run(
        self, snapshot: PolicySnapshot, jobs: list[tuple[int, int]], deterministic: bool
    ) -> list[tuple[int, EpisodeRecord]]:
        """Roll out ``jobs`` (episode index, seed)."""
        return run_episodes(
            self.env, snapshot, self.sizes, self.one_hot, jobs, deterministic, self.vocabularies
        )


class RayRolloutWorkers:
    """``count`` Ray actors (default: one per cluster CPU) with the interface of
    :class:`lanro.runtime.workers.RolloutWorkers`."""

    def __init__(
        self,
        count: int | None,
        env_kwargs: dict,
        sizes: Sizes,
        one_hot: bool,
        address: str | None = None,
        vocabularies: tuple | None = None,
    ) -> None:
        if count is not None and count < 1:
            raise ValueError("--backend ray needs --workers 1 or more")
        self._stack = ExitStack()
        self._ray = self._stack.enter_context(ray_session(address, num_cpus=count))
        self.count = count or cluster_cpus(self._ray)
        actor_class = restartable_actor(self._ray, EpisodeActor)
        self._actors = [
            actor_class.remote(env_kwargs, sizes.__dict__, one_hot, vocabularies) for _ in range(self.count)
        ]

    def run(
        self, snapshot: PolicySnapshot, jobs: list[tuple[int, int]], deterministic: bool = False
    ) -> list[EpisodeRecord]:
        """Roll out every job, spread round-robin over the actors; records come back in job order."""
        weights = self._ray.put(snapshot)
        shares = [jobs[i :: self.count] for i in range(self.count)]
        pending = [
            actor.run.remote(weights, share, deterministic)
            for actor, share in zip(self._actors, shares, strict=True)
            if share
        ]
        try:
            done = self._ray.get(pending)
        except self._ray.exceptions.RayError as error:
            raise RuntimeError(f"a Ray rollout worker failed: {error}") from None
        collected = {index: record for part in done for index, record in part}
        return [collected[index] for index, _ in jobs]

    def close(self) -> None:
        """Stop the actors (and the Ray instance, if this object started it)."""
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        self._stack.close()

    def __enter__(self) -> RayRolloutWorkers:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
