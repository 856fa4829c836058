"""The two callers of the relabelling core agree: for any episode, signal step, strategy, k and
rewards, the online sampler draws exactly the steps the dataset relabeller writes for that episode
(same seed, same episode), and gives each the same reward, termination and success."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lanro.hindsight.records import Hindsight, relabelled_record
from lanro.hindsight.relabelling import RelabelConfig, Strategy, candidate_steps
from lanro.train.replay import EpisodeReplay, HindsightSampling
from tests.train.test_replay import HINDSIGHT, episode

STEP = 1  # the state column holding the step index

cases = st.integers(1, 50).flatmap(
    lambda length: st.tuples(
        st.just(length),
        st.integers(0, length - 1),
        st.sampled_from(list(Strategy)),
        st.integers(1, 6),
        st.floats(-1.0, 1.0, allow_nan=False, width=32),
        st.floats(-1.0, 1.0, allow_nan=False, width=32),
        st.integers(0, 2**16),
    )
)


@settings(max_examples=150, deadline=None)
@given(cases)
def test_the_online_sampler_and_the_dataset_relabeller_agree(case):
    length, signal, strategy, k, achieved, other, seed = case
    config = RelabelConfig(strategy, k, reward_achieved=achieved, reward_other=other, seed=seed)
    record = episode(0, length, signal)
    offline = relabelled_record(
        record, 0, Hindsight(signal, "touch the blue square", HINDSIGHT), "heir", config
    )
    chosen = offline.source_steps
    assert set(chosen.tolist()) <= set(candidate_steps(strategy, signal, length, k).tolist())

    replay = EpisodeReplay(64, 4, 3)
    replay.add(record)
    sources = replay.hindsight_sources(use_expert=True, use_predictions=False)
    rows = replay.relabel_rows(sources, config, seed)
    assert sorted(rows.steps.tolist()) == chosen.tolist()  # the dataset's steps, no others
    batch = replay.sample(
        40, np.random.default_rng(seed), HindsightSampling(config, ratio=1.0, share="capped"), rows
    )
    drawn = min(40, len(rows))  # never more relabelled slots than relabelled transitions
    steps = batch.state.numpy()[40 - drawn :, STEP].astype(np.int64)
    assert set(steps.tolist()) <= set(chosen.tolist())
    offline_reward = dict(zip(chosen.tolist(), offline.rewards.tolist(), strict=True))
    offline_done = dict(zip(chosen.tolist(), offline.terminated.tolist(), strict=True))
    relabelled = zip(
        steps,
        batch.reward.numpy()[40 - drawn :],
        batch.terminated.numpy()[40 - drawn :],
        batch.instruction.numpy()[40 - drawn :],
        strict=True,
    )
    for step, reward, done, tokens in relabelled:
        assert (tokens == HINDSIGHT).all()
        assert reward == np.float32(offline_reward[step]) and bool(done) == offline_done[step]
        assert reward == np.float32(achieved if step == signal else other)
    assert offline.success.tolist() == (chosen == signal).tolist()
    if strategy is Strategy.FINAL:  # no randomness: the dataset holds every candidate
        assert set(chosen.tolist()) == set(candidate_steps(strategy, signal, length, k).tolist())


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 50).flatmap(lambda n: st.tuples(st.just(n), st.integers(0, n - 1))))
def test_termination_follows_the_environment_in_both(case):
    length, signal = case
    config = RelabelConfig(Strategy.FINAL, k=3)
    record = episode(0, length, signal)
    for terminate in (False, True):
        offline = relabelled_record(record, 0, Hindsight(signal, "x", HINDSIGHT), "heir", config, terminate)
        replay = EpisodeReplay(64, 4, 3)
        replay.add(record)
        sampling = HindsightSampling(config, ratio=1.0, terminate_on_success=terminate, share="capped")
        sources = replay.hindsight_sources(use_expert=True, use_predictions=False)
        rows = replay.relabel_rows(sources, config, 0)
        batch = replay.sample(30, np.random.default_rng(0), sampling, rows)
        drawn = min(30, len(rows))
        at_signal = batch.state.numpy()[30 - drawn :, STEP] == signal
        terminated = batch.terminated.numpy()[30 - drawn :]
        assert (terminated[at_signal] == float(terminate)).all()
        assert (terminated[~at_signal] == 0).all()
        assert offline.terminated.tolist() == ((offline.source_steps == signal) & terminate).tolist()
