"""Deterministic evaluation of a policy in the environment: success at the last step (the paper's
measure), on seeds disjoint from training."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lanro.env import LanroEnv
from lanro.runtime.rollout import rollout

Z_95 = 1.959964


def wilson_interval(successes: int, total: int) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if total == 0:
        return 0.0, 1.0
    p = successes / total
    denominator = 1 + Z_95**2 / total
    centre = (p + Z_95**2 / (2 * total)) / denominator
    half = Z_95 * math.sqrt(p * (1 - p) / total + Z_95**2 / (4 * total**2)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def difference_interval(
    successes_a: int, total_a: int, successes_b: int, total_b: int
) -> tuple[float, float]:
    """95 % interval of the difference of two independent success rates (a minus b): Newcombe's hybrid
    score interval, built from each rate's Wilson interval, so it stays sound near 0 and 1 where the
    normal approximation does not."""
    if total_a == 0 or total_b == 0:
        return -1.0, 1.0
    rate_a, rate_b = successes_a / total_a, successes_b / total_b
    low_a, high_a = wilson_interval(successes_a, total_a)
    low_b, high_b = wilson_interval(successes_b, total_b)
    difference = rate_a - rate_b
    low = difference - math.sqrt((rate_a - low_a) ** 2 + (high_b - rate_b) ** 2)
    high = difference + math.sqrt((high_a - rate_a) ** 2 + (rate_b - low_b) ** 2)
    return max(-1.0, low), min(1.0, high)


@dataclass(frozen=True)
class EvalResult:
    """Outcome of ``episodes`` evaluation episodes."""

    episodes: int
    successes: int
    mean_return: float
    wrong_contact_rate: float
    steps: int

    @classmethod
    def of(cls, records: list) -> EvalResult:
        """Summarise evaluation episodes (:class:`EpisodeRecord`)."""
        return cls(
            episodes=len(records),
            successes=sum(bool(r.is_success) for r in records),
            mean_return=float(np.mean([r.rewards.sum(dtype=np.float64) for r in records])),
            wrong_contact_rate=float(np.mean([r.wrong_contact.any() for r in records])),
            steps=sum(r.length for r in records),
        )

    @property
    def success_rate(self) -> float:
        """Share of episodes successful at their last step."""
        return self.successes / self.episodes if self.episodes else 0.0

    def success_interval(self) -> tuple[float, float]:
        """95 % Wilson interval of :attr:`success_rate`."""
        return wilson_interval(self.successes, self.episodes)

    def as_dict(self) -> dict:
        """JSON-ready fields; ``eval_success_ci95`` is the 95 % Wilson interval of the success rate (at 50
        episodes it is about +-0.14, so epoch-to-epoch swings of that size are evaluation noise)."""
        return {
            "eval_episodes": self.episodes,
            "eval_success": self.success_rate,
            "eval_success_ci95": list(self.success_interval()),
            "eval_return": self.mean_return,
            "eval_wrong_contact": self.wrong_contact_rate,
        }


def evaluate(env: LanroEnv, policy, seeds: list[int]) -> EvalResult:
    """Run one episode per seed with ``policy`` (which should be deterministic)."""
    return EvalResult.of([rollout(env, policy, seed) for seed in seeds])
