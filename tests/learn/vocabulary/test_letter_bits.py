"""The lexicon priced in bits (``letter_bits``): exact search, screening, DL."""

from __future__ import annotations

import math
import random
from collections import Counter

import pytest

from torchballet.errors import ConfigError
from torchballet.learn.vocabulary import description_length, is_valid_vocabulary, mdl_vocabulary
from torchballet.learn.vocabulary.description_length import letter_bits_of


def _brute(sentences: list[str], b: float) -> float:
    """Least ``b * lexicon + code`` over every substring-free segmentation."""
    best = [math.inf]
    parse: list[list[str]] = [[] for _ in sentences]

    def rec(i: int, pos: int, used: Counter[str]) -> None:
        if i == len(sentences):
            best[0] = min(best[0], description_length(parse, b))
            return
        s = sentences[i]
        if pos == len(s):
            rec(i + 1, 0, used)
            return
        for j in range(pos + 1, len(s) + 1):
            w = s[pos:j]
            if w not in used and any(w in v or v in w for v in used):
                continue
            used[w] += 1
            parse[i].append(w)
            rec(i, j, used)
            parse[i].pop()
            used[w] -= 1
            if used[w] == 0:
                del used[w]

    rec(0, 0, Counter())
    return best[0]


@pytest.mark.parametrize("b", [0.5, 2.0, math.log2(3)])
def test_exact_search_with_letter_bits_matches_brute_force(seed: int, b: float) -> None:
    rng = random.Random(500 + seed)
    for _ in range(40):
        alphabet = "abc"[: rng.randint(2, 3)]
        sents = [
            "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 6)))
            for _ in range(rng.randint(1, 3))
        ]
        voc = mdl_vocabulary(sents, screening=False, letter_bits=b)
        assert voc.description_length == pytest.approx(_brute(sents, b), abs=1e-9), sents
        assert is_valid_vocabulary(voc.words, sents)


def test_letter_bits_prefers_repeated_words_over_memorised_sentences() -> None:
    # two moves, each repeated: a letter is cheap in the paper's count, so the
    # whole (distinct) sentences win; priced in bits, the repeated words win
    rng = random.Random(3)
    moves = ["abcde", "fghij", "klmno"]
    sents = ["".join(rng.choice(moves) for _ in range(6)) for _ in range(4)]
    b = letter_bits_of(sents)
    bits = mdl_vocabulary(sents, screening=False, letter_bits=b, time_limit=20.0)
    assert set(bits.words) == set(moves)


def test_screened_search_with_letter_bits_is_valid() -> None:
    sents = ["abcabcxyz", "xyzabc", "abcxyzxyz"]
    voc = mdl_vocabulary(sents, letter_bits=letter_bits_of(sents))
    assert is_valid_vocabulary(voc.words, sents)
    assert voc.description_length == pytest.approx(
        description_length(voc.parses, letter_bits_of(sents))
    )


def test_letter_bits_of_and_errors() -> None:
    assert letter_bits_of(["a"]) == 1.0
    assert letter_bits_of(["abcdefgh"]) == 3.0
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="letter_bits"):
            mdl_vocabulary(["ab"], letter_bits=bad)
