"""The description length of a vocabulary and its parses (Sec. 3.2).

A vocabulary ``V`` with a parse of every sentence costs

    DL = b sum_{w in V} |w|  -  sum_i c_i log2(c_i / M),

the lengths of the distinct words plus the ideal code length of the parses
(``c_i`` uses of word ``i``, ``M = sum_i c_i``); a lexicon letter costs ``b = 1``
in the paper's count, or ``b = log2(alphabet size)`` bits, the code's own unit.
Valid vocabularies are *substring-free* (no word is a substring of another
word) and parse every sentence; a substring-free vocabulary parses a sentence in at most one way
(see :mod:`torchballet.learn.vocabulary.search`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

from torchballet.errors import ConfigError, ValueRangeError

__all__ = ["description_length", "is_valid_vocabulary", "letter_bits_of", "parse_sentence"]

EPS = 1e-9  # tolerance of the description-length comparisons of the search


def xlog2x(c: float) -> float:
    """``c log2 c`` with ``0 log2 0 = 0``."""
    return c * math.log2(c) if c > 0 else 0.0


def description_length(parses: Sequence[Sequence[str]], letter_bits: float = 1.0) -> float:
    """Description length of parses with the vocabulary of their distinct words.

    Args:
        parses: one sequence of words per sentence.
        letter_bits: price of one lexicon letter: 1 in the paper's count, or
            ``log2(alphabet size)``, the bits that spell a letter, which puts the
            lexicon in the code's own unit (:func:`letter_bits_of`).

    Returns:
        ``letter_bits * sum_{distinct w} |w| - sum_i c_i log2(c_i / M)``.

    Example:
        >>> description_length([["ab", "ab"], ["ab"]])
        2.0
        >>> description_length([["ab", "ab"], ["ab"]], letter_bits=2.0)
        4.0
    """
    counts = Counter(w for p in parses for w in p)
    total = sum(counts.values())
    lexicon = letter_bits * sum(len(w) for w in counts)
    code = xlog2x(total) - sum(xlog2x(c) for c in counts.values())
    return float(lexicon + code)


def letter_bits_of(sentences: Sequence[str]) -> float:
    """``log2`` of the number of distinct letters (at least 1): a letter's price in bits.

    Example:
        >>> letter_bits_of(["abca", "dd"])
        2.0
    """
    return max(1.0, math.log2(max(1, len(set("".join(sentences))))))


def substring_free(words: Sequence[str]) -> bool:
    """Whether no word of ``words`` is a substring of another."""
    ws = sorted(set(words), key=len)
    for i, a in enumerate(ws):
        for b in ws[i + 1 :]:
            if a in b:
                return False
    return True


def parse_sentence(sentence: str, words: Sequence[str]) -> list[str] | None:
    """The parse of ``sentence`` into ``words`` if it exists (unique when substring-free).

    Args:
        sentence: the text to parse.
        words: a substring-free vocabulary.

    Returns:
        The list of words, or ``None`` if the sentence cannot be parsed.

    Example:
        >>> parse_sentence("xabc", ["abc", "x"])
        ['x', 'abc']
    """
    by_first: dict[str, list[str]] = {}
    for w in set(words):
        if w:
            by_first.setdefault(w[0], []).append(w)
    out: list[str] = []
    pos = 0
    while pos < len(sentence):
        hit = None
        for w in by_first.get(sentence[pos], ()):
            if sentence.startswith(w, pos):
                hit = w
                break
        if hit is None:
            return None
        out.append(hit)
        pos += len(hit)
    return out


def is_valid_vocabulary(words: Sequence[str], sentences: Sequence[str]) -> bool:
    """Whether ``words`` is substring-free, has no empty word, and parses every sentence.

    Args:
        words: the candidate vocabulary.
        sentences: the sentences.

    Returns:
        ``True`` when the vocabulary is valid for the sentences.
    """
    if any(not isinstance(w, str) or not w for w in words):
        return False
    if not substring_free(words):
        return False
    return all(parse_sentence(s, words) is not None for s in sentences)


def check_sentences(sentences: object) -> list[str]:
    """Check that ``sentences`` is a non-empty list or tuple of non-empty str.

    Raises:
        ConfigError: not a non-empty list of str.
        ValueRangeError: a sentence is empty.
    """
    if isinstance(sentences, str) or not isinstance(sentences, (list, tuple)):
        raise ConfigError(f"sentences must be a list of str, got {type(sentences).__name__}")
    if len(sentences) == 0:
        raise ConfigError("sentences is empty: need at least one non-empty sentence")
    for i, s in enumerate(sentences):
        if not isinstance(s, str):
            raise ConfigError(f"sentences[{i}] must be a str, got {type(s).__name__}")
        if not s:
            raise ValueRangeError(f"sentences[{i}] is empty: every sentence needs >= 1 symbol")
    return list(sentences)
