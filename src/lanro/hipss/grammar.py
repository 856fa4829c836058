"""Which words may stand in each slot of an instruction, for decoding that can only emit valid ones."""

from __future__ import annotations

import numpy as np

from lanro.env.language import INSTRUCTION_LENGTH, Language
from lanro.env.objects import catalogue

VERB, ARTICLE, COLOUR, SHAPE = range(INSTRUCTION_LENGTH)  # the slots of "<verb> the <colour> <shape>"


def slot_mask(language: Language) -> np.ndarray:
    """(4, |V|) bool: ``mask[slot, token]`` is whether ``token`` may appear in ``slot``.

    Every colour and shape of the mode is combined with every other (the catalogue is a full product),
    so a sentence built slot by slot from this mask is always an instruction of the mode.
    """
    slots: list[set[str]] = [set(language.verbs), {"the"}, set(), set()]
    for spec in catalogue(language.mode):
        slots[COLOUR].add(spec.colour.name)
        slots[SHAPE].update(language.shape_words(spec.shape))
    mask = np.zeros((INSTRUCTION_LENGTH, language.size), dtype=bool)
    for slot, words in enumerate(slots):
        mask[slot, [language.vocabulary.index(w) for w in words]] = True
    return mask


def names_own_goal(language: Language, predicted: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(N,) bool: whether each predicted instruction names the same object (colour and shape, any verb
    or synonym) as the episode's own instruction. Such a prediction is no hindsight instruction: the
    episode did not reach its goal, so relabelling it would give the goal reward 0 where the
    environment gave -1 (docs/relabelling.md)."""
    return np.array(
        [
            language.parse_object(language.decode(a)) == language.parse_object(language.decode(b))
            for a, b in zip(predicted, goals, strict=True)
        ],
        dtype=bool,
    )
