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
