"""The relabelling core, used by both callers: ``lanro-relabel`` writing a dataset of relabelled
episodes and the online trainer relabelling copies of replayed transitions as it samples a batch.
Both take the same steps of an episode (:func:`select_steps`: up to ``k`` per episode, drawn once per
episode from the seed and the episode), and their rewards, termination and success from
:func:`relabel_outcome`, under one :class:`RelabelConfig` (docs/relabelling.md).

Which transitions of an episode get relabelled with a hindsight instruction:

An episode of length ``T`` has transitions ``0 .. T-1``; the hindsight goal was achieved by transition
``t`` (the signal step: its action produced the wrong-object contact). Strategies pick steps ``i``:

- ``future``: up to ``k`` distinct steps drawn uniformly from ``[t, T)``; ``t`` itself can be drawn.
  With ``t = T - 1`` only the last step is available, so one transition is returned.
- ``episode``: up to ``k`` distinct steps drawn uniformly from ``[0, t]`` (``t`` included).
  With ``t = 0`` only step 0 is available.
- ``final``: step ``t`` and its ``k`` predecessors, ``[max(0, t - k), t]``; no randomness. With
  ``t < k`` fewer predecessors exist and ``t + 1`` steps are returned.

Steps come back sorted. The relabelled reward is ``achieved`` at ``i = t`` and ``other`` elsewhere
(the paper's "reduced penalty"), see :func:`relabel_rewards`; success holds at ``i = t`` only, and
``terminated`` marks that step only when the environment ends episodes on success, as the source
environment would have (the online environment never does, so online it is never set). That is the
``signal`` reward rule (the paper's). Under the ``held`` rule, every relabelled step at which the
relabelled goal holds as well (the object it names is touched and the scene undisturbed, as the episode
recorded) is rewarded and marked a success like the signal step: the reward the environment itself
would have given for that goal.

Gating: HEIR keeps a recorded expert signal with probability ``hindsight_prob``, decided per episode
from the seed (:func:`kept_by_gate`); online, the environment gates the signal itself as it records it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum

import numpy as np

from lanro.settings import SettingError

REWARD_ACHIEVED = 0.0
REWARD_OTHER = -0.9
REWARD_RULES = ("signal", "held")


class Strategy(StrEnum):
    """A replay strategy for hindsight instructions (the paper found future > final > episode)."""

    FUTURE = "future"
    FINAL = "final"
    EPISODE = "episode"

    @classmethod
    def parse(cls, value: str | Strategy) -> Strategy:
        """The strategy named by ``value``; a ValueError lists the valid names."""
        try:
            return cls(str(value).lower())
        except ValueError:
            valid = ", ".join(s.value for s in cls)
            raise ValueError(f"unknown strategy {value!r}: choose one of {valid}") from None


# lanro-relabel's default: every step of a hindsight episode's approach, from its start up to the signal
# step, which with behaviour cloning of the achieving transitions is what makes relabelled data pay
# offline (docs/relabelling.md#the-default-strategy)
DEFAULT_STRATEGY, DEFAULT_K = Strategy.FINAL, 50
# the paper's replay strategy, 2 transitions from the signal step on: the online trainer's default
PAPER_STRATEGY, PAPER_K = Strategy.FUTURE, 2
GATE_STREAM, STEPS_STREAM = 0, 1  # independent random streams per episode


@dataclass(frozen=True)
class RelabelConfig:
    """How hindsight transitions are chosen and rewarded, offline and online; offline all of it goes into
    the relabelled dataset's provenance (``seed`` drives the step choice and the gate there; online the
    trainer's generator does)."""

    strategy: Strategy = DEFAULT_STRATEGY
    k: int = DEFAULT_K
    reward_achieved: float = REWARD_ACHIEVED
    reward_other: float = REWARD_OTHER
    seed: int = 0
    # "signal": only the signal step achieves the relabelled goal (the paper); "held": also every step
    # at which the goal's object is touched and the scene undisturbed (the environment's own reward)
    reward_rule: str = "signal"

    def __post_init__(self) -> None:
        object.__setattr__(self, "strategy", Strategy.parse(self.strategy))
        if self.k < 1:
            raise SettingError("k", f"{self.k}: must be at least 1")
        if self.reward_rule not in REWARD_RULES:
            raise SettingError("relabel_reward", f"{self.reward_rule!r}: choose {' or '.join(REWARD_RULES)}")

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        return {**asdict(self), "strategy": self.strategy.value}


def episode_rng(seed: int, episode_index: int, stream: int) -> np.random.Generator:
    """A generator that depends only on (seed, episode, stream): results do not depend on order."""
    return np.random.default_rng([seed, episode_index, stream])


def candidate_bounds(
    strategy: Strategy, signal_steps: np.ndarray, lengths: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """The steps each episode's strategy chooses among, as ``[low, high)`` per episode (vectorised):
    ``[t, T)`` for ``future``, ``[0, t]`` for ``episode``, ``[max(0, t - k), t]`` for ``final``."""
    signal_steps = np.asarray(signal_steps, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    if strategy is Strategy.FUTURE:
        return signal_steps, lengths
    if strategy is Strategy.EPISODE:
        return np.zeros_like(signal_steps), signal_steps + 1
    return np.maximum(0, signal_steps - k), signal_steps + 1


def candidate_steps(strategy: Strategy, signal_step: int, length: int, k: int) -> np.ndarray:
    """The steps a strategy chooses among in one episode (``final``: exactly the steps it returns)."""
    _check(signal_step, length, k)
    low, high = candidate_bounds(strategy, np.array([signal_step]), np.array([length]), k)
    return np.arange(low[0], high[0], dtype=np.int64)


def select_steps(
    strategy: Strategy, signal_step: int, length: int, k: int, rng: np.random.Generator
) -> np.ndarray:
    """Sorted steps to relabel for one episode; ``rng`` is used only by the random strategies."""
    candidates = candidate_steps(strategy, signal_step, length, k)
    if strategy is Strategy.FINAL or len(candidates) <= k:
        return candidates
    return np.sort(rng.choice(candidates, size=k, replace=False))


def relabel_rewards(
    steps: np.ndarray, signal_step: int, achieved: float = REWARD_ACHIEVED, other: float = REWARD_OTHER
) -> np.ndarray:
    """float32 rewards of relabelled transitions: ``achieved`` at the signal step, ``other`` elsewhere
    (the rewards of :func:`relabel_outcome`)."""
    config = RelabelConfig(reward_achieved=achieved, reward_other=other)
    return relabel_outcome(steps, signal_step, config, terminate_on_success=False).rewards


def _check(signal_step: int, length: int, k: int) -> None:
    if length < 1:
        raise ValueError(f"episode length must be positive, got {length}")
    if not 0 <= signal_step < length:
        raise ValueError(f"signal step {signal_step} outside the episode's steps 0..{length - 1}")
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")


@dataclass(frozen=True)
class Outcome:
    """What relabelled transitions get: float32 rewards, and bool terminated and success flags."""

    rewards: np.ndarray
    terminated: np.ndarray
    success: np.ndarray


def relabel_outcome(
    steps: np.ndarray,
    signal_steps: np.ndarray | int,
    config: RelabelConfig,
    terminate_on_success: bool,
    holds: np.ndarray | None = None,
) -> Outcome:
    """Rewards, termination and success of relabelled transitions at ``steps`` whose goal was achieved
    at ``signal_steps`` (one per transition, or one for all); ``holds`` marks further transitions at
    which the relabelled goal is achieved too (the online ``held`` reward rule)."""
    achieved = np.asarray(steps) == np.asarray(signal_steps)
    if holds is not None:
        achieved = achieved | np.asarray(holds, dtype=bool)
    return Outcome(
        rewards=np.where(achieved, config.reward_achieved, config.reward_other).astype(np.float32),
        terminated=achieved & bool(terminate_on_success),
        success=achieved,
    )


def goal_holds(achieved_objects: np.ndarray, named_object: np.ndarray | int) -> np.ndarray:
    """Per transition, whether the goal naming ``named_object`` holds after it, read from the recorded
    ``achieved_objects`` bit masks (False where the object is unknown, ``-1``)."""
    named = np.asarray(named_object, dtype=np.int64)
    bits = np.asarray(achieved_objects, dtype=np.int64) >> np.maximum(named, 0)
    return (named >= 0) & (bits & 1).astype(bool)


def kept_by_gate(seed: int, episode_index: int, hindsight_prob: float) -> bool:
    """Whether an episode's recorded expert signal is kept when each is kept with ``hindsight_prob``
    (decided per episode from ``seed`` alone)."""
    if not 0.0 <= hindsight_prob <= 1.0:
        raise ValueError(f"--hindsight-prob must be in [0, 1], got {hindsight_prob}")
    return hindsight_prob >= 1.0 or episode_rng(seed, episode_index, GATE_STREAM).random() < hindsight_prob
