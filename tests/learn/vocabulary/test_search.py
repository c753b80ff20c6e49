from __future__ import annotations

import random

import pytest

import torchballet.learn.vocabulary.search as search_module
from tests.learn.vocabulary.references import (
    BALLET_4,
    brute_segmentations,
    brute_vocabularies,
    check_result,
    grammar_instance,
    markov_sentences,
    one_letter_dl,
    random_instance,
    substring_free,
)
from torchballet.errors import ConfigError, TorchballetError, ValueRangeError
from torchballet.learn.vocabulary import (
    description_length,
    is_valid_vocabulary,
    mdl_vocabulary,
    parse_sentence,
)

# ---------------------------------------------------------------- smoke / cardinality


def test_smoke():
    voc = mdl_vocabulary(["abcabc", "abc", "xabc"], screening=False)
    assert voc.words == ["abc", "x"]
    assert voc.parses == [["abc", "abc"], ["abc"], ["x", "abc"]]
    check_result(voc, ["abcabc", "abc", "xabc"])
    assert voc.complete


# ---------------------------------------------------------------- exactness (feature)


def test_exact_matches_every_vocabulary_and_parse(seed):
    """The literal definition: all substring-free vocabularies x all parses (tiny instances)."""
    rng = random.Random(1000 + seed)
    done = 0
    while done < 40:
        sents = random_instance(rng, max_len=4, max_sent=3)
        n_subs = len(
            {s[i:j] for s in sents for i in range(len(s)) for j in range(i + 1, len(s) + 1)}
        )
        if n_subs > 13:
            continue
        voc = mdl_vocabulary(sents, screening=False)
        assert voc.description_length == pytest.approx(brute_vocabularies(sents), abs=1e-9), sents
        check_result(voc, sents)
        done += 1


def test_exact_matches_brute_force_over_segmentations(seed):
    """200 random instances per seed: alphabet 2-3, 1-4 sentences of length 1-7."""
    rng = random.Random(seed)
    for _ in range(200):
        sents = random_instance(rng)
        voc = mdl_vocabulary(sents, screening=False)
        assert voc.complete
        assert voc.description_length == pytest.approx(brute_segmentations(sents), abs=1e-9), sents
        check_result(voc, sents)


def test_screening_is_valid_and_never_better_than_optimum(seed):
    # Screening is a heuristic (it is not called safe): its result must be valid
    # and can only be worse than the optimum.
    rng = random.Random(500 + seed)
    for _ in range(80):
        sents = random_instance(rng)
        exact = mdl_vocabulary(sents, screening=False)
        screened = mdl_vocabulary(sents, screening=True)
        check_result(screened, sents)
        assert screened.description_length >= exact.description_length - 1e-9


def test_screening_finds_optimum_on_repeated_words():
    # Sentences built from repeated words: screening keeps the optimum.
    words = ["ab", "cde", "fg"]
    rng = random.Random(7)
    sents = ["".join(rng.choice(words) for _ in range(rng.randint(3, 6))) for _ in range(4)]
    exact = mdl_vocabulary(sents, screening=False)
    screened = mdl_vocabulary(sents, screening=True)
    assert screened.description_length == pytest.approx(exact.description_length, abs=1e-9)


def test_recovers_grammar_words():
    words = ["abc", "de", "fgh", "ib"]
    rng = random.Random(3)
    sents = ["".join(rng.choice(words) for _ in range(8)) for _ in range(6)]
    assert is_valid_vocabulary(words, sents)
    grammar = [parse_sentence(s, words) or [] for s in sents]
    for screening in (True, False):
        voc = mdl_vocabulary(sents, screening=screening)
        check_result(voc, sents)
        assert voc.description_length <= description_length(grammar) + 1e-9
    assert sorted(mdl_vocabulary(sents, screening=False).words) == sorted(words)


def test_limits_return_valid_incomplete_result():
    rng = random.Random(11)
    sents = ["".join(rng.choice("abcdef") for _ in range(30)) for _ in range(6)]
    voc = mdl_vocabulary(sents, screening=False, node_limit=5)
    assert not voc.complete
    check_result(voc, sents)


# ---------------------------------------------------------------- exceptions


@pytest.mark.parametrize(
    ("bad", "err"),
    [
        ([], ConfigError),
        ("abc", ConfigError),
        (["ab", ""], ValueRangeError),
        (["ab", 3], ConfigError),
        (None, ConfigError),
    ],
)
def test_exception(bad, err):
    with pytest.raises(err) as info:
        mdl_vocabulary(bad)
    assert isinstance(info.value, TorchballetError)
    assert str(info.value)


def test_exception_limits():
    with pytest.raises(ConfigError):
        mdl_vocabulary(["ab"], node_limit=0)
    with pytest.raises(ConfigError):
        mdl_vocabulary(["ab"], time_limit=0.0)


# ---------------------------------------------------------------- exactness of the pruning


@pytest.mark.parametrize("split_uses", [None, 1])
def test_exact_matches_brute_force_longer_sentences(seed, split_uses, monkeypatch):
    """Sentences of length up to 10 (alphabet 2-3, 1-2 sentences) against brute force.

    ``split_uses=1`` makes the exact search split on a word at almost every node.
    """
    if split_uses is not None:
        monkeypatch.setattr(search_module, "SPLIT_USES", split_uses)
    rng = random.Random(2000 + seed)
    for _ in range(40):
        sents = random_instance(rng, max_len=10, max_sent=2)
        voc = mdl_vocabulary(sents, screening=False)
        assert voc.complete
        assert voc.description_length == pytest.approx(brute_segmentations(sents), abs=1e-9), sents
        check_result(voc, sents)


def test_split_branching_agrees_with_plain_branching(seed, monkeypatch):
    """The binary word split (in V / never in V) is a partition: same optimum without it."""
    rng = random.Random(3000 + seed)
    for _ in range(6):
        sents = grammar_instance(rng, 4, 6)
        with_split = mdl_vocabulary(sents, screening=False)
        monkeypatch.setattr(search_module, "SPLIT_USES", 10**9)
        plain = mdl_vocabulary(sents, screening=False)
        monkeypatch.undo()
        assert with_split.complete and plain.complete
        assert with_split.description_length == pytest.approx(plain.description_length, abs=1e-9), (
            sents
        )
        check_result(with_split, sents)


# ---------------------------------------------------------------- screened heuristic at scale


def test_screened_ballet_sentences_beat_one_letter():
    voc = mdl_vocabulary(BALLET_4, screening=True)
    check_result(voc, BALLET_4)
    # 1898 bits for the one-letter vocabulary; the guided dive finds about 650.
    assert voc.description_length < 0.5 * one_letter_dl(BALLET_4)
    assert max(len(w) for w in voc.words) >= 4


def test_screened_is_deterministic():
    a = mdl_vocabulary(BALLET_4, screening=True)
    b = mdl_vocabulary(list(BALLET_4), screening=True)
    assert (a.words, a.parses, a.nodes, a.complete) == (b.words, b.parses, b.nodes, b.complete)


@pytest.mark.parametrize("n_sent", [4, 24])
def test_screened_valid_and_never_worse_than_one_letter_on_graph_paths(seed, n_sent):
    # 24 sentences x 50 letters is past the dive's size limit (segment and repair
    # only); 4 x 50 runs the guided dive and the branch and bound.  Random paths
    # have few long repeats, so the one-letter vocabulary may well be the best.
    rng = random.Random(6000 + seed)
    sents = markov_sentences(rng, n_sent, 50, 12)
    voc = mdl_vocabulary(sents, screening=True)
    check_result(voc, sents)
    assert voc.description_length <= one_letter_dl(sents) + 1e-9


def test_screened_respects_node_limit():
    voc = mdl_vocabulary(BALLET_4, screening=True, node_limit=5)
    check_result(voc, BALLET_4)
    assert voc.nodes <= 6
    assert not voc.complete


def test_exact_mode_incumbent_is_the_sentences_when_nothing_better_is_found():
    # Long distinct sentences: with 5 nodes the exact search cannot prove anything,
    # but the whole-sentence vocabulary (valid, no sentence contains another) is
    # the incumbent, so the result is at least that good.
    rng = random.Random(12)
    sents = markov_sentences(rng, 12, 40, 10)
    assert substring_free(set(sents))
    voc = mdl_vocabulary(sents, screening=False, node_limit=5)
    check_result(voc, sents)
    assert voc.description_length <= description_length([[s] for s in sents]) + 1e-9
    assert voc.description_length < 0.5 * one_letter_dl(sents)
