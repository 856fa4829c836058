"""Instruction template, vocabulary and token encoding (docs/environment.md)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lanro.env.language import INSTRUCTION_LENGTH, PAD, Language
from lanro.env.modes import Mode

UNIQUE_INSTRUCTIONS = {"default": 9, "color": 27, "shape": 27, "colorshape": 81}
VOCABULARY_SIZES = {"default": 9, "color": 15, "shape": 11, "colorshape": 17}


@pytest.mark.parametrize("mode", list(UNIQUE_INSTRUCTIONS))
def test_unique_instruction_counts_match_the_paper(mode):
    sentences = Language(Mode(mode)).all_sentences()
    assert len(set(sentences)) == len(sentences) == UNIQUE_INSTRUCTIONS[mode]
    assert all(len(s.split()) == INSTRUCTION_LENGTH and s.split()[1] == "the" for s in sentences)


@pytest.mark.parametrize("mode", list(VOCABULARY_SIZES))
def test_vocabulary_is_pad_then_sorted_words(mode):
    vocabulary = Language(Mode(mode)).vocabulary
    assert len(vocabulary) == VOCABULARY_SIZES[mode]
    assert vocabulary[0] == PAD
    assert list(vocabulary[1:]) == sorted(vocabulary[1:])


def test_colorshape_uses_the_papers_magenta():
    vocabulary = Language(Mode.COLORSHAPE).vocabulary
    assert "magenta" in vocabulary and "pink" not in vocabulary


def test_synonyms_are_off_by_default_and_add_shape_words():
    plain, rich = Language(Mode.SHAPE), Language(Mode.SHAPE, synonyms=True)
    assert "brick" not in plain.vocabulary
    assert {"box", "block", "oblong", "brick", "barrel", "tophat"} <= set(rich.vocabulary)
    assert len(rich.all_sentences()) == 3 * len(plain.all_sentences())
    assert rich.parse_object("touch the red brick") == ("red", "rectangle")


@pytest.mark.parametrize("mode", list(Mode))
def test_every_sentence_round_trips_through_tokens(mode):
    language = Language(mode, synonyms=True)
    for sentence in language.all_sentences():
        tokens = language.encode(sentence)
        assert tokens.dtype == np.int64 and tokens.shape == (INSTRUCTION_LENGTH,)
        assert tokens.min() >= 1 and tokens.max() < language.size
        assert language.decode(tokens) == sentence


@given(st.lists(st.integers(0, 16), min_size=4, max_size=4))
def test_decode_then_encode_is_identity_on_full_token_strings(tokens):
    language = Language(Mode.COLORSHAPE)
    if 0 in tokens:
        return
    assert language.encode(language.decode(tokens)).tolist() == tokens


def test_unknown_words_and_tokens_are_rejected_with_the_problem_named():
    language = Language(Mode.DEFAULT)
    with pytest.raises(ValueError, match="yellow"):
        language.encode("touch the yellow square")
    with pytest.raises(ValueError, match="outside the vocabulary"):
        language.decode([1, 2, 3, 99])
    with pytest.raises(ValueError, match="more than 4 words"):
        language.encode("touch the red square now")


def test_unknown_mode_lists_the_valid_ones():
    with pytest.raises(ValueError, match="default, color, shape, colorshape"):
        Mode.parse("colour")
