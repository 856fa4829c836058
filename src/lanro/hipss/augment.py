"""Symmetries of LANRO observations that leave the achieved instruction's meaning unchanged, used to
augment HIPSS training batches.

- The order of the object blocks in the observation carries no meaning: permuting them keeps the label.
- Colours are visual only (shape, not colour, sets an object's size and mass): renaming the colours by a
  permutation, in every object's colour one-hot and in the label's colour word alike, gives another
  episode the environment could have produced.
Shapes are not permuted: they change the geometry the states show.
"""

from __future__ import annotations

import numpy as np

from lanro.env.language import Language
from lanro.env.layout import OBJECT_DYNAMIC_SIZE, ObservationLayout
from lanro.hipss.grammar import COLOUR


class SymmetryAugmenter:
    """Applies a random object order and colour renaming per sequence of a batch."""

    def __init__(self, layout: ObservationLayout, language: Language) -> None:
        self.layout = layout
        self.offsets = np.array([layout.object_offset(i) for i in range(layout.num_objects)])
        self.colours = len(layout.colour_names)
        self.colour_tokens = np.array([language.vocabulary.index(c) for c in layout.colour_names])
        self.token_colour = {int(t): i for i, t in enumerate(self.colour_tokens)}

    def __call__(
        self, states: np.ndarray, targets: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Augmented copies of (B, T, D) states and (B, 4) target tokens."""
        batch, size = states.shape[0], states.shape[2]
        index = np.tile(np.arange(size), (batch, 1))
        targets = targets.copy()
        block = self.layout.object_size
        for row in range(batch):
            order = rng.permutation(len(self.offsets))
            renaming = rng.permutation(self.colours)  # colour c is renamed renaming[c]
            for slot, source in enumerate(order):
                to, frm = self.offsets[slot], self.offsets[source]
                index[row, to : to + block] = np.arange(frm, frm + block)
                colour_at = to + OBJECT_DYNAMIC_SIZE
                index[row, colour_at + renaming] = frm + OBJECT_DYNAMIC_SIZE + np.arange(self.colours)
            colour = self.token_colour.get(int(targets[row, COLOUR]))
            if colour is not None:
                targets[row, COLOUR] = self.colour_tokens[renaming[colour]]
        return np.take_along_axis(states, index[:, None, :], axis=2), targets
