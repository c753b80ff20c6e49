from __future__ import annotations

import itertools
import math
import random
from collections import Counter

import pytest

from torchballet.errors import ConfigError, TorchballetError, ValueRangeError
from torchballet.learn.vocabulary import (
    Vocabulary,
    description_length,
    is_valid_vocabulary,
    mdl_vocabulary,
    parse_sentence,
)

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


# ---------------------------------------------------------------- smoke / cardinality


def test_smoke():
    voc = mdl_vocabulary(["abcabc", "abc", "xabc"], screening=False)
    assert voc.words == ["abc", "x"]
    assert voc.parses == [["abc", "abc"], ["abc"], ["x", "abc"]]
    check_result(voc, ["abcabc", "abc", "xabc"])
    assert voc.complete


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
    import torchballet.learn.vocabulary as vocabulary

    if split_uses is not None:
        monkeypatch.setattr(vocabulary, "_SPLIT_USES", split_uses)
    rng = random.Random(2000 + seed)
    for _ in range(40):
        sents = random_instance(rng, max_len=10, max_sent=2)
        voc = mdl_vocabulary(sents, screening=False)
        assert voc.complete
        assert voc.description_length == pytest.approx(brute_segmentations(sents), abs=1e-9), sents
        check_result(voc, sents)


def grammar_instance(rng: random.Random, n_sent: int, n_alpha: int) -> list[str]:
    alpha = "abcdefghijklmnop"[:n_alpha]
    words = ["".join(rng.choice(alpha) for _ in range(rng.randint(2, 4))) for _ in range(4)]
    return ["".join(rng.choice(words) for _ in range(rng.randint(2, 5))) for _ in range(n_sent)]


def test_split_branching_agrees_with_plain_branching(seed, monkeypatch):
    """The binary word split (in V / never in V) is a partition: same optimum without it."""
    import torchballet.learn.vocabulary as vocabulary

    rng = random.Random(3000 + seed)
    for _ in range(6):
        sents = grammar_instance(rng, 4, 6)
        with_split = mdl_vocabulary(sents, screening=False)
        monkeypatch.setattr(vocabulary, "_SPLIT_USES", 10**9)
        plain = mdl_vocabulary(sents, screening=False)
        monkeypatch.undo()
        assert with_split.complete and plain.complete
        assert with_split.description_length == pytest.approx(plain.description_length, abs=1e-9), (
            sents
        )
        check_result(with_split, sents)


def test_screening_never_worse_than_greedy(seed):
    from torchballet.learn.vocabulary import _Search

    rng = random.Random(4000 + seed)
    for _ in range(4):
        sents = grammar_instance(rng, 6, 8)
        greedy = _Search(sents, False, None)
        greedy.greedy(200)
        screened = mdl_vocabulary(sents, screening=True)
        check_result(screened, sents)
        assert screened.description_length <= greedy.best_cost + 1e-9


# ---------------------------------------------------------------- screened heuristic at scale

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


def test_repair_makes_any_segmentation_valid(seed):
    from torchballet.learn.vocabulary import _repair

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
        fixed = _repair(parses)
        words = {w for p in fixed for w in p}
        assert substring_free(words)
        assert ["".join(p) for p in fixed] == sents
        assert [parse_sentence(s, sorted(words)) for s in sents] == fixed


def test_segment_and_repair_is_valid_and_screened(seed):
    from torchballet.learn.vocabulary import _Search

    rng = random.Random(8000 + seed)
    for _ in range(5):
        sents = markov_sentences(rng, 6, 30, 8)
        search = _Search(sents, True, None)
        parses = search.segment_and_repair()
        words = {w for p in parses for w in p}
        assert is_valid_vocabulary(sorted(words), sents)
        assert all(len(w) == 1 or search.occ_total[w] >= 2 for w in words)
        assert description_length(parses) <= one_letter_dl(sents) + 1e-9


def _bound_inputs(search, words, stretches):
    occs = []
    for sid, lo, hi in stretches:
        s = search.sentences[sid]
        occ = []
        for v in words:
            a = s.find(v, lo, hi)
            while a >= 0:
                occ.append((a, a + len(v), v))
                a = s.find(v, a + 1, hi)
        occs.append(sorted(occ))
    upper = {v: 1 for v in words}
    for occ in occs:
        for _, _, v in occ:
            upper[v] += 1
    return occs, upper


def test_vectorised_dp_bound_equals_python_dp_bound(seed):
    """The numpy DP of the screened search, run over all pieces, is the exact search's DP."""
    from torchballet.learn.vocabulary import _Search

    rng = random.Random(9000 + seed)
    n_finite = 0
    for _ in range(40):
        sents = grammar_instance(rng, 3, 6)
        search = _Search(sents, True, None)
        subs = sorted(
            {s[i:j] for s in sents for i in range(len(s)) for j in range(i + 1, len(s) + 1)}
        )
        words: list[str] = []
        for w in rng.sample(subs, min(rng.randint(0, 2), len(subs))):
            if all(w not in v and v not in w for v in words):
                words.append(w)
        banned = frozenset(
            w[i:j] for w in words for i in range(len(w)) for j in range(i + 1, len(w) + 1)
        )
        stretches = []
        for sid, s in enumerate(sents):
            lo = rng.randint(0, len(s) - 1)
            stretches.append((sid, lo, rng.randint(lo + 1, len(s))))
        occs, upper = _bound_inputs(search, words, stretches)
        counts = {v: rng.randint(0, 2) for v in words}
        lex = sum(map(len, words))
        m0 = rng.uniform(1.0, 30.0)
        vals = search._dp_values(banned, stretches, occs, upper)
        want, _ = search._dp_bound(m0, counts, upper, lex, vals, Counter())
        tables = search._np_tables(banned, stretches, occs, upper, False)
        got, got_uses = search._np_pass(m0, counts, upper, lex, tables)
        if math.isinf(want):
            assert math.isinf(got)
        else:
            # (the number of uses may differ between tied parses)
            assert got == pytest.approx(want, abs=1e-9)
            assert got_uses >= len(stretches)
            n_finite += 1
    assert n_finite >= 8  # about half the random stretches have no relaxed parse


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
