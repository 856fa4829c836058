"""Online hindsight relabelling reaches the update: with HEIR the expert's words, with HIPSS the model's
predictions, make up the configured share of every batch the agent is updated with, rewarded and
terminated as the relabelling core says; with ``--hindsight none`` no batch holds a relabelled row."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lanro.agent.lcsac import LcsacAgent, SacConfig
from lanro.datasets.reader import LanroDataset
from lanro.hindsight.relabelling import REWARD_ACHIEVED, REWARD_OTHER, kept_by_gate
from lanro.hipss.checkpoint import load_checkpoint
from lanro.runtime.run_dir import RunDirectory
from lanro.train import online
from lanro.train.config import OnlineConfig
from lanro.train.hipss_companion import HipssCompanion
from lanro.train.online import train_online
from lanro.train.replay import EpisodeReplay

BATCH, RATIO = 64, 0.25
RELABELLED = round(BATCH * RATIO)


def small(hindsight: str, prefill: str, epochs: int = 1) -> OnlineConfig:
    return OnlineConfig(
        mode="default",
        hindsight=hindsight,
        workers=0,
        epochs=epochs,
        cycles=2,
        episodes_per_worker=1,
        updates_per_cycle=3,
        eval_episodes=1,
        replay_size=20_000,
        relabel_ratio=RATIO,
        prefill=(prefill,),
        sac=SacConfig(batch_size=BATCH),
    )


def run_capturing(config: OnlineConfig, tmp_path, monkeypatch) -> tuple[list, EpisodeReplay]:
    """Train, keeping every batch the agent was updated with and the replay buffer it came from."""
    batches, replays = [], []
    real = LcsacAgent.update

    def update(self, batch):
        batches.append(batch)
        return real(self, batch)

    monkeypatch.setattr(LcsacAgent, "update", update)
    run = RunDirectory.create(tmp_path / "run", config.as_dict())
    train_online(config, run, on_cycle=lambda state, _: replays.append(state.replay))
    return batches, replays[-1]


def stored_instruction(replay: EpisodeReplay, states: np.ndarray) -> np.ndarray:
    """The instruction stored with each of ``states`` (rows of the buffer, matched exactly)."""
    used = len(replay)
    found = []
    for state in states:
        rows = np.flatnonzero((replay.state[:used] == state).all(axis=1))
        assert len(rows), "a relabelled state that is not in the buffer"
        found.append(replay.instruction[rows[0]])
    return np.stack(found)


def contact_episodes(replay: EpisodeReplay) -> int:
    return sum(step >= 0 for step in replay.contact_step)


def relabelled_rows(batch) -> slice:
    return slice(BATCH - RELABELLED, BATCH)


@pytest.mark.parametrize("hindsight", ["heir", "hipss"])
def test_relabelled_samples_reach_every_update(
    hindsight, noisy_default, default_hipss_model, tmp_path, monkeypatch
):
    epochs = 1
    if hindsight == "hipss":  # an active model from the start: its predictions must reach the update
        checkpoint = load_checkpoint(default_hipss_model)
        epochs = 2  # the buffer (with the prefill) is labelled at the end of an epoch

        def active_companion(language, layout, gate, config):
            companion = HipssCompanion(
                language, layout, gate=gate, config=config, model=checkpoint.model, active=True
            )
            companion.train = lambda replay: True  # keep the trained model as it is
            return companion

        monkeypatch.setattr(online, "HipssCompanion", active_companion)
    batches, replay = run_capturing(small(hindsight, str(noisy_default), epochs), tmp_path, monkeypatch)
    assert len(batches) == epochs * 2 * 3
    batches = batches[-2 * 3 :]  # the last epoch's
    if hindsight == "heir":
        labels = {tuple(t) for i, t in enumerate(replay.expert_tokens) if replay.expert_step[i] >= 0}
    else:
        labels = {tuple(t) for t in replay.predicted_tokens if t is not None}
        assert labels, "the model labelled no episode"
    for batch in batches:
        rows = relabelled_rows(batch)
        tokens = batch.instruction.numpy()[rows]
        rewards = batch.reward.numpy()[rows]
        assert {tuple(t) for t in tokens} <= labels
        assert set(rewards.tolist()) <= {REWARD_ACHIEVED, np.float32(REWARD_OTHER)}
        assert (batch.terminated.numpy()[rows] == 0).all()  # the online env never ends on success
        stored = stored_instruction(replay, batch.state.numpy()[rows])
        assert (stored != tokens).any(axis=1).mean() > 0.5  # mostly another goal than the one given
    if hindsight == "hipss":  # its state, share of contacts labelled and agreement with the expert
        row = RunDirectory.open(tmp_path / "run").metrics()[-1]
        assert row["hipss_active"] and 0 < row["hipss_contact_share"] <= 1
        assert row["hipss_labelled"] == round(row["hipss_contact_share"] * contact_episodes(replay))
        assert row["hipss_expert_meaning"] > 0.6  # the trained model mostly names the touched object
    rewards = np.concatenate([b.reward.numpy()[relabelled_rows(b)] for b in batches])
    assert (rewards == np.float32(REWARD_OTHER)).any()  # steps after the signal (future, k = 2)


def test_without_hindsight_no_batch_is_relabelled(noisy_default, tmp_path, monkeypatch):
    batches, replay = run_capturing(small("none", str(noisy_default)), tmp_path, monkeypatch)
    for batch in batches:
        states = batch.state.numpy()
        np.testing.assert_array_equal(batch.instruction.numpy(), stored_instruction(replay, states))
        assert not np.isclose(batch.reward.numpy(), REWARD_OTHER).any()


@pytest.mark.parametrize("hindsight_prob", [0.25, 1.0])
def test_a_prefill_recorded_with_every_signal_reaches_heir_at_the_runs_rate(noisy_default, hindsight_prob):
    dataset = LanroDataset(noisy_default)
    assert dataset.environment.env_kwargs["hindsight_prob"] == 1.0  # every signal recorded
    config = dataclasses.replace(small("heir", str(noisy_default)), hindsight_prob=hindsight_prob)
    replay = EpisodeReplay(20_000, dataset.shapes.state, 3)
    agent = LcsacAgent(online.Sizes(dataset.shapes.state, 3, len(dataset.vocabulary)), config.sac)
    online._prefill(replay, agent, config, [dataset])
    signals = [i for i in range(dataset.num_episodes) if dataset.episodes["hindsight_step"][i] >= 0]
    kept = sum(step >= 0 for step in replay.expert_step)
    assert kept == sum(kept_by_gate(config.seed, i, hindsight_prob) for i in signals)
    if hindsight_prob < 1:
        assert 0.1 * len(signals) < kept < 0.45 * len(signals)  # about a quarter, not all
    else:
        assert kept == len(signals)
    assert replay.num_episodes == dataset.num_episodes  # the episodes themselves all stay
