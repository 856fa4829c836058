"""Synthetic instructions: the sentence template, the vocabulary and token encoding (docs/environment.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from lanro.env.modes import Mode
from lanro.env.objects import ObjectSpec, Shape, catalogue

PAD = "<pad>"
PAD_TOKEN = 0
INSTRUCTION_LENGTH = 4
REACH_VERBS: tuple[str, ...] = ("touch", "reach", "contact")
SHAPE_SYNONYMS: dict[str, tuple[str, ...]] = {
    "square": ("square", "box", "block"),
    "rectangle": ("rectangle", "oblong", "brick"),
    "cylinder": ("cylinder", "barrel", "tophat"),
}


@dataclass(frozen=True)
class Language:
    """Sentences, vocabulary and encoding for one mode.

    Sentences follow ``"<verb> the <colour> <shape>"``. The vocabulary is ``<pad>`` (token 0) followed by
    the sorted set of every word the mode can produce.
    """

    mode: Mode
    verbs: tuple[str, ...] = REACH_VERBS
    synonyms: bool = False
    vocabulary: tuple[str, ...] = field(init=False)
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        words = {"the"} | set(self.verbs)
        for spec in catalogue(self.mode):
            words.add(spec.colour.name)
            words.update(self.shape_words(spec.shape))
        vocabulary = (PAD, *sorted(words))
        object.__setattr__(self, "vocabulary", vocabulary)
        object.__setattr__(self, "_index", {w: i for i, w in enumerate(vocabulary)})

    @property
    def size(self) -> int:
        """Number of tokens, padding included."""
        return len(self.vocabulary)

    def shape_words(self, shape: Shape) -> tuple[str, ...]:
        """The words that may name ``shape``: its own word, plus its synonyms when enabled."""
        return SHAPE_SYNONYMS[shape.word] if self.synonyms else (shape.word,)

    def sentences(self, spec: ObjectSpec) -> tuple[str, ...]:
        """Every sentence that names ``spec``: one per verb (and per shape synonym when enabled)."""
        return tuple(
            f"{verb} the {spec.colour.name} {word}"
            for verb in self.verbs
            for word in self.shape_words(spec.shape)
        )

    def all_sentences(self) -> tuple[str, ...]:
        """Every distinct instruction of the mode (9 / 27 / 27 / 81 without synonyms)."""
        return tuple(s for spec in catalogue(self.mode) for s in self.sentences(spec))

    def encode(self, sentence: str) -> np.ndarray:
        """Turn a sentence into int64 tokens of length 4; raise ValueError on an unknown word or length."""
        words = sentence.split()
        if len(words) > INSTRUCTION_LENGTH:
            raise ValueError(f"instruction {sentence!r} has more than {INSTRUCTION_LENGTH} words")
        unknown = [w for w in words if w not in self._index]
        if unknown:
            raise ValueError(f"words {unknown} of {sentence!r} are not in the {self.mode.value} vocabulary")
        tokens = np.full(INSTRUCTION_LENGTH, PAD_TOKEN, dtype=np.int64)
        tokens[: len(words)] = [self._index[w] for w in words]
        return tokens

    def decode(self, tokens: Sequence[int] | np.ndarray) -> str:
        """Turn tokens back into a sentence, dropping padding; raise ValueError on an out-of-range token."""
        words = []
        for token in np.asarray(tokens).tolist():
            if not 0 <= token < self.size:
                raise ValueError(f"token {token} is outside the vocabulary (0..{self.size - 1})")
            if token != PAD_TOKEN:
                words.append(self.vocabulary[token])
        return " ".join(words)

    def parse_object(self, sentence: str) -> tuple[str, str]:
        """Return the (colour name, canonical shape word) that ``sentence`` refers to."""
        words = sentence.split()
        if len(words) != INSTRUCTION_LENGTH:
            raise ValueError(f"instruction {sentence!r} is not of the form '<verb> the <colour> <shape>'")
        canonical = {syn: word for word, syns in SHAPE_SYNONYMS.items() for syn in syns}
        return words[2], canonical.get(words[3], words[3])
