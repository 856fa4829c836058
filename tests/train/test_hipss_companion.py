"""The HIPSS companion of online training on a real replay buffer: it trains once the buffer holds
enough successful episodes, and passes its gate only when the gate is judged on enough held-out ones."""

from __future__ import annotations

import numpy as np

from lanro.datasets import schema as s
from lanro.datasets.reader import LanroDataset
from lanro.train.hipss_companion import MIN_GATE_EPISODES, HipssCompanion
from lanro.train.replay import EpisodeReplay


def replay_of(dataset: LanroDataset, episodes: int) -> EpisodeReplay:
    replay = EpisodeReplay(20_000, dataset.shapes.state, 3)
    for index in np.flatnonzero(dataset.episodes["method"] == s.ORIGINAL)[:episodes]:
        replay.add(dataset.episode(int(index)))
    return replay


def test_the_gate_needs_enough_held_out_episodes(noisy_default):
    dataset = LanroDataset(noisy_default)
    few, many = replay_of(dataset, 90), replay_of(dataset, 240)
    for replay, judged in ((few, False), (many, True)):
        companion = HipssCompanion(dataset.language(), dataset.layout(), gate=0.0)  # any accuracy passes
        _, ids = companion.successes(replay)
        held_out = int((ids % 5 == 0).sum())
        assert (held_out >= MIN_GATE_EPISODES) == judged
        active = companion.train(replay)
        assert companion.trainings == 1 and companion.validation["count"] == held_out
        assert active == judged  # trained in both, active only where the gate was judged on enough
