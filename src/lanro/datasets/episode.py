"""One recorded episode in memory: the arrays a dataset stores per frame, plus per-episode facts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NO_STEP = -1  # marks "never happened" in per-episode step fields


@dataclass
class EpisodeRecord:
    """Every transition of one episode, in step order (T frames).

    ``states[t]`` is the observation the action ``actions[t]`` was taken in and ``next_states[t]`` the
    true observation after it, so the last transition keeps its next state. Flags refer to the
    transition's outcome (after the action), as LeRobot's ``next.*`` features do.
    """

    seed: int
    instruction: str
    instruction_tokens: np.ndarray  # (4,) int64
    states: np.ndarray  # (T, D) float32
    next_states: np.ndarray  # (T, D) float32
    actions: np.ndarray  # (T, A) float32
    rewards: np.ndarray  # (T,) float32
    terminated: np.ndarray  # (T,) bool
    truncated: np.ndarray  # (T,) bool
    success: np.ndarray  # (T,) bool
    wrong_contact: np.ndarray  # (T,) bool
    hindsight: np.ndarray  # (T,) bool: the expert signal fired on this transition
    hindsight_tokens: np.ndarray  # (T, 4) int64, zeros where no signal
    hindsight_instruction: str = ""
    images: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (T, H, W, 3) uint8
    # Provenance: "original" for collected episodes; for relabelled ones the method, the parent
    # dataset's episode and, per frame, the step of that episode the transition was copied from.
    method: str = "original"
    source_episode: int = NO_STEP
    source_steps: np.ndarray | None = None  # (T,) int64
    # Per frame, from the environment's info (rollouts, and datasets that record them): the objects
    # whose instruction holds (bit i: object i touched while the scene is undisturbed) and the wrong
    # object touched (its index, -1 for none). The held reward rule of relabelling reads them.
    achieved_objects: np.ndarray | None = None  # (T,) uint8 bit mask
    wrong_objects: np.ndarray | None = None  # (T,) int8

    @property
    def length(self) -> int:
        """Number of transitions."""
        return len(self.actions)

    @property
    def is_success(self) -> bool:
        """Success at the final step (the paper's measure)."""
        return bool(self.success[-1])

    @property
    def hindsight_step(self) -> int:
        """Step of the expert signal, or ``NO_STEP``."""
        steps = np.flatnonzero(self.hindsight)
        return int(steps[0]) if len(steps) else NO_STEP

    @property
    def wrong_contact_object(self) -> int:
        """The object touched at :attr:`wrong_contact_step` (the one a hindsight instruction names), or
        ``NO_STEP`` when there was no wrong contact or the record does not carry the objects."""
        step = self.wrong_contact_step
        if step == NO_STEP or self.wrong_objects is None:
            return NO_STEP
        return int(self.wrong_objects[step])

    @property
    def wrong_contact_step(self) -> int:
        """First step with a wrong-object contact (with or without the expert signal), or ``NO_STEP``."""
        steps = np.flatnonzero(self.wrong_contact)
        return int(steps[0]) if len(steps) else NO_STEP
