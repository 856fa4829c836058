"""Where each quantity lives in the flat observation vector of a mode (docs/environment.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lanro.env.modes import Mode
from lanro.env.objects import mode_colours, mode_shapes
from lanro.env.robot import ROBOT_OBS_SIZE

OBJECT_DYNAMIC_SIZE = 12  # position, Euler orientation, linear velocity, angular velocity
# what the observation's numbers mean, recorded with every dataset and checkpoint: 1, the first
# release; 2, the end-effector roll taken in [0, 2 pi) instead of (-pi, pi] (docs/environment.md)
OBSERVATION_VERSION = 2


@dataclass(frozen=True)
class ObservationLayout:
    """Index arithmetic for the observation vector: 16 robot values, then one block per object.

    Each object block holds position (3), orientation Euler (3), linear velocity (3), angular
    velocity (3), the colour one-hot and the shape one-hot (absent when the mode has one shape).
    """

    mode: Mode
    num_objects: int

    @property
    def colour_names(self) -> tuple[str, ...]:
        """Colour names in one-hot order."""
        return tuple(c.name for c in mode_colours(self.mode))

    @property
    def shape_words(self) -> tuple[str, ...]:
        """Shape words in one-hot order (only ``"square"`` when the mode has one shape)."""
        return tuple(s.word for s in mode_shapes(self.mode))

    @property
    def shape_one_hot_size(self) -> int:
        """Length of the shape one-hot: 3 in the Shape modes, else 0."""
        return len(self.shape_words) if self.mode.varies_shape else 0

    @property
    def object_size(self) -> int:
        """Length of one object's block."""
        return OBJECT_DYNAMIC_SIZE + len(self.colour_names) + self.shape_one_hot_size

    @property
    def size(self) -> int:
        """Length of the whole observation vector (46 / 58 / 52 / 64 with two objects)."""
        return ROBOT_OBS_SIZE + self.num_objects * self.object_size

    def object_offset(self, index: int) -> int:
        """Index in the observation where object ``index``'s block starts."""
        if not 0 <= index < self.num_objects:
            raise IndexError(f"object index {index} out of range 0..{self.num_objects - 1}")
        return ROBOT_OBS_SIZE + index * self.object_size

    def ee_position(self, observation: np.ndarray) -> np.ndarray:
        """End-effector position (..., 3)."""
        return observation[..., 0:3]

    def object_position(self, observation: np.ndarray, index: int) -> np.ndarray:
        """Position (..., 3) of object ``index``."""
        start = self.object_offset(index)
        return observation[..., start : start + 3]

    def object_properties(self, observation: np.ndarray, index: int) -> tuple[str, str]:
        """(colour name, shape word) of object ``index`` read from its one-hots (a single observation)."""
        start = self.object_offset(index) + OBJECT_DYNAMIC_SIZE
        colours = observation[start : start + len(self.colour_names)]
        colour = self.colour_names[int(np.argmax(colours))]
        if self.shape_one_hot_size == 0:
            return colour, self.shape_words[0]
        shapes = observation[start + len(self.colour_names) : start + self.object_size - OBJECT_DYNAMIC_SIZE]
        return colour, self.shape_words[int(np.argmax(shapes))]

    def find_object(self, observation: np.ndarray, colour: str, shape: str) -> int:
        """Index of the object with this colour and shape, or raise ValueError when none matches."""
        for index in range(self.num_objects):
            if self.object_properties(observation, index) == (colour, shape):
                return index
        raise ValueError(f"no {colour} {shape} in this observation")
