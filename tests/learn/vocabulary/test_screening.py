from __future__ import annotations

import random

from tests.learn.vocabulary.references import (
    check_result,
    grammar_instance,
    markov_sentences,
    one_letter_dl,
    random_instance,
    substring_free,
)
from torchballet.learn.vocabulary import (
    description_length,
    is_valid_vocabulary,
    mdl_vocabulary,
    parse_sentence,
)
from torchballet.learn.vocabulary.bounds import SubstringIndex
from torchballet.learn.vocabulary.screening import (
    DIVE_MAX,
    dive_budget,
    repair,
    screen,
    segment_and_repair,
)


def test_repair_makes_any_segmentation_valid(seed):
    rng = random.Random(7000 + seed)
    for _ in range(100):
        sents = random_instance(rng, max_len=12, max_sent=4)
        parses = []
        for s in sents:
            cuts = (
                sorted(rng.sample(range(1, len(s)), rng.randint(0, len(s) - 1)))
                if len(s) > 1
                else []
            )
            bounds = [0, *cuts, len(s)]
            parses.append([s[a:b] for a, b in zip(bounds, bounds[1:])])
        fixed = repair(parses)
        words = {w for p in fixed for w in p}
        assert substring_free(words)
        assert ["".join(p) for p in fixed] == sents
        assert [parse_sentence(s, sorted(words)) for s in sents] == fixed


def test_segment_and_repair_is_valid_and_screened(seed):
    rng = random.Random(8000 + seed)
    for _ in range(5):
        sents = markov_sentences(rng, 6, 30, 8)
        index = SubstringIndex.build(sents)
        parses = segment_and_repair(sents, index, screen(sents, index.occ).cap)
        words = {w for p in parses for w in p}
        assert is_valid_vocabulary(sorted(words), sents)
        assert all(len(w) == 1 or index.occ[w] >= 2 for w in words)
        assert description_length(parses) <= one_letter_dl(sents) + 1e-9


def test_screen_keeps_repeats_and_needed_words():
    # "xyz" occurs once and nothing repeated of length >= 2 covers it: needed.
    sents = ["abab", "xyzab"]
    index = SubstringIndex.build(sents)
    sc = screen(sents, index.occ)
    assert {"ab", "a", "b"} <= sc.allowed
    assert "xyz" in sc.allowed and "xyza" in sc.allowed
    # Once, and every symbol of them is covered by the repeated "ab".
    assert not {"abab", "aba", "ba"} & sc.allowed
    # Longest repeated piece from each position ("ba" occurs once).
    assert sc.cap == [[2, 1, 2, 1], [1, 1, 1, 2, 1]] and sc.cap_max == 2


def test_dive_budget():
    assert dive_budget(50, None) == DIVE_MAX
    assert dive_budget(50, 20) == 20
    assert dive_budget(50, 7) is None  # 7 nodes < 3 * 50 // 10: too shallow to dive
    assert dive_budget(1000, None) is None  # budget 80 < 3 * 1000 // 10


def test_screened_never_worse_than_its_segment_and_repair_start(seed):
    rng = random.Random(4000 + seed)
    for _ in range(4):
        sents = grammar_instance(rng, 6, 8)
        index = SubstringIndex.build(sents)
        start = segment_and_repair(sents, index, screen(sents, index.occ).cap)
        screened = mdl_vocabulary(sents, screening=True)
        check_result(screened, sents)
        assert screened.description_length <= description_length(start) + 1e-9
        assert screened.description_length <= one_letter_dl(sents) + 1e-9
