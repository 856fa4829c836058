"""Every seed the stages derive: collection and training episodes, and the evaluation episodes kept
apart from them. A seed depends on its base seed and index alone, never on workers or timing, so
a collection or an evaluation gives the same episodes however it is spread."""

from __future__ import annotations

import numpy as np

EVAL_SEED_BASE = 1_000_003  # evaluation episode seeds derive from this, never from a training seed
POLICY_EVAL_OFFSET = 7919  # lanro-eval --policy's seed sets, apart from the trainers' evaluation rounds


def episode_seed(base_seed: int, index: int) -> int:
    """Seed of episode ``index``: a function of the base seed and the index only, never of workers."""
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1, np.uint32)[0])


def evaluation_seeds(count: int, round_index: int = 0) -> list[int]:
    """Seeds of one trainer's evaluation round (the same every run, disjoint from training seeds)."""
    return [episode_seed(EVAL_SEED_BASE + round_index, i) for i in range(count)]


def policy_eval_seed(seed: int, index: int) -> int:
    """Seed of ``lanro-eval --policy`` episode ``index`` of seed set ``seed`` (disjoint from training)."""
    return episode_seed(EVAL_SEED_BASE + POLICY_EVAL_OFFSET + seed, index)
