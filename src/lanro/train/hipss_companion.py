"""HIPSS trained alongside online RL on the run's own successful episodes (the paper's Algorithm 1,
docs/relabelling.md).

After each epoch the model is trained further on the successful episodes in the replay buffer (1 in 5
held out by episode id, so the split is stable as the buffer grows). Once its held-out free-running
meaning accuracy passes the gate it becomes active: it predicts the instruction of every episode with a
wrong-object contact, and those predictions feed relabelling at sampling time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lanro.datasets.episode import NO_STEP
from lanro.env.language import INSTRUCTION_LENGTH, Language
from lanro.env.layout import ObservationLayout
from lanro.hipss.grammar import names_own_goal
from lanro.hipss.metrics import MEANING_GATE, instruction_metrics
from lanro.hipss.model import HipssModel
from lanro.hipss.sequences import SequenceBatcher, Sequences
from lanro.hipss.training import HipssTrainConfig, predict, train_on_sequences
from lanro.train.replay import EpisodeReplay

MIN_TRAIN_EPISODES = 40
# the gate is judged on at least this many held-out episodes: on 5, a model at the 0.7 gate scores
# anywhere from 0.3 to 1.0 (95 % interval); on 20, from 0.48 to 0.85
MIN_GATE_EPISODES = 20


@dataclass
class HipssCompanion:
    """The model, whether it passed the gate, and its latest held-out metrics."""

    language: Language
    layout: ObservationLayout
    gate: float = MEANING_GATE
    config: HipssTrainConfig = field(default_factory=lambda: HipssTrainConfig(epochs=20, patience=20))
    model: HipssModel | None = None
    active: bool = False
    validation: dict = field(default_factory=dict)
    trainings: int = 0
    own_goal: int = 0  # predictions of the last labelling that named the episode's own goal
    contact_share: float = 0.0  # of the wrong-object contacts, the share the last labelling labelled
    expert_meaning: float | None = None  # the last labelling against the expert's words, where recorded

    def _batcher(self, replay: EpisodeReplay) -> SequenceBatcher:
        return SequenceBatcher(arrays=(replay.state, replay.next_state, np.asarray(replay.starts)))

    def successes(self, replay: EpisodeReplay) -> tuple[Sequences, np.ndarray]:
        """Sequences of the live episodes that succeeded, and their episode ids."""
        positions, ends, targets, ids = [], [], [], []
        for position, episode in enumerate(replay.episodes):
            hits = np.flatnonzero(replay.success[episode.start : episode.start + episode.length])
            if len(hits):
                positions.append(position)
                ends.append(hits[0])
                targets.append(replay.instruction[episode.start])
                ids.append(episode.episode_id)
        if not positions:
            return Sequences(
                np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, INSTRUCTION_LENGTH), np.int64)
            ), np.zeros(0)
        return Sequences(np.array(positions), np.array(ends), np.stack(targets)), np.array(ids)

    def train(self, replay: EpisodeReplay) -> bool:
        """Train on the buffer's successes (if enough); returns whether the model is active. It becomes
        active once its held-out meaning accuracy passes the gate on at least ``MIN_GATE_EPISODES``
        held-out episodes."""
        sequences, ids = self.successes(replay)
        held_out = ids % 5 == 0
        if len(sequences) < MIN_TRAIN_EPISODES or held_out.sum() < 5:
            return self.active
        config = HipssTrainConfig(**{**self.config.as_dict(), "seed": self.config.seed + self.trainings})
        trained = train_on_sequences(
            self._batcher(replay),
            sequences.subset(np.flatnonzero(~held_out)),
            sequences.subset(np.flatnonzero(held_out)),
            self.language,
            self.layout,
            config,
            model=self.model,
        )
        self.trainings += 1
        self.model, self.validation = trained.model, trained.validation
        judged = trained.validation_episodes >= MIN_GATE_EPISODES
        self.active = self.active or (judged and trained.validation["meaning"] >= self.gate)
        return self.active

    def label(self, replay: EpisodeReplay, positions: list[int] | None = None) -> int:
        """Predict instructions for live episodes with a wrong-object contact (all, or ``positions``);
        returns how many were labelled. A prediction that names the episode's own goal is dropped (the
        episode missed that goal): ``own_goal`` counts them, per call."""
        if not self.active or self.model is None:
            return 0
        episodes = replay.episodes
        candidates = range(len(episodes)) if positions is None else positions
        chosen = [p for p in candidates if episodes[p].contact_step != NO_STEP]
        if not chosen:
            return 0
        sequences = Sequences(
            np.array(chosen),
            np.array([episodes[p].contact_step for p in chosen]),
            np.zeros((len(chosen), INSTRUCTION_LENGTH), np.int64),
        )
        tokens = predict(self.model, self._batcher(replay), sequences, self.language)
        goals = np.stack([replay.instruction[episodes[p].start] for p in chosen])
        own = names_own_goal(self.language, tokens, goals)
        replay.set_predictions(chosen, [None if o else words for o, words in zip(own, tokens, strict=True)])
        self.own_goal = int(own.sum())
        self.contact_share = (len(chosen) - self.own_goal) / len(chosen)
        said = [i for i, p in enumerate(chosen) if episodes[p].expert_step == episodes[p].contact_step]
        self.expert_meaning = None
        if said:
            expert = np.stack([episodes[chosen[i]].expert_tokens for i in said])
            self.expert_meaning = instruction_metrics(tokens[said], expert, self.language)["meaning"]
        return len(chosen) - self.own_goal
