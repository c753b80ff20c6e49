from __future__ import annotations

import math

import pytest

from torchballet.errors import ConfigError, ValueRangeError
from torchballet.learn.vocabulary import description_length, is_valid_vocabulary, parse_sentence
from torchballet.learn.vocabulary.description_length import check_sentences, substring_free


def test_description_length_formula():
    # 2 distinct words of length 2 and 1; counts 3 and 1, M = 4.
    parses = [["ab", "ab", "c"], ["ab"]]
    want = 3 - (3 * math.log2(3 / 4) + 1 * math.log2(1 / 4))
    assert description_length(parses) == pytest.approx(want, abs=1e-12)
    assert description_length([["abc"]]) == 3.0


def test_is_valid_vocabulary():
    assert is_valid_vocabulary(["ab", "c"], ["abcab", "c"])
    assert not is_valid_vocabulary(["ab", "abc"], ["abc"])  # substring
    assert not is_valid_vocabulary(["ab"], ["abc"])  # does not parse
    assert not is_valid_vocabulary(["ab", ""], ["ab"])  # empty word


def test_parse_sentence_unique_and_missing():
    assert parse_sentence("abcab", ["ab", "c"]) == ["ab", "c", "ab"]
    assert parse_sentence("abd", ["ab", "c"]) is None


def test_substring_free():
    assert substring_free(["ab", "c", "ba"])
    assert not substring_free(["ab", "cabd"])
    assert substring_free([])


@pytest.mark.parametrize(
    ("bad", "err"),
    [([], ConfigError), ("abc", ConfigError), (["ab", ""], ValueRangeError), ([1], ConfigError)],
)
def test_check_sentences_exception(bad, err):
    with pytest.raises(err, match="sentences"):
        check_sentences(bad)
