"""How well predicted instructions match the true ones: exact match, per slot, and meaning.

The verb is drawn at random by the environment, so no model can predict it from states; "meaning
accuracy" (colour and shape both right, shape synonyms counted as the same shape) is what relabelling
needs.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from lanro.env.language import SHAPE_SYNONYMS, Language
from lanro.hipss.grammar import ARTICLE, COLOUR, SHAPE, VERB, slot_mask

# the held-out meaning accuracy a HIPSS model must reach before its labels are used, offline
# (lanro-relabel --gate) and online (lanro-train --hipss-gate): the paper's 0.7
MEANING_GATE = 0.7

CANONICAL_SHAPE = {synonym: word for word, synonyms in SHAPE_SYNONYMS.items() for synonym in synonyms}


def instruction_metrics(predicted: np.ndarray, truth: np.ndarray, language: Language) -> dict[str, float]:
    """Accuracies of (N, 4) predicted tokens against (N, 4) true tokens, each in [0, 1].

    ``valid`` is the fraction of predictions that are instructions of the mode.
    """
    predicted, truth = np.asarray(predicted), np.asarray(truth)
    if predicted.shape != truth.shape or predicted.ndim != 2:
        raise ValueError(f"predictions {predicted.shape} and targets {truth.shape} must both be (N, 4)")
    if len(truth) == 0:
        return {"count": 0}
    words = np.asarray(language.vocabulary, dtype=object)
    canonical = np.vectorize(lambda w: CANONICAL_SHAPE.get(w, w), otypes=[object])
    shape_right = canonical(words[predicted[:, SHAPE]]) == canonical(words[truth[:, SHAPE]])
    colour_right = predicted[:, COLOUR] == truth[:, COLOUR]
    mask = slot_mask(language)
    valid = mask[np.arange(mask.shape[0]), predicted].all(axis=1)
    return {
        "count": len(truth),
        "exact": float((predicted == truth).all(axis=1).mean()),
        "word": float((predicted == truth).mean()),
        "verb": float((predicted[:, VERB] == truth[:, VERB]).mean()),
        "article": float((predicted[:, ARTICLE] == truth[:, ARTICLE]).mean()),
        "colour": float(colour_right.mean()),
        "shape": float(shape_right.mean()),
        "meaning": float((colour_right & shape_right).mean()),
        "valid": float(valid.mean()),
    }


def confusion(predicted: np.ndarray, truth: np.ndarray, language: Language, slot: int) -> dict[str, dict]:
    """Counts ``{true word: {predicted word: n}}`` for one slot (shape words made canonical)."""
    table: dict[str, Counter] = {}
    for p, t in zip(np.asarray(predicted)[:, slot], np.asarray(truth)[:, slot], strict=True):
        true_word, predicted_word = language.vocabulary[int(t)], language.vocabulary[int(p)]
        if slot == SHAPE:
            true_word = CANONICAL_SHAPE.get(true_word, true_word)
            predicted_word = CANONICAL_SHAPE.get(predicted_word, predicted_word)
        table.setdefault(true_word, Counter())[predicted_word] += 1
    return {word: dict(sorted(counts.items())) for word, counts in sorted(table.items())}


def format_metrics(metrics: dict[str, float]) -> str:
    """One line: meaning, exact and per-slot accuracies."""
    if not metrics.get("count"):
        return "no episodes to measure"
    return (
        f"meaning {metrics['meaning']:.3f}, exact {metrics['exact']:.3f} "
        f"(verb {metrics['verb']:.3f}, colour {metrics['colour']:.3f}, shape {metrics['shape']:.3f}), "
        f"valid {metrics['valid']:.3f}, n={metrics['count']}"
    )
