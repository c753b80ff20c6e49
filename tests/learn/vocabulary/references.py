"""Independent references and instances for the vocabulary tests."""

from __future__ import annotations

import itertools
import math
import random
from collections import Counter

import pytest

from torchballet.learn.vocabulary import Vocabulary, description_length, is_valid_vocabulary

# ---------------------------------------------------------------- independent references


def dl_reference(vocabulary: set[str], parses: list[list[str]]) -> float:
    """DL with an explicit vocabulary (unused words still cost their length)."""
    counts = Counter(w for p in parses for w in p)
    m = sum(counts.values())
    code = -sum(c * math.log2(c / m) for c in counts.values())
    return sum(len(w) for w in vocabulary) + code


def substring_free(words: set[str]) -> bool:
    return not any(a != b and a in b for a in words for b in words)


def all_parses(s: str, words: set[str]) -> list[list[str]]:
    if not s:
        return [[]]
    out = []
    for w in words:
        if s.startswith(w):
            out += [[w, *rest] for rest in all_parses(s[len(w) :], words)]
    return out


def brute_vocabularies(sentences: list[str]) -> float:
    """Every substring-free set of substrings, every parse of every sentence."""
    subs = sorted(
        {s[i:j] for s in sentences for i in range(len(s)) for j in range(i + 1, len(s) + 1)}
    )
    best = math.inf
    for r in range(1, len(subs) + 1):
        for vocab in itertools.combinations(subs, r):
            v = set(vocab)
            if not substring_free(v):
                continue
            per_sentence = [all_parses(s, v) for s in sentences]
            if any(not p for p in per_sentence):
                continue
            for combo in itertools.product(*per_sentence):
                best = min(best, dl_reference(v, list(combo)))
    return best


def brute_segmentations(sentences: list[str]) -> float:
    """Every segmentation of every sentence whose set of words is substring-free."""
    best = [math.inf]
    parse: list[list[str]] = [[] for _ in sentences]

    def rec(i: int, pos: int, used: Counter[str]) -> None:
        if i == len(sentences):
            best[0] = min(best[0], dl_reference(set(used), parse))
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


def random_instance(rng: random.Random, max_len: int = 7, max_sent: int = 4) -> list[str]:
    alpha = "abc"[: rng.randint(2, 3)]
    return [
        "".join(rng.choice(alpha) for _ in range(rng.randint(1, max_len)))
        for _ in range(rng.randint(1, max_sent))
    ]


def check_result(voc: Vocabulary, sentences: list[str]) -> None:
    assert len(voc.parses) == len(sentences)
    for p, s in zip(voc.parses, sentences):
        assert "".join(p) == s
    assert set(voc.words) == {w for p in voc.parses for w in p}
    assert len(set(voc.words)) == len(voc.words)
    assert is_valid_vocabulary(voc.words, sentences)
    assert voc.description_length == pytest.approx(
        dl_reference(set(voc.words), voc.parses), abs=1e-9
    )


def grammar_instance(rng: random.Random, n_sent: int, n_alpha: int) -> list[str]:
    alpha = "abcdefghijklmnop"[:n_alpha]
    words = ["".join(rng.choice(alpha) for _ in range(rng.randint(2, 4))) for _ in range(4)]
    return ["".join(rng.choice(words) for _ in range(rng.randint(2, 5))) for _ in range(n_sent)]


# The sentences that ``symbolize`` (FCM seeded 0) makes from both arms of
# ``synthetic_ballet(4, fps=25.0, seed=1000)``: 8 sentences, 436 letters, 21 symbols.
# Kept literal: symbolising takes tens of seconds, far too slow for a unit test.
BALLET_4 = [
    "abcdefedcbgbcdefhijklmagabcdefnopqrstjklmagabcdehijulmag",
    "gbcdedcbabcdefhijklmagbcdefnopqrstjklmagbcdfhijulmbg",
    "gabcdehijujitsqrqstijkjtsqrstjkjihenopqrqstjkjtsqrqponfnopqr",
    "gabcdehijujtsqstijujitsqrstjujihenopqpstijujitsrqponenopr",
    "gabcdefhijkjlmagbcdedcbagabcdehijulmabcdehijklmagabcdef",
    "abcdehijulmabcdefedcbabcdehijklmabcdefhijujlmgbcdef",
    "gbcdenopqponfnopqrqponfhijulmabcdefedcbgbcdfhijklma",
    "gbcdfnopqrqponenopqrqponfhijulmagbcdedcbabcdefhijklmag",
]


def one_letter_dl(sentences: list[str]) -> float:
    return description_length([list(s) for s in sentences])


def markov_sentences(rng: random.Random, n_sent: int, length: int, n_alpha: int) -> list[str]:
    """Paths on a random sparse symbol graph (like pose sequences): long repeats, many contexts."""
    alpha = "abcdefghijklmnopqrstuvwxyz"[:n_alpha]
    succ = {a: rng.sample([b for b in alpha if b != a], 3) for a in alpha}
    out = []
    for _ in range(n_sent):
        c = rng.choice(alpha)
        s = c
        while len(s) < length:
            c = rng.choice(succ[c])
            s += c
        out.append(s)
    return out
