from __future__ import annotations

import math
import random
from collections import Counter

import pytest

from tests.learn.vocabulary.references import grammar_instance
from torchballet.learn.vocabulary.bounds import (
    SubstringIndex,
    concave_code_bound,
    dp_pass,
    dp_tables,
    first_occurrence_end,
    min_tokens,
)
from torchballet.learn.vocabulary.description_length import xlog2x


def dp_bound_reference(sents, banned, stretches, occs, upper, counts, lex, m0):
    """The DP bound written from its definition, one edge at a time (pure Python)."""
    lm = math.log2(m0) + math.log2(math.e)

    def admissible(sid, lo, hi, occ, a, b):
        s = sents[sid]
        return s[a:b] not in banned and not any(a <= x and y <= b for x, y, _ in occ)

    u_new: Counter[str] = Counter()
    for (sid, lo, hi), occ in zip(stretches, occs):
        for a in range(lo, hi):
            for b in range(a + 1, hi + 1):
                if admissible(sid, lo, hi, occ, a, b):
                    u_new[sents[sid][a:b]] += 1
    total = lex - m0 * math.log2(math.e)
    total += sum(c * (lm - math.log2(upper[v])) for v, c in counts.items() if c)
    for (sid, lo, hi), occ in zip(stretches, occs):
        s = sents[sid]
        best = [0.0] + [math.inf] * (hi - lo)
        for i in range(lo + 1, hi + 1):
            for a in range(lo, i):
                if admissible(sid, lo, hi, occ, a, i):
                    u = u_new[s[a:i]]
                    edge = (i - a) / u - math.log2(u)
                elif any(x == a and y == i for x, y, _ in occ):
                    edge = -math.log2(upper[s[a:i]])
                else:
                    continue
                best[i - lo] = min(best[i - lo], best[a - lo] + edge + lm)
        total += best[hi - lo]
    return total


def random_node(rng: random.Random):
    sents = grammar_instance(rng, 3, 6)
    subs = sorted({s[i:j] for s in sents for i in range(len(s)) for j in range(i + 1, len(s) + 1)})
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
    occs = []
    for sid, lo, hi in stretches:
        s = sents[sid]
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
    counts = {v: rng.randint(0, 2) for v in words}
    return sents, banned, stretches, occs, upper, counts, sum(map(len, words))


def test_dp_bound_equals_reference(seed):
    rng = random.Random(9000 + seed)
    n_finite = 0
    for _ in range(40):
        sents, banned, stretches, occs, upper, counts, lex = random_node(rng)
        index = SubstringIndex.build(sents)
        m0 = rng.uniform(1.0, 30.0)
        want = dp_bound_reference(sents, banned, stretches, occs, upper, counts, lex, m0)
        tables = dp_tables(index, banned, stretches, occs, upper)
        got, got_uses = dp_pass(m0, counts, upper, lex, tables)
        with_ids = dp_tables(index, banned, stretches, occs, upper, with_ids=True)
        uses: Counter[int] = Counter()
        again, again_uses = dp_pass(m0, counts, upper, lex, with_ids, uses)
        assert (again, again_uses) == (got, got_uses)
        if math.isinf(want):
            assert math.isinf(got) and not uses
        else:
            assert got == pytest.approx(want, abs=1e-9)
            assert got_uses >= len(stretches)
            assert sum(uses.values()) <= got_uses
            assert all(index.id_word[w] not in banned for w in uses)
            n_finite += 1
    assert n_finite >= 8  # about half the random stretches have no relaxed parse


def test_concave_code_bound_below_every_completion(seed):
    """Every way of adding d uses, >= t of them on new words, costs at least the bound."""
    rng = random.Random(9500 + seed)
    for _ in range(200):
        counts = {f"v{i}": rng.randint(0, 4) for i in range(rng.randint(0, 3))}
        m = sum(counts.values())
        s = sum(xlog2x(c) for c in counts.values())
        t = rng.randint(1, 3)
        d = t + rng.randint(0, 5)
        bound = concave_code_bound(m, s, d, t, counts)
        for _ in range(20):
            final = dict(counts)
            n_new = rng.randint(t, d)  # uses on new words
            new = [1] * rng.randint(1, n_new)
            for _ in range(n_new - len(new)):
                new[rng.randrange(len(new))] += 1
            for _ in range(d - n_new):
                if not final:
                    new[rng.randrange(len(new))] += 1
                    continue
                k = rng.choice(list(final))
                final[k] += 1
            cs = list(final.values()) + new
            code = xlog2x(sum(cs)) - sum(xlog2x(c) for c in cs)
            assert code >= bound - 1e-9


def test_min_tokens_and_first_occurrence_end():
    assert min_tokens([], 0, 6) == 1
    # A token may not properly contain the V occurrence [2, 4).
    assert min_tokens([(2, 4, "cd")], 0, 6) == 2
    assert first_occurrence_end([(2, 4, "cd")], 0, 6) == [4, 4, 4, 7, 7, 7, 7]
