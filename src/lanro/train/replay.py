"""An episode replay buffer for the online trainer, with hindsight relabelling on copies at sampling
time (the online caller of :mod:`lanro.hindsight.relabelling`): stored transitions are never modified.

Transitions live in preallocated arrays; episodes are stored contiguously and the oldest are evicted
first once ``capacity`` transitions are held. Each episode may carry a hindsight instruction (the
expert's, or a HIPSS prediction filled in later) and the step that achieved it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lanro.agent.batch import Batch
from lanro.datasets.episode import NO_STEP, EpisodeRecord
from lanro.env.language import INSTRUCTION_LENGTH
from lanro.hindsight.relabelling import (
    STEPS_STREAM,
    RelabelConfig,
    episode_rng,
    goal_holds,
    relabel_outcome,
    select_steps,
)
from lanro.settings import SettingError

SHARES = ("capped", "fixed")
NO_OBJECT = -1


@dataclass(frozen=True)
class HindsightSampling:
    """How relabelled transitions enter batches: chosen and rewarded by ``relabel`` (the one relabelling
    config, its reward rule included), ``ratio`` of a batch (the reference trainer's 25 %; ``share``:
    always, or at most); ``terminate_on_success`` as the online environment does (it never ends an
    episode on success)."""

    relabel: RelabelConfig = field(default_factory=RelabelConfig)
    ratio: float = 0.25
    terminate_on_success: bool = False
    # "capped": never more relabelled slots than relabelled transitions; "fixed": always ``ratio`` of
    # the batch once any exist, drawing them repeatedly (the authors' trainer)
    share: str = "fixed"

    def __post_init__(self) -> None:
        if self.share not in SHARES:
            raise SettingError("relabel_share", f"{self.share!r}: choose {' or '.join(SHARES)}")

    def slots(self, batch_size: int, rows: int) -> int:
        """How many of a batch's ``batch_size`` slots are relabelled when ``rows`` transitions can be."""
        if not rows:
            return 0
        wanted = round(batch_size * self.ratio)
        return wanted if self.share == "fixed" else min(wanted, rows)


@dataclass(frozen=True)
class RelabelRows:
    """The relabelled transitions a batch can draw, one row each: for every source episode the steps
    the dataset relabeller would write for it (``select_steps``: up to ``k`` per episode, chosen once
    per episode from the run's seed and the episode's id), with the signal step and the hindsight
    instruction's tokens."""

    positions: np.ndarray  # (R,) the episode's position in the replay
    steps: np.ndarray  # (R,) the relabelled step
    signal_steps: np.ndarray  # (R,) the step that achieved the hindsight goal
    objects: np.ndarray  # (R,) the object the hindsight goal names (the one touched then), -1 unknown
    tokens: np.ndarray  # (R, L) the hindsight instruction
    sources: int  # episodes the rows come from

    def __len__(self) -> int:
        return len(self.positions)


@dataclass
class ReplayEpisode:
    """What the replay knows of one live episode besides its frames: where its frames lie, its
    hindsight facts (the expert's signal step and words, the first wrong contact and its object), the
    HIPSS prediction attached to it later, and its id (the seed of its relabelled steps)."""

    start: int
    length: int
    expert_step: int
    expert_tokens: np.ndarray
    contact_step: int
    contact_object: int
    episode_id: int
    predicted_tokens: np.ndarray | None = None


class EpisodeReplay:
    """FIFO replay of whole episodes, sampled uniformly by transition: the frames in preallocated
    arrays, one :class:`ReplayEpisode` per live episode in insertion order."""

    def __init__(
        self,
        capacity: int,
        observation_size: int,
        action_size: int,
        instruction_length: int = INSTRUCTION_LENGTH,
    ):
        if capacity < 1:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.state = np.zeros((capacity, observation_size), dtype=np.float32)
        self.next_state = np.zeros((capacity, observation_size), dtype=np.float32)
        self.action = np.zeros((capacity, action_size), dtype=np.float32)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.instruction = np.zeros((capacity, instruction_length), dtype=np.int64)
        self.success = np.zeros(capacity, dtype=bool)
        self.achieved = np.zeros(capacity, dtype=np.uint8)  # per frame: the goals that hold (bit mask)
        self.episodes: list[ReplayEpisode] = []  # the live episodes, in insertion order
        self._cursor = 0
        self._next_id = 0
        self.transitions_added = 0
        self._index_key: tuple[int, int] | None = None
        self._index: tuple[np.ndarray, np.ndarray, np.ndarray] = ()
        self._achieving_key: tuple[int, int] | None = None
        self._achieving = np.zeros(0, dtype=bool)

    def __len__(self) -> int:
        return int(sum(episode.length for episode in self.episodes))

    @property
    def num_episodes(self) -> int:
        """Episodes currently held."""
        return len(self.episodes)

    # each fact of the live episodes as a list, in insertion order (read-only views of ``episodes``)
    @property
    def starts(self) -> list[int]:
        """Where each live episode's frames start."""
        return [episode.start for episode in self.episodes]

    @property
    def lengths(self) -> list[int]:
        """Each live episode's transitions."""
        return [episode.length for episode in self.episodes]

    @property
    def expert_step(self) -> list[int]:
        """Each live episode's expert signal step (``NO_STEP`` without one)."""
        return [episode.expert_step for episode in self.episodes]

    @property
    def expert_tokens(self) -> list[np.ndarray]:
        """Each live episode's expert hindsight words (zeros without a signal)."""
        return [episode.expert_tokens for episode in self.episodes]

    @property
    def contact_step(self) -> list[int]:
        """Each live episode's first wrong-object contact step (``NO_STEP`` without one)."""
        return [episode.contact_step for episode in self.episodes]

    @property
    def contact_object(self) -> list[int]:
        """The object each live episode first touched wrongly (``NO_OBJECT`` unknown)."""
        return [episode.contact_object for episode in self.episodes]

    @property
    def predicted_tokens(self) -> list[np.ndarray | None]:
        """Each live episode's HIPSS prediction, if any."""
        return [episode.predicted_tokens for episode in self.episodes]

    @property
    def episode_ids(self) -> list[int]:
        """Each live episode's id."""
        return [episode.episode_id for episode in self.episodes]

    def add(self, record: EpisodeRecord) -> int:
        """Store an episode (evicting the oldest as needed); returns its id."""
        n = record.length
        if n > self.capacity:
            raise ValueError(f"an episode of {n} transitions does not fit a replay of {self.capacity}")
        if self._cursor + n > self.capacity:
            self._cursor = 0
        start, stop = self._cursor, self._cursor + n
        self._evict(start, stop)
        self.state[start:stop] = record.states
        self.next_state[start:stop] = record.next_states
        self.action[start:stop] = record.actions
        self.reward[start:stop] = record.rewards
        self.terminated[start:stop] = record.terminated
        self.instruction[start:stop] = record.instruction_tokens
        self.success[start:stop] = record.success
        self.achieved[start:stop] = 0 if record.achieved_objects is None else record.achieved_objects
        step = record.hindsight_step
        words = (
            record.hindsight_tokens[step].copy()
            if step != NO_STEP
            else np.zeros(INSTRUCTION_LENGTH, np.int64)
        )
        self.episodes.append(
            ReplayEpisode(
                start=start,
                length=n,
                expert_step=step,
                expert_tokens=words,
                contact_step=record.wrong_contact_step,
                contact_object=record.wrong_contact_object,
                episode_id=self._next_id,
            )
        )
        self._next_id += 1
        self._cursor = stop
        self.transitions_added += n
        return self.episodes[-1].episode_id

    def _contents_key(self) -> tuple[int, int]:
        """Changes whenever an episode is added or evicted: what the per-episode caches are keyed on."""
        return (self._next_id, len(self.episodes))

    def _episode_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Episode starts, lengths and cumulative lengths as arrays, rebuilt only after the buffer changed
        (every update samples, episodes arrive once per cycle)."""
        key = self._contents_key()
        if self._index_key != key:
            lengths = np.asarray(self.lengths, dtype=np.int64)
            self._index = (np.asarray(self.starts, dtype=np.int64), lengths, np.cumsum(lengths))
            self._index_key = key
        return self._index

    def _achieving_episodes(self) -> np.ndarray:
        """bool per live episode (insertion order): whether it achieves its instruction at some step;
        rebuilt only after the buffer changed, as :meth:`_episode_index`."""
        key = self._contents_key()
        if self._achieving_key != key:
            starts, lengths, _ = self._episode_index()
            successes = np.concatenate([[0], np.cumsum(self.success, dtype=np.int64)])
            self._achieving = successes[starts + lengths] - successes[starts] > 0
            self._achieving_key = key
        return self._achieving

    def _evict(self, start: int, stop: int) -> None:
        """Drop the episodes whose frames overlap ``[start, stop)``, about to be overwritten."""
        self.episodes = [e for e in self.episodes if e.start + e.length <= start or e.start >= stop]

    def set_predictions(self, positions: list[int], tokens: Sequence[np.ndarray | None]) -> None:
        """Attach HIPSS predictions to the live episodes at ``positions`` (``None`` clears one)."""
        for position, words in zip(positions, tokens, strict=True):
            predicted = None if words is None else np.asarray(words, dtype=np.int64)
            self.episodes[position].predicted_tokens = predicted

    def hindsight_sources(
        self, use_expert: bool, use_predictions: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, steps, tokens) of the live episodes that have a hindsight instruction; the expert's
        words take precedence over a prediction for the same episode."""
        positions, steps, tokens = [], [], []
        for i, episode in enumerate(self.episodes):
            if use_expert and episode.expert_step != NO_STEP:
                positions.append(i)
                steps.append(episode.expert_step)
                tokens.append(episode.expert_tokens)
            elif use_predictions and episode.predicted_tokens is not None:
                positions.append(i)
                steps.append(episode.contact_step)
                tokens.append(episode.predicted_tokens)
        if not positions:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, INSTRUCTION_LENGTH), np.int64)
        return np.array(positions), np.array(steps, dtype=np.int64), np.stack(tokens)

    def relabel_rows(
        self, sources: tuple[np.ndarray, np.ndarray, np.ndarray], relabel: RelabelConfig, seed: int
    ) -> RelabelRows:
        """The relabelled transitions of ``sources`` (:meth:`hindsight_sources`) under ``relabel``, the
        same steps the dataset relabeller chooses (docs/relabelling.md)."""
        positions, signal_steps, tokens = sources
        rows: list[tuple[int, int, int, int, int]] = []
        for source, (position, signal) in enumerate(zip(positions, signal_steps, strict=True)):
            episode = self.episodes[position]
            rng = episode_rng(seed, episode.episode_id, STEPS_STREAM)
            chosen = select_steps(relabel.strategy, int(signal), episode.length, relabel.k, rng)
            # the expert's step and the first wrong contact are the same step, so both name its object
            named = episode.contact_object if signal == episode.contact_step else NO_OBJECT
            rows.extend((int(position), int(step), int(signal), named, source) for step in chosen)
        table = np.array(rows, dtype=np.int64).reshape(-1, 5)
        return RelabelRows(
            positions=table[:, 0],
            steps=table[:, 1],
            signal_steps=table[:, 2],
            objects=table[:, 3],
            tokens=tokens[table[:, 4]] if len(table) else np.zeros((0, self.instruction.shape[1]), np.int64),
            sources=len(positions),
        )

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        hindsight: HindsightSampling | None = None,
        rows: RelabelRows | None = None,
        n_step: int = 1,
        gamma: float = 0.98,
        clone_achieving: bool = False,
    ) -> Batch:
        """A batch of copies: uniform transitions, plus relabelled ones drawn with replacement from
        ``rows`` (:meth:`relabel_rows`), as many as :meth:`HindsightSampling.slots` says: with the
        ``fixed`` share (the default, the authors' trainer) always ``hindsight.ratio`` of the batch, so
        a few relabelled transitions are drawn many times each; with ``capped`` never more slots than
        there are rows.

        ``n_step`` > 1 gives m-step returns (m = ``n_step``, fewer at the episode's end or a true
        termination): ``reward`` sums the m rewards discounted by ``gamma``, ``next_state`` is the state m
        steps on and ``discount`` is gamma^m. Relabelled copies sum the relabelled rewards of their steps.

        ``clone_achieving`` marks the transitions behaviour cloning imitates (``Batch.cloned``): those of
        episodes that achieve their instruction at some step, and every relabelled copy (its
        instruction is what its episode achieved)."""
        if not self.episodes:
            raise ValueError("the replay buffer is empty")
        relabelled = 0
        if hindsight is not None and rows is not None and len(rows):
            relabelled = hindsight.slots(batch_size, len(rows))
        starts, lengths, cumulative = self._episode_index()
        picks = rng.integers(0, cumulative[-1], size=batch_size - relabelled)
        episode = np.searchsorted(cumulative, picks, side="right")
        index = starts[episode] + picks - (cumulative[episode] - lengths[episode])
        cloned = self._achieving_episodes()[episode].astype(np.float32) if clone_achieving else None
        state = self.state[index]
        action = self.action[index]
        instruction = self.instruction[index]
        ends = starts[episode] + lengths[episode]
        reward, last, terminated, discount = self._returns(
            index, ends, n_step, gamma, lambda frames: (self.reward[frames], self.terminated[frames] > 0)
        )
        if relabelled:
            chosen = rng.integers(0, len(rows), size=relabelled)
            at, signal = rows.steps[chosen], rows.signal_steps[chosen]
            named = rows.objects[chosen]
            first = starts[rows.positions[chosen]]
            frames = first + at

            def relabelled_outcome(frames_k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                holds = None
                if hindsight.relabel.reward_rule == "held":
                    holds = goal_holds(self.achieved[frames_k], named)
                outcome = relabel_outcome(
                    frames_k - first, signal, hindsight.relabel, hindsight.terminate_on_success, holds
                )
                return outcome.rewards, outcome.terminated

            ends_r = first + lengths[rows.positions[chosen]]
            reward_r, last_r, terminated_r, discount_r = self._returns(
                frames, ends_r, n_step, gamma, relabelled_outcome
            )
            state = np.concatenate([state, self.state[frames]])
            action = np.concatenate([action, self.action[frames]])
            instruction = np.concatenate([instruction, rows.tokens[chosen]])
            reward = np.concatenate([reward, reward_r])
            last = np.concatenate([last, last_r])
            terminated = np.concatenate([terminated, terminated_r])
            discount = np.concatenate([discount, discount_r])
            if cloned is not None:
                cloned = np.concatenate([cloned, np.ones(relabelled, dtype=np.float32)])
        return Batch.from_numpy(
            state,
            instruction,
            action,
            reward,
            self.next_state[last],
            terminated.astype(np.float32),
            None if n_step == 1 else discount,
            cloned,
        )

    def _returns(
        self,
        first: np.ndarray,
        ends: np.ndarray,
        n_step: int,
        gamma: float,
        outcome: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Up-to-``n_step`` returns from the frames ``first`` (each episode ending before ``ends``):
        the discounted reward sums, the last frame used, whether it was a true termination, and
        gamma^m. ``outcome(frames)`` gives the rewards and terminations at those frames."""
        total = np.zeros(len(first), dtype=np.float32)
        scale = np.ones(len(first), dtype=np.float32)
        last, done = first.copy(), np.zeros(len(first), dtype=bool)
        alive = np.ones(len(first), dtype=bool)
        for k in range(n_step):
            frames = np.minimum(first + k, ends - 1)
            valid = alive & (first + k < ends)
            rewards, terminations = outcome(frames)
            total += np.where(valid, scale * rewards, 0.0).astype(np.float32)
            last = np.where(valid, frames, last)
            done = np.where(valid, terminations, done)
            scale = np.where(valid, scale * np.float32(gamma), scale)
            alive = valid & ~terminations
        return total, last, done, scale


ARRAYS = ("state", "next_state", "action", "reward", "terminated", "instruction", "success", "achieved")
OPTIONAL_ARRAYS = ("achieved",)  # absent from buffers saved before it existed (left zero: not recorded)


def save_replay(replay: EpisodeReplay, directory: Path) -> None:
    """Write the buffer's used region as ``.npy`` arrays (no pickles) and its episode index as JSON."""
    directory.mkdir(parents=True)
    used = max((s + n for s, n in zip(replay.starts, replay.lengths, strict=True)), default=0)
    for name in ARRAYS:
        np.save(directory / f"{name}.npy", getattr(replay, name)[:used], allow_pickle=False)
    index = {
        "capacity": replay.capacity,
        "cursor": replay._cursor,
        "next_id": replay._next_id,
        "transitions_added": replay.transitions_added,
        "starts": replay.starts,
        "lengths": replay.lengths,
        "expert_step": replay.expert_step,
        "expert_tokens": [t.tolist() for t in replay.expert_tokens],
        "contact_step": replay.contact_step,
        "contact_object": replay.contact_object,
        "predicted_tokens": [None if t is None else t.tolist() for t in replay.predicted_tokens],
        "episode_ids": replay.episode_ids,
    }
    (directory / "episodes.json").write_text(json.dumps(index), encoding="utf-8")


def load_replay(directory: Path) -> EpisodeReplay:
    """Inverse of :func:`save_replay`."""
    index = json.loads((directory / "episodes.json").read_text(encoding="utf-8"))
    arrays = {
        name: np.load(directory / f"{name}.npy", allow_pickle=False)
        for name in ARRAYS
        if name not in OPTIONAL_ARRAYS or (directory / f"{name}.npy").is_file()
    }
    replay = EpisodeReplay(
        index["capacity"], arrays["state"].shape[1], arrays["action"].shape[1], arrays["instruction"].shape[1]
    )
    for name, values in arrays.items():
        getattr(replay, name)[: len(values)] = values
    replay._cursor, replay._next_id = index["cursor"], index["next_id"]
    replay.transitions_added = index["transitions_added"]
    objects = index.get("contact_object", [NO_OBJECT] * len(index["starts"]))  # absent before it existed
    columns = zip(
        index["starts"],
        index["lengths"],
        index["expert_step"],
        index["expert_tokens"],
        index["contact_step"],
        objects,
        index["predicted_tokens"],
        index["episode_ids"],
        strict=True,
    )
    replay.episodes = [
        ReplayEpisode(
            start=start,
            length=length,
            expert_step=expert_step,
            expert_tokens=np.array(expert_words, dtype=np.int64),
            contact_step=contact_step,
            contact_object=contact_object,
            episode_id=episode_id,
            predicted_tokens=None if predicted is None else np.array(predicted, dtype=np.int64),
        )
        for start, length, expert_step, expert_words, contact_step, contact_object, predicted, episode_id in (
            columns
        )
    ]
    return replay
