"""Which transitions of an episode get relabelled with a hindsight instruction (SPEC §2).

An episode of length ``T`` has transitions ``0 .. T-1``; the hindsight goal was achieved by transition
``t`` (the signal step: its action produced the wrong-object contact). Strategies pick steps ``i``:

- ``future``: up to ``k`` distinct steps drawn uniformly from ``[t, T)``; ``t`` itself can be drawn.
  With ``t = T - 1`` only the last step is available, so one transition is returned.
- ``episode``: up to ``k`` distinct steps drawn uniformly from ``[0, t]`` (``t`` included).
  With ``t = 0`` only step 0 is available.
- ``final``: step ``t`` and its ``k`` predecessors, ``[max(0, t - k), t]``; no randomness. With
  ``t < k`` fewer predecessors exist and ``t + 1`` steps are returned.

Steps come back sorted. The relabelled reward is ``achieved`` at ``i = t`` and ``other`` elsewhere
(the paper's "reduced penalty"), see :func:`relabel_rewards`.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

DEFAULT_K = 2
REWARD_ACHIEVED = 0.0
REWARD_OTHER = -0.9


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


def candidate_steps(strategy: Strategy, signal_step: int, length: int, k: int) -> np.ndarray:
    """The steps a strategy chooses among (``final``: exactly the steps it returns)."""
    _check(signal_step, length, k)
    if strategy is Strategy.FUTURE:
        return np.arange(signal_step, length, dtype=np.int64)
    if strategy is Strategy.EPISODE:
        return np.arange(0, signal_step + 1, dtype=np.int64)
    return np.arange(max(0, signal_step - k), signal_step + 1, dtype=np.int64)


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
    """float32 rewards of relabelled transitions: ``achieved`` at the signal step, ``other`` elsewhere."""
    return np.where(np.asarray(steps) == signal_step, achieved, other).astype(np.float32)


def _check(signal_step: int, length: int, k: int) -> None:
    if length < 1:
        raise ValueError(f"episode length must be positive, got {length}")
    if not 0 <= signal_step < length:
        raise ValueError(f"signal step {signal_step} outside the episode's steps 0..{length - 1}")
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")


def sample_steps(
    strategy: Strategy,
    signal_steps: np.ndarray,
    lengths: np.ndarray,
    k: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """One step per episode, drawn uniformly from that episode's candidates (for replay sampling).

    The candidate sets are those of :func:`candidate_steps`: ``[t, T)`` for ``future``, ``[0, t]`` for
    ``episode`` and ``[max(0, t - k), t]`` for ``final``. Vectorised over episodes.
    """
    signal_steps = np.asarray(signal_steps, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    if np.any(signal_steps < 0) or np.any(signal_steps >= lengths):
        raise ValueError("every signal step must lie inside its episode")
    if strategy is Strategy.FUTURE:
        low, high = signal_steps, lengths
    elif strategy is Strategy.EPISODE:
        low, high = np.zeros_like(signal_steps), signal_steps + 1
    else:
        low, high = np.maximum(0, signal_steps - k), signal_steps + 1
    return low + np.floor(rng.random(len(signal_steps)) * (high - low)).astype(np.int64)
